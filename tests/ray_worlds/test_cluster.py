"""World hosts on a local Ray: create, find by name from another job, drive through the
host's shared ports, two worlds of one host isolated, kill the host process, restart.

One local Ray (2 CPUs, as the machine has) serves the whole session (``conftest.py``); it
is the slow part.  Where Ray cannot start, every test skips with one line saying why.
"""

from __future__ import annotations

import asyncio
import json
import os
import re
import signal
import subprocess
import sys
import time
from pathlib import Path
from typing import Any

import pytest

pytest.importorskip("ray", reason="the 'ray' extra is not installed")

import ray
from ray.util.placement_group import placement_group, remove_placement_group
from ray.util.scheduling_strategies import PlacementGroupSchedulingStrategy

from commserver.client import RobotClient
from commserver.config import ConfigError
from commserver.exceptions import InvalidArgumentError, ServerReplyError
from commserver.ray import (
    NAMESPACE,
    Endpoints,
    UnknownWorldError,
    WorldExistsError,
    WorldLostError,
    create_world,
    create_world_near,
    find_world,
    hosts,
    list_worlds,
    remove_world,
    start_host,
)
from tests.ray_worlds.drive import drive

WAIT = 60  # seconds a Ray call may take on two loaded cores before the test fails


def until_restarted(host: Any, old_pid: int) -> dict[str, Any]:
    """The host's info once a new process answers (the kill is asynchronous; Ray retries
    each call while the actor restarts, so every round is an answered request)."""
    deadline = time.monotonic() + WAIT
    while time.monotonic() < deadline:
        info: dict[str, Any] = ray.get(host.info.remote(), timeout=WAIT)
        if info["pid"] != old_pid:
            return info
    raise AssertionError(f"the host did not restart within {WAIT} s")


@pytest.fixture
def host(cluster: Any) -> Any:
    return hosts()["commserver-host-0"]


async def test_a_world_is_created_found_by_name_and_driven_through_the_hosts_ports(
    host: Any,
) -> None:
    ends = create_world("drive", seed=3)
    info = ray.get(host.info.remote(), timeout=WAIT)
    assert (ends.world, ends.seed, ends.host_actor) == ("drive", 3, "commserver-host-0")
    # The host's one server: its ports, and the world's name for the hello.
    assert (ends.robot, ends.environment, ends.control) == tuple(
        info["ports"][e] for e in ("robot", "environment", "control")
    )
    assert find_world("drive") == ends
    got = await drive(ends, ticks=3, robots=3)
    assert sum(len(v) for v in got.values()) > 0
    assert all(sender != name for name, copies in got.items() for _, sender, _ in copies)
    assert list_worlds()["drive"]["tick"] == 3  # the world's own clock moved, by its name
    remove_world("drive")
    with pytest.raises(UnknownWorldError, match="no world named 'drive' on any"):
        find_world("drive")


async def test_two_worlds_of_one_host_are_isolated(host: Any) -> None:
    twin_a, twin_b = create_world("twin-a", seed=11), create_world("twin-b", seed=11)
    other = create_world("other", seed=12)
    try:
        assert twin_a.host_actor == twin_b.host_actor == other.host_actor
        assert twin_a.robot == twin_b.robot == other.robot  # one set of ports for all three
        # Driven at once, same robot names in each: nothing crosses between worlds.
        got_a, got_b, got_other = await asyncio.gather(drive(twin_a), drive(twin_b), drive(other))
    finally:
        for name in ("twin-a", "twin-b", "other"):
            remove_world(name)
    # 5 ticks x 4 robots x 3 receivers = 60 copies at 50 %: equal by chance with p = 2**-60.
    assert got_a == got_b
    assert got_other != got_a
    assert 0 < sum(len(v) for v in got_a.values()) < 60


async def test_removing_a_world_closes_its_connections(host: Any) -> None:
    ends = create_world("short", seed=1)
    async with RobotClient("a", host=ends.host, port=ends.robot, world=ends.world) as robot:
        assert remove_world("short") == {"removed": "short", "connections_closed": 1}
        with pytest.raises(ServerReplyError) as info:
            await asyncio.wait_for(robot.until_tick(10**9), WAIT)
    assert info.value.code == "world_removed"


def test_another_job_finds_the_world_by_name(cluster: Any) -> None:
    ends = create_world("shared", seed=9)
    code = (
        "import json, ray; from commserver.ray import find_world; "
        f"ray.init(address={cluster.address_info['gcs_address']!r}, log_to_driver=False); "
        "print(json.dumps(find_world('shared').as_dict()))"
    )
    done = subprocess.run(
        [sys.executable, "-c", code], capture_output=True, text=True, timeout=WAIT
    )
    assert done.returncode == 0, done.stderr[-2000:]
    assert Endpoints(**json.loads(done.stdout.strip().splitlines()[-1])) == ends
    remove_world("shared")


def test_names_are_unique_across_the_cluster_and_bad_input_is_named(host: Any) -> None:
    create_world("once", seed=1)
    try:
        with pytest.raises(WorldExistsError, match="'once' already exists"):
            create_world("once", seed=2)
        # The host's own registry refuses a bad world; Ray's error is also the server's.
        with pytest.raises(InvalidArgumentError, match="name: may contain only letters"):
            create_world("a b")
        with pytest.raises(InvalidArgumentError, match="'default' is every host's own world"):
            create_world("default")
        # A host's bad setting is named before any actor starts.
        with pytest.raises(ConfigError, match="unknown setting 'colour'"):
            start_host("colourful", config={"colour": "red"})
        assert sorted(list_worlds()) == ["once"]
        assert sorted(hosts()) == ["commserver-host-0"]
    finally:
        remove_world("once")


async def test_a_killed_host_process_restarts_and_reports_its_worlds_lost(host: Any) -> None:
    radio = {"path_loss": {"kind": "off", "tx_power_dbm": 25.0}}  # kept, and lets all through
    doomed = create_world("doomed", seed=4, radio=radio)
    create_world("doomed-too", seed=5)
    before = ray.get(host.info.remote(), timeout=WAIT)
    async with RobotClient("a", host=doomed.host, port=doomed.robot, world="doomed") as robot:
        os.kill(before["pid"], signal.SIGKILL)  # the host's process dies, as in a crash
        with pytest.raises(ServerReplyError) as info:
            await asyncio.wait_for(robot.until_tick(10**9), WAIT)
        assert info.value.code == "connection_closed"
    after = until_restarted(host, before["pid"])
    assert (after["restarted"], after["worlds"]) == (True, 0)
    assert list_worlds() == {
        "doomed": {"state": "lost", "world": "doomed", "seed": 4, "radio": radio},
        "doomed-too": {"state": "lost", "world": "doomed-too", "seed": 5, "radio": None},
    }
    with pytest.raises(WorldLostError, match="'doomed' was lost when its host restarted"):
        find_world("doomed")
    ends = create_world("doomed", seed=4, radio=radio)  # made again, on the new ports
    assert ends.robot == after["ports"]["robot"]
    got = await drive(ends, ticks=1, robots=2, prob=100.0)
    assert got == {"r0": [(1, "r1", "r1@1")], "r1": [(1, "r0", "r0@1")]}
    remove_world("doomed")
    remove_world("doomed-too")  # a lost world is forgotten
    assert list_worlds() == {}


def test_a_world_near_the_caller(host: Any) -> None:
    here = ray.get_runtime_context().get_node_id()
    ends = create_world_near("beside-driver", seed=1)
    info = ray.get(hosts()[ends.host_actor].info.remote(), timeout=WAIT)
    assert (info["node_id"], info["placement_group_id"]) == (here, None)
    remove_world("beside-driver")


def test_a_world_in_the_callers_placement_group(host: Any) -> None:
    group = placement_group([{"CPU": 1}])  # the one CPU host-0 leaves free
    ray.get(group.ready(), timeout=WAIT)

    @ray.remote(num_cpus=0)
    def in_group() -> tuple[Endpoints, str | None]:
        from commserver.ray import create_world_near

        own = ray.get_runtime_context().get_placement_group_id()
        return create_world_near("packed", seed=2), own

    try:
        strategy = PlacementGroupSchedulingStrategy(group, placement_group_bundle_index=0)
        ends, group_id = ray.get(
            in_group.options(scheduling_strategy=strategy).remote(), timeout=WAIT
        )
        info = ray.get(hosts()[ends.host_actor].info.remote(), timeout=WAIT)
        assert info["placement_group_id"] == group_id == group.id.hex()
        assert info["worlds"] == 1
        # A plain create_world leaves the group's host alone, though host-0 is fuller.
        fill = [create_world(f"fill{i}") for i in range(2)]
        assert create_world("free").host_actor == "commserver-host-0"
        for world in ("free", *(e.world for e in fill)):
            remove_world(world)
        remove_world("packed")
        ray.kill(hosts()[ends.host_actor])
    finally:
        remove_placement_group(group)


def test_hosts_report_their_memory(host: Any) -> None:
    info = ray.get(host.info.remote(), timeout=WAIT)
    assert info["rss_bytes"] > 10 << 20  # a Python process with Ray loaded: tens of MB
    assert ray.get_actor("commserver-host-0", namespace=NAMESPACE) is not None


def test_the_local_ray_stays_on_loopback(cluster: Any) -> None:
    assert cluster.address_info["node_ip_address"] == "127.0.0.1"


def test_the_spec_file_is_this_sessions_own(host: Any) -> None:
    # Two clusters on one machine (two CI runs) must not read each other's lost worlds.
    context = ray.get_runtime_context()
    session = Path(context.get_temp_dir()) / context.get_session_name()
    create_world("listed", seed=3)
    try:
        saved = json.loads((session / "commserver-worlds" / "commserver-host-0.json").read_text())
        assert saved["running"]["listed"] == {"seed": 3, "radio": None}
    finally:
        remove_world("listed")


def test_the_scaling_docs_ray_example_runs() -> None:
    # docs/scaling.md's python block, as written, in its own interpreter (its own local Ray).
    text = (Path(__file__).resolve().parents[2] / "docs" / "scaling.md").read_text()
    blocks = re.findall(r"^```python\n(.*?)^```", text, re.MULTILINE | re.DOTALL)
    assert len(blocks) == 1
    done = subprocess.run(
        [sys.executable, "-c", blocks[0]], capture_output=True, text=True, timeout=WAIT * 2
    )
    assert done.returncode == 0, done.stderr[-2000:]
    # The example's own print; Ray forwards the host actors' log lines to the same stdout,
    # at any moment, prefixed with the actor's name.
    printed = [line for line in done.stdout.splitlines() if not line.startswith(("\x1b", "("))]
    assert printed[-1] == "['a from env-0']"
