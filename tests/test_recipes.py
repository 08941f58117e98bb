"""The recipes (docs/recipes/*.md) run as written: their scenario files, commands and
python blocks, each against what the page says it needs (a served scenario, a trace)."""

from __future__ import annotations

import asyncio
import json
import os
import re
import shlex
import shutil
import signal
import socket
import subprocess
import sys
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path

import pytest

from commserver.cli import main
from commserver.client import ControlClient
from commserver.config import load_radio_profile

ROOT = Path(__file__).resolve().parent.parent
RECIPES = ROOT / "docs" / "recipes"
WAIT = 60.0  # seconds for a subprocess to start, or a block to finish, on a loaded machine


def blocks(page: str, language: str) -> list[str]:
    """The ``language`` code blocks of a recipe page, in order."""
    text = (RECIPES / page).read_text()
    return re.findall(rf"^```{language}\n(.*?)^```", text, re.MULTILINE | re.DOTALL)


def commands(page: str) -> list[list[str]]:
    """Every ``commserver ...`` line of the page's sh blocks, comments cut."""
    lines = [line for block in blocks(page, "sh") for line in block.splitlines()]
    words = [shlex.split(line, comments=True) for line in lines]
    return [w for w in words if w[:1] == ["commserver"]]


def free_port() -> int:
    with socket.socket() as sock:
        sock.bind(("127.0.0.1", 0))
        return int(sock.getsockname()[1])


@contextmanager
def served(args: list[str], cwd: Path) -> Iterator[dict[str, str]]:
    """``commserver serve ARGS`` on free ports (HTTP off); yields the clients' variables.
    Its log is captured, shown only when it fails to start."""
    ports = {e: free_port() for e in ("robot", "environment", "control")}
    flags = [a for e, p in ports.items() for a in (f"--{e}-port", str(p))]
    process = subprocess.Popen(
        [
            sys.executable,
            "-m",
            "commserver",
            *args,
            *flags,
            "--http-port",
            "",
            "--log-format",
            "json",
        ],
        cwd=cwd,
        stderr=subprocess.PIPE,
        stdout=subprocess.DEVNULL,
        text=True,
    )
    try:
        assert process.stderr is not None
        seen: list[str] = []
        while sum('"listening"' in line for line in seen) < 3:
            line = process.stderr.readline()
            assert line, "serve exited before listening:\n" + "".join(seen)
            seen.append(line)
        yield {f"COMMSERVER_{e.upper()}_PORT": str(p) for e, p in ports.items()}
        process.send_signal(signal.SIGTERM)
        assert process.wait(WAIT) == 0
    finally:
        if process.poll() is None:
            process.kill()
            process.wait(WAIT)
        if process.stderr is not None:
            process.stderr.close()


def run_block(code: str, env: dict[str, str], cwd: Path) -> str:
    result = subprocess.run(
        [sys.executable, "-c", code],
        env={**os.environ, **env},
        cwd=cwd,
        capture_output=True,
        text=True,
        timeout=WAIT,
        check=False,
    )
    assert result.returncode == 0, result.stderr
    return result.stdout


# --- the radios -------------------------------------------------------------------
RADIOS = {  # page -> a drop reason its radio must produce in the run it shows
    "subt-radio.md": "radio_loss",
    "netem-radio.md": "burst_loss",
    "wifi-radio.md": "radio_loss",
}


@pytest.mark.parametrize("page", sorted(RADIOS))
def test_a_radio_recipe_runs_headless_and_is_a_valid_profile(
    page: str, tmp_path: Path, monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]
) -> None:
    (scenario,) = blocks(page, "toml")
    run, serve = commands(page)
    assert run[:2] == ["commserver", "run"]
    assert serve[:3] == ["commserver", "serve", "--radio"]
    assert run[2] == serve[3]  # one file, both ways
    monkeypatch.chdir(tmp_path)
    Path(run[2]).write_text(scenario)
    assert load_radio_profile(serve[3])  # what serve --radio checks before it listens
    capsys.readouterr()
    assert main([*run[1:], "--json"]) == 0
    summary = json.loads(capsys.readouterr().out)
    assert summary["dropped"][RADIOS[page]] > 0
    assert 0 < summary["delivered"] < summary["copies"]


def test_the_netem_recipe_delays_by_two_ticks_plus_or_minus_one(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]
) -> None:
    (scenario,) = blocks("netem-radio.md", "toml")
    monkeypatch.chdir(tmp_path)
    Path("netem.toml").write_text(scenario)
    capsys.readouterr()
    assert main(["run", "netem.toml", "--json"]) == 0
    summary = json.loads(capsys.readouterr().out)
    assert summary["latency_max"] == 3  # base 2 + jitter up to 1; reordered copies skip it
    assert summary["latency_p50"] == 2


# --- the live swarm ---------------------------------------------------------------
def test_the_live_swarm_command_serves_a_moving_talking_swarm() -> None:
    (command,) = commands("live-swarm.md")
    assert command[:2] == ["commserver", "serve"]
    (code,) = blocks("live-swarm.md", "python")
    with served(command[1:], ROOT) as env:
        out = run_block(code, env, ROOT)
    assert re.search(r"tick \d+: [1-9]\d* delivered", out), out
    assert "robots: 31" in out


# --- IR-SIM -----------------------------------------------------------------------
def test_the_irsim_loop_runs_and_the_robots_hear_each_other(tmp_path: Path) -> None:
    pytest.importorskip("irsim", reason="the examples extra: pip install -e '.[examples]'")
    (code,) = blocks("irsim.md", "python")
    out = run_block(code, {}, tmp_path)
    heard = re.search(r"(\d+) positions heard in 40 steps", out)
    assert heard is not None, out
    assert 0 < int(heard.group(1)) < 2 * 40  # only while within range, never from afar
    scripts = [line.split()[1] for line in blocks("irsim.md", "sh")[0].splitlines()]
    assert all((ROOT / script).is_file() for script in scripts)  # run by tests/examples


# --- the sweep --------------------------------------------------------------------
def test_the_sweep_writes_its_table_and_plots_and_the_block_reads_them(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    pytest.importorskip("matplotlib", reason="the experiments extra draws the plots")
    (command,) = commands("sweep.md")
    scenario = tmp_path / "examples" / "scenarios"
    scenario.mkdir(parents=True)
    shutil.copy(ROOT / "examples" / "scenarios" / "swarm.toml", scenario)
    monkeypatch.chdir(tmp_path)
    assert main([*command[1:], "--jobs", "2"]) == 0
    assert (tmp_path / "swarm-range.png").read_bytes()[:4] == b"\x89PNG"
    assert (tmp_path / "swarm-prob.png").read_bytes()[:4] == b"\x89PNG"
    (code,) = blocks("sweep.md", "python")
    rows = run_block(code, {}, tmp_path).splitlines()
    assert len(rows) == 6  # 3 ranges x 2 probabilities
    assert all("prob 100%  in range delivered 1.000" in row for row in rows if "prob 100%" in row)


# --- replay and what if -----------------------------------------------------------
async def _wait_for_tick(env: dict[str, str], tick: int) -> None:
    async with ControlClient(port=int(env["COMMSERVER_CONTROL_PORT"])) as panel:
        await panel.subscribe(positions=False)
        while True:
            event = await asyncio.wait_for(panel.next_event(), WAIT)
            if event["kind"] == "tick" and event["tick"] >= tick:
                return


def test_the_what_if_recipe_records_replays_and_changes_a_run(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    record, *trace_lines = commands("what-if.md")
    scenario = tmp_path / "examples" / "scenarios"
    scenario.mkdir(parents=True)
    shutil.copy(ROOT / "examples" / "scenarios" / "live-swarm.toml", scenario)
    with served(record[1:], tmp_path) as env:
        asyncio.run(_wait_for_tick(env, 40))  # the what-if's @20 falls inside the run
    monkeypatch.chdir(tmp_path)
    assert len(trace_lines) == 5
    for words in trace_lines:
        assert main(words[1:]) == 0, words
    assert (tmp_path / "what-if.trace").exists()
    assert (tmp_path / "report" / "index.html").exists()
