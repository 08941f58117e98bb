"""Duplication: extra copies floor(P) + [u < frac(P)] (netem's ``duplicate``, widened
to P > 1).  A duplicate is never duplicated again; each copy gets its own jitter."""

from __future__ import annotations

import math
from collections.abc import Mapping

from commserver.core.draws import Stream
from commserver.core.params import Param, Real, Value
from commserver.core.radio.context import CopyContext

# Members read once: an enum class attribute goes through its metaclass (~0.5 us here),
# and these run once or more per copy.
_DUPLICATION = Stream.DUPLICATION

MAX_PROB = 16.0  # more extra copies per copy than any study needs; bounds the fan-out

PARAMS = (
    Param(
        "duplication",
        "prob",
        0.0,
        Real(0, MAX_PROB),
        doc="P, the mean number of extra copies per copy (not a probability past 1)",
        unit="copies",
    ),
)


def active(values: Mapping[str, Value]) -> bool:
    """On when the mean number of extra copies is above 0."""
    return bool(values["duplication.prob"])


def extra_copies(ctx: CopyContext) -> int:
    """How many duplicates this copy gets."""
    prob = ctx.nums["duplication.prob"]
    whole = math.floor(prob)
    return whole + (ctx.uniform(_DUPLICATION) < prob - whole)
