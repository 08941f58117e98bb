#!/usr/bin/env python3
"""Memory of a Ray world host: a bare actor, an idle host, and per world in the host.

    python scripts/ray_world_memory.py --worlds 100

Starts a local Ray (2 CPUs) and, side by side in that one run, reads the resident memory
(``/proc/self/statm``) of a bare idle Ray actor (an empty class: what any actor costs) and
of one world host (one CommServer listening on its ports, no world yet); then creates N
worlds in the host (each an in-server world of that one server, no ports of its own) and
reads the host again.  The worlds are created one call after another, as a driver
creating its environments does; ``--burst`` sends all N calls at once instead, which
shows the high-water mark N concurrent calls leave in the actor.  Prints JSON: the MB
figures and MB per world.  Needs the 'ray' extra.
"""

from __future__ import annotations

import argparse
import json
import os
import sys
from pathlib import Path
from typing import Any

MB = 1 << 20


class Bare:
    """An actor that holds nothing: the cost of a Ray actor process by itself."""

    def rss_bytes(self) -> int:
        """This process's resident memory."""
        pages = int(Path("/proc/self/statm").read_text().split()[1])
        return pages * os.sysconf("SC_PAGE_SIZE")


def measure(worlds: int, burst: bool = False) -> dict[str, object]:
    """The figures, on the Ray this process is connected to (actors cleaned up after)."""
    import ray

    from commserver.ray import start_host

    # No CPU claimed: the figures are memory, and a test's cluster may have none free.
    bare: Any = ray.remote(num_cpus=0)(Bare).remote()  # a handle: loosely typed by Ray
    host = start_host("memory", config={"max_worlds": worlds + 1}, num_cpus=0)  # + default
    try:
        bare_rss = ray.get(bare.rss_bytes.remote())
        idle = ray.get(host.info.remote())["rss_bytes"]  # listening, no world yet
        if burst:
            ray.get([host.create_world.remote(f"w{i}", i) for i in range(worlds)])
        for i in range(0 if burst else worlds):
            ray.get(host.create_world.remote(f"w{i}", i))
        info = ray.get(host.info.remote())
        ray.get(host.shutdown.remote())
    finally:
        ray.kill(bare)
        ray.kill(host)
    full = int(info["rss_bytes"])
    return {
        "bare_actor_mb": round(bare_rss / MB, 1),
        "idle_host_mb": round(idle / MB, 1),
        "worlds": info["worlds"],
        "burst": burst,
        "host_ports": len(info["ports"]),
        "host_with_worlds_mb": round(full / MB, 1),
        "mb_per_world": round((full - idle) / MB / max(worlds, 1), 4),
    }


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=(__doc__ or "").split("\n\n")[0])
    parser.add_argument("--worlds", type=int, default=100, help="worlds to create (default 100)")
    parser.add_argument("--burst", action="store_true", help="send all create_world calls at once")
    args = parser.parse_args(argv)
    # One machine: keep Ray's own traffic on 127.0.0.1 (read when ray is first imported).
    os.environ.setdefault("RAY_ENABLE_WINDOWS_OR_OSX_CLUSTER", "0")
    try:
        import ray
    except ImportError:
        print(
            "ray_world_memory: needs the 'ray' extra (pip install 'commserver[ray]')",
            file=sys.stderr,
        )
        return 2
    ray.init(num_cpus=2, include_dashboard=False, log_to_driver=False)
    try:
        print(json.dumps(measure(args.worlds, args.burst)))
    finally:
        ray.shutdown()
    return 0


if __name__ == "__main__":
    sys.exit(main())
