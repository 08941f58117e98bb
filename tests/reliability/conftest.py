from __future__ import annotations

from typing import Any


def pytest_terminal_summary(terminalreporter: Any) -> None:
    from tests.reliability.test_fuzz import TRIED

    if TRIED:
        total = sum(TRIED.values())
        detail = ", ".join(f"{k}: {v}" for k, v in sorted(TRIED.items()))
        terminalreporter.write_line(f"fuzz: {total} inputs tried against live endpoints ({detail})")
