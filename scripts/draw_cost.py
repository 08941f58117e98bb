#!/usr/bin/env python3
"""Instructions per keyed draw, the C ``Keyed`` (commserver.core._draws) against the
pure-Python one, counted by valgrind.

scripts/draw_cost.py                  the table: each draw kind, pure and C
scripts/draw_cost.py --child K I N    run N draws of kind K with implementation I once

Each count runs a fresh interpreter twice, at N and 2N draws, under
``valgrind --tool=cachegrind --cache-sim=no``; the difference of the two totals over N
cancels start-up and imports (as scripts/core_cost.py does).  A draw's key bytes are a
radio copy's: about 40 bytes, one BLAKE2b block.  Counts do not depend on the load.
"""

from __future__ import annotations

import argparse
import os
import re
import subprocess
import sys
from collections.abc import Callable
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
SUMMARY = re.compile(r"^summary:\s+(\d+)", re.MULTILINE)
KINDS = {
    "unit": "Keyed.unit of one copy's key bytes",
    "pair": "Keyed.pair, per draw (two draws a call)",
    "copy_pairs": "Keyed.copy_pairs over 20 receivers, per draw",
    "uniform": "CopyContext.uniform (a stage's per-copy draw; the copy's key prefix built)",
    "uniform_pair": "CopyContext.uniform_pair, per draw",
    "loss_draw": "draws.loss_draw (v1's loss draw, stream 0)",
}
SENDER, RECEIVERS = "robot-017", [f"robot-{i:03d}" for i in range(20)]


def child(kind: str, implementation: str, n: int) -> None:
    """n draws of one kind (COMMSERVER_PURE_DRAWS picks loss_draw's and uniform's Keyed)."""
    from commserver.core import draws
    from commserver.core.radio.context import CopyContext, LinkState

    key = draws.seed_key(12345)
    make: Callable[[bytes], draws.Draws] = (
        draws.PureKeyed if implementation == "pure" else draws.Keyed
    )
    keyed = make(key)
    head = b"3\x01robot-017\x0012345\x00robot-004\x000\x00"
    if kind == "unit":
        data = head + b"0"
        for _ in range(n):
            keyed.unit(data)
    elif kind == "pair":
        for _ in range(n // 2):
            keyed.pair(head)
    elif kind == "copy_pairs":
        for seq in range(n // 40):
            keyed.copy_pairs(draws.Stream.BURST, SENDER, seq, RECEIVERS)
    elif kind == "uniform":
        ctx = CopyContext(key, keyed, SENDER, 12345, "robot-004", 0, {}, LinkState())
        for _ in range(n):
            ctx.uniform(draws.Stream.RECEPTION, 0)
    elif kind == "uniform_pair":
        ctx = CopyContext(key, keyed, SENDER, 12345, "robot-004", 0, {}, LinkState())
        for _ in range(n // 2):
            ctx.uniform_pair(draws.Stream.SHADOWING)
    elif kind == "loss_draw":
        for seq in range(n):
            draws.loss_draw(key, SENDER, seq, "robot-004")


def instructions(kind: str, implementation: str, n: int) -> int:
    env = {**os.environ, "PYTHONPATH": str(ROOT / "src"), "PYTHONHASHSEED": "0"}
    env.pop("COMMSERVER_PURE_DRAWS", None)
    if implementation == "pure":
        env["COMMSERVER_PURE_DRAWS"] = "1"
    command = ["valgrind", "--tool=cachegrind", "--cache-sim=no", "--cachegrind-out-file=/dev/null"]
    command += [sys.executable, __file__, "--child", kind, implementation, str(n)]
    done = subprocess.run(command, env=env, capture_output=True, text=True, check=True)
    found = SUMMARY.search(done.stderr) or re.search(r"I\s+refs:\s+([\d,]+)", done.stderr)
    if found is None:
        raise SystemExit(f"no instruction count in valgrind's output:\n{done.stderr}")
    return int(found.group(1).replace(",", ""))


def per_draw(kind: str, implementation: str, n: int) -> float:
    """Instructions per draw: the difference of a run of 2n draws and one of n, over n
    (the startup and the imports cancel)."""
    return (instructions(kind, implementation, 2 * n) - instructions(kind, implementation, n)) / n


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--child", nargs=3, metavar=("KIND", "IMPL", "N"))
    parser.add_argument("-n", type=int, default=20_000, help="draws in the smaller run")
    args = parser.parse_args()
    if args.child:
        kind, implementation, n = args.child
        child(kind, implementation, int(n))
        return
    from commserver.core import draws

    if not draws.COMPILED:
        raise SystemExit("the C Keyed is not built here (pip install -e . builds it)")
    print(f"{'draw':<12} {'pure':>8} {'C':>8} {'C/pure':>7}  what")
    for kind, what in KINDS.items():
        pure, c = per_draw(kind, "pure", args.n), per_draw(kind, "c", args.n)
        print(f"{kind:<12} {pure:8.0f} {c:8.0f} {c / pure:7.2f}  {what}")


if __name__ == "__main__":
    main()
