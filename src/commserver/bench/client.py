"""Workload 8: how fast the Python ``RobotClient`` receives, against the lean peer.

Users' robots are Python processes too.  One lean sender streams p2p messages (the
same window as workload 1) to one receiver, which is either the benchmark's lean peer
(it counts frames and decodes nothing) or a ``RobotClient`` whose consumer awaits
``receive()`` for every delivery, each one decoded into a ``Deliver``.  Both receive
from the same server in the same run, alternating.
"""

from __future__ import annotations

import asyncio
import time

from commserver.bench.peers import Counting, Peer, windowed
from commserver.bench.targets import Row, Target, Targets
from commserver.bench.workloads import Sizes
from commserver.client.robot import RobotClient


class Consumer(Counting):
    """A RobotClient and the task that receives every delivery from it."""

    def __init__(self, client: RobotClient, total: int) -> None:
        super().__init__()
        self.client = client
        self.task = asyncio.create_task(self._consume(total))

    async def _consume(self, total: int) -> None:
        while self.count < total:
            await self.client.receive()
            self.count += 1
            self.changed.set()


async def stream(target: Target, sizes: Sizes, python_client: bool) -> float:
    """Deliveries per second into one receiver (lean peer or RobotClient)."""
    total = 5 * sizes.p2p_messages
    name = "crobot" if python_client else "cpeer"
    sender = await Peer(f"{name}_sender").connect(target.robot_port)
    receiver: Consumer | Peer
    if python_client:
        receiver = Consumer(await RobotClient(name, port=target.robot_port).connect(), total)
    else:
        receiver = await Peer(name).connect(target.robot_port)
    start = time.perf_counter()
    await windowed(sender, receiver, name, total, sizes.window)
    elapsed = time.perf_counter() - start
    await sender.close()
    if isinstance(receiver, Consumer):
        await receiver.client.close()
    else:
        await receiver.close()
    return total / elapsed


async def client_rows(t: Targets, sizes: Sizes) -> list[Row]:
    """Best of ``repeats`` alternating runs of each receiver on this build's server."""
    best = {False: 0.0, True: 0.0}
    for _ in range(sizes.repeats):
        for python_client in (False, True):
            rate = await stream(t.server, sizes, python_client)
            best[python_client] = max(best[python_client], rate)
    workload = "8 client, 1 p2p stream"
    return [
        Row(workload, "lean peer deliveries/s", best[False], None),
        Row(workload, "RobotClient deliveries/s", best[True], None),
        Row(workload, "RobotClient / lean peer", best[True] / best[False], None, ">= 0.8"),
    ]
