#!/usr/bin/env python3
"""Where the trace's CPU goes, in-process (no sockets): microseconds per p2p delivery
of the core alone, the core with any outcome sink attached (which puts every copy on
the per-copy path), the traced core (the event loop's share), and the writer thread's
encoding, per record type.  Best of ``--rounds`` alternating rounds.

    python scripts/trace_cost_breakdown.py
"""

from __future__ import annotations

import argparse
import time
from collections import defaultdict

import msgspec

from commserver.core import CommSystem, Kind
from commserver.trace.recorder import TracedCore, encode_item

CONTENT = msgspec.Raw(msgspec.msgpack.encode(b"x" * 64))


def per_delivery(core: CommSystem, n: int) -> float:
    """CPU us per delivery of 10 pairs sending and taking one copy at a time."""
    for i in range(10):
        core.register(f"s{i}", 7)
        core.register(f"r{i}", 7)
    start = time.process_time()
    for _ in range(n // 10):
        for i in range(10):
            core.send(f"s{i}", Kind.P2P, f"r{i}", CONTENT)
            core.take_due(f"r{i}")
    return (time.process_time() - start) * 1e6 / n


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--messages", type=int, default=50_000)
    parser.add_argument("--rounds", type=int, default=3)
    args = parser.parse_args()
    best: dict[str, float] = defaultdict(lambda: float("inf"))
    by_type: dict[str, float] = defaultdict(lambda: float("inf"))
    for _ in range(args.rounds):
        best["core alone"] = min(best["core alone"], per_delivery(CommSystem(), args.messages))
        sinked = CommSystem()
        sinked.attach_sink(lambda _outcome: None)
        best["core + any sink"] = min(best["core + any sink"], per_delivery(sinked, args.messages))
        traced = TracedCore()
        best["traced (loop)"] = min(best["traced (loop)"], per_delivery(traced, args.messages))
        items = traced.take_records()
        spent: dict[str, float] = defaultdict(float)
        size = 0
        for item in items:
            kind = item["type"] if isinstance(item, dict) else type(item).__name__.lower()
            start = time.process_time()
            size += len(encode_item(item, False))
            spent[kind] += time.process_time() - start
        for kind, seconds in spent.items():
            by_type[kind] = min(by_type[kind], seconds * 1e6 / args.messages)
    for name, us in best.items():
        print(f"{name:18s} {us:6.2f} us/delivery")
    writer = sum(v for k, v in by_type.items() if k != "register")
    print(
        f"{'writer thread':18s} {writer:6.2f} us/delivery ("
        + ", ".join(f"{k} {v:.2f}" for k, v in sorted(by_type.items()) if k != "register")
        + ")"
    )
    print(f"{'trace size':18s} {size / args.messages:6.0f} bytes/delivery")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
