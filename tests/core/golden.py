"""A seeded v1 scenario exercising every thesis feature, recorded as a fixture.

Broadcast (a full scan and the range index), p2p, multicast, system and robot range,
system and pair delay, system and pair probability (each alone and averaged), links and
capabilities switched off and on, disconnect and resume, and removal.  The v1 run of this
scenario is stored in ``data/golden_v1.json``; ``test_golden.py`` replays it on today's
code and expects the very same deliveries, tick by tick, and the same counters.
"""

from __future__ import annotations

import random
from collections.abc import Callable

from commserver.core import BROADCAST_ADDRESS, CommSystem, Kind

SEED = 20261215
TICKS = 40
SMALL = [f"s{i}" for i in range(6)]  # a full-scan broadcast world
CROWD = [f"c{i:02d}" for i in range(70)]  # over the index threshold: the grid is used

Delivery = list[object]  # [tick, receiver, sender, seq, content, sent_tick, received_tick]


def _setup(system: CommSystem) -> None:
    for name in SMALL:
        system.register(name, 7)
    for name in CROWD:
        system.register(name, 1 if name.endswith("7") else 7)
    system.set_delivery_prob(80)
    system.set_delay(1)
    system.set_robot_delay("s0", "s1", 3)
    system.set_robot_delivery_prob("s0", "s2", 40)
    system.set_robot_delivery_prob("s1", "s3", 100)
    system.set_robot_range("c00", 15.0)
    for group, members in {"g": SMALL[:4], "h": [SMALL[0], *CROWD[:5]]}.items():
        for member in members:
            system.add_to_group(group, member)


def _geometry(system: CommSystem, tick: int, rng: random.Random) -> None:
    positions: dict[str, object] = {
        name: [rng.uniform(0, 100), rng.uniform(0, 100)] for name in CROWD
    }
    positions.update({name: [float(i * 5 + tick % 3), 0.0] for i, name in enumerate(SMALL)})
    system.update_geometry([["s4", "s5", 2.0 + tick % 5]], positions)


def _controls(system: CommSystem, tick: int) -> None:
    steps: dict[int, Callable[[], object]] = {
        5: lambda: system.set_range(40.0),
        8: lambda: system.shutdown_receive_link("s3"),
        11: lambda: system.startup_receive_link("s3"),
        13: lambda: system.disable_p2p("s2"),
        16: lambda: system.enable_p2p("s2"),
        18: lambda: system.disconnect("s5"),
        22: lambda: system.register("s5", 7),
        24: lambda: system.shutdown_send_link("s1"),
        26: lambda: system.startup_send_link("s1"),
        28: lambda: system.set_delivery_prob(None),
        30: lambda: system.shutdown_all_links(),
        31: lambda: system.startup_all_links(),
        33: lambda: system.set_range(None),
        34: lambda: system.set_delay(2),  # so that c03 holds copies when it goes
        35: lambda: system.remove_robot("c03"),
    }
    step = steps.get(tick)
    if step is not None:
        step()


def _sends(system: CommSystem, tick: int, rng: random.Random) -> None:
    for sender in SMALL:
        choice = rng.random()
        if choice < 0.4:
            system.send(sender, Kind.BROADCAST, BROADCAST_ADDRESS, [tick, sender])
        elif choice < 0.8:
            to = rng.choice([n for n in SMALL if n != sender])
            system.send(sender, Kind.P2P, to, {"t": tick})
        else:
            system.send(sender, Kind.MULTICAST, rng.choice("gh"), tick)
    for sender in ("c00", "c01", "c02"):
        system.send(sender, Kind.BROADCAST, BROADCAST_ADDRESS, tick)


def run_scenario(system: CommSystem | None = None) -> dict[str, object]:
    """Run the scenario; every delivery in order and the final counters, as JSON data."""
    system = system or CommSystem(seed=SEED, queue_limit=50)
    rng = random.Random(SEED)
    _setup(system)
    deliveries: list[Delivery] = []
    for tick in range(1, TICKS + 1):
        _geometry(system, tick, rng)
        _controls(system, tick)
        _sends(system, tick, rng)
        for name in system.advance(tick):
            deliveries += [
                [
                    tick,
                    name,
                    c.sender,
                    c.message.seq,
                    c.message.content,
                    c.sent_tick,
                    c.received_tick,
                ]
                for c in system.take_due(name)
            ]
    return {"deliveries": deliveries, "stats": system.snapshot_stats()}
