#!/usr/bin/env python3
"""Where a server's memory goes under churn: tracemalloc growth sites and RSS.

Starts ``commserver serve`` under ``commserver.tools.memtrace``, runs WARM cycles of
one kind of churn, takes a snapshot after a full collection, runs N more cycles,
takes another, and prints traced and resident memory at both and the allocation
sites that grew (issue 23 item 25).  Kinds:

- ``worlds``: create_world, a robot joins it and sends, remove_world;
- ``names``: a robot connects under a new name, sends, closes (its record stays for
  a resume, as the thesis's disconnect keeps it);
- ``names-removed``: the same, then remove_robot forgets the name;
- ``same-name``: one name connecting again and again.

    scripts/memchurn.py worlds --warm 500 --cycles 3000
"""

from __future__ import annotations

import argparse
import json
import sys
import tempfile
from collections.abc import Callable
from pathlib import Path

from tests.reliability.live import Conn, request, robot

from commserver.tools import memtrace
from commserver.tools.process import launch


def churn(kind: str, control: int, robot_port: int) -> Callable[[int], None]:
    """One cycle of ``kind``, numbered."""

    def worlds(i: int) -> None:
        request(control, "create_world", name=f"w{i}")
        with robot(robot_port, "r", world=f"w{i}") as sock:
            talk(sock)
        request(control, "remove_world", name=f"w{i}")

    def names(i: int) -> None:
        with robot(robot_port, f"n{i}") as sock:
            talk(sock)

    def names_removed(i: int) -> None:
        names(i)
        request(control, "remove_robot", name=f"n{i}")

    def same_name(_i: int) -> None:
        with robot(robot_port, "same") as sock:
            talk(sock)

    return {
        "worlds": worlds,
        "names": names,
        "names-removed": names_removed,
        "same-name": same_name,
    }[kind]


def talk(conn: Conn) -> None:
    """A broadcast and a ping, answered (so the send was handled)."""
    conn.send({"type": "broadcast", "content": "hello"})
    conn.send({"type": "ping", "id": 1})
    conn.recv_type("pong")


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("kind", choices=["worlds", "names", "names-removed", "same-name"])
    parser.add_argument("--warm", type=int, default=500)
    parser.add_argument("--cycles", type=int, default=3000)
    parser.add_argument("--every", type=int, default=1000, help="cycles per RSS sample")
    parser.add_argument("--arg", action="append", default=[], help="a flag for serve")
    args = parser.parse_args()
    with tempfile.TemporaryDirectory() as tmp:
        server = launch(Path(tmp) / "log", tuple(args.arg), trace_dir=Path(tmp) / "snaps")
        try:
            cycle = churn(args.kind, server.ports["control"], server.ports["robot"])
            for i in range(args.warm):
                cycle(i)
            first = server.snapshot(collect=True)
            rss = []
            for i in range(args.warm, args.warm + args.cycles):
                cycle(i)
                if (i - args.warm + 1) % args.every == 0:
                    rss.append(f"{i + 1}: {server.rss_mb():.1f}")
            last = server.snapshot(collect=True)
            figures = [json.loads(p.read_text()) for p in (first, last)]
            growth = memtrace.growth(first.with_suffix(".pickle"), last.with_suffix(".pickle"))
        finally:
            server.stop()
    a, b = figures
    per = (b["traced_mb"] - a["traced_mb"]) * 1e6 / args.cycles
    print(
        f"{args.kind}: after {args.warm} cycles traced {a['traced_mb']} MB, RSS "
        f"{a['rss_mb']} MB; after {args.warm + args.cycles}: traced {b['traced_mb']} MB, "
        f"RSS {b['rss_mb']} MB ({per:+.0f} B traced per cycle)"
    )
    print("RSS (MB) after cycles:", ", ".join(rss))
    print("\n".join(growth))
    return 0


if __name__ == "__main__":
    sys.exit(main())
