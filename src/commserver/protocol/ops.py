"""The control panel's operations: op names and args to CommSystem calls, sans I/O.

Op names are the seed's CommunicationsSystem methods in snake_case.  Each op declares
its arguments in order; a missing or unexpected one raises InvalidArgumentError naming
it, and the core checks each value and names it too.  A range of -1 or null is not
set (a copy's range is the sum of the set ones, User Manual 4.2: unlimited only when
neither system nor sender sets one); a probability or pair delay of null is not set.
Setters answer with the state they set.
"""

from __future__ import annotations

import json
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from typing import Any, Literal

from commserver.core import CommSystem
from commserver.exceptions import InvalidArgumentError, UnknownOpError, did_you_mean
from commserver.quoting import clip, quote


def _string(argument: str, value: object) -> str:
    if not isinstance(value, str):
        raise InvalidArgumentError(argument, f"must be a string, not {quote(value)}")
    return value


def _range(argument: str, value: object) -> object:
    # The seed's -1 means "not set" (as null does); the core checks everything else.
    if not isinstance(value, bool) and isinstance(value, int | float) and value == -1:
        return None
    return value


def _bool(argument: str, value: object) -> bool:
    if not isinstance(value, bool):
        raise InvalidArgumentError(argument, f"must be true or false, not {quote(value)}")
    return value


def _value(argument: str, value: object) -> object:
    return value  # checked by the core, which names the argument


@dataclass(frozen=True, slots=True)
class Op:
    """One operation: its arguments in call order, and what it does with them."""

    args: tuple[tuple[str, Callable[[str, object], object]], ...]
    run: Callable[..., object]
    doc: str
    read_only: bool = False  # changes nothing: not logged as a control change
    defaults: Mapping[str, object] = field(default_factory=dict)  # optional args
    server: bool = False  # runs on the server's worlds (a WorldHost), not one world's core


NAME = (("name", _string),)
PAIR = (("robot1", _string), ("robot2", _string))
GROUP = (("group", _string), ("name", _string))


def _robot(method: str, doc: str, *extra: tuple[str, Callable[[str, object], object]]) -> Op:
    def run(system: CommSystem, name: str, *values: object) -> object:
        getattr(system, method)(name, *values)
        return system.get_robot(name)

    return Op((*NAME, *extra), run, doc)


def _system(method: str, doc: str, *args: tuple[str, Callable[[str, object], object]]) -> Op:
    def run(system: CommSystem, *values: object) -> object:
        getattr(system, method)(*values)
        return system.get_system()

    return Op(args, run, doc)


def _read(
    args: tuple[tuple[str, Callable[[str, object], object]], ...],
    run: Callable[..., object],
    doc: str,
) -> Op:
    return Op(args, run, doc, read_only=True)


def _pair(method: str, arg: str, doc: str) -> Op:
    def run(system: CommSystem, robot1: str, robot2: str, value: object) -> object:
        getattr(system, method)(robot1, robot2, value)
        return pair_view(system, robot1, robot2)

    return Op((*PAIR, (arg, _value)), run, doc)


def pair_view(system: CommSystem, robot1: str, robot2: str) -> dict[str, object]:
    """Both pair parameters of a robot pair."""
    return {
        "robot1": robot1,
        "robot2": robot2,
        "delay": system.get_robot_delay(robot1, robot2),
        "delivery_prob": system.get_robot_delivery_prob(robot1, robot2),
    }


OPS: dict[str, Op] = {
    "startup_all_links": _system("startup_all_links", "enable the system link"),
    "shutdown_all_links": _system("shutdown_all_links", "disable the system link"),
    "set_range": _system(
        "set_range", "system range (-1/null: not set; ranges add up)", ("range", _range)
    ),
    "set_delay": _system("set_delay", "system delay in ticks", ("delay", _value)),
    "set_delivery_prob": _system(
        "set_delivery_prob", "system delivery probability 0-100 (null: not set)", ("prob", _value)
    ),
    "get_system": _read((), lambda s: s.get_system(), "system parameters and tick"),
    "startup_send_link": _robot("startup_send_link", "enable a robot's send link"),
    "shutdown_send_link": _robot("shutdown_send_link", "disable a robot's send link"),
    "startup_receive_link": _robot("startup_receive_link", "enable a robot's receive link"),
    "shutdown_receive_link": _robot("shutdown_receive_link", "disable a robot's receive link"),
    "enable_broadcast": _robot("enable_broadcast", "give a robot broadcast"),
    "disable_broadcast": _robot("disable_broadcast", "take broadcast away"),
    "enable_p2p": _robot("enable_p2p", "give a robot point-to-point"),
    "disable_p2p": _robot("disable_p2p", "take point-to-point away"),
    "enable_multicast": _robot("enable_multicast", "give a robot multicast"),
    "disable_multicast": _robot("disable_multicast", "take multicast away"),
    "set_robot_range": _robot(
        "set_robot_range",
        "a robot's own range (-1/null: not set; ranges add up)",
        ("range", _range),
    ),
    "get_robot": _read(NAME, lambda s, name: s.get_robot(name), "a robot's full record"),
    "is_robot_exist": _read(NAME, lambda s, name: s.is_robot_exist(name), "is it registered"),
    "list_robots": _read((), lambda s: s.list_robots(), "every registered robot"),
    "remove_robot": Op(NAME, lambda s, name: s.remove_robot(name), "forget a robot"),
    "set_robot_delay": _pair("set_robot_delay", "delay", "pair delay (null unsets)"),
    "get_robot_delay": _read(PAIR, lambda s, a, b: s.get_robot_delay(a, b), "pair delay"),
    "set_robot_delivery_prob": _pair(
        "set_robot_delivery_prob", "prob", "pair delivery probability (null unsets)"
    ),
    "get_robot_delivery_prob": _read(
        PAIR, lambda s, a, b: s.get_robot_delivery_prob(a, b), "pair delivery probability"
    ),
    "list_groups": _read((), lambda s: s.list_groups(), "every group and its members"),
    "add_to_group": Op(GROUP, lambda s, g, n: s.add_to_group(g, n), "add a member"),
    "remove_from_group": Op(GROUP, lambda s, g, n: s.remove_from_group(g, n), "remove one"),
    "stats": _read((), lambda s: s.snapshot_stats(), "accounting counters"),
    "list_pairs": _read((), lambda s: s.list_pairs(), "every pair with a parameter set"),
    "reset": Op(
        (("remove_robots", _bool),),
        lambda s, remove: {"removed": s.reset(remove)},
        "parameters, pairs, presets, groups and counters back to defaults; robots stay "
        "unless remove_robots",
        defaults={"remove_robots": False},
    ),
    "get_config": _read((), lambda s: s.get_config(), "the seed and every effective setting"),
}
# --- radio v2: every model's parameters at every scope (generated from the model table)
LINK = (("sender", _string), ("receiver", _string))
PARAMS_ARG = (("params", _value),)
RADIO_SCOPES: dict[str, tuple[str, tuple[tuple[str, Callable[[str, object], object]], ...]]] = {
    "": ("system", ()),
    "robot_": ("robot", NAME),
    "pair_": ("pair", PAIR),
    "link_": ("link", LINK),
}


def _radio(model: str, scope: str, names: tuple[tuple[str, Any], ...], setter: bool) -> Op:
    def run(system: CommSystem, *values: object) -> object:
        robots = [str(v) for v in values[: len(names)]]
        if setter:
            params = values[len(names)]
            return system.set_radio_params(model, params, scope, *robots)  # type: ignore[arg-type]
        return system.get_radio_params(model, scope, *robots)  # type: ignore[arg-type]

    where = {
        "system": "system-wide",
        "robot": "a robot's own",
        "pair": "a pair's",
        "link": "a directed link's",
    }[scope]
    doc = f"{where} {model} parameters" + (" (null unsets one)" if setter else "")
    if setter:
        return Op((*names, *PARAMS_ARG), run, doc)
    return _read(names, run, doc)


def radio_ops() -> dict[str, Op]:
    """set_/get_ + [robot_|pair_|link_] + model for every model and scope it has."""
    from commserver.core.radio import MODELS, ROLE_MODELS

    ops: dict[str, Op] = {}
    for model in MODELS:
        for prefix, (scope, names) in RADIO_SCOPES.items():
            if scope == "robot" and model not in ROLE_MODELS:
                continue
            ops[f"set_{prefix}{model}"] = _radio(model, scope, names, setter=True)
            ops[f"get_{prefix}{model}"] = _radio(model, scope, names, setter=False)
    ops["get_link_radio"] = _read(
        LINK,
        lambda s, a, b: s.effective_radio(a, b),
        "a directed link's effective radio parameters, each with its source scope",
    )
    ops["set_link_stats"] = Op(
        (("enabled", _value),),
        lambda s, on: (s.set_link_stats(on), {"enabled": on})[1],
        "count attempts, deliveries and drops per directed link",
    )
    ops["link_stats"] = Op(
        (("query", _value),),
        lambda s, q: s.query_link_stats(q),
        "per-link counters: {sender, receiver}, {robot} or {top} (default the top 20)",
        read_only=True,
        defaults={"query": {"top": 20}},
    )
    return ops


OPS.update(radio_ops())
# --- worlds: these run on the server's registry of worlds (server/worlds.py), not a core
OPTIONAL_INT = (("seed", _value), ("radio", _value))
OPS["create_world"] = Op(
    (*NAME, *OPTIONAL_INT),
    lambda host, name, seed, radio: host.create_world(name, seed, radio),
    "a new isolated world (seed: default the server's; radio: a [radio] table)",
    defaults={"seed": None, "radio": None},
    server=True,
)
OPS["list_worlds"] = Op(
    (),
    lambda host: host.list_worlds(),
    "every world: its seed, tick, robots, connections (and, in a fleet, its worker)",
    read_only=True,
    server=True,
)
OPS["remove_world"] = Op(
    NAME,
    lambda host, name: host.remove_world(name),
    "forget a world; its connections are closed with world_removed",
    server=True,
)


# --- radio v2 part 2: the shared medium, at system and robot scope (from its model table)
def _medium(model: str, robot: bool, setter: bool) -> Op:
    names = NAME if robot else ()

    def run(system: CommSystem, *values: object) -> object:
        scope: Literal["system", "robot"] = "robot" if robot else "system"
        robots = [str(v) for v in values[: len(names)]]
        if setter:
            params = values[len(names)]
            return system.set_medium_params(model, params, scope, *robots)  # type: ignore[arg-type]
        return system.get_medium_params(model, scope, *robots)

    where = "a robot's own" if robot else "system-wide"
    doc = f"{where} {model} parameters (the medium)" + (" (null unsets one)" if setter else "")
    if setter:
        return Op((*names, *PARAMS_ARG), run, doc)
    return _read(names, run, doc)


def medium_ops() -> dict[str, Op]:
    """set_/get_ + [robot_] + model for every medium model, and get_tx_queue."""
    from commserver.core.medium import MODELS, ROBOT_MODELS

    ops: dict[str, Op] = {}
    for model in MODELS:
        for robot in (False, True) if model in ROBOT_MODELS else (False,):
            prefix = "robot_" if robot else ""
            ops[f"set_{prefix}{model}"] = _medium(model, robot, setter=True)
            ops[f"get_{prefix}{model}"] = _medium(model, robot, setter=False)
    ops["get_tx_queue"] = _read(
        NAME,
        lambda s, name: s.get_tx_queue(name),
        "a robot's transmit queue: depth in messages and bytes, rate and bounds",
    )
    return ops


OPS.update(medium_ops())


# Stream ops act on the control connection, not the model: the control endpoint runs
# them itself (server/control.py, server/subscription.py checks the options).
OPS["subscribe"] = Op(
    (("detail", _bool), ("links", _bool), ("positions", _bool), ("sample", _value)),
    lambda s, *options: None,
    "start event frames on this connection (protocol/control.md, Live events)",
    defaults={"detail": False, "links": False, "positions": True, "sample": 200},
)
OPS["unsubscribe"] = Op((), lambda s: None, "stop the event frames")
OPS["list_ops"] = _read((), lambda s: {name: op_signature(name) for name in OPS}, "every op")


def op_signature(name: str) -> str:
    """``name(arg, ...) - doc`` for one op."""
    op = OPS[name]
    args = [arg if arg not in op.defaults else f"{arg}={op.defaults[arg]!r}" for arg, _ in op.args]
    return f"{name}({', '.join(args)}) - {op.doc}"


def run_op(system: Any, op: str, args: Mapping[str, Any]) -> object:
    """Check the args of ``op`` and run it on ``system`` (a world's CommSystem, or the
    server's WorldHost for ``server`` ops); raises UnknownOpError or a ModelError."""
    spec = OPS.get(op)
    if spec is None:
        raise UnknownOpError(op, OPS)
    expected = [arg for arg, _ in spec.args]
    unexpected = sorted(set(args) - set(expected))
    if unexpected:
        hint = did_you_mean(unexpected[0], expected)
        if not hint and "params" in expected:  # a model's parameter given at the top level
            key = json.dumps(clip(unexpected[0]))
            hint = f": a model's parameters go in params, as params={{{key}: ...}}"
        raise InvalidArgumentError(
            clip(unexpected[0]), f"{op} takes no argument {quote(unexpected[0])}{hint}"
        )
    missing = [arg for arg in expected if arg not in args and arg not in spec.defaults]
    if missing:
        raise InvalidArgumentError(missing[0], f"{op} needs the argument {quote(missing[0])}")
    values = [convert(arg, args.get(arg, spec.defaults.get(arg))) for arg, convert in spec.args]
    record = getattr(system, "record_op", None)  # a traced core (serve --trace) records it
    if record is not None and not spec.read_only:
        return record(op, dict(args), lambda: spec.run(system, *values))
    return spec.run(system, *values)
