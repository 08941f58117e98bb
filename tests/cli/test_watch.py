"""``commserver watch``: headless against a live server, in process and as a command."""

from __future__ import annotations

import asyncio
import io
import signal
import subprocess
import sys

import pytest
from rich.console import Console

from commserver.watch import watch
from tests.server.harness import WAIT, Sim, running

PYTHON = [sys.executable, "-m", "commserver"]


async def busy_ticks(sim: Sim, until: asyncio.Future[object] | asyncio.Task[object]) -> int:
    """Sends and ticks until ``until`` is done; how many ticks it took."""
    a = sim.robots["a"]
    ticks = 0
    while not until.done() and ticks < 500:  # bound: the watcher needs a handful
        await a.send("b", ticks)
        await a.broadcast("all")
        await sim.step()
        ticks += 1
    return ticks


async def until_subscribed(sim: Sim) -> None:
    """Until the watcher's subscribe has been handled (each round trip is acknowledged)."""
    panel = await sim.control()

    async def subscribed() -> None:
        while not sim.server.events.subscribers:
            await panel.get_system()

    await asyncio.wait_for(subscribed(), WAIT * 4)  # a watch command starts a cold interpreter


async def test_watch_renders_ticks_robots_and_lossy_links(sim: Sim) -> None:
    await sim.robot("a")
    await sim.robot("b")
    panel = await sim.control()
    await panel.set_robot_delivery_prob("a", "b", 0)
    out = io.StringIO()
    console = Console(file=out, force_terminal=True, width=100, color_system=None)
    task = asyncio.create_task(watch(panel, console, ticks=3))
    await until_subscribed(sim)
    ticks = await busy_ticks(sim, task)
    state = await asyncio.wait_for(task, WAIT)
    text = out.getvalue()
    # Per tick a's p2p copy and b's broadcast copy are lost: 2 drops, 1 on the p2p link.
    assert (state.ticks_seen, state.robots["a"].drops, ticks >= 3) == (3, 6, True)
    assert state.link_drops.most_common(1) == [(("a", "b"), 3)]
    shown = ("tick 3", "robots", "links with the most drops", "lost=6")
    assert [s for s in shown if s not in text] == []


async def test_the_watch_command_runs_headless_and_exits_0() -> None:
    async with running() as sim:
        await sim.robot("a")
        await sim.robot("b")
        port = str(sim.server.ports["control"])
        process = await asyncio.create_subprocess_exec(
            *PYTHON,
            "watch",
            "--port",
            port,
            "--ticks",
            "2",
            stdout=subprocess.PIPE,
            stderr=subprocess.PIPE,
        )
        # Tick only once it listens: a cold interpreter on a loaded machine starts slowly.
        await until_subscribed(sim)
        waiting = asyncio.ensure_future(process.wait())
        await busy_ticks(sim, waiting)
        out, err = await asyncio.wait_for(process.communicate(), WAIT * 4)
    assert (process.returncode, err.decode()) == (0, "")
    assert b"tick" in out
    assert b"a" in out


@pytest.mark.parametrize("signum", [signal.SIGINT, signal.SIGTERM], ids=["SIGINT", "SIGTERM"])
async def test_ctrl_c_or_sigterm_ends_watch_with_status_0(signum: signal.Signals) -> None:
    async with running() as sim:
        port = str(sim.server.ports["control"])
        process = await asyncio.create_subprocess_exec(
            *PYTHON,
            "watch",
            "--port",
            port,
            stdout=subprocess.PIPE,
            stderr=subprocess.PIPE,
        )

        await until_subscribed(sim)
        process.send_signal(signum)
        # A cold interpreter's exit (its display, its loop, its imports) on a loaded
        # machine: the same allowance as its start.
        _out, err = await asyncio.wait_for(process.communicate(), WAIT * 4)
    assert (process.returncode, err.decode()) == (0, "")


async def test_watch_refuses_a_world_the_server_does_not_host() -> None:
    async with running() as sim:
        port = str(sim.server.ports["control"])
        process = await asyncio.create_subprocess_exec(
            *PYTHON, "watch", "--port", port, "--world", "nowhere", stderr=subprocess.PIPE
        )
        _out, err = await asyncio.wait_for(process.communicate(), WAIT * 4)
    assert process.returncode == 1
    assert "unknown_world: no world named 'nowhere'" in err.decode()
