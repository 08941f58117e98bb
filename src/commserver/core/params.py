"""Every radio and medium parameter in one table: type, unit, bounds, default, rules.

How a stage declares its parameters (the pattern for every module in ``core/radio/``):

1. At module top, ``PARAMS = (Param(model, name, default, bounds, unit=..., doc=...), ...)``
   where ``bounds`` is one of ``Real``, ``Integer``, ``Choice`` (names, or numbers such
   as a standard's rates), ``Flag`` or ``Reals`` below (``role="sender"``/``"receiver"``
   if a robot may set its own).  A bounds object is the check (``bounds(value,
   argument)`` returns the value or raises ``invalid_args`` naming the argument and the
   bounds) *and* the description the generated docs print (``bounds.describe()``): the
   two cannot drift apart.
2. Bounds are chosen so that every accepted value is safe at send time: no
   combination may overflow, divide by zero or leave the float range in the stage's
   formula, and no tick may pass ``NEVER_DUE`` (``validate.py`` keeps ticks and delays
   finite; ``delay.place`` saturates there).
3. A rule across fields goes in ``RULES = (Rule(argument, doc, keys, holds), ...)``:
   ``holds(values)`` gets a directed link's effective values; a change that would make
   it false on any link is refused (and nothing applies).
4. List the module in ``core/radio/__init__.py`` (``RADIO_STAGES``) or ``core/medium.py``
   (the medium's stages); the op table, the profile loader and scripts/gen_*_docs.py
   read the table from there, so a new stage needs nothing else to be set, checked,
   loaded from a profile and documented.

Scopes, most specific first: directed link ``a->b`` (new in radio v2) > pair (the seed's
symmetric rule: setting (a, b) sets (b, a)) > robot (only parameters with a role: the
sender's tx power and jitter, the receiver's sensitivity and noise floor) > system >
the default.  ``resolve`` says which scope a value came from.  The thesis's own range,
delay and probability keep their v1 records and rules (``records.py``); their bounds
are in ``validate.THESIS``, described by the same bounds objects.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Iterator, Mapping
from dataclasses import dataclass
from typing import Literal, Protocol

from commserver.core.records import pair_key
from commserver.exceptions import InvalidArgumentError, did_you_mean
from commserver.quoting import clip, quote

Value = float | int | str | bool | tuple[float, ...]
Role = Literal["sender", "receiver"]

# The bounds every stage shares.  Distances, positions and ranges: a float64 still
# resolves 0.1 mm at 1e12, and sums of two stay finite.  Ticks: the clock stops at
# MAX_TICK; every delay, TTL and window is at most MAX_DELAY ticks, so a due tick
# (tick + delays + propagation + jitter) stays below NEVER_DUE, where it saturates
# anyway: a copy due there is never delivered, and every tick fits a signed 64-bit
# integer (msgpack, JSON, the trace).
MAX_MAGNITUDE = 1e12
MAX_TICK = 2**62
MAX_DELAY = 10**12
NEVER_DUE = 2**63 - 1
MAX_COUNT = 10**12  # bits, bytes per tick and per queue
MIN_DISTANCE = 1e-6  # the smallest reference distance or breakpoint (log of d / d0)


class Bounds(Protocol):
    """A parameter's type and bounds: a check that is also its own description."""

    def __call__(self, value: object, argument: str) -> Value:
        """``value`` as stored, or InvalidArgumentError naming ``argument`` and the bounds."""
        ...

    def describe(self) -> str:
        """The accepted values in words, e.g. ``0 (off) or 1e-06 to 1e+12``."""
        ...


Check = Bounds  # the old name (a check was a bare function before bounds were data)


def _refuse(argument: str, bounds: Bounds, value: object) -> InvalidArgumentError:
    return InvalidArgumentError(argument, f"must be {bounds.describe()}, not {quote(value)}")


def _as_float(value: object) -> float | None:
    """A finite float for an int or float (an int past the float range is not one)."""
    if isinstance(value, bool) or not isinstance(value, int | float):
        return None
    try:
        number = float(value)
    except OverflowError:
        return None
    return number if math.isfinite(number) else None


def _g(number: float) -> str:
    return f"{number:g}"


@dataclass(frozen=True, slots=True)
class Real:
    """A finite number in [low, high] (low excluded when ``above``), or exactly ``off``
    (a value that switches the stage off), or the word ``word`` (e.g. ``none``)."""

    low: float
    high: float
    above: bool = False
    off: float | None = None
    word: str | None = None

    def __call__(self, value: object, argument: str) -> Value:
        if self.word is not None and value == self.word:
            return self.word
        number = _as_float(value)
        if number is None:
            raise _refuse(argument, self, value)
        if self.off is not None and number == self.off:
            return number
        if number < self.low or number > self.high or (self.above and number == self.low):
            raise _refuse(argument, self, value)
        return number

    def describe(self) -> str:
        """``a number 0 to 1``, ``a number > 0 to 1e+12``, ``0 (off) or ...``."""
        low = f"> {_g(self.low)}" if self.above else _g(self.low)
        text = f"a number {low} to {_g(self.high)}"
        if self.off is not None:
            text = f"{_g(self.off)} (off) or {text}"
        if self.word is not None:
            text = f"'{self.word}' or {text}"
        return text


@dataclass(frozen=True, slots=True)
class Integer:
    """A whole number in [low, high], or the word ``word`` (e.g. ``none``)."""

    low: int
    high: int
    word: str | None = None

    def __call__(self, value: object, argument: str) -> Value:
        if self.word is not None and value == self.word:
            return self.word
        if isinstance(value, bool) or not isinstance(value, int):
            raise _refuse(argument, self, value)
        if not self.low <= value <= self.high:
            raise _refuse(argument, self, value)
        return value

    def describe(self) -> str:
        """``an integer 0 to 1000000000000``."""
        text = f"an integer {self.low} to {self.high}"
        return text if self.word is None else f"'{self.word}' or {text}"


@dataclass(frozen=True, slots=True)
class Choice:
    """One of the named options, or of the listed numbers (a standard's rates in Mb/s):
    a name matches only a name, a number only a number (stored as a float)."""

    options: tuple[str | float, ...]

    def __init__(self, *options: str | float) -> None:
        object.__setattr__(self, "options", options)

    def __call__(self, value: object, argument: str) -> Value:
        if isinstance(value, str):
            if value in self.options:
                return value
            raise _refuse(argument, self, value)
        number = _as_float(value)
        if number is None or number not in self.options:
            raise _refuse(argument, self, value)
        return number

    def describe(self) -> str:
        """``one of off, log_distance`` or ``one of 6, 9, 12``."""
        shown = (o if isinstance(o, str) else _g(o) for o in self.options)
        return f"one of {', '.join(shown)}"


@dataclass(frozen=True, slots=True)
class Flag:
    """true or false."""

    def __call__(self, value: object, argument: str) -> Value:
        if not isinstance(value, bool):
            raise _refuse(argument, self, value)
        return value

    def describe(self) -> str:
        """``true or false``."""
        return "true or false"


@dataclass(frozen=True, slots=True)
class Reals:
    """A list of ``length`` numbers, each within ``each``'s bounds."""

    length: int
    each: Real

    def __call__(self, value: object, argument: str) -> Value:
        if not isinstance(value, list | tuple) or len(value) != self.length:
            raise _refuse(argument, self, value)
        out = []
        for item in value:
            number = _as_float(item)
            if number is None:
                raise _refuse(argument, self, value)
            try:
                out.append(float(self.each(number, argument)))  # type: ignore[arg-type]
            except InvalidArgumentError:
                raise _refuse(argument, self, value) from None
        return tuple(out)

    def describe(self) -> str:
        """``a list of 2 numbers, each > 0 to 1e+12``."""
        each = self.each.describe().removeprefix("a number ")
        return f"a list of {self.length} numbers, each {each}"


@dataclass(frozen=True, slots=True)
class Rule:
    """A rule across parameters of one directed link: ``holds(values)`` must be true.

    ``argument`` is the parameter the error names (``path_loss.ref_distance``), ``doc``
    the rule in words (for the error and the docs), ``keys`` the parameters it reads.
    """

    argument: str
    doc: str
    keys: tuple[str, ...]
    holds: Callable[[Mapping[str, Value]], bool]


@dataclass(frozen=True, slots=True)
class Param:
    """One parameter: its model, name, default, bounds (the check), robot role if any,
    unit (``dB``, ``ticks``, ``distance units``; empty for a plain number) and meaning."""

    model: str
    name: str
    default: Value
    check: Bounds
    role: Role | None = None
    doc: str = ""
    unit: str = ""
    unset: bool = False  # the default is "not set" (null), as for the thesis's range

    @property
    def key(self) -> str:
        """``model.name``, the key the stores use."""
        return f"{self.model}.{self.name}"


Scope = Literal["system", "robot", "pair", "link"]
Changes = dict[str, Value | None]  # key -> new value, None = unset at that scope


class ParamStore:
    """Values set at each scope; what is not set anywhere takes the table's default."""

    def __init__(self, table: Mapping[str, Param], rules: tuple[Rule, ...] = ()) -> None:
        self.table = table
        self.rules = rules
        self.defaults = {key: param.default for key, param in table.items()}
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
                hint = did_you_mean(str(name), names)
                raise InvalidArgumentError(
                    argument,
                    f"{model} has no parameter {quote(name)}{hint}; it takes {', '.join(names)}",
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

    def set(self, scope: Scope, names: tuple[str, ...], changes: Changes) -> None:
        """Apply checked changes at one scope, then the rules on every link they reach:
        if one fails, the scope is put back as it was and the error names the rule."""
        values = self.scope_values(scope, *names)
        before = dict(values)
        self.apply(values, changes)
        try:
            self.check_rules(scope, names)
        except InvalidArgumentError:
            values.clear()
            values.update(before)
            self.version += 1
            raise

    def snapshot(self) -> tuple[object, ...]:
        """Every scope's values, to ``restore`` if a multi-scope change fails."""
        return (
            dict(self.system),
            {k: dict(v) for k, v in self.robot.items()},
            {k: dict(v) for k, v in self.pair.items()},
            {k: dict(v) for k, v in self.link.items()},
        )

    def restore(self, snapshot: tuple[object, ...]) -> None:
        """Put back what ``snapshot`` took."""
        system, robot, pair, link = snapshot
        self.system.clear()
        self.system.update(system)  # type: ignore[call-overload]
        self.robot, self.pair, self.link = robot, pair, link  # type: ignore[assignment]
        self.version += 1

    def check_rules(self, scope: Scope = "system", names: tuple[str, ...] = ()) -> None:
        """Every rule on every directed link a change at ``scope`` reaches."""
        if not self.rules:
            return
        for sender, receiver in self._reached(scope, names):
            values = self.effective(sender, receiver)
            for rule in self.rules:
                if not rule.holds(values):
                    where = f"on {sender}->{receiver}" if sender else "system-wide"
                    shown = ", ".join(f"{k} = {_shown(values[k])}" for k in rule.keys)
                    raise InvalidArgumentError(rule.argument, f"{rule.doc} ({where}: {shown})")

    def _reached(self, scope: Scope, names: tuple[str, ...]) -> Iterator[tuple[str, str]]:
        """The links to check: the one changed, or every link with values of its own
        when the change is system-wide (or a robot's, which reaches its pairs)."""
        if scope in ("pair", "link"):
            yield names[0], names[1]
            if scope == "pair":
                yield names[1], names[0]
            return
        yield "", ""
        for a, b in [*self.pair, *self.link]:
            if scope == "system" or names[0] in (a, b):
                yield a, b
                yield b, a
        for robot in self.robot:
            if scope == "system" or robot == names[0]:
                yield robot, ""
                yield "", robot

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
        return self.defaults[key], "default"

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
            return {key: self.system.get(key, d) for key, d in self.defaults.items()}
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


def _shown(value: Value) -> str:
    return str(list(value)) if isinstance(value, tuple) else str(value)
