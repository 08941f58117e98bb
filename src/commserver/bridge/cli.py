"""``commserver net up|down|exec|status`` (IP mode) and ``commserver bridge udp``."""

from __future__ import annotations

import argparse
import asyncio
import json
import os
import sys
from pathlib import Path
from typing import TYPE_CHECKING

from commserver.argtypes import positive

if TYPE_CHECKING:
    from .plan import NetPlan
    from .udp import UdpConfig

EXIT_USAGE, EXIT_FAILED = 2, 1
NOT_ROOT = "commserver net {}: needs root (network namespaces and TUN devices): run it as root"


def add_net(parser: argparse.ArgumentParser) -> None:
    """The ``net`` subcommands."""
    from .netns import DEFAULT_RUN_DIR
    from .plan import DEFAULT_PREFIX, DEFAULT_SUBNET

    actions = parser.add_subparsers(dest="net_action", required=True)
    common = argparse.ArgumentParser(add_help=False)
    common.add_argument(
        "--prefix",
        default=DEFAULT_PREFIX,
        help=f"names of namespaces and devices (default {DEFAULT_PREFIX})",
    )
    common.add_argument(
        "--run-dir",
        type=Path,
        default=DEFAULT_RUN_DIR,
        help=f"where the run's state is kept (default {DEFAULT_RUN_DIR})",
    )
    up = actions.add_parser(
        "up", parents=[common], help="create the namespaces and run the bridge until SIGINT/SIGTERM"
    )
    up.add_argument("--robots", required=True, help="comma-separated robot names, in address order")
    up.add_argument(
        "--subnet",
        default=DEFAULT_SUBNET,
        help=f"a private IPv4 /16 to /24 (default {DEFAULT_SUBNET})",
    )
    up.add_argument(
        "--max-frame-bytes",
        type=positive,
        default=1 << 20,
        help="the server's max_frame_bytes (bounds the MTU)",
    )
    up.add_argument(
        "--mtu",
        type=positive,
        default=None,
        help="a smaller MTU (default: the largest max_frame_bytes carries)",
    )
    up.add_argument(
        "--host",
        default=None,
        help="the robot endpoint (default 127.0.0.1, env COMMSERVER_ROBOT_HOST)",
    )
    up.add_argument(
        "--port",
        type=int,
        default=None,
        help="the robot endpoint's port (default 7100, env COMMSERVER_ROBOT_PORT)",
    )
    up.add_argument("--token", default=None, help="the robot token (env COMMSERVER_ROBOT_TOKEN)")
    up.add_argument("--world", default=None, help="the world the robots join (default: default)")
    up.set_defaults(run=_run_up)
    down = actions.add_parser(
        "down", parents=[common], help="remove everything a run made (idempotent)"
    )
    down.set_defaults(run=_run_down)
    run = actions.add_parser("exec", parents=[common], help="run a command in a robot's namespace")
    run.add_argument("robot")
    run.add_argument("cmd", nargs=argparse.REMAINDER, help="-- COMMAND ARGS...")
    run.set_defaults(run=_run_exec)
    status = actions.add_parser(
        "status", parents=[common], help="the run's robots, addresses and namespaces, as JSON"
    )
    status.set_defaults(run=_run_status)


def _refuse_unless_root(action: str) -> bool:
    if os.geteuid() != 0:
        print(NOT_ROOT.format(action), file=sys.stderr)
        return True
    return False


def _run_up(args: argparse.Namespace) -> int:
    from . import netns
    from .plan import PlanError, make_plan

    if _refuse_unless_root("up"):
        return EXIT_USAGE
    try:
        plan = make_plan(
            [r.strip() for r in args.robots.split(",") if r.strip()],
            args.subnet,
            max_frame_bytes=args.max_frame_bytes,
            mtu=args.mtu,
            prefix=args.prefix,
            host_networks=netns.host_networks(),
        )
        if leftovers := netns.namespaces(plan.prefix):
            raise PlanError(
                f"namespaces {', '.join(leftovers)} exist: "
                f"run `commserver net down --prefix {plan.prefix}` first"
            )
        fds = netns.create(plan)
    except (PlanError, netns.NetError, OSError) as exc:
        print(f"commserver net up: {exc}", file=sys.stderr)
        return EXIT_USAGE
    try:
        return asyncio.run(_bridge(args, plan, fds))
    finally:
        for fd in fds.values():
            os.close(fd)
        netns.remove(plan.prefix, [plan.namespace(r) for r in plan.robots])
        netns.state_path(args.run_dir, plan.prefix).unlink(missing_ok=True)


async def _bridge(args: argparse.Namespace, plan: NetPlan, fds: dict[str, int]) -> int:
    from commserver.exceptions import ServerReplyError
    from commserver.server.runner import stop_on_signals

    from . import ipbridge, netns

    stop = stop_on_signals()
    try:
        ports = await ipbridge.connect_ports(
            fds,
            plan.addressing(),
            host=args.host,
            port=args.port,
            token=args.token,
            world=args.world,
        )
    except (ServerReplyError, OSError) as exc:
        print(f"commserver net up: cannot register the robots: {exc}", file=sys.stderr)
        return EXIT_FAILED
    netns.write_state(args.run_dir, plan)
    addresses = ", ".join(f"{r}={plan.address(r)}" for r in plan.robots)
    print(f"commserver net up: ready: {addresses} mtu {plan.mtu}", flush=True)
    ended = await ipbridge.run(ports, stop)
    counts = {p.robot: dict(sorted(p.counts.items())) for p in ports}
    print(f"commserver net up: {ended}; counts {json.dumps(counts)}", flush=True)
    return 0 if ended == "stopped" else EXIT_FAILED


def _run_down(args: argparse.Namespace) -> int:
    from . import netns

    if _refuse_unless_root("down"):
        return EXIT_USAGE
    state = netns.read_state(args.run_dir, args.prefix)
    pid = state.get("pid") if state else None
    if isinstance(pid, int) and _is_net_up(pid):
        _stop(pid)
    try:
        removed = netns.remove(args.prefix, list(netns.recorded_namespaces(state)))
    except netns.NetError as exc:
        print(f"commserver net down: {exc}", file=sys.stderr)
        return EXIT_FAILED
    netns.state_path(args.run_dir, args.prefix).unlink(missing_ok=True)
    print(
        f"commserver net down: removed {len(removed)} namespace(s)"
        + (f": {', '.join(removed)}" if removed else "")
    )
    return 0


def _is_net_up(pid: int) -> bool:
    """Whether ``pid`` is still a ``commserver net up`` (a recorded pid may be reused)."""
    try:
        argv = Path(f"/proc/{pid}/cmdline").read_bytes().split(b"\0")
    except OSError:
        return False
    return b"net" in argv and b"up" in argv


def _stop(pid: int) -> None:
    import signal
    import time

    os.kill(pid, signal.SIGTERM)
    deadline = time.monotonic() + 10
    while _is_net_up(pid) and time.monotonic() < deadline:
        time.sleep(0.05)  # another process's exit: nothing to wait on but /proc
    if _is_net_up(pid):
        os.kill(pid, signal.SIGKILL)


def _run_exec(args: argparse.Namespace) -> int:
    from . import netns

    cmd = args.cmd[1:] if args.cmd[:1] == ["--"] else args.cmd
    if not cmd:
        print("commserver net exec: give a command: net exec ROBOT -- CMD ...", file=sys.stderr)
        return EXIT_USAGE
    if _refuse_unless_root("exec"):
        return EXIT_USAGE
    ns = args.prefix + args.robot
    if ns not in netns.namespaces(args.prefix):
        print(
            f"commserver net exec: no namespace {ns}: is `commserver net up` running?",
            file=sys.stderr,
        )
        return EXIT_USAGE
    sys.stdout.flush()
    os.execvp("ip", ["ip", "netns", "exec", ns, *cmd])  # replaces this process
    return EXIT_FAILED  # not reached: execvp returns only by raising


def _run_status(args: argparse.Namespace) -> int:
    from . import netns

    state = netns.read_state(args.run_dir, args.prefix)
    if state is None:
        print(
            f"commserver net status: no run recorded for prefix {args.prefix} in {args.run_dir}",
            file=sys.stderr,
        )
        return EXIT_FAILED
    print(json.dumps(state, indent=1))
    return 0


def add_bridge(parser: argparse.ArgumentParser) -> None:
    """The ``bridge`` subcommands (``udp``)."""
    kinds = parser.add_subparsers(dest="bridge_kind", required=True)
    udp = kinds.add_parser("udp", help="each robot's UDP application over the radio (no root)")
    udp.add_argument(
        "config", type=Path, help="TOML: [robots.NAME] app = '127.0.0.1:PORT', base_port"
    )
    udp.add_argument("--host", default=None, help="the robot endpoint (default 127.0.0.1)")
    udp.add_argument(
        "--port", type=int, default=None, help="the robot endpoint's port (default 7100)"
    )
    udp.add_argument("--token", default=None, help="the robot token (env COMMSERVER_ROBOT_TOKEN)")
    udp.add_argument("--world", default=None, help="the world the robots join (default: default)")
    udp.set_defaults(run=_run_udp)


def _run_udp(args: argparse.Namespace) -> int:
    from .plan import PlanError
    from .udp import load_config

    try:
        config = load_config(args.config)
    except PlanError as exc:
        print(f"commserver bridge udp: {exc}", file=sys.stderr)
        return EXIT_USAGE
    return asyncio.run(_udp(args, config))


async def _udp(args: argparse.Namespace, config: UdpConfig) -> int:
    from commserver.exceptions import ServerReplyError
    from commserver.server.runner import stop_on_signals

    from . import udp

    stop = stop_on_signals()
    try:
        sides = await udp.open_bridge(
            config, host=args.host, port=args.port, token=args.token, world=args.world
        )
    except (ServerReplyError, OSError) as exc:
        print(f"commserver bridge udp: {exc}", file=sys.stderr)
        return EXIT_FAILED
    ports = {s.robot: s.ports() for s in sides}
    print(f"commserver bridge udp: ready: {json.dumps(ports)}", flush=True)
    ended = await udp.run(sides, stop)
    counts = {s.robot: dict(sorted(s.counts.items())) for s in sides}
    print(f"commserver bridge udp: {ended}; counts {json.dumps(counts)}", flush=True)
    return 0 if ended == "stopped" else EXIT_FAILED
