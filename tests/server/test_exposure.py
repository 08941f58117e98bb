"""Issue 22 item 3, the exposure policy, over a real network link: a server in one
network namespace, peers in another (joined by one veth pair, no route anywhere else).

Before the fix, ``serve --host 0.0.0.0`` without a token pinned HTTP to loopback but
its control endpoint (the same ops) answered anyone; now the server makes a token up,
prints it once, and a network peer needs it on control TCP and HTTP alike.
"""

from __future__ import annotations

import json
import textwrap
from collections.abc import Iterator
from pathlib import Path

import pytest

from commserver.config import ServerConfig
from commserver.server.trust import expose, refusal
from tests.server.trust_harness import Pair, Served, namespace_pair, netns_available, served

SKIP = netns_available()
pytestmark = pytest.mark.skipif(SKIP is not None, reason=SKIP or "")


@pytest.fixture(scope="module")
def pair() -> Iterator[Pair]:
    with namespace_pair() as made:
        yield made


@pytest.fixture(scope="module")
def exposed(pair: Pair, tmp_path_factory: pytest.TempPathFactory) -> Iterator[Served]:
    tmp = tmp_path_factory.mktemp("exposed")
    prefix = ("ip", "netns", "exec", pair.server_ns)
    with served(tmp, "--host", "0.0.0.0", prefix=prefix, host=pair.server_ip) as server:
        yield server


def made_up_token(server: Served) -> str:
    [event] = server.events("control_token_generated")
    token = event["control_token"]
    assert isinstance(token, str)
    assert len(token) >= 32
    return token


def control_hello(pair: Pair, server: Served, token: str | None, ns: str | None = None) -> str:
    """What a ControlClient in the client namespace (or ``ns``) gets: welcome or the code."""
    host = pair.server_ip if ns is None else "127.0.0.1"
    code = textwrap.dedent(
        f"""
        import asyncio
        from commserver.client import ControlClient, ServerReplyError
        async def main():
            try:
                async with ControlClient({host!r}, {server.ports["control"]}, token={token!r}):
                    print("welcome")
            except ServerReplyError as exc:
                print(exc.code)
        asyncio.run(main())
        """
    )
    if ns is not None:  # the same code in the server's own namespace: its loopback
        return _run_in(ns, code)
    result = pair.run(code)
    assert result.returncode == 0, result.stderr
    return result.stdout.strip()


def _run_in(ns: str, code: str) -> str:
    import os
    import subprocess
    import sys

    result = subprocess.run(
        ["ip", "netns", "exec", ns, sys.executable, "-c", code],
        capture_output=True,
        text=True,
        timeout=60,
        env=dict(os.environ),
    )
    assert result.returncode == 0, result.stderr
    return result.stdout.strip()


def http_status(pair: Pair, server: Served, headers: dict[str, str]) -> int:
    code = textwrap.dedent(
        f"""
        import http.client
        conn = http.client.HTTPConnection({pair.server_ip!r}, {server.ports["http"]}, timeout=10)
        conn.request("POST", "/api/ops/shutdown_all_links", headers={headers!r})
        print(conn.getresponse().status)
        """
    )
    result = pair.run(code)
    assert result.returncode == 0, result.stderr
    return int(result.stdout)


def test_the_made_up_token_is_printed_once_with_the_panel_url(exposed: Served) -> None:
    token = made_up_token(exposed)
    [event] = exposed.events("control_token_generated")
    assert event["panel"].endswith(f"/?token={token}")
    assert exposed.log.read_text().count(token) == 2  # that one line: the token and the URL


def test_a_network_peer_needs_the_token_on_the_control_endpoint(
    pair: Pair, exposed: Served
) -> None:
    token = made_up_token(exposed)
    assert control_hello(pair, exposed, None) == "unauthorized"
    assert control_hello(pair, exposed, "guess") == "unauthorized"
    assert control_hello(pair, exposed, token) == "welcome"


def test_a_network_peer_needs_the_token_on_http(pair: Pair, exposed: Served) -> None:
    token = made_up_token(exposed)
    assert http_status(pair, exposed, {}) == 401
    assert http_status(pair, exposed, {"Authorization": f"Bearer {token}"}) == 200


def test_loopback_peers_are_served_without_the_made_up_token(pair: Pair, exposed: Served) -> None:
    # The image's HEALTHCHECK and the pod's probe run inside the container: its loopback.
    assert control_hello(pair, exposed, None, ns=pair.server_ns) == "welcome"


def test_the_robot_endpoint_stays_open_to_the_network(pair: Pair, exposed: Served) -> None:
    code = textwrap.dedent(
        f"""
        import asyncio
        from commserver.client import RobotClient
        async def main():
            async with RobotClient("far", host={pair.server_ip!r}, port={exposed.ports["robot"]}):
                print("welcome")
        asyncio.run(main())
        """
    )
    result = pair.run(code)
    assert (result.returncode, result.stdout.strip()) == (0, "welcome"), result.stderr


def test_a_configured_token_binds_loopback_peers_too(pair: Pair, tmp_path: Path) -> None:
    prefix = ("ip", "netns", "exec", pair.server_ns)
    args = ("--host", "0.0.0.0", "--control-token", "chosen")
    with served(tmp_path, *args, prefix=prefix, host=pair.server_ip) as server:
        assert server.events("control_token_generated") == []
        assert control_hello(pair, server, None, ns=pair.server_ns) == "unauthorized"
        assert control_hello(pair, server, "chosen") == "welcome"
        assert control_hello(pair, server, "chosen-wrong") == "unauthorized"
    assert "chosen" not in server.log.read_text()  # no log line carries a token, right or wrong


# --- the rule itself (the embedding case: a CommServer without ``expose``) ------------
def test_without_a_token_a_guarded_face_serves_loopback_only() -> None:
    assert refusal(None, None, guarded=True, peer_loopback=True) is None
    assert "loopback clients only" in (refusal(None, None, guarded=True, peer_loopback=False) or "")
    assert refusal(None, None, guarded=False, peer_loopback=False) is None  # robots


def test_expose_makes_a_token_only_for_a_network_address() -> None:
    assert expose(ServerConfig()) == (ServerConfig(), None)
    config, token = expose(ServerConfig(host="0.0.0.0"))
    assert (config.control_token, config.trust_loopback) == (token, True)
    assert expose(ServerConfig(host="::", control_token="x"))[1] is None


def test_get_config_never_shows_the_token(pair: Pair, exposed: Served) -> None:
    token = made_up_token(exposed)
    code = textwrap.dedent(
        f"""
        import asyncio, json
        from commserver.client import ControlClient
        async def main():
            async with ControlClient({pair.server_ip!r}, {exposed.ports["control"]},
                                     token={token!r}) as panel:
                print(json.dumps(await panel.request("get_config")))
        asyncio.run(main())
        """
    )
    result = pair.run(code)
    assert result.returncode == 0, result.stderr
    config = json.loads(result.stdout)
    assert (config["control_token"], token in result.stdout) == ("<set>", False)
