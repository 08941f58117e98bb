"""Sweeps: one scenario over a grid of settings and seeds, across the machine's cores.

``--sweep delay=0,1,2 --sweep prob=50,100 --seeds 10`` runs 3 x 2 settings x 10 seeds.
A setting's name is a dotted path into the scenario file (``system.delay``,
``traffic.0.every``, ``fleet.count``) or one of the short names in ``ALIASES``.
Each run is independent (its own model, its own seed), the pool only decides where it
runs, and rows are written sorted by (setting, seed): the same inputs give the same
CSV byte for byte.  Wall-clock figures are left out of it for that reason.
"""

from __future__ import annotations

import copy
import csv
import itertools
import json
import multiprocessing
import os
from collections.abc import Callable, Iterable, Mapping, Sequence
from concurrent.futures import ProcessPoolExecutor, as_completed
from dataclasses import dataclass
from pathlib import Path
from typing import IO, Any

from commserver.exceptions import did_you_mean
from commserver.experiments.batch import run_scenario, tuned_gc
from commserver.experiments.metrics import flat
from commserver.experiments.scenario import ScenarioError, from_dict

ALIASES: dict[str, tuple[str | int, ...]] = {
    "range": ("system", "range"),
    "delay": ("system", "delay"),
    "prob": ("system", "delivery_prob"),
    "delivery_prob": ("system", "delivery_prob"),
    "robots": ("fleet", "count"),
    "ticks": ("scenario", "ticks"),
}
TIMING = ("seconds", "ticks_per_s", "copies_per_s")


@dataclass(frozen=True, slots=True)
class Axis:
    """One swept setting: its name as given, its path in the file, its values."""

    name: str
    path: tuple[str | int, ...]
    values: tuple[Any, ...]


def parse_axis(spec: str) -> Axis:
    """``name=v1,v2,...``; each value is read as JSON where it parses, else a string."""
    name, sep, raw = spec.partition("=")
    if not sep or not name or not raw:
        raise ScenarioError(f"--sweep {spec!r}: expected name=v1,v2,...")
    if "." not in name and name not in ALIASES:  # a table is not a setting: a typo
        raise ScenarioError(
            f"--sweep {name}: no such setting{did_you_mean(name, ALIASES)}; a short name "
            f"({', '.join(ALIASES)}) or a dotted path into the file, such as system.range"
        )
    path = ALIASES.get(name) or tuple(int(p) if p.isdigit() else p for p in name.split("."))
    return Axis(name, path, tuple(_value(v) for v in raw.split(",")))


def _value(raw: str) -> Any:
    try:
        return json.loads(raw)
    except json.JSONDecodeError:
        return raw


def _set(data: dict[str, Any], path: Sequence[str | int], value: Any) -> None:
    node: Any = data
    for part in path[:-1]:
        node = node[part] if isinstance(part, int) else node.setdefault(part, {})
    node[path[-1]] = value


def variant(data: Mapping[str, Any], axes: Sequence[Axis], values: Sequence[Any]) -> dict[str, Any]:
    """A copy of the scenario data with one grid point's values set."""
    out = copy.deepcopy(dict(data))
    for axis, value in zip(axes, values, strict=True):
        try:
            _set(out, axis.path, value)
        except (IndexError, KeyError, TypeError):
            raise ScenarioError(f"--sweep {axis.name}: the scenario has no {axis.name}") from None
    return out


@dataclass(frozen=True, slots=True)
class Job:
    """One run of the grid: which setting, which seed, and the scenario data."""

    setting: int
    seed: int
    data: dict[str, Any]
    source: str
    base_dir: str
    ticks: int | None


def run_job(job: Job) -> tuple[int, int, dict[str, Any]]:
    """Run one job (in a worker process); return its key and flat summary."""
    scenario = from_dict(job.data, job.source, Path(job.base_dir))
    with tuned_gc():  # a spawned worker starts with the default collector settings
        summary = run_scenario(scenario, seed=job.seed, ticks=job.ticks)
    return job.setting, job.seed, flat(summary)


def plan(
    data: Mapping[str, Any],
    axes: Sequence[Axis],
    seeds: Sequence[int],
    source: str,
    base_dir: Path,
    ticks: int | None,
) -> tuple[list[dict[str, Any]], list[Job]]:
    """Every grid point (checked now, before any run) and every (point, seed) job."""
    settings, jobs = [], []
    for index, values in enumerate(itertools.product(*(a.values for a in axes))):
        setting = {a.name: v for a, v in zip(axes, values, strict=True)}
        data_i = variant(data, axes, values)
        try:
            from_dict(data_i, source, base_dir)
        except ScenarioError as exc:
            label = ", ".join(f"{k}={v}" for k, v in setting.items())
            raise ScenarioError(f"with {label}: {exc}") from None
        settings.append(setting)
        jobs += [Job(index, seed, data_i, source, str(base_dir), ticks) for seed in seeds]
    return settings, jobs


def run_jobs(
    jobs: Sequence[Job], workers: int, progress: Callable[[], None] = lambda: None
) -> dict[tuple[int, int], dict[str, Any]]:
    """Run the jobs on a pool of ``workers`` processes (1: in this process)."""
    results: dict[tuple[int, int], dict[str, Any]] = {}
    if workers <= 1:
        for job in jobs:
            setting, seed, row = run_job(job)
            results[setting, seed] = row
            progress()
        return results
    context = multiprocessing.get_context("spawn")  # no fork of a threaded parent
    with ProcessPoolExecutor(max_workers=workers, mp_context=context) as pool:
        for future in as_completed([pool.submit(run_job, job) for job in jobs]):
            setting, seed, row = future.result()
            results[setting, seed] = row
            progress()
    return results


def default_workers() -> int:
    """The cores this process may use."""
    return len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else os.cpu_count() or 1


def tidy_rows(
    settings: Sequence[Mapping[str, Any]], results: Mapping[tuple[int, int], Mapping[str, Any]]
) -> list[dict[str, Any]]:
    """One row per (setting, seed), sorted, every row with the same columns."""
    rows = []
    for (index, seed), summary in sorted(results.items()):
        row = {**settings[index], "seed": seed}
        row.update({k: v for k, v in summary.items() if k not in TIMING and k != "seed"})
        rows.append(row)
    columns = _columns(rows)
    return [
        {c: row.get(c, 0 if c.startswith(("dropped.", "rejected.")) else None) for c in columns}
        for row in rows
    ]


def _columns(rows: Iterable[Mapping[str, Any]]) -> list[str]:
    fixed: list[str] = []
    counts: set[str] = set()
    for row in rows:
        for key in row:
            if key.startswith(("dropped.", "rejected.")):
                counts.add(key)
            elif key not in fixed:
                fixed.append(key)
    return fixed + sorted(counts)


def write_csv(rows: Sequence[Mapping[str, Any]], out: IO[str]) -> None:
    """The tidy rows as CSV (None as an empty cell)."""
    if not rows:
        return
    writer = csv.DictWriter(out, fieldnames=list(rows[0]), lineterminator="\n")
    writer.writeheader()
    for row in rows:
        writer.writerow({k: "" if v is None else v for k, v in row.items()})
