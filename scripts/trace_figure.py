#!/usr/bin/env python3
"""Trace a real run of the demo and draw the README's "Seeing what happened" figure.

Runs ``commserver demo``'s mission (16 ticks, seed 2004) against an in-process server
started with ``--trace``, then ``commserver trace report`` on that trace, and copies
its per-link delivery matrix to docs/trace-link-matrix.png
(``--out`` to change it; ``--report DIR`` keeps the whole report).  Needs matplotlib:
``pip install 'commserver[plot]'``.

    python scripts/trace_figure.py
"""

from __future__ import annotations

import argparse
import asyncio
import contextlib
import dataclasses
import io
import shutil
import tempfile
from pathlib import Path

from commserver.config import ServerConfig
from commserver.demo import Demo
from commserver.protocol import trace as fmt
from commserver.server import CommServer
from commserver.trace.analysis import tables
from commserver.trace.replay import check
from commserver.trace.report import write_report

ROOT = Path(__file__).resolve().parent.parent
OUT = ROOT / "docs" / "trace-link-matrix.png"


async def traced_demo(trace: Path, ticks: int) -> None:
    """The demo's mission, as ``commserver demo`` runs it, with the trace on."""
    config = dataclasses.replace(
        ServerConfig(),
        robot_port=0,
        environment_port=0,
        control_port=0,
        http_port=None,  # no panel: the fixed 7180 is never bound
        seed=2004,
        log_level="warning",
        trace=str(trace),
    )
    async with CommServer(config) as server:
        demo = Demo(server)
        try:
            with contextlib.redirect_stdout(io.StringIO()):  # the figure, not the story
                await demo.run(ticks)
        finally:
            await demo.close()


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--ticks", type=int, default=16)
    parser.add_argument("--out", type=Path, default=OUT)
    parser.add_argument("--report", type=Path, help="also keep the whole report here")
    args = parser.parse_args()
    with tempfile.TemporaryDirectory() as tmp:
        trace = Path(tmp) / "demo.trace"
        asyncio.run(traced_demo(trace, args.ticks))
        records = fmt.decode_records(trace.read_bytes())
        assert check(records).identical, "the demo's trace does not replay identically"
        report = args.report or Path(tmp) / "report"
        write_report(tables(records), records, report)
        args.out.parent.mkdir(parents=True, exist_ok=True)
        shutil.copyfile(report / "link-matrix.png", args.out)
    print(f"wrote {args.out} ({len(records)} trace records, replayed identically)")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
