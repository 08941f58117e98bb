"""What scripts/gen_radio_docs.py and scripts/gen_medium_docs.py share: put a generated
section between its START and END markers in a document (appended when missing), and the
command line that writes it or, with ``--check``, only compares (exit 1 when stale).

The generators import it as a sibling module: ``python scripts/gen_*_docs.py`` puts
scripts/ first on the import path.
"""

from __future__ import annotations

import argparse
from collections.abc import Callable
from pathlib import Path


def updated(text: str, start: str, end: str, section: str) -> str:
    """``text`` with the section between ``start`` and ``end`` replaced (or appended)."""
    if start in text:
        head, _, rest = text.partition(start)
        _, _, tail = rest.partition(end + "\n")
        return head + section + tail
    return text.rstrip("\n") + "\n\n" + section


def main(doc: Path, start: str, end: str, section: Callable[[], str], about: str | None) -> int:
    """Write the section into ``doc``, or with ``--check`` only compare (1 when stale)."""
    parser = argparse.ArgumentParser(description=about)
    parser.add_argument("--check", action="store_true", help="only compare")
    args = parser.parse_args()
    text = doc.read_text()
    new = updated(text, start, end, section())
    if args.check:
        return 0 if new == text else 1
    doc.write_text(new)
    return 0
