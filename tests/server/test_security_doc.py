"""docs/security.md's code blocks, as written, against a real server process."""

from __future__ import annotations

import os
import re
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

from tests.server.test_tls import OPENSSL, make_certificate
from tests.server.trust_harness import served

DOC = Path(__file__).resolve().parents[2] / "docs" / "security.md"


def blocks(kind: str) -> list[str]:
    return re.findall(rf"^```{kind}\n(.*?)^```", DOC.read_text(), re.MULTILINE | re.DOTALL)


@pytest.mark.skipif(shutil.which("curl") is None, reason="apt-get install curl")
def test_the_curl_transcript_is_what_the_server_answers(tmp_path: Path) -> None:
    [console] = blocks("console")
    command, _, shown = console.partition("\n{")
    command = command.removeprefix("$ ").replace("\\\n", " ")
    with served(tmp_path) as server:
        command = command.replace("localhost:7180", f"localhost:{server.ports['http']}")
        result = subprocess.run(
            ["bash", "-c", command], capture_output=True, text=True, timeout=60, check=True
        )
        system = subprocess.run(  # the links are still up
            ["curl", "-s", f"localhost:{server.ports['http']}/api/system"],
            capture_output=True,
            text=True,
            timeout=60,
            check=True,
        )
    assert result.stdout.strip() == "{" + shown.strip()
    assert '"link_enabled": true' in system.stdout


@pytest.mark.skipif(OPENSSL is None, reason="apt-get install openssl")
def test_the_tls_client_example_runs(tmp_path: Path) -> None:
    [code] = blocks("python")
    cert, key = make_certificate(tmp_path, "lab")
    (tmp_path / "lab-ca.pem").write_bytes(cert.read_bytes())
    args = ("--tls-cert", str(cert), "--tls-key", str(key), "--control-token", "t")
    with served(tmp_path, *args, http=False) as server:
        env = dict(
            os.environ,
            COMMSERVER_CONTROL_HOST="localhost",
            COMMSERVER_CONTROL_PORT=str(server.ports["control"]),
            COMMSERVER_CONTROL_TOKEN="t",
        )
        result = subprocess.run(
            [sys.executable, "-c", code],
            capture_output=True,
            text=True,
            timeout=60,
            cwd=tmp_path,
            env=env,
        )
    assert (result.returncode, result.stdout.strip()) == (0, "True"), result.stderr
