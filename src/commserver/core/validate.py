"""Checks for every value the model accepts; each raises InvalidArgumentError naming it."""

from __future__ import annotations

import math
import re

from commserver.core.params import MAX_DELAY, MAX_MAGNITUDE, MAX_TICK, Integer, Param, Real
from commserver.core.types import ALL_CAPABILITIES, BROADCAST_ADDRESS
from commserver.exceptions import InvalidArgumentError
from commserver.quoting import quote

NAME_PATTERN = re.compile(r"[A-Za-z0-9_.-]+")
DEFAULT_MAX_NAME_LENGTH = 64
# Coordinates, distances and ranges are at most MAX_MAGNITUDE (params.py) in magnitude,
# so sums of two (system + robot range, a point plus a reach) stay finite and the grid
# index never meets infinity.  Units are the environment's (usually metres).
__all__ = ["MAX_MAGNITUDE"]

_DELAY = Integer(0, MAX_DELAY)
_PROB = Real(0, 100)
_RANGE = Real(0, MAX_MAGNITUDE)
_TICK = Integer(0, MAX_TICK)
SEED = Integer(-(2**63), 2**64 - 1)  # a world's seed: any 64-bit integer, signed or not
# The thesis's own parameters (set_delay, set_robot_delay, set_range, ...), in the
# same table form as the radio's: the generated docs list them with their bounds.
THESIS: tuple[Param, ...] = (
    Param(
        "thesis",
        "range",
        0.0,
        _RANGE,
        doc="system or robot range (-1: not set)",
        unit="distance",
        unset=True,
    ),
    Param("thesis", "delay", 0, _DELAY, doc="system or pair delay", unit="ticks"),
    Param(
        "thesis", "prob", 0.0, _PROB, doc="delivery probability", unit="percent (0-100)", unset=True
    ),
    Param(
        "thesis",
        "distance",
        0.0,
        _RANGE,
        doc="a pair's distance (set by the environment)",
        unit="distance",
        unset=True,
    ),
    Param("thesis", "tick", 0, _TICK, doc="the environment's clock", unit="ticks"),
    Param("thesis", "seed", 0, SEED, doc="a world's seed (create_world, --seed)"),
)


def check_name(
    value: object, argument: str = "name", max_length: int = DEFAULT_MAX_NAME_LENGTH
) -> str:
    """A robot or group name: 1..max_length chars of [A-Za-z0-9_.-], never ``broadcast``."""
    if not isinstance(value, str):
        raise InvalidArgumentError(argument, f"must be a string, not {type(value).__name__}")
    if not 1 <= len(value) <= max_length:
        raise InvalidArgumentError(argument, f"must be 1 to {max_length} characters long")
    if NAME_PATTERN.fullmatch(value) is None:
        raise InvalidArgumentError(argument, "may contain only letters, digits, '_', '.' and '-'")
    if value == BROADCAST_ADDRESS:
        raise InvalidArgumentError(argument, "'broadcast' is reserved for the broadcast address")
    return value


def check_comm_type(value: object) -> int:
    """A capability mask 1..7 (registerRobot precond_3, widened for multicast)."""
    if isinstance(value, bool) or not isinstance(value, int) or not 1 <= value <= ALL_CAPABILITIES:
        raise InvalidArgumentError(
            "comm_type", f"must be an integer from 1 to 7, not {quote(value)}"
        )
    return value


def _finite_number(value: object, argument: str) -> float:
    if isinstance(value, bool) or not isinstance(value, int | float):
        raise InvalidArgumentError(argument, f"must be a number, not {quote(value)}")
    try:
        number = float(value)  # an int too large for a float is not a usable number
    except OverflowError:
        raise InvalidArgumentError(argument, f"must be finite, not {quote(value)}") from None
    if not math.isfinite(number):
        raise InvalidArgumentError(argument, f"must be finite, not {quote(value)}")
    return number


def check_delay(value: object, argument: str = "delay") -> int:
    """A delay in ticks: an integer 0..MAX_DELAY (User Manual table 4, System Delay;
    the bound keeps every due tick below the NEVER_DUE horizon)."""
    checked = _DELAY(value, argument)
    assert isinstance(checked, int)
    return checked


def check_seed(value: object, argument: str = "seed") -> int:
    """A world's seed: a 64-bit integer (what msgpack, JSON and the trace carry)."""
    checked = SEED(value, argument)
    assert isinstance(checked, int)
    return checked


def check_probability(value: object, argument: str = "prob") -> float | None:
    """A delivery probability 0..100, or None to unset it (User Manual table 4)."""
    if value is None:
        return None
    checked = _PROB(value, argument)
    assert isinstance(checked, float)
    return checked


def check_range(value: object, argument: str = "range") -> float | None:
    """A range 0..MAX_MAGNITUDE, or None for not set (the seed's -1 is mapped by the caller)."""
    return _non_negative_or_none(value, argument, "null (or -1) for not set")


def check_distance(value: object, argument: str = "distance") -> float | None:
    """A pair distance 0..MAX_MAGNITUDE, or None to clear it."""
    return _non_negative_or_none(value, argument, "null to clear it")


def _non_negative_or_none(value: object, argument: str, none_means: str) -> float | None:
    if value is None:
        return None
    number = _finite_number(value, argument)
    if not 0 <= number <= MAX_MAGNITUDE:
        raise InvalidArgumentError(
            argument, f"must be 0 to {MAX_MAGNITUDE:g} (or {none_means}), not {quote(value)}"
        )
    return number


def check_position(value: object, argument: str = "position") -> tuple[float, ...]:
    """A position [x, y] or [x, y, z] of numbers within +-MAX_MAGNITUDE."""
    if not isinstance(value, list | tuple) or len(value) not in (2, 3):
        raise InvalidArgumentError(argument, f"must be [x, y] or [x, y, z], not {quote(value)}")
    return tuple(_coordinate(v, argument) for v in value)


def _coordinate(value: object, argument: str) -> float:
    number = _finite_number(value, argument)
    if not -MAX_MAGNITUDE <= number <= MAX_MAGNITUDE:
        raise InvalidArgumentError(
            argument, f"each coordinate must be within +-{MAX_MAGNITUDE:g}, not {quote(value)}"
        )
    return number


def check_tick(value: object, argument: str = "tick") -> int:
    """A tick: an integer 0..MAX_TICK (where the clock stops, below NEVER_DUE)."""
    checked = _TICK(value, argument)
    assert isinstance(checked, int)
    return checked
