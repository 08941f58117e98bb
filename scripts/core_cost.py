#!/usr/bin/env python3
"""Instructions the core alone executes per copy, in-process (no server, no sockets).

scripts/core_cost.py                  this tree: p2p, broadcast 1->100, radio (workload 7's
                                      models), and p2p through each reception kind (rx ...)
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


def swarm(n: int) -> int:
    """n rounds of the swarm workload (``bench/swarm.py``) at 1,000 robots: its radio
    profile and range, about 20 neighbours each; per round every robot moves, the tick,
    every robot broadcasts once, the due copies handed out.  Counted per in-range copy
    (the out-of-range ones the range index counts in bulk are not work per copy)."""
    from commserver.bench import swarm as workload
    from commserver.core import CommSystem, Kind

    core = CommSystem(1)
    for model, params in workload.profile().items():
        core.set_radio_params(model, params)
    core.set_range(workload.RANGE)
    rng, length = random.Random(1000), workload.side(1000)
    names = [f"swarm{i}" for i in range(1000)]
    for name in names:
        core.register(name, 7)
    where = {name: [rng.uniform(0, length), rng.uniform(0, length)] for name in names}
    core.update_geometry((), where)
    for tick in range(1, n + 1):
        workload._walk(where, rng, length)
        core.update_geometry((), where)
        due = set(core.advance(tick))
        for name in names:
            due.update(core.send(name, Kind.BROADCAST, "broadcast", b"x" * 64).due_now)
        hand_out(core, sorted(due))
    dropped = core.snapshot_stats()["copies"]["dropped"]  # type: ignore[index]
    return int(core.stats.created - dropped.get("out_of_range", 0))


# One row per reception kind (issue 28): the p2p workload at 100 m with path loss on
# and the kind's own parameters, so each copy pays path loss + that rule (+ its draw).
# Powers are the wifi-a-6mbps profile's; noise figures put SNR in the transition.
RECEPTION: dict[str, dict[str, dict[str, object]]] = {
    "threshold": {"reception": {"kind": "threshold", "sensitivity_dbm": -100.0}},
    "subt_qpsk": {"reception": {"kind": "subt_qpsk", "noise_floor_dbm": -95.0}},
    "wifi_ofdm 6 Mb/s": {"reception": {"kind": "wifi_ofdm", "preamble_detection": False}},
    "wifi_dsss 11 Mb/s": {
        "reception": {"kind": "wifi_dsss", "dsss_rate_mbps": 11.0, "preamble_detection": False}
    },
    "oqpsk_802154": {"reception": {"kind": "oqpsk_802154", "noise_figure_db": 0.0}},
    "bpsk": {"reception": {"kind": "bpsk", "noise_figure_db": 0.0}},
    "qam64": {"reception": {"kind": "qam64", "noise_figure_db": 0.0}},
    "wifi_ofdm + nakagami": {
        "reception": {"kind": "wifi_ofdm", "preamble_detection": False},
        "path_loss": {"fading": "nakagami", "nakagami_m": 1.5},
    },
}
PATH_LOSS = {
    "kind": "log_distance",
    "exponent": 3.0,
    "ref_loss_db": 46.6777,
    "tx_power_dbm": 16.0206,
}


def reception(kind: str) -> Callable[[int], int]:
    """n unicasts over 10 pairs 100 m apart through path loss and one reception kind."""

    def run(n: int) -> int:
        from commserver.core import CommSystem, Kind

        core = CommSystem(1)
        params = RECEPTION[kind]
        core.set_radio_params("path_loss", {**PATH_LOSS, **params.get("path_loss", {})})
        core.set_radio_params("reception", params["reception"])
        for i in range(10):
            core.register(f"s{i}", 7)
            core.register(f"r{i}", 7)
        core.update_geometry([[f"s{i}", f"r{i}", 100.0] for i in range(10)])
        content = b"x" * 64
        for _ in range(n // 10):
            for i in range(10):
                hand_out(core, core.send(f"s{i}", Kind.P2P, f"r{i}", content).due_now)
        return core.stats.created

    return run


WORKLOADS: dict[str, tuple[Callable[[int], int], int, int]] = {
    "p2p": (p2p, 5_000, 15_000),
    "broadcast 1->100": (broadcast, 50, 150),
    "radio, 100 robots": (radio, 1, 2),
    "swarm, 1000 robots": (swarm, 1, 3),
    **{f"rx {kind}": (reception(kind), 1_000, 3_000) for kind in RECEPTION},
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
    parser.add_argument("--only", metavar="PREFIX", help="the workloads whose name starts so")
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
            if args.only and not workload.startswith(args.only):
                continue
            figures = [per_copy(src, workload) for src in trees.values()]
            ratio = f"  {figures[0] / figures[1]:.2f}" if len(figures) == 2 else ""
            print(f"{workload:20} " + " ".join(f"{f:14.0f}" for f in figures) + ratio, flush=True)
        print("(instructions per copy: core.send + peek_due + take_due, in-process)")


if __name__ == "__main__":
    main()
