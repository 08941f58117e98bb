"""Small ones of issue 23 item 16: serve's help and ctl's list_worlds table."""

from __future__ import annotations

from commserver.render import render
from tests.cli.test_connection_env import command
from tests.server.harness import Sim


async def test_serve_help_has_no_fleet_flag_and_says_default_once() -> None:
    code, out, _err = await command("serve", "--help")
    assert code == 0
    assert "--procs" not in out  # fleet's: serve runs one process
    flat = " ".join(out.split())
    assert "off by default" not in flat  # it said "(off by default) (default off; ...)"
    assert "Prometheus /metrics port (default off; env COMMSERVER_METRICS_PORT)" in flat


async def test_fleet_help_says_what_an_unset_procs_means() -> None:
    code, out, _err = await command("fleet", "--help")
    assert code == 0
    flat = " ".join(out.split())
    assert "(default one per CPU this process may use, by affinity and cgroup quota;" in flat
    assert "(default off; env COMMSERVER_PROCS)" not in flat


def test_serve_still_takes_procs_to_warn() -> None:
    from commserver.cli import _parser

    args = _parser().parse_args(["serve", "--procs", "4"])
    assert args.procs == "4"


async def test_ctl_list_worlds_prints_a_row_per_world(sim: Sim) -> None:
    panel = await sim.control()
    await panel.create_world("alpha", seed=7)
    port = str(sim.server.ports["control"])
    code, out, _err = await command("ctl", "list_worlds", "--port", port)
    assert code == 0
    lines = out.splitlines()
    assert lines[0].split() == ["name", "seed", "tick", "robots", "connections", "environment"]
    assert [line.split()[:2] for line in lines[1:]] == [["default", "0"], ["alpha", "7"]]


def test_a_map_holding_rows_and_values_shows_both() -> None:
    shown = render({"tick": 3, "links": [{"a": 1, "b": 2}, {"a": 10}]})
    assert shown.splitlines() == ["tick  3", "links:", "a   b", "1   2", "10  -"]


def test_watch_says_how_many_events_it_missed() -> None:
    # ControlClient.events is bounded (issue 23 item 16): a view that fell behind says so.
    from rich.console import Console

    from commserver.watch import WatchState
    from commserver.watch import render as render_watch

    state = WatchState(events_dropped=7)
    console = Console(width=120, color_system=None)
    with console.capture() as captured:
        console.print(render_watch(state))
    assert "7 events missed (the view fell behind)" in captured.get()
    with console.capture() as quiet:
        console.print(render_watch(WatchState()))
    assert "missed" not in quiet.get()
