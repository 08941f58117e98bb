"""Radio v2's operations: each model's parameters at each scope, obstruction, link
statistics, the outcome feed and delivery metadata.

Every setter checks all its values first and changes nothing on an error, which names
the argument (``params.exponent``).  A value of None unsets it at that scope.
"""

from __future__ import annotations

from collections.abc import Iterable, Mapping

from commserver.core.ledger import Ledger
from commserver.core.medium import Medium
from commserver.core.outcomes import Sink
from commserver.core.params import Scope, Value
from commserver.core.radio import MODELS, ROLE_MODELS
from commserver.core.radio.obstruction import Row, check_row
from commserver.core.radio.profile import apply_plan, check_profile
from commserver.core.radio_path import RadioPath
from commserver.core.state import ModelState
from commserver.core.validate import check_name
from commserver.exceptions import InvalidArgumentError
from commserver.quoting import quote

SCOPES: tuple[Scope, ...] = ("system", "robot", "pair", "link")
ACTIVE_WHEN = (  # a model is on while this parameter is not 0 / "off"
    ("ramp", "ramp.zero_range"),
    ("path_loss", "path_loss.kind"),
    ("burst_loss", "burst_loss.p"),
    ("duplication", "duplication.prob"),
    ("propagation", "propagation.speed"),
    ("jitter", "jitter.amount"),
    ("reorder", "reorder.prob"),
)
MAX_TOP = 10_000
LINK_ARGS = ("sender", "receiver")


class RadioOps:
    """Radio parameters at system, robot, pair and directed-link scope; what is observed."""

    __slots__ = ("_ledger", "_medium", "_path", "_state")

    def __init__(self, state: ModelState, path: RadioPath, ledger: Ledger, medium: Medium) -> None:
        self._state = state
        self._path = path
        self._ledger = ledger
        self._medium = medium  # it needs the per-copy path too (contention, TTL per copy)

    def set_radio_params(
        self, model: str, params: Mapping[str, object], scope: Scope = "system", *names: str
    ) -> dict[str, Value]:
        """Set some of a model's parameters at one scope; return that scope's values."""
        self._check_scope(model, scope, names)
        changes = self._path.pipeline.params.check(model, params, scope)
        self._path.pipeline.params.set(scope, names, changes)  # the rules too; all or nothing
        self._path.pipeline.refresh()
        return self.get_radio_params(model, scope, *names)

    def get_radio_params(
        self, model: str, scope: Scope = "system", *names: str
    ) -> dict[str, Value]:
        """The parameters of a model set at one scope (unset ones are absent)."""
        self._check_scope(model, scope, names)
        values = self._path.pipeline.params.peek(scope, *names)
        prefix = f"{model}."
        return {k[len(prefix) :]: v for k, v in sorted(values.items()) if k.startswith(prefix)}

    def _check_scope(self, model: str, scope: Scope, names: tuple[str, ...]) -> None:
        if model not in MODELS:
            raise InvalidArgumentError(
                "model", f"must be one of {', '.join(MODELS)}, not {quote(model)}"
            )
        if scope == "robot" and model not in ROLE_MODELS:
            raise InvalidArgumentError("name", f"{model} has no per-robot parameters")
        wanted = {"system": 0, "robot": 1, "pair": 2, "link": 2}[scope]
        if len(names) != wanted:
            raise InvalidArgumentError("scope", f"{scope} scope takes {wanted} robot names")
        # A name need not be registered yet (as in a profile and the thesis's pair ops):
        # a scenario sets its links up before its robots connect.
        arguments = {"robot": ("name",), "pair": ("robot1", "robot2"), "link": LINK_ARGS}
        for index, name in enumerate(names):
            check_name(name, arguments[scope][index], self._state.max_name_length)
            if index == 1 and name == names[0]:
                argument = arguments[scope][1]
                raise InvalidArgumentError(argument, f"must name a robot other than {names[0]}")

    def effective_radio(self, sender: str, receiver: str) -> dict[str, object]:
        """Every radio parameter of the directed link sender -> receiver, each with the
        scope it came from, plus the thesis's own parameters and which stages are on."""
        self._check_scope("ramp", "link", (sender, receiver))
        store = self._path.pipeline.params
        models: dict[str, dict[str, object]] = {}
        for key, param in store.table.items():
            value, source = store.resolve(key, sender, receiver)
            shown = list(value) if isinstance(value, tuple) else value
            models.setdefault(param.model, {})[param.name] = {"value": shown, "source": source}
        values = self._path.pipeline.link(sender, receiver).values
        stages = [model for model, key in ACTIVE_WHEN if values[key] not in (0, 0.0, "off")]
        obstruction = self._path.pipeline.obstructions.get(sender, receiver)
        models["obstruction"] = {
            "blocked": {
                "value": bool(obstruction and obstruction.blocked),
                "source": "environment",
            },
            "extra_loss_db": {
                "value": obstruction.extra_loss_db if obstruction else 0.0,
                "source": "environment",
            },
        }
        return {"sender": sender, "receiver": receiver, "models": models, "active": stages}

    # --- obstruction (pushed by the environment) -----------------------------------
    def check_obstructions(self, rows: Iterable[object]) -> list[Row]:
        """Check every obstruction row (all before any applies), and the store's bound."""
        checked = [check_row(row, i, self._state.max_name_length) for i, row in enumerate(rows)]
        self._path.pipeline.obstructions.check_room(checked)
        return checked

    def set_obstructions(self, rows: Iterable[object]) -> None:
        """Apply obstruction rows ``{a, b, blocked, extra_loss_db, directed}``."""
        self.apply_obstructions(self.check_obstructions(rows))

    def apply_obstructions(self, checked: list[Row]) -> None:
        """Apply rows ``check_obstructions`` accepted."""
        if checked:
            self._path.pipeline.obstructions.apply(checked)
            self._path.pipeline.refresh()

    # --- what is observed ----------------------------------------------------------
    def set_link_stats(self, enabled: bool) -> None:
        """Count per directed link (this puts every copy on the radio path)."""
        if not isinstance(enabled, bool):
            raise InvalidArgumentError("enabled", f"must be true or false, not {quote(enabled)}")
        self._ledger.link_stats.enabled = enabled
        self.refresh_forced()

    def query_link_stats(self, query: Mapping[str, object]) -> dict[str, object]:
        """``{sender, receiver}``, ``{robot}`` or ``{top}``: rows of link counters."""
        if not isinstance(query, Mapping):
            raise InvalidArgumentError(
                "query", "must be an object: {sender, receiver}, {robot} or {top}"
            )
        keys = set(query)
        stats = self._ledger.link_stats
        if keys == {"sender", "receiver"}:
            rows = stats.one(*(self._query_name(query, k) for k in ("sender", "receiver")))
        elif keys == {"robot"}:
            rows = stats.of_robot(self._query_name(query, "robot"))
        elif keys == {"top"}:
            top = query["top"]
            if isinstance(top, bool) or not isinstance(top, int) or not 1 <= top <= MAX_TOP:
                raise InvalidArgumentError(
                    "query.top", f"must be an integer from 1 to {MAX_TOP}, not {quote(top)}"
                )
            rows = stats.top(top)
        else:
            raise InvalidArgumentError("query", "must hold sender and receiver, robot, or top")
        return {"enabled": stats.enabled, "links": rows}

    def _query_name(self, query: Mapping[str, object], key: str) -> str:
        value = query[key]
        if not isinstance(value, str):
            raise InvalidArgumentError(f"query.{key}", f"must be a robot name, not {quote(value)}")
        return value

    def attach_sink(self, sink: Sink) -> None:
        """Send every outcome record to ``sink`` (see ``outcomes.py``)."""
        self._ledger.outcomes.attach(sink)
        self.refresh_forced()

    def detach_sink(self, sink: Sink) -> None:
        """Stop sending outcome records to ``sink``."""
        self._ledger.outcomes.detach(sink)
        self.refresh_forced()

    def enable_metadata(self) -> None:
        """Fill in each new copy's radio metadata (a robot asked for it in hello)."""
        self._path.metadata = True
        self.refresh_forced()

    def refresh_forced(self) -> None:
        """The per-copy path is forced by link statistics, a sink, delivery metadata,
        or the medium (contention, receive capacity, a TTL: each copy on its own)."""
        ledger, medium, pipeline = self._ledger, self._medium, self._path.pipeline
        pipeline.forced = (
            ledger.link_stats.enabled
            or ledger.outcomes.active
            or self._path.metadata
            or medium.boundary
            or medium.expiring
        )
        pipeline.refresh()

    # --- a radio profile: the [radio] table of a TOML file --------------------------
    def load_radio_profile(self, profile: Mapping[str, object]) -> None:
        """Apply a radio profile (``radio/profile.py``): every value is checked before
        any applies, and an error names its place (``radio.path_loss.exponent``)."""
        plan = check_profile(self._path.pipeline.params, profile, self._state.max_name_length)
        link_stats = profile.get("link_stats", self._ledger.link_stats.enabled)
        if not isinstance(link_stats, bool):
            raise InvalidArgumentError(
                "radio.link_stats", f"must be true or false, not {quote(link_stats)}"
            )
        apply_plan(self._path.pipeline.params, plan)  # the rules too; all or nothing
        self._path.pipeline.refresh()
        self.set_link_stats(link_stats)
