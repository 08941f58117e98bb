"""What the decision trace costs: CPU per delivery with ``--trace`` off, on, and on
with ``--trace-content``, three servers side by side in one run (``commserver bench
--trace-cost``).  Rounds alternate between the servers and the best round of each is
kept, so a noisy neighbour hurts all three alike.  The tick workload's ms to
``tick_ack`` shows whether writing blocks the event loop (it should not: batches are
encoded and written by the writer's thread).
"""

from __future__ import annotations

import os
import statistics
import tempfile
from collections.abc import Awaitable, Callable
from pathlib import Path

from commserver.bench.targets import Target, launch_commserver, wait_listening
from commserver.bench.workloads import Sizes, broadcast_fanout, p2p_throughput, tick_cost

MODES = ("off", "on", "on+content")
# Smaller than the main run's sizes: three servers, several rounds, within minutes.
SIZES = Sizes(p2p_messages=5_000, broadcasts=500, receivers=100, ticks=5)
TARGET = 1.30  # the bound: tracing on costs at most 30 % more CPU per delivery


def _launch(mode: str, folder: Path, loop_kind: str) -> Target:
    """A server whose settings come from the environment (flags stay the bench's)."""
    extra = {}
    if mode != "off":
        extra["COMMSERVER_TRACE"] = str(folder / f"{mode}.trace")
    if mode == "on+content":
        extra["COMMSERVER_TRACE_CONTENT"] = "true"
    saved = {k: os.environ.get(k) for k in extra}
    os.environ.update(extra)
    try:
        return launch_commserver(loop_kind, name=mode)
    finally:
        for key, value in saved.items():
            if value is None:
                os.environ.pop(key, None)
            else:
                os.environ[key] = value


async def _cpu_us(
    target: Target, run: Callable[[Target, Sizes], Awaitable[object]], sizes: Sizes, n: int
) -> float:
    cpu = target.cpu_seconds()
    await run(target, sizes)
    return (target.cpu_seconds() - cpu) * 1e6 / n


async def measure(sizes: Sizes, loop_kind: str, rounds: int) -> dict[str, dict[str, float]]:
    """Per mode: CPU us per delivery (p2p, broadcast), tick ack ms, trace MB."""
    out: dict[str, dict[str, list[float]]] = {m: {} for m in MODES}
    with tempfile.TemporaryDirectory() as tmp:
        folder = Path(tmp)
        targets = {m: _launch(m, folder, loop_kind) for m in MODES}
        try:
            for target in targets.values():
                await wait_listening(target.robot_port)
            # One workload at a time, rounds alternating between the servers, in the
            # main bench's order (p2p, broadcast, tick): in this harness a p2p round
            # after a broadcast or tick round stalled (not investigated; see README).
            fan_n = sizes.broadcasts * sizes.receivers
            for name, run, n in (
                ("p2p", p2p_throughput, 10 * sizes.p2p_messages),
                ("broadcast", broadcast_fanout, fan_n),
            ):
                for _ in range(rounds):
                    for mode, target in targets.items():
                        out[mode].setdefault(name, []).append(await _cpu_us(target, run, sizes, n))
            for mode, target in targets.items():
                out[mode]["tick"] = [(await tick_cost(target, sizes))["median"]]
        finally:
            for target in targets.values():
                target.stop()
        sizes_mb = {m: _mb(folder / f"{m}.trace") for m in MODES}
    return {
        m: {
            "p2p_cpu_us": min(out[m]["p2p"]),
            "broadcast_cpu_us": min(out[m]["broadcast"]),
            "tick_ack_ms": statistics.median(out[m]["tick"]),
            "trace_mb": sizes_mb[m],
        }
        for m in MODES
    }


def _mb(path: Path) -> float:
    return path.stat().st_size / 1e6 if path.exists() else 0.0


def table(figures: dict[str, dict[str, float]]) -> str:
    """The side-by-side table, with each mode's cost against off."""
    off = figures["off"]
    lines = [
        f"{'trace':12s} {'p2p CPU us/deliv':>18s} {'bcast CPU us/copy':>18s} "
        f"{'tick ack ms':>12s} {'trace MB':>9s}"
    ]
    for mode, f in figures.items():
        p2p = _versus(f["p2p_cpu_us"], off["p2p_cpu_us"], 1)
        fan = _versus(f["broadcast_cpu_us"], off["broadcast_cpu_us"], 2)
        lines.append(
            f"{mode:12s} {p2p:>18s} {fan:>18s} {f['tick_ack_ms']:12.1f} {f['trace_mb']:9.1f}"
        )
    lines.append(f"(target: tracing on <= {TARGET:.2f}x off in CPU per delivery)")
    return "\n".join(lines)


def _versus(value: float, off: float, digits: int) -> str:
    # A quick run may spend less CPU than /proc's 10 ms resolution: no ratio then.
    ratio = f"{value / off:.2f}x" if off > 0 else "n/a"
    return f"{value:.{digits}f} ({ratio})"
