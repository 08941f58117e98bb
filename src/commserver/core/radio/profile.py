"""A radio profile: the ``[radio]`` table of a TOML file, as one mapping.

System-wide models are tables (``[radio.path_loss]``); ``link_stats = true`` switches the
per-link counters on; arrays of tables set the other scopes for names that need not be
registered yet: ``[[radio.robot]]`` (``name``), ``[[radio.pair]]`` (``robot1``,
``robot2``) and ``[[radio.link]]`` (``sender``, ``receiver``, directed), each with model
tables of its own.  Everything is checked before anything applies; an error names
its place (``radio.link[0].burst_loss.p``).
"""

from __future__ import annotations

from collections.abc import Mapping

from commserver.core.params import Changes, ParamStore, Scope
from commserver.core.radio import MODELS, ROLE_MODELS
from commserver.core.validate import check_name
from commserver.exceptions import InvalidArgumentError, did_you_mean

SCOPED: dict[str, tuple[str, ...]] = {
    "robot": ("name",),
    "pair": ("robot1", "robot2"),
    "link": ("sender", "receiver"),
}
Plan = list[tuple[Scope, tuple[str, ...], Changes]]


def check_profile(store: ParamStore, profile: Mapping[str, object], max_name: int) -> Plan:
    """Every change the profile makes, checked; ``link_stats`` is the caller's."""
    plan: Plan = []
    for key, value in profile.items():
        if key == "link_stats":
            continue
        if key in SCOPED:
            plan += _scoped(store, key, value, max_name)
        elif key in MODELS:
            plan.append(("system", (), _model(store, f"radio.{key}", key, value, "system")))
        else:
            from commserver.core.medium import MODELS as MEDIUM  # the medium's tables too

            hint = did_you_mean(key, [*MODELS, *MEDIUM, *SCOPED, "link_stats"])
            raise InvalidArgumentError(
                f"radio.{key}",
                f"is not a model or scope{hint}; the models "
                f"are {', '.join(MODELS)} and the medium's {', '.join(MEDIUM)}; the scopes "
                f"{', '.join(SCOPED)}; and link_stats",
            )
    return plan


def _scoped(store: ParamStore, scope: str, entries: object, max_name: int) -> Plan:
    where = f"radio.{scope}"
    if not isinstance(entries, list):
        raise InvalidArgumentError(where, f"must be an array of tables ([[{where}]])")
    plan: Plan = []
    for index, entry in enumerate(entries):
        at = f"{where}[{index}]"
        if not isinstance(entry, Mapping):
            raise InvalidArgumentError(at, "must be a table")
        keys = SCOPED[scope]
        names = tuple(check_name(entry.get(k), f"{at}.{k}", max_name) for k in keys)
        if len(names) == 2 and names[0] == names[1]:
            raise InvalidArgumentError(f"{at}.{keys[1]}", f"must differ from {keys[0]}")
        for model, params in entry.items():
            if model in keys:
                continue
            if model not in MODELS or (scope == "robot" and model not in ROLE_MODELS):
                raise InvalidArgumentError(f"{at}.{model}", f"is not a model set per {scope}")
            plan.append((scope, names, _model(store, f"{at}.{model}", model, params, scope)))  # type: ignore[arg-type]
    return plan


def _model(store: ParamStore, at: str, model: str, params: object, scope: Scope) -> Changes:
    try:
        return store.check(model, params, scope)
    except InvalidArgumentError as exc:
        name = exc.argument.removeprefix("params")
        raise InvalidArgumentError(f"{at}{name}", exc.message.partition(": ")[2]) from None


def apply_plan(store: ParamStore, plan: Plan) -> None:
    """Write a checked plan into the store."""
    for scope, names, changes in plan:
        store.apply(store.scope_values(scope, *names), changes)
