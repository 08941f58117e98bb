"""IP mode's plan: robots, their addresses, the MTU and the names of what is created
(sans I/O: the checks that keep traffic inside the namespaces are here, tested alone).

Safety rules (docs/ip-mode.md): the subnet is a private IPv4 /16 to /24 (RFC 1918), it
must not overlap any network of the host (its interfaces' addresses and its routes),
and every address comes from it.
Namespaces are ``<prefix><robot>`` and TUN devices ``<prefix><index>`` until moved into
their namespace (renamed ``tun0`` there), so ``net down`` finds what a crashed run left.
"""

from __future__ import annotations

import ipaddress
import re
from collections.abc import Iterable, Sequence
from dataclasses import dataclass

from commserver.protocol.codec import pack
from commserver.protocol.robot import max_content_bytes

from .packets import Addressing

DEFAULT_PREFIX = "csn-"
DEFAULT_SUBNET = "10.213.0.0/24"
TUN_NAME = "tun0"  # the interface's name inside each namespace
MAX_IP_PACKET = 65535  # an IPv4 total length, and the largest TUN MTU
MIN_MTU = 576  # IPv4's minimum reassembly size: below it ordinary stacks misbehave
PRIVATE = tuple(ipaddress.IPv4Network(n) for n in ("10.0.0.0/8", "172.16.0.0/12", "192.168.0.0/16"))
PREFIX_RULE = re.compile(r"[a-z][a-z0-9-]{0,5}")
ROBOT_RULE = re.compile(r"[A-Za-z0-9_.-]{1,64}")


class PlanError(ValueError):
    """A net configuration that is refused, with the sentence saying why."""


@dataclass(frozen=True, slots=True)
class NetPlan:
    """What ``net up`` creates."""

    robots: tuple[str, ...]
    network: ipaddress.IPv4Network
    mtu: int
    prefix: str = DEFAULT_PREFIX

    def address(self, robot: str) -> ipaddress.IPv4Address:
        """Robot i (in the given order) has the subnet's host i + 1."""
        return self.network.network_address + 1 + self.robots.index(robot)

    def namespace(self, robot: str) -> str:
        return self.prefix + robot

    def device(self, robot: str) -> str:
        """The TUN device's name before it moves into its namespace (15 characters at most)."""
        return f"{self.prefix}{self.robots.index(robot)}"

    def addressing(self) -> Addressing:
        return Addressing(self.network, {self.address(r): r for r in self.robots})


def send_overhead(max_name_length: int = 64) -> int:
    """Bytes a ``send`` frame adds around a packet: the map, the longest name and a bin16
    header (the 4-byte frame length is outside ``max_frame_bytes``)."""
    empty = pack({"type": "send", "to": "x" * max_name_length, "content": b""})
    # An MTU is 576 to 65535 bytes: its content's header is bin16's 3 bytes, not bin8's 2.
    return len(empty) + 1


def largest_mtu(max_frame_bytes: int) -> int:
    """The MTU a server accepting ``max_frame_bytes`` frames can carry whole: a send
    frame must fit it, a deliver frame the server-to-client limit, and an IP packet 64 KiB."""
    return min(
        MAX_IP_PACKET,
        max_frame_bytes - send_overhead(),
        max_content_bytes(64) - 3,  # bin16's header
    )


def make_plan(
    robots: Sequence[str],
    subnet: str = DEFAULT_SUBNET,
    *,
    max_frame_bytes: int = 1 << 20,
    mtu: int | None = None,
    prefix: str = DEFAULT_PREFIX,
    host_networks: Iterable[ipaddress.IPv4Network | ipaddress.IPv6Network] = (),
) -> NetPlan:
    """Check a configuration against the safety rules and return its plan."""
    if not PREFIX_RULE.fullmatch(prefix):
        raise PlanError(f"prefix {prefix!r}: 1-6 characters of a-z 0-9 -, starting with a letter")
    names = tuple(robots)
    if not names:
        raise PlanError("robots: name at least one robot")
    for name in names:
        if not ROBOT_RULE.fullmatch(name) or name == "broadcast":
            raise PlanError(f"robot name {name!r}: 1-64 characters of A-Z a-z 0-9 _ . -")
    if len(set(names)) != len(names):
        raise PlanError("robots: a name is given twice")
    network = _private_network(subnet)
    if len(names) > network.num_addresses - 2:
        raise PlanError(
            f"subnet {network} has {network.num_addresses - 2} addresses for {len(names)} robots"
        )
    for other in host_networks:
        if other.version == 4 and network.overlaps(other):
            raise PlanError(
                f"subnet {network} overlaps {other}, a network of the host "
                "(an interface or a route): choose another"
            )
    limit = largest_mtu(max_frame_bytes)
    if limit < MIN_MTU:
        raise PlanError(
            f"max_frame_bytes {max_frame_bytes} leaves an MTU of {limit}, below {MIN_MTU}"
        )
    if mtu is not None and not MIN_MTU <= mtu <= limit:
        raise PlanError(
            f"mtu {mtu}: between {MIN_MTU} and {limit} (max_frame_bytes {max_frame_bytes})"
        )
    return NetPlan(names, network, mtu if mtu is not None else limit, prefix)


def _private_network(subnet: str) -> ipaddress.IPv4Network:
    try:
        network = ipaddress.ip_network(subnet)
    except ValueError as exc:
        raise PlanError(f"subnet {subnet!r}: {exc}") from None
    if not isinstance(network, ipaddress.IPv4Network) or not 16 <= network.prefixlen <= 24:
        raise PlanError(f"subnet {subnet}: an IPv4 network of /16 to /24")
    if not any(network.subnet_of(private) for private in PRIVATE):
        raise PlanError(f"subnet {subnet}: not inside 10.0.0.0/8, 172.16.0.0/12 or 192.168.0.0/16")
    return network
