"""What a step marker promises (protocol/robot.md): once a robot has read the marker for
tick t, every later deliver has received_tick >= t; and every copy that was due by t
when tick t began came before it."""

from __future__ import annotations

import asyncio

from commserver.protocol import robot as frames
from tests.server.harness import WAIT, Sim

# (delay set before the send, whether the send happens after that tick's marker)
PLAN = [(1, False), (0, True), (2, False), (0, True), (0, False), (1, True), (0, True)]


async def test_after_the_marker_for_t_every_deliver_has_received_tick_at_least_t(
    sim: Sim,
) -> None:
    a = await sim.robot("a", step_markers=False)
    b = await sim.robot("b")
    panel = await sim.control()
    env = await sim.environment()
    sent: list[tuple[int, int]] = []  # (sent tick, received tick) of each copy
    for index, (delay, after_marker) in enumerate(PLAN):
        tick = index + 1
        if not after_marker:  # sent before tick `tick` begins
            await panel.set_delay(delay)
            await a.send("b", index)
            await a.ping()
            sent.append((tick - 1, tick - 1 + delay))
        await asyncio.wait_for(env.tick(tick), WAIT)
        if after_marker:  # sent during tick `tick`, once b has seen its marker
            await panel.set_delay(delay)
            await a.send("b", index)
            await a.ping()
            sent.append((tick, tick + delay))
    last = len(PLAN) + 3
    await asyncio.wait_for(env.tick(last), WAIT)  # every copy is due by now
    events: list[frames.Deliver | frames.Tick] = []
    while not events or events[-1] != frames.Tick(tick=last):
        events.append(await asyncio.wait_for(b.receive(), WAIT))
    marker = 0
    for event in events:
        if isinstance(event, frames.Tick):
            marker = event.tick
        else:
            assert event.received_tick >= marker, (event, marker)
    # every copy due by t when tick t began arrived before the marker for t
    for sent_tick, received_tick in sent:
        due_by = max(received_tick, sent_tick + 1)
        position = next(
            i for i, e in enumerate(events) if isinstance(e, frames.Tick) and e.tick >= due_by
        )
        before = [e for e in events[:position] if isinstance(e, frames.Deliver)]
        assert (sent_tick, received_tick) in {(d.sent_tick, d.received_tick) for d in before}
    assert len([e for e in events if isinstance(e, frames.Deliver)]) == len(PLAN)
    # and a delay-0 copy sent during tick t does come after t's marker, stamped t
    late = [e for e in events if isinstance(e, frames.Deliver) and e.content == 1]
    assert (late[0].sent_tick, late[0].received_tick) == (2, 2)
    assert events.index(late[0]) > events.index(frames.Tick(tick=2))
