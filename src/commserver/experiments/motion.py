"""Where the robots are, tick by tick, in ``commserver run``.

Three sources: ``random_waypoint`` (each robot walks in a straight line at a speed
drawn from [min, max] to a waypoint drawn uniformly in the box, pauses there, draws
again), ``static`` (drawn once, never moved) and ``trajectories`` (a CSV file).
Draws come from one ``random.Random`` seeded by the run's seed, robots in name
order: the same seed gives the same walk on every machine.

Trajectories CSV: a header ``tick,robot,x,y`` or ``tick,robot,x,y,z``, then one row
per robot and tick it moves; a robot keeps its last position until its next row and
has none (out of every range) before its first.
"""

from __future__ import annotations

import csv
import math
import random
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path

from commserver.exceptions import CommServerError
from commserver.experiments.model import Motion

Positions = dict[str, list[float]]


class TrajectoryError(CommServerError):
    """A trajectories file that cannot be read; the message names file and line."""

    code = "bad_trajectories"


@dataclass(slots=True)
class Trajectories:
    """Rows of a trajectories file, grouped by tick."""

    by_tick: dict[int, Positions] = field(default_factory=dict)
    names: list[str] = field(default_factory=list)

    def positions(self, tick: int) -> Positions:
        """The robots that move at ``tick``, with their new positions."""
        return self.by_tick.get(tick, {})


def read_trajectories(path: Path) -> Trajectories:
    """Read a trajectories CSV; raises TrajectoryError naming the line."""
    try:
        with path.open(newline="") as handle:
            rows = list(csv.reader(handle))
    except OSError as exc:
        raise TrajectoryError(f"cannot read trajectories file {path}: {exc.strerror}") from exc
    header = [cell.strip() for cell in rows[0]] if rows else []
    if header not in (["tick", "robot", "x", "y"], ["tick", "robot", "x", "y", "z"]):
        raise TrajectoryError(f"{path}:1: the header must be tick,robot,x,y or tick,robot,x,y,z")
    out, seen = Trajectories(), set()
    for number, row in enumerate(rows[1:], start=2):
        if not row:
            continue
        tick, name, point = _row(path, number, row, len(header))
        out.by_tick.setdefault(tick, {})[name] = point
        if name not in seen:
            seen.add(name)
            out.names.append(name)
    return out


def _row(path: Path, number: int, row: Sequence[str], width: int) -> tuple[int, str, list[float]]:
    if len(row) != width:
        raise TrajectoryError(f"{path}:{number}: expected {width} columns, got {len(row)}")
    try:
        tick = int(row[0])
        point = [float(cell) for cell in row[2:]]
    except ValueError:
        raise TrajectoryError(
            f"{path}:{number}: tick must be an integer and x, y, z numbers"
        ) from None
    if tick < 1 or not all(math.isfinite(v) for v in point):
        raise TrajectoryError(f"{path}:{number}: tick must be >= 1 and coordinates finite")
    return tick, row[1].strip(), point


class RandomWaypoint:
    """The random waypoint model in a box (with ``speed == [0, 0]``: static)."""

    def __init__(self, names: Sequence[str], motion: Motion, seed: int) -> None:
        self.box = [float(side) for side in motion.box]
        self.speed = (float(motion.speed[0]), float(motion.speed[1]))
        self.pause = motion.pause
        self.moving = motion.model == "random_waypoint"
        self.rng = random.Random(f"commserver-motion:{seed}")
        self.names = sorted(names)
        self.at = {n: self._point() for n in self.names}
        self.goal = {n: self._point() for n in self.names}
        self.pace = {n: self.rng.uniform(*self.speed) for n in self.names}
        self.wait = dict.fromkeys(self.names, 0)

    def _point(self) -> list[float]:
        return [self.rng.uniform(0.0, side) for side in self.box]

    def positions(self, tick: int) -> Positions:
        """Every robot's position at ``tick`` (tick 1 is the start)."""
        if self.moving and tick > 1:
            for name in self.names:
                self._step(name)
        return {n: list(p) for n, p in self.at.items()}

    def _step(self, name: str) -> None:
        if self.wait[name]:
            self.wait[name] -= 1
            return
        here, goal, pace = self.at[name], self.goal[name], self.pace[name]
        gap = math.dist(here, goal)
        if gap <= pace:  # arrive, pause, and pick the next leg
            self.at[name] = goal
            self.goal[name] = self._point()
            self.pace[name] = self.rng.uniform(*self.speed)
            self.wait[name] = self.pause
            return
        self.at[name] = [h + (g - h) * pace / gap for h, g in zip(here, goal, strict=True)]


class Replay:
    """Positions read from a trajectories file."""

    def __init__(self, trajectories: Trajectories) -> None:
        self.trajectories = trajectories

    def positions(self, tick: int) -> Positions:
        """The robots that move at ``tick``."""
        return self.trajectories.positions(tick)


def motion_for(
    names: Sequence[str], motion: Motion, seed: int, base_dir: Path
) -> RandomWaypoint | Replay:
    """The position source a scenario's [motion] table describes."""
    if motion.model == "trajectories":
        assert motion.file is not None
        return Replay(read_trajectories(base_dir / motion.file))
    return RandomWaypoint(names, motion, seed)
