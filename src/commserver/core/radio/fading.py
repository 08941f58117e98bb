"""Small-scale fading: a power gain of mean 1 that multiplies the received power.

``nakagami``: Nakagami-m amplitude, so the power gain is Gamma(shape m, scale 1/m)
(ns-3's NakagamiPropagationLossModel draws exactly that; m = 1 is Rayleigh, where the
gain is exponential).  ``rician``: the power of a line-of-sight component with K times
the power of the scattered one, |sqrt(K/(K+1)) + CN(0, 1/(K+1))|^2, a scaled noncentral
chi-square with 2 degrees of freedom (K = 0 is Rayleigh again).

Pure functions of uniforms: the caller draws them from the FADING stream, per copy or
per directed link and coherence window, so no other stream's draws shift.  A uniform
source ``draw(k)`` gives the k-th uniform in [0, 1) of one fading event; Gamma's
rejection loop takes as many as it needs, each keyed by its index.
"""

from __future__ import annotations

import math
from collections.abc import Callable

from commserver.core.draws import standard_normal

Uniforms = Callable[[int], float]  # k -> the k-th uniform in [0, 1) of this event
MIN_GAIN = 2.0**-64  # a zero gain (a uniform of exactly 0) would be -inf dB: floor it
ERLANG_MAX = 8  # integer shapes up to this are a sum of exponentials (no rejection)
MAX_TRIES = 64  # Marsaglia-Tsang accepts >= 95 % per try: 64 tries fail < 1e-83


def _exponential(u: float) -> float:
    return -math.log1p(-u)  # u in [0, 1): finite


def gamma_unit_mean(shape: float, draw: Uniforms) -> float:
    """A Gamma(shape, 1/shape) variate (mean 1, variance 1/shape) from keyed uniforms.

    Integer shapes up to ERLANG_MAX: the mean of ``shape`` exponentials (Erlang).  Else
    Marsaglia and Tsang's squeeze method (shape >= 1), boosted by U^(1/shape) below 1."""
    if shape == int(shape) and shape <= ERLANG_MAX:
        n = int(shape)
        return sum(_exponential(draw(k)) for k in range(n)) / n
    original, boost, k = shape, 1.0, 0
    if shape < 1.0:
        boost = (1.0 - draw(0)) ** (1.0 / shape)  # 1 - u in (0, 1]: never 0 ** x
        shape, k = shape + 1.0, 1
    d = shape - 1.0 / 3.0
    c = 1.0 / math.sqrt(9.0 * d)
    value = d  # the mode: kept only if every try is rejected (see MAX_TRIES)
    for _ in range(MAX_TRIES):
        x = standard_normal(draw(k), draw(k + 1))
        u = draw(k + 2)
        k += 3
        v = (1.0 + c * x) ** 3
        if v > 0.0 and math.log1p(-u) < 0.5 * x * x + d - d * v + d * math.log(v):
            value = d * v  # a Gamma(shape, 1) variate
            break
    return value * boost / original


def nakagami_gain(m: float, draw: Uniforms) -> float:
    """The power gain of Nakagami-m fading: Gamma(m, 1/m)."""
    return max(gamma_unit_mean(m, draw), MIN_GAIN)


def rician_gain(k_factor: float, draw: Uniforms) -> float:
    """The power gain of Rician fading with K = LOS power / scattered power (linear)."""
    los = math.sqrt(k_factor / (k_factor + 1.0))
    sigma = math.sqrt(0.5 / (k_factor + 1.0))  # per real dimension
    i = los + sigma * standard_normal(draw(0), draw(1))
    q = sigma * standard_normal(draw(2), draw(3))
    return max(i * i + q * q, MIN_GAIN)


def gain_db(gain: float) -> float:
    """A power gain in dB."""
    return 10.0 * math.log10(gain)
