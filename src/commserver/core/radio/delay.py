"""When a copy is due: base delay + propagation + jitter, or a reorder's shortcut.

base: the thesis's system + pair delay.  propagation: ceil(d / speed) ticks (speed in
distance units per tick; 0 = off).  jitter: ``uniform`` in [-J, J] or ``normal`` with
sigma J, rounded; the total never falls below the base delay.  With order ``fifo`` a
copy never overtakes an earlier one on the same directed link (netem's rate-limited
queue); ``reorder`` lets jitter reorder.  reorder (netem's semantics): after gap - 1
normal copies on a link, the next skips the base delay and the jitter with probability
prob, and the count starts again.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from typing import NamedTuple

from commserver.core.draws import Stream, standard_normal
from commserver.core.params import (
    MAX_DELAY,
    MAX_MAGNITUDE,
    NEVER_DUE,
    Choice,
    Integer,
    Param,
    Real,
    Value,
)
from commserver.core.radio.context import CopyContext

MIN_SPEED = 1e-6  # with distances <= MAX_MAGNITUDE, d / speed <= 1e18 ticks: finite
PARAMS = (
    Param(
        "propagation",
        "speed",
        0.0,
        Real(MIN_SPEED, MAX_MAGNITUDE, off=0.0),
        doc="distance units per tick (0 = off)",
        unit="distance/tick",
    ),
    Param(
        "jitter",
        "amount",
        0.0,
        Real(0, float(MAX_DELAY)),
        role="sender",
        doc="J: uniform half-width or normal sigma",
        unit="ticks",
    ),
    Param("jitter", "kind", "uniform", Choice("uniform", "normal"), doc="its distribution"),
    Param("jitter", "order", "fifo", Choice("fifo", "reorder"), doc="may jitter reorder"),
    Param(
        "reorder",
        "prob",
        0.0,
        Real(0, 1),
        doc="chance (0-1, not v1's 0-100) a due copy skips the delay",
    ),
    Param("reorder", "gap", 1, Integer(1, 10**9), doc="normal copies between two reorders, + 1"),
)

# Members read once: an enum class attribute goes through its metaclass (~0.5 us here),
# and these run once or more per copy.
_JITTER = Stream.JITTER
_REORDER = Stream.REORDER
_ceil = math.ceil
_new = tuple.__new__  # Placement without its Python-level __new__ (one per copy)


class Placement(NamedTuple):
    """A copy's received tick and how its delay was made up."""

    received_tick: int
    base: int
    propagation: int
    jitter: int  # everything else: the jitter, FIFO's hold, or a reorder's shortcut


def propagation_ticks(values: Mapping[str, Value], distance: float | None) -> int:
    """ceil(d / speed), 0 when propagation is off."""
    speed = values["propagation.speed"]
    if not speed or distance is None:
        return 0
    assert isinstance(speed, float)
    return math.ceil(distance / speed)


def jitter_ticks(ctx: CopyContext, copy: int) -> int:
    """This copy's jitter in whole ticks (0 when jitter is off)."""
    amount = ctx.nums["jitter.amount"]
    if not amount:
        return 0
    u1 = ctx.uniform(_JITTER, 0, copy)
    if ctx.values["jitter.kind"] == "uniform":
        return round(-amount + 2.0 * amount * u1)
    return round(amount * standard_normal(u1, ctx.uniform(_JITTER, 1, copy)))


def _reordered(ctx: CopyContext, copy: int) -> bool:
    prob = ctx.nums["reorder.prob"]
    if not prob:
        return False
    state = ctx.state
    if state.since_reorder >= int(ctx.nums["reorder.gap"]) - 1 and (
        ctx.uniform(_REORDER, 0, copy) < prob
    ):
        state.since_reorder = 0
        return True
    state.since_reorder += 1
    return False


def place(ctx: CopyContext, copy: int, base: int) -> Placement:
    """The received tick of copy ``copy`` (0 = the original) of this message.

    The stages ``propagation_ticks`` -> ``_reordered`` -> ``jitter_ticks`` -> FIFO in one
    body (one call per queued copy instead of four); ``tests/core/radio/test_fused.py``
    checks it against them."""
    nums, sent = ctx.nums, ctx.sent_tick
    speed, distance = nums["propagation.speed"], ctx.distance
    propagation = _ceil(distance / speed) if speed and distance is not None else 0
    if nums["reorder.prob"] and _reordered(ctx, copy):
        return _new(Placement, (min(sent + propagation, NEVER_DUE), base, propagation, -base))
    amount = nums["jitter.amount"]
    if not amount:
        tick = min(sent + max(base, base + propagation), NEVER_DUE)
        return _new(Placement, (tick, base, propagation, tick - sent - base - propagation))
    values = ctx.values
    if values["jitter.kind"] == "uniform":
        jitter = round(-amount + 2.0 * amount * ctx.uniform(_JITTER, 0, copy))
    else:
        jitter = round(amount * standard_normal(*ctx.uniform_pair(_JITTER, copy)))
    tick = min(sent + max(base, base + propagation + jitter), NEVER_DUE)
    if values["jitter.order"] == "fifo":  # never before the link's last copy
        state = ctx.state
        if tick < state.last_received:
            tick = state.last_received
        state.last_received = tick
    return _new(Placement, (tick, base, propagation, tick - sent - base - propagation))
