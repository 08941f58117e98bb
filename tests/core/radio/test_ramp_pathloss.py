"""Ramp, path loss and shadowing, reception: each row's statistic within 4 standard errors."""

from __future__ import annotations

import math
import statistics

import pytest

from commserver.core.radio import pathloss, reception
from tests.core.radio.helpers import (
    SIGMAS,
    binomial_bound,
    drops,
    pair_system,
    send_many,
)

N = 4000


def test_ramp_midpoint_delivers_half() -> None:
    system = pair_system(20.0, metadata=False)
    system.set_radio_params("ramp", {"full_range": 10, "zero_range": 30})
    share = len(send_many(system, N)) / N
    assert abs(share - 0.5) <= binomial_bound(0.5, N)
    assert drops(system) == {"ramp_loss": N - round(share * N)}


@pytest.mark.parametrize(("distance", "expected"), [(5.0, N), (30.0, 0), (45.0, 0)])
def test_ramp_ends(distance: float, expected: int) -> None:
    system = pair_system(distance, metadata=False)
    system.set_radio_params("ramp", {"full_range": 10, "zero_range": 30})
    assert len(send_many(system, N)) == expected


def expected_rx(distance: float, exponent: float = 2.5) -> float:
    return 20.0 - (40.0 + 10 * exponent * math.log10(distance))


def rx_powers(distance: float, params: dict[str, object]) -> list[float]:
    system = pair_system(distance)
    system.set_radio_params("path_loss", params)
    system.set_radio_params("reception", {"sensitivity_dbm": -1000})  # nothing is lost
    return [
        c.meta.rx_power_dbm
        for c in send_many(system, N)
        if c.meta and c.meta.rx_power_dbm is not None
    ]


def test_log_distance_shadowing_mean_and_std_match_the_formula() -> None:
    sigma = 6.0
    powers = rx_powers(50.0, {"kind": "log_distance", "shadowing_sigma_db": sigma})
    assert len(powers) == N
    # mean: standard error sigma / sqrt(N); sample std: standard error ~ sigma / sqrt(2N)
    assert abs(statistics.fmean(powers) - expected_rx(50.0)) <= SIGMAS * sigma / math.sqrt(N)
    assert abs(statistics.stdev(powers) - sigma) <= SIGMAS * sigma / math.sqrt(2 * N)


def test_without_shadowing_the_power_is_exactly_the_formula() -> None:
    powers = rx_powers(80.0, {"kind": "log_distance", "exponent": 3.0})
    assert len(set(powers)) == 1
    assert powers[0] == pytest.approx(expected_rx(80.0, 3.0))


def test_distance_below_the_reference_distance_is_clamped() -> None:
    powers = rx_powers(0.2, {"kind": "log_distance"})
    assert len(powers) == N
    assert set(powers) == {20.0 - 40.0}


def test_coherence_window_holds_one_draw_per_link_and_window() -> None:
    system = pair_system(50.0)
    sigma, window = 5.0, 4
    system.set_radio_params(
        "path_loss",
        {"kind": "log_distance", "shadowing_sigma_db": sigma, "coherence_ticks": window},
    )
    system.set_radio_params("reception", {"sensitivity_dbm": -1000})
    per_window: dict[int, set[float]] = {}
    for tick in range(1, 401 * window):
        system.advance(tick)
        system.send("a", "p2p", "b", tick)  # type: ignore[arg-type]
        for copy in system.take_due("b"):
            assert copy.meta is not None
            assert copy.meta.rx_power_dbm is not None
            per_window.setdefault(copy.sent_tick // window, set()).add(copy.meta.rx_power_dbm)
    assert all(len(values) == 1 for values in per_window.values())  # equal inside a window
    firsts = [next(iter(v)) for v in per_window.values()]
    n = len(firsts)
    # independent across windows: their spread is the full sigma (and lag-1 correlation ~0)
    assert abs(statistics.stdev(firsts) - sigma) <= SIGMAS * sigma / math.sqrt(2 * n)
    lag = statistics.correlation(firsts[:-1], firsts[1:])
    assert abs(lag) <= SIGMAS / math.sqrt(n)


def test_three_log_and_friis_follow_their_formulas() -> None:
    values = {p.key: p.default for p in pathloss.PARAMS}
    values["path_loss.kind"] = "three_log"
    # d0=1, d1=200, d2=500, n = 1.9, 3.8, 3.8, L0 = 40
    expected = 40 + 19 * math.log10(200) + 38 * math.log10(600 / 200)
    assert pathloss.loss_db(values, 600.0) == pytest.approx(expected)
    assert pathloss.loss_db(values, 100.0) == pytest.approx(40 + 19 * 2)
    values["path_loss.kind"] = "friis"
    wavelength = pathloss.SPEED_OF_LIGHT / 2.4e9
    assert pathloss.loss_db(values, 10.0) == pytest.approx(
        20 * math.log10(4 * math.pi * 10.0 / wavelength)
    )


def test_threshold_with_shadowing_matches_the_erfc_law() -> None:
    sigma, distance = 6.0, 50.0
    mean = expected_rx(distance)
    sensitivity = mean - 3.0
    system = pair_system(distance, metadata=False)
    system.set_radio_params("path_loss", {"kind": "log_distance", "shadowing_sigma_db": sigma})
    system.set_radio_params("reception", {"sensitivity_dbm": sensitivity})
    p = 0.5 * math.erfc((sensitivity - mean) / (sigma * math.sqrt(2)))
    share = len(send_many(system, N)) / N
    assert abs(share - p) <= binomial_bound(p, N)
    assert set(drops(system)) == {"below_sensitivity"}


def test_logistic_at_the_midpoint_delivers_half() -> None:
    distance = 30.0
    system = pair_system(distance, metadata=False)
    system.set_radio_params("path_loss", {"kind": "log_distance"})
    midpoint = expected_rx(distance)
    system.set_radio_params("reception", {"kind": "logistic", "midpoint_dbm": midpoint})
    share = len(send_many(system, N)) / N
    assert abs(share - 0.5) <= binomial_bound(0.5, N)
    assert set(drops(system)) == {"radio_loss"}


def test_ber_qpsk_packet_error_rate_follows_the_content_size() -> None:
    distance, content = 30.0, "x" * 40
    system = pair_system(distance, metadata=False)
    system.set_radio_params("path_loss", {"kind": "log_distance"})
    snr_db = 4.0
    system.set_radio_params(
        "reception", {"kind": "ber_qpsk", "noise_floor_dbm": expected_rx(distance) - snr_db}
    )
    size = reception.content_bytes(content)
    p = (1 - math.erfc(math.sqrt(10 ** (snr_db / 10)))) ** size
    assert 0.2 < p < 0.8  # the test is informative only in the middle
    share = len(send_many(system, N, content)) / N
    assert abs(share - p) <= binomial_bound(p, N)
