"""Radio parameters: one table of every parameter, and stores for its four scopes.

Scopes, most specific first: directed link ``a->b`` (new in radio v2) > pair (the seed's
symmetric rule: setting (a, b) sets (b, a)) > robot (only parameters with a role: the
sender's tx power and jitter, the receiver's sensitivity and noise floor) > system >
the default.  ``resolve`` says which scope a value came from.  The thesis's own range,
delay and probability keep their v1 records and rules (``records.py``).
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping
from dataclasses import dataclass
from typing import Literal

from commserver.core.records import pair_key
from commserver.exceptions import InvalidArgumentError
from commserver.quoting import clip, quote

Value = float | int | str | tuple[float, ...]
Check = Callable[[object, str], Value]
Role = Literal["sender", "receiver"]


def _number(value: object, argument: str) -> float:
    if isinstance(value, bool) or not isinstance(value, int | float):
        raise InvalidArgumentError(argument, f"must be a number, not {quote(value)}")
    try:
        number = float(value)
    except OverflowError:
        raise InvalidArgumentError(argument, f"must be finite, not {quote(value)}") from None
    if not math.isfinite(number):
        raise InvalidArgumentError(argument, f"must be finite, not {quote(value)}")
    return number


def at_least(low: float, *, strict: bool = False) -> Check:
    """A finite number >= low (> low when strict)."""

    def check(value: object, argument: str) -> Value:
        number = _number(value, argument)
        if number < low or (strict and number == low):
            raise InvalidArgumentError(
                argument, f"must be {'>' if strict else '>='} {low:g}, not {quote(value)}"
            )
        return number

    return check


def unit(value: object, argument: str) -> Value:
    """A probability in [0, 1]."""
    number = _number(value, argument)
    if not 0.0 <= number <= 1.0:
        raise InvalidArgumentError(argument, f"must be between 0 and 1, not {quote(value)}")
    return number


def finite(value: object, argument: str) -> Value:
    """Any finite number (a power or a loss in dB may be negative)."""
    return _number(value, argument)


def whole(low: int) -> Check:
    """An integer >= low."""

    def check(value: object, argument: str) -> Value:
        if isinstance(value, bool) or not isinstance(value, int) or value < low:
            raise InvalidArgumentError(argument, f"must be an integer >= {low}, not {quote(value)}")
        return value

    return check


def between(low: float, high: float) -> Check:
    """A finite number in [low, high] (the bounds table's ``Real(low, high)``)."""

    def check(value: object, argument: str) -> Value:
        number = _number(value, argument)
        if not low <= number <= high:
            raise InvalidArgumentError(
                argument, f"must be between {low:g} and {high:g}, not {quote(value)}"
            )
        return number

    return check


def count(low: int, high: int) -> Check:
    """An integer in [low, high] (the bounds table's ``Integer(low, high)``)."""

    def check(value: object, argument: str) -> Value:
        if isinstance(value, bool) or not isinstance(value, int) or not low <= value <= high:
            raise InvalidArgumentError(
                argument, f"must be an integer from {low} to {high:g}, not {quote(value)}"
            )
        return value

    return check


def choice(*options: str) -> Check:
    """One of the named options."""

    def check(value: object, argument: str) -> Value:
        if value not in options:
            raise InvalidArgumentError(
                argument, f"must be one of {', '.join(options)}, not {quote(value)}"
            )
        assert isinstance(value, str)
        return value

    return check


def numbers(length: int, check: Check) -> Check:
    """A list of ``length`` numbers, each passing ``check``."""

    def check_list(value: object, argument: str) -> Value:
        if not isinstance(value, list | tuple) or len(value) != length:
            raise InvalidArgumentError(
                argument, f"must be a list of {length} numbers, not {quote(value)}"
            )
        return tuple(float(check(v, argument)) for v in value)  # type: ignore[arg-type]

    return check_list


@dataclass(frozen=True, slots=True)
class Param:
    """One radio parameter: its model, name, default, check, and robot role if any."""

    model: str
    name: str
    default: Value
    check: Check
    role: Role | None = None
    doc: str = ""

    @property
    def key(self) -> str:
        """``model.name``, the key the stores use."""
        return f"{self.model}.{self.name}"


Scope = Literal["system", "robot", "pair", "link"]
Changes = dict[str, Value | None]  # key -> new value, None = unset at that scope


class ParamStore:
    """Values set at each scope; what is not set anywhere takes the table's default."""

    def __init__(self, table: Mapping[str, Param]) -> None:
        self.table = table
        self.system: dict[str, Value] = {}
        self.robot: dict[str, dict[str, Value]] = {}
        self.pair: dict[tuple[str, str], dict[str, Value]] = {}
        self.link: dict[tuple[str, str], dict[str, Value]] = {}
        self.version = 0  # bumped on every change: resolved links are cached per version

    def check(self, model: str, params: object, scope: Scope) -> Changes:
        """Validate a ``{name: value}`` mapping for one model; nothing is applied."""
        if not isinstance(params, Mapping):
            raise InvalidArgumentError(
                "params", f"must be an object of {model} parameters, not {quote(params)}"
            )
        names = [p.name for p in self.table.values() if p.model == model]
        changes: Changes = {}
        for name, value in params.items():
            argument = f"params.{clip(str(name))}"
            param = self.table.get(f"{model}.{name}")
            if param is None:
                raise InvalidArgumentError(
                    argument, f"{model} has no parameter {quote(name)}; it takes {', '.join(names)}"
                )
            if scope == "robot" and param.role is None:
                raise InvalidArgumentError(
                    argument,
                    "cannot be set per robot (only a sender's or receiver's own parameters can)",
                )
            changes[param.key] = None if value is None else param.check(value, argument)
        return changes

    def apply(self, values: dict[str, Value], changes: Changes) -> None:
        """Write checked changes into one scope's dict (None removes the key)."""
        for key, value in changes.items():
            if value is None:
                values.pop(key, None)
            else:
                values[key] = value
        self.version += 1

    def scope_values(self, scope: Scope, *names: str) -> dict[str, Value]:
        """The dict holding one scope's values (created empty when missing)."""
        if scope == "system":
            return self.system
        if scope == "robot":
            return self.robot.setdefault(names[0], {})
        if scope == "pair":
            return self.pair.setdefault(pair_key(names[0], names[1]), {})
        return self.link.setdefault((names[0], names[1]), {})

    def peek(self, scope: Scope, *names: str) -> Mapping[str, Value]:
        """One scope's values without creating an empty record (the getters' view)."""
        if scope == "system":
            return self.system
        if scope == "robot":
            return self.robot.get(names[0], {})
        if scope == "pair":
            return self.pair.get(pair_key(names[0], names[1]), {})
        return self.link.get((names[0], names[1]), {})

    def resolve(self, key: str, sender: str, receiver: str) -> tuple[Value, str]:
        """A directed link's value for ``key`` and the scope it came from."""
        for source, values in self._chain(key, sender, receiver):
            if key in values:
                return values[key], source
        return self.table[key].default, "default"

    def _chain(self, key: str, sender: str, receiver: str) -> list[tuple[str, Mapping[str, Value]]]:
        role = self.table[key].role
        robot = {"sender": sender, "receiver": receiver}.get(role or "")
        chain: list[tuple[str, Mapping[str, Value]]] = [
            ("link", self.link.get((sender, receiver), {})),
            ("pair", self.pair.get(pair_key(sender, receiver), {})),
        ]
        if robot is not None:
            chain.append((f"robot:{role}", self.robot.get(robot, {})))
        chain.append(("system", self.system))
        return chain

    def effective(self, sender: str, receiver: str) -> dict[str, Value]:
        """Every parameter's value on the directed link ``sender -> receiver``."""
        if not (self.link or self.pair or self.robot):  # the common case: system only
            return {key: self.system.get(key, p.default) for key, p in self.table.items()}
        return {key: self.resolve(key, sender, receiver)[0] for key in self.table}

    def forget(self, name: str) -> None:
        """Drop every value set for a removed robot (its robot, pair and link scopes)."""
        self.robot.pop(name, None)
        self.pair = {k: v for k, v in self.pair.items() if name not in k}
        self.link = {k: v for k, v in self.link.items() if name not in k}
        self.version += 1

    def any_set(self) -> bool:
        """True when some value is set at some scope (else the pipeline is idle)."""
        return bool(
            self.system
            or any(self.robot.values())
            or any(self.pair.values())
            or any(self.link.values())
        )
