"""The live event stream: subscribe on the control endpoint, and the WebSocket."""

from __future__ import annotations

import asyncio
import base64
import json
import os
import socket
from typing import Any

import aiohttp
import msgpack
import pytest
from structlog.testing import capture_logs

from commserver.client import ControlClient, EnvironmentClient, RobotClient
from commserver.exceptions import ServerReplyError
from commserver.protocol.codec import pack
from commserver.protocol.framing import encode_frame
from tests.server.harness import WAIT, Sim, running


async def next_of(panel: ControlClient, kind: str) -> dict[str, Any]:
    """The next event of this kind (others, e.g. connects, are skipped)."""
    while True:
        event = await asyncio.wait_for(panel.next_event(), WAIT)
        if event["kind"] == kind:
            return event


async def test_subscribe_answers_with_its_options(sim: Sim) -> None:
    panel = await sim.control()
    result = await panel.subscribe(detail=True, sample=5)
    assert result == {
        "subscribed": True,
        "world": "default",
        "tick": 0,
        "options": {"detail": True, "links": False, "positions": True, "sample": 5},
    }


@pytest.mark.parametrize(
    ("options", "argument"),
    [({"detail": 1}, "detail"), ({"colour": True}, "colour"), ({"sample": -1}, "sample")],
)
async def test_a_bad_option_is_refused_naming_it(
    sim: Sim, options: dict[str, Any], argument: str
) -> None:
    panel = await sim.control()
    with pytest.raises(ServerReplyError) as caught:
        await panel.request("subscribe", **options)  # raw: the typed method refuses these
    assert (caught.value.code, argument in caught.value.server_message) == ("invalid_args", True)


@pytest.mark.parametrize(
    ("op", "args"),
    [
        ("subscribe", {"k" * 300_000: True}),  # was a 600,030-character message
        ("subscribe", {"detail": "v" * 300_000}),
        ("subscribe", {"sample": ["s" * 1000] * 300}),
        ("unsubscribe", {"k" * 300_000: True}),
    ],
)
async def test_a_bad_option_is_quoted_by_a_short_prefix_only(
    sim: Sim, op: str, args: dict[str, Any]
) -> None:
    # Issue 23 item 10: protocol/README.md promises "a short prefix, never in full".
    panel = await sim.control()
    with pytest.raises(ServerReplyError) as caught:
        await panel.request(op, **args)
    message = caught.value.server_message
    assert caught.value.code == "invalid_args"
    assert len(message) < 200, message[:300]
    assert message.startswith(next(iter(args))[:20])  # it still names the option


async def test_a_tick_summary_counts_what_the_tick_did(sim: Sim) -> None:
    a, _b = await sim.robot("a"), await sim.robot("b")
    panel = await sim.control()
    await panel.set_robot_delivery_prob("a", "b", 0)
    await sim.robot("c")
    await panel.subscribe(links=True)
    await a.send("b", "lost")  # p2p to b: dropped, lost
    await a.broadcast("hello")  # to b (lost) and c (delivered)
    await sim.step(positions={"a": [0.0, 0.0], "b": [3.0, 4.0]})
    tick = await next_of(panel, "tick")
    assert (tick["tick"], tick["sent"], tick["delivered"], tick["dropped"]) == (
        1,
        2,
        1,
        {"lost": 2},
    )
    assert tick["robots"]["a"] == [2, 0, 2]  # sent, received, drops of its sends
    assert tick["robots"]["c"] == [0, 1, 0]
    assert tick["positions"] == {"a": [0.0, 0.0], "b": [3.0, 4.0]}
    assert sorted(tick["messages"]) == [
        ["a", "broadcast", "broadcast", True],
        ["a", "p2p", "b", True],
    ]
    # Without detail, links count deliveries and the p2p drop (a broadcast's drops have
    # no receiver outside the core's outcomes feed, which only detail attaches).
    assert sorted(tick["links"]) == [["a", "b", 0, 1], ["a", "c", 1, 0]]
    assert sim.server.events.feed is False


async def test_control_changes_and_connects_are_events(sim: Sim) -> None:
    panel = await sim.control()
    await panel.subscribe()
    await sim.robot("a")
    connected = await next_of(panel, "robot")
    await panel.set_delay(2)
    control = await next_of(panel, "control")
    await panel.get_system()  # read-only ops are not events
    await sim.disconnected("a")
    gone = await next_of(panel, "robot")
    assert (connected["name"], connected["event"], gone["event"]) == (
        "a",
        "connected",
        "disconnected",
    )
    assert (control["op"], control["args"], control["via"]) == (
        "set_delay",
        {"delay": 2},
        "control",
    )


async def test_detail_lists_copies_and_samples_beyond_the_limit(sim: Sim) -> None:
    a, _b = await sim.robot("a"), await sim.robot("b")
    panel = await sim.control()
    await panel.subscribe(detail=True, sample=3)
    for i in range(10):
        await a.send("b", i)
    await sim.step()
    tick = await next_of(panel, "tick")
    assert (tick["copies_total"], len(tick["copies"])) == (10, 3)
    assert {(c["sender"], c["receiver"], c["outcome"]) for c in tick["copies"]} == {
        ("a", "b", "delivered")
    }
    assert len({c["seq"] for c in tick["copies"]}) == 3


async def test_without_detail_no_copies_are_listed(sim: Sim) -> None:
    a, _b = await sim.robot("a"), await sim.robot("b")
    panel = await sim.control()
    await panel.subscribe(positions=False)
    await a.send("b", 1)
    await sim.step(positions={"a": [0.0, 0.0]})
    tick = await next_of(panel, "tick")
    assert ("copies" in tick, "positions" in tick, "links" in tick) == (False, False, False)


async def test_unsubscribe_stops_the_stream(sim: Sim) -> None:
    panel = await sim.control()
    await panel.subscribe()
    assert await panel.unsubscribe() == {"subscribed": False, "was_subscribed": True}
    await sim.step()
    await panel.get_system()  # answered after any event of the tick would have been
    assert panel.events.empty()
    assert sim.server.events.subscribers == []


def never_reading_subscriber(port: int) -> socket.socket:
    """A control connection that subscribes and then never reads a byte."""
    sock = socket.socket()
    sock.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, 4096)  # fill up soon
    sock.connect(("127.0.0.1", port))
    request = {
        "type": "request",
        "id": 1,
        "op": "subscribe",
        "args": {"detail": True, "sample": 1000},
    }
    sock.sendall(encode_frame(pack({"type": "hello"})) + encode_frame(pack(request)))
    return sock


async def test_a_subscriber_that_never_reads_is_dropped_and_changes_no_delivery() -> None:
    # A subscriber may fall as far behind as any connection's outbox: 64 KiB here.
    async with running(max_outbox_bytes=1 << 16) as sim:
        a, b = await sim.robot("a"), await sim.robot("b")
        reading = await sim.control()
        await reading.subscribe(positions=False)
        stuck = never_reading_subscriber(sim.server.ports["control"])
        try:
            ticks = 0
            # Each tick's event lists 100 copies; a few hundred ticks fill the socket's
            # buffers; 3,000 ticks bound the test if they never would.
            while sim.server.events.dropped_subscribers == 0 and ticks < 3000:
                for i in range(100):
                    await a.send("b", i)
                deliveries = (await sim.step())["b"]
                assert len(deliveries) == 100  # every tick: all of them, on time
                ticks += 1
        finally:
            stuck.close()
        assert sim.server.events.dropped_subscribers == 1
        assert sim.server.counters["events.subscribers_dropped"] == 1
        assert sim.server.core.stats.delivered == 100 * ticks
        assert len(sim.server.events.subscribers) == 1  # the reading one stays
        del b


async def test_the_websocket_carries_the_same_events() -> None:
    async with running(http_port=0) as sim, aiohttp.ClientSession() as session:
        url = f"http://127.0.0.1:{sim.server.ports['http']}/api/events"
        async with session.ws_connect(url) as ws:
            await ws.send_str(json.dumps({"type": "subscribe", "links": True}))
            subscribed = json.loads((await ws.receive(WAIT)).data)
            a, _b = await sim.robot("a"), await sim.robot("b")
            await a.send("b", "x")
            await sim.step()
            while (frame := json.loads((await ws.receive(WAIT)).data))["event"]["kind"] != "tick":
                pass
    assert (subscribed["type"], subscribed["options"]["links"]) == ("subscribed", True)
    assert (frame["event"]["delivered"], frame["event"]["links"]) == (1, [["a", "b", 1, 0]])


@pytest.mark.parametrize(
    ("first", "code"),
    [
        ("not json", "bad_json"),
        (json.dumps({"type": "hello"}), "bad_json"),
        (json.dumps({"type": "subscribe", "detail": "yes"}), "invalid_args"),
        (json.dumps({"type": "subscribe", "format": "xml"}), "invalid_args"),
        (json.dumps({"type": "subscribe", "token": "wrong"}), "unauthorized"),
    ],
)
async def test_a_bad_websocket_subscribe_is_an_error_then_a_close(first: str, code: str) -> None:
    async with running(http_port=0, control_token="t") as sim, aiohttp.ClientSession() as session:
        url = f"http://127.0.0.1:{sim.server.ports['http']}/api/events"
        async with session.ws_connect(url) as ws:
            await ws.send_str(first)
            error = json.loads((await ws.receive(WAIT)).data)
            closing = await ws.receive(WAIT)
    assert (error["type"], error["code"]) == ("error", code)
    assert closing.type in (aiohttp.WSMsgType.CLOSE, aiohttp.WSMsgType.CLOSED)


async def test_the_websocket_takes_the_token_in_its_subscribe_message() -> None:
    async with running(http_port=0, control_token="t") as sim, aiohttp.ClientSession() as session:
        url = f"http://127.0.0.1:{sim.server.ports['http']}/api/events"
        async with session.ws_connect(url) as ws:
            await ws.send_str(json.dumps({"type": "subscribe", "token": "t"}))
            answer = json.loads((await ws.receive(WAIT)).data)
    assert answer["type"] == "subscribed"


def never_reading_websocket(port: int) -> socket.socket:
    """A WebSocket client that subscribes (with detail) and then never reads."""
    sock = socket.socket()
    sock.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, 4096)
    sock.connect(("127.0.0.1", port))
    key = base64.b64encode(os.urandom(16)).decode()
    sock.sendall(
        (
            "GET /api/events HTTP/1.1\r\nHost: 127.0.0.1\r\nUpgrade: websocket\r\n"
            f"Connection: Upgrade\r\nSec-WebSocket-Key: {key}\r\n"
            "Sec-WebSocket-Version: 13\r\n\r\n"
        ).encode()
    )
    payload = json.dumps({"type": "subscribe", "detail": True, "sample": 1000}).encode()
    mask = os.urandom(4)
    masked = bytes(byte ^ mask[i % 4] for i, byte in enumerate(payload))
    assert len(payload) < 126
    sock.sendall(bytes([0x81, 0x80 | len(payload)]) + mask + masked)  # one masked text frame
    return sock


async def test_a_websocket_that_never_reads_is_dropped_and_changes_no_delivery() -> None:
    async with running(http_port=0) as sim:
        a, _b = await sim.robot("a"), await sim.robot("b")
        stuck = never_reading_websocket(sim.server.ports["http"])
        try:
            while not sim.server.events.subscribers:  # each round trip is acknowledged
                await sim.step()
            ticks = 0
            while sim.server.events.dropped_subscribers == 0 and ticks < 3000:  # bound
                for i in range(100):
                    await a.send("b", i)
                assert len((await sim.step())["b"]) == 100
                ticks += 1
        finally:
            stuck.close()
        assert (sim.server.events.dropped_subscribers, sim.server.events.subscribers) == (1, [])


async def test_shutdown_closes_an_open_event_socket_going_away() -> None:
    async with aiohttp.ClientSession() as session:
        sim_context = running(http_port=0)
        sim = await sim_context.__aenter__()
        url = f"http://127.0.0.1:{sim.server.ports['http']}/api/events"
        async with session.ws_connect(url) as ws:
            await ws.send_str(json.dumps({"type": "subscribe"}))
            assert json.loads((await ws.receive(WAIT)).data)["type"] == "subscribed"
            closing = asyncio.create_task(sim_context.__aexit__(None, None, None))
            while (message := await ws.receive(WAIT)).type is aiohttp.WSMsgType.TEXT:
                pass  # events until the close
            await asyncio.wait_for(closing, WAIT)
    assert (message.type, message.data) == (aiohttp.WSMsgType.CLOSE, 1001)


async def test_each_tick_logs_one_debug_line_with_its_counts(sim: Sim) -> None:
    a, _b = await sim.robot("a"), await sim.robot("b")
    panel = await sim.control()
    await panel.set_robot_delivery_prob("a", "b", 0)
    await sim.robot("c")
    with capture_logs() as logs:
        await a.broadcast("one lost, one delivered")
        await sim.step()
        await sim.step()
    ticks = [e for e in logs if e["event"] == "tick"]
    assert [(e["log_level"], e["tick"], e["delivered"], e["dropped"]) for e in ticks] == [
        ("debug", 1, 1, {"lost": 1}),
        ("debug", 2, 0, {}),
    ]


async def test_the_websocket_sends_msgpack_when_asked() -> None:
    async with running(http_port=0) as sim, aiohttp.ClientSession() as session:
        url = f"http://127.0.0.1:{sim.server.ports['http']}/api/events"
        async with session.ws_connect(url) as ws:
            await ws.send_str(json.dumps({"type": "subscribe", "format": "msgpack"}))
            assert json.loads((await ws.receive(WAIT)).data)["type"] == "subscribed"
            await sim.step(positions={"p": [1.5, 2.5]})
            message = await ws.receive(WAIT)
    assert message.type is aiohttp.WSMsgType.BINARY
    frame = msgpack.unpackb(message.data)
    assert (frame["type"], frame["event"]["kind"], frame["event"]["tick"]) == ("event", "tick", 1)


async def test_detail_attributes_a_broadcasts_drops_to_their_receivers(sim: Sim) -> None:
    a, _b = await sim.robot("a"), await sim.robot("b")
    panel = await sim.control()
    await panel.set_robot_delivery_prob("a", "b", 0)
    await sim.robot("c")
    await panel.subscribe(links=True, detail=True)
    await a.broadcast("to b (lost) and c")
    await sim.step()
    tick = await next_of(panel, "tick")
    assert sorted(tick["links"]) == [["a", "b", 0, 1], ["a", "c", 1, 0]]
    assert sorted((c["receiver"], c["outcome"]) for c in tick["copies"]) == [
        ("b", "lost"),
        ("c", "delivered"),
    ]


# --- worlds: a subscription belongs to the world its panel joined ----------------------
async def own_ticks(panel: ControlClient, world: str) -> list[dict[str, Any]]:
    """The tick events before this panel's own control change (its end marker)."""
    await panel.set_delay(0)
    got: list[dict[str, Any]] = []
    while (event := await asyncio.wait_for(panel.next_event(), WAIT))["kind"] != "control":
        got.append(event)
    assert event["world"] == world
    return [e for e in got if e["kind"] == "tick"]


async def test_each_subscriber_sees_only_its_own_worlds_ticks(sim: Sim) -> None:
    port = sim.server.ports
    await (await sim.control()).request("create_world", name="env-3", seed=3)
    panels, envs = {}, {}
    for world in ("default", "env-3"):
        panels[world] = await sim.stack.enter_async_context(
            ControlClient(port=port["control"], world=world)
        )
        assert (await panels[world].subscribe())["world"] == world
        envs[world] = await sim.stack.enter_async_context(
            EnvironmentClient(port=port["environment"], world=world)
        )
    a = await sim.stack.enter_async_context(RobotClient("a", port=port["robot"], world="env-3"))
    await sim.stack.enter_async_context(RobotClient("b", port=port["robot"], world="env-3"))
    for tick in (1, 2, 3):  # both worlds tick, interleaved; only env-3 carries traffic
        await a.send("b", tick)
        await a.ping()
        await envs["env-3"].tick(tick)
        if tick < 3:
            await envs["default"].tick(10 * tick)
    mine = {world: await own_ticks(panel, world) for world, panel in panels.items()}
    assert [(e["world"], e["tick"], e["sent"]) for e in mine["default"]] == [
        ("default", 10, 0),
        ("default", 20, 0),
    ]
    assert [(e["world"], e["tick"], e["sent"]) for e in mine["env-3"]] == [
        ("env-3", 1, 1),
        ("env-3", 2, 1),
        ("env-3", 3, 1),
    ]
    assert sum(e["delivered"] for e in mine["env-3"]) == 3


async def test_the_websocket_takes_its_world_from_the_query() -> None:
    async with running(http_port=0) as sim, aiohttp.ClientSession() as session:
        await (await sim.control()).request("create_world", name="env-3")
        env3 = await sim.stack.enter_async_context(
            EnvironmentClient(port=sim.server.ports["environment"], world="env-3")
        )
        url = f"http://127.0.0.1:{sim.server.ports['http']}/api/events"
        async with session.ws_connect(f"{url}?world=env-3") as ws:
            await ws.send_str(json.dumps({"type": "subscribe"}))
            subscribed = json.loads((await ws.receive(WAIT)).data)
            await sim.step()  # a default-world tick: not this socket's
            await env3.tick(7)
            while (frame := json.loads((await ws.receive(WAIT)).data))["event"]["kind"] != "tick":
                pass
    assert (subscribed["type"], subscribed["world"]) == ("subscribed", "env-3")
    assert (frame["event"]["world"], frame["event"]["tick"]) == ("env-3", 7)


async def test_the_websocket_refuses_an_unknown_world() -> None:
    async with running(http_port=0) as sim, aiohttp.ClientSession() as session:
        url = f"http://127.0.0.1:{sim.server.ports['http']}/api/events?world=nowhere"
        async with session.ws_connect(url) as ws:
            await ws.send_str(json.dumps({"type": "subscribe"}))
            error = json.loads((await ws.receive(WAIT)).data)
            closing = await ws.receive(WAIT)
    assert (error["type"], error["code"]) == ("error", "unknown_world")
    assert "no world named 'nowhere'" in error["message"]
    assert (closing.type, closing.data) == (aiohttp.WSMsgType.CLOSE, 1008)


async def test_removing_a_world_ends_its_event_sockets_saying_why() -> None:
    async with running(http_port=0) as sim, aiohttp.ClientSession() as session:
        panel = await sim.control()
        await panel.request("create_world", name="env-3")
        url = f"http://127.0.0.1:{sim.server.ports['http']}/api/events?world=env-3"
        world = sim.server.worlds.get("env-3")
        async with session.ws_connect(url) as ws:
            await ws.send_str(json.dumps({"type": "subscribe"}))
            assert json.loads((await ws.receive(WAIT)).data)["type"] == "subscribed"
            assert len(world.events.subscribers) == 1
            await panel.request("remove_world", name="env-3")
            while (message := await ws.receive(WAIT)).type is aiohttp.WSMsgType.TEXT:
                last = json.loads(message.data)
        assert world.events.subscribers == []  # the removed world's hub holds no one
    assert (last["type"], last["code"]) == ("error", "world_removed")
    assert (message.type, message.data, message.extra) == (
        aiohttp.WSMsgType.CLOSE,
        1001,
        "world_removed",
    )


async def test_each_worlds_tick_logs_its_own_debug_line(sim: Sim) -> None:
    await (await sim.control()).request("create_world", name="env-3")
    env3 = await sim.environment(world="env-3")
    with capture_logs() as logs:
        await sim.step()
        await env3.tick(5)
    ticks = [(e["world"], e["tick"]) for e in logs if e["event"] == "tick"]
    assert ticks == [("default", 1), ("env-3", 5)]


async def test_a_control_subscriber_hears_its_world_removed_before_the_close() -> None:
    async with running() as sim:
        panel = await sim.control()
        await panel.request("create_world", name="env-3")
        async with ControlClient(port=sim.server.ports["control"], world="env-3") as watcher:
            await watcher.subscribe()
            await panel.request("remove_world", name="env-3")
            events = await events_until_closed(watcher)
    assert events == [{"kind": "unsubscribed", "reason": "world_removed"}]


async def events_until_closed(watcher: ControlClient) -> list[dict[str, Any]]:
    """Every event a subscription gets until the server closes its connection."""
    events: list[dict[str, Any]] = []
    # PT012 allowed: the loop ends only by the close it waits for
    with pytest.raises(ServerReplyError, match="closed the connection"):  # noqa: PT012
        while True:
            events.append(await asyncio.wait_for(watcher.next_event(), WAIT))
    return events


# --- issue 23 item 5: tick deltas after reset and re-registration, bounded rows ------
async def test_a_tick_after_reset_counts_from_zero_never_negative(sim: Sim) -> None:
    # Observed before the fix: {'tick': 2, 'sent': -5, 'delivered': -5, 'robots':
    # {'a': [-5, 0, 0], ...}}.
    a, _b = await sim.robot("a"), await sim.robot("b")
    panel = await sim.control()
    await panel.subscribe()
    for i in range(5):
        await a.send("b", i)
    await sim.step()
    first = await next_of(panel, "tick")
    await panel.request("reset")
    await a.send("b", "after")  # one message after the reset, within tick 2
    await sim.step()
    second = await next_of(panel, "tick")
    assert (first["sent"], first["delivered"], first["robots"]) == (
        5,
        5,
        {"a": [5, 0, 0], "b": [0, 5, 0]},
    )
    assert (second["tick"], second["sent"], second["delivered"], second["robots"]) == (
        2,
        1,
        1,
        {"a": [1, 0, 0], "b": [0, 1, 0]},
    )


async def test_a_robot_registered_again_under_a_removed_name_counts_from_zero(
    sim: Sim,
) -> None:
    a, _b = await sim.robot("a"), await sim.robot("b")
    panel = await sim.control()
    await panel.subscribe()
    for i in range(5):
        await a.send("b", i)
    await sim.step()
    await next_of(panel, "tick")
    del sim.robots["a"]
    await panel.remove_robot("a")  # kicks a's connection
    async with sim.server_robot("a") as again:
        await again.send("b", "new a")
        await again.ping()  # the send was handled
        await sim.step()
    tick = await next_of(panel, "tick")
    assert tick["robots"] == {"a": [1, 0, 0], "b": [0, 1, 0]}


async def test_the_hub_keeps_rows_for_registered_robots_only(sim: Sim) -> None:
    # Was one baseline row for every name ever seen: 5,001 rows with 1 robot registered.
    panel = await sim.control()
    await panel.subscribe()
    a = await sim.robot("a")
    for index in range(20):
        async with sim.server_robot(f"r{index}") as robot:
            await robot.broadcast("hello")
            await robot.ping()
            await sim.step()  # r<index> has a row in this tick
            await next_of(panel, "tick")
        await panel.remove_robot(f"r{index}")
    await sim.step()
    await next_of(panel, "tick")
    await a.ping()
    assert len(sim.server.events._robot_last) <= len(await panel.list_robots())
