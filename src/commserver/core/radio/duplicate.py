"""Duplication: extra copies floor(P) + [u < frac(P)] (netem's ``duplicate``, widened
to P > 1).  A duplicate is never duplicated again; each copy gets its own jitter."""

from __future__ import annotations

import math
from collections.abc import Mapping

from commserver.core.draws import Stream
from commserver.core.params import Param, Value, at_least
from commserver.core.radio.context import CopyContext
from commserver.exceptions import InvalidArgumentError
from commserver.quoting import quote

# Members read once: an enum class attribute goes through its metaclass (~0.5 us here),
# and these run once or more per copy.
_DUPLICATION = Stream.DUPLICATION

MAX_PROB = 16.0  # more extra copies per copy than any study needs; bounds the fan-out


def _prob(value: object, argument: str) -> Value:
    number = at_least(0)(value, argument)
    assert isinstance(number, float)
    if number > MAX_PROB:
        raise InvalidArgumentError(argument, f"must be at most {MAX_PROB:g}, not {quote(value)}")
    return number


PARAMS = (Param("duplication", "prob", 0.0, _prob, doc="mean extra copies per copy"),)


def active(values: Mapping[str, Value]) -> bool:
    """On when the mean number of extra copies is above 0."""
    return bool(values["duplication.prob"])


def extra_copies(ctx: CopyContext) -> int:
    """How many duplicates this copy gets."""
    prob = ctx.nums["duplication.prob"]
    whole = math.floor(prob)
    return whole + (ctx.uniform(_DUPLICATION) < prob - whole)
