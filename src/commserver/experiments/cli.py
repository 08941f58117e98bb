"""``commserver run SCENARIO``: one headless run, or a sweep of settings and seeds."""

from __future__ import annotations

import argparse
import contextlib
import sys
from collections.abc import Iterator
from pathlib import Path
from typing import IO, Any

from commserver.exceptions import CommServerError
from commserver.experiments import report
from commserver.experiments.batch import run_scenario, tuned_gc
from commserver.experiments.scenario import Scenario, ScenarioError, load

EXIT_USAGE = 2


def _positive(text: str) -> int:
    """An argparse type: an integer of at least 1."""
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected an integer, got {text!r}") from None
    if value < 1:
        raise argparse.ArgumentTypeError(f"must be at least 1, not {value}")
    return value


def add_run(parser: argparse.ArgumentParser) -> None:
    """The flags of ``commserver run``."""
    parser.add_argument("scenario", type=Path, help="a scenario TOML file")
    parser.add_argument("--ticks", type=_positive, help="ticks to run (default: [scenario] ticks)")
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
    parser.add_argument("--seeds", type=_positive, default=1, help="seeds per setting (sweeps)")
    parser.add_argument("--jobs", type=_positive, help="worker processes (default: every core)")
    parser.add_argument(
        "--plot",
        type=Path,
        metavar="PREFIX",
        help="sweeps: write PREFIX-<setting>.png per swept setting",
    )
    parser.add_argument("--no-progress", action="store_true", help="no progress bar")
    parser.set_defaults(run=main)


def main(args: argparse.Namespace) -> int:
    """Run the command; a bad scenario or flag exits 2 with one line saying why."""
    with tuned_gc():
        return _main(args)


def _main(args: argparse.Namespace) -> int:
    try:
        scenario = load(args.scenario)
        if args.sweep or args.seeds > 1:
            return _sweep(scenario, args)
        return _single(scenario, args)
    except CommServerError as exc:
        print(f"commserver run: {exc.message}", file=sys.stderr)
        return EXIT_USAGE
    except ImportError as exc:
        print(
            f"commserver run: {exc.name} is missing: pip install 'commserver[experiments]'",
            file=sys.stderr,
        )
        return EXIT_USAGE


@contextlib.contextmanager
def _maybe_open(path: Path | None) -> Iterator[IO[str] | None]:
    if path is None:
        yield None
        return
    with path.open("w") as handle:
        yield handle


def _single(scenario: Scenario, args: argparse.Namespace) -> int:
    with _maybe_open(args.trace) as trace:
        summary = run_scenario(scenario, seed=args.seed, ticks=args.ticks, trace=trace)
    name = scenario.file.scenario.name or scenario.source
    print(report.as_json(summary) if args.json else report.table(summary, name))
    if args.output is not None:
        _write(args.output, summary, [summary])
    return 0


def _write(path: Path, summary: Any, rows: list[dict[str, Any]]) -> None:
    if path.suffix == ".json":
        path.write_text(report.as_json(summary) + "\n")
    elif path.suffix == ".csv":
        path.write_text(report.as_csv(rows))
    else:
        raise ScenarioError(f"--output {path}: the name must end in .csv or .json")


def _sweep(scenario: Scenario, args: argparse.Namespace) -> int:
    import tomllib

    from commserver.experiments import sweep

    if args.trace is not None:
        raise ScenarioError("--trace traces one run: leave out --sweep and --seeds")
    axes = [sweep.parse_axis(spec) for spec in args.sweep]
    data = tomllib.loads(Path(scenario.source).read_text())
    first = scenario.file.scenario.seed if args.seed is None else args.seed
    seeds = list(range(first, first + args.seeds))
    settings, jobs = sweep.plan(data, axes, seeds, scenario.source, scenario.base_dir, args.ticks)
    workers = min(args.jobs or sweep.default_workers(), len(jobs))
    with _progress(len(jobs), args.no_progress) as advance:
        results = sweep.run_jobs(jobs, workers, advance)
    rows = sweep.tidy_rows(settings, results)
    names = [a.name for a in axes]
    print(report.sweep_table(rows, names))
    if args.output is not None:
        if args.output.suffix == ".csv":
            with args.output.open("w", newline="") as out:
                sweep.write_csv(rows, out)
        else:
            _write(args.output, rows, rows)
    if args.plot is not None:
        from commserver.experiments.plot import plot_sweep

        for path in plot_sweep(rows, names or ["seed"], args.plot):
            print(f"wrote {path}")
    return 0


@contextlib.contextmanager
def _progress(total: int, disabled: bool) -> Iterator[Any]:
    from rich.progress import Progress

    with Progress(disable=disabled, transient=True, console=_stderr_console()) as bar:
        task = bar.add_task("runs", total=total)
        yield lambda: bar.advance(task)


def _stderr_console() -> Any:
    from rich.console import Console

    return Console(stderr=True)
