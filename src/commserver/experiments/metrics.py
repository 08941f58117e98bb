"""The summary of a run: delivery ratio, latency percentiles in ticks, drops by reason.

Copies are counted as the core counts them (every receiver a message was examined
for, in range or not): ``delivery_ratio`` is delivered / created, and
``in_range_delivery_ratio`` leaves out the copies dropped as ``out_of_range``, i.e.
it is the ratio among receivers the radio could reach.  Latency is the receive tick
minus the send tick of each delivered copy.
"""

from __future__ import annotations

import math
from collections import Counter
from collections.abc import Mapping
from typing import Any

from commserver.core import CommSystem

PERCENTILES = (50, 90, 99)


def percentile(histogram: Mapping[int, int], q: float) -> float | None:
    """The nearest-rank q-th percentile of a histogram value -> count (None if empty)."""
    total = sum(histogram.values())
    if not total:
        return None
    rank, seen = max(1, math.ceil(q / 100 * total)), 0
    for value in sorted(histogram):
        seen += histogram[value]
        if seen >= rank:
            return float(value)
    raise AssertionError("unreachable: the ranks add up to the total")


def summarize(core: CommSystem, latencies: Counter[int]) -> dict[str, Any]:
    """The metrics of a finished run, from the core's counters and the latencies seen."""
    stats = core.stats
    dropped = {str(reason): n for reason, n in sorted(stats.dropped.items()) if n}
    rejected = {str(reason): n for reason, n in sorted(stats.rejected.items()) if n}
    reachable = stats.created - dropped.get("out_of_range", 0)
    summary: dict[str, Any] = {
        "ticks": core.tick,
        "messages": stats.accepted,
        "copies": stats.created,
        "delivered": stats.delivered,
        "pending": stats.pending,
        "delivery_ratio": _ratio(stats.delivered, stats.created),
        "in_range_delivery_ratio": _ratio(stats.delivered, reachable),
    }
    for q in PERCENTILES:
        summary[f"latency_p{q}"] = percentile(latencies, q)
    summary["latency_max"] = float(max(latencies)) if latencies else None
    summary["latency_mean"] = (
        sum(v * n for v, n in latencies.items()) / stats.delivered if stats.delivered else None
    )
    summary["dropped"] = dropped
    summary["rejected"] = rejected
    return summary


def _ratio(part: int, whole: int) -> float | None:
    return part / whole if whole else None


def flat(summary: Mapping[str, Any]) -> dict[str, Any]:
    """The summary as one flat row (``dropped.lost``, ``rejected.no_capability``)."""
    row: dict[str, Any] = {}
    for key, value in summary.items():
        if isinstance(value, Mapping):
            row.update({f"{key}.{k}": v for k, v in value.items()})
        else:
            row[key] = value
    return row
