"""Example (b): iperf3 UDP between two namespaces, its throughput held to the medium's
``bandwidth`` (at 10 ms ticks, ``tx_bits_per_tick`` 5,000 is 500 kbit/s)."""

from __future__ import annotations

import json
import shutil
import subprocess
import time
from collections.abc import Iterator
from typing import Any

import pytest

from commserver.client import ControlClient
from commserver.tools.process import ServerProcess
from tests.bridge.conftest import CLOCK, Net, read_line, stop

pytestmark = pytest.mark.skipif(
    shutil.which("iperf3") is None, reason="iperf3 (Debian: apt-get install -y iperf3)"
)

OFFERED = 1_500_000  # bits/s of UDP payload iperf3 sends
LENGTH = 1000  # bytes of payload per datagram; the radio carries 1028 (IP + UDP headers)
TX_BITS_PER_TICK = 5000


@pytest.fixture
def iperf3_server(net: Net) -> Iterator[None]:
    """``iperf3 -s`` in r2's namespace, for one test at a time (``-1``)."""
    process = subprocess.Popen(
        net.exec("r2", "iperf3", "-s", "-1", "--forceflush", "-B", net.addresses["r2"]),
        stdout=subprocess.PIPE,
        text=True,
    )
    try:
        read_line(process, "listening")
        yield
    finally:
        stop(process)


def udp_run(net: Net, seconds: int = 2) -> dict[str, Any]:
    """iperf3's own summary of what r2 received from r1."""
    done = net.run(
        "r1", "iperf3", "-u", "-c", net.addresses["r2"], "-b", str(OFFERED), "-l", str(LENGTH),
        "-t", str(seconds), "-J",
    )  # fmt: skip
    assert done.returncode == 0, done.stdout + done.stderr
    received: dict[str, Any] = json.loads(done.stdout)["end"]["sum_received"]
    return received


@pytest.mark.usefixtures("iperf3_server")
async def test_udp_throughput_is_the_mediums_bandwidth(net: Net, server: ServerProcess) -> None:
    nominal = TX_BITS_PER_TICK / float(CLOCK) * LENGTH / (LENGTH + 28)  # payload bits/s
    async with ControlClient(port=server.ports["control"]) as panel:
        await panel.request(
            "set_bandwidth", params={"tx_bits_per_tick": TX_BITS_PER_TICK, "queue_messages": 32}
        )
        before, began = (await panel.get_system())["tick"], time.monotonic()
        received = udp_run(net)
        ticks = (await panel.get_system())["tick"] - before
        ticks_per_second = ticks / (time.monotonic() - began)
    throughput = received["bytes"] * 8 / received["seconds"]
    carried = TX_BITS_PER_TICK * ticks_per_second * LENGTH / (LENGTH + 28)
    print(
        f"iperf3: {throughput / 1e3:.0f} kbit/s received; nominal {nominal / 1e3:.0f}, at the "
        f"ticks' real rate {carried / 1e3:.0f}; offered {OFFERED / 1e3:.0f}"
    )
    # The hard bound is a count, not a rate: r2 cannot have received more payload than the
    # medium carried in the ticks that passed while iperf3 ran (its queue starts empty).
    capacity_bytes = ticks * TX_BITS_PER_TICK / 8 * LENGTH / (LENGTH + 28)
    assert received["bytes"] <= capacity_bytes, (received, ticks)
    # And the medium, not the sender, set the pace: near what the ticks carried at the rate
    # they really ran (a tick is 10 ms plus its own work, more on a loaded machine), at
    # least 60 % of it since iperf3's seconds include its start and end when no datagram
    # flows and the tick rate is an average over a longer window; far below the offer.
    assert throughput >= 0.6 * carried, (throughput, carried, received)
    assert throughput < 0.5 * OFFERED
