"""The shared medium's operations: each model's parameters at system and robot scope,
a robot's transmit queue, and the medium part of a ``[radio]`` profile.

Every setter checks all its values first and changes nothing on an error, which names
the argument (``params.tx_bits_per_tick``).  A value of None unsets it at that scope.
"""

from __future__ import annotations

from collections.abc import Mapping

from commserver.core.medium import MODELS, ROBOT_MODELS, Medium, RobotMedium
from commserver.core.params import Changes, Scope, Value
from commserver.core.radio_ops import RadioOps
from commserver.core.robots import Robots
from commserver.core.state import ModelState
from commserver.core.validate import check_name
from commserver.exceptions import InvalidArgumentError
from commserver.quoting import quote


class MediumOps:
    """set_/get_ medium parameters, get_tx_queue, the medium in get_robot, and the
    whole radio profile (the radio's models and the medium's)."""

    __slots__ = ("_radio_ops", "_robots", "_state", "medium", "profile")

    def __init__(
        self, state: ModelState, medium: Medium, radio_ops: RadioOps, robots: Robots
    ) -> None:
        self._state = state
        self.medium = medium
        self._radio_ops = radio_ops
        self._robots = robots
        self.profile: Mapping[str, object] | None = None  # the loaded radio profile

    def set_medium_params(
        self, model: str, params: Mapping[str, object], scope: Scope = "system", *names: str
    ) -> dict[str, Value]:
        """Set some of a medium model's parameters at system or robot scope."""
        self._check_medium_scope(model, scope, names)
        store = self.medium.params
        store.apply(store.scope_values(scope, *names), store.check(model, params, scope))
        self._medium_changed()
        return self.get_medium_params(model, scope, *names)

    def get_medium_params(
        self, model: str, scope: Scope = "system", *names: str
    ) -> dict[str, Value]:
        """The parameters of a medium model set at one scope (unset ones are absent)."""
        self._check_medium_scope(model, scope, names)
        values = self.medium.params.peek(scope, *names)
        prefix = f"{model}."
        return {k[len(prefix) :]: v for k, v in sorted(values.items()) if k.startswith(prefix)}

    def _check_medium_scope(self, model: str, scope: Scope, names: tuple[str, ...]) -> None:
        if model not in MODELS:
            raise InvalidArgumentError(
                "model", f"must be one of {', '.join(MODELS)}, not {quote(model)}"
            )
        if scope not in ("system", "robot"):
            raise InvalidArgumentError("scope", f"{model} is set system-wide or per robot")
        if scope == "robot" and model not in ROBOT_MODELS:
            raise InvalidArgumentError("name", f"{model} has no per-robot parameters")
        if len(names) != (scope == "robot"):
            raise InvalidArgumentError(
                "scope", f"{scope} scope takes {int(scope == 'robot')} names"
            )
        for name in names:
            self._state.record(name)

    def _medium_changed(self) -> None:
        self.medium.refresh()
        self._state.stats.show_transmitting = self.medium.seen
        self._radio_ops.refresh_forced()  # the medium needs the per-copy path too

    def get_tx_queue(self, name: str) -> dict[str, object]:
        """A robot's transmit queue: depth in messages and bytes, and its bounds."""
        self._state.record(name)
        values = self.medium.of(name)
        robot = self.medium.robots.get(name)
        return {
            "name": name,
            "tick": self._state.tick,
            "messages": len(robot.queue) if robot else 0,
            "bytes": robot.queue.bytes if robot else 0,
            "tx_bits_per_tick": values["bandwidth.tx_bits_per_tick"],
            "queue_messages": values["bandwidth.queue_messages"],
            "queue_bytes": values["bandwidth.queue_bytes"],
        }

    def get_robot(self, name: str) -> dict[str, object]:
        """One robot's full record; with the medium ever on, its ``medium`` part too."""
        view = self._robots.get_robot(name)
        if self.medium.seen:
            view["medium"] = (self.medium.robots.get(name) or RobotMedium()).snapshot()
        return view

    def load_radio_profile(self, profile: Mapping[str, object]) -> None:
        """As ``RadioOps.load_radio_profile``, with the medium's models too: as tables
        (``[radio.bandwidth]``) and inside ``[[radio.robot]]`` entries."""
        if not isinstance(profile, Mapping):
            raise InvalidArgumentError("radio", "must be a table of models")
        plan: list[tuple[Scope, tuple[str, ...], Changes]] = []
        rest = {k: v for k, v in profile.items() if k not in MODELS}
        for model in (m for m in profile if m in MODELS):
            plan.append(("system", (), self._check_entry(f"radio.{model}", model, profile[model])))
        entries = rest.get("robot")
        if isinstance(entries, list):
            rest["robot"] = [self._robot_entry(i, e, plan) for i, e in enumerate(entries)]
        self._radio_ops.load_radio_profile(rest)
        self.profile = profile  # all of it: a reset applies the medium's part anew too
        store = self.medium.params
        for scope, names, changes in plan:
            store.apply(store.scope_values(scope, *names), changes)
        self._medium_changed()

    def _robot_entry(
        self, index: int, entry: object, plan: list[tuple[Scope, tuple[str, ...], Changes]]
    ) -> object:
        """A ``[[radio.robot]]`` entry's medium models into ``plan``; the rest returned."""
        if not isinstance(entry, Mapping) or not any(k in MODELS for k in entry):
            return entry
        at = f"radio.robot[{index}]"
        name = check_name(entry.get("name"), f"{at}.name", self._state.max_name_length)
        for model in (m for m in entry if m in MODELS):
            changes = self._check_entry(f"{at}.{model}", model, entry[model], "robot")
            plan.append(("robot", (name,), changes))
        return {k: v for k, v in entry.items() if k not in MODELS}

    def _check_entry(self, at: str, model: str, params: object, scope: Scope = "system") -> Changes:
        try:
            return self.medium.params.check(model, params, scope)
        except InvalidArgumentError as exc:
            name = exc.argument.removeprefix("params")
            raise InvalidArgumentError(f"{at}{name}", exc.message.partition(": ")[2]) from None
