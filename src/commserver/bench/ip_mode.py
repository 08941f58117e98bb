"""IP mode's cost (``commserver bench --ip-mode``, root): UDP packets per second through
the bridge for one pair, and the latency it adds per packet at delay 0, against the
same traffic across a plain veth pair between two namespaces, in the same run.

Everything it creates is named ``csb-`` / ``csbv-`` and removed at the end, however the
run ends; traffic stays inside those namespaces (private addresses, no route out).
"""

from __future__ import annotations

import asyncio
import os
import re
import subprocess
import sys
import tempfile

from commserver.bench.targets import launch_commserver, reap, spawn, wait_listening
from commserver.bridge import netns
from commserver.bridge.plan import make_plan

BRIDGE_PREFIX, VETH_PREFIX = "csb-", "csbv-"
BRIDGE_SUBNET, VETH_SUBNET = "10.213.250.0/24", "10.213.251.0/24"
RECEIVER = """
import socket, sys, time
s = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
s.bind((sys.argv[1], 9000))
s.settimeout(30)
print("ready", flush=True)
n, first, last = 0, 0.0, 0.0
try:
    while True:
        s.recv(2048)
        last = time.monotonic()
        first, n = first or last, n + 1
        s.settimeout(1)
except TimeoutError:
    pass
print(n, last - first, flush=True)
"""
SENDER = """
import socket, sys
s = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
for _ in range(int(sys.argv[2])):
    try:
        s.sendto(b"x" * 64, (sys.argv[1], 9000))
    except OSError:
        pass  # a full device queue: that datagram is lost, the count shows it
"""


def _in(ns: str, *cmd: str) -> list[str]:
    return ["ip", "netns", "exec", ns, *cmd]


def _ping_ms(ns: str, address: str, count: int) -> float:
    done = subprocess.run(
        _in(ns, "ping", "-q", "-n", "-c", str(count), "-i", "0.005", address),
        capture_output=True, text=True, check=False,
    )  # fmt: skip
    found = re.search(r"= [\d.]+/([\d.]+)/", done.stdout)
    if not found:
        raise RuntimeError(f"ping in {ns}: {done.stdout}{done.stderr}")
    return float(found.group(1))


def _packets_per_second(
    sender_ns: str, receiver_ns: str, address: str, count: int
) -> tuple[int, float]:
    receiver = subprocess.Popen(
        _in(receiver_ns, sys.executable, "-c", RECEIVER, address), stdout=subprocess.PIPE, text=True
    )
    try:
        assert receiver.stdout is not None
        receiver.stdout.readline()  # "ready"
        subprocess.run(
            _in(sender_ns, sys.executable, "-c", SENDER, address, str(count)), check=True
        )
        got, seconds = receiver.stdout.readline().split()
        return int(got), int(got) / max(float(seconds), 1e-9)
    finally:
        receiver.kill()
        receiver.wait()
        if receiver.stdout is not None:
            receiver.stdout.close()


def _veth_pair() -> tuple[str, str, str]:
    """Two namespaces joined by a veth pair: (a, b, b's address)."""
    plan = make_plan(
        ["a", "b"], VETH_SUBNET, prefix=VETH_PREFIX, host_networks=netns.host_networks()
    )
    a, b = plan.namespace("a"), plan.namespace("b")
    for ns in (a, b):
        netns.ip("netns", "add", ns)
    netns.ip(
        "link", "add", "csbv0", "netns", a, "type", "veth", "peer", "name", "csbv1", "netns", b
    )
    for ns, device in ((a, "csbv0"), (b, "csbv1")):
        robot = ns.removeprefix(VETH_PREFIX)
        netns.ip("-n", ns, "addr", "add", f"{plan.address(robot)}/24", "dev", device)
        netns.ip("-n", ns, "link", "set", "dev", device, "up")
        netns.ip("-n", ns, "link", "set", "dev", "lo", "up")
    return a, b, str(plan.address("b"))


def report(quick: bool) -> str:
    """The IP-mode rows, or the reason they cannot be measured here."""
    if os.geteuid() != 0:
        return "bench --ip-mode: needs root (network namespaces and TUN devices)"
    pings, datagrams = (100, 2000) if quick else (1000, 20000)
    os.environ["COMMSERVER_CLOCK"] = "0.01"  # IP mode's setting (docs/ip-mode.md)
    server = launch_commserver("asyncio", name="commserver")
    up: subprocess.Popen[bytes] | None = None
    try:
        asyncio.run(wait_listening(server.robot_port))
        with tempfile.TemporaryDirectory() as run_dir:
            up = spawn(
                [sys.executable, "-m", "commserver", "net", "up", "--robots", "r1,r2",
                 "--subnet", BRIDGE_SUBNET, "--prefix", BRIDGE_PREFIX, "--run-dir", run_dir,
                 "--port", str(server.robot_port)],
                stdout=subprocess.PIPE,
            )  # fmt: skip
            assert up.stdout is not None
            if b"ready" not in up.stdout.readline():
                return "bench --ip-mode: net up did not start"
            a, b, veth_address = _veth_pair()
            r1, r2 = BRIDGE_PREFIX + "r1", BRIDGE_PREFIX + "r2"
            bridge_address = BRIDGE_SUBNET.replace(".0/24", ".2")
            rtt = {
                "bridge": _ping_ms(r1, bridge_address, pings),
                "veth": _ping_ms(a, veth_address, pings),
            }
            pps = {
                "bridge": _packets_per_second(r1, r2, bridge_address, datagrams),
                "veth": _packets_per_second(a, b, veth_address, datagrams),
            }
    finally:
        if up is not None:
            reap(up, 10)
            if up.stdout is not None:
                up.stdout.close()
        netns.remove(BRIDGE_PREFIX)
        netns.remove(VETH_PREFIX)
        server.stop()
    added = (rtt["bridge"] - rtt["veth"]) / 2
    return "\n".join(
        [
            f"IP mode, one pair, delay 0, --clock 0.01 ({pings} pings; {datagrams} 64-byte "
            "datagrams from an unpaced sender to a Python receiver)",
            f"{'':34}{'bridge':>12}{'veth':>12}",
            f"{'ping round trip avg (ms)':34}{rtt['bridge']:12.3f}{rtt['veth']:12.3f}",
            f"{'added latency per packet (ms)':34}{added:12.3f}",
            f"{'UDP datagrams received':34}{pps['bridge'][0]:12d}{pps['veth'][0]:12d}",
            f"{'UDP datagrams/s while received':34}{pps['bridge'][1]:12.0f}{pps['veth'][1]:12.0f}",
        ]
    )
