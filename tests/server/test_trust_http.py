"""Issue 22, the browser faces: each hostile request of the issue, raw, against a real
server process; the links (or the radio) must be unchanged after every refusal.

Before the fix, the CORS-simple ``POST /api/ops/shutdown_all_links`` (``text/plain``,
``Origin: http://evil.example``) was answered 200 and the links went down; a foreign
WebSocket handshake was accepted; any ``Host`` was served; ``Authorization: bearer T``
was refused while a bare ``Authorization: T`` passed.
"""

from __future__ import annotations

import json
from collections.abc import Iterator

import pytest

from tests.server.trust_harness import (
    Served,
    request,
    served,
    ws_read_text,
    ws_send_text,
    ws_upgrade,
)

EVIL = "http://evil.example"
TOKEN = "s3cret-token"


@pytest.fixture(scope="module")
def server(tmp_path_factory: pytest.TempPathFactory) -> Iterator[Served]:
    tmp = tmp_path_factory.mktemp("open")
    with served(tmp, "--allowed-origin", "http://panel.example:8080") as process:
        yield process


@pytest.fixture(scope="module")
def guarded(tmp_path_factory: pytest.TempPathFactory) -> Iterator[Served]:
    tmp = tmp_path_factory.mktemp("token")
    with served(tmp, "--control-token", TOKEN, "--allowed-host", "commserver.lan") as process:
        yield process


def links_up(server: Served, **headers: str) -> bool:
    reply = request(server.ports["http"], "GET", "/api/system", headers)
    assert reply.status == 200, reply
    return bool(reply.json()["result"]["link_enabled"])


def test_a_foreign_page_cannot_cut_the_links(server: Served) -> None:
    reply = request(
        server.ports["http"],
        "POST",
        "/api/ops/shutdown_all_links",
        {"Content-Type": "text/plain", "Origin": EVIL},
        b"{}",
    )
    assert (reply.status, reply.code) == (403, "forbidden")
    assert "evil.example" in reply.json()["error"]["message"]
    assert links_up(server)


@pytest.mark.parametrize("kind", ["text/plain", "application/x-www-form-urlencoded"])
def test_a_body_that_is_not_json_is_refused_even_without_an_origin(
    server: Served, kind: str
) -> None:
    port = server.ports["http"]
    reply = request(port, "POST", "/api/ops/shutdown_all_links", {"Content-Type": kind}, b"{}")
    assert (reply.status, reply.code) == (415, "unsupported_media_type")
    assert links_up(server)


def test_a_foreign_origin_cannot_read_either(server: Served) -> None:
    reply = request(server.ports["http"], "GET", "/api/robots", {"Origin": EVIL})
    assert (reply.status, reply.code) == (403, "forbidden")


def test_the_own_origin_and_a_listed_one_may_use_the_api(server: Served) -> None:
    port = server.ports["http"]
    for origin in (f"http://127.0.0.1:{port}", "http://panel.example:8080"):
        reply = request(
            port,
            "POST",
            "/api/ops/set_delay",
            {"Content-Type": "application/json", "Origin": origin},
            json.dumps({"delay": 1}).encode(),
        )
        assert (reply.status, reply.json()["result"]["delay"]) == (200, 1), origin


def test_a_cli_client_without_an_origin_keeps_working(server: Served) -> None:
    port = server.ports["http"]
    empty = request(port, "POST", "/api/ops/get_system")  # no body, no type: as curl -X POST
    typed = request(
        port, "POST", "/api/ops/set_delay", {"Content-Type": "application/json"}, b'{"delay": 0}'
    )
    assert (empty.status, typed.status) == (200, 200)


@pytest.mark.parametrize("host", ["evil.example", "evil.example:7180", "rebind.attacker.test"])
def test_a_rebound_host_name_is_refused(server: Served, host: str) -> None:
    port = server.ports["http"]
    for method, path in (("GET", "/api/system"), ("GET", "/"), ("POST", "/api/ops/reset")):
        reply = request(port, method, path, {"Host": host})
        assert (reply.status, reply.code) == (403, "forbidden"), (method, path)
    assert request(port, "GET", "/metrics", {"Host": host}).status == 403  # /metrics here too
    # The metrics port is no browser face: Prometheus names its targets by DNS names.
    assert request(server.ports["metrics"], "GET", "/metrics", {"Host": host}).status == 200


@pytest.mark.parametrize("host", ["localhost", "127.0.0.1", "[::1]", "10.1.2.3", "app.localhost"])
def test_loopback_names_and_ip_literals_are_served(server: Served, host: str) -> None:
    reply = request(server.ports["http"], "GET", "/api/ops", {"Host": f"{host}:1"})
    assert reply.status == 200


def test_a_configured_host_name_is_served(guarded: Served) -> None:
    headers = {"Host": "commserver.lan:7180", "Authorization": f"Bearer {TOKEN}"}
    assert request(guarded.ports["http"], "GET", "/api/stats", headers).status == 200


def test_a_foreign_websocket_handshake_is_refused(server: Served) -> None:
    sock, reply = ws_upgrade(server.ports["http"], {"Origin": EVIL})
    sock.close()
    assert (reply.status, reply.code) == (403, "forbidden")


def test_the_own_origin_websocket_streams_events(server: Served) -> None:
    port = server.ports["http"]
    sock, reply = ws_upgrade(port, {"Origin": f"http://127.0.0.1:{port}"})
    with sock:
        assert reply.status == 101
        ws_send_text(sock, json.dumps({"type": "subscribe"}))
        assert json.loads(ws_read_text(sock))["type"] == "subscribed"


@pytest.mark.parametrize("scheme", ["Bearer", "bearer", "BEARER"])
def test_the_bearer_scheme_is_case_insensitive(guarded: Served, scheme: str) -> None:
    headers = {"Authorization": f"{scheme} {TOKEN}"}
    assert request(guarded.ports["http"], "GET", "/api/stats", headers).status == 200


@pytest.mark.parametrize("value", [TOKEN, f"Basic {TOKEN}", "Bearer", f"Bearer {TOKEN}x"])
def test_a_bare_token_or_another_scheme_is_refused(guarded: Served, value: str) -> None:
    reply = request(guarded.ports["http"], "GET", "/api/stats", {"Authorization": value})
    assert (reply.status, reply.code) == (401, "unauthorized")


def test_the_websocket_takes_the_bearer_header_in_any_case(guarded: Served) -> None:
    sock, reply = ws_upgrade(guarded.ports["http"], {"Authorization": f"bEaReR {TOKEN}"})
    with sock:
        assert reply.status == 101
        ws_send_text(sock, json.dumps({"type": "subscribe"}))
        assert json.loads(ws_read_text(sock))["type"] == "subscribed"


def test_the_websocket_refuses_a_bare_token_header(guarded: Served) -> None:
    sock, _reply = ws_upgrade(guarded.ports["http"], {"Authorization": TOKEN})
    with sock:
        ws_send_text(sock, json.dumps({"type": "subscribe"}))
        answer = json.loads(ws_read_text(sock))
    assert (answer["type"], answer["code"]) == ("error", "unauthorized")


# --- issue 23 item 19, item 16 (the metrics port's 404) -----------------------------
def test_an_integer_of_over_4300_digits_is_bad_json(server: Served) -> None:
    body = b'{"delay": ' + b"9" * 5000 + b"}"
    headers = {"Content-Type": "application/json"}
    reply = request(server.ports["http"], "POST", "/api/ops/set_delay", headers, body)
    assert (reply.status, reply.code) == (400, "bad_json")
    assert "4300" in reply.json()["error"]["message"]


def test_a_subscribe_message_with_a_huge_integer_is_bad_json(server: Served) -> None:
    sock, reply = ws_upgrade(server.ports["http"])
    with sock:
        assert reply.status == 101
        ws_send_text(sock, '{"type": "subscribe", "sample": ' + "7" * 5000 + "}")
        answer = json.loads(ws_read_text(sock))
    assert (answer["type"], answer["code"]) == ("error", "bad_json")


def test_the_metrics_port_404_names_its_own_route(server: Served) -> None:
    reply = request(server.ports["metrics"], "GET", "/api/ops")
    assert (reply.status, reply.code) == (404, "not_found")
    message = reply.json()["error"]["message"]
    assert "/metrics only" in message
    assert "see /api/ops" not in message


def test_no_refusal_logged_a_traceback_or_a_token(server: Served, guarded: Served) -> None:
    text = server.log.read_text(errors="replace")
    assert "Traceback" not in text
    assert "http_internal_error" not in text
    assert TOKEN not in guarded.log.read_text(errors="replace")  # refused and admitted alike
