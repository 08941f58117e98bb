"""Ramp: delivery probability falls linearly from 1 at full_range to 0 at zero_range.

p = clamp((zero - d) / (zero - full), 0, 1); off while zero_range is 0.  A ramp, like
Cooja's UDGM with a transmission and an interference range, but with a slope between.
"""

from __future__ import annotations

from collections.abc import Mapping

from commserver.core.draws import Stream
from commserver.core.params import MAX_MAGNITUDE, Param, Real, Rule, Value
from commserver.core.radio.context import CopyContext
from commserver.core.types import Reason

_DISTANCE = Real(0, MAX_MAGNITUDE)
PARAMS = (
    Param("ramp", "full_range", 0.0, _DISTANCE, doc="distance up to which p = 1", unit="distance"),
    Param(
        "ramp",
        "zero_range",
        0.0,
        _DISTANCE,
        doc="distance from which p = 0 (0 = off)",
        unit="distance",
    ),
)
RULES = (
    Rule(
        "ramp.full_range",
        "must be at most ramp.zero_range while the ramp is on",
        ("ramp.full_range", "ramp.zero_range"),
        lambda v: not v["ramp.zero_range"] or v["ramp.full_range"] <= v["ramp.zero_range"],  # type: ignore[operator]
    ),
)

# Members read once: an enum class attribute goes through its metaclass (~0.5 us here),
# and these run once or more per copy.
_RAMP_LOSS = Reason.RAMP_LOSS
_RAMP = Stream.RAMP


def active(values: Mapping[str, Value]) -> bool:
    """On when a zero range is set."""
    return bool(values["ramp.zero_range"])


def probability(full: float, zero: float, distance: float) -> float:
    """The ramp's delivery probability at a distance."""
    if distance <= full:
        return 1.0
    if distance >= zero:
        return 0.0
    return (zero - distance) / (zero - full)


def decide(ctx: CopyContext) -> Reason | None:
    """Drop as ``ramp_loss`` when the copy's draw is at or above the ramp's p."""
    assert ctx.distance is not None
    p = probability(ctx.nums["ramp.full_range"], ctx.nums["ramp.zero_range"], ctx.distance)
    if p >= 1.0:
        return None
    ctx.draw = ctx.uniform(_RAMP)
    return _RAMP_LOSS if ctx.draw >= p else None
