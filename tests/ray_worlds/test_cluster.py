"""World hosts on a local Ray: create, find by name from another job, drive, kill, restart.

One local Ray (2 CPUs, as the machine has) is started for the whole module; it is the
slow part (~6 s here).  Where Ray cannot start, every test skips with one line saying why.
"""

from __future__ import annotations

import json
import re
import subprocess
import sys
import time
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import pytest

pytest.importorskip("ray", reason="the 'ray' extra is not installed")

import ray
from ray.util.placement_group import placement_group, remove_placement_group
from ray.util.scheduling_strategies import PlacementGroupSchedulingStrategy

from commserver.config import ConfigError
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
    start_hosts,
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


@pytest.fixture(scope="module")
def cluster() -> Iterator[Any]:
    try:
        context = ray.init(num_cpus=2, include_dashboard=False, log_to_driver=False)
    except Exception as exc:  # Ray raises many kinds here (ports, /dev/shm, raylet start)
        pytest.skip(f"Ray cannot start here: {exc}")
    try:
        start_hosts(1)
        yield context
    finally:
        ray.shutdown()


@pytest.fixture
def host(cluster: Any) -> Any:
    return hosts()["commserver-host-0"]


async def test_a_world_is_created_found_by_name_and_driven_over_tcp(host: Any) -> None:
    ends = create_world("drive", seed=3, config={"queue_limit": 50})
    assert (ends.world, ends.seed, ends.host_actor) == ("drive", 3, "commserver-host-0")
    assert find_world("drive") == ends
    got = await drive(ends, ticks=3, robots=3)
    assert sum(len(v) for v in got.values()) > 0
    assert all(sender != name for name, copies in got.items() for _, sender, _ in copies)
    remove_world("drive")
    with pytest.raises(UnknownWorldError, match="no world named 'drive' on any"):
        find_world("drive")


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


def test_names_are_unique_across_the_cluster_and_bad_config_is_named(host: Any) -> None:
    create_world("once", seed=1)
    try:
        with pytest.raises(WorldExistsError, match="'once' already exists"):
            create_world("once", seed=2)
        with pytest.raises(ConfigError, match="unknown setting 'colour'"):
            create_world("other", config={"colour": "red"})
        assert sorted(list_worlds()) == ["once"]
    finally:
        remove_world("once")


async def test_a_killed_host_restarts_and_reports_its_worlds_lost(host: Any) -> None:
    create_world("doomed", seed=4, config={"max_robots": 8})
    before = ray.get(host.info.remote(), timeout=WAIT)
    ray.kill(host, no_restart=False)
    after = until_restarted(host, before["pid"])
    assert (after["restarted"], after["worlds"]) == (True, 0)
    assert after["pid"] != before["pid"]
    lost = {"state": "lost", "world": "doomed", "seed": 4, "config": {"max_robots": 8}}
    assert list_worlds() == {"doomed": lost}
    with pytest.raises(WorldLostError, match="'doomed' was lost when its host restarted"):
        find_world("doomed")
    ends = create_world("doomed", seed=4, config={"max_robots": 8})
    got = await drive(ends, ticks=1, robots=2, prob=100.0)
    assert got == {"r0": [(1, "r1", "r1@1")], "r1": [(1, "r0", "r0@1")]}
    remove_world("doomed")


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
        assert saved["running"]["listed"] == {"seed": 3, "config": {}}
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
    host, *ports = printed[-1].split()
    assert (host, len(ports), all(p.isdigit() for p in ports)) == ("127.0.0.1", 3, True)
