"""With radio models on, the range index skips out-of-range robots in bulk only where
that changes nothing: same deliveries, same ticks and same drop counts as a full scan."""

from __future__ import annotations

import random

import pytest

from commserver.core import BROADCAST_ADDRESS, CommSystem, Kind


def world(full_scan: bool, blocked: bool) -> tuple[object, object]:
    system = CommSystem(seed=21)
    rng = random.Random(4)
    names = [f"r{i}" for i in range(120)]  # above the index threshold
    for name in names:
        system.register(name, 7)
    system.update_geometry(positions={n: [rng.uniform(0, 80), rng.uniform(0, 80)] for n in names})
    system.set_range(25)
    system.set_radio_params("path_loss", {"kind": "log_distance", "shadowing_sigma_db": 4})
    system.set_radio_params("reception", {"sensitivity_dbm": -55})
    system.set_radio_params("jitter", {"amount": 2})
    if blocked:
        system.update_geometry(obstructions=[{"a": "r0", "b": "r119", "blocked": True}])
    if full_scan:
        system.set_link_stats(True)  # counters need every copy one by one: no index
    for i in range(40):
        system.send(names[i % 7], Kind.BROADCAST, BROADCAST_ADDRESS, i)
    system.advance(100)
    got = {
        n: [(c.sender, c.message.seq, c.received_tick) for c in system.take_due(n)] for n in names
    }
    return got, system.snapshot_stats()["copies"]


@pytest.mark.parametrize("blocked", [False, True])
def test_index_and_full_scan_agree_with_the_radio_on(blocked: bool) -> None:
    indexed, scanned = world(False, blocked), world(True, blocked)
    assert indexed == scanned
    dropped = indexed[1]["dropped"]  # type: ignore[index]
    assert dropped["out_of_range"] > 0
    assert dropped["below_sensitivity"] > 0


def test_only_stateful_stages_keep_state_per_link() -> None:
    system = CommSystem(seed=1)
    for name in ("a", "b", "c"):
        system.register(name, 7)
    system.set_radio_params("duplication", {"prob": 0.5})  # stateless
    system.send("a", Kind.BROADCAST, BROADCAST_ADDRESS, 1)
    assert system.radio.states == {}
    system.set_radio_params("burst_loss", {"p": 0.1}, "link", "a", "b")
    system.send("a", Kind.BROADCAST, BROADCAST_ADDRESS, 2)
    assert list(system.radio.states) == [("a", "b")]
