"""Optional TLS on every endpoint (issue 22): a certificate made at test time (openssl),
a real server process, and the Python clients and ``ctl`` checking it against its CA."""

from __future__ import annotations

import asyncio
import http.client
import json
import os
import shutil
import ssl
import subprocess
import sys
from collections.abc import Iterator
from pathlib import Path

import pytest

from commserver.client import ControlClient, EnvironmentClient, RobotClient, ServerReplyError
from commserver.config import ConfigError, resolve
from tests.server.trust_harness import IO_TIMEOUT, Served, served

OPENSSL = shutil.which("openssl")
pytestmark = pytest.mark.skipif(OPENSSL is None, reason="apt-get install openssl")
TOKEN = "tls-token"


def make_certificate(directory: Path, name: str) -> tuple[Path, Path]:
    """A self-signed certificate for localhost and 127.0.0.1, and its key."""
    assert OPENSSL is not None
    cert, key = directory / f"{name}.pem", directory / f"{name}-key.pem"
    subprocess.run(
        [
            OPENSSL,
            "req",
            "-x509",
            "-newkey",
            "rsa:2048",
            "-nodes",
            "-days",
            "1",
            "-keyout",
            str(key),
            "-out",
            str(cert),
            "-subj",
            "/CN=localhost",
            "-addext",
            "subjectAltName=DNS:localhost,IP:127.0.0.1",
        ],
        check=True,
        capture_output=True,
        timeout=60,
    )
    return cert, key


@pytest.fixture(scope="module")
def certificate(tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, Path]:
    return make_certificate(tmp_path_factory.mktemp("cert"), "server")


@pytest.fixture(scope="module")
def server(
    certificate: tuple[Path, Path], tmp_path_factory: pytest.TempPathFactory
) -> Iterator[Served]:
    cert, key = certificate
    tmp = tmp_path_factory.mktemp("tls")
    args = ("--tls-cert", str(cert), "--tls-key", str(key), "--control-token", TOKEN)
    with served(tmp, *args) as process:
        yield process


async def test_every_client_talks_to_every_endpoint_over_tls(
    server: Served, certificate: tuple[Path, Path]
) -> None:
    ca = str(certificate[0])
    async with asyncio.timeout(IO_TIMEOUT):
        async with ControlClient(
            port=server.ports["control"], token=TOKEN, tls=True, ca_file=ca
        ) as panel:
            assert (await panel.get_system())["link_enabled"] is True
        async with RobotClient("secure", port=server.ports["robot"], ca_file=ca) as robot:
            assert robot.welcome is not None
        async with EnvironmentClient(port=server.ports["environment"], ca_file=ca) as env:
            assert env.welcome is not None


def test_https_serves_the_api(server: Served, certificate: tuple[Path, Path]) -> None:
    context = ssl.create_default_context(cafile=str(certificate[0]))
    conn = http.client.HTTPSConnection(
        "127.0.0.1", server.ports["http"], context=context, timeout=IO_TIMEOUT
    )
    try:
        conn.request("GET", "/api/system", headers={"Authorization": f"Bearer {TOKEN}"})
        response = conn.getresponse()
        assert (response.status, "result" in json.loads(response.read())) == (200, True)
    finally:
        conn.close()
    assert all(e["url"].startswith("https://") for e in server.events("panel"))


async def test_a_plain_client_gets_no_welcome(server: Served) -> None:
    with pytest.raises((ServerReplyError, ConnectionError, TimeoutError)):
        async with asyncio.timeout(IO_TIMEOUT):
            await ControlClient(port=server.ports["control"], token=TOKEN).connect()


async def test_a_certificate_from_another_ca_is_refused(server: Served, tmp_path: Path) -> None:
    other, _key = make_certificate(tmp_path, "other")
    with pytest.raises(ssl.SSLCertVerificationError):
        async with asyncio.timeout(IO_TIMEOUT):
            await ControlClient(
                port=server.ports["control"], token=TOKEN, ca_file=str(other)
            ).connect()


def test_ctl_takes_tls_and_a_ca(server: Served, certificate: tuple[Path, Path]) -> None:
    base = [sys.executable, "-m", "commserver", "ctl", "get_system", "--json"]
    base += ["--port", str(server.ports["control"]), "--token", TOKEN]
    good = subprocess.run(
        [*base, "--ca", str(certificate[0])], capture_output=True, text=True, timeout=60
    )
    plain = subprocess.run(base, capture_output=True, text=True, timeout=60)
    assert (good.returncode, json.loads(good.stdout)["link_enabled"]) == (0, True), good.stderr
    assert plain.returncode == 1
    assert "Traceback" not in plain.stderr


def test_a_certificate_needs_its_key() -> None:
    with pytest.raises(ConfigError, match="tls_cert and tls_key"):
        resolve({"tls_cert": "cert.pem"}, environ={})
    config = resolve({}, environ={"COMMSERVER_TLS_CERT": "c.pem", "COMMSERVER_TLS_KEY": "k.pem"})
    assert (config.tls_cert, config.tls_key) == ("c.pem", "k.pem")


def test_an_unreadable_certificate_fails_serve_in_one_line(tmp_path: Path) -> None:
    missing = str(tmp_path / "missing.pem")
    cmd = [sys.executable, "-m", "commserver", "serve", "--tls-cert", missing]
    cmd += ["--tls-key", missing, "--http-port", "", "--robot-port", "0"]
    cmd += ["--environment-port", "0", "--control-port", "0"]
    result = subprocess.run(cmd, capture_output=True, text=True, timeout=60, env=dict(os.environ))
    assert result.returncode == 2
    assert "Traceback" not in result.stderr + result.stdout


def test_watch_takes_tls_and_a_ca(server: Served, certificate: tuple[Path, Path]) -> None:
    # watch finds the control endpoint as ctl does, TLS included (--ticks 0: subscribe
    # over TLS, then stop).
    base = [sys.executable, "-m", "commserver", "watch", "--ticks", "0"]
    base += ["--port", str(server.ports["control"]), "--token", TOKEN]
    good = subprocess.run(
        [*base, "--ca", str(certificate[0])], capture_output=True, text=True, timeout=60
    )
    plain = subprocess.run(base, capture_output=True, text=True, timeout=60)
    assert good.returncode == 0, good.stderr
    assert plain.returncode == 1
    assert "Traceback" not in plain.stderr
