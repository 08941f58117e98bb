from __future__ import annotations

from tests.server.harness import Sim, senders


async def test_broadcast_reaches_the_others(sim: Sim) -> None:
    a = await sim.robot("a")
    await sim.robot("b")
    await sim.robot("c")
    await a.broadcast("hello")
    got = await sim.step()
    assert {n: senders(d) for n, d in got.items()} == {"a": [], "b": ["a"], "c": ["a"]}
