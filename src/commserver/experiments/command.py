"""What ``commserver run`` does: one headless run, or a sweep of settings and seeds."""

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
