"""IP mode's safety checks and CLI refusals (no root needed), and, as root, that
``net down`` cleans what a killed ``net up`` left and is idempotent."""

from __future__ import annotations

import ipaddress
import signal
import subprocess
from pathlib import Path

import pytest

from commserver.bridge.plan import PlanError, largest_mtu, make_plan, send_overhead
from commserver.cli import main
from commserver.protocol.codec import pack
from commserver.tools.process import ServerProcess
from tests.bridge.conftest import SUBNET, commserver, net_down, netns_unavailable, read_line


def test_addresses_come_in_order_from_the_subnet() -> None:
    plan = make_plan(["a", "b", "c"], "192.168.77.0/24")
    assert [str(plan.address(r)) for r in plan.robots] == [
        "192.168.77.1",
        "192.168.77.2",
        "192.168.77.3",
    ]
    assert plan.namespace("b") == "csn-b"
    assert len(plan.device("c")) <= 15  # IFNAMSIZ - 1


@pytest.mark.parametrize(
    ("subnet", "why"),
    [
        ("8.8.8.0/24", "not inside 10.0.0.0/8"),
        ("10.0.0.0/8", "/16 to /24"),
        ("10.1.2.0/28", "/16 to /24"),
        ("fd00::/64", "IPv4"),
        ("10.1.2.3/24", "host bits"),
        ("nonsense", "does not appear to be"),
    ],
)
def test_a_subnet_outside_the_rules_is_refused(subnet: str, why: str) -> None:
    with pytest.raises(PlanError, match=why):
        make_plan(["a"], subnet)


def test_a_subnet_overlapping_a_host_interface_is_refused() -> None:
    with pytest.raises(PlanError, match=r"overlaps 10\.213\.0\.0/16, a network of the host"):
        make_plan(["a"], "10.213.7.0/24", host_networks=[ipaddress.ip_network("10.213.0.0/16")])
    make_plan(["a"], "10.213.7.0/24", host_networks=[ipaddress.ip_network("10.214.0.0/16")])


def test_bad_robots_and_prefixes_are_refused() -> None:
    for robots, why in (([], "at least one"), (["a", "a"], "twice"), (["bad name"], "robot name")):
        with pytest.raises(PlanError, match=why):
            make_plan(robots)
    with pytest.raises(PlanError, match="prefix"):
        make_plan(["a"], prefix="Bad_")
    with pytest.raises(PlanError, match="254 addresses for 300 robots"):
        make_plan([f"r{i}" for i in range(300)], "10.1.1.0/24")


def test_the_mtu_is_what_a_send_frame_of_max_frame_bytes_carries() -> None:
    assert largest_mtu(1 << 20) == 65535
    for limit in (700, 4000, 65535 + send_overhead()):
        mtu = largest_mtu(limit)
        frame = pack({"type": "send", "to": "n" * 64, "content": b"\0" * mtu})
        assert len(frame) == limit == mtu + send_overhead()
    with pytest.raises(PlanError, match="mtu 70000"):
        make_plan(["a"], mtu=70000)
    with pytest.raises(PlanError, match="below 576"):
        make_plan(["a"], max_frame_bytes=600)


def test_net_up_without_root_refuses_with_one_line(
    monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]
) -> None:
    monkeypatch.setattr("os.geteuid", lambda: 1000)
    assert main(["net", "up", "--robots", "r1"]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1
    assert "needs root" in err


def test_a_refused_config_is_one_line_and_creates_nothing(
    capsys: pytest.CaptureFixture[str],
) -> None:
    if reason := netns_unavailable():
        pytest.skip(reason)
    assert main(["net", "up", "--robots", "r1", "--subnet", "8.8.8.0/24", "--prefix", "tref-"]) == 2
    assert capsys.readouterr().err == (
        "commserver net up: subnet 8.8.8.0/24: "
        "not inside 10.0.0.0/8, 172.16.0.0/12 or 192.168.0.0/16\n"
    )
    assert (
        "tref-"
        not in subprocess.run(["ip", "netns", "list"], capture_output=True, text=True).stdout
    )


def test_net_down_cleans_what_a_killed_net_up_left(server: ServerProcess, tmp_path: Path) -> None:
    if reason := netns_unavailable():
        pytest.skip(reason)
    prefix, run_dir = "tkill-", tmp_path / "run"
    up = subprocess.Popen(
        commserver("net", "up", "--robots", "a,b", "--subnet", SUBNET, "--port",
                   str(server.ports["robot"]), "--prefix", prefix, "--run-dir", str(run_dir)),
        stdout=subprocess.PIPE, text=True,
    )  # fmt: skip
    try:
        read_line(up, "ready:")
        up.send_signal(signal.SIGKILL)  # a crash: no teardown ran
        up.wait()
        listed = subprocess.run(["ip", "netns", "list"], capture_output=True, text=True).stdout
        assert "tkill-a" in listed  # what the crash left ...
        assert "tkill-" not in subprocess.run(["ip", "link"], capture_output=True, text=True).stdout
        refused = subprocess.run(
            commserver("net", "up", "--robots", "a", "--subnet", SUBNET, "--prefix", prefix,
                       "--run-dir", str(run_dir)),
            capture_output=True, text=True,
        )  # fmt: skip
        assert refused.returncode == 2
        assert "net down --prefix tkill-" in refused.stderr
    finally:
        if up.stdout is not None:
            up.stdout.close()
        first = net_down(prefix, run_dir)
    assert first.returncode == 0, first.stderr
    assert "removed 2 namespace(s)" in first.stdout  # ... and what net down removed
    again = net_down(prefix, run_dir)  # idempotent
    assert (again.returncode, again.stdout.strip()) == (
        0,
        "commserver net down: removed 0 namespace(s)",
    )
    assert not (run_dir / "tkill.json").exists()
