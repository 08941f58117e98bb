"""The HTTP endpoint's REST API: every route, each failure with its status and code."""

from __future__ import annotations

import io
import json
from collections.abc import AsyncIterator
from typing import Any

import aiohttp
import pytest

from commserver.protocol.ops import OPS
from commserver.server.ops import STREAM_OPS
from tests.server.harness import Sim, running

TOKEN = "s3cret"


@pytest.fixture
async def web() -> AsyncIterator[tuple[Sim, aiohttp.ClientSession]]:
    async with (
        running(http_port=0) as sim,
        aiohttp.ClientSession(f"http://127.0.0.1:{sim.server.ports['http']}") as session,
    ):
        yield sim, session


async def call(
    session: aiohttp.ClientSession, method: str, path: str, body: Any = None, **kw: Any
) -> tuple[int, Any]:
    data: Any = body if isinstance(body, bytes) else None if body is None else json.dumps(body)
    if isinstance(data, bytes) and len(data) > 1 << 16:
        data = io.BytesIO(data)  # aiohttp warns on a large raw body
    if data is not None:  # a JSON client says so: other bodies are 415 (test_browser_rules)
        kw["headers"] = {"Content-Type": "application/json", **kw.get("headers", {})}
    async with session.request(method, path, data=data, **kw) as response:
        assert response.content_type == "application/json"  # never an HTML error page
        return response.status, await response.json()


async def test_get_ops_lists_every_model_op_with_its_args(
    web: tuple[Sim, aiohttp.ClientSession],
) -> None:
    _sim, session = web
    status, body = await call(session, "GET", "/api/ops")
    by_name = {op["name"]: op for op in body["ops"]}
    assert status == 200
    assert set(by_name) == set(OPS) - set(STREAM_OPS)
    assert by_name["set_robot_delay"]["args"] == ["robot1", "robot2", "delay"]
    assert (by_name["get_robot"]["read_only"], by_name["set_delay"]["read_only"]) == (True, False)


async def test_post_op_runs_it_like_the_control_endpoint(
    web: tuple[Sim, aiohttp.ClientSession],
) -> None:
    sim, session = web
    status, body = await call(session, "POST", "/api/ops/set_delay", {"delay": 3})
    panel = await sim.control()
    assert (status, body["result"]["delay"], (await panel.get_system())["delay"]) == (200, 3, 3)


async def test_post_without_a_body_runs_an_op_without_args(
    web: tuple[Sim, aiohttp.ClientSession],
) -> None:
    _sim, session = web
    status, body = await call(session, "POST", "/api/ops/shutdown_all_links")
    assert (status, body["result"]["link_enabled"]) == (200, False)


@pytest.mark.parametrize(
    ("path", "body", "status", "code"),
    [
        ("/api/ops/set_delay", b"{not json", 400, "bad_json"),
        ("/api/ops/set_delay", b"[1, 2]", 400, "bad_json"),
        ("/api/ops/set_delay", b"\xff\xfe", 400, "bad_json"),
        ("/api/ops/no_such_op", {}, 404, "unknown_op"),
        ("/api/ops/set_delay", {"delay": -1}, 400, "invalid_args"),
        ("/api/ops/set_delay", {}, 400, "invalid_args"),
        ("/api/ops/set_delay", {"delay": 1, "extra": 2}, 400, "invalid_args"),
        ("/api/ops/get_robot", {"name": "ghost"}, 404, "unknown_robot"),
        ("/api/ops/subscribe", {}, 400, "stream_op"),
    ],
)
async def test_a_failing_op_is_a_json_error_with_the_control_code(
    web: tuple[Sim, aiohttp.ClientSession], path: str, body: Any, status: int, code: str
) -> None:
    _sim, session = web
    got_status, got = await call(session, "POST", path, body)
    assert (got_status, got["error"]["code"]) == (status, code)
    assert got["error"]["message"]


@pytest.mark.parametrize(
    ("method", "path"),
    [
        ("GET", "/api/ops/set_delay"),
        ("POST", "/api/robots"),
        ("DELETE", "/api/stats"),
        ("PUT", "/api/ops"),
    ],
)
async def test_a_wrong_method_is_405(
    web: tuple[Sim, aiohttp.ClientSession], method: str, path: str
) -> None:
    _sim, session = web
    status, body = await call(session, method, path)
    assert (status, body["error"]["code"]) == (405, "method_not_allowed")


async def test_a_body_over_the_limit_is_413(web: tuple[Sim, aiohttp.ClientSession]) -> None:
    _sim, session = web
    status, body = await call(session, "POST", "/api/ops/set_delay", b" " * (2 << 20))
    assert (status, body["error"]["code"]) == (413, "too_large")


async def test_an_unknown_path_is_a_json_404(web: tuple[Sim, aiohttp.ClientSession]) -> None:
    _sim, session = web
    status, body = await call(session, "GET", "/api/nothing")
    assert (status, body["error"]["code"]) == (404, "not_found")


async def test_robots_lists_records_with_positions(web: tuple[Sim, aiohttp.ClientSession]) -> None:
    sim, session = web
    await sim.robot("a")
    await sim.robot("b")
    await sim.step(positions={"a": [1.0, 2.0]})
    status, body = await call(session, "GET", "/api/robots")
    rows = {r["name"]: r for r in body["robots"]}
    assert (status, body["tick"], sorted(rows)) == (200, 1, ["a", "b"])
    assert (rows["a"]["position"], rows["b"]["position"], rows["a"]["connected"]) == (
        [1.0, 2.0],
        None,
        True,
    )


async def test_stats_and_system_match_the_ops(web: tuple[Sim, aiohttp.ClientSession]) -> None:
    sim, session = web
    panel = await sim.control()
    await panel.set_range(5)
    _, system = await call(session, "GET", "/api/system")
    _, stats = await call(session, "GET", "/api/stats")
    expected = await panel.stats()
    assert system["result"] == {**await panel.get_system(), "radio": {}}
    assert stats["result"]["copies"] == expected["copies"]


async def test_system_shows_the_radio_models_set(web: tuple[Sim, aiohttp.ClientSession]) -> None:
    sim, session = web
    panel = await sim.control()
    await panel.request("set_duplication", params={"prob": 5})
    _, system = await call(session, "GET", "/api/system")
    assert system["result"]["radio"] == {"duplication": {"prob": 5}}


async def test_metrics_off_is_a_json_404(web: tuple[Sim, aiohttp.ClientSession]) -> None:
    _sim, session = web
    status, body = await call(session, "GET", "/metrics")
    assert (status, body["error"]["code"]) == (404, "metrics_off")


async def test_the_panel_page_is_served_with_its_files(
    web: tuple[Sim, aiohttp.ClientSession],
) -> None:
    _sim, session = web
    for path, kind in [
        ("/", "text/html"),
        ("/panel/panel.js", "text/javascript"),
        ("/panel/panel.css", "text/css"),
    ]:
        async with session.get(path) as response:
            assert (response.status, response.content_type) == (200, kind)
            text = await response.text()
            assert ("http://" in text, "https://" in text) == (False, False)  # no CDN: offline
    status, body = await call(session, "GET", "/panel/secret.py")
    assert (status, body["error"]["code"]) == (404, "not_found")


async def test_with_a_token_the_api_needs_the_bearer_header() -> None:
    async with (
        running(http_port=0, control_token=TOKEN) as sim,
        aiohttp.ClientSession(f"http://127.0.0.1:{sim.server.ports['http']}") as session,
    ):
        missing = await call(session, "GET", "/api/stats")
        wrong = await call(session, "GET", "/api/stats", headers={"Authorization": "Bearer no"})
        right = await call(
            session,
            "POST",
            "/api/ops/set_delay",
            {"delay": 1},
            headers={"Authorization": f"Bearer {TOKEN}"},
        )
        async with session.get("/") as page:
            page_status = page.status  # the page itself asks for the token
    assert [missing[0], wrong[0], right[0], page_status] == [401, 401, 200, 200]
    assert (missing[1]["error"]["code"], wrong[1]["error"]["code"]) == ("unauthorized",) * 2


async def test_without_a_token_http_stays_on_loopback() -> None:
    async with running(http_port=0, host="0.0.0.0") as sim:
        assert sim.server.panel_url().startswith("http://127.0.0.1:")
        listening = sim.server._runners[0].addresses[0][0]
    assert listening == "127.0.0.1"


async def test_an_http_op_is_published_as_a_control_event(
    web: tuple[Sim, aiohttp.ClientSession],
) -> None:
    sim, session = web
    panel = await sim.control()
    await panel.subscribe()
    await call(session, "POST", "/api/ops/set_delay", {"delay": 2})
    event = await panel.next_event()
    assert {k: event[k] for k in ("kind", "op", "args", "via")} == {
        "kind": "control",
        "op": "set_delay",
        "args": {"delay": 2},
        "via": "http",
    }
