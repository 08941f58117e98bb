"""docs/ip-mode.md runs as written: its IP-mode session as a root shell script, its UDP
bridge config through the bridge's own loader."""

from __future__ import annotations

import contextlib
import os
import re
import signal
import subprocess
import sys
import tomllib
from pathlib import Path

import pytest

from commserver.bench.targets import free_port
from commserver.bridge.udp import parse_config
from tests.bridge.conftest import net_down, netns_unavailable

PAGE = Path(__file__).resolve().parents[2] / "docs" / "ip-mode.md"


def doc_block(language: str, marker: str) -> str:
    found = re.search(
        rf"<!-- tested: {re.escape(marker)}[^\n]*-->\n```{language}\n(.*?)^```",
        PAGE.read_text(),
        re.MULTILINE | re.DOTALL,
    )
    assert found, f"no tested {language} block after '{marker}' in {PAGE}"
    return found.group(1)


def test_the_udp_bridge_config_loads() -> None:
    config = parse_config(tomllib.loads(doc_block("toml", "tests/bridge/test_docs.py loads")))
    assert config.apps == {"vehicle": ("127.0.0.1", 14550), "gcs": ("127.0.0.1", 14551)}
    assert config.base_port == 15000


def test_the_ip_mode_session_runs(tmp_path: Path) -> None:
    if reason := netns_unavailable():
        pytest.skip(reason)
    script = doc_block("sh", "tests/bridge/test_docs.py runs")
    bin_dir = tmp_path / "bin"  # `commserver` on PATH: this interpreter, this tree
    bin_dir.mkdir()
    (bin_dir / "commserver").write_text(f'#!/bin/sh\nexec {sys.executable} -m commserver "$@"\n')
    (bin_dir / "commserver").chmod(0o755)
    env = {
        **os.environ,
        "PATH": f"{bin_dir}{os.pathsep}{os.environ['PATH']}",
        "COMMSERVER_HTTP_PORT": "",
    }
    env.update(
        {f"COMMSERVER_{e}_PORT": str(free_port()) for e in ("ROBOT", "ENVIRONMENT", "CONTROL")}
    )
    process = subprocess.Popen(
        ["bash", "-e", "-c", script], cwd=tmp_path, env=env, stdout=subprocess.PIPE,
        stderr=subprocess.STDOUT, text=True, start_new_session=True,
    )  # fmt: skip
    try:
        out, _ = process.communicate(timeout=120)
    finally:
        # Whatever the script left running (its server, its net up) is in its session.
        with contextlib.suppress(ProcessLookupError):
            os.killpg(process.pid, signal.SIGTERM)
        process.wait()
        down = net_down("csn-", Path("/run/commserver-net"))
    assert process.returncode == 0, out
    assert "3 packets transmitted, 3 received, 0% packet loss" in out, out
    assert re.search(
        r"100 packets transmitted, \d+ received, ([5-9]\d)(\.\d+)?% packet loss", out
    ), out
    assert "inet 10.213.0.2/24 brd 10.213.0.255" in out, out
    assert "commserver net down: removed 0 namespace(s)" in out, out  # net up had cleaned up
    assert down.returncode == 0, down.stderr
