"""One local Ray for every Ray test (starting one is the slow part), shut down after the
last of them: its background processes would otherwise idle on the CPU for the rest of
the run."""

from __future__ import annotations

from collections.abc import Iterator
from typing import Any

import pytest


@pytest.fixture(scope="package")
def cluster() -> Iterator[Any]:
    """A local Ray with the machine's 2 CPUs and one world host, ``commserver-host-0``."""
    ray = pytest.importorskip("ray", reason="the 'ray' extra is not installed")
    from commserver.ray import start_hosts

    try:
        context = ray.init(num_cpus=2, include_dashboard=False, log_to_driver=False)
    except Exception as exc:  # Ray raises many kinds here (ports, /dev/shm, raylet start)
        pytest.skip(f"Ray cannot start here: {exc}")
    try:
        start_hosts(1)
        yield context
    finally:
        ray.shutdown()
