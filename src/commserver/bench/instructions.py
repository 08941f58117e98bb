"""``--instructions``: instructions the server executes per delivery (and per tick), from
cachegrind.

Wall-clock and CPU figures on a shared machine move from run to run; the number of
instructions a process executes barely does.  The bare relay is counted the same way,
so the ratio to plain message passing is noise-free too.  Each workload runs twice, at two sizes,
each time in a fresh server under ``valgrind --tool=cachegrind --cache-sim=no``; the
difference of the two totals over the difference of the deliveries is the cost of
one delivery, with start-up, connection set-up and shutdown cancelled out.
"""

from __future__ import annotations

import asyncio
import re
import shutil
import tempfile
from collections.abc import Awaitable, Callable
from dataclasses import dataclass, replace
from pathlib import Path

from commserver.bench.peers import forget_environment
from commserver.bench.targets import (
    ExitedBeforeListening,
    Target,
    launch_commserver,
    launch_relay,
    wait_listening,
)
from commserver.bench.workloads import (
    Sizes,
    broadcast_fanout,
    p2p_throughput,
    radio_broadcast,
    tick_cost,
)

VALGRIND_START = 300.0  # seconds: Python's start-up under valgrind on a loaded machine
VALGRIND_STOP = 300.0
START_ATTEMPTS = 3  # fresh ports each time (another program may take one meanwhile)
SUMMARY = re.compile(rb"^summary:\s+(\d+)", re.MULTILINE)


@dataclass(frozen=True)
class Workload:
    """A workload at two sizes; ``deliveries`` says how many one size makes."""

    name: str
    run: Callable[[Target, Sizes], Awaitable[object]]
    small: Sizes
    large: Sizes
    deliveries: Callable[[Sizes], int]
    figure: str = "instructions/delivery"


def workloads(sizes: Sizes, scale: int) -> list[Workload]:
    """p2p and broadcast, each at ``scale`` and 3 x ``scale`` units of work; the radio
    workload (every robot broadcasting to every other, path loss, shadowing, burst loss
    and jitter on) at 1 and 3 rounds, per created copy; the tick
    of ``sizes.tick_positions`` positions, 2 and 6 times (its first tick, which places
    every robot anew, is in both counts and cancels out)."""
    one = replace(sizes, repeats=1)
    # 40 robots make 7,800 copies a round: enough for a per-copy figure, and minutes
    # rather than tens of minutes under valgrind (100 make 49,500).
    radio = min(sizes.radio_robots, 40)
    return [
        Workload(
            "1 p2p",
            p2p_throughput,
            replace(one, p2p_messages=scale),
            replace(one, p2p_messages=3 * scale),
            lambda s: 10 * s.p2p_messages,
        ),
        Workload(
            f"2 broadcast 1->{sizes.receivers}",
            broadcast_fanout,
            replace(one, broadcasts=max(1, scale // 10)),
            replace(one, broadcasts=max(3, 3 * scale // 10)),
            lambda s: s.broadcasts * s.receivers,
        ),
        Workload(
            f"7 radio, {radio} robots",
            radio_broadcast,
            replace(one, radio_rounds=1, radio_robots=radio),
            replace(one, radio_rounds=3, radio_robots=radio),
            lambda s: s.radio_rounds * s.burst * s.radio_robots * (s.radio_robots - 1),
            "instructions/created copy",
        ),
        Workload(
            f"5 tick, {sizes.tick_positions} positions",
            tick_cost,
            replace(one, ticks=2),
            replace(one, ticks=6),
            lambda s: s.ticks,
            "instructions/tick",
        ),
    ]


def valgrind() -> str:
    """The valgrind executable, or a clear error naming the Debian package."""
    path = shutil.which("valgrind")
    if path is None:
        raise SystemExit("--instructions needs valgrind (Debian: apt-get install -y valgrind)")
    return path


Launch = Callable[[tuple[str, ...]], Target]  # a server under a tool prefix


async def count(
    python: str | None,
    workload: Workload,
    sizes: Sizes,
    loop_kind: str,
    launch: Launch | None = None,
) -> int:
    """Instructions of one fresh server process that ran the workload once.

    ``python`` is the interpreter of the commserver build to run; None runs the relay
    (or what ``launch`` starts under the prefix it is given: the C relay).
    """
    with tempfile.TemporaryDirectory(prefix="commserver-cg-") as tmp:
        out, log = Path(tmp) / "cachegrind.out", Path(tmp) / "valgrind.log"
        prefix = (
            valgrind(),
            "--tool=cachegrind",
            "--cache-sim=no",
            f"--log-file={log}",  # its cache-geometry warnings would drown the table
            f"--cachegrind-out-file={out}",
        )
        target = await _started(python, loop_kind, launch, prefix)
        try:
            await workload.run(target, sizes)
        finally:
            forget_environment(target)
            target.stop(VALGRIND_STOP)
        match = SUMMARY.search(out.read_bytes()) if out.exists() else None
        if match is None:
            detail = log.read_text(errors="replace")[-2000:] if log.exists() else ""
            raise RuntimeError(f"cachegrind wrote no summary (a clean server exit?)\n{detail}")
        return int(match.group(1))


async def _started(
    python: str | None, loop_kind: str, launch: Launch | None, prefix: tuple[str, ...]
) -> Target:
    """The target under ``prefix``, listening; started again on fresh ports (up to
    ``START_ATTEMPTS`` times) when it exits first because a port was taken meanwhile."""
    for attempt in range(1, START_ATTEMPTS + 1):
        if launch is not None:
            target = launch(prefix)
        elif python is None:
            target = launch_relay(loop_kind, prefix)
        else:
            target = launch_commserver(loop_kind, python=python, prefix=prefix)
        try:
            for port in (target.control_port, target.robot_port):
                if port is not None:
                    await wait_listening(port, VALGRIND_START, target.process)
        except ExitedBeforeListening:
            forget_environment(target)
            target.stop(VALGRIND_STOP)
            if attempt == START_ATTEMPTS:
                raise
            continue
        except BaseException:
            target.stop(VALGRIND_STOP)
            raise
        return target
    raise AssertionError("unreachable: the last attempt returns or raises")


async def per_delivery(
    python: str | None, workload: Workload, loop_kind: str, launch: Launch | None = None
) -> float:
    """(instructions at the large size - at the small size) / the extra deliveries."""
    small, large = await asyncio.gather(
        count(python, workload, workload.small, loop_kind, launch),
        count(python, workload, workload.large, loop_kind, launch),
    )
    extra = workload.deliveries(workload.large) - workload.deliveries(workload.small)
    return (large - small) / extra
