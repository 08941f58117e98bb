"""serve --trace: the settings, a path it cannot write, and a trace written off the
loop holding every record the core made (the server's stats agree)."""

from __future__ import annotations

from pathlib import Path

import pytest

from commserver.cli import _parser
from commserver.client import ControlClient, EnvironmentClient, RobotClient
from commserver.config import ConfigError, resolve
from commserver.exceptions import ServerReplyError
from commserver.server import CommServer
from commserver.trace.replay import check
from tests.server.harness import Sim, make_config, running
from tests.trace.runs import load, traced_run


def test_trace_and_trace_content_are_settings_like_any_other() -> None:
    args = _parser().parse_args(["serve", "--trace", "run.trace", "--trace-content"])
    assert (args.trace, args.trace_content) == ("run.trace", True)
    assert _parser().parse_args(["serve"]).trace_content is None  # unset: the default wins
    assert resolve({}, environ={}).trace_content is False
    assert resolve({}, environ={"COMMSERVER_TRACE_CONTENT": "yes"}).trace_content is True
    with pytest.raises(ConfigError, match="COMMSERVER_TRACE_CONTENT: expected true or false"):
        resolve({}, environ={"COMMSERVER_TRACE_CONTENT": "maybe"})


async def test_a_trace_path_it_cannot_write_fails_before_listening(tmp_path: Path) -> None:
    server = CommServer(make_config(trace=str(tmp_path / "missing" / "run.trace")))
    with pytest.raises(OSError, match=r"missing/run\.trace"):
        await server.start()
    assert server.ports == {}
    await server.close()


async def test_many_batches_arrive_whole_and_in_order(tmp_path: Path) -> None:
    path = tmp_path / "run.trace"
    stats = await traced_run(path, radio=False, ticks=30)
    records = load(path)
    assert records[0]["type"] == "header"
    assert records[-1]["type"] == "end"
    delivered = sum(r["type"] == "delivered" for r in records)
    assert delivered == records[-1]["stats"]["copies"]["delivered"]
    assert stats["copies"]["created"] == records[-1]["stats"]["copies"]["created"]
    assert check(records).identical


async def test_a_file_that_fails_mid_run_counts_what_it_lost(tmp_path: Path) -> None:
    # /dev/full accepts the open and refuses every write (ENOSPC): the run goes on and
    # every record not written is counted.
    server = CommServer(make_config(trace="/dev/full"))
    await server.start()
    writer = server.trace
    assert writer is not None
    server.core.register("a", 7)
    writer.flush()
    await server.close()
    assert writer.error is not None
    assert "No space left" in writer.error
    assert (writer.records, writer.lost) == (0, 3)  # header, register, end


async def lossy_world_run(sim: Sim, world: str, ticks: int) -> None:
    """A lossy broadcast in ``world``: seeded draws the replay must make again."""
    port = sim.server.ports
    async with (
        ControlClient(port=port["control"], world=world) as panel,
        RobotClient("s", port=port["robot"], world=world) as sender,
        RobotClient("r", port=port["robot"], world=world),
        RobotClient("q", port=port["robot"], world=world),
        EnvironmentClient(port=port["environment"], world=world) as env,
    ):
        await panel.set_delivery_prob(50)
        for tick in range(1, ticks + 1):
            await sender.broadcast(tick)
            await sender.ping()
            await env.tick(tick)


async def test_every_world_has_its_own_trace_that_replays(tmp_path: Path) -> None:
    path = tmp_path / "run.trace"
    async with running(trace=str(path), seed=1) as sim:
        panel = await sim.control()
        await panel.request("create_world", name="env-3", seed=3)
        await panel.request("create_world", name="gone", seed=4)
        await lossy_world_run(sim, "default", 6)
        await lossy_world_run(sim, "env-3", 8)
        await lossy_world_run(sim, "gone", 2)
        await panel.request("remove_world", name="gone")  # its file is finished now
    check_world_traces(tmp_path)


# A removed world's trace is set aside as FILE.<world>.1, so that the name can be used
# again without overwriting it.
WORLD_FILES = {"default": "run.trace", "env-3": "run.trace.env-3", "gone": "run.trace.gone.1"}


def check_world_traces(folder: Path) -> None:
    """One file per world, each its world's (header seed, end tick), each replaying."""
    assert sorted(p.name for p in folder.iterdir()) == sorted(WORLD_FILES.values())
    traces = {w: load(folder / n) for w, n in WORLD_FILES.items()}
    for world, records in traces.items():
        first, last = records[0], records[-1]
        assert (first["type"], first["config"]["world"], last["type"]) == ("header", world, "end")
        assert check(records).identical, world
    assert [traces[w][0]["seed"] for w in WORLD_FILES] == [1, 3, 4]
    assert [traces[w][-1]["tick"] for w in WORLD_FILES] == [6, 8, 2]


async def test_a_world_whose_trace_cannot_be_written_is_not_created(tmp_path: Path) -> None:
    path = tmp_path / "run.trace"
    async with running(trace=str(path)) as sim:
        (tmp_path / "run.trace.env-3").mkdir()  # a directory where the file would go
        panel = await sim.control()
        with pytest.raises(ServerReplyError) as info:
            await panel.request("create_world", name="env-3")
        assert info.value.code == "trace_failed"
        assert "run.trace.env-3" in info.value.message
        assert [w["name"] for w in await panel.list_worlds()] == ["default"]


async def test_a_world_created_again_never_overwrites_the_removed_ones_trace(
    tmp_path: Path,
) -> None:
    path = tmp_path / "run.trace"
    async with running(trace=str(path), seed=1) as sim:
        panel = await sim.control()
        for seed, ticks in ((4, 2), (5, 3)):
            await panel.request("create_world", name="again", seed=seed)
            await lossy_world_run(sim, "again", ticks)
            await panel.request("remove_world", name="again")
        await panel.request("create_world", name="again", seed=6)
        await lossy_world_run(sim, "again", 4)
    check_set_aside(tmp_path)


def check_set_aside(tmp_path: Path) -> None:
    """The two removed worlds' traces and the live one's, each whole and replaying."""
    names = ["run.trace.again.1", "run.trace.again.2", "run.trace.again"]
    assert sorted(p.name for p in tmp_path.iterdir()) == sorted(["run.trace", *names])
    traces = [load(tmp_path / n) for n in names]
    assert [(t[0]["seed"], t[-1]["type"], t[-1]["tick"]) for t in traces] == [
        (4, "end", 2),
        (5, "end", 3),
        (6, "end", 4),
    ]
    assert all(check(t).identical for t in traces)
