"""SINR contention: a copy is received at its SINR against the other transmissions heard
in its tick, by its own reception rule (contention.model = "sinr")."""

from __future__ import annotations

import math
from collections.abc import Mapping

import pytest

from commserver.core import CommSystem, Kind
from commserver.core.params import Value
from commserver.core.radio import curves, phy, sinr
from tests.core.radio.helpers import drops

# threshold at -70 dBm, noise floor -90 dBm, log-distance defaults (20 dBm, 40 dB at
# 1 m, n = 2.5): Prx(10 m) = -45 dBm, Prx(100 m) = -70 dBm, Prx(40 m) = -60 dBm
RX = {"kind": "threshold", "sensitivity_dbm": -75.0, "noise_floor_dbm": -90.0}


def rx_dbm(distance: float) -> float:
    return 20.0 - 40.0 - 25.0 * math.log10(distance)


def world(model: str, far: float, reception: Mapping[str, object] | None = None) -> CommSystem:
    """Receiver r at the origin, sender near at 10, sender far at ``far`` (a line)."""
    system = CommSystem(seed=3, queue_limit=10_000)
    for name in ("r", "near", "far"):
        system.register(name, 7)
    system.update_geometry((), {"r": [0.0, 0.0], "near": [10.0, 0.0], "far": [-far, 0.0]})
    system.set_radio_params("path_loss", {"kind": "log_distance"})
    system.set_radio_params("reception", reception or RX)
    system.set_medium_params("contention", {"model": model, "interference_range": 1000.0})
    return system


def one_tick(system: CommSystem, count: int = 1) -> dict[str, int]:
    """near and far each send ``count`` messages to r in one tick; r's copies by sender."""
    for _ in range(count):
        system.send("near", Kind.P2P, "r", b"x" * 20)
        system.send("far", Kind.P2P, "r", b"x" * 20)
    system.advance(system.tick + 5)
    got: dict[str, int] = {"near": 0, "far": 0}
    for copy in system.take_due("r"):
        got[copy.message.sender] += 1
    return got


def test_aloha_loses_both_where_sinr_keeps_the_strong_near_sender() -> None:
    assert one_tick(world("aloha", 60.0)) == {"near": 0, "far": 0}
    assert one_tick(world("collision", 60.0)) == {"near": 0, "far": 0}  # the older name
    # near: -45 dBm against -64.5 dBm of interference: SINR 19.5 dB, effective power
    # -45 - 10 log10(1 + 10^2.55) = -70.5 >= -75; far: effective far below -75
    assert one_tick(world("sinr", 60.0)) == {"near": 1, "far": 0}


def test_sinr_loses_a_copy_to_interference_as_collision() -> None:
    system = world("sinr", 60.0)
    one_tick(system)
    assert drops(system) == {"collision": 1}


def test_a_lone_sender_is_decided_as_without_contention() -> None:
    system = world("sinr", 60.0)
    system.send("near", Kind.P2P, "r", b"x")
    system.advance(system.tick + 5)
    assert len(system.take_due("r")) == 1


def test_the_effective_power_is_the_sinr_without_interference() -> None:
    noise, signal, interference = -90.0, -60.0, sinr.to_mw(-70.0)
    effective = sinr.effective_dbm(signal, noise, interference)
    sinr_db = signal - 10 * math.log10(sinr.to_mw(noise) + interference)
    assert effective - noise == pytest.approx(sinr_db, abs=1e-12)
    assert sinr.effective_dbm(signal, noise, 0.0) == signal


def test_interference_sums_the_other_senders_in_linear_power() -> None:
    powers = {"a": -60.0, "b": -63.0, "c": -70.0}
    found = sinr.interference(powers, lambda s, r: powers[s], "r")
    assert found is not None
    assert found["a"] == pytest.approx(sinr.to_mw(-63.0) + sinr.to_mw(-70.0), rel=1e-12)
    assert sinr.interference(["a"], lambda s, r: -60.0, "r") == {}
    assert sinr.interference(["a", "b"], lambda s, r: None, "r") is None  # no powers: aloha


@pytest.mark.parametrize("kind", ["wifi_ofdm", "subt_qpsk", "logistic"])
def test_a_drawing_kind_at_sinr_matches_its_formula(kind: str) -> None:
    """Many ticks of two senders: near's share is its rule's probability at the SINR."""
    reception: dict[str, Value] = {"kind": kind, "preamble_detection": False}
    n = 2000
    # far's interference sets near's SINR near the rule's transition
    far = {"wifi_ofdm": 12.0, "subt_qpsk": 11.0, "logistic": 25.0}[kind]
    if kind == "wifi_ofdm":
        reception.update(noise_figure_db=0.0, bandwidth_hz=20e6)
        noise = phy.noise_floor_dbm(20e6, 0.0)
    elif kind == "subt_qpsk":
        reception.update(noise_floor_dbm=-90.0)
        noise = -90.0
    else:
        reception.update(midpoint_dbm=-80.0, width_db=1.0, noise_floor_dbm=-90.0)
        noise = -90.0
    system = world("sinr", far, reception)
    shares = [one_tick(system)["near"] for _ in range(n)]
    values = curves.resolved({"path_loss": {"kind": "log_distance"}, "reception": reception})
    eff = sinr.effective_dbm(rx_dbm(10.0), noise, sinr.to_mw(rx_dbm(far)))
    # the rule at the effective power: curves.share at the distance with that power
    distance = 10 ** ((20.0 - 40.0 - eff) / 25.0)
    p = curves.share(values, distance, 20)
    assert 0.05 < p < 0.95, p  # informative only in the transition
    assert abs(sum(shares) / n - p) <= 4 * math.sqrt(p * (1 - p) / n)
