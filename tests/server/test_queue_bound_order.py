"""Issue 23 item 8: where the receiver's queue bound (``--queue-limit``) makes
deliveries depend on the order frames reached the server, exactly as
docs/reproducibility.md states it.

Without the medium's tick boundary a copy meets the bound when its message is
handled, so of two copies sent in one tick to a receiver with room for one, the first
to arrive wins.  With the boundary on (here: receive capacity, set far above what the
test sends, so it drops nothing) the bound is met at the tick boundary in the order
(tick, sender, seq, receiver), and arrival order no longer matters.
"""

from __future__ import annotations

import pytest

from tests.server.harness import running


async def deliveries(first: str, boundary: bool) -> list[object]:
    """a and b each send c one message in tick 0, ``first`` reaching the server first;
    c's queue has room for one.  What c gets."""
    async with running(queue_limit=1) as sim:
        robots = {name: await sim.robot(name) for name in ("a", "b", "c")}
        panel = await sim.control()
        await panel.set_delay(1)  # the copies wait in c's queue until tick 1
        if boundary:
            await panel.request("set_rx_capacity", params={"rx_bits_per_tick": 1_000_000})
        second = "b" if first == "a" else "a"
        for name in (first, second):
            await robots[name].send("c", f"from {name}")
            await robots[name].ping()  # handled before the other robot's frame is sent
        # Due at tick 1, or at 2 with the boundary (the message leaves at tick 1).
        got = [d.content for _ in range(2) for d in (await sim.step())["c"]]
        stats = await panel.stats()
    assert stats["copies"]["dropped"] == {"queue_full": 1}
    return got


@pytest.mark.parametrize("first", ["a", "b"])
async def test_without_the_boundary_the_first_copy_to_arrive_gets_the_room(first: str) -> None:
    assert await deliveries(first, boundary=False) == [f"from {first}"]


@pytest.mark.parametrize("first", ["a", "b"])
async def test_with_the_boundary_the_keyed_order_decides_whatever_arrived_first(
    first: str,
) -> None:
    assert await deliveries(first, boundary=True) == ["from a"]
