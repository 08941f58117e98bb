"""``commserver run SCENARIO``: its flags (imported by every ``commserver`` command, so
light); what it does is in ``command``, imported only when it runs."""

from __future__ import annotations

import argparse
from pathlib import Path

from commserver.argtypes import positive


def add_run(parser: argparse.ArgumentParser) -> None:
    """The flags of ``commserver run``."""
    parser.add_argument("scenario", type=Path, help="a scenario TOML file")
    parser.add_argument("--ticks", type=positive, help="ticks to run (default: [scenario] ticks)")
    parser.add_argument(
        "--seed",
        type=int,
        help="seed (default: [scenario] seed); with --seeds, the first of N consecutive seeds",
    )
    parser.add_argument(
        "--trace",
        type=Path,
        help="write every send, op, delivery and dropped copy as JSON lines (single runs)",
    )
    parser.add_argument(
        "--output", "-o", type=Path, help="write the summary (or the sweep's rows) as .csv or .json"
    )
    parser.add_argument("--json", action="store_true", help="print the summary as JSON")
    parser.add_argument(
        "--sweep",
        action="append",
        default=[],
        metavar="NAME=V1,V2",
        help="sweep a setting (repeatable): delay, prob, range, robots, "
        "ticks, or a dotted path such as traffic.0.every",
    )
    parser.add_argument("--seeds", type=positive, default=1, help="seeds per setting (sweeps)")
    parser.add_argument("--jobs", type=positive, help="worker processes (default: every core)")
    parser.add_argument(
        "--plot",
        type=Path,
        metavar="PREFIX",
        help="sweeps: write PREFIX-<setting>.png per swept setting",
    )
    parser.add_argument("--no-progress", action="store_true", help="no progress bar")
    parser.set_defaults(run=main)


def main(args: argparse.Namespace) -> int:
    """Run the command (see ``command.main``)."""
    from commserver.experiments.command import main as run

    return run(args)
