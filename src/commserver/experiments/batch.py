"""``commserver run``: a scenario driven straight through the core, no sockets, no clock.

Each tick T, in the order a server with an environment connected does it:
  1. the positions of T go to the model (the environment's tick frame),
  2. the clock moves to T and the timeline's entries due at T run,
  3. every copy due at T is handed out,
  4. the traffic of T is sent, and copies due at once (delay 0) are handed out at T.
The same scenario and seed through ``serve --scenario`` give the same deliveries.
"""

from __future__ import annotations

import contextlib
import gc
import json
import time
from collections import Counter
from collections.abc import Callable, Iterator
from typing import IO, Any

from commserver.core import CommSystem, Copy
from commserver.core.outcomes import Dropped, Outcome
from commserver.exceptions import CommServerError
from commserver.experiments.metrics import summarize
from commserver.experiments.motion import motion_for
from commserver.experiments.scenario import Scenario, apply_setup
from commserver.experiments.timeline import Timeline
from commserver.experiments.traffic import TrafficPlan
from commserver.protocol.ops import run_op

Trace = Callable[[dict[str, Any]], None]


class BatchRun:
    """One scenario, one seed, ``ticks`` ticks; ``run()`` returns the summary."""

    def __init__(
        self,
        scenario: Scenario,
        *,
        seed: int | None = None,
        ticks: int | None = None,
        trace: IO[str] | None = None,
    ) -> None:
        meta = scenario.file.scenario
        self.scenario = scenario
        self.seed = meta.seed if seed is None else seed
        self.ticks = meta.ticks if ticks is None else ticks
        self.core = CommSystem(self.seed)
        apply_setup(scenario, self.core, connected=True)
        self.timeline = Timeline(scenario.entries)
        names = list(scenario.robots)
        self.motion = motion_for(names, scenario.file.motion, self.seed, scenario.base_dir)
        self.traffic = TrafficPlan(scenario.file.traffic, names)
        self.latencies: Counter[int] = Counter()
        self.timeline_errors = 0
        self._trace = trace
        if trace is not None:  # each dropped copy, with the values that decided it
            self.core.attach_sink(self._on_outcome)

    def run(self) -> dict[str, Any]:
        """Run every tick; the summary adds wall time, ticks/s and copies/s."""
        started = time.perf_counter()
        for tick in range(self.core.tick + 1, self.ticks + 1):
            self.step(tick)
        seconds = time.perf_counter() - started
        summary = summarize(self.core, self.latencies)
        summary["seed"] = self.seed
        summary["timeline_errors"] = self.timeline_errors
        summary["seconds"] = seconds
        summary["ticks_per_s"] = self.ticks / seconds if seconds else None
        summary["copies_per_s"] = self.core.stats.created / seconds if seconds else None
        return summary

    def step(self, tick: int) -> None:
        """One tick, in the order of the module docstring."""
        core = self.core
        positions = self.motion.positions(tick)
        if positions:
            core.update_geometry(positions=positions)
        due = core.advance(tick)
        for occurrence in self.timeline.due(tick):
            self._run_entry(occurrence.tick, occurrence.entry.op, dict(occurrence.entry.args))
            due = core.due_robots()  # an op may have purged or unblocked copies
        for name in due:
            self._hand_out(core.take_due(name))
        for name in sorted(self._send_traffic(tick)):
            self._hand_out(core.take_due(name))

    def _send_traffic(self, tick: int) -> set[str]:
        """Send this tick's messages; return the receivers with a copy due at once."""
        now: set[str] = set()
        for send, size in self.traffic.sends(tick):
            content = self.traffic.content(send.sender, size)
            result = self.core.send(send.sender, send.kind, send.to, content)
            now.update(result.due_now)
            if self._trace is not None:
                dropped = {str(r): n for r, n in result.dropped.items()}
                self._emit(
                    {
                        "tick": tick,
                        "event": "send",
                        "from": send.sender,
                        "kind": str(send.kind),
                        "to": send.to,
                        "content": content[:16],
                        "rejected": result.rejected,
                        "dropped": dropped,
                    }
                )
        return now

    def _run_entry(self, tick: int, op: str, args: dict[str, Any]) -> None:
        try:
            result: object = run_op(self.core, op, args)
        except CommServerError as exc:  # counted: one bad occurrence does not end a run
            self.timeline_errors += 1
            result = {"error": exc.code, "message": exc.message}
        if self._trace is not None:
            self._emit({"tick": tick, "event": "op", "op": op, "args": args, "result": result})

    def _hand_out(self, copies: list[Copy]) -> None:
        tick, latencies = self.core.tick, self.latencies
        for copy in copies:
            latencies[tick - copy.message.sent_tick] += 1
        if self._trace is not None:
            for copy in copies:
                m = copy.message
                self._emit(
                    {
                        "tick": tick,
                        "event": "deliver",
                        "from": m.sender,
                        "to": copy.receiver,
                        "kind": str(m.kind),
                        "content": str(m.content)[:16],
                        "sent_tick": m.sent_tick,
                    }
                )

    def _on_outcome(self, outcome: Outcome) -> None:
        if isinstance(outcome, Dropped):
            record = {
                "tick": outcome.tick,
                "event": "drop",
                "from": outcome.sender,
                "seq": outcome.seq,
                "to": outcome.receiver,
                "reason": str(outcome.reason),
                "copy": outcome.copy,
                "distance": outcome.distance,
                "rx_power_dbm": outcome.rx_power_dbm,
                "draw": outcome.draw,
            }
            self._emit(record)

    def _emit(self, record: dict[str, Any]) -> None:
        assert self._trace is not None
        self._trace.write(json.dumps(record, default=str) + "\n")


def run_scenario(
    scenario: Scenario,
    *,
    seed: int | None = None,
    ticks: int | None = None,
    trace: IO[str] | None = None,
) -> dict[str, Any]:
    """Run a scenario once and return its summary."""
    return BatchRun(scenario, seed=seed, ticks=ticks, trace=trace).run()


@contextlib.contextmanager
def tuned_gc() -> Iterator[None]:
    """The collector settings ``serve`` runs with, for the length of a run: a tick
    allocates tens of thousands of small objects, and default thresholds run full passes
    over the heap mid-tick (the 1,000-robot scenario's batch run spends about a fifth
    less CPU this way: ``scripts/run_vs_server.py --gc``).  Put back afterwards, for a
    caller in the same process."""
    thresholds = gc.get_threshold()
    gc.freeze()
    gc.set_threshold(100_000, 50, 100)
    try:
        yield
    finally:
        gc.set_threshold(*thresholds)
        gc.unfreeze()
