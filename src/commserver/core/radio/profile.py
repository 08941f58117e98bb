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

from commserver.core import medium
from commserver.core.params import Changes, ParamStore, Scope
from commserver.core.radio import MODELS, ROLE_MODELS
from commserver.core.validate import check_name
from commserver.exceptions import InvalidArgumentError, did_you_mean
from commserver.quoting import clip

SCOPED: dict[str, tuple[str, ...]] = {
    "robot": ("name",),
    "pair": ("robot1", "robot2"),
    "link": ("sender", "receiver"),
}
Plan = list[tuple[Scope, tuple[str, ...], Changes]]
# Every model a profile may hold: the medium's are read by ``MediumOps`` before this
# loader sees the rest, but an error here lists them all.
ALL_MODELS = (*MODELS, *medium.MODELS)
ROBOT_MODELS = (*ROLE_MODELS, *medium.ROBOT_MODELS)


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
            hint = did_you_mean(str(key), [*ALL_MODELS, *SCOPED, "link_stats"])
            raise InvalidArgumentError(
                f"radio.{clip(str(key))}",
                f"is not a model or scope{hint}; the models are {', '.join(ALL_MODELS)}; "
                f"the scopes {', '.join(SCOPED)}; and link_stats",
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
                allowed = ROBOT_MODELS if scope == "robot" else tuple(MODELS)
                raise InvalidArgumentError(
                    f"{at}.{clip(str(model))}",
                    f"is not a model set per {scope}; those are {', '.join(allowed)}",
                )
            plan.append((scope, names, _model(store, f"{at}.{model}", model, params, scope)))  # type: ignore[arg-type]
    return plan


def _model(store: ParamStore, at: str, model: str, params: object, scope: Scope) -> Changes:
    try:
        return store.check(model, params, scope)
    except InvalidArgumentError as exc:
        name = exc.argument.removeprefix("params")
        raise InvalidArgumentError(f"{at}{name}", exc.message.partition(": ")[2]) from None


def apply_plan(store: ParamStore, plan: Plan) -> None:
    """Write a checked plan into the store, then check the rules across parameters on
    every link: if one fails, the store is put back as it was."""
    before = store.snapshot()
    for scope, names, changes in plan:
        store.apply(store.scope_values(scope, *names), changes)
    try:
        store.check_rules()
    except InvalidArgumentError as exc:
        store.restore(before)
        raise InvalidArgumentError(
            f"radio.{exc.argument}", exc.message.partition(": ")[2]
        ) from None
