"""A run's summary for people (a table) and for programs (CSV, JSON)."""

from __future__ import annotations

import csv
import io
import json
import statistics
from collections.abc import Mapping, Sequence
from typing import Any

from commserver.experiments.metrics import PERCENTILES, flat


def _num(value: Any, digits: int = 3) -> str:
    """A number for the table: ``digits`` decimals, trailing zeros of the fraction cut
    (never of the whole part: 159690.0 with no decimals is ``159690``, not ``15969``)."""
    if value is None:
        return "-"
    if isinstance(value, float):
        if value != value:
            return "nan"
        text = f"{value:.{digits}f}"
        return text.rstrip("0").rstrip(".") if "." in text else text
    return str(value)


def _reasons(counts: Mapping[str, int]) -> str:
    return ", ".join(f"{reason} {n}" for reason, n in counts.items()) or "none"


def table(summary: Mapping[str, Any], title: str = "") -> str:
    """The summary of one run as aligned rows."""
    s = summary
    rows = [
        ("scenario", f"{title} (seed {s['seed']}, {s['ticks']} ticks)"),
        ("messages", f"{s['messages']} sent; rejected: {_reasons(s['rejected'])}"),
        ("copies", f"{s['copies']} created, {s['delivered']} delivered, {s['pending']} pending"),
        (
            "delivery ratio",
            f"{_num(s['delivery_ratio'])} of all copies, "
            f"{_num(s['in_range_delivery_ratio'])} of copies in range",
        ),
        (
            "latency (ticks)",
            "  ".join(
                [f"p{q} {_num(s[f'latency_p{q}'])}" for q in PERCENTILES]
                + [f"max {_num(s['latency_max'])}", f"mean {_num(s['latency_mean'])}"]
            ),
        ),
        ("dropped", _reasons(s["dropped"])),
        ("timeline errors", str(s["timeline_errors"])),
        (
            "speed",
            f"{_num(s['ticks_per_s'], 1)} ticks/s, {_num(s['copies_per_s'], 0)} copies/s "
            f"({_num(s['seconds'])} s)",
        ),
    ]
    width = max(len(k) for k, _ in rows)
    return "\n".join(f"{k.ljust(width)}  {v}" for k, v in rows)


def as_json(summary: Mapping[str, Any]) -> str:
    """The summary as a JSON document."""
    return json.dumps(summary, indent=2, sort_keys=True)


def as_csv(rows: Sequence[Mapping[str, Any]]) -> str:
    """Flat rows as CSV with a header."""
    out = io.StringIO()
    flat_rows = [flat(r) for r in rows]
    columns = list(dict.fromkeys(k for r in flat_rows for k in r))
    writer = csv.DictWriter(out, fieldnames=columns, lineterminator="\n", restval="")
    writer.writeheader()
    writer.writerows({k: "" if v is None else v for k, v in r.items()} for r in flat_rows)
    return out.getvalue()


def sweep_table(rows: Sequence[Mapping[str, Any]], axes: Sequence[str]) -> str:
    """Mean over seeds of the main metrics, one line per setting."""
    metrics = ("delivery_ratio", "in_range_delivery_ratio", "latency_mean", "latency_p90")
    groups: dict[tuple[Any, ...], list[Mapping[str, Any]]] = {}
    for row in rows:
        groups.setdefault(tuple(row[a] for a in axes), []).append(row)
    header = [*axes, "seeds", *metrics]
    lines = [header]
    for key, members in groups.items():
        means = []
        for m in metrics:
            values = [float(r[m]) for r in members if r.get(m) is not None]
            means.append(_num(statistics.fmean(values)) if values else "-")
        lines.append([*(str(k) for k in key), str(len(members)), *means])
    widths = [max(len(line[i]) for line in lines) for i in range(len(header))]
    return "\n".join(
        "  ".join(c.ljust(w) for c, w in zip(line, widths, strict=True)) for line in lines
    )
