#!/usr/bin/env python3
"""Draw the shared medium from real runs: throughput against offered load for a
bandwidth-limited robot, and successes against the number of senders under contention
next to the slotted-ALOHA curve N q (1 - q)^(N - 1).

Every point is measured on the same CommSystem the server runs.  Writes
docs/medium.png (``--out`` to change it); ``--quick`` runs few ticks (the test suite's
mode).  Needs matplotlib: ``pip install 'commserver[plot]'``.

    python scripts/plot_medium.py
"""

from __future__ import annotations

import argparse
import random
from pathlib import Path

import figures

from commserver.core import BROADCAST_ADDRESS, CommSystem, Kind
from commserver.core.radio.reception import content_bytes

OUT = Path(__file__).resolve().parent.parent / "docs" / "medium.png"
RATE = 8000  # tx_bits_per_tick of the limited robot
CONTENT = b"p" * 100  # 100 bytes: 800 bits a message, ten a tick fill R
BITS = 8 * content_bytes(CONTENT)


def throughput(offered: int, ticks: int, seed: int = 1) -> float:
    """Delivered bits per tick at b when a offers ``offered`` messages a tick to b
    through R = 8000 bits per tick (queue 200 messages, the excess refused)."""
    system = CommSystem(seed=seed, queue_limit=1_000_000)
    system.register("a", 7)
    system.register("b", 7)
    params = {"tx_bits_per_tick": RATE, "queue_messages": 200}
    system.set_medium_params("bandwidth", params, "robot", "a")
    warm, got = ticks // 5, 0
    for tick in range(1, ticks + 1):
        for _ in range(offered):
            system.send("a", Kind.P2P, "b", CONTENT)
        system.advance(tick)
        delivered = len(system.take_due("b"))
        got += delivered if tick > warm else 0
    return got * BITS / (ticks - warm)


def aloha(senders: int, q: float, ticks: int, seed: int = 7) -> float:
    """Successes per tick at a receiver that hears N senders each sending with
    probability q a tick (collision model on)."""
    system = CommSystem(seed=seed, queue_limit=1_000_000)
    names = [f"s{i}" for i in range(senders)]
    for name in [*names, "r"]:
        system.register(name, 7)
    system.set_medium_params("contention", {"model": "collision"})
    rng, got = random.Random(seed * 1000 + senders), 0
    for tick in range(1, ticks + 1):
        for name in names:
            if rng.random() < q:
                system.send(name, Kind.BROADCAST, BROADCAST_ADDRESS, tick)
        system.advance(tick)
        got += len(system.take_due("r"))
    return got / ticks


def draw(out: Path, ticks: int, loads: list[int], counts: list[int], qs: list[float]) -> None:
    """Both panels side by side."""
    plt = figures.pyplot()
    fig, (left, right) = plt.subplots(1, 2, figsize=(11, 4.2), dpi=110)
    offered = [n * BITS for n in loads]
    left.plot(offered, [throughput(n, ticks) for n in loads], "o-", label="measured")
    left.plot(offered, [min(o, RATE) for o in offered], "k--", linewidth=1, label="min(offered, R)")
    left.set_xlabel("offered load (bits per tick)")
    left.set_ylabel("delivered (bits per tick)")
    left.set_title(f"bandwidth: R = {RATE} bits/tick, 800-bit messages")
    left.legend(fontsize=8)
    left.grid(alpha=0.3)
    for q in qs:
        measured = right.plot(counts, [aloha(n, q, ticks) for n in counts], "o", label=f"q = {q}")
        colour = measured[0].get_color()
        curve = [n * q * (1 - q) ** (n - 1) for n in counts]
        right.plot(counts, curve, "-", color=colour, linewidth=1, label=f"N q (1-q)^(N-1), q = {q}")
    right.set_xlabel("senders N")
    right.set_ylabel("successes per tick at one receiver")
    right.set_title(f"contention (collision), {ticks} ticks per point")
    right.legend(fontsize=8)
    right.grid(alpha=0.3)
    figures.save(fig, out)


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="few ticks, few points")
    parser.add_argument("--out", type=Path, default=OUT)
    args = parser.parse_args()
    if args.quick:
        draw(args.out, 40, [2, 10, 20], [1, 5, 10], [0.2])
    else:
        draw(args.out, 2000, list(range(1, 26)), list(range(1, 31)), [0.05, 0.1, 0.2])
    print(f"wrote {args.out}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
