"""Example (c): a Cyclone DDS publisher and subscriber in two namespaces discover each
other by multicast over the radio, and the subscriber's sample rate follows the loss."""

from __future__ import annotations

import math
import subprocess
import sys
from collections.abc import Iterator
from pathlib import Path

import pytest

from commserver.client import ControlClient
from commserver.tools.process import ServerProcess
from tests.bridge.conftest import Net, read_line, stop

pytest.importorskip("cyclonedds", reason="cyclonedds (pip install 'commserver[net]')")

PEER = Path(__file__).resolve().parents[2] / "examples" / "ip_mode" / "dds_peer.py"
SAMPLES = 300  # per phase, 2 ms apart


@pytest.fixture
def peers(net: Net) -> Iterator[tuple[subprocess.Popen[str], subprocess.Popen[str]]]:
    """The subscriber in r2 and the publisher in r1, once the publisher has matched."""
    sub = subprocess.Popen(
        net.exec("r2", sys.executable, str(PEER), "sub"), stdout=subprocess.PIPE, text=True
    )
    pub = subprocess.Popen(
        net.exec("r1", sys.executable, str(PEER), "pub"),
        stdin=subprocess.PIPE,
        stdout=subprocess.PIPE,
        text=True,
    )
    try:
        read_line(pub, "matched")
        yield pub, sub
    finally:
        if pub.stdin is not None:
            pub.stdin.close()
        stop(pub)
        stop(sub)


def phase(pub: subprocess.Popen[str], sub: subprocess.Popen[str], number: int) -> tuple[int, float]:
    """Publish one phase; the samples the subscriber got and the seconds it took."""
    assert pub.stdin is not None
    pub.stdin.write(f"go {number} {SAMPLES}\n")
    pub.stdin.flush()
    seconds = float(read_line(pub, f"done {number}").split()[2])
    received = int(read_line(sub, f"phase {number}").split()[2])
    return received, seconds


async def test_dds_sample_rate_follows_the_loss(
    peers: tuple[subprocess.Popen[str], subprocess.Popen[str]], server: ServerProcess
) -> None:
    pub, sub = peers
    async with ControlClient(port=server.ports["control"]) as panel:
        got = {}
        for number, prob in enumerate((100, 50, 75), start=1):
            await panel.set_delivery_prob(prob)
            got[prob] = phase(pub, sub, number)
    for prob, (received, seconds) in got.items():
        p = prob / 100
        print(f"delivery prob {prob}: {received}/{SAMPLES} samples, {received / seconds:.0f}/s")
        # Best effort: each sample is one RTPS packet, one copy on the radio, delivered
        # with probability p.  4 binomial sigma: a correct run misses with p < 1e-4.
        assert abs(received / SAMPLES - p) <= 4 * math.sqrt(p * (1 - p) / SAMPLES), (prob, received)
