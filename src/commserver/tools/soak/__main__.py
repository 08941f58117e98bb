"""``scripts/soak --minutes N`` (see the package docstring)."""

from __future__ import annotations

import argparse
import asyncio
import json
import sys
from dataclasses import asdict
from pathlib import Path

from commserver.tools import memtrace
from commserver.tools.process import launch, stop_on_sigterm
from commserver.tools.soak import __doc__ as DOC
from commserver.tools.soak.load import Load, Soak
from commserver.tools.soak.report import verdict


def main(argv: list[str] | None = None) -> int:
    """Run the soak; print one line per sample and a JSON summary; 1 if anything broke."""
    p = argparse.ArgumentParser(prog="scripts/soak", description=(DOC or "").split("\n")[0])
    p.add_argument("--minutes", type=float, default=10.0)
    p.add_argument("--interval", type=float, default=60.0, help="seconds between samples")
    p.add_argument("--robots", type=int, default=Load.robots)
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--out", default="soak-out", help="the server log and the samples")
    p.add_argument(
        "--server-arg", action="append", default=[], help="an extra flag for commserver serve"
    )
    p.add_argument(
        "--tracemalloc",
        action="store_true",
        help="trace the server's allocations; print the sites that grew after the first sample",
    )
    args = p.parse_args(argv)
    stop_on_sigterm()
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    trace_dir = out / "tracemalloc" if args.tracemalloc else None
    server = launch(out / "server.log", tuple(args.server_arg), trace_dir=trace_dir)
    try:
        load = Load(robots=args.robots)
        soak = Soak(server, load, args.seed, verbose=True, trace=args.tracemalloc)
        samples = asyncio.run(soak.run(args.minutes, args.interval))
        summary = verdict(soak, samples)
        if soak.snapshots:
            summary["tracemalloc"] = memtrace.summary(soak.snapshots)
    finally:
        summary_exit = server.stop()
    summary["server_exit_code"] = summary_exit
    (out / "samples.json").write_text(json.dumps([asdict(s) for s in samples], indent=1))
    print(json.dumps(summary, indent=2))
    return 1 if summary["problems"] or summary_exit != 0 else 0


if __name__ == "__main__":
    sys.exit(main())
