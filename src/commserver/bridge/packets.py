"""Where an IP packet read off a robot's TUN goes on the radio (sans I/O: bytes in,
a route out).

The rule (docs/ip-mode.md): a unicast destination is point-to-point to the robot that
owns the address; the subnet's broadcast address, 255.255.255.255, 224.0.0.1 and
ff02::1 (all hosts) are broadcast; any other IPv4 or IPv6 multicast destination is
multicast to the group named after the address (``group_name``).  IGMP and MLD
membership reports are not sent on the radio: they are read as joins and leaves of
those groups (``membership``).
"""

from __future__ import annotations

import ipaddress
from dataclasses import dataclass, field
from typing import Literal

IPV4_LIMITED_BROADCAST = ipaddress.IPv4Address("255.255.255.255")
ALL_HOSTS = (ipaddress.IPv4Address("224.0.0.1"), ipaddress.IPv6Address("ff02::1"))
PROTO_IGMP = 2
PROTO_ICMPV6 = 58
IPV6_HOP_BY_HOP = 0
MLD_REPORT_V1, MLD_DONE_V1, MLD_REPORT_V2 = 131, 132, 143
IGMP_REPORT_V1, IGMP_REPORT_V2, IGMP_LEAVE_V2, IGMP_REPORT_V3 = 0x12, 0x16, 0x17, 0x22
# IGMPv3/MLDv2 group record types: after these the host is a member (EXCLUDE mode, or
# INCLUDE with sources), or is not (CHANGE_TO_INCLUDE with no source).
MODE_IS_INCLUDE, MODE_IS_EXCLUDE, TO_INCLUDE, TO_EXCLUDE, ALLOW, BLOCK = 1, 2, 3, 4, 5, 6

Address = ipaddress.IPv4Address | ipaddress.IPv6Address
Kind = Literal["p2p", "broadcast", "multicast", "membership", "drop"]


@dataclass(frozen=True, slots=True)
class Route:
    """What to do with one packet: ``target`` is the receiver (p2p), the group
    (multicast) or the reason (drop); ``joins``/``leaves`` are group names (membership)."""

    kind: Kind
    target: str = ""
    joins: tuple[str, ...] = ()
    leaves: tuple[str, ...] = ()


@dataclass(frozen=True, slots=True)
class Addressing:
    """The subnet and which robot owns which address."""

    network: ipaddress.IPv4Network
    owners: dict[ipaddress.IPv4Address, str] = field(default_factory=dict)


def group_name(address: Address) -> str:
    """The commserver group for a multicast address: ``mc-239.255.0.1`` or
    ``mc6-ff02--fb`` (a group name takes ``A-Z a-z 0-9 _ . -`` only, so ':' -> '-')."""
    if address.version == 4:
        return f"mc-{address}"
    return "mc6-" + str(address).replace(":", "-")


def route(packet: bytes, addressing: Addressing) -> Route:
    """The route of one packet read off a TUN (``IFF_NO_PI``: the packet starts with
    its IP header)."""
    if not packet:
        return Route("drop", "not_ip")
    version = packet[0] >> 4
    if version == 4 and len(packet) >= 20:
        return _route_v4(packet, addressing)
    if version == 6 and len(packet) >= 40:
        return _route_v6(packet)
    return Route("drop", "not_ip")


def _route_v4(packet: bytes, addressing: Addressing) -> Route:
    destination = ipaddress.IPv4Address(packet[16:20])
    if packet[9] == PROTO_IGMP:
        header = (packet[0] & 0x0F) * 4
        return _igmp(packet[header:])
    if destination == IPV4_LIMITED_BROADCAST or destination == addressing.network.broadcast_address:
        return Route("broadcast")
    if destination.is_multicast:
        return (
            Route("broadcast")
            if destination in ALL_HOSTS
            else Route("multicast", group_name(destination))
        )
    owner = addressing.owners.get(destination)
    return Route("p2p", owner) if owner is not None else Route("drop", "no_owner")


def _route_v6(packet: bytes) -> Route:
    destination = ipaddress.IPv6Address(packet[24:40])
    next_header, offset = packet[6], 40
    if next_header == IPV6_HOP_BY_HOP and len(packet) >= offset + 8:
        # MLD reports come after a hop-by-hop header (the router alert option).
        next_header, offset = packet[offset], offset + (packet[offset + 1] + 1) * 8
    is_icmpv6 = next_header == PROTO_ICMPV6 and len(packet) > offset
    if is_icmpv6 and packet[offset] in (MLD_REPORT_V1, MLD_DONE_V1, MLD_REPORT_V2):
        return _mld(packet[offset:])
    if destination.is_multicast:
        return (
            Route("broadcast")
            if destination in ALL_HOSTS
            else Route("multicast", group_name(destination))
        )
    return Route("drop", "ipv6_unicast")


def _igmp(message: bytes) -> Route:
    if len(message) < 8:
        return Route("drop", "bad_igmp")
    kind = message[0]
    if kind in (IGMP_REPORT_V1, IGMP_REPORT_V2, IGMP_LEAVE_V2):
        group = ipaddress.IPv4Address(message[4:8])
        if group in ALL_HOSTS:
            return Route("membership")
        named = (group_name(group),)
        return (
            Route("membership", leaves=named)
            if kind == IGMP_LEAVE_V2
            else Route("membership", joins=named)
        )
    if kind == IGMP_REPORT_V3:
        return _records(message, 8, int.from_bytes(message[6:8], "big"), 4)
    return Route("drop", "igmp_query")


def _mld(message: bytes) -> Route:
    kind = message[0]
    if kind in (MLD_REPORT_V1, MLD_DONE_V1):
        if len(message) < 24:
            return Route("drop", "bad_mld")
        named = (group_name(ipaddress.IPv6Address(message[8:24])),)
        return (
            Route("membership", leaves=named)
            if kind == MLD_DONE_V1
            else Route("membership", joins=named)
        )
    return _records(message, 8, int.from_bytes(message[6:8], "big"), 16)


def _records(message: bytes, offset: int, count: int, size: int) -> Route:
    """IGMPv3 (``size`` 4) or MLDv2 (16) group records: which groups the host is now in."""
    joins: list[str] = []
    leaves: list[str] = []
    for _ in range(count):
        if len(message) < offset + 4 + size:
            return Route("drop", "bad_report")
        record, aux_words = message[offset], message[offset + 1]
        sources = int.from_bytes(message[offset + 2 : offset + 4], "big")
        raw = message[offset + 4 : offset + 4 + size]
        group = ipaddress.IPv4Address(raw) if size == 4 else ipaddress.IPv6Address(raw)
        if group not in ALL_HOSTS and record != BLOCK:  # BLOCK narrows a source list
            member = record in (MODE_IS_EXCLUDE, TO_EXCLUDE) or sources > 0
            (joins if member else leaves).append(group_name(group))
        offset += 4 + size + sources * size + aux_words * 4
    return Route("membership", joins=tuple(joins), leaves=tuple(leaves))
