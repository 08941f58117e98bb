#!/usr/bin/env python3
"""``commserver run`` against the same scenario through the TCP server, side by side.

The batch run drives the core in this process; the server run starts
``commserver serve --scenario`` in its own process, connects one lean robot
connection per robot (they count deliveries without decoding them), and each tick
pushes the positions, has every robot send its traffic, and waits until every send
was handled.  Both must deliver the same number of copies (same seed); the script
says so and prints ticks/s, copies/s and the ratio.

    python scripts/run_vs_server.py                         # 1,000 robots, range 20
    python scripts/run_vs_server.py --robots 40 --ticks 3   # the suite's quick mode
"""

from __future__ import annotations

import argparse
import asyncio
import contextlib
import subprocess
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

from commserver.bench.peers import Peer, barrier, read_frames, send_frame
from commserver.bench.targets import Target, free_port, serve_command, wait_listening
from commserver.experiments.batch import BatchRun, tuned_gc
from commserver.experiments.motion import motion_for
from commserver.experiments.scenario import Scenario, load, loads
from commserver.experiments.traffic import TrafficPlan
from commserver.protocol.codec import pack
from commserver.protocol.framing import encode_frame

SCENARIO = Path(__file__).parents[1] / "examples" / "scenarios" / "broadcast-1000.toml"
WAIT = 120.0  # seconds the server may take to hand out one tick's copies (a loaded machine)


def batch(scenario: Scenario, ticks: int, tuned: bool = True) -> dict[str, Any]:
    """The headless run, with the CPU time it took (collector tuned as in serve)."""
    run = BatchRun(scenario, ticks=ticks)
    cpu = time.process_time()
    with tuned_gc() if tuned else contextlib.nullcontext():
        summary = run.run()
    summary["cpu_seconds"] = time.process_time() - cpu
    return summary


def served(path: Path, scenario: Scenario, ticks: int) -> dict[str, Any]:
    """The same scenario through ``commserver serve --scenario``; its deliveries and speed."""
    ports = [free_port() for _ in range(3)]
    seed = str(scenario.file.scenario.seed)
    # no HTTP endpoint: its default port is a fixed one
    flags = ("--scenario", str(path), "--seed", seed, "--http-port", "")
    command = serve_command(ports[0], ports[1], ports[2], *flags)
    target = Target("commserver", subprocess.Popen(command), ports[0], ports[1], ports[2])
    try:
        return asyncio.run(_drive(scenario, target, ticks))
    finally:
        target.stop()


async def _drive(scenario: Scenario, target: Target, ticks: int) -> dict[str, Any]:
    robot_port, env_port = target.robot_port, target.environment_port
    assert env_port is not None
    assert target.control_port is not None
    await wait_listening(target.control_port)
    names = list(scenario.robots)
    robots = {n: await Peer(n).connect(robot_port) for n in names}
    reader, writer = await asyncio.open_connection("127.0.0.1", env_port)
    writer.write(encode_frame(pack({"type": "hello"})))
    await read_frames(reader, 1)
    seed = scenario.file.scenario.seed
    motion = motion_for(names, scenario.file.motion, seed, scenario.base_dir)
    traffic = TrafficPlan(scenario.file.traffic, names)
    started, cpu = time.perf_counter(), target.cpu_seconds()
    for tick in range(1, ticks + 1):
        frame = {"type": "tick", "tick": tick, "positions": motion.positions(tick)}
        writer.write(encode_frame(pack(frame)))
        await asyncio.wait_for(read_frames(reader, 1), WAIT)  # tick_ack
        for send, size in traffic.sends(tick):
            robots[send.sender].send(send_frame(send.to, traffic.content(send.sender, size)))
        await asyncio.wait_for(barrier(list(robots.values())), WAIT)
    seconds, cpu = time.perf_counter() - started, target.cpu_seconds() - cpu
    # Every send was handled before the last barrier ended, so each copy was in its
    # receiver's outbox before that receiver's next ping: one more barrier, and every
    # delivery has arrived.
    await asyncio.wait_for(barrier(list(robots.values())), WAIT)
    # every frame but the pongs (the welcome was read before counting started)
    count = sum(r.count - r.pongs for r in robots.values())
    writer.close()
    for robot in robots.values():
        await robot.close()
    return {"delivered": count, "seconds": seconds, "cpu_seconds": cpu}


def main(argv: list[str] | None = None) -> int:
    """Run both, print the comparison; exit 1 if their deliveries differ."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--scenario", type=Path, default=SCENARIO)
    parser.add_argument("--ticks", type=int, default=20)
    parser.add_argument("--robots", type=int, help="override [fleet] count (quick runs)")
    parser.add_argument(
        "--gc", action="store_true", help="only the batch run: default vs tuned collector"
    )
    args = parser.parse_args(argv)
    if args.gc:
        return gc_comparison(load(args.scenario), args.ticks)
    path, scenario = args.scenario, load(args.scenario)
    with tempfile.TemporaryDirectory() as tmp:
        if args.robots is not None:
            text = args.scenario.read_text().replace("count = 1000", f"count = {args.robots}")
            path = Path(tmp) / "scenario.toml"
            path.write_text(text)
            scenario = loads(text, str(path), args.scenario.parent)
        fast = batch(scenario, args.ticks)
        result = served(path, scenario, args.ticks)
    slow_tps = args.ticks / result["seconds"]
    print(
        f"{len(scenario.robots)} robots, {args.ticks} ticks, {fast['copies']} copies examined, "
        f"{fast['delivered']} delivered"
    )
    print(f"batch   {fast['ticks_per_s']:10.1f} ticks/s  {fast['copies_per_s']:12.0f} copies/s")
    print(f"server  {slow_tps:10.1f} ticks/s  {fast['copies'] / result['seconds']:12.0f} copies/s")
    print(f"ratio   {fast['ticks_per_s'] / slow_tps:10.1f}x faster in batch (wall clock)")
    print(
        f"CPU     batch {fast['cpu_seconds'] / args.ticks * 1000:.0f} ms/tick, server process "
        f"{result['cpu_seconds'] / args.ticks * 1000:.0f} ms/tick: "
        f"{result['cpu_seconds'] / max(fast['cpu_seconds'], 1e-9):.1f}x"
    )
    same = result["delivered"] == fast["delivered"]
    print(
        f"deliveries: batch {fast['delivered']}, server {result['delivered']}"
        f" ({'the same' if same else 'DIFFERENT'})"
    )
    return 0 if same else 1


def gc_comparison(scenario: Scenario, ticks: int) -> int:
    """The batch run's CPU per tick with the default collector settings and with serve's,
    alternating, twice each."""
    for tuned in (False, True, False, True):
        cpu = batch(scenario, ticks, tuned)["cpu_seconds"]
        label = "tuned  " if tuned else "default"
        print(f"collector {label}  {cpu / ticks * 1000:6.1f} ms CPU per tick")
    return 0


if __name__ == "__main__":
    sys.exit(main())
