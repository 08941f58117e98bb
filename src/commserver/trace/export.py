"""``commserver trace export FILE --csv DIR``: the tidy tables as CSV files.

``copies.csv`` (one row per copy), ``messages.csv`` (one per message sent) and
``ticks.csv`` (one per tick with traffic): the columns of ``analysis``; empty cells
are nulls.  ``pandas.read_csv`` reads each directly.
"""

from __future__ import annotations

import csv
from collections.abc import Sequence
from pathlib import Path

from commserver.trace.analysis import COPY_COLUMNS, MESSAGE_COLUMNS, TICK_COLUMNS, Tables


def write_csv(t: Tables, out: Path) -> list[Path]:
    """Write the three tables into ``out`` (created if missing); return their paths."""
    out.mkdir(parents=True, exist_ok=True)
    written = []
    for name, columns, rows in (
        ("copies", COPY_COLUMNS, t.copies),
        ("messages", MESSAGE_COLUMNS, t.messages),
        ("ticks", TICK_COLUMNS, t.ticks),
    ):
        path = out / f"{name}.csv"
        with path.open("w", newline="") as f:
            writer = csv.DictWriter(f, fieldnames=list(columns), extrasaction="ignore")
            writer.writeheader()
            writer.writerows(rows)
        written.append(path)
    return written


def read_csv(path: Path) -> Sequence[dict[str, str]]:
    """A written table back as rows of strings (tests and quick looks)."""
    with path.open(newline="") as f:
        return list(csv.DictReader(f))
