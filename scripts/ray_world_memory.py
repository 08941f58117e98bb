#!/usr/bin/env python3
"""Memory of a Ray world host: idle, and per world, measured in the host's own process.

    python scripts/ray_world_memory.py --worlds 100

Starts a local Ray (2 CPUs), one world host, reads the host's resident memory idle, creates
N worlds (each a CommServer with three listening sockets) and reads it again.  Prints JSON:
idle MB, MB with N worlds, and MB per world.  Needs the 'ray' extra.
"""

from __future__ import annotations

import argparse
import json
import os
import sys

MB = 1 << 20


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--worlds", type=int, default=100, help="worlds to create (default 100)")
    args = parser.parse_args(argv)
    # One machine: keep Ray's own traffic on 127.0.0.1 (read when ray is first imported).
    os.environ.setdefault("RAY_ENABLE_WINDOWS_OR_OSX_CLUSTER", "0")
    try:
        import ray

        from commserver.ray import start_host
    except ImportError:
        print(
            "ray_world_memory: needs the 'ray' extra (pip install 'commserver[ray]')",
            file=sys.stderr,
        )
        return 2
    ray.init(num_cpus=2, include_dashboard=False, log_to_driver=False)
    try:
        host = start_host("memory")
        idle = ray.get(host.info.remote())["rss_bytes"]
        ray.get([host.create_world.remote(f"w{i}", i) for i in range(args.worlds)])
        full = ray.get(host.info.remote())["rss_bytes"]
        ray.get(host.shutdown.remote())
    finally:
        ray.shutdown()
    print(
        json.dumps(
            {
                "idle_host_mb": round(idle / MB, 1),
                "worlds": args.worlds,
                "host_with_worlds_mb": round(full / MB, 1),
                "mb_per_world": round((full - idle) / MB / max(args.worlds, 1), 3),
            }
        )
    )
    return 0


if __name__ == "__main__":
    sys.exit(main())
