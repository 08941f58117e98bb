"""``serve --scenario``: a scenario's setup before the server listens, its timeline on
the server's clock.

It runs on one world: ``default``, or the one ``--scenario-world`` names (created
before the server listens, with the server's seed, unless it exists).  The robots it
declares are registered and left disconnected, so a robot that connects
under a declared name resumes that record with its settings (its hello's comm_type
then replaces the scenario's).  Timeline entries run through the control op table as
the clock reaches them, before that tick's deliveries (see ``timeline``); an entry
the model refuses at run time is logged and counted, never fatal to the server.

A scenario with a ``[motion]`` table or ``[[traffic]]`` on a server with an internal
clock (``--clock``) is *driven* (``Driver``) while no environment is connected: the
robots no client connected as are the scenario's own, each tick its motion places the
robots and its traffic sends from them, in ``commserver run``'s order, and their due
copies are handed out to them (counted, and shown to the panel's events) as a batch run
does.  An environment that connects takes over: the scenario's own robots are let go (a
client may then resume them) and nothing is driven until it leaves.  Without
``--clock`` the scenario is driven from outside, as before: an environment says where
robots are and robots send for themselves.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import TYPE_CHECKING, Any

import structlog

from commserver.core import Copy
from commserver.exceptions import CommServerError
from commserver.experiments.motion import motion_for
from commserver.experiments.scenario import Scenario, apply_setup
from commserver.experiments.timeline import Timeline
from commserver.experiments.traffic import TrafficPlan
from commserver.server.host import VIA_SCENARIO

if TYPE_CHECKING:
    from commserver.server.host import Host
    from commserver.server.worlds import World

log = structlog.get_logger("commserver")


def driven(scenario: Scenario) -> bool:
    """Whether the scenario moves its robots or sends for them ([motion], [[traffic]])."""
    return "motion" in scenario.file.model_fields_set or bool(scenario.file.traffic)


class LiveScenario:
    """A scenario attached to one running server."""

    def __init__(self, server: Host, scenario: Scenario) -> None:
        self.server, self.scenario = server, scenario
        self.world = _world(server, server.config.scenario_world)
        clocked = bool(server.config.clock)  # without a clock, time and motion come from outside
        self.driver = Driver(self.world, scenario) if clocked and driven(scenario) else None
        apply_setup(scenario, self.world.core, connected=False, runner=self.run)
        self.timeline = Timeline(scenario.entries, after=self.world.core.tick)
        self.applied = 0
        self.errors = 0
        self.world.tick_hooks.append(self.on_tick)
        server.scenario = self

    def run(self, op: str, args: Mapping[str, Any]) -> object:
        """One op through the server's dispatcher (server/ops.py), as the scenario runs
        them: on the model, a robot the op removes (``remove_robot``, or ``reset`` with
        its list of removed) kicked, not counted as a peer's op."""
        return self.server.run_op(self.world, op, dict(args), VIA_SCENARIO)

    def on_tick(self, tick: int) -> None:
        """Run every entry due at ``tick`` (called after the clock moved, before delivery);
        a driven scenario's positions come first and its traffic last."""
        driver = self.driver
        if driver is not None and not driver.take_part():
            driver = None  # an environment owns this world's time and positions now
        if driver is not None:
            driver.place(tick)
        self._run_timeline(tick)
        if driver is not None:
            driver.hand_out()
            driver.send(tick)
            driver.hand_out()

    def _run_timeline(self, tick: int) -> None:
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


class Driver:
    """A driven scenario's robots on a live world: motion, traffic and their deliveries.

    The robots are the scenario's (connected in the model, no connection of their own);
    the order within a tick is ``commserver run``'s, so the same seed walks the same way.
    """

    def __init__(self, world: World, scenario: Scenario) -> None:
        self.world = world
        self.robots = dict(scenario.robots)  # name -> comm_type
        self.names = sorted(self.robots)
        self.motion = motion_for(self.names, scenario.file.motion, world.seed, scenario.base_dir)
        self.traffic = TrafficPlan(scenario.file.traffic, self.names)
        self.own: set[str] = set()  # the robots the scenario holds connected in the model
        self.refused = 0

    def take_part(self) -> bool:
        """Hold the robots no client connected as (False, letting them go, while an
        environment is connected: then it and the clients drive the world)."""
        core, world = self.world.core, self.world
        if world.environment is not None:
            for name in sorted(self.own):
                if core.is_robot_exist(name) and name not in world.robots:
                    core.disconnect(name)  # a client may resume it now
            self.own.clear()
            return False
        for name in self.names:
            free = name not in world.robots and core.is_robot_exist(name)
            if free and not core.is_connected(name):
                core.register(name, self.robots[name])  # resumes the prepared record
                self.own.add(name)
        return True

    def place(self, tick: int) -> None:
        """This tick's positions, as an environment's tick frame would bring them."""
        positions = self.motion.positions(tick)
        if positions:
            self.world.core.update_geometry(positions=positions)

    def send(self, tick: int) -> None:
        """This tick's traffic from the scenario's robots (a refusal is counted)."""
        core, events = self.world.core, self.world.events
        for send, size in self.traffic.sends(tick):
            if send.sender not in self.own:
                continue  # a client's robot sends for itself
            content = self.traffic.content(send.sender, size)
            try:
                result = core.send(send.sender, send.kind, send.to, content)
            except CommServerError:  # e.g. the robot was removed by a control op
                self.refused += 1
                continue
            if events.active:
                events.sent(send.sender, send.kind, send.to, result)

    def hand_out(self) -> None:
        """Take the due copies of the scenario's robots (they read everything at once)."""
        core, world = self.world.core, self.world
        for name in sorted(self.own):
            if not core.is_robot_exist(name):
                continue  # removed by a control op
            copies: list[Copy] = core.take_due(name)
            if not copies:
                continue
            if world.events.active:
                world.events.delivered(copies)
            if world.latency is not None:
                world.latency.update(core.tick - c.message.sent_tick for c in copies)


def _world(server: Host, name: str | None) -> World:
    """The scenario's world: ``default`` (None), an existing one, or a new one."""
    if name is None or name in {w.name for w in server.worlds}:
        return server.world(name)
    return server.create_world(name)
