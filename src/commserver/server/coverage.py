"""``GET /api/coverage``: the coverage grid of one transmitter (core/coverage.py), for
the panel's heat map.

Query: ``robot`` (required), ``world``, ``cols`` and ``rows`` (default 60 x 40, at most
200 each), the area ``x0 y0 x1 y1`` (default: the robots' bounding box with a margin),
``bytes`` (the payload the ber_qpsk rule is taken over, default 16).
"""

from __future__ import annotations

import math

from aiohttp import web

from commserver.core.coverage import check_area, of_transmitter
from commserver.exceptions import CommServerError, InvalidArgumentError
from commserver.server.web import error_response, world_of


def _one(request: web.Request, name: str) -> str | None:
    values = request.query.getall(name, [])
    if len(values) > 1:
        raise InvalidArgumentError(name, f"give one ?{name}= parameter, not several")
    return values[0] if values else None


def _int(request: web.Request, name: str, default: int, low: int, high: int) -> int:
    raw = _one(request, name)
    if raw is None:
        return default
    try:
        value = int(raw)
    except ValueError:
        raise InvalidArgumentError(name, f"must be an integer, not {raw[:40]!r}") from None
    if not low <= value <= high:
        raise InvalidArgumentError(name, f"must be {low} to {high}, not {value}")
    return value


def _float(request: web.Request, name: str) -> float:
    raw = _one(request, name) or ""
    try:
        value = float(raw)
    except ValueError:
        raise InvalidArgumentError(name, f"must be a number, not {raw[:40]!r}") from None
    if not math.isfinite(value):
        raise InvalidArgumentError(name, f"must be finite, not {raw[:40]!r}")
    return value


async def coverage_route(request: web.Request) -> web.Response:
    """The grid as JSON, or the JSON error naming what was wrong."""
    try:
        robot = _one(request, "robot")
        if robot is None:
            raise InvalidArgumentError("robot", "name the transmitter: ?robot=NAME")
        cols = _int(request, "cols", 60, 1, 200)
        rows = _int(request, "rows", 40, 1, 200)
        payload = _int(request, "bytes", 16, 0, 1 << 20)
        corners = ("x0", "y0", "x1", "y1")
        given = [name for name in corners if _one(request, name) is not None]
        if given and len(given) != 4:
            raise InvalidArgumentError("x0", "give all of x0, y0, x1, y1 or none")
        area = None
        if given:
            x0, y0, x1, y1 = (_float(request, name) for name in corners)
            area = check_area(x0, y0, x1, y1, cols, rows)
        grid = of_transmitter(world_of(request).core, robot, area, payload, cols, rows)
    except CommServerError as exc:
        return error_response(exc.code, exc.message)
    return web.json_response(grid)


def add_routes(app: web.Application) -> None:
    """Register /api/coverage (behind the API's token and browser rules)."""
    app.router.add_get("/api/coverage", coverage_route)
