"""PettingZoo MPE ``simple_speaker_listener`` with the speaker's words carried by commserver.

The speaker sees which of three landmarks is the goal and says it; the listener, who
cannot see the goal, must reach it.  Here the environment's perfect channel is cut:
each step the speaker's word is sent through commserver's robot endpoint to the
listener, and the listener's observation carries the last word commserver delivered
(nothing until the first one).  The environment's true positions go to the
environment endpoint each step.  Both policies are scripted: the speaker names the
goal, the listener steers to the landmark last named (to the landmarks' centre while
it has heard nothing).  The return falls as delivery probability falls and delay grows.

    python examples/mpe_speaker_listener.py           # the grid, a table, mpe-speaker-listener.png
    python examples/mpe_speaker_listener.py --quick   # two short episodes

Needs the ``examples`` extra (``pip install -e '.[examples]'``); runs headless.
"""

from __future__ import annotations

import argparse
import asyncio
import os
import statistics
import sys
from collections.abc import Sequence
from contextlib import AsyncExitStack
from pathlib import Path
from typing import Any

os.environ.setdefault("MPLBACKEND", "Agg")  # no display: matplotlib and pygame offscreen
os.environ.setdefault("SDL_VIDEODRIVER", "dummy")
os.environ.setdefault("PYGAME_HIDE_SUPPORT_PROMPT", "1")

import numpy as np

from commserver.client import ControlClient, EnvironmentClient, RobotClient
from commserver.config import ServerConfig
from commserver.logs import configure_logging
from commserver.server import CommServer

SPEAKER, LISTENER = "speaker_0", "listener_0"
STEPS = 25  # the environment's max_cycles
WAIT = 10.0  # seconds any one exchange with the server may take (a loaded machine)


def speaker_word(observation: np.ndarray) -> int:
    """The goal landmark: the speaker observes its colour, and landmark k is the k-th hue."""
    return int(np.argmax(observation))


def listener_action(observation: np.ndarray, word: int | None) -> np.ndarray:
    """Continuous [noop, left, right, down, up] towards the landmark named, damped."""
    velocity, landmarks = observation[0:2], observation[2:8].reshape(3, 2)
    target = landmarks.mean(axis=0) if word is None else landmarks[word]
    push = 2.0 * target - 0.6 * velocity
    push = np.clip(push, -1.0, 1.0)
    return np.array(
        [0.0, max(-push[0], 0.0), max(push[0], 0.0), max(-push[1], 0.0), max(push[1], 0.0)],
        dtype=np.float32,
    )


async def episode(prob: float, delay: int, env_seed: int, server_seed: int = 0) -> float:
    """One episode through a fresh server with this radio; returns the listener's return."""
    from mpe2 import simple_speaker_listener_v4  # type: ignore[import-untyped,unused-ignore]

    env = simple_speaker_listener_v4.parallel_env(max_cycles=STEPS, continuous_actions=True)
    observations, _ = env.reset(seed=env_seed)
    world = env.unwrapped.world
    config = ServerConfig(
        robot_port=0, environment_port=0, control_port=0, http_port=None, seed=server_seed
    )
    total, word = 0.0, None
    async with CommServer(config) as server, AsyncExitStack() as stack:
        ports = server.ports
        panel = await stack.enter_async_context(ControlClient(port=ports["control"]))
        await panel.request("set_delivery_prob", prob=prob)
        await panel.request("set_delay", delay=delay)
        sim = await stack.enter_async_context(EnvironmentClient(port=ports["environment"]))
        speaker = await stack.enter_async_context(
            RobotClient(SPEAKER, port=ports["robot"], step_markers=True)
        )
        listener = await stack.enter_async_context(
            RobotClient(LISTENER, port=ports["robot"], step_markers=True)
        )
        for tick in range(1, STEPS + 1):
            positions = {a.name: [float(v) for v in a.state.p_pos] for a in world.agents}
            await asyncio.wait_for(sim.tick(tick, positions=positions), WAIT)
            for heard in await asyncio.wait_for(listener.until_tick(tick), WAIT):
                word = int(heard.content["say"])
            await asyncio.wait_for(speaker.until_tick(tick), WAIT)
            said = speaker_word(observations[SPEAKER])
            await speaker.send(LISTENER, {"say": said})
            await asyncio.wait_for(speaker.ping(), WAIT)  # sent before the next tick
            seen = observations[LISTENER].copy()
            seen[8:11] = 0.0 if word is None else np.eye(3)[word]  # what commserver delivered
            actions = {
                SPEAKER: np.eye(3, dtype=np.float32)[said],
                LISTENER: listener_action(seen, word),
            }
            observations, rewards, terminations, truncations, _ = env.step(actions)
            total += float(rewards[LISTENER])
            if any(terminations.values()) or any(truncations.values()):
                break
    env.close()
    return total


async def sweep(
    probs: Sequence[float], delays: Sequence[int], episodes: int
) -> list[dict[str, Any]]:
    """Mean return and its spread over ``episodes`` environment seeds, per setting."""
    rows = []
    for prob in probs:
        for delay in delays:
            returns = [await episode(prob, delay, seed, seed) for seed in range(episodes)]
            rows.append(
                {
                    "prob": prob,
                    "delay": delay,
                    "episodes": episodes,
                    "return": statistics.fmean(returns),
                    "sem": statistics.stdev(returns) / len(returns) ** 0.5
                    if len(returns) > 1
                    else 0.0,
                }
            )
    return rows


def plot(rows: Sequence[dict[str, Any]], path: Path) -> None:
    """Mean return against delivery probability, one line per delay, +- 1.96 SEM."""
    import matplotlib.pyplot as plt

    figure, axis = plt.subplots(figsize=(5.5, 3.6))
    for delay in sorted({r["delay"] for r in rows}):
        mine = sorted((r for r in rows if r["delay"] == delay), key=lambda r: r["prob"])
        xs = [r["prob"] for r in mine]
        means = np.array([r["return"] for r in mine])
        half = 1.96 * np.array([r["sem"] for r in mine])
        axis.plot(xs, means, marker="o", label=f"delay {delay}")
        axis.fill_between(xs, means - half, means + half, alpha=0.2)
    axis.set_xlabel("delivery probability (%)")
    axis.set_ylabel("episode return")
    axis.legend(fontsize="small")
    axis.set_title(f"MPE speaker-listener through commserver ({rows[0]['episodes']} episodes)")
    figure.tight_layout()
    figure.savefig(path, dpi=100)
    plt.close(figure)


def main(argv: Sequence[str] | None = None) -> int:
    """Run the grid (or two quick episodes), print a table, write the plot."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="one setting, two episodes")
    parser.add_argument("--episodes", type=int, default=20, help="episodes per setting")
    parser.add_argument("--plot", type=Path, default=Path("mpe-speaker-listener.png"))
    args = parser.parse_args(argv)
    configure_logging("console", "warning")
    if args.quick:
        rows = asyncio.run(sweep([100.0], [0], 2))
    else:
        rows = asyncio.run(sweep([100.0, 75.0, 50.0, 25.0, 10.0, 0.0], [0, 3, 8], args.episodes))
    print(f"{'prob':>5}  {'delay':>5}  return (mean +- sem)")
    for r in rows:
        print(f"{r['prob']:>5g}  {r['delay']:>5}  {r['return']:.2f} +- {r['sem']:.2f}")
    if not args.quick:
        plot(rows, args.plot)
        print(f"wrote {args.plot}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
