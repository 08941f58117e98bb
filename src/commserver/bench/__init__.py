"""``commserver bench`` / ``scripts/bench.py``: commserver against a bare relay.

Both run as separate processes on loopback; this process drives them with the same
lean clients, so the ratio is the cost of emulation on top of plain message passing.
Figures are measurements of one run on one machine, never test assertions.
"""

from __future__ import annotations

import argparse
import asyncio
import json
import os
import signal
import sys
import threading
import time
from collections.abc import Awaitable, Callable, Iterable
from pathlib import Path
from typing import Any

from commserver.bench.against import Build
from commserver.bench.client import client_rows
from commserver.bench.instructions import per_delivery, valgrind, workloads
from commserver.bench.peers import control
from commserver.bench.targets import (
    Row,
    Target,
    Targets,
    launch_commserver,
    launch_relay,
    stop_all,
    wait_listening,
)
from commserver.bench.workloads import (
    QUICK,
    Sizes,
    broadcast_fanout,
    idle_memory,
    latency,
    medium_broadcast,
    p2p_throughput,
    radio_broadcast,
    range_broadcast,
    tick_series,
)

WORKLOADS = ("1", "2", "3", "4", "5", "6", "7", "8", "9")


async def run(
    sizes: Sizes, loop_kind: str, other_python: str | None = None, only: Iterable[str] = WORKLOADS
) -> list[Row]:
    """Every chosen workload on every target; one row per figure."""
    server = launch_commserver(loop_kind)
    relay = launch_relay(loop_kind)
    other = (
        launch_commserver(loop_kind, python=other_python, name="against") if other_python else None
    )
    targets = Targets(server, relay, other)
    try:
        for target in targets.servers():
            assert target.control_port is not None
            await wait_listening(target.control_port)
        await wait_listening(relay.robot_port)
        return await _measure(targets, sizes, set(only))
    finally:
        for target in targets.all():
            target.stop()


async def _each(
    call: Callable[[Target, Sizes], Awaitable[Any]], targets: list[Target], sizes: Sizes
) -> list[Any]:
    return [await call(target, sizes) for target in targets]


async def _best_of_each(
    call: Callable[[Target, Sizes], Awaitable[float]], targets: list[Target], sizes: Sizes
) -> list[float]:
    # Throughput on a shared machine is noisy: alternate the targets and keep each
    # one's best run, so a neighbour's burst does not decide the ratio.
    best = [0.0] * len(targets)
    for _ in range(sizes.repeats):
        for index, target in enumerate(targets):
            best[index] = max(best[index], await call(target, sizes))
    return best


async def _radio_or_none(target: Target, sizes: Sizes) -> dict[str, float] | None:
    """Workload 7 on a build whose op table has the radio models, else None."""
    ops = await control(target, "list_ops")
    return await radio_broadcast(target, sizes) if "set_path_loss" in (ops or {}) else None


async def _medium_or_none(target: Target, sizes: Sizes) -> dict[str, float] | None:
    """Workload 9 on a build whose op table has the medium, else None."""
    ops = await control(target, "list_ops")
    return await medium_broadcast(target, sizes) if "set_bandwidth" in (ops or {}) else None


def _row(workload: str, figure: str, values: list[float], t: Targets, target: str = "") -> Row:
    """A row from figures in the order of ``t.all()`` (or of ``t.servers()``)."""
    server = values[0]
    other = values[1] if t.other is not None and len(values) > 1 else None
    relay = values[-1] if len(values) == len(t.all()) else None
    return Row(workload, figure, server, relay, target, against=other)


async def _measure(t: Targets, sizes: Sizes, only: set[str]) -> list[Row]:
    rows = []
    if "1" in only:
        p2p = await _best_of_each(p2p_throughput, t.all(), sizes)
        rows.append(_row("1 p2p throughput", "deliveries/s", p2p, t, ">= 0.85 x relay"))
        cpu = [target.notes["p2p_cpu_us"] for target in t.all()]
        target = "<= 0.65 x before" if t.other else ""
        rows.append(_row("1 p2p throughput", "CPU us/delivery", cpu, t, target))
    if "2" in only:
        fan = await _best_of_each(broadcast_fanout, t.all(), sizes)
        workload = f"2 broadcast 1->{sizes.receivers}"
        rows.append(_row(workload, "deliveries/s", fan, t, ">= 0.8 x relay"))
    if "3" in only:
        lat = await _each(latency, t.all(), sizes)
        for key in ("p50", "p99", "max"):
            target = "<= relay + 1 ms" if key == "p99" else ""
            values = [figures[key] for figures in lat]
            rows.append(_row(f"3 latency @{sizes.rate}/s", f"{key} ms", values, t, target))
    if "4" in only:
        scales = await _each(range_broadcast, t.servers(), sizes)
        for n in sizes.scale:
            target = f"<= 3 x {sizes.scale[0]} robots" if n == sizes.scale[-1] else ""
            cpu = [scale[n][0] for scale in scales]
            receivers = [scale[n][1] for scale in scales]
            rows.append(_row("4 range broadcast", f"CPU ms/msg, {n} robots", cpu, t, target))
            rows.append(_row("4 range broadcast", f"receivers/msg, {n} robots", receivers, t))
    if "5" in only:
        rows.extend(await _tick_rows(t, sizes))
    if "6" in only:
        mem = await _each(idle_memory, t.all(), sizes)
        rows.append(_row(f"6 {sizes.idle_robots} idle robots", "RSS MB", mem, t, "<= 300 MB"))
    # After the memory figure: the radio's per-link caches would stay in that RSS.
    if "7" in only:  # on the builds that have the radio models (an earlier one may not)
        radios = [await _radio_or_none(target, sizes) for target in t.servers()]
        name = f"7 radio, {sizes.radio_robots} robots"
        for key, figure in (
            ("cpu_us_per_copy", "CPU us/copy"),
            ("delivered_share", "delivered share"),
        ):
            values = [r[key] if r else None for r in radios]
            assert values[0] is not None  # this build has them
            rows.append(Row(name, figure, values[0], None, against=values[1] if t.other else None))
    if "8" in only:
        rows.extend(await client_rows(t, sizes))
    if "9" in only:  # the shared medium, on the builds that have it
        mediums = [await _medium_or_none(target, sizes) for target in t.servers()]
        name = f"9 medium, {sizes.radio_robots} robots"
        for key, figure in (
            ("cpu_us_per_copy", "CPU us/copy"),
            ("tick_ms", "tick ms to ack (median)"),
            ("in_range_delivered", "in range: delivered"),
            ("in_range_collided", "in range: collided"),
        ):
            values = [r[key] if r else None for r in mediums]
            assert values[0] is not None  # this build has it
            rows.append(Row(name, figure, values[0], None, against=values[1] if t.other else None))
    for row in rows:
        row.ratio = row.commserver / row.relay if row.relay else None
        row.vs_against = row.commserver / row.against if row.against else None
    return rows


async def _tick_rows(t: Targets, sizes: Sizes) -> list[Row]:
    """Workload 5: the smaller ticks (each size's own robots), then the big one; the
    builds' ticks alternate."""
    rows = []
    for n in (*sizes.tick_smaller, sizes.tick_positions):
        ticks = await tick_series(t.servers(), sizes, n, f"t{n}_")
        workload = f"5 tick, {n} positions"
        target = "<= 15 ms" if n == sizes.tick_positions else ""
        median = [figures["median"] for figures in ticks]
        rows.append(_row(workload, "ms to ack (median)", median, t, target))
        if n == sizes.tick_positions:
            rows.append(_row(workload, "ms to ack (max)", [f["max"] for f in ticks], t))
        rows.append(_row(workload, "server CPU ms/tick", [f["cpu_ms"] for f in ticks], t))
    return rows


def table(rows: list[Row], against: str | None = None) -> str:
    """The rows as a fixed-width table (with the other build's column under --against)."""
    head = f"{'workload':28s} {'figure':24s} {'commserver':>12s}"
    if against is not None:
        head += f" {against[:12]:>12s} {'vs it':>7s}"
    lines = [head + f" {'relay':>12s} {'ratio':>7s}  target"]
    for r in rows:
        line = f"{r.workload:28s} {r.figure:24s} {r.commserver:12.3f}"
        if against is not None:
            line += f" {_cell(r.against, 12, 3)} {_cell(r.vs_against, 7, 2)}"
        lines.append(line + f" {_cell(r.relay, 12, 3)} {_cell(r.ratio, 7, 2)}  {r.target}")
    return "\n".join(lines)


def _cell(value: float | None, width: int, digits: int) -> str:
    return f"{value:{width}.{digits}f}" if value is not None else f"{'-':>{width}s}"


def main(argv: list[str] | None = None) -> int:
    """Run the benchmark and print the table (and write JSON with --json).

    Killed (SIGTERM) or interrupted (Ctrl-C), it unwinds: every workload stops its
    servers, and whatever child is left is reaped before it exits (no orphans).
    """
    main_thread = threading.current_thread() is threading.main_thread()
    previous = signal.signal(signal.SIGTERM, _terminated) if main_thread else None
    try:
        return _main(argv)
    finally:
        stop_all()
        if main_thread:
            signal.signal(signal.SIGTERM, previous)


def _terminated(signum: int, _frame: object) -> None:
    raise SystemExit(128 + signum)  # unwinds like Ctrl-C: finally blocks stop the children


def _main(argv: list[str] | None) -> int:
    parser = argparse.ArgumentParser(prog="commserver bench", description=__doc__)
    parser.add_argument("--quick", action="store_true", help="a tiny run in seconds")
    parser.add_argument("--json", type=Path, help="also write the rows as JSON here")
    parser.add_argument(
        "--loop", choices=["asyncio", "uvloop"], default="asyncio", help="the server's event loop"
    )
    parser.add_argument(
        "--against",
        metavar="REV",
        help="also build this commit in a temporary venv and run it side by side",
    )
    parser.add_argument(
        "--only",
        default=",".join(WORKLOADS),
        help="comma-separated workload numbers (default: all 9)",
    )
    parser.add_argument(
        "--instructions",
        action="store_true",
        help="instructions per delivery under valgrind's cachegrind (p2p and broadcast)",
    )
    parser.add_argument(
        "--trace-cost",
        action="store_true",
        help="CPU per delivery with serve --trace off, on, and on with content, side by side",
    )
    parser.add_argument(
        "--worlds",
        type=int,
        help="many-worlds mode: 1 world/1 process, N worlds/1 process, N worlds/--procs",
    )
    parser.add_argument("--procs", type=int, default=2, help="fleet workers with --worlds")
    parser.add_argument(
        "--ip-mode",
        action="store_true",
        help="IP mode (root): packets/s and added latency through the bridge vs a veth pair",
    )
    parser.add_argument(
        "--swarm",
        action="store_true",
        help="the swarm workload: robots held in real time (docs/swarm.md)",
    )
    parser.add_argument(
        "--robots",
        help="comma-separated swarm sizes with --swarm (default 250,500,1000,2000)",
    )
    parser.add_argument(
        "--no-radio",
        action="store_true",
        help="with --swarm: the radio profile off, the range kept (the delivery path alone)",
    )
    parser.add_argument(
        "--c-relay",
        action="store_true",
        help="the C relay beside the Python relay and commserver: deliveries/s "
        "(and instructions per delivery with --instructions)",
    )
    args = parser.parse_args(argv)
    if args.swarm:
        from commserver.bench import swarm

        robots = tuple(int(n) for n in args.robots.split(",")) if args.robots else None
        print(swarm.report(args.quick, robots, args.json, radio=not args.no_radio))
        return 0
    if args.c_relay:
        from commserver.bench import c_relay

        print(c_relay.report(args.quick, args.instructions, args.json))
        return 0
    if args.ip_mode:
        from commserver.bench.ip_mode import report as ip_mode_report

        print(ip_mode_report(args.quick))
        return 0
    if args.worlds:
        from commserver.bench.worlds import report

        print(report(args.worlds, args.procs, args.quick))
        return 0
    sizes = QUICK if args.quick else Sizes()
    if args.trace_cost:
        from commserver.bench import trace_cost

        sizes = QUICK if args.quick else trace_cost.SIZES
        figures = asyncio.run(trace_cost.measure(sizes, args.loop, 2 if args.quick else 3))
        print(trace_cost.table(figures))
        if args.json:
            args.json.write_text(json.dumps(figures, indent=2) + "\n")
        return 0
    only = [part.strip() for part in args.only.split(",") if part.strip()]
    start = time.perf_counter()
    build = Build(args.against, args.quick) if args.against else None
    try:
        other_python = build.python if build else None
        label = build.label if build else None
        if args.instructions:
            rows = asyncio.run(instruction_rows(sizes, args.loop, other_python, args.quick, only))
        else:
            rows = asyncio.run(run(sizes, args.loop, other_python, only))
    finally:
        if build is not None:
            build.close()
    print(table(rows, label))
    print(
        f"\n(whole run {time.perf_counter() - start:.1f} s; python {sys.version.split()[0]}, "
        f"{os.cpu_count()} cores, server loop {args.loop}"
        + (f"; against {build.commit}" if build else "")
        + ")"
    )
    if args.json:
        args.json.write_text(json.dumps([r.__dict__ for r in rows], indent=2) + "\n")
    return 0


async def instruction_rows(
    sizes: Sizes,
    loop_kind: str,
    other_python: str | None,
    quick: bool,
    only: Iterable[str] = WORKLOADS,
) -> list[Row]:
    """Instructions per delivery (per tick) of each workload, this build (and the other)."""
    valgrind()  # fail at once, with the package to install, if it is missing
    rows = []
    for workload in workloads(sizes, 30 if quick else 1000):
        if workload.name.split()[0] not in only:
            continue
        this = await per_delivery(sys.executable, workload, loop_kind)
        other = await per_delivery(other_python, workload, loop_kind) if other_python else None
        # The relay has no environment, nor a radio.
        has_relay = not workload.name.startswith(("5", "7"))
        relay = await per_delivery(None, workload, loop_kind) if has_relay else None
        target = "<= 45k" if workload.name.startswith("1") else ""
        row = Row(workload.name, workload.figure, this, relay, target, against=other)
        row.ratio = this / relay if relay else None
        row.vs_against = this / other if other else None
        rows.append(row)
    return rows
