"""A multicast join the server refuses is counted, and the robot's other traffic flows."""

from __future__ import annotations

import asyncio
import json
import subprocess
import sys
from typing import Any

import pytest

from commserver.client import ControlClient
from commserver.tools.process import ServerProcess
from tests.bridge.conftest import Net, read_line, stop
from tests.bridge.test_ping import ping_loss

JOIN = """
import socket, struct, sys
s = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
s.setsockopt(socket.IPPROTO_IP, socket.IP_ADD_MEMBERSHIP, struct.pack("4s4s",
             socket.inet_aton("239.1.2.3"), socket.inet_aton(sys.argv[1])))
s.sendto(b"to the group", ("239.1.2.3", 9))
print("joined", flush=True)
sys.stdin.read()  # a member until the test closes stdin
"""


def refused(stats: dict[str, Any]) -> int:
    """The server's count of joins refused with too_many_groups."""
    return int(stats["server"]["counters"].get("errors.too_many_groups", 0))


@pytest.mark.parametrize("server", [("--max-groups-per-robot", "0")], indirect=True)
async def test_a_refused_join_is_counted_and_traffic_flows(net: Net, server: ServerProcess) -> None:
    joiner = subprocess.Popen(  # noqa: ASYNC220 - started once, its pipe read by read_line
        net.exec("r1", sys.executable, "-c", JOIN, net.addresses["r1"]),
        stdin=subprocess.PIPE, stdout=subprocess.PIPE, text=True,
    )  # fmt: skip
    try:
        read_line(joiner, "joined")
        async with ControlClient(port=server.ports["control"]) as panel:
            while refused(await panel.stats()) < 1:  # noqa: ASYNC110 - no event for it
                await asyncio.sleep(0.02)  # the server's own count, polled (the report's timer)
        assert ping_loss(net, 20) == 0.0
        counts = json.loads(net.finish().split("counts ", 1)[1])
    finally:
        if joiner.stdin is not None:
            joiner.stdin.close()
        stop(joiner)
    assert counts["r1"]["refused.too_many_groups"] >= 1, counts
    assert counts["r1"]["sent.multicast"] >= 1, counts  # the datagram to the group still went
