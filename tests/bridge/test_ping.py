"""Example (a): ping across two robots' namespaces: 0 % loss, then the loss the delivery
probability gives, then 100 % out of range."""

from __future__ import annotations

import math
import re
import time

from commserver.client import ControlClient, EnvironmentClient
from commserver.tools.process import ServerProcess
from tests.bridge.conftest import CLOCK, Net

PINGS = 200


def ping_loss(net: Net, count: int = PINGS) -> float:
    """ping's own loss fraction, r1 -> r2 (-i 0.005: 200 pings in about 1 s)."""
    done = net.run(
        "r1", "ping", "-q", "-n", "-c", str(count), "-i", "0.005", "-W", "1", net.addresses["r2"]
    )
    found = re.search(r"([\d.]+)% packet loss", done.stdout)
    assert found, done.stdout + done.stderr
    return float(found.group(1)) / 100


def four_sigma(p: float, n: int) -> float:
    """4 binomial standard deviations of a fraction: a bound a correct run misses with
    probability below 1e-4."""
    return 4 * math.sqrt(p * (1 - p) / n)


async def test_ping_loss_follows_the_radio(net: Net, server: ServerProcess) -> None:
    assert ping_loss(net) == 0.0
    async with ControlClient(port=server.ports["control"]) as panel:
        await panel.set_delivery_prob(50)
        # A ping and its reply are two copies, each delivered with probability 0.5:
        # a round trip succeeds with 0.25, so ping reports 75 % loss.
        loss = ping_loss(net)
        print(f"ping loss at delivery prob 50: {loss:.1%} of {PINGS}")
        assert abs(loss - 0.75) <= four_sigma(0.75, PINGS), loss
        await panel.set_delivery_prob(0)
        assert ping_loss(net, 20) == 1.0
        await panel.set_delivery_prob(100)
        assert ping_loss(net, 20) == 0.0  # the radio again, not the namespaces, decided
        await panel.set_range(10)
        async with EnvironmentClient(port=server.ports["environment"]) as environment:
            await environment.update(distances=[["r1", "r2", 1000.0]])
        assert ping_loss(net, 20) == 1.0


def ping_rtt(net: Net, count: int = 20) -> tuple[float, float]:
    """ping's min and avg round trip, in ms."""
    done = net.run("r1", "ping", "-q", "-n", "-c", str(count), "-i", "0.05", net.addresses["r2"])
    found = re.search(r"= ([\d.]+)/([\d.]+)/", done.stdout)
    assert found, done.stdout + done.stderr
    return float(found.group(1)), float(found.group(2))


async def test_a_delay_in_ticks_is_that_many_clock_periods(net: Net, server: ServerProcess) -> None:
    delay, clock_ms = 5, float(CLOCK) * 1000
    async with ControlClient(port=server.ports["control"]) as panel:
        await panel.set_delay(delay)
        start, began = (await panel.get_system())["tick"], time.monotonic()
        fastest, average = ping_rtt(net)
        tick_ms = (time.monotonic() - began) * 1000 / ((await panel.get_system())["tick"] - start)
    # Each way waits `delay` ticks, counted from somewhere inside the tick it was sent
    # in: between delay - 1 and delay tick periods; a period is the clock's seconds at
    # least (plus the tick's own work: measured here as tick_ms).
    assert fastest >= 2 * (delay - 1) * clock_ms, fastest
    assert average <= 2 * (delay + 1) * tick_ms, (average, tick_ms)
