"""available_cpus: affinity capped by the cgroup CPU quota, v2 and v1, on fake cgroup trees.

scripts/docker-test checks the same function inside real containers (--cpus, --cpuset-cpus).
"""

from __future__ import annotations

import os
from pathlib import Path

import pytest

from commserver.cpus import available_cpus, cgroup_quota


@pytest.fixture(autouse=True)
def sixty_four_cores(monkeypatch: pytest.MonkeyPatch) -> None:
    # A 64-core host: the case the quota must win over.
    monkeypatch.setattr(os, "sched_getaffinity", lambda _pid: set(range(64)), raising=False)


def v2(tmp_path: Path, member: str, limits: dict[str, str]) -> tuple[Path, Path]:
    """A cgroup v2 tree with cpu.max files, and a /proc/self/cgroup naming ``member``."""
    for directory, cpu_max in limits.items():
        (tmp_path / "cg" / directory).mkdir(parents=True, exist_ok=True)
        (tmp_path / "cg" / directory / "cpu.max").write_text(cpu_max + "\n")
    (tmp_path / "cg" / member.strip("/")).mkdir(parents=True, exist_ok=True)
    membership = tmp_path / "self-cgroup"
    membership.write_text(f"0::{member}\n")
    return tmp_path / "cg", membership


def v1(tmp_path: Path, member: str, quota: str, period: str = "100000") -> tuple[Path, Path]:
    mount = tmp_path / "cg" / "cpu,cpuacct"
    mount.mkdir(parents=True)
    (mount / "cpu.cfs_quota_us").write_text(quota + "\n")
    (mount / "cpu.cfs_period_us").write_text(period + "\n")
    membership = tmp_path / "self-cgroup"
    membership.write_text(f"12:memory:{member}\n4:cpu,cpuacct:{member}\n0::/\n")
    return tmp_path / "cg", membership


def test_a_two_cpu_quota_on_a_64_core_host_gives_two(tmp_path: Path) -> None:
    assert available_cpus(*v2(tmp_path, "/", {"": "200000 100000"})) == 2


def test_a_fractional_quota_rounds_up(tmp_path: Path) -> None:
    root, membership = v2(tmp_path, "/", {"": "150000 100000"})
    assert (cgroup_quota(root, membership), available_cpus(root, membership)) == (1.5, 2)


def test_a_quota_below_one_cpu_still_gives_one_worker(tmp_path: Path) -> None:
    assert available_cpus(*v2(tmp_path, "/", {"": "20000 100000"})) == 1


def test_no_quota_gives_the_affinity(tmp_path: Path) -> None:
    assert available_cpus(*v2(tmp_path, "/", {"": "max 100000"})) == 64


def test_the_tightest_quota_along_the_path_wins(tmp_path: Path) -> None:
    limits = {"": "max 100000", "kubepods": "400000 100000", "kubepods/pod1": "300000 100000"}
    assert available_cpus(*v2(tmp_path, "/kubepods/pod1/box", limits)) == 3


def test_a_host_path_that_does_not_exist_falls_back_to_the_mount(tmp_path: Path) -> None:
    # Docker on cgroup v1 without a cgroup namespace: the path names the host's cgroup,
    # the mount inside the container is the container's own.
    root, membership = v1(tmp_path, "/docker/0123abcd", "200000")
    assert available_cpus(root, membership) == 2


def test_v1_without_a_quota_gives_the_affinity(tmp_path: Path) -> None:
    assert available_cpus(*v1(tmp_path, "/", "-1")) == 64


def test_the_affinity_caps_a_larger_quota(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setattr(os, "sched_getaffinity", lambda _pid: {0, 1}, raising=False)
    assert available_cpus(*v2(tmp_path, "/", {"": "800000 100000"})) == 2


@pytest.mark.parametrize("content", ["", "garbage", "max", "0 100000", "100000 0", "a b"])
def test_unreadable_limits_count_as_none(tmp_path: Path, content: str) -> None:
    assert cgroup_quota(*v2(tmp_path, "/", {"": content})) is None


def test_no_cgroup_file_at_all_gives_the_affinity(tmp_path: Path) -> None:
    assert available_cpus(tmp_path / "none", tmp_path / "no-such-file") == 64


def test_this_machine_gives_at_least_one_and_no_more_than_its_cores(
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    monkeypatch.undo()  # the real affinity and the real cgroup files
    assert 1 <= available_cpus() <= (os.cpu_count() or 1)
