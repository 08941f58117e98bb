"""Example (d): two pymavlink endpoints exchange HEARTBEATs through the UDP bridge;
the radio's loss shows in MAVLink's own sequence numbers."""

from __future__ import annotations

import asyncio
import math
import socket
from collections.abc import Callable, Iterator
from typing import Any

import pytest

from commserver.client import ControlClient
from commserver.tools.process import ServerProcess

mavlink2 = pytest.importorskip(
    "pymavlink.dialects.v20.common", reason="pymavlink (pip install 'commserver[net]')"
)

HEARTBEATS = 300
MARKER_MODE = 999  # custom_mode of the heartbeat that ends a batch


@pytest.fixture
def apps() -> Iterator[dict[str, socket.socket]]:
    """The two applications' sockets, on loopback."""
    sockets = {
        name: socket.socket(socket.AF_INET, socket.SOCK_DGRAM) for name in ("vehicle", "gcs")
    }
    for sock in sockets.values():
        sock.bind(("127.0.0.1", 0))
        sock.settimeout(10)
    yield sockets
    for sock in sockets.values():
        sock.close()


def heartbeat(mav: Any, custom_mode: int = 0) -> bytes:
    message = mav.heartbeat_encode(
        mavlink2.MAV_TYPE_QUADROTOR,
        mavlink2.MAV_AUTOPILOT_GENERIC,
        0,
        custom_mode,
        mavlink2.MAV_STATE_ACTIVE,
    )
    packed: bytes = message.pack(mav)
    mav.seq = (mav.seq + 1) % 256  # what MAVLink.send does after packing
    return packed


CHUNK = 20  # heartbeats in flight at most: no socket buffer on the way can overflow


class Gcs:
    """The ground station's side: its socket and the sequence numbers it read."""

    def __init__(self, sock: socket.socket) -> None:
        self.sock, self.parser, self.seqs = sock, mavlink2.MAVLink(None), list[int]()
        self.marker: int | None = None
        self.source = 0

    def read(self, *, block: bool) -> None:
        """Read what has arrived (``block``: until the marker)."""
        self.sock.setblocking(block)
        self.sock.settimeout(10 if block else 0)
        while self.marker is None:
            try:
                data, (_, self.source) = self.sock.recvfrom(4096)
            except BlockingIOError:
                return
            for message in self.parser.parse_buffer(data) or []:
                assert (message.get_type(), message.get_srcSystem()) == ("HEARTBEAT", 1)
                if message.custom_mode == MARKER_MODE:
                    self.marker = message.get_seq()
                else:
                    self.seqs.append(message.get_seq())


async def batch(
    panel: ControlClient, vehicle: socket.socket, gcs: Gcs, to: tuple[str, int], mav: Any
) -> Gcs:
    """HEARTBEATS heartbeats, CHUNK at a time (each chunk taken by the server before the
    next), then the marker at delivery probability 100; what the GCS read."""
    sent = (await panel.get_robot("vehicle"))["sent"]
    for _ in range(HEARTBEATS // CHUNK):
        for _ in range(CHUNK):
            vehicle.sendto(heartbeat(mav), to)
        sent += CHUNK
        await until_accepted(panel, "vehicle", sent)
        gcs.read(block=False)
    prob = await panel.get_robot_delivery_prob("vehicle", "gcs")
    await panel.set_robot_delivery_prob("vehicle", "gcs", 100)  # the marker must arrive
    vehicle.sendto(heartbeat(mav, MARKER_MODE), to)
    gcs.read(block=True)
    await panel.set_robot_delivery_prob("vehicle", "gcs", prob)
    return gcs


async def until_accepted(panel: ControlClient, robot: str, sent: int) -> None:
    """Wait until the server has taken ``sent`` messages from ``robot`` (the bridge
    forwards asynchronously: a parameter changed before would apply to some of them)."""
    while (await panel.get_robot(robot))["sent"] < sent:  # noqa: ASYNC110 - no event for it
        await asyncio.sleep(0.01)  # the server's own count, polled: bounded by the test timeout


def lost(seqs: list[int], marker: int) -> int:
    """Gaps in MAVLink's 8-bit sequence, from the batch's first heartbeat to the marker."""
    return sum(
        (b - a - 1) % 256
        for a, b in zip([(marker - HEARTBEATS - 1) % 256, *seqs], [*seqs, marker], strict=True)
    )


async def test_heartbeats_through_the_udp_bridge(
    server: ServerProcess,
    udp_bridge: Callable[[str], dict[str, dict[str, int]]],
    apps: dict[str, socket.socket],
) -> None:
    vehicle, gcs = apps["vehicle"], apps["gcs"]
    ports = udp_bridge(
        f'[robots.vehicle]\napp = "127.0.0.1:{vehicle.getsockname()[1]}"\n'
        f'[robots.gcs]\napp = "127.0.0.1:{gcs.getsockname()[1]}"\n'
    )
    to_gcs = ("127.0.0.1", ports["vehicle"]["gcs"])
    mav = mavlink2.MAVLink(None, srcSystem=1, srcComponent=1)
    async with ControlClient(port=server.ports["control"]) as panel:
        clean = await batch(panel, vehicle, Gcs(gcs), to_gcs, mav)
        assert clean.marker is not None
        assert (lost(clean.seqs, clean.marker), len(clean.seqs)) == (0, HEARTBEATS)
        assert clean.source == ports["gcs"]["vehicle"]  # from the gcs's port for the vehicle
        # The gcs answers to where the copy came from: it reaches the vehicle.
        gcs.sendto(heartbeat(mavlink2.MAVLink(None, srcSystem=255)), ("127.0.0.1", clean.source))
        data, back = vehicle.recvfrom(4096)
        assert back[1] == ports["vehicle"]["gcs"]
        assert mavlink2.MAVLink(None).parse_buffer(data)
        await panel.set_robot_delivery_prob("vehicle", "gcs", 50)
        lossy = await batch(panel, vehicle, Gcs(gcs), to_gcs, mav)
    assert lossy.marker is not None
    # Each heartbeat is lost with probability 0.5; 4 binomial sigma (a correct run
    # misses the bound with probability below 1e-4).
    missing = lost(lossy.seqs, lossy.marker)
    assert abs(missing / HEARTBEATS - 0.5) <= 4 * math.sqrt(0.25 / HEARTBEATS), lossy.seqs
    assert missing + len(lossy.seqs) == HEARTBEATS
