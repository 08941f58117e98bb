"""``?world=NAME`` on the HTTP API: the panel's ops, robots and system of one world."""

from __future__ import annotations

import aiohttp

from tests.server.harness import Sim
from tests.server.test_http import call, web

__all__ = ["web"]  # the fixture, shared with test_http


async def test_world_query_picks_the_world_of_ops_robots_and_system(
    web: tuple[Sim, aiohttp.ClientSession],
) -> None:
    sim, session = web
    panel = await sim.control()
    await panel.request("create_world", name="alpha")
    await sim.robot("in-alpha", world="alpha")
    await sim.robot("in-default")
    status, body = await call(session, "POST", "/api/ops/set_delay?world=alpha", {"delay": 5})
    assert (status, body["result"]["delay"]) == (200, 5)
    assert (await panel.get_system())["delay"] == 0  # the default world is untouched
    _, robots = await call(session, "GET", "/api/robots?world=alpha")
    assert [r["name"] for r in robots["robots"]] == ["in-alpha"]
    _, default = await call(session, "GET", "/api/robots")
    assert [r["name"] for r in default["robots"]] == ["in-default"]
    _, system = await call(session, "GET", "/api/system?world=alpha")
    assert system["result"]["delay"] == 5


async def test_an_unknown_or_doubled_world_is_a_clear_error(
    web: tuple[Sim, aiohttp.ClientSession],
) -> None:
    _sim, session = web
    for path in ("/api/robots?world=nope", "/api/system?world=nope", "/api/ops/stats?world=nope"):
        method = "POST" if path.startswith("/api/ops/") else "GET"
        status, body = await call(session, method, path)
        assert (status, body["error"]["code"]) == (404, "unknown_world"), path
        assert "nope" in body["error"]["message"]
    status, body = await call(session, "GET", "/api/robots?world=a&world=b")
    assert (status, body["error"]["code"]) == (400, "invalid_args")
