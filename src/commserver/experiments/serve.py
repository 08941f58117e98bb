"""``serve --scenario``: a scenario's setup before the server listens, its timeline on
the server's clock.

It runs on one world: ``default``, or the one ``--scenario-world`` names (created
before the server listens, with the server's seed, unless it exists).  The robots it
declares are registered and left disconnected, so a robot that connects
under a declared name resumes that record with its settings (its hello's comm_type
then replaces the scenario's).  Timeline entries run through the control op table as
the clock reaches them, before that tick's deliveries (see ``timeline``); an entry
the model refuses at run time is logged and counted, never fatal to the server.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import TYPE_CHECKING, Any

import structlog

from commserver.exceptions import CommServerError
from commserver.experiments.scenario import Scenario, apply_setup
from commserver.experiments.timeline import Timeline
from commserver.protocol.ops import run_op

if TYPE_CHECKING:
    from commserver.server import CommServer
    from commserver.server.worlds import World

log = structlog.get_logger("commserver")


class LiveScenario:
    """A scenario attached to one running server."""

    def __init__(self, server: CommServer, scenario: Scenario) -> None:
        self.server, self.scenario = server, scenario
        self.world = _world(server, server.config.scenario_world)
        apply_setup(scenario, self.world.core, connected=False, runner=self.run)
        self.timeline = Timeline(scenario.entries, after=self.world.core.tick)
        self.applied = 0
        self.errors = 0
        self.world.tick_hooks.append(self.on_tick)
        server.scenario = self

    def run(self, op: str, args: Mapping[str, Any]) -> object:
        """One op, with the server-side effect the control endpoint adds: a robot the op
        removes (``remove_robot``, or ``reset`` with its list of removed) is kicked."""
        result = run_op(self.world.core, op, args)
        removed: list[str] = []
        if op == "remove_robot":
            removed = [args["name"]]
        elif op == "reset" and isinstance(result, dict):
            removed = list(result.get("removed", ()))
        for name in removed:
            self.world.kick_robot(name, "removed", "the scenario removed this robot")
        return result

    def on_tick(self, tick: int) -> None:
        """Run every entry due at ``tick`` (called after the clock moved, before delivery)."""
        for occurrence in self.timeline.due(tick):
            entry = occurrence.entry
            try:
                self.run(entry.op, entry.args)
            except CommServerError as exc:
                self.errors += 1
                log.warning(
                    "scenario_op_refused",
                    tick=tick,
                    op=entry.op,
                    code=exc.code,
                    error=exc.message,
                    entry=entry.index + 1,
                )
                continue
            self.applied += 1
            log.info("scenario_op", tick=tick, op=entry.op, args=dict(entry.args))

    def describe(self) -> dict[str, Any]:
        """The scenario's timeline: entries run and refused, the next pending one
        (``get_config``'s ``timeline``; its ``scenario`` is the file)."""
        pending = self.timeline.next_pending()
        return {
            "name": self.scenario.file.scenario.name,
            "world": self.world.name,
            "entries": len(self.scenario.entries),
            "applied": self.applied,
            "errors": self.errors,
            "next": None if pending is None else pending.entry.view(pending.tick),
        }


def _world(server: CommServer, name: str | None) -> World:
    """The scenario's world: ``default`` (None), an existing one, or a new one."""
    if name is None or name in {w.name for w in server.worlds}:
        return server.worlds.get(name)
    return server.create_world(name)
