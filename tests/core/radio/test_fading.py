"""Fading gains against their distributions: moments and CDF points, each within 4
standard errors over N keyed draws with fixed seeds (helpers.SIGMAS: never flakes)."""

from __future__ import annotations

import math
import statistics
from collections.abc import Callable

import pytest

from commserver.core.draws import Stream, copy_uniform, seed_key
from commserver.core.radio import fading
from tests.core.radio.helpers import SIGMAS, pair_system, send_many

N = 20_000
KEY = seed_key(5)


def uniforms(index: int) -> fading.Uniforms:
    """The keyed uniforms of one fading event (as the stage draws them)."""
    return lambda k: copy_uniform(KEY, Stream.FADING, "a", index, "b", 0, k)


def samples(gain: Callable[[fading.Uniforms], float]) -> list[float]:
    return [gain(uniforms(i)) for i in range(N)]


def gamma_cdf(shape: float, x: float) -> float:
    """The regularized lower incomplete gamma P(shape, x), by its series."""
    term = total = 1.0 / shape
    for n in range(1, 500):
        term *= x / (shape + n)
        total += term
    return total * math.exp(-x + shape * math.log(x) - math.lgamma(shape))


def rician_cdf(k: float, x: float) -> float:
    """CDF of |sqrt(K/(K+1)) + CN(0, 1/(K+1))|^2: a Poisson mixture of Erlangs."""
    lam = k  # noncentrality of 2 (K+1) X, halved
    y = (k + 1.0) * x  # 2 (K+1) X / 2
    return sum(
        math.exp(-lam) * lam**j / math.factorial(j) * gamma_cdf(j + 1.0, y) for j in range(80)
    )


def check_cdf(values: list[float], cdf: Callable[[float], float]) -> None:
    for q in (0.05, 0.25, 0.5, 1.0, 2.0, 3.0):
        f = cdf(q)
        share = sum(v <= q for v in values) / N
        assert abs(share - f) <= SIGMAS * math.sqrt(f * (1 - f) / N), q


@pytest.mark.parametrize("m", [0.5, 0.75, 1.0, 2.0, 2.5, 9.0, 12.0])
def test_nakagami_gain_is_gamma_m_over_m(m: float) -> None:
    values = samples(lambda draw: fading.nakagami_gain(m, draw))
    variance = 1.0 / m
    # sample mean: sd sqrt(var / N); sample variance: sd sqrt((mu4 - var^2) / N), where
    # Gamma's fourth central moment is 3 (m + 2) / m^3 for unit mean
    assert abs(statistics.fmean(values) - 1.0) <= SIGMAS * math.sqrt(variance / N)
    mu4 = 3 * (m + 2) / m**3
    assert abs(statistics.variance(values) - variance) <= SIGMAS * math.sqrt(
        (mu4 - variance**2) / N
    )
    check_cdf(values, lambda x: gamma_cdf(m, m * x))


@pytest.mark.parametrize("k", [0.0, 1.0, 4.0, 10.0])
def test_rician_gain_is_a_noncentral_chi_square(k: float) -> None:
    values = samples(lambda draw: fading.rician_gain(k, draw))
    variance = (1 + 2 * k) / (1 + k) ** 2
    assert abs(statistics.fmean(values) - 1.0) <= SIGMAS * math.sqrt(variance / N)
    check_cdf(values, lambda x: rician_cdf(k, x))


def test_rayleigh_is_both_nakagami_1_and_rician_0() -> None:
    exponential = lambda x: 1 - math.exp(-x)  # noqa: E731
    check_cdf(samples(lambda d: fading.nakagami_gain(1.0, d)), exponential)
    check_cdf(samples(lambda d: fading.rician_gain(0.0, d)), exponential)


def test_a_zero_uniform_is_a_floored_gain_not_minus_infinity() -> None:
    assert fading.nakagami_gain(1.0, lambda k: 0.0) == fading.MIN_GAIN
    assert math.isfinite(fading.gain_db(fading.MIN_GAIN))


def powers(params: dict[str, object], count: int = 400) -> list[float]:
    system = pair_system(30.0)
    system.set_radio_params("path_loss", {"kind": "log_distance", **params})
    system.set_radio_params("reception", {"sensitivity_dbm": -1000})
    return [c.meta.rx_power_dbm for c in send_many(system, count) if c.meta and c.meta.rx_power_dbm]


def test_the_stage_fades_each_copy_and_keeps_a_window() -> None:
    flat = powers({})
    assert len(set(flat)) == 1
    faded = powers({"fading": "nakagami"})
    assert len(set(faded)) == len(faded) == 400
    # the mean linear gain is 1: within 4 standard errors (Rayleigh: sd 1)
    gains = [10 ** ((p - flat[0]) / 10) for p in faded]
    assert abs(statistics.fmean(gains) - 1.0) <= SIGMAS / math.sqrt(len(gains))
    # one window: every copy sent in the same tick has the same gain
    windowed = powers({"fading": "rician", "rician_k": 3.0, "fading_coherence_ticks": 10})
    assert len(set(windowed)) == 1
    assert windowed[0] != flat[0]


def seq_powers(params: dict[str, object]) -> dict[int, float]:
    system = pair_system(30.0)
    system.set_radio_params("path_loss", {"kind": "log_distance", **params})
    system.set_radio_params("reception", {"sensitivity_dbm": -1000})
    return {
        c.message.seq: c.meta.rx_power_dbm
        for c in send_many(system, 200)
        if c.meta and c.meta.rx_power_dbm
    }


def test_fading_shifts_no_other_draw() -> None:
    """Its own stream: turning fading on leaves shadowing's draws (and so every other
    model's) exactly as they were; the difference is the copy's own fading gain."""
    base: dict[str, object] = {"shadowing_sigma_db": 4.0}
    shadowed = seq_powers(base)
    faded = seq_powers({**base, "fading": "nakagami", "nakagami_m": 2.0})
    assert shadowed.keys() == faded.keys()
    assert len(faded) == 200
    key = seed_key(11)  # pair_system's seed
    for seq, power in faded.items():

        def draw(k: int, s: int = seq) -> float:
            return copy_uniform(key, Stream.FADING, "a", s, "b", 0, k)

        gain = fading.nakagami_gain(2.0, draw)
        assert power - shadowed[seq] == pytest.approx(fading.gain_db(gain), abs=1e-9)
