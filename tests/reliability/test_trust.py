"""Tokens per endpoint, no internal detail to peers, warnings for open endpoints."""

from __future__ import annotations

import pytest
from structlog.testing import capture_logs

from commserver.exceptions import ServerReplyError
from commserver.server import CommServer
from tests.server.harness import Sim, make_config, running

TOKENS = {"robot_token": "r-secret", "environment_token": "e-secret", "control_token": "c-secret"}


async def connect(sim: Sim, endpoint: str, token: str | None) -> None:
    if endpoint == "robot":
        await sim.robot("r", token=token)
    elif endpoint == "environment":
        await sim.environment(token=token)
    else:
        await sim.control(token=token)


@pytest.mark.parametrize("endpoint", ["robot", "environment", "control"])
@pytest.mark.parametrize("token", [None, "wrong"], ids=["missing", "wrong"])
async def test_missing_or_wrong_token_is_unauthorized(endpoint: str, token: str | None) -> None:
    async with running(**TOKENS) as sim:
        with pytest.raises(ServerReplyError) as info:
            await connect(sim, endpoint, token)
        assert info.value.code == "unauthorized"


@pytest.mark.parametrize("endpoint", ["robot", "environment", "control"])
async def test_right_token_is_welcome(endpoint: str) -> None:
    async with running(**TOKENS) as sim:
        await connect(sim, endpoint, TOKENS[f"{endpoint}_token"])
        stats = sim.server.server_stats()
        assert stats["open_connections"] == {endpoint: 1}


async def test_a_server_bug_sends_no_detail_and_logs_the_traceback(
    sim: Sim, monkeypatch: pytest.MonkeyPatch
) -> None:
    a = await sim.robot("a")

    def broken(*args: object) -> None:
        raise RuntimeError("secret internal state /etc/passwd")

    monkeypatch.setattr(sim.server.core, "send", broken)
    with capture_logs() as logs:
        await a.send("b", "x")
        with pytest.raises(ServerReplyError) as info:
            await a.receive()
    assert (info.value.code, "secret" in info.value.server_message) == ("internal_error", False)
    assert next(e for e in logs if e["event"] == "internal_error")["exc_info"] is True


def test_non_loopback_without_tokens_warns_for_each_endpoint() -> None:
    server = CommServer(make_config(host="0.0.0.0", control_token="set"))
    with capture_logs() as logs:
        server.warn_if_open()
    assert sorted(e["endpoint"] for e in logs if e["event"] == "endpoint_open_without_token") == [
        "environment",
        "robot",
    ]


def test_loopback_does_not_warn() -> None:
    with capture_logs() as logs:
        CommServer(make_config()).warn_if_open()
    assert logs == []
