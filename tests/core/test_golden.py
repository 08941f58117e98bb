"""Same seed, same deliveries before and after radio v2: the recorded v1 run replays.

``data/golden_v1.json`` was written by the v1 core (before the stage pipeline existed)
with ``python -m tests.core.test_golden``; with no radio model configured, today's core
must deliver exactly the same copies at the same ticks and count exactly the same.
"""

from __future__ import annotations

import json
from pathlib import Path

from commserver.core import CommSystem
from commserver.core.outcomes import Outcome
from tests.core.golden import SEED, run_scenario

FIXTURE = Path(__file__).with_name("data") / "golden_v1.json"


# Sections of ``stats`` added after the v1 record was made (issue 18's geometry bound):
# new counters, not changed behaviour, so they are left out of the comparison.
NEWER_STATS = {"geometry"}


def as_json(data: object) -> object:
    """What the fixture holds: the data after a JSON round trip (tuples become lists),
    without the stats sections the v1 core did not have."""
    data = json.loads(json.dumps(data))
    assert isinstance(data, dict)
    stats = data["stats"]
    data["stats"] = {key: value for key, value in stats.items() if key not in NEWER_STATS}
    return data


def test_v1_golden_run_replays_exactly() -> None:
    expected = json.loads(FIXTURE.read_text())
    actual = as_json(run_scenario())
    assert isinstance(actual, dict)
    assert len(expected["deliveries"]) > 1000  # the scenario is not trivially empty
    # Counters that v1 had (later versions add keys, e.g. the geometry bounds' counts).
    assert expected["stats"] == {k: actual["stats"][k] for k in expected["stats"]}
    assert expected["deliveries"] == actual["deliveries"]


def test_the_scenario_exercises_every_v1_drop_reason() -> None:
    stats = json.loads(FIXTURE.read_text())["stats"]
    dropped, rejected = stats["copies"]["dropped"], stats["messages"]["rejected"]
    for reason in ("out_of_range", "lost", "receive_link_down", "no_capability", "removed"):
        assert dropped.get(reason, 0) > 0, reason
    for reason in ("system_link_down", "send_link_down", "no_capability"):
        assert rejected.get(reason, 0) > 0, reason


if __name__ == "__main__":  # regenerate only from a v1 core: the fixture is the v1 record
    FIXTURE.write_text(json.dumps(run_scenario(), separators=(",", ":")) + "\n")


def test_the_radio_path_with_no_model_on_replays_v1_exactly() -> None:
    """Link statistics, a sink and metadata put every copy on the per-stage path; with no
    model on, that path decides exactly as v1 did."""
    system = CommSystem(seed=SEED, queue_limit=50)
    records: list[Outcome] = []
    system.set_link_stats(True)
    system.attach_sink(records.append)
    system.enable_metadata()
    assert system.radio.active
    expected = json.loads(FIXTURE.read_text())
    actual = as_json(run_scenario(system))
    assert isinstance(actual, dict)
    assert expected["deliveries"] == actual["deliveries"]
    assert expected["stats"] == {k: actual["stats"][k] for k in expected["stats"]}
    assert len(records) > len(expected["deliveries"])
