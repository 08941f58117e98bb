#!/usr/bin/env python3
"""Instructions the core alone executes per copy, in-process (no server, no sockets).

scripts/core_cost.py                  this tree: p2p, broadcast 1->100, radio (workload 7's models)
scripts/core_cost.py --against REV    also REV's core (git archive), side by side
scripts/core_cost.py --child W N      run workload W at size N once (what valgrind runs)

Each workload runs twice, at two sizes, each in a fresh interpreter under
``valgrind --tool=cachegrind --cache-sim=no``; the difference of the two instruction
totals over the difference of the copies cancels start-up and imports.  The per-copy
work is ``core.send`` plus handing the due copies out (``peek_due`` + ``take_due``, as
the server's delivery does).  Counts do not depend on the machine's load.
"""

from __future__ import annotations

import argparse
import os
import random
import re
import subprocess
import sys
import tarfile
import tempfile
from collections.abc import Callable, Iterable
from pathlib import Path
from typing import TYPE_CHECKING

if TYPE_CHECKING:
    from commserver.core import CommSystem

ROOT = Path(__file__).resolve().parents[1]
RADIO: dict[str, dict[str, object]] = {
    "path_loss": {"kind": "log_distance", "shadowing_sigma_db": 6.0},
    "burst_loss": {"p": 0.05, "r": 0.3},
    "jitter": {"amount": 1.0},
}
SUMMARY = re.compile(r"^summary:\s+(\d+)", re.MULTILINE)


def hand_out(core: CommSystem, names: Iterable[str]) -> None:
    for name in names:
        batch = core.peek_due(name, 256)
        core.take_due(name, len(batch))


def p2p(n: int) -> int:
    """n unicasts over 10 sender -> receiver pairs, each handed out at once."""
    from commserver.core import CommSystem, Kind

    core = CommSystem(1)
    for i in range(10):
        core.register(f"s{i}", 7)
        core.register(f"r{i}", 7)
    senders, receivers, content = (
        [f"s{i}" for i in range(10)],
        [f"r{i}" for i in range(10)],
        b"x" * 64,
    )
    for _ in range(n // 10):
        for sender, receiver in zip(senders, receivers, strict=True):
            hand_out(core, core.send(sender, Kind.P2P, receiver, content).due_now)
    return n // 10 * 10


def broadcast(n: int) -> int:
    """n broadcasts from one robot to 100, each handed out at once."""
    from commserver.core import CommSystem, Kind

    core = CommSystem(1)
    for i in range(101):
        core.register(f"b{i}", 7)
    for _ in range(n):
        hand_out(core, core.send("b0", Kind.BROADCAST, "broadcast", b"x" * 64).due_now)
    return n * 100


def radio(n: int) -> int:
    """n rounds: 100 robots on a 1 km square each broadcast once with path loss,
    shadowing, burst loss and jitter on; a tick; the due copies handed out."""
    from commserver.core import CommSystem, Kind

    core = CommSystem(1)
    for model, params in RADIO.items():
        core.set_radio_params(model, params)
    rng = random.Random(10)
    names = [f"radio{i}" for i in range(100)]
    for name in names:
        core.register(name, 7)
    core.update_geometry((), {n: [rng.uniform(0, 1000), rng.uniform(0, 1000)] for n in names})
    for tick in range(1, n + 1):
        due: set[str] = set()
        for name in names:
            due.update(core.send(name, Kind.BROADCAST, "broadcast", b"x" * 64).due_now)
        due.update(core.advance(tick))
        hand_out(core, sorted(due))
    return core.stats.created


WORKLOADS: dict[str, tuple[Callable[[int], int], int, int]] = {
    "p2p": (p2p, 5_000, 15_000),
    "broadcast 1->100": (broadcast, 50, 150),
    "radio, 100 robots": (radio, 1, 2),
}


def count(src: Path, workload: str, size: int) -> tuple[int, int]:
    """Instructions of one fresh run, and the copies it made."""
    with tempfile.TemporaryDirectory() as tmp:
        out = Path(tmp) / "cg.out"
        copies = Path(tmp) / "copies"
        env = {**os.environ, "PYTHONPATH": str(src)}
        subprocess.run(
            ["valgrind", "--tool=cachegrind", "--cache-sim=no", f"--cachegrind-out-file={out}",
             sys.executable, __file__, "--child", workload, str(size), "--out", str(copies)],
            env=env, check=True, capture_output=True,
        )  # fmt: skip
        found = SUMMARY.search(out.read_text())
        assert found is not None, "cachegrind wrote no summary"
        return int(found.group(1)), int(copies.read_text())


def per_copy(src: Path, workload: str) -> float:
    _, small, large = WORKLOADS[workload]
    (i1, c1), (i2, c2) = count(src, workload, small), count(src, workload, large)
    return (i2 - i1) / (c2 - c1)


def export(rev: str, into: Path) -> Path:
    archive = subprocess.run(
        ["git", "-C", str(ROOT), "archive", rev, "src"], check=True, capture_output=True
    ).stdout
    tar = into / "src.tar"
    tar.write_bytes(archive)
    with tarfile.open(tar) as opened:
        opened.extractall(into, filter="data")
    return into / "src"


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--against", metavar="REV")
    parser.add_argument("--child", nargs=2, metavar=("WORKLOAD", "N"))
    parser.add_argument("--out", type=Path)
    args = parser.parse_args()
    if args.child:
        made = WORKLOADS[args.child[0]][0](int(args.child[1]))
        if args.out is not None:
            args.out.write_text(str(made))
        return
    with tempfile.TemporaryDirectory() as tmp:
        trees = {"this tree": ROOT / "src"}
        if args.against:
            trees[args.against] = export(args.against, Path(tmp))
        print(
            f"{'workload':20} " + " ".join(f"{name:>14}" for name in trees),
            "  ratio" * bool(args.against),
        )
        for workload in WORKLOADS:
            figures = [per_copy(src, workload) for src in trees.values()]
            ratio = f"  {figures[0] / figures[1]:.2f}" if len(figures) == 2 else ""
            print(f"{workload:20} " + " ".join(f"{f:14.0f}" for f in figures) + ratio, flush=True)
        print("(instructions per copy: core.send + peek_due + take_due, in-process)")


if __name__ == "__main__":
    main()
