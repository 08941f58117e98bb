"""``commserver trace``: report figures are real PNGs, exported totals equal ``stats``,
show filters, replay's exit codes, and a clear line for what is not a trace."""

from __future__ import annotations

import json
from pathlib import Path

import matplotlib.image
import pytest

from commserver.cli import main
from commserver.protocol import trace as fmt
from commserver.trace.analysis import tables, totals
from commserver.trace.export import read_csv
from tests.trace.runs import load, traced_run

PNG_MAGIC = b"\x89PNG\r\n\x1a\n"


async def test_report_writes_each_figure_as_a_valid_png_and_one_page(tmp_path: Path) -> None:
    trace = tmp_path / "run.trace"
    await traced_run(trace)
    out = tmp_path / "report"
    assert main(["trace", "report", str(trace), "--out", str(out)]) == 0
    names = ["delivery-vs-distance", "latency", "drops-by-reason", "link-matrix", "per-tick"]
    for name in names:
        data = (out / f"{name}.png").read_bytes()
        assert data.startswith(PNG_MAGIC), name
        height, width, _ = matplotlib.image.imread(out / f"{name}.png").shape
        assert (height, width) == (420, 750), name
    page = (out / "index.html").read_text()
    assert page.count("src='data:image/png;base64,iVBORw0KGgo") == len(names)  # embedded
    assert "src='" + "http" not in page


async def test_exported_tables_total_what_stats_says(tmp_path: Path) -> None:
    trace = tmp_path / "run.trace"
    # Without the medium: a message still in a transmit queue has no record yet, so
    # the tables cannot tell "transmitting" (a stats count of issue 11) from fanned out.
    live = await traced_run(trace, medium=False)
    out = tmp_path / "csv"
    assert main(["trace", "export", str(trace), "--csv", str(out)]) == 0
    copies, messages = read_csv(out / "copies.csv"), read_csv(out / "messages.csv")
    ticks = read_csv(out / "ticks.csv")
    records = load(trace)
    end = records[-1]["stats"]
    counted = totals(tables(records))
    assert counted == {"messages": end["messages"], "copies": end["copies"]}
    assert counted["messages"] == live["messages"]  # nothing was sent after the last stats
    assert len(messages) == end["messages"]["accepted"]
    skipped = sum(int(m["skipped"]) for m in messages)
    assert len(copies) + skipped == end["copies"]["created"]
    assert sum(c["outcome"] == "delivered" for c in copies) == end["copies"]["delivered"]
    assert sum(int(t["delivered"]) for t in ticks) == end["copies"]["delivered"]
    assert sum(int(t["messages"]) for t in ticks) == end["messages"]["accepted"]
    assert {c["outcome"] for c in copies} == {"delivered", "dropped", "pending"}


async def test_show_filters_by_link_tick_and_reason(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    trace = tmp_path / "run.trace"
    await traced_run(trace)
    capsys.readouterr()
    argv = ["trace", "show", str(trace), "--link", "a,b", "--from", "3", "--to", "6"]
    assert main([*argv, "--type", "dropped", "--type", "delivered"]) == 0
    shown = [json.loads(line) for line in capsys.readouterr().out.splitlines()]
    assert shown
    assert all((r["sender"], r["receiver"]) == ("a", "b") and 3 <= r["tick"] <= 6 for r in shown)
    assert {r["type"] for r in shown} <= {"dropped", "delivered"}
    assert main(["trace", "show", str(trace), "--reason", "blocked"]) == 0
    blocked = [json.loads(line) for line in capsys.readouterr().out.splitlines()]
    assert blocked
    assert all(r["reason"] == "blocked" for r in blocked)
    assert main(["trace", "show", str(trace), "--robot", "d", "--type", "register"]) == 0
    assert len(capsys.readouterr().out.splitlines()) == 2  # registered, then resumed


async def test_replay_says_identical_and_what_a_change_did(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    trace = tmp_path / "run.trace"
    await traced_run(trace, radio=False, ticks=5)
    capsys.readouterr()
    assert main(["trace", "replay", str(trace)]) == 0
    assert "identical" in capsys.readouterr().out
    what_if = tmp_path / "what-if.trace"
    change = "@2 shutdown_receive_link name=b"
    argv = ["trace", "replay", str(trace), "--set", change, "--write", str(what_if), "--json"]
    assert main(argv) == 0
    diff = json.loads(capsys.readouterr().out)
    assert diff["gained"] == {}
    assert diff["lost"]["receive_link_down"] > 0
    assert set(diff["lost_links"]) <= {f"{s}->b" for s in "acde"}
    assert main(["trace", "replay", str(what_if)]) == 0


@pytest.mark.parametrize(
    ("content", "words"),
    [
        (b"", "is empty"),
        (b"\x00\x00\x00\x01\xc0", "string 'type'"),
        (fmt.encode_records([{"type": "tick", "tick": 1}]), "no header record first"),
    ],
)
def test_what_is_not_a_trace_gets_one_line(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], content: bytes, words: str
) -> None:
    path = tmp_path / "bad.trace"
    path.write_bytes(content)
    assert main(["trace", "replay", str(path)]) == 2
    err = capsys.readouterr().err
    assert words in err
    assert "Traceback" not in err
    assert len(err.splitlines()) == 1


def test_a_missing_file_and_a_bad_change_are_named(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    assert main(["trace", "show", str(tmp_path / "none.trace")]) == 2
    assert "none.trace: No such file" in capsys.readouterr().err
    path = tmp_path / "t.trace"
    header = {"type": "header", "format": fmt.FORMAT, "version": 1, "seed": 0}
    path.write_bytes(fmt.encode_records([header]))
    assert main(["trace", "replay", str(path), "--set", "@x set_delay delay=1"]) == 2
    assert "'@' must be followed by a tick" in capsys.readouterr().err
    assert main(["trace", "replay", str(path), "--set", "set_delay delay=-5"]) == 2
    assert "set_delay" in capsys.readouterr().err
