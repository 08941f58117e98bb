"""IR-SIM robots crossing a circle, avoiding each other only by what commserver delivers.

Eight omnidirectional IR-SIM robots start on a circle and drive to the opposite
point, so they all meet in the middle.  Each step the simulator's true positions go
to commserver's environment endpoint (its ``tick`` frame), and every robot broadcasts
its position and goal through the robot endpoint.  A robot's controller steers away
from the neighbours it has heard from, extrapolating each along its announced goal for
as long as the news is old; a robot it has not heard from it cannot avoid.  A worse
radio (shorter range, lower delivery probability) means more collisions and later
arrivals.

    python examples/irsim_crossing.py              # the grid, a table, irsim-crossing.png
    python examples/irsim_crossing.py --quick      # a few dozen steps, one setting

Needs the ``examples`` extra (``pip install -e '.[examples]'``); runs headless.
"""

from __future__ import annotations

import argparse
import asyncio
import contextlib
import dataclasses
import io
import math
import os
import sys
import tempfile
from collections.abc import Sequence
from contextlib import AsyncExitStack
from pathlib import Path
from typing import Any

os.environ.setdefault("MPLBACKEND", "Agg")  # before IR-SIM imports matplotlib: no display

import numpy as np

from commserver.client import ControlClient, EnvironmentClient, RobotClient
from commserver.config import ServerConfig
from commserver.logs import configure_logging
from commserver.server import CommServer

ROBOTS = 8
RADIUS = 0.2  # each robot's body; two bodies closer than 2 * RADIUS collide
CIRCLE = 4.0  # metres from the centre of a 10 x 10 world
SPEED = 1.0  # metres per second
STEP = 0.1  # seconds per IR-SIM step (and per commserver tick)
AVOID = 1.2  # metres within which a known neighbour pushes a robot away
WAIT = 10.0  # seconds any one exchange with the server may take (a loaded machine)

WORLD = """world:
  height: 10
  width: 10
  step_time: {step}
  sample_time: {step}
  offset: [0, 0]
  collision_mode: 'unobstructed'
  control_mode: 'auto'
robot:
  - number: {n}
    distribution: {{name: 'manual'}}
    kinematics: {{name: 'omni'}}
    shape:
      - {{name: 'circle', radius: {radius}}}
    state: {states}
    goal: {goals}
"""


def world_file(directory: Path) -> Path:
    """An IR-SIM world: ROBOTS robots on a circle, each with the antipodal goal."""
    starts, goals = [], []
    for i in range(ROBOTS):
        angle = 2 * math.pi * i / ROBOTS
        x, y = 5 + CIRCLE * math.cos(angle), 5 + CIRCLE * math.sin(angle)
        starts.append([round(x, 3), round(y, 3), 0])
        goals.append([round(10 - x, 3), round(10 - y, 3), 0])
    path = directory / "crossing.yaml"
    path.write_text(WORLD.format(step=STEP, n=ROBOTS, radius=RADIUS, states=starts, goals=goals))
    return path


@dataclasses.dataclass
class Known:
    """What one robot last heard from a neighbour."""

    position: np.ndarray
    goal: np.ndarray
    tick: int


def velocity(me: np.ndarray, goal: np.ndarray, known: Sequence[Known], tick: int) -> np.ndarray:
    """Towards the goal, pushed away from (and around) each neighbour where it now is likely."""
    to_goal = goal - me
    gap = float(np.linalg.norm(to_goal))
    v = to_goal / gap * min(SPEED, gap / STEP) if gap > 1e-9 else np.zeros(2)
    for other in known:
        heading = other.goal - other.position
        length = float(np.linalg.norm(heading))
        age = (tick - other.tick + 1) * STEP
        guess = other.position + (heading / length * min(SPEED * age, length) if length else 0)
        away = me - guess
        distance = float(np.linalg.norm(away))
        if 1e-9 < distance < AVOID:
            push = (AVOID - distance) / AVOID * 2 * SPEED
            sideways = np.array([away[1], -away[0]])  # pass on the right: breaks symmetry
            v = v + (away + 0.7 * sideways) / distance * push
    norm = float(np.linalg.norm(v))
    return v / norm * SPEED if norm > SPEED else v


def _state(robot: Any) -> np.ndarray:
    return np.asarray(robot.state, dtype=float).ravel()[:2]


async def episode(range_m: float | None, prob: float, steps: int, seed: int = 0) -> dict[str, Any]:
    """One crossing with this radio; returns collisions and the step all arrived (or None)."""
    with contextlib.redirect_stdout(io.StringIO()):  # its import prints each GUI backend it
        import irsim  # type: ignore[import-untyped,unused-ignore]  # cannot load, headless

    config = ServerConfig(
        robot_port=0,
        environment_port=0,
        control_port=0,
        http_port=None,
        seed=seed,  # no panel
    )
    with tempfile.TemporaryDirectory() as tmp:
        env = irsim.make(
            str(world_file(Path(tmp))), display=False, headless=True, log_level="ERROR"
        )
    bodies = list(env.robot_list)
    names = [body.name for body in bodies]
    goals = {b.name: np.asarray(b.goal, dtype=float).ravel()[:2] for b in bodies}
    collisions, arrived_at = 0, None
    touching: set[tuple[str, str]] = set()
    async with CommServer(config) as server, AsyncExitStack() as stack:
        ports = server.ports
        panel = await stack.enter_async_context(ControlClient(port=ports["control"]))
        await panel.request("set_range", range=range_m)
        await panel.request("set_delivery_prob", prob=prob)
        world = await stack.enter_async_context(EnvironmentClient(port=ports["environment"]))
        radios = {
            n: await stack.enter_async_context(
                RobotClient(n, port=ports["robot"], step_markers=True)
            )
            for n in names
        }
        heard: dict[str, dict[str, Known]] = {n: {} for n in names}
        for tick in range(1, steps + 1):
            where = {b.name: _state(b) for b in bodies}
            await asyncio.wait_for(
                world.tick(tick, positions={n: p.tolist() for n, p in where.items()}), WAIT
            )
            for name, radio in radios.items():
                for d in await asyncio.wait_for(radio.until_tick(tick), WAIT):
                    heard[name][d.from_] = Known(
                        np.array(d.content["pos"]), np.array(d.content["goal"]), d.sent_tick
                    )
            for name, radio in radios.items():
                await radio.broadcast({"pos": where[name].tolist(), "goal": goals[name].tolist()})
            for radio in radios.values():  # each broadcast handled before the next tick
                await asyncio.wait_for(radio.ping(), WAIT)
            actions = [
                velocity(where[n], goals[n], list(heard[n].values()), tick).reshape(2, 1)
                for n in names
            ]
            env.step(actions, action_id=list(range(len(names))))
            now = {
                (a, b)
                for i, a in enumerate(names)
                for b in names[i + 1 :]
                if np.linalg.norm(_state(bodies[i]) - _state(bodies[names.index(b)])) < 2 * RADIUS
            }
            collisions += len(now - touching)  # a contact counts once, when it starts
            touching = now
            if all(np.linalg.norm(_state(b) - goals[b.name]) < 0.1 for b in bodies):
                arrived_at = tick
                break
    env.end(0)
    return {
        "range": range_m,
        "prob": prob,
        "seed": seed,
        "collisions": collisions,
        "arrived_at": arrived_at,
    }


def plot(rows: Sequence[dict[str, Any]], path: Path) -> None:
    """Collisions and arrival time against range, one line per delivery probability."""
    import matplotlib.pyplot as plt

    figure, (left, right) = plt.subplots(1, 2, figsize=(9, 3.5))
    ranges = sorted({r["range"] for r in rows}, key=lambda v: math.inf if v is None else v)
    labels = ["unlimited" if v is None else f"{v:g}" for v in ranges]
    for prob in sorted({r["prob"] for r in rows}, reverse=True):
        mine = {r["range"]: r for r in rows if r["prob"] == prob}
        xs = range(len(ranges))
        left.plot(xs, [mine[v]["collisions"] for v in ranges], marker="o", label=f"{prob:g}%")
        right.plot(xs, [(mine[v]["arrived_at"] or math.nan) * STEP for v in ranges], marker="o")
    for axis, title in ((left, "collisions"), (right, "seconds until all arrived")):
        axis.set_ylim(bottom=0)
        axis.set_xticks(list(range(len(ranges))), labels)
        axis.set_xlabel("radio range (m)")
        axis.set_title(title)
    left.legend(title="delivery prob.")
    figure.suptitle(
        f"IR-SIM: {ROBOTS} robots crossing, positions shared through commserver "
        f"(mean of {rows[0]['seeds']} seeds)"
    )
    figure.tight_layout()
    figure.savefig(path, dpi=100)
    plt.close(figure)


async def sweep(
    ranges: Sequence[float | None], probs: Sequence[float], steps: int, seeds: int = 1
) -> list[dict[str, Any]]:
    """Every (range, probability) setting, one episode per commserver seed, averaged."""
    rows = []
    for r in ranges:
        for p in probs:
            runs = [await episode(r, p, steps, seed) for seed in range(seeds)]
            arrivals = [run["arrived_at"] for run in runs]
            rows.append(
                {
                    "range": r,
                    "prob": p,
                    "seeds": seeds,
                    "collisions": sum(run["collisions"] for run in runs) / seeds,
                    "arrived_at": None if None in arrivals else sum(arrivals) / seeds,
                }
            )
    return rows


def main(argv: Sequence[str] | None = None) -> int:
    """Run the grid (or one quick episode), print a table, write the plot."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="one setting, 100 steps")
    parser.add_argument("--steps", type=int, default=200)
    parser.add_argument("--seeds", type=int, default=3, help="commserver seeds per setting")
    parser.add_argument("--plot", type=Path, default=Path("irsim-crossing.png"))
    args = parser.parse_args(argv)
    configure_logging("console", "warning")
    if args.quick:
        rows = asyncio.run(sweep([None], [100.0], 100))
    else:
        rows = asyncio.run(
            sweep([0.5, 0.75, 1.0, 2.0, None], [100.0, 30.0, 10.0], args.steps, args.seeds)
        )
    print(f"{'range':>9}  {'prob':>5}  {'collisions':>10}  arrived (s), mean of seeds")
    for r in rows:
        arrived = "-" if r["arrived_at"] is None else f"{r['arrived_at'] * STEP:.1f}"
        rng = "unlimited" if r["range"] is None else f"{r['range']:g}"
        print(f"{rng:>9}  {r['prob']:>5g}  {r['collisions']:>10.2f}  {arrived}")
    if not args.quick:
        plot(rows, args.plot)
        print(f"wrote {args.plot}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
