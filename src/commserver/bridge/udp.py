"""The UDP bridge: robots' UDP applications over the radio, no root, any OS.

Each robot has an application at a UDP address (config) and, on loopback, one local
port standing for "broadcast" and one per peer, the way MAVLink routers expose
endpoints.  A datagram the application sends to its broadcast port is that robot's
broadcast; to its port for peer P, a point-to-point send to P.  Each copy delivered to
the robot is sent to its application *from* its port for the sender, so the
application sees who sent it (and a reply to that address goes back to the sender).
Only loopback addresses are accepted: nothing leaves the machine.

Config (TOML)::

    base_port = 0            # 0: any free ports; else robot i's ports from base + i * n
    [robots.vehicle]
    app = "127.0.0.1:14550"
    [robots.gcs]
    app = "127.0.0.1:14551"
"""

from __future__ import annotations

import asyncio
import functools
import ipaddress
import socket
import tomllib
from collections import Counter
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from commserver.client import RobotClient
from commserver.exceptions import ServerReplyError
from commserver.protocol import robot as frames

from . import pump
from .plan import ROBOT_RULE, PlanError

BROADCAST = "broadcast"
LOOPBACK = "127.0.0.1"
OUTGOING_LIMIT = 10_000  # datagrams waiting for the server, per robot, before drops
RECEIVE_BUFFER = 1 << 20  # bytes asked for each local port (the kernel caps it)


@dataclass(frozen=True, slots=True)
class UdpConfig:
    """Robot -> its application's (host, port); robots in the file's order."""

    apps: dict[str, tuple[str, int]]
    base_port: int = 0


def load_config(path: Path) -> UdpConfig:
    """Read and check a UDP bridge config (PlanError names what is wrong)."""
    try:
        raw = tomllib.loads(path.read_text())
    except (OSError, tomllib.TOMLDecodeError) as exc:
        raise PlanError(f"{path}: {exc}") from None
    return parse_config(raw, str(path))


def parse_config(raw: dict[str, Any], where: str = "config") -> UdpConfig:
    """The checked config of a parsed TOML table."""
    unknown = set(raw) - {"robots", "base_port"}
    if unknown:
        raise PlanError(f"{where}: unknown key(s) {', '.join(sorted(unknown))} (robots, base_port)")
    robots = raw.get("robots")
    if not isinstance(robots, dict) or len(robots) < 2:
        raise PlanError(f"{where}: [robots.NAME] tables for two robots at least")
    apps = {name: _app_address(name, entry, where) for name, entry in robots.items()}
    base = raw.get("base_port", 0)
    span = len(apps) * len(apps)
    if (
        not isinstance(base, int)
        or isinstance(base, bool)
        or not (base == 0 or 1024 <= base <= 65535 - span)
    ):
        raise PlanError(f"{where}: base_port {base!r}: 0 (any) or 1024-{65535 - span}")
    return UdpConfig(apps, base)


def _app_address(name: str, entry: object, where: str) -> tuple[str, int]:
    if not ROBOT_RULE.fullmatch(name) or name == BROADCAST:
        raise PlanError(f"{where}: robot name {name!r}: 1-64 characters of A-Z a-z 0-9 _ . -")
    app = entry.get("app") if isinstance(entry, dict) else None
    host, _, port = app.rpartition(":") if isinstance(app, str) else ("", "", "")
    try:
        address, number = ipaddress.ip_address(host.strip("[]")), int(port)
    except ValueError:
        raise PlanError(
            f"{where}: robots.{name}.app {app!r}: HOST:PORT, e.g. 127.0.0.1:14550"
        ) from None
    if not address.is_loopback or not 1 <= number <= 65535:
        raise PlanError(
            f"{where}: robots.{name}.app {app!r}: a loopback address and a port 1-65535"
        )
    return str(address), number


class _Endpoint(asyncio.DatagramProtocol):
    """One local port: what arrives is ``robot``'s send to ``to``."""

    def __init__(self, bridge: RobotSide, to: str) -> None:
        self.bridge, self.to = bridge, to
        self.transport: asyncio.DatagramTransport | None = None

    def connection_made(self, transport: asyncio.BaseTransport) -> None:
        assert isinstance(transport, asyncio.DatagramTransport)
        self.transport = transport

    def datagram_received(self, data: bytes, addr: tuple[str | Any, int]) -> None:
        try:
            self.bridge.outgoing.put_nowait((self.to, data))
        except asyncio.QueueFull:
            self.bridge.counts["dropped.queue_full"] += 1  # the server is not keeping up

    def error_received(self, exc: Exception) -> None:
        self.bridge.counts["udp_errors"] += 1  # e.g. the application's port is closed


@dataclass
class RobotSide:
    """One robot: its connection, its local ports, what waits to be sent."""

    robot: str
    app: tuple[str, int]
    client: RobotClient
    endpoints: dict[str, _Endpoint] = field(default_factory=dict)  # BROADCAST or peer
    outgoing: asyncio.Queue[tuple[str, bytes]] = field(
        default_factory=lambda: asyncio.Queue(OUTGOING_LIMIT)
    )
    counts: Counter[str] = field(default_factory=Counter)

    def ports(self) -> dict[str, int]:
        out = {}
        for to, endpoint in self.endpoints.items():
            assert endpoint.transport is not None
            out[to] = endpoint.transport.get_extra_info("sockname")[1]
        return out

    async def outbound(self) -> None:
        while True:
            to, data = await self.outgoing.get()
            await self.client.send(to, data)
            self.counts[f"sent.{'broadcast' if to == BROADCAST else 'p2p'}"] += 1

    async def inbound(self) -> None:
        while True:
            try:
                event = await self.client.receive()
            except ServerReplyError as exc:
                if exc.code == "connection_closed":
                    raise
                self.counts[f"refused.{exc.code}"] += 1
                continue
            if not isinstance(event, frames.Deliver):
                continue
            endpoint = self.endpoints.get(event.from_)
            if (
                endpoint is None
                or endpoint.transport is None
                or not isinstance(event.content, bytes)
            ):
                self.counts["dropped.not_a_datagram"] += 1  # not from a bridged peer
                continue
            endpoint.transport.sendto(event.content, self.app)
            self.counts["delivered"] += 1


async def open_bridge(
    config: UdpConfig, *, host: str | None, port: int | None, token: str | None, world: str | None
) -> list[RobotSide]:
    """Register each robot and bind its ports on loopback."""
    loop = asyncio.get_running_loop()
    names = list(config.apps)
    sides: list[RobotSide] = []
    try:
        for i, robot in enumerate(names):
            client = RobotClient(robot, host=host, port=port, token=token, world=world)
            await client.connect()
            side = RobotSide(robot, config.apps[robot], client)
            sides.append(side)
            for j, to in enumerate([BROADCAST, *(n for n in names if n != robot)]):
                local = config.base_port + i * len(names) + j if config.base_port else 0
                transport, endpoint = await loop.create_datagram_endpoint(
                    functools.partial(_Endpoint, side, to), local_addr=(LOOPBACK, local)
                )
                endpoint.transport = transport  # connection_made may not have run yet
                # A burst from the application waits here while the server is busy.
                transport.get_extra_info("socket").setsockopt(
                    socket.SOL_SOCKET, socket.SO_RCVBUF, RECEIVE_BUFFER
                )
                side.endpoints[to] = endpoint
    except BaseException:
        close(sides)
        raise
    return sides


def close(sides: list[RobotSide]) -> None:
    for side in sides:
        for endpoint in side.endpoints.values():
            if endpoint.transport is not None:
                endpoint.transport.close()


async def run(sides: list[RobotSide], stop: asyncio.Event) -> str:
    """Pump until ``stop`` is set or a connection ends; what ended it."""
    return await pump.run(sides, stop, closing=lambda: close(sides))
