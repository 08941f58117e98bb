"""How many CPUs this process may use: the default worker count of ``commserver fleet``.

``os.cpu_count()`` counts the machine's cores, so a container limited to 2 CPUs on a
64-core host would start 64 workers that fight over 2 CPUs' worth of time.  The answer
here is the smaller of

* the CPUs the process may run on (``os.sched_getaffinity``: ``taskset``, cpusets,
  ``docker run --cpuset-cpus``), and
* its cgroup's CPU quota, rounded up (``docker run --cpus``, a Kubernetes ``limits.cpu``),
  the tightest along the cgroup's path, cgroup v2 (``cpu.max``) or v1
  (``cpu.cfs_quota_us`` / ``cpu.cfs_period_us``),

and at least 1.  A file it cannot read or parse counts as no limit.
"""

from __future__ import annotations

import math
import os
from collections.abc import Iterator
from pathlib import Path, PurePosixPath

CGROUP_ROOT = Path("/sys/fs/cgroup")
MEMBERSHIP = Path("/proc/self/cgroup")


def available_cpus(root: Path = CGROUP_ROOT, membership: Path = MEMBERSHIP) -> int:
    """CPUs this process may use: affinity, capped by the cgroup quota (at least 1)."""
    affinity = _affinity()
    quota = cgroup_quota(root, membership)
    limit = affinity if quota is None else math.ceil(quota)
    return max(1, min(affinity, limit))


def _affinity() -> int:
    try:
        return len(os.sched_getaffinity(0))
    except AttributeError:  # no sched_getaffinity (macOS): all cores
        return os.cpu_count() or 1


def cgroup_quota(root: Path = CGROUP_ROOT, membership: Path = MEMBERSHIP) -> float | None:
    """CPUs the tightest quota over this process's cgroups allows, or None (no quota)."""
    try:
        lines = membership.read_text().splitlines()
    except OSError:
        return None
    limits: list[float] = []
    for line in lines:
        parts = line.split(":", 2)
        if len(parts) != 3:
            continue
        _hierarchy, controllers, path = parts
        if controllers == "":  # cgroup v2: one unified hierarchy at the root
            limits += (q for d in _dirs(root, path) if (q := _v2(d)) is not None)
        elif "cpu" in controllers.split(","):  # cgroup v1: the cpu controller's mount
            for mount in (root / controllers, root / "cpu"):
                limits += (q for d in _dirs(mount, path) if (q := _v1(d)) is not None)
    return min(limits, default=None)


def _dirs(mount: Path, path: str) -> Iterator[Path]:
    """The cgroup's directory and its ancestors up to the mount.  Inside a container
    the mount is the container's own cgroup while the path may still name the host's,
    so a path that does not exist falls back to its ancestors, ending at the mount."""
    parts = [p for p in PurePosixPath(path).parts if p not in ("/", ".", "..")]
    for depth in range(len(parts), -1, -1):
        directory = mount.joinpath(*parts[:depth])
        if directory.is_dir():
            yield directory


def _v2(directory: Path) -> float | None:
    """``cpu.max`` holds ``QUOTA PERIOD`` in microseconds, QUOTA ``max`` for none."""
    fields = _read(directory / "cpu.max").split()
    if len(fields) != 2 or fields[0] == "max":
        return None
    return _ratio(fields[0], fields[1])


def _v1(directory: Path) -> float | None:
    """``cpu.cfs_quota_us`` is -1 for no quota."""
    return _ratio(_read(directory / "cpu.cfs_quota_us"), _read(directory / "cpu.cfs_period_us"))


def _ratio(quota: str, period: str) -> float | None:
    try:
        q, p = int(quota), int(period)
    except ValueError:
        return None
    return q / p if q > 0 and p > 0 else None


def _read(path: Path) -> str:
    try:
        return path.read_text().strip()
    except OSError:
        return ""
