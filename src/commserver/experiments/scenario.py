"""Scenario files: load, check whole, and apply to a model through the control op table.

A scenario is compiled into plain steps, each a control op with its arguments and the
key it came from: the [system], [robots.*], [groups] and [[pairs]] tables become
``set_delay``, ``set_robot_range``, ``add_to_group`` ... and [[at]] entries are ops
already.  ``load`` runs every step and the first occurrence of every timeline entry,
in order, on a scratch model, so a value the model refuses is reported with its file,
line and key before a server or a run starts.
"""

from __future__ import annotations

import tomllib
import types
import typing
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from pydantic import BaseModel, ValidationError

from commserver.core import CommSystem
from commserver.exceptions import (
    CommServerError,
    InvalidArgumentError,
    UnknownOpError,
    UnknownRobotError,
    did_you_mean,
)
from commserver.experiments.locate import KeyLines
from commserver.experiments.model import ScenarioFile
from commserver.protocol.ops import run_op

Loc = tuple[str | int, ...]
Runner = Callable[[str, Mapping[str, Any]], object]
ARRAYS = ("at", "pairs", "traffic")  # arrays of tables, named by entry number


class ScenarioError(CommServerError):
    """A scenario file that cannot run; the message names the file, line and key."""

    code = "bad_scenario"


@dataclass(frozen=True, slots=True)
class Step:
    """One control op, with the scenario key it came from."""

    op: str
    args: Mapping[str, Any]
    loc: Loc


@dataclass(frozen=True, slots=True)
class Entry:
    """One [[at]] entry: ``op(args)`` at tick, tick + every, ... while <= until."""

    index: int
    tick: int
    op: str
    args: Mapping[str, Any]
    every: int | None
    until: int | None

    @property
    def loc(self) -> Loc:
        """The entry's place in the file."""
        return ("at", self.index)

    def view(self, tick: int) -> dict[str, Any]:
        """The entry as ``get_config`` and the trace show it, at one occurrence."""
        return {"tick": tick, "op": self.op, "args": dict(self.args), "entry": self.index + 1}


@dataclass(slots=True)
class Scenario:
    """A checked scenario: its robots, setup steps, timeline and run settings."""

    source: str
    file: ScenarioFile
    robots: dict[str, int]  # name -> comm_type, in declaration order
    setup: list[Step]
    entries: list[Entry]
    base_dir: Path = field(default_factory=Path)
    lines: KeyLines | None = None

    def where(self, loc: Sequence[str | int]) -> str:
        """``FILE:LINE: key`` for a place in the scenario."""
        line = self.lines.line_of(loc) if self.lines else None
        return f"{self.source}{f':{line}' if line else ''}: {key_name(loc)}"


def key_name(loc: Sequence[str | int]) -> str:
    """A scenario key as a person reads it: ``[[at]] entry 3, args.prob``."""
    if loc and loc[0] in ARRAYS and len(loc) > 1 and isinstance(loc[1], int):
        rest = ".".join(str(p) for p in loc[2:])
        return f"[[{loc[0]}]] entry {loc[1] + 1}" + (f", {rest}" if rest else "")
    text = ""
    for part in loc:  # nested arrays as the radio loader names them: radio.robot[0].path_loss
        text += f"[{part}]" if isinstance(part, int) else f"{'.' if text else ''}{part}"
    return text or "(top level)"


# --- loading ------------------------------------------------------------------------
def load(path: Path | str) -> Scenario:
    """Read, parse and check a scenario file; raises ScenarioError naming line and key."""
    path = Path(path)
    try:
        text = path.read_text()
    except OSError as exc:
        raise ScenarioError(f"cannot read scenario file {path}: {exc.strerror}") from exc
    return loads(text, source=str(path), base_dir=path.parent)


def loads(text: str, source: str = "<scenario>", base_dir: Path | None = None) -> Scenario:
    """Parse and check a scenario from its text."""
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise ScenarioError(f"{source}: not valid TOML: {exc}") from exc
    return from_dict(data, source, base_dir or Path(), KeyLines(text))


def from_dict(
    data: Mapping[str, Any], source: str, base_dir: Path, lines: KeyLines | None = None
) -> Scenario:
    """Check parsed TOML (e.g. a sweep's variant) and compile it."""
    try:
        table = ScenarioFile.model_validate(data)
    except ValidationError as exc:
        error = exc.errors()[0]
        loc = _data_path(data, error["loc"])
        where = Scenario(source, ScenarioFile(), {}, [], [], base_dir, lines).where(loc)
        message = error["msg"].removeprefix("Value error, ")
        if error["type"] == "extra_forbidden":
            message = unknown_key(loc) or message
        raise ScenarioError(f"{where}: {message}") from None
    scenario = Scenario(source, table, {}, [], [], base_dir, lines)
    scenario.robots = _robots(scenario)
    scenario.setup = list(_setup_steps(table))
    scenario.entries = [
        Entry(i, at.tick, at.op, at.args, at.every, at.until) for i, at in enumerate(table.at)
    ]
    _check_traffic(scenario)
    _check_named_robots(scenario)
    dry_run(scenario)
    return scenario


def unknown_key(loc: Sequence[str | int]) -> str | None:
    """What a key the scenario's tables do not have is called instead: the nearest
    valid name and every one there (None where ``loc`` is not in a table)."""
    known = _keys_at(loc[:-1])
    if not loc or known is None:
        return None
    key = str(loc[-1])
    hint = did_you_mean(key, known)
    if len(loc) == 1:
        return f"no such table{hint}; a scenario has {', '.join(known)}"
    table = f"[{loc[0]}]" if len(loc) == 2 else key_name(loc[:-1])
    return f"no such key{hint}; {table} takes {', '.join(known)}"


def _keys_at(loc: Sequence[str | int]) -> list[str] | None:
    """The keys of the table at ``loc`` in a scenario file, from its models."""
    node: Any = ScenarioFile
    for part in loc:
        if isinstance(node, type) and issubclass(node, BaseModel):
            field_info = node.model_fields.get(str(part))
            node = None if field_info is None else field_info.annotation
        else:  # inside a list or a table of tables: its items' type
            args = typing.get_args(node)
            node = args[-1] if args else None
        node = _model_in(node)
    if isinstance(node, type) and issubclass(node, BaseModel):
        return list(node.model_fields)
    return None


def _model_in(annotation: Any) -> Any:
    """The model inside ``X | None``, or the annotation itself."""
    if typing.get_origin(annotation) not in (typing.Union, types.UnionType):
        return annotation
    members = typing.get_args(annotation)
    models = [m for m in members if isinstance(m, type) and issubclass(m, BaseModel)]
    return models[0] if models else annotation


def _data_path(data: Any, loc: Sequence[str | int]) -> Loc:
    # pydantic adds union members and validator names to a location; keep the part
    # that is a path in the file.
    path: list[str | int] = []
    for part in loc:
        in_table = isinstance(data, Mapping) and part in data
        if in_table or (isinstance(data, list) and isinstance(part, int) and part < len(data)):
            data = data[part]
        else:
            if not isinstance(data, Mapping | list):
                break
            path.append(part)  # a missing or unknown key: name it, then stop
            break
        path.append(part)
    return tuple(path)


def _robots(scenario: Scenario) -> dict[str, int]:
    table = scenario.file
    width = len(str(max(table.fleet.count - 1, 0)))
    robots = {
        f"{table.fleet.prefix}{i:0{width}d}": table.fleet.comm_type
        for i in range(table.fleet.count)
    }
    for name, robot in table.robots.items():
        robots[name] = robot.comm_type
    if table.motion.model == "trajectories":
        from commserver.experiments.motion import read_trajectories

        assert table.motion.file is not None
        trajectories = read_trajectories(scenario.base_dir / table.motion.file)
        for name in trajectories.names:
            robots.setdefault(name, 7)
    return robots


# Which control op each table key becomes: key -> (op, its value's argument).  A link
# key becomes the op that shuts the link down, and only when it is false.
SYSTEM_OPS = {
    "range": ("set_range", "range"),
    "delay": ("set_delay", "delay"),
    "delivery_prob": ("set_delivery_prob", "prob"),
}
ROBOT_OPS = {"range": ("set_robot_range", "range")}
PAIR_OPS = {
    "delay": ("set_robot_delay", "delay"),
    "delivery_prob": ("set_robot_delivery_prob", "prob"),
}
LINK_OPS = {
    "link_enabled": "shutdown_all_links",
    "send_link": "shutdown_send_link",
    "receive_link": "shutdown_receive_link",
}


def _table_steps(
    values: Mapping[str, Any], ops: Mapping[str, tuple[str, str]], base: Mapping[str, Any], loc: Loc
) -> list[Step]:
    """The set keys of one table as ops; ``base`` holds the arguments naming its robots."""
    steps = [
        Step(op, {**base, argument: values[key]}, (*loc, key))
        for key, (op, argument) in ops.items()
        if values.get(key) is not None
    ]
    steps += [
        Step(op, dict(base), (*loc, key))
        for key, op in LINK_OPS.items()
        if values.get(key) is False
    ]
    return steps


def _setup_steps(table: ScenarioFile) -> list[Step]:
    """The tables as control ops, in the order they are applied."""
    steps = _table_steps(table.system.model_dump(), SYSTEM_OPS, {}, ("system",))
    for name, robot in table.robots.items():
        loc: Loc = ("robots", name)
        steps += _table_steps(robot.model_dump(), ROBOT_OPS, {"name": name}, loc)
        steps += [
            Step("add_to_group", {"group": g, "name": name}, (*loc, "groups")) for g in robot.groups
        ]
    for group, members in table.groups.items():
        steps += [
            Step("add_to_group", {"group": group, "name": m}, ("groups", group)) for m in members
        ]
    for i, pair in enumerate(table.pairs):
        ends = {"robot1": pair.robot1, "robot2": pair.robot2}
        steps += _table_steps(pair.model_dump(), PAIR_OPS, ends, ("pairs", i))
    return steps


def _check_traffic(scenario: Scenario) -> None:
    for i, traffic in enumerate(scenario.file.traffic):
        names = [] if traffic.senders == "*" else list(traffic.senders)
        for key, name in [*(("senders", n) for n in names), ("to", traffic.to)]:
            if name is not None and name not in scenario.robots:
                raise ScenarioError(
                    f"{scenario.where(('traffic', i, key))}: no robot named {name!r} is declared"
                )


ROBOT_ARGUMENTS = ("name", "robot1", "robot2")  # the op arguments that name a robot


def _check_named_robots(scenario: Scenario) -> None:
    # The model accepts settings for names it has not seen (a preset a robot's hello
    # takes over), so a typo in a scenario would be a silent preset: a scenario names
    # only the robots it declares.
    places: list[tuple[Mapping[str, Any], Loc, bool]] = [
        (step.args, step.loc, False) for step in scenario.setup
    ]
    places += [(entry.args, entry.loc, True) for entry in scenario.entries]
    for args, loc, is_entry in places:
        for argument in ROBOT_ARGUMENTS:
            name = args.get(argument)
            if isinstance(name, str) and name not in scenario.robots:
                key = (*loc, "args", argument) if is_entry else _table_key(loc, argument)
                raise ScenarioError(f"{scenario.where(key)}: {explain_unknown(name)}")


def _table_key(loc: Loc, argument: str) -> Loc:
    # a [[pairs]] entry names its robots as robot1/robot2; other tables by their key
    return (*loc[:2], argument) if loc[0] == "pairs" else loc


def _radio_path(argument: str) -> Loc:
    path: list[str | int] = []
    for part in argument.split("."):
        name, _, index = part.partition("[")
        path.append(name)
        if index.rstrip("]").isdigit():
            path.append(int(index.rstrip("]")))
    return tuple(path)


def _apply_radio(scenario: Scenario, core: CommSystem) -> None:
    """The [radio] table, as the radio models' own profile loader takes it."""
    if not scenario.file.radio:
        return
    try:
        core.load_radio_profile(scenario.file.radio)
    except InvalidArgumentError as exc:
        # The loader names the value as radio.MODEL.PARAM or radio.robot[0].MODEL.PARAM:
        # that is the key's path.
        loc = _radio_path(exc.argument) if exc.argument.startswith("radio") else ("radio",)
        problem = exc.message.partition(": ")[2] or exc.message
        raise ScenarioError(f"{scenario.where(loc)}: {problem}") from exc


# --- applying -------------------------------------------------------------------------
def apply_setup(
    scenario: Scenario, core: CommSystem, *, connected: bool, runner: Runner | None = None
) -> None:
    """Register the scenario's robots, then apply its [radio] profile, its tables and
    its tick-0 entries, in that order.

    ``connected=False`` leaves the robots registered but disconnected, so a robot that
    connects later under the name resumes the record with its settings (serve).
    """
    run = runner or (lambda op, args: run_op(core, op, args))
    for name, comm_type in scenario.robots.items():
        try:
            core.register(name, comm_type)
        except CommServerError as exc:
            raise ScenarioError(
                f"{scenario.where(_robot_loc(scenario, name, exc))}: robot {name!r}: {exc.message}"
            ) from exc
    _apply_radio(scenario, core)
    for step in scenario.setup:
        _run_step(scenario, run, step.op, step.args, step.loc)
    for entry in scenario.entries:
        if entry.tick == 0:
            _run_step(scenario, run, entry.op, entry.args, entry.loc)
    if not connected:
        for name in scenario.robots:
            core.disconnect(name)


def _robot_loc(scenario: Scenario, name: str, exc: CommServerError) -> Loc:
    argument = getattr(exc, "argument", None)
    key = "comm_type" if argument == "comm_type" else None
    if name in scenario.file.robots:
        return ("robots", name, key) if key else ("robots", name)
    if scenario.file.motion.model == "trajectories" and name not in _fleet(scenario):
        return ("motion", "file")
    return ("fleet", key or "prefix")


def _fleet(scenario: Scenario) -> set[str]:
    fleet = scenario.file.fleet
    width = len(str(max(fleet.count - 1, 0)))
    return {f"{fleet.prefix}{i:0{width}d}" for i in range(fleet.count)}


def _run_step(
    scenario: Scenario, run: Runner, op: str, args: Mapping[str, Any], loc: Loc
) -> object:
    try:
        return run(op, args)
    except CommServerError as exc:
        raise ScenarioError(f"{scenario.where(error_loc(loc, exc, args))}: {explain(exc)}") from exc


def error_loc(loc: Loc, exc: CommServerError, args: Mapping[str, Any]) -> Loc:
    """The key an op's refusal points at: the op name, one argument, or the entry."""
    if loc[0] != "at":
        if isinstance(exc, InvalidArgumentError) and exc.argument in ("robot1", "robot2"):
            return (*loc[:2], exc.argument)
        return loc
    if isinstance(exc, UnknownOpError):
        return (*loc, "op")
    if isinstance(exc, InvalidArgumentError) and exc.argument in args:
        return (*loc, "args", exc.argument)
    if isinstance(exc, InvalidArgumentError):
        return (*loc, "args")
    if isinstance(exc, UnknownRobotError):
        named = [key for key, value in args.items() if value == exc.name]
        return (*loc, "args", named[0]) if named else (*loc, "args")
    return loc


def explain(exc: CommServerError) -> str:
    """An op's refusal, worded for a scenario file."""
    if isinstance(exc, UnknownRobotError):
        return explain_unknown(exc.name)
    return exc.message


def explain_unknown(name: str) -> str:
    """A robot the scenario names but does not declare."""
    return f"no robot named {name!r} is declared (add a [robots.{name}] table or a [fleet])"


def dry_run(scenario: Scenario) -> None:
    """Apply the setup and each timeline entry once, in timeline order, on a scratch model."""
    core = CommSystem(0)
    apply_setup(scenario, core, connected=True)
    run: Runner = lambda op, args: run_op(core, op, args)  # noqa: E731 - one-line adapter
    for entry in sorted(scenario.entries, key=lambda e: (e.tick, e.index)):
        if entry.tick > 0:
            _run_step(scenario, run, entry.op, entry.args, entry.loc)
