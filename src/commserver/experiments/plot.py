"""Figures of a sweep: each metric against each swept setting, with a 95% band.

For a setting S, the x axis is S's values; each other combination of the swept
settings is one line: the mean over seeds, and a band of mean +- t * s / sqrt(n)
(Student's t, 95%, n seeds).  Needs matplotlib (the ``experiments`` extra); it draws
with the Agg backend, so no display is needed.
"""

from __future__ import annotations

import math
import statistics
from collections import defaultdict
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

PLOT_METRICS = (
    "delivery_ratio",
    "in_range_delivery_ratio",
    "latency_mean",
    "latency_p50",
    "latency_p90",
    "latency_p99",
)  # and one panel per drop reason the rows hold (dropped.lost, ...)
# Two-sided 95% quantiles of Student's t by degrees of freedom (1-30); 1.96 beyond.
T95 = (
    12.706,
    4.303,
    3.182,
    2.776,
    2.571,
    2.447,
    2.365,
    2.306,
    2.262,
    2.228,
    2.201,
    2.179,
    2.160,
    2.145,
    2.131,
    2.120,
    2.110,
    2.101,
    2.093,
    2.086,
    2.080,
    2.074,
    2.069,
    2.064,
    2.060,
    2.056,
    2.052,
    2.048,
    2.045,
    2.042,
)


def band(values: Sequence[float]) -> tuple[float, float]:
    """Mean and the half-width of its 95% confidence interval (0 for one value)."""
    mean = statistics.fmean(values)
    if len(values) < 2:
        return mean, 0.0
    t = T95[len(values) - 2] if len(values) - 1 <= len(T95) else 1.96
    return mean, t * statistics.stdev(values) / math.sqrt(len(values))


def series(
    rows: Sequence[Mapping[str, Any]], axis: str, others: Sequence[str], metric: str
) -> dict[tuple[Any, ...], list[tuple[Any, float, float]]]:
    """Per combination of the other settings: (x, mean, half-width) points, x in order."""
    groups: dict[tuple[Any, ...], dict[Any, list[float]]] = defaultdict(lambda: defaultdict(list))
    for row in rows:
        if row.get(metric) is not None:
            groups[tuple(row[o] for o in others)][row[axis]].append(float(row[metric]))
    return {key: [(x, *band(vals)) for x, vals in points.items()] for key, points in groups.items()}


def plot_sweep(rows: Sequence[Mapping[str, Any]], axes: Sequence[str], prefix: Path) -> list[Path]:
    """One PNG per swept setting, a panel per metric; returns the files written."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    metrics = [*PLOT_METRICS, *sorted({k for r in rows for k in r if k.startswith("dropped.")})]
    columns = min(4, len(metrics))
    lines = -(-len(metrics) // columns)
    written = []
    for axis in axes:
        others = [a for a in axes if a != axis]
        figure, grid = plt.subplots(
            lines, columns, figsize=(4 * columns, 3.2 * lines), squeeze=False
        )
        panels = [panel for row in grid for panel in row]
        for panel in panels[len(metrics) :]:
            panel.set_visible(False)
        for panel, metric in zip(panels, metrics, strict=False):
            _panel(panel, series(rows, axis, others, metric), others)
            panel.set_xlabel(axis)
            panel.set_title(metric)
        if others:
            panels[0].legend(fontsize="small")
        figure.suptitle(f"mean over seeds, 95% band — against {axis}")
        figure.tight_layout()
        path = prefix.with_name(f"{prefix.name}-{axis.replace('.', '_')}.png")
        figure.savefig(path, dpi=100)
        plt.close(figure)
        written.append(path)
    return written


def _panel(
    panel: Any,
    lines: Mapping[tuple[Any, ...], list[tuple[Any, float, float]]],
    others: Sequence[str],
) -> None:
    """One metric: a line and its band per combination of the other settings."""
    for key, points in sorted(lines.items(), key=lambda item: _order(item[0])):
        categorical = _categorical(points)
        if not categorical:
            points = sorted(points, key=lambda p: float(p[0]))
        xs = list(range(len(points))) if categorical else [p[0] for p in points]
        label = ", ".join(f"{o}={v}" for o, v in zip(others, key, strict=True)) or None
        panel.plot(xs, [p[1] for p in points], marker="o", label=label)
        panel.fill_between(
            xs, [p[1] - p[2] for p in points], [p[1] + p[2] for p in points], alpha=0.2
        )
        if categorical:
            panel.set_xticks(xs, [str(p[0]) for p in points])


def _order(key: tuple[Any, ...]) -> tuple[tuple[int, Any], ...]:
    # numbers by value, then anything else by its text: a legend in the values' order
    return tuple(
        (0, v) if isinstance(v, int | float) and not isinstance(v, bool) else (1, str(v))
        for v in key
    )


def _categorical(points: Sequence[tuple[Any, float, float]]) -> bool:
    return not all(isinstance(p[0], int | float) and not isinstance(p[0], bool) for p in points)
