"""Checks for every value the model accepts; each raises InvalidArgumentError naming it."""

from __future__ import annotations

import math
import re

from commserver.core.types import ALL_CAPABILITIES, BROADCAST_ADDRESS
from commserver.exceptions import InvalidArgumentError

NAME_PATTERN = re.compile(r"[A-Za-z0-9_.-]+")
DEFAULT_MAX_NAME_LENGTH = 64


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
        raise InvalidArgumentError("comm_type", f"must be an integer from 1 to 7, not {value!r}")
    return value


def _finite_number(value: object, argument: str) -> float:
    if isinstance(value, bool) or not isinstance(value, int | float):
        raise InvalidArgumentError(argument, f"must be a number, not {value!r}")
    try:
        number = float(value)  # an int too large for a float is not a usable number
    except OverflowError:
        raise InvalidArgumentError(argument, f"must be finite, not {value!r}") from None
    if not math.isfinite(number):
        raise InvalidArgumentError(argument, f"must be finite, not {value!r}")
    return number


def check_delay(value: object, argument: str = "delay") -> int:
    """A delay in ticks: an integer >= 0 (User Manual table 4, System Delay)."""
    if isinstance(value, bool) or not isinstance(value, int) or value < 0:
        raise InvalidArgumentError(argument, f"must be an integer >= 0, not {value!r}")
    return value


def check_probability(value: object, argument: str = "prob") -> float | None:
    """A delivery probability 0..100, or None to unset it (User Manual table 4)."""
    if value is None:
        return None
    number = _finite_number(value, argument)
    if not 0 <= number <= 100:
        raise InvalidArgumentError(argument, f"must be between 0 and 100, not {value!r}")
    return number


def check_range(value: object, argument: str = "range") -> float | None:
    """A range >= 0, or None for not set (the seed's -1 is mapped by the caller)."""
    return _non_negative_or_none(value, argument, "null (or -1) for not set")


def check_distance(value: object, argument: str = "distance") -> float | None:
    """A pair distance >= 0, or None to clear it."""
    return _non_negative_or_none(value, argument, "null to clear it")


def _non_negative_or_none(value: object, argument: str, none_means: str) -> float | None:
    if value is None:
        return None
    number = _finite_number(value, argument)
    if number < 0:
        raise InvalidArgumentError(argument, f"must be >= 0 (or {none_means}), not {value!r}")
    return number


def check_position(value: object, argument: str = "position") -> tuple[float, ...]:
    """A position [x, y] or [x, y, z] of finite numbers."""
    if not isinstance(value, list | tuple) or len(value) not in (2, 3):
        raise InvalidArgumentError(argument, f"must be [x, y] or [x, y, z], not {value!r}")
    return tuple(_finite_number(v, argument) for v in value)


def check_tick(value: object, argument: str = "tick") -> int:
    """A tick: an integer >= 0."""
    if isinstance(value, bool) or not isinstance(value, int) or value < 0:
        raise InvalidArgumentError(argument, f"must be an integer >= 0, not {value!r}")
    return value
