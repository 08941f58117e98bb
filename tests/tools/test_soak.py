"""The soak's quick mode: a few seconds of the mixed load against a server process."""

from __future__ import annotations

from pathlib import Path

from commserver.tools.process import launch
from commserver.tools.soak.load import Load, Soak
from commserver.tools.soak.report import percentiles, verdict

# Short lives and a busy panel, so a few seconds see churn, kicks and every kind of op.
QUICK = Load(robots=8, send_hz=10.0, lifetime_s=1.5, control_hz=8.0)


async def test_a_quick_soak_churns_changes_and_keeps_every_count(tmp_path: Path) -> None:
    server = launch(tmp_path / "server.log")
    try:
        soak = Soak(server, QUICK, seed=3)
        samples = await soak.run(minutes=0.12, interval=2.0)
        summary = verdict(soak, samples)
    finally:
        exit_code = server.stop()
    assert summary["problems"] == []
    assert len(samples) >= 3
    assert summary["connects"] > QUICK.robots  # robots came and went
    assert {"bye", "abrupt"} <= set(summary["leaves"])
    assert summary["control"].get("remove_robot", 0) > 0
    sent, received = summary["probes_sent_received"]
    assert sent - 2 <= received <= sent  # at most the copies in flight when it stopped
    assert all(s.tasks > 0 and s.fds > 0 and s.rss_mb > 0 for s in samples)
    assert exit_code == 0


def test_percentiles_of_a_window() -> None:
    assert percentiles([float(v) for v in range(1, 101)]) == {
        "p50": 50.5,
        "p95": 95.05,
        "p99": 99.01,
        "max": 100.0,
    }
    assert percentiles([1.0]) == {}
