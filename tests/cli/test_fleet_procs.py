"""How ``commserver fleet`` picks its worker count: --procs / COMMSERVER_PROCS, else the
CPUs the process may use; one process runs the single server itself.

In-process with the runners replaced by recorders: what is checked is the choice, not
the fleet (tests/server/test_fleet.py runs real fleets, scripts/docker-test the image).
"""

from __future__ import annotations

import argparse

import pytest

from commserver import cli, cpus, logs
from commserver.config import ServerConfig


@pytest.fixture(autouse=True)
def logging_left_alone(monkeypatch: pytest.MonkeyPatch) -> None:
    # The commands configure structlog for the whole process (level, and this test's
    # captured stderr, closed after it): other tests' log captures must not inherit that.
    monkeypatch.setattr(logs, "configure_logging", lambda *_args: None)


@pytest.fixture
def ran(monkeypatch: pytest.MonkeyPatch) -> list[object]:
    """What ran: "serve", or the worker count a fleet was started with."""
    calls: list[object] = []

    def serve(_args: argparse.Namespace) -> int:
        calls.append("serve")
        return 0

    async def fleet(_config: ServerConfig, procs: int) -> None:
        calls.append(procs)

    monkeypatch.setattr(cli, "_run_serve", serve)
    monkeypatch.setattr(cli, "fleet", fleet)
    monkeypatch.delenv("COMMSERVER_PROCS", raising=False)
    monkeypatch.setattr(cpus, "available_cpus", lambda: 3)  # a 3-CPU container
    return calls


def test_the_default_is_one_worker_per_available_cpu(ran: list[object]) -> None:
    assert (cli.main(["fleet"]), ran) == (0, [3])


def test_procs_flag_sets_the_worker_count(ran: list[object]) -> None:
    assert (cli.main(["fleet", "--procs", "5"]), ran) == (0, [5])


def test_the_variable_sets_it_too(ran: list[object], monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setenv("COMMSERVER_PROCS", "2")
    assert (cli.main(["fleet"]), ran) == (0, [2])


def test_one_process_is_the_single_server(ran: list[object]) -> None:
    assert (cli.main(["fleet", "--procs", "1"]), ran) == (0, ["serve"])


def test_one_available_cpu_is_the_single_server(
    ran: list[object], monkeypatch: pytest.MonkeyPatch
) -> None:
    monkeypatch.setattr(cpus, "available_cpus", lambda: 1)
    assert (cli.main(["fleet"]), ran) == (0, ["serve"])


def test_zero_procs_is_refused_by_name(
    ran: list[object], capsys: pytest.CaptureFixture[str]
) -> None:
    assert (cli.main(["fleet", "--procs", "0"]), ran) == (cli.EXIT_USAGE, [])
    assert capsys.readouterr().err == "commserver: procs: must be at least 1, not 0\n"


def test_trace_and_scenario_need_one_process(
    ran: list[object], capsys: pytest.CaptureFixture[str]
) -> None:
    assert (cli.main(["fleet", "--procs", "2", "--trace", "t.trace"]), ran) == (2, [])
    assert "trace and scenario need one process" in capsys.readouterr().err


def test_serve_says_procs_is_for_the_fleet(
    monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]
) -> None:
    async def serve(_config: ServerConfig, _scenario: object = None) -> None:
        return None

    monkeypatch.setattr(cli, "serve", serve)
    assert cli.main(["serve", "--procs", "4", "--log-level", "error"]) == 0
    assert "procs=4 is for commserver fleet; serve runs one process" in capsys.readouterr().err
