"""Where each key of a TOML text sits: so a scenario error can name its line.

``tomllib`` gives values, not positions; this scans the text for table headers and
``key =`` lines (the layout every hand-written scenario uses) and maps each key's path,
e.g. ``("at", 2, "args")``, to its 1-based line.  Sub-keys of an inline table resolve
to the line of the table's key.
"""

from __future__ import annotations

import re
from collections import Counter
from collections.abc import Sequence

_BARE = r"[A-Za-z0-9_-]+"
_PART = rf"(?:{_BARE}|\"[^\"]*\"|'[^']*')"
_DOTTED = rf"{_PART}(?:\s*\.\s*{_PART})*"
_ARRAY_HEADER = re.compile(rf"^\s*\[\[\s*({_DOTTED})\s*\]\]")
_TABLE_HEADER = re.compile(rf"^\s*\[\s*({_DOTTED})\s*\]")
_KEY = re.compile(rf"^\s*({_DOTTED})\s*=")

Path = tuple[str | int, ...]


def _parts(dotted: str) -> list[str]:
    return [p.strip().strip("\"'") for p in re.findall(_PART, dotted)]


class KeyLines:
    """Path of every table and key of one TOML text to the line it starts on."""

    def __init__(self, text: str) -> None:
        self.lines: dict[Path, int] = {}
        counts: Counter[tuple[str, ...]] = Counter()
        table: Path = ()
        for number, line in enumerate(text.splitlines(), start=1):
            if match := _ARRAY_HEADER.match(line):
                name = tuple(_parts(match.group(1)))
                table = (*name, counts[name])
                counts[name] += 1
            elif match := _TABLE_HEADER.match(line):
                table = tuple(_parts(match.group(1)))
            elif match := _KEY.match(line):
                self.lines.setdefault((*table, *_parts(match.group(1))), number)
                continue
            else:
                continue
            self.lines.setdefault(table, number)

    def line_of(self, path: Sequence[str | int]) -> int | None:
        """The line of ``path``, else of its nearest enclosing key or table."""
        key = tuple(path)
        while key:
            if key in self.lines:
                return self.lines[key]
            key = key[:-1]
        return None
