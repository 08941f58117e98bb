"""The fuzzer's quick mode: a few thousand inputs against a server process, nothing found.

``scripts/fuzz --per-endpoint 100000`` is the same run at volume (README, Reliability).
Run against the code before issue 18's fixes, this quick mode finds its findings 1
and 2 (``internal_error`` from ``int(nan)`` in the grid and from RecursionError); run
against the HTTP face before its fixes (test_http_findings.py), 2 ``internal_error``
and 259 tracebacks in the server log.
"""

from __future__ import annotations

from pathlib import Path

from commserver.tools.fuzz.run import Fuzzer
from commserver.tools.process import launch

PER_ENDPOINT = 1000
CHECK_EVERY = 250


def test_a_quick_fuzz_of_every_endpoint_finds_nothing(tmp_path: Path) -> None:
    server = launch(tmp_path / "server.log")
    try:
        report = Fuzzer(server, tmp_path, seed=18, check_every=CHECK_EVERY).run(PER_ENDPOINT)
    finally:
        exit_code = server.stop()
    summary = report.summary()
    assert summary["findings"] == {}, summary["saved"]
    assert dict(report.inputs) == {
        "robot": PER_ENDPOINT,
        "environment": PER_ENDPOINT,
        "control": PER_ENDPOINT,
        "http": PER_ENDPOINT,
    }
    assert set(report.kinds) == {"frame", "first", "raw"}
    assert summary["checks"] == PER_ENDPOINT // CHECK_EVERY + 1
    assert (summary["checks_failed"], summary["identities_held"], summary["tracebacks"]) == (
        0,
        True,
        0,
    )
    assert "errors.internal_error" not in summary["error_counters"]
    assert all(c.http_ms is not None for c in report.checks)  # the HTTP face checked too
    assert exit_code == 0  # and it still shut down in order
