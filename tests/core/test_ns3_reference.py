"""commserver's standard models against ns-3 3.37 (issue 28), from the tables
scripts/validate-ns3 generated with Debian's libns3-dev and checked into tests/core/data:

- ns3_error_rates.csv (scripts/ns3/error-rates.cc): ns-3's own chunk success rates;
  the ports must give the same numbers (to 1e-8: GSL's CCK integral has a relative
  tolerance of 1e-7 on a value near 1, ours is a fixed quadrature; the rest agree to
  1e-14, the same sums in another order);
- ns3_wifi_a_6mbps.csv (scripts/ns3/wifi-a-distance.cc): two 802.11a nodes at 6 Mb/s,
  log-distance n = 3, 46.6777 dB at 1 m, 16.0206 dBm, UDP broadcasts of 32..1024 bytes,
  10,000 per point; preamble-detection gate on and off; and Nakagami m = 1.

The issue's target: wifi_ofdm within 0.02 of ns-3's delivered share at every distance
and payload, gate on and off, and Nakagami m = 1 within 0.02.  The table is fixed, so
the check is deterministic; ns-3's own sampling error is at most 0.005 per point
(sqrt(1/4 / 10,000)), so 0.02 is 4 of its standard errors.
"""

from __future__ import annotations

import csv
import math
import tomllib
from pathlib import Path

import pytest

from commserver import profiles
from commserver.core.params import Value
from commserver.core.radio import curves, phy

DATA = Path(__file__).parent / "data"
UDP_OVERHEAD = 64  # MAC header 24 + FCS 4 + LLC/SNAP 8 + IPv4 20 + UDP 8 (non-QoS adhoc)
TOLERANCE = 0.02


def rows(name: str) -> list[dict[str, str]]:
    with (DATA / name).open() as f:
        return list(csv.DictReader(f))


def scenario(gate: bool, fading: str) -> dict[str, Value]:
    """The ns-3 scenario: the shipped wifi-a-6mbps profile, gate on or off, Nakagami or not."""
    text = profiles.text("wifi-a-6mbps")
    assert text is not None
    radio = tomllib.loads(text)["radio"]
    assert radio["reception"]["overhead_bytes"] == UDP_OVERHEAD
    radio["reception"]["preamble_detection"] = gate
    if fading == "nakagami1":
        radio["path_loss"].update(fading="nakagami", nakagami_m=1.0)
    return curves.resolved(radio)


def test_the_ports_give_ns3s_own_error_rates() -> None:
    table = rows("ns3_error_rates.csv")
    assert len(table) > 2000
    for row in table:
        rate, snr = float(row["rate_mbps"]), 10 ** (float(row["snr_db"]) / 10)
        nbits, expected = int(row["nbits"]), float(row["success"])
        if row["model"] == "nist":
            got = phy.nist_chunk_success(rate, snr, nbits)
        elif row["model"] == "dsss":
            got = phy.dsss_chunk_success(rate, snr, nbits)
        else:
            got = phy.oqpsk_chunk_success(snr, nbits)
        assert got == pytest.approx(expected, abs=1e-8), row


def comparison() -> list[tuple[dict[str, str], float, float]]:
    """(row, ns-3's share, commserver's expected share) for every simulated point."""
    out = []
    for row in rows("ns3_wifi_a_6mbps.csv"):
        values = scenario(row["gate"] == "on", row["fading"])
        ours = curves.share(values, float(row["distance_m"]), int(row["payload_bytes"]))
        out.append((row, int(row["received"]) / int(row["sent"]), ours))
    return out


@pytest.mark.parametrize(
    ("gate", "fading"),
    [("on", "none"), ("off", "none"), ("on", "nakagami1"), ("off", "nakagami1")],
)
def test_wifi_ofdm_follows_ns3_within_the_target(gate: str, fading: str) -> None:
    points = [
        (r, ns3, ours)
        for r, ns3, ours in comparison()
        if (r["gate"], r["fading"]) == (gate, fading)
    ]
    payloads = {int(r["payload_bytes"]) for r, _, _ in points}
    assert payloads == ({64, 1024} if fading == "nakagami1" else {32, 64, 256, 1024})
    # the table must span the transition (for the bare gate: both sides of its step)
    assert any(ns3 > 0.9 for _, ns3, _ in points)
    assert any(ns3 < 0.1 for _, ns3, _ in points)
    if (gate, fading) != ("on", "none"):
        assert any(0.1 < ns3 < 0.9 for _, ns3, _ in points)
    for row, ns3, ours in points:
        assert abs(ns3 - ours) <= TOLERANCE, (row, ns3, ours)


def test_the_gate_is_ns3s_step_and_fading_smooths_it() -> None:
    values = scenario(True, "none")
    # -82 dBm at 10^((16.0206 - 46.6777 + 82) / 30) m
    edge = 10 ** ((16.0206 - 46.6777 + 82) / 30)
    assert curves.share(values, edge * 0.999, 1024) > 0.99
    assert curves.share(values, edge * 1.001, 32) == 0.0
    # Rayleigh with the gate: P(g >= threshold / mean) = exp(-threshold / mean)
    faded = scenario(True, "nakagami1")
    for distance in (30.0, 50.0, 70.0):
        mean_dbm = 16.0206 - 46.6777 - 30 * math.log10(distance)
        closed = math.exp(-(10 ** ((-82 - mean_dbm) / 10)))
        assert curves.share(faded, distance, 32) == pytest.approx(closed, abs=2e-3)
