#!/usr/bin/env python3
"""The PettingZoo adapter's overhead per environment step, on MPE simple_spread.

The same episodes (one seed, a random policy) run on the bare ParallelEnv and on
``CommsWrapper`` over a local ``commserver serve``: without messages (the tick and the
markers only) and with every agent broadcasting each step.  Prints the median time of
one ``step()`` call for each, and the wrapper's overhead (wrapped - bare).  The machine
is shared: medians over many steps.
"""

from __future__ import annotations

import argparse
import os
import statistics
import sys
import time
from typing import Any

from commserver.adapters.pettingzoo import CommsWrapper, mpe_positions
from commserver.adapters.server import LocalServer


def step_times(env: Any, episodes: int, message: bool) -> list[float]:
    """Seconds per step() over ``episodes`` seeded episodes of a random policy."""
    times = []
    for seed in range(episodes):  # the same seeds for every env
        env.reset(seed=seed)
        for index, agent in enumerate(env.possible_agents):
            env.action_space(agent).seed(seed + index)
        while env.agents:
            actions: dict[str, Any] = {a: env.action_space(a).sample() for a in env.agents}
            if message:
                actions = {a: {"action": act, "message": [seed, a]} for a, act in actions.items()}
            start = time.perf_counter()
            env.step(actions)
            times.append(time.perf_counter() - start)
    return times


def main() -> int:
    from mpe2 import simple_spread_v4  # type: ignore[import-untyped,unused-ignore]

    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--agents", type=int, default=3)
    parser.add_argument("--episodes", type=int, default=20)
    parser.add_argument("--cycles", type=int, default=100, help="steps per episode")
    args = parser.parse_args()

    def make() -> Any:
        return simple_spread_v4.parallel_env(N=args.agents, max_cycles=args.cycles)

    load = os.getloadavg()[0]
    times: dict[str, list[float]] = {"bare": [], "quiet": [], "talking": []}
    with LocalServer() as server:
        envs = {
            "bare": make(),
            "quiet": CommsWrapper(make(), mpe_positions, ports=server.ports),
            "talking": CommsWrapper(make(), mpe_positions, ports=server.ports),
        }
        for _episode in range(args.episodes):  # interleaved: all three see the same load
            for name, env in envs.items():
                times[name] += step_times(env, 1, message=name == "talking")
        for env in envs.values():
            env.close()
    bare = statistics.median(times["bare"])
    rows = {False: statistics.median(times["quiet"]), True: statistics.median(times["talking"])}
    print(f"MPE simple_spread, {args.agents} agents, {args.episodes} x {args.cycles} steps; "
          f"load average {load:.2f} -> {os.getloadavg()[0]:.2f} (2 cores, shared)")  # fmt: skip
    print(f"bare env.step                 {bare * 1e6:8.0f} us")
    for message, label in ((False, "wrapped, no messages"), (True, "wrapped, all broadcast")):
        wrapped = rows[message]
        print(f"{label:<29} {wrapped * 1e6:8.0f} us  overhead {(wrapped - bare) * 1e6:6.0f} us")
    return 0


if __name__ == "__main__":
    sys.exit(main())
