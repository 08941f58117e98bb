#!/usr/bin/env python3
"""VMAS simple_spread with the agents' messages carried by commserver, one world per
vectorised environment; environment steps/s with and without the radio.

Each step every agent of every copy broadcasts its position; the radio (range 1.0,
delivery probability 80 %) decides who hears it.  For each batch size B the same
number of batched steps runs bare and with ``commserver.adapters.vmas.VectorRadio``
(B worlds on one local ``commserver serve``); environment steps/s counts B per batched
step.  Needs the ``vmas`` extra (``pip install torch==2.13.0`` first, for the CPU build
on this machine's disk, then ``pip install -e '.[vmas]'``); kept out of the default suite.

    python scripts/vmas_example.py                      # B = 1, 4, 16; 200 steps each
    python scripts/vmas_example.py --batches 2 --steps 20
"""

from __future__ import annotations

import argparse
import os
import sys
import time
from typing import Any

from commserver.adapters.server import LocalServer
from commserver.adapters.vmas import VectorRadio

AGENTS = 3


def make(batch: int) -> Any:
    """simple_spread with ``batch`` copies on the CPU, seeded."""
    import vmas  # type: ignore[import-untyped,import-not-found,unused-ignore]

    return vmas.make_env(
        "simple_spread", num_envs=batch, device="cpu", continuous_actions=True, seed=0,
        n_agents=AGENTS,
    )  # fmt: skip


def positions(env: Any) -> Any:
    """[B, n_agents, 2]: every agent's position in every copy."""
    import torch  # type: ignore[import-not-found,unused-ignore]

    return torch.stack([agent.state.pos for agent in env.agents], dim=1)


def run(batch: int, steps: int, radio: VectorRadio | None) -> tuple[float, int, int]:
    """Seconds for ``steps`` batched steps, messages sent and copies delivered."""
    env = make(batch)
    env.reset()
    for _warm in range(10):  # torch's first calls are slow: not counted
        env.step([env.get_random_action(agent) for agent in env.agents])
    names = [agent.name for agent in env.agents]
    sent = heard = 0
    start = time.perf_counter()
    for _step in range(steps):
        env.step([env.get_random_action(agent) for agent in env.agents])
        if radio is not None:
            where = positions(env)
            said = {a: [where[b, i].tolist() for b in range(batch)] for i, a in enumerate(names)}
            boxes = radio.step(where, said)
            sent += batch * len(names)
            heard += sum(len(d) for box in boxes for d in box.values())
    return time.perf_counter() - start, sent, heard


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--batches", type=int, nargs="+", default=[1, 4, 16])
    parser.add_argument("--steps", type=int, default=200, help="batched steps per run")
    args = parser.parse_args()
    import torch  # type: ignore[import-not-found,unused-ignore]

    torch.set_num_threads(1)  # the server needs the other core; small tensors gain nothing
    load = os.getloadavg()[0]
    rows = []
    with LocalServer() as server:
        for batch in args.batches:
            bare, _, _ = run(batch, args.steps, None)
            ops = [("set_range", {"range": 1.0}), ("set_delivery_prob", {"prob": 80.0})]
            radio = VectorRadio(
                batch, [f"agent_{i}" for i in range(AGENTS)], ports=server.ports,
                prefix=f"vmas-b{batch}", ops=ops,
            )  # fmt: skip
            try:
                talking, sent, heard = run(batch, args.steps, radio)
            finally:
                radio.close()
            share = heard / (sent * (AGENTS - 1))
            rows.append((batch, batch * args.steps / bare, batch * args.steps / talking, share))
    print(f"VMAS simple_spread, {AGENTS} agents, {args.steps} batched steps per run, CPU; "
          f"load average {load:.2f} -> {os.getloadavg()[0]:.2f} (2 cores, shared)")  # fmt: skip
    print(
        f"{'B (worlds)':>10} {'env steps/s bare':>17} {'with radio':>11} {'ratio':>6} {'heard':>6}"
    )
    for batch, bare_rate, radio_rate, share in rows:
        print(f"{batch:>10} {bare_rate:>17.0f} {radio_rate:>11.0f} "
              f"{radio_rate / bare_rate:>6.2f} {share:>6.2f}")  # fmt: skip
    return 0


if __name__ == "__main__":
    sys.exit(main())
