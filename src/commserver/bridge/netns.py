"""IP mode's system side: namespaces and TUN devices through iproute2's ``ip``.

``ip`` rather than pyroute2: it is on every Linux that has namespaces (iproute2), each
step is one command a person can rerun by hand from docs/ip-mode.md, and ``ip netns``
keeps the /run/netns mounts that ``ip netns exec`` (and so ``net exec``) relies on.

A TUN device is opened here, in the host's namespace, then moved into its robot's
namespace: the descriptor stays attached, and the device disappears with the process
that holds it, so a crashed bridge leaves only namespaces (``remove`` cleans them).
"""

from __future__ import annotations

import contextlib
import fcntl
import ipaddress
import json
import os
import signal
import struct
import subprocess
import time
from collections.abc import Iterator, Sequence
from pathlib import Path

from .plan import TUN_NAME, NetPlan

TUNSETIFF = 0x400454CA
IFF_TUN, IFF_NO_PI = 0x0001, 0x1000
DEFAULT_RUN_DIR = Path("/run/commserver-net")
KILL_GRACE = 2.0  # seconds a process in a namespace has to exit on SIGTERM


class NetError(RuntimeError):
    """A step of net up/down that failed, with the command's own words."""


def ip(*args: str) -> str:
    """Run one ``ip`` command; its stdout, or NetError with its stderr."""
    try:
        done = subprocess.run(["ip", *args], capture_output=True, text=True, check=False)
    except FileNotFoundError:
        raise NetError("the 'ip' command (iproute2) is not installed") from None
    if done.returncode != 0:
        raise NetError(f"ip {' '.join(args)}: {done.stderr.strip()}")
    return done.stdout


def host_networks() -> list[ipaddress.IPv4Network | ipaddress.IPv6Network]:
    """The host namespace's networks: of its interface addresses (``ip -j addr``) and
    of its IPv4 routes but the default (``ip -j route``: a VPN's 10.0.0.0/8, say)."""
    networks: list[ipaddress.IPv4Network | ipaddress.IPv6Network] = []
    for link in json.loads(ip("-j", "addr", "show") or "[]"):
        for info in link.get("addr_info", []):
            networks.append(
                ipaddress.ip_network(f"{info['local']}/{info['prefixlen']}", strict=False)
            )
    for entry in json.loads(ip("-j", "route", "show") or "[]"):
        with contextlib.suppress(ValueError):  # "default", or a form we do not read
            networks.append(ipaddress.ip_network(entry.get("dst", ""), strict=False))
    return networks


def namespaces(prefix: str) -> list[str]:
    """The namespaces whose names start with ``prefix`` (ours, or a crashed run's)."""
    return sorted(name for name in _all_namespaces() if name.startswith(prefix))


def open_tun(name: str) -> int:
    """A new TUN device (IP packets, no extra header) and its non-blocking descriptor."""
    fd = os.open("/dev/net/tun", os.O_RDWR | os.O_NONBLOCK | os.O_CLOEXEC)
    try:
        fcntl.ioctl(fd, TUNSETIFF, struct.pack("16sH", name.encode(), IFF_TUN | IFF_NO_PI))
    except OSError:
        os.close(fd)
        raise
    return fd


def create(plan: NetPlan) -> dict[str, int]:
    """Each robot's namespace with its TUN, address, MTU and routes; robot -> TUN fd.

    Routes: the subnet (from the address), 224.0.0.0/4 and 255.255.255.255 on the TUN,
    nothing else, so no packet has a way out but the bridge.  On failure everything
    made so far is removed.
    """
    fds: dict[str, int] = {}
    try:
        for robot in plan.robots:
            fds[robot] = _create_one(plan, robot)
    except BaseException:
        for fd in fds.values():
            os.close(fd)
        remove(plan.prefix, list(map(plan.namespace, plan.robots)))
        raise
    return fds


def _create_one(plan: NetPlan, robot: str) -> int:
    ns, device = plan.namespace(robot), plan.device(robot)
    ip("netns", "add", ns)
    fd = open_tun(device)
    try:
        ip("link", "set", "dev", device, "netns", ns)
        address = f"{plan.address(robot)}/{plan.network.prefixlen}"
        for step in (
            ("link", "set", "dev", device, "name", TUN_NAME),
            ("addr", "add", address, "brd", "+", "dev", TUN_NAME),
            ("link", "set", "dev", TUN_NAME, "mtu", str(plan.mtu), "up"),
            ("link", "set", "dev", "lo", "up"),
            ("route", "add", "224.0.0.0/4", "dev", TUN_NAME),
            ("route", "add", "255.255.255.255/32", "dev", TUN_NAME),
        ):
            ip("-n", ns, *step)
    except BaseException:
        os.close(fd)
        raise
    return fd


def remove(prefix: str, names: Sequence[str] = ()) -> list[str]:
    """Delete the named namespaces and every one starting with ``prefix``, after ending
    the processes inside them (SIGTERM, then SIGKILL); idempotent.  The removed names."""
    present = set(_all_namespaces())
    targets = sorted((set(names) | {n for n in present if n.startswith(prefix)}) & present)
    removed = []
    for ns in targets:
        _end_processes(ns)
        with contextlib.suppress(NetError):  # gone meanwhile: what we wanted
            ip("netns", "delete", ns)
            removed.append(ns)
    return removed


def _all_namespaces() -> list[str]:
    return [line.split()[0] for line in ip("netns", "list").splitlines() if line.strip()]


def _end_processes(ns: str) -> None:
    for signum in (signal.SIGTERM, signal.SIGKILL):
        pids = _pids(ns)
        for pid in pids:
            with contextlib.suppress(ProcessLookupError):
                os.kill(pid, signum)
        deadline = time.monotonic() + KILL_GRACE
        while pids and time.monotonic() < deadline:
            time.sleep(0.05)  # a process's exit has no event to wait on from here
            pids = _pids(ns)
        if not pids:
            return


def _pids(ns: str) -> list[int]:
    with contextlib.suppress(NetError):
        return [int(p) for p in ip("netns", "pids", ns).split()]
    return []


# --- the run's state ------------------------------------------------------------------
def state_path(run_dir: Path, prefix: str) -> Path:
    return run_dir / f"{prefix.rstrip('-')}.json"


def write_state(run_dir: Path, plan: NetPlan) -> Path:
    """Record the run (its pid, namespaces, addresses) for ``net down`` and ``net exec``."""
    run_dir.mkdir(parents=True, exist_ok=True)
    path = state_path(run_dir, plan.prefix)
    state = {
        "pid": os.getpid(),
        "prefix": plan.prefix,
        "subnet": str(plan.network),
        "mtu": plan.mtu,
        "robots": {
            r: {"namespace": plan.namespace(r), "address": str(plan.address(r))}
            for r in plan.robots
        },
    }
    path.write_text(json.dumps(state, indent=1))
    return path


def read_state(run_dir: Path, prefix: str) -> dict[str, object] | None:
    path = state_path(run_dir, prefix)
    try:
        state: dict[str, object] = json.loads(path.read_text())
    except (OSError, ValueError):
        return None
    return state


def recorded_namespaces(state: dict[str, object] | None) -> Iterator[str]:
    robots = state.get("robots") if state else None
    if isinstance(robots, dict):
        for entry in robots.values():
            if isinstance(entry, dict) and isinstance(entry.get("namespace"), str):
                yield entry["namespace"]
