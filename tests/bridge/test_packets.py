"""The route of a packet read off a TUN, and IGMP/MLD membership (no root needed)."""

from __future__ import annotations

import ipaddress
import struct

from hypothesis import given
from hypothesis import strategies as st

from commserver.bridge.packets import Addressing, Route, group_name, route

NETWORK = ipaddress.IPv4Network("10.213.7.0/24")
ADDRESSING = Addressing(NETWORK, {ipaddress.IPv4Address("10.213.7.2"): "r2"})


def ipv4(destination: str, protocol: int = 17, payload: bytes = b"\0" * 8) -> bytes:
    header = struct.pack(
        "!BBHHHBBH4s4s", 0x45, 0, 20 + len(payload), 0, 0, 64, protocol, 0,
        ipaddress.IPv4Address("10.213.7.1").packed, ipaddress.IPv4Address(destination).packed,
    )  # fmt: skip
    return header + payload


def ipv6(destination: str, next_header: int = 17, payload: bytes = b"\0" * 8) -> bytes:
    header = struct.pack("!IHBB", 6 << 28, len(payload), next_header, 1)
    return (
        header
        + ipaddress.IPv6Address("fe80::1").packed
        + ipaddress.IPv6Address(destination).packed
        + payload
    )


def igmpv3(*records: tuple[int, str, int]) -> bytes:
    body = b"".join(
        struct.pack("!BBH4s", kind, 0, sources, ipaddress.IPv4Address(group).packed)
        + b"\1\2\3\4" * sources
        for kind, group, sources in records
    )
    return ipv4("224.0.0.22", 2, struct.pack("!BBHHH", 0x22, 0, 0, 0, len(records)) + body)


def test_unicast_goes_to_the_owner_of_the_address() -> None:
    assert route(ipv4("10.213.7.2"), ADDRESSING) == Route("p2p", "r2")
    assert route(ipv4("10.213.7.9"), ADDRESSING) == Route("drop", "no_owner")


def test_broadcast_addresses_and_all_hosts_are_broadcast() -> None:
    for destination in ("10.213.7.255", "255.255.255.255", "224.0.0.1"):
        assert route(ipv4(destination), ADDRESSING) == Route("broadcast"), destination
    assert route(ipv6("ff02::1"), ADDRESSING) == Route("broadcast")


def test_multicast_goes_to_the_group_named_after_the_address() -> None:
    assert route(ipv4("239.255.0.1"), ADDRESSING) == Route("multicast", "mc-239.255.0.1")
    assert route(ipv6("ff02::fb"), ADDRESSING) == Route("multicast", "mc6-ff02--fb")
    assert group_name(ipaddress.IPv6Address("ff15::1:2")) == "mc6-ff15--1-2"


def test_ipv6_unicast_and_non_ip_are_dropped_with_a_reason() -> None:
    assert route(ipv6("fe80::2"), ADDRESSING) == Route("drop", "ipv6_unicast")
    assert route(b"", ADDRESSING) == Route("drop", "not_ip")
    assert route(b"\x45\0\0", ADDRESSING) == Route("drop", "not_ip")


def test_igmpv3_reports_are_joins_and_leaves() -> None:
    # What Linux sends: TO_EXCLUDE {} on join, TO_INCLUDE {} on leave.
    joined = route(
        igmpv3((4, "239.255.0.1", 0), (2, "239.1.1.1", 0), (5, "239.2.2.2", 1)), ADDRESSING
    )
    assert joined == Route("membership", joins=("mc-239.255.0.1", "mc-239.1.1.1", "mc-239.2.2.2"))
    assert route(igmpv3((3, "239.255.0.1", 0)), ADDRESSING) == Route(
        "membership", leaves=("mc-239.255.0.1",)
    )
    assert route(igmpv3((6, "239.255.0.1", 1)), ADDRESSING) == Route(
        "membership"
    )  # BLOCK: no change


def test_igmpv2_reports_and_leaves() -> None:
    def v2(kind: int, group: str) -> bytes:
        return ipv4(
            group, 2, struct.pack("!BBH4s", kind, 0, 0, ipaddress.IPv4Address(group).packed)
        )

    assert route(v2(0x16, "239.9.9.9"), ADDRESSING) == Route("membership", joins=("mc-239.9.9.9",))
    assert route(v2(0x17, "239.9.9.9"), ADDRESSING) == Route("membership", leaves=("mc-239.9.9.9",))
    assert route(v2(0x11, "224.0.0.1"), ADDRESSING) == Route("drop", "igmp_query")


def test_mldv2_report_after_a_hop_by_hop_header() -> None:
    hop_by_hop = bytes([58, 0, 5, 2, 0, 0, 1, 0])  # next header ICMPv6, router alert, padding
    record = struct.pack("!BBH", 4, 0, 0) + ipaddress.IPv6Address("ff02::fb").packed
    report = struct.pack("!BBHHH", 143, 0, 0, 0, 1) + record
    assert route(ipv6("ff02::16", 0, hop_by_hop + report), ADDRESSING) == Route(
        "membership", joins=("mc6-ff02--fb",)
    )


def test_a_truncated_report_is_dropped() -> None:
    cut = igmpv3((4, "239.255.0.1", 0))[:-2]
    assert route(cut, ADDRESSING) == Route("drop", "bad_report")


@given(st.binary(max_size=120))
def test_any_bytes_get_a_route_never_an_exception(packet: bytes) -> None:
    assert isinstance(route(packet, ADDRESSING), Route)


@given(st.binary(min_size=20, max_size=120), st.sampled_from([0x45, 0x46, 0x4F, 0x60]))
def test_any_ip_looking_bytes_get_a_route(rest: bytes, first: int) -> None:
    for protocol in (2, 0, 58, 17):
        packet = bytes([first]) + rest[:8] + bytes([protocol]) + rest[10:]
        assert isinstance(route(packet, ADDRESSING), Route)
