"""Contention: collisions (slotted ALOHA), capture, interference range, half-duplex."""

from __future__ import annotations

import math
import random

from commserver.core import BROADCAST_ADDRESS, CommSystem, Kind, Reason
from commserver.core.outcomes import Dropped, Outcome
from tests.core.invariants import identities, violations
from tests.core.radio.helpers import SIGMAS


def aloha(senders: int, q: float, ticks: int, seed: int) -> tuple[int, int]:
    """N senders each broadcast with probability q a tick (the test's own seeded draws);
    receiver r hears them all.  Returns (successes at r, ticks with exactly one sender)."""
    system = CommSystem(seed=seed, queue_limit=100_000)
    names = [f"s{i:02d}" for i in range(senders)]
    for name in [*names, "r"]:
        system.register(name, 7)
    system.set_medium_params("contention", {"model": "collision"})
    rng = random.Random(seed)
    successes = lone = 0
    for tick in range(1, ticks + 1):
        talking = [name for name in names if rng.random() < q]
        for name in talking:
            system.send(name, Kind.BROADCAST, BROADCAST_ADDRESS, tick)
        system.advance(tick)
        got = system.take_due("r")
        successes += len(got)
        lone += len(talking) == 1
    ok, snap = identities(system)
    assert ok, snap
    return successes, lone


def test_slotted_aloha_successes_per_tick_match_n_q_one_minus_q_to_the_n_minus_1() -> None:
    """Per tick a success is Bernoulli(p), p = N q (1 - q)^(N - 1); over T ticks the
    mean's standard error is sqrt(p (1 - p) / T): the bound is 4 of them (fixed seeds)."""
    ticks = 3000
    for senders, q in ((2, 0.3), (5, 0.2), (10, 0.1), (10, 0.3), (20, 0.05)):
        p = senders * q * (1 - q) ** (senders - 1)
        successes, lone = aloha(senders, q, ticks, seed=senders * 100 + int(q * 100))
        assert successes == lone  # exactly the ticks with one sender get through
        tolerance = SIGMAS * math.sqrt(p * (1 - p) / ticks)
        assert abs(successes / ticks - p) <= tolerance, (senders, q, successes / ticks, p)


def line(spacing: float, names: str = "abc") -> CommSystem:
    """Robots on a line, ``spacing`` apart, range 10, collisions on."""
    system = CommSystem(seed=5)
    positions: dict[str, object] = {}
    for index, name in enumerate(names):
        system.register(name, 7)
        positions[name] = [index * spacing, 0.0]
    system.update_geometry(positions=positions)
    system.set_range(10)
    system.set_medium_params("contention", {"model": "collision"})
    return system


def test_two_senders_heard_together_collide_and_one_alone_gets_through() -> None:
    system = line(5.0)  # a -- b -- c, 5 apart: b hears both
    system.send("a", Kind.P2P, "b", "from a")
    system.send("c", Kind.P2P, "b", "from c")
    system.advance(1)
    assert system.take_due("b") == []
    assert system.stats.dropped == {Reason.COLLISION: 2}
    system.send("a", Kind.P2P, "b", "alone")
    system.advance(2)
    assert [c.message.content for c in system.take_due("b")] == ["alone"]
    assert system.get_robot("b")["medium"]["lost"] == {"collision": 2}  # type: ignore[index]


def test_a_transmission_to_someone_else_still_interferes() -> None:
    system = line(5.0, "abcd")  # a 0, b 5, c 10, d 15
    system.send("a", Kind.P2P, "b", "for b")
    system.send("c", Kind.P2P, "d", "for d, heard at b")
    system.advance(1)
    assert system.take_due("b") == system.take_due("d") == []  # d hears a at 15 <= 20
    assert system.stats.dropped == {Reason.COLLISION: 2}


def test_beyond_the_interference_range_a_sender_is_not_heard() -> None:
    system = line(25.0)  # b is 25 from a and c; range 10, interference 2 x 10 = 20
    system.update_geometry([["a", "b", 8.0]])  # a in range of b, c at 25 is past 20
    system.send("a", Kind.P2P, "b", "near")
    system.send("c", Kind.BROADCAST, BROADCAST_ADDRESS, "far")
    system.advance(1)
    assert [c.message.content for c in system.take_due("b")] == ["near"]
    system.set_medium_params("contention", {"interference_range": 30.0}, "robot", "c")
    system.send("a", Kind.P2P, "b", "near")
    system.send("c", Kind.BROADCAST, BROADCAST_ADDRESS, "far")
    system.advance(2)
    assert system.take_due("b") == []  # now c reaches b's receiver


def test_several_messages_of_one_sender_in_a_tick_never_collide() -> None:
    system = line(5.0)
    for index in range(4):
        system.send("a", Kind.P2P, "b", index)
    system.advance(1)
    assert [c.message.content for c in system.take_due("b")] == [0, 1, 2, 3]


def test_capture_lets_the_strongest_through_when_it_beats_the_next_by_the_margin() -> None:
    """Path loss 40 + 20 log10(d): from 2 the power is 20 - 46.0 dBm, from 8 it is
    20 - 58.1 dBm: 12 dB apart.  A 6 dB margin captures, a 15 dB margin does not."""
    for margin, expected in ((6.0, ["near"]), (15.0, [])):
        system = line(5.0)
        system.set_radio_params("path_loss", {"kind": "log_distance", "exponent": 2.0})
        system.set_radio_params("reception", {"sensitivity_dbm": -200.0})
        system.update_geometry([["a", "b", 2.0], ["c", "b", 8.0]])
        system.set_medium_params("contention", {"capture_margin_db": margin}, "robot", "b")
        system.send("a", Kind.P2P, "b", "near")
        system.send("c", Kind.P2P, "b", "far")
        system.advance(1)
        assert [c.message.content for c in system.take_due("b")] == expected
        assert system.stats.dropped[Reason.COLLISION] == 2 - len(expected)


def test_half_duplex_a_robot_that_transmits_hears_nothing_that_tick() -> None:
    system = CommSystem(seed=2)
    for name in "ab":
        system.register(name, 7)
    system.set_medium_params("contention", {"half_duplex": True})  # model none: no collisions
    system.send("a", Kind.P2P, "b", "to b")
    system.send("b", Kind.P2P, "a", "to a")
    system.advance(1)
    assert system.take_due("a") == system.take_due("b") == []
    assert system.stats.dropped == {Reason.HALF_DUPLEX: 2}
    system.send("a", Kind.P2P, "b", "b listens")
    system.advance(2)
    assert [c.message.content for c in system.take_due("b")] == ["b listens"]
    ok, snap = identities(system)
    assert ok, snap
    assert violations(system) == []


def test_collisions_reach_the_outcome_feed_and_the_link_counters() -> None:
    system = line(5.0)
    system.set_link_stats(True)
    seen: list[Outcome] = []
    system.attach_sink(seen.append)
    system.send("a", Kind.P2P, "b", "from a")
    system.send("c", Kind.P2P, "b", "from c")
    system.advance(1)
    dropped = [(o.sender, o.receiver, o.reason, o.tick) for o in seen if isinstance(o, Dropped)]
    assert dropped == [("a", "b", Reason.COLLISION, 1), ("c", "b", Reason.COLLISION, 1)]
    rows = system.query_link_stats({"robot": "b"})["links"]
    assert rows == [
        {
            "sender": "a",
            "receiver": "b",
            "attempts": 1,
            "delivered": 0,
            "dropped": {"collision": 1},
        },
        {
            "sender": "c",
            "receiver": "b",
            "attempts": 1,
            "delivered": 0,
            "dropped": {"collision": 1},
        },
    ]
