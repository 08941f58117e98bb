"""``commserver run`` and ``serve --scenario`` from the command line."""

from __future__ import annotations

import json
from collections.abc import Iterator
from pathlib import Path

import pytest
import structlog

from commserver.cli import main
from tests.flags import EPHEMERAL_NO_HTTP

EXAMPLE = Path(__file__).parents[2] / "examples" / "scenarios" / "relay-failure.toml"


def test_run_prints_the_summary_and_writes_json_and_a_trace(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    out, trace = tmp_path / "summary.json", tmp_path / "trace.jsonl"
    assert (
        main(
            [
                "run",
                str(EXAMPLE),
                "--ticks",
                "40",
                "--seed",
                "3",
                "-o",
                str(out),
                "--trace",
                str(trace),
            ]
        )
        == 0
    )
    printed = capsys.readouterr().out
    assert "relay-failure (seed 3, 40 ticks)" in printed
    assert "ticks/s" in printed
    assert "copies/s" in printed
    summary = json.loads(out.read_text())
    events = [json.loads(line) for line in trace.read_text().splitlines()]
    assert summary["delivered"] == sum(e["event"] == "deliver" for e in events)
    assert summary["messages"] == sum(e["event"] == "send" for e in events)
    drops = [e for e in events if e["event"] == "drop"]
    assert len(drops) == sum(summary["dropped"].values())
    assert all(e["distance"] > 0 for e in drops if e["reason"] == "out_of_range")
    assert 0 < summary["in_range_delivery_ratio"] <= 1


def test_run_writes_csv_and_the_same_seed_gives_the_same_numbers(tmp_path: Path) -> None:
    first, second = tmp_path / "a.csv", tmp_path / "b.csv"
    for path in (first, second):
        assert main(["run", str(EXAMPLE), "--ticks", "30", "-o", str(path)]) == 0
    drop = ("seconds", "ticks_per_s", "copies_per_s")

    def strip(path: Path) -> list[str]:
        header, row = path.read_text().splitlines()
        keep = [i for i, k in enumerate(header.split(",")) if k not in drop]
        return [row.split(",")[i] for i in keep]

    assert strip(first) == strip(second)


def test_a_sweep_from_the_command_line(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    out = tmp_path / "sweep.csv"
    code = main(
        [
            "run",
            str(EXAMPLE),
            "--ticks",
            "20",
            "--sweep",
            "delay=0,3",
            "--seeds",
            "2",
            "--jobs",
            "1",
            "--no-progress",
            "-o",
            str(out),
            "--plot",
            str(tmp_path / "p"),
        ]
    )
    assert code == 0
    assert len(out.read_text().splitlines()) == 1 + 2 * 2
    assert (tmp_path / "p-delay.png").exists()
    assert "delay" in capsys.readouterr().out


def test_a_bad_scenario_is_refused_with_its_line_by_run_and_by_serve(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    bad = tmp_path / "bad.toml"
    bad.write_text('[robots.a]\n\n[[at]]\ntick = 2\nop = "set_delay"\nargs = { delay = -3 }\n')
    assert main(["run", str(bad)]) == 2
    ports = EPHEMERAL_NO_HTTP
    assert main(["serve", "--scenario", str(bad), *ports]) == 2  # refused before listening
    err = capsys.readouterr().err.splitlines()
    assert err == [
        f"commserver run: {bad}:6: [[at]] entry 1, args.delay: delay: "
        "must be an integer 0 to 1000000000000, not -3",
        f"commserver: {bad}:6: [[at]] entry 1, args.delay: delay: "
        "must be an integer 0 to 1000000000000, not -3",
    ]


def test_run_refuses_an_output_it_cannot_write(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    assert main(["run", str(EXAMPLE), "--ticks", "2", "-o", str(tmp_path / "x.txt")]) == 2
    assert "must end in .csv or .json" in capsys.readouterr().err


@pytest.fixture
def logging_restored() -> Iterator[None]:
    """serve configures structlog to the stderr of the moment (pytest's capture here):
    put the configuration back, or later tests log into a closed file."""
    saved = structlog.get_config()
    yield
    structlog.configure(**saved)


@pytest.mark.usefixtures("logging_restored")
def test_serve_refuses_a_scenario_its_limits_cannot_hold(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    crowd = tmp_path / "crowd.toml"
    crowd.write_text("[fleet]\ncount = 5\n")
    ports = EPHEMERAL_NO_HTTP
    assert main(["serve", "--scenario", str(crowd), "--max-robots", "2", *ports]) == 2
    err = capsys.readouterr().err
    assert "scenario_refused" in err
    assert "fleet.prefix: robot 'r2': the server holds 2 robots already" in err
