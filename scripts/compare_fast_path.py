#!/usr/bin/env python3
"""Side by side: the core's v1 fast path in this tree against a git ref (default main).

Radio v2 must leave the thesis's path as fast as it was when no radio model is on.
This exports ``REF`` with ``git archive`` into a temporary directory and runs the same
in-process workloads on both trees, alternating, in fresh interpreters; each figure is
CPU time (process_time) per copy, the best of ``--rounds``.  CPU time is less disturbed
than wall time on a shared machine, but still say how loaded it was.

    python scripts/compare_fast_path.py main
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
WORKLOADS = r"""
import json, random, sys, time
from commserver.core import BROADCAST_ADDRESS, CommSystem, Kind

def timed(setup, act, copies):
    system = setup()
    start = time.process_time()
    act(system)
    return (time.process_time() - start) * 1e6 / copies

def swarm(n, prob=None, rng_=None):
    def setup():
        s = CommSystem(seed=3)
        rng = random.Random(n)
        for i in range(n):
            s.register(f"r{i}", 7)
        s.update_geometry(positions={f"r{i}": [rng.uniform(0, 300), rng.uniform(0, 300)]
                                     for i in range(n)})
        if prob is not None:
            s.set_delivery_prob(prob)
        if rng_ is not None:
            s.set_range(rng_)
        return s
    return setup

def broadcasts(count, n):
    def act(s):
        for i in range(count):
            s.send(f"r{i % n}", Kind.BROADCAST, BROADCAST_ADDRESS, i)
            if i % 20 == 19:
                s.advance(s.tick + 1)
                for r in range(n):
                    s.take_due(f"r{r}")
    return act

def p2p(count):
    def act(s):
        for i in range(count):
            s.send("r0", Kind.P2P, "r1", i)
            if i % 100 == 99:
                s.advance(s.tick + 1)
                s.take_due("r1")
    return act

def radio(n):  # radio v2's path: part 1's channel models on, the medium off
    def setup():
        s = swarm(n)()
        s.set_radio_params("path_loss", {"kind": "log_distance", "shadowing_sigma_db": 6.0})
        s.set_radio_params("burst_loss", {"p": 0.05, "r": 0.3})
        s.set_radio_params("jitter", {"amount": 1.0})
        return s
    return setup

def positions(s):
    rng = random.Random(1)
    for _ in range(5):
        s.update_geometry(positions={f"t{i}": [rng.uniform(0, 1e3), rng.uniform(0, 1e3)]
                                     for i in range(10_000)})

out = {
    "p2p, us/copy": timed(swarm(2), p2p(20_000), 20_000),
    "broadcast 100, p=70, us/copy": timed(swarm(100, 70), broadcasts(400, 100), 400 * 99),
    "range broadcast 1000, us/msg": timed(swarm(1000, None, 10.0), broadcasts(2000, 1000), 2000),
    "10k positions, us/position": timed(swarm(2), positions, 50_000),
    "radio 100 (loss, burst, jitter), us/copy": timed(radio(100), broadcasts(400, 100), 400 * 99),
}
print(json.dumps(out))
"""


def run(tree: Path) -> dict[str, float]:
    env = dict(os.environ, PYTHONPATH=str(tree / "src"))
    done = subprocess.run(
        [sys.executable, "-c", WORKLOADS], env=env, capture_output=True, text=True, check=True
    )
    return dict(json.loads(done.stdout))


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("ref", nargs="?", default="main")
    parser.add_argument("--rounds", type=int, default=5)
    args = parser.parse_args()
    with tempfile.TemporaryDirectory() as tmp:
        archive = subprocess.run(
            ["git", "archive", args.ref, "src"], cwd=ROOT, capture_output=True, check=True
        ).stdout
        subprocess.run(["tar", "-x", "-C", tmp], input=archive, check=True)
        best: dict[str, dict[str, float]] = {args.ref: {}, "this tree": {}}
        trees = [(args.ref, Path(tmp)), ("this tree", ROOT)]
        for round_ in range(args.rounds):
            for label, tree in trees if round_ % 2 == 0 else trees[::-1]:  # no order bias
                for name, value in run(tree).items():
                    best[label][name] = min(value, best[label].get(name, value))
    print(f"{'workload':32s} {args.ref:>12s} {'this tree':>12s} {'ratio':>7s}")
    for name, old in best[args.ref].items():
        new = best["this tree"][name]
        print(f"{name:32s} {old:12.3f} {new:12.3f} {new / old:7.3f}")
    print(f"(best of {args.rounds} alternating rounds; load average {os.getloadavg()[0]:.1f})")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
