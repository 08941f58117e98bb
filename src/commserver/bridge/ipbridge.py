"""The IP bridge: each robot's TUN on one side, its robot-endpoint connection on the
other (so every radio model, the medium, the trace, the panel and metrics apply).

Out: each packet the robot's kernel writes to its TUN is routed by ``packets.route``
and sent as that robot's ``send`` (content: the packet's bytes, byte for byte); IGMP
and MLD reports become ``join``/``leave``.  In: each delivered copy is written into the
receiver's TUN, where its kernel takes it as if it came off a wire.
"""

from __future__ import annotations

import asyncio
import os
from collections import Counter
from dataclasses import dataclass, field

from commserver.client import RobotClient
from commserver.exceptions import ServerReplyError
from commserver.protocol import robot as frames

from . import pump
from .packets import Addressing, route

READ_BURST = 256  # packets read off one TUN before yielding to the loop


@dataclass
class Port:
    """One robot's side of the bridge: its TUN descriptor, connection and counts."""

    robot: str
    fd: int
    client: RobotClient
    addressing: Addressing
    counts: Counter[str] = field(default_factory=Counter)
    groups: set[str] = field(default_factory=set)

    async def outbound(self) -> None:
        """TUN -> radio, until cancelled or the connection closes."""
        loop = asyncio.get_running_loop()
        while True:
            readable = loop.create_future()
            loop.add_reader(self.fd, readable.set_result, None)
            try:
                await readable
            finally:
                loop.remove_reader(self.fd)
            for packet in self._read_burst():
                await self._send(packet)

    def _read_burst(self) -> list[bytes]:
        packets = []
        for _ in range(READ_BURST):
            try:
                packets.append(os.read(self.fd, 65536))
            except BlockingIOError:
                break
        self.counts["read"] += len(packets)
        return packets

    async def _send(self, packet: bytes) -> None:
        where = route(packet, self.addressing)
        if where.kind == "p2p":
            await self.client.send(where.target, packet)
        elif where.kind == "broadcast":
            await self.client.broadcast(packet)
        elif where.kind == "multicast":
            await self.client.multicast(where.target, packet)
        elif where.kind == "membership":
            await self._membership(where.joins, where.leaves)
            self.counts["membership_reports"] += 1
            return
        else:
            self.counts[f"dropped.{where.target}"] += 1
            return
        self.counts[f"sent.{where.kind}"] += 1

    async def _membership(self, joins: tuple[str, ...], leaves: tuple[str, ...]) -> None:
        # A report repeats (robustness): only a change costs a round trip.
        try:
            for group in joins:
                if group not in self.groups:
                    await self.client.join(group)
                    self.groups.add(group)
            for group in leaves:
                if group in self.groups:
                    await self.client.leave(group)
                    self.groups.discard(group)
        except ServerReplyError as exc:
            if exc.code == "connection_closed":
                raise
            self.counts[f"refused.{exc.code}"] += 1  # too_many_groups: the rest still flows

    async def inbound(self) -> None:
        """Radio -> TUN, until the connection closes."""
        while True:
            try:
                event = await self.client.receive()
            except ServerReplyError as exc:
                if exc.code == "connection_closed":
                    raise
                self.counts[f"refused.{exc.code}"] += 1  # a non-fatal error: counted, go on
                continue
            if isinstance(event, frames.Deliver):
                self._write(event.content)

    def _write(self, content: object) -> None:
        if not isinstance(content, bytes):
            self.counts["dropped.not_a_packet"] += 1  # a robot of another program sent it
            return
        try:
            os.write(self.fd, content)
        except BlockingIOError:
            self.counts["dropped.tun_full"] += 1
        except OSError:
            self.counts["dropped.tun_refused"] += 1  # the kernel's word: not a valid packet
        else:
            self.counts["delivered"] += 1


async def connect_ports(
    fds: dict[str, int],
    addressing: Addressing,
    *,
    host: str | None,
    port: int | None,
    token: str | None,
    world: str | None,
) -> list[Port]:
    """One robot-endpoint connection per robot (closed again if any of them is refused)."""
    ports: list[Port] = []
    try:
        for robot, fd in fds.items():
            client = RobotClient(robot, host=host, port=port, token=token, world=world)
            await client.connect()
            ports.append(Port(robot, fd, client, addressing))
    except BaseException:
        for opened in ports:
            await opened.client.close()
        raise
    return ports


async def run(ports: list[Port], stop: asyncio.Event) -> str:
    """Pump every port until ``stop`` is set or a connection ends; what ended it."""
    return await pump.run(ports, stop, closing=lambda: None)
