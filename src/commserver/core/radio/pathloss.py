"""Path loss and shadowing: the received power of a copy.

Prx = Ptx - PL(max(d, d0)) - extra_loss_db + N(0, sigma^2)  (dBm), with PL one of
``log_distance`` (ns-3's LogDistance, SubT's and RFComms' model), ``three_log``
(ns-3's ThreeLogDistance) or ``friis`` (free space at ``frequency_hz``; distances in
metres).  Shadowing is drawn per copy (coherence_ticks 0) or once per directed link
and ``coherence_ticks``-tick window, so a link stays good or bad for a while.

``fading`` (off by default) multiplies the received power by a small-scale fading gain of
mean 1 (``fading.py``): ``nakagami`` (shape nakagami_m >= 0.5; 1 = Rayleigh, ns-3's
NakagamiPropagationLossModel) or ``rician`` (rician_k, linear LOS/scatter power ratio),
drawn from its own stream per copy (fading_coherence_ticks 0) or per directed link and
window, like shadowing.
"""

from __future__ import annotations

import math
from collections.abc import Mapping

from commserver.core.draws import Stream, standard_normal
from commserver.core.params import (
    MAX_DELAY,
    MAX_MAGNITUDE,
    MIN_DISTANCE,
    Choice,
    Integer,
    Param,
    Real,
    Reals,
    Rule,
    Value,
)
from commserver.core.radio import fading
from commserver.core.radio.context import CopyContext

SPEED_OF_LIGHT = 299_792_458.0  # m/s
KINDS = ("off", "log_distance", "three_log", "friis")
_DISTANCE = Real(MIN_DISTANCE, MAX_MAGNITUDE)
_EXPONENT = Real(0, 20)  # ns-3's exponents are 1.9-3.8; 20 leaves room and keeps PL finite
POWER_DBM = Real(-1000, 1000)
FADING_KINDS = ("none", "nakagami", "rician")
PARAMS = (
    Param("path_loss", "kind", "off", Choice(*KINDS), doc="the path-loss model"),
    Param("path_loss", "ref_loss_db", 40.0, Real(-300, 1000), doc="PL(d0), loss at d0", unit="dB"),
    Param("path_loss", "ref_distance", 1.0, _DISTANCE, doc="d0", unit="distance (m)"),
    Param("path_loss", "exponent", 2.5, _EXPONENT, doc="log_distance exponent n"),
    Param(
        "path_loss",
        "breakpoints",
        (200.0, 500.0),
        Reals(2, _DISTANCE),
        doc="three_log d1, d2",
        unit="distance (m)",
    ),
    Param(
        "path_loss",
        "exponents",
        (1.9, 3.8, 3.8),
        Reals(3, _EXPONENT),
        doc="three_log n0, n1, n2",
    ),
    Param(
        "path_loss",
        "frequency_hz",
        2.4e9,
        Real(1.0, 1e15),
        doc="friis carrier frequency f",
        unit="Hz",
    ),
    Param(
        "path_loss",
        "tx_power_dbm",
        20.0,
        POWER_DBM,
        role="sender",
        doc="the sender's power",
        unit="dBm",
    ),
    Param(
        "path_loss",
        "shadowing_sigma_db",
        0.0,
        Real(0, 100),
        doc="log-normal shadowing sigma",
        unit="dB",
    ),
    Param(
        "path_loss",
        "coherence_ticks",
        0,
        Integer(0, MAX_DELAY),
        doc="shadowing window W (0 = a draw per copy)",
        unit="ticks",
    ),
    Param("path_loss", "fading", "none", Choice(*FADING_KINDS), doc="small-scale fading"),
    Param(
        "path_loss",
        "nakagami_m",
        1.0,
        Real(0.5, 1e6),
        doc="nakagami shape m (1 = Rayleigh)",
    ),
    Param(
        "path_loss",
        "rician_k",
        0.0,
        Real(0, 1e6),
        doc="rician K, the LOS/scatter power ratio, linear (0 = Rayleigh)",
    ),
    Param(
        "path_loss",
        "fading_coherence_ticks",
        0,
        Integer(0, MAX_DELAY),
        doc="fading window (0 = a fading draw per copy)",
        unit="ticks",
    ),
)


def _three_log_sorted(values: Mapping[str, Value]) -> bool:
    if values["path_loss.kind"] != "three_log":
        return True
    breakpoints = values["path_loss.breakpoints"]
    assert isinstance(breakpoints, tuple)
    return values["path_loss.ref_distance"] < breakpoints[0] < breakpoints[1]  # type: ignore[operator]


RULES = (
    Rule(
        "path_loss.breakpoints",
        "must be ascending and above ref_distance for three_log "
        "(ref_distance < breakpoints[0] < breakpoints[1])",
        ("path_loss.ref_distance", "path_loss.breakpoints"),
        _three_log_sorted,
    ),
)

# Members read once: an enum class attribute goes through its metaclass (~0.5 us here),
# and these run once or more per copy.
_SHADOWING = Stream.SHADOWING
_FADING = Stream.FADING


def active(values: Mapping[str, Value]) -> bool:
    """On when a kind other than ``off`` is chosen."""
    return values["path_loss.kind"] != "off"


def loss_db(values: Mapping[str, Value], distance: float) -> float:
    """PL(max(d, d0)) in dB for the link's kind."""
    d0 = float(values["path_loss.ref_distance"])  # type: ignore[arg-type]
    d = max(distance, d0)
    kind = values["path_loss.kind"]
    if kind == "friis":
        f = float(values["path_loss.frequency_hz"])  # type: ignore[arg-type]
        return 20.0 * math.log10(4.0 * math.pi * d * f / SPEED_OF_LIGHT)
    base = float(values["path_loss.ref_loss_db"])  # type: ignore[arg-type]
    if kind == "log_distance":
        return base + 10.0 * float(values["path_loss.exponent"]) * math.log10(d / d0)  # type: ignore[arg-type]
    return base + _three_log(values, d0, d)


def _three_log(values: Mapping[str, Value], d0: float, d: float) -> float:
    breakpoints, exponents = values["path_loss.breakpoints"], values["path_loss.exponents"]
    assert isinstance(breakpoints, tuple)
    assert isinstance(exponents, tuple)
    edges = (d0, *breakpoints)
    loss = 0.0
    for index, start in enumerate(edges):
        end = edges[index + 1] if index + 1 < len(edges) else math.inf
        if d <= start:
            break
        loss += 10.0 * exponents[index] * math.log10(min(d, end) / start)
    return loss


def shadowing_db(ctx: CopyContext) -> float:
    """sigma * N(0, 1): per copy, or per link and coherence window."""
    sigma = ctx.nums["path_loss.shadowing_sigma_db"]
    if not sigma:
        return 0.0
    coherence = int(ctx.nums["path_loss.coherence_ticks"])
    if coherence:
        window = ctx.sent_tick // coherence
        u1, u2 = (
            ctx.window_uniform(_SHADOWING, window, 0),
            ctx.window_uniform(_SHADOWING, window, 1),
        )
    else:
        u1, u2 = ctx.uniform(_SHADOWING, 0), ctx.uniform(_SHADOWING, 1)
    return sigma * standard_normal(u1, u2)


def fading_db(ctx: CopyContext) -> float:
    """The fading gain in dB: per copy, or per link and fading coherence window."""
    kind = ctx.values["path_loss.fading"]
    if kind == "none":
        return 0.0
    coherence = int(ctx.nums["path_loss.fading_coherence_ticks"])
    if coherence:
        window = ctx.sent_tick // coherence

        def draw(k: int) -> float:
            return ctx.window_uniform(_FADING, window, k)

    else:

        def draw(k: int) -> float:
            return ctx.uniform(_FADING, k)

    if kind == "nakagami":
        gain = fading.nakagami_gain(ctx.nums["path_loss.nakagami_m"], draw)
    else:
        gain = fading.rician_gain(ctx.nums["path_loss.rician_k"], draw)
    return fading.gain_db(gain)


def receive_power(ctx: CopyContext, path_loss_db: float | None = None) -> None:
    """Fill in the copy's path loss and received power (``path_loss_db``: the link's
    ``loss_db`` at this copy's distance, when the caller already has it)."""
    assert ctx.distance is not None
    if path_loss_db is None:
        path_loss_db = loss_db(ctx.values, ctx.distance)
    ctx.path_loss_db = path_loss_db
    ctx.rx_power_dbm = (
        ctx.nums["path_loss.tx_power_dbm"]
        - ctx.path_loss_db
        - ctx.extra_loss_db
        + shadowing_db(ctx)
        + fading_db(ctx)
    )
