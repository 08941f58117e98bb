"""``commserver trace show --panel FILE``: the panel's playback face over a trace, from the
trace command itself (the same server as ``python -m commserver.server.playback``)."""

from __future__ import annotations

import asyncio
import json
import re
import subprocess
import sys
import urllib.request
from pathlib import Path

from tests.trace.runs import traced_run

START_WAIT = 60.0  # seconds for a fresh interpreter to import the package on a busy box


def test_trace_show_panel_serves_the_traces_playback(tmp_path: Path) -> None:
    path = tmp_path / "run.trace"
    asyncio.run(traced_run(path, medium=False, ticks=5))
    command = [sys.executable, "-m", "commserver", "trace", "show", "--panel", str(path)]
    process = subprocess.Popen([*command, "--port", "0"], stdout=subprocess.PIPE, text=True)
    try:
        assert process.stdout is not None
        line = process.stdout.readline()  # printed once listening
        found = re.search(r"http://127\.0\.0\.1:(\d+)/", line)
        assert found, line
        url = f"http://127.0.0.1:{found.group(1)}/api/playback"
        with urllib.request.urlopen(url, timeout=START_WAIT) as answer:
            body = json.loads(answer.read())
    finally:
        process.terminate()
        process.communicate(timeout=START_WAIT)  # reaps it and closes its stdout
    assert body["file"] == "run.trace"
    assert len(body["frames"]) >= 5, body  # a frame per tick of the 5-tick run
