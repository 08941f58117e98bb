"""What a form needs to know about an op, generated from the op table (``ops.OPS``) and
the radio and medium parameter tables: each argument's type and default, the
parameters a ``params`` argument takes (name, type, default, role, doc), and a topic
to group the ops by.  The web panel builds its typed forms from this (``/api/ops``).

Each parameter also carries its unit and its bounds from the parameter table
(``core/params.py``): ``accepts`` in words (the same text the docs and the error
messages print), and ``min``/``max`` or ``options`` where the bounds have them.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

from commserver.core import medium, radio
from commserver.core.params import Choice, Integer, Param, Real, Reals
from commserver.protocol import ops as table

ARG_TYPES: dict[Callable[[str, object], object], str] = {
    table._string: "string",  # the table's own checkers, read not called
    table._bool: "boolean",
    table._range: "number",
    table._value: "json",
}
SCOPE_PREFIXES = ("robot_", "pair_", "link_", "")


def describe(name: str, op: table.Op) -> dict[str, Any]:
    """The op's row in ``/api/ops``: name, args, doc, read_only, fields, params, topic."""
    fields = [_field(arg, check, op) for arg, check in op.args]
    params = _params(name) if any(arg == "params" for arg, _ in op.args) else []
    return {
        "name": name,
        "args": [arg for arg, _ in op.args],
        "doc": op.doc,
        "read_only": op.read_only,
        "fields": fields,
        "params": params,
        "topic": topic(name, op),
    }


def _field(arg: str, check: Callable[[str, object], object], op: table.Op) -> dict[str, Any]:
    field: dict[str, Any] = {"name": arg, "type": ARG_TYPES.get(check, "json")}
    if arg in op.defaults:
        field["default"] = op.defaults[arg]
        field["optional"] = True
    return field


def _model(name: str) -> tuple[str, tuple[Param, ...]] | None:
    """The radio or medium model a set_/get_ op is about, with its parameter rows."""
    for verb in ("set_", "get_"):
        if not name.startswith(verb):
            continue
        rest = name[len(verb) :]
        for prefix in SCOPE_PREFIXES:
            if rest.startswith(prefix):
                model = rest[len(prefix) :]
                for models in (radio.MODELS, medium.MODELS):
                    if model in models:
                        return model, models[model]
    return None


def _params(name: str) -> list[dict[str, Any]]:
    found = _model(name)
    if found is None:
        return []
    robot_scope = name.startswith(("set_robot_", "get_robot_"))
    return [
        {
            "name": p.name,
            "type": _value_type(p.default),
            "default": list(p.default) if isinstance(p.default, tuple) else p.default,
            "role": p.role,
            "doc": p.doc,
            "unit": p.unit,
            "accepts": p.check.describe(),
            **_limits(p),
        }
        for p in found[1]
        if not robot_scope or p.role is not None  # per robot: only a role's parameters
    ]


def _limits(param: Param) -> dict[str, Any]:
    """``min``/``max`` of a number (each item's, for a list), or a choice's ``options``."""
    check = param.check.each if isinstance(param.check, Reals) else param.check
    if isinstance(check, Real | Integer):
        return {"min": check.low, "max": check.high}
    if isinstance(check, Choice):
        return {"options": list(check.options)}
    return {}


def _value_type(default: object) -> str:
    if isinstance(default, tuple):
        return "numbers"
    if isinstance(default, int):
        return "integer"
    if isinstance(default, float):
        return "number"
    return "string"


def topic(name: str, op: table.Op) -> str:
    """The group an op is listed under: worlds, radio/medium by model, links, robots,
    pairs, groups or system."""
    if op.server:
        return "worlds"
    found = _model(name)
    if found is not None:
        kind = "radio" if found[0] in radio.MODELS else "medium"
        return f"{kind}: {found[0]}"
    args = [arg for arg, _ in op.args]
    if "sender" in args or "link" in name:
        return "links"
    if args[:1] == ["group"]:
        return "groups"
    if args[:2] == ["robot1", "robot2"]:
        return "pairs"
    if args[:1] == ["name"]:
        return "robots"
    return "system"
