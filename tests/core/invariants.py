"""The ten OCL invariants of the thesis's Chapter 6 §3.3, checked on a live CommSystem."""

from __future__ import annotations

from commserver.core import BROADCAST_ADDRESS, CommSystem, Kind


def violations(system: CommSystem) -> list[str]:
    """Every invariant that does not hold, as a readable line (empty when all hold)."""
    found: list[str] = []
    records = list(system.records())
    by_name = {r.name: r for r in records}
    names = [r.name for r in records]
    if len(names) != len(set(names)):
        found.append("UniqueName: two records share a name")
    for r in records:
        copies = list(r.queue)
        ticks = r.queue.received_ticks()
        if ticks != sorted(ticks):
            found.append(f"priorityQueue: {r.name}'s queue is out of order {ticks}")
        if copies and not r.receive_link:
            found.append(f"receiveAbility: {r.name} holds copies with its receive link down")
        if copies and not system.system.link_enabled:
            found.append("allLinkShutdown: copies queued while all links are down")
        for c in copies:
            found.extend(_copy_violations(system, by_name, r.name, c))
    return found


def _copy_violations(system: CommSystem, by_name: dict, owner: str, c) -> list[str]:  # type: ignore[type-arg, no-untyped-def]
    found = []
    sender = by_name.get(c.sender)
    if c.received_tick < c.sent_tick:
        found.append(f"rightTime: copy for {owner} received {c.received_tick} < sent {c.sent_tick}")
    if c.sender == owner:
        found.append(f"sendToYourself: {owner} holds its own message")
    right_to = {Kind.P2P: owner, Kind.BROADCAST: BROADCAST_ADDRESS}.get(c.kind)
    in_group = c.kind is Kind.MULTICAST and c.receiver == owner
    if (
        c.receiver != owner
        or (right_to is not None and c.message.to != right_to)
        or (c.kind is Kind.MULTICAST and not in_group)
    ):
        found.append(f"rightQueue: {owner} holds a copy addressed to {c.message.to}")
    if not by_name[owner].can(c.kind.capability):
        found.append(f"{c.kind}Ability2: {owner} holds a {c.kind} copy without the capability")
    if sender is not None and not sender.can(c.kind.capability):
        found.append(f"{c.kind}Ability1: {c.sender}'s {c.kind} copy queued without capability")
    if sender is not None and not sender.send_link:
        found.append(f"sendAbility: {c.sender}'s copy queued with its send link down")
    return found


def identities(system: CommSystem) -> tuple[bool, dict[str, object]]:
    """Both accounting identities, recomputed from the stats snapshot and the queues."""
    snap = system.snapshot_stats()
    m, c = snap["messages"], snap["copies"]
    assert isinstance(m, dict)
    assert isinstance(c, dict)
    pending_in_queues = sum(len(r.queue) for r in system.records())
    in_transmit = sum(len(r.queue) for r in system.medium.robots.values())
    ok = (
        m["accepted"] == m["fanned_out"] + sum(m["rejected"].values()) + m.get("transmitting", 0)
        and c["created"] == c["delivered"] + c["pending"] + sum(c["dropped"].values())
        and c["pending"] == pending_in_queues
        and m.get("transmitting", 0) == in_transmit
    )
    return ok, snap
