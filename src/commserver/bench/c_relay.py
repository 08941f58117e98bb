"""``--c-relay``: commserver beside the Python relay and a minimal C relay, in one run.

The Python relay (``commserver.relay``) is the floor of plain message passing in
Python asyncio; the C relay (``relay.c`` beside this file: epoll, the same framing,
forwarding by ``to``) is the machine's own floor.  The benchmark builds it with ``cc``
into a temporary directory; without a compiler the C column is skipped with the reason.
Workloads 1 (p2p) and 2 (broadcast) run against all three, alternating, best of
``repeats``; with ``--instructions`` each is counted under cachegrind as in
``instructions.py`` (the C relay's counts are of the same kind: the whole process).
"""

from __future__ import annotations

import asyncio
import functools
import json
import shutil
import subprocess
import sys
import tempfile
from dataclasses import replace
from pathlib import Path
from typing import Any

from commserver.bench.instructions import per_delivery, valgrind, workloads
from commserver.bench.peers import control
from commserver.bench.targets import (
    Target,
    free_port,
    launch_commserver,
    launch_relay,
    spawn,
    wait_listening,
)
from commserver.bench.workloads import QUICK, Sizes, broadcast_fanout, p2p_throughput

SOURCE = Path(__file__).with_name("relay.c")


def compiler() -> str | None:
    """``cc`` (or ``gcc``/``clang``) on PATH, or None."""
    return next((path for cc in ("cc", "gcc", "clang") if (path := shutil.which(cc))), None)


def build(directory: Path) -> Path | str:
    """The C relay built in ``directory``; or the reason it could not be, as a str."""
    cc = compiler()
    if cc is None:
        return "no C compiler (cc, gcc or clang) on PATH: C relay skipped"
    binary = directory / "relay"
    result = subprocess.run(
        [cc, "-O2", "-o", str(binary), str(SOURCE)], capture_output=True, text=True, check=False
    )
    if result.returncode != 0:
        return f"cc failed, C relay skipped: {result.stderr.strip()[-500:]}"
    return binary


def launch_c_relay(binary: Path, prefix: tuple[str, ...] = ()) -> Target:
    """The C relay in its own process on a free port."""
    port = free_port()
    process = spawn([*prefix, str(binary), str(port)], stdout=subprocess.DEVNULL)
    return Target("c-relay", process, port)


def c_target(binary: Path, prefix: tuple[str, ...]) -> Target:
    """``launch_c_relay`` with the prefix as a positional argument (for ``count``)."""
    return launch_c_relay(binary, prefix)


COLUMNS = ("commserver", "python relay", "c relay")


async def rates(binary: Path | None, sizes: Sizes, loop_kind: str) -> dict[str, list[Any]]:
    """deliveries/s of p2p and broadcast on each target (None where it was skipped)."""
    targets: list[Target | None] = [
        launch_commserver(loop_kind),
        launch_relay(loop_kind),
        launch_c_relay(binary) if binary else None,
    ]
    try:
        for target in targets:
            if target is not None:
                await wait_listening(target.control_port or target.robot_port)
                await wait_listening(target.robot_port)
        out: dict[str, list[Any]] = {}
        for name, workload in (("1 p2p", p2p_throughput), ("2 broadcast", broadcast_fanout)):
            best: list[float | None] = [None if t is None else 0.0 for t in targets]
            for _ in range(sizes.repeats):  # alternate, keep each one's best
                for index, target in enumerate(targets):
                    if target is not None:
                        best[index] = max(best[index] or 0.0, await workload(target, sizes))
            out[f"{name} deliveries/s"] = best
        assert targets[0] is not None
        out["1 p2p CPU us/delivery"] = [
            t.notes.get("p2p_cpu_us") if t is not None else None for t in targets
        ]
        stats = await control(targets[0], "stats")
        out["_commserver_dropped"] = [sum(stats["copies"]["dropped"].values()), None, None]
        return out
    finally:
        for target in targets:
            if target is not None:
                target.stop()


async def instructions(
    binary: Path | None, sizes: Sizes, loop_kind: str, quick: bool
) -> dict[str, list[Any]]:
    """Instructions per delivery of p2p and broadcast under cachegrind, each target."""
    valgrind()
    out: dict[str, list[Any]] = {}
    for workload in workloads(sizes, 30 if quick else 1000)[:2]:
        this = await per_delivery(sys.executable, workload, loop_kind)
        relay = await per_delivery(None, workload, loop_kind)
        c = None
        if binary is not None:
            c = await per_delivery(None, workload, loop_kind, functools.partial(c_target, binary))
        out[f"{workload.name} instructions/delivery"] = [this, relay, c]
    return out


def report(quick: bool, with_instructions: bool, json_path: Path | None) -> str:
    """Build the C relay, run the three targets, return the table."""
    sizes = QUICK if quick else replace(Sizes(), repeats=3)
    with tempfile.TemporaryDirectory(prefix="commserver-crelay-") as tmp:
        built = build(Path(tmp))
        binary = built if isinstance(built, Path) else None
        reason = built if isinstance(built, str) else None
        figures = asyncio.run(rates(binary, sizes, "asyncio"))
        if with_instructions:
            figures.update(asyncio.run(instructions(binary, sizes, "asyncio", quick)))
    figures.pop("_commserver_dropped")
    if json_path is not None:
        json_path.write_text(
            json.dumps({"columns": COLUMNS, "rows": figures, "skipped": reason}, indent=2) + "\n"
        )
    return table(figures, reason)


def table(figures: dict[str, list[Any]], reason: str | None) -> str:
    """One row per figure, a column per target, and the ratios to each relay."""
    head = f"{'figure':40s}" + "".join(f" {c:>13s}" for c in COLUMNS)
    lines = [head + f" {'vs py relay':>11s} {'vs C relay':>10s}"]
    for figure, values in figures.items():
        cells = "".join(f" {v:13.3f}" if v is not None else f" {'-':>13s}" for v in values)
        ratios = [values[0] / v if v else None for v in values[1:]]
        lines.append(
            f"{figure:40s}{cells}"
            + "".join(f" {r:10.2f}x" if r is not None else f" {'-':>10s}" for r in ratios)
        )
    if reason:
        lines.append(f"\n({reason})")
    return "\n".join(lines)
