"""``commserver run`` prints the numbers its JSON holds (issue 23 item 12: 159,690
copies/s was printed as ``15969 copies/s``: trailing zeros of a whole number cut)."""

from __future__ import annotations

import json
import re
from pathlib import Path

import pytest

from commserver.cli import main
from commserver.experiments.metrics import PERCENTILES
from commserver.experiments.report import table

EXAMPLE = Path(__file__).parents[2] / "examples" / "scenarios" / "relay-failure.toml"


def summary(**speed: float) -> dict[str, object]:
    """A summary with every field the table reads."""
    base: dict[str, object] = {
        "seed": 1,
        "ticks": 10,
        "messages": 5,
        "rejected": {},
        "copies": 10,
        "delivered": 10,
        "pending": 0,
        "delivery_ratio": 1.0,
        "in_range_delivery_ratio": 1.0,
        "dropped": {},
        "timeline_errors": 0,
        "latency_max": 0,
        "latency_mean": 0.0,
        "ticks_per_s": 100.0,
        "copies_per_s": 1.0,
        "seconds": 0.5,
    }
    base.update({f"latency_p{q}": 0 for q in PERCENTILES})
    base.update(speed)
    return base


@pytest.mark.parametrize(
    ("copies", "shown"),
    [(159690.0, "159690"), (159700.4, "159700"), (100.0, "100"), (0.0, "0"), (12.5, "12")],
)
def test_whole_numbers_keep_their_zeros(copies: float, shown: str) -> None:
    assert f" {shown} copies/s " in table(summary(copies_per_s=copies))


def test_decimals_still_lose_their_trailing_zeros() -> None:
    printed = table(summary(ticks_per_s=250.0, seconds=1.5))
    assert "250 ticks/s" in printed
    assert "(1.5 s)" in printed


def test_the_printed_speed_is_the_json_speed(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    out = tmp_path / "summary.json"
    assert main(["run", str(EXAMPLE), "--ticks", "20", "-o", str(out)]) == 0
    printed = capsys.readouterr().out
    found = re.search(r" (\d+) copies/s ", printed)
    assert found is not None, printed
    assert int(found.group(1)) == round(json.loads(out.read_text())["copies_per_s"])
