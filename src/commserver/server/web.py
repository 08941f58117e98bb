"""What the aiohttp faces share (the HTTP API, its event WebSocket, coverage, playback):
the application's ``Host``, the JSON error answer, a request's token check and world.

Every error is JSON ``{"error": {"code", "message"}}`` with the control endpoint's code
and a fitting status (``STATUS``); never an HTML page or a traceback.
"""

from __future__ import annotations

from collections.abc import Awaitable, Callable
from typing import TYPE_CHECKING

from aiohttp import web

from commserver.exceptions import InvalidArgumentError
from commserver.server.trust import token_refusal

if TYPE_CHECKING:
    from commserver.server.host import Host
    from commserver.server.worlds import World

HOST_KEY: web.AppKey[Host] = web.AppKey("host")
STATUS = {  # error code -> HTTP status; anything else the peer caused is 400
    "unauthorized": 401,
    "forbidden": 403,
    "frame_timeout": 408,
    "unsupported_media_type": 415,
    "unknown_op": 404,
    "unknown_robot": 404,
    "unknown_world": 404,
    "not_found": 404,
    "method_not_allowed": 405,
    "name_in_use": 409,
    "server_full": 503,
    "fleet_timeout": 504,
    "op_timeout": 504,
    "metrics_off": 404,
    "too_large": 413,
    "internal_error": 500,
}
Handler = Callable[[web.Request], Awaitable[web.StreamResponse]]


def error_response(code: str, message: str) -> web.Response:
    """The JSON error body every failing route answers with."""
    body = {"error": {"code": code, "message": message}}
    return web.json_response(body, status=STATUS.get(code, 400))


def http_refusal(request: web.Request, token: str | None) -> tuple[str, str] | None:
    """The error code and message refusing this request's peer and token, or None
    (``trust.token_refusal``, the one check of every face)."""
    host = request.app[HOST_KEY]
    refused = token_refusal(
        "http",
        host.token("http"),
        token,
        request.remote,
        trust_loopback=host.config.trust_loopback,
    )
    scheme_missing = token is None and request.headers.get("Authorization")
    if refused is not None and refused[0] == "unauthorized" and scheme_missing:
        return "unauthorized", "Authorization must be 'Bearer TOKEN' (the scheme is required)"
    return refused


def world_of(request: web.Request) -> World:
    """The world a request's ``?world=NAME`` names (none: ``default``); unknown_world
    (or invalid_args for several) is raised as the CommServerError it is."""
    names = request.query.getall("world", [])
    if len(names) > 1:
        raise InvalidArgumentError("world", "give one ?world= parameter, not several")
    return request.app[HOST_KEY].world(names[0] if names else None)
