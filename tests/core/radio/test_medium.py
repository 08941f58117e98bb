"""The medium's bandwidth, receive capacity and expiry, one test per row of the issue's
table: exact rules where the model is deterministic (no draw decides them)."""

from __future__ import annotations

import math
from fractions import Fraction

import pytest

from commserver.core import BROADCAST_ADDRESS, CommSystem, Kind, Reason
from commserver.core.outcomes import Outcome, Queued, Rejected
from commserver.core.radio.reception import content_bytes
from commserver.exceptions import InvalidArgumentError
from tests.core.invariants import identities, violations

NAMES = ["a", "b", "c", "d", "e"]


def medium(seed: int = 3) -> tuple[CommSystem, list[Outcome]]:
    """Five robots, no range; every outcome record kept."""
    system = CommSystem(seed=seed, queue_limit=100_000)
    for name in NAMES:
        system.register(name, 7)
    seen: list[Outcome] = []
    system.attach_sink(seen.append)
    return system, seen


def left_at(seen: list[Outcome], receiver: str = "b") -> dict[int, int]:
    """seq -> the tick its copy to ``receiver`` was queued due (delay 0: the tick it left)."""
    return {
        o.seq: o.received_tick for o in seen if isinstance(o, Queued) and o.receiver == receiver
    }


def check(system: CommSystem) -> None:
    ok, snap = identities(system)
    assert ok, snap
    assert violations(system) == []


@pytest.mark.parametrize(("length", "overhead", "rate"), [(10, 0, 80), (10, 5, 200), (31, 7, 97)])
def test_message_k_of_a_burst_leaves_at_the_ceiling_of_its_finish_time(
    length: int, overhead: int, rate: int
) -> None:
    system, seen = medium()
    params = {"tx_bits_per_tick": rate, "overhead_bytes": overhead}
    system.set_medium_params("bandwidth", params, "robot", "a")
    system.advance(4)  # t0 = 4
    content = "x" * (length - 1)  # msgpack: a 1-byte header + the characters
    assert content_bytes(content) == length
    for _ in range(40):
        system.send("a", Kind.P2P, "b", content)
    for tick in range(5, 150):  # 40 messages of at most 3.3 ticks each
        system.advance(tick)
        check(system)
    cost = Fraction(8 * (length + overhead), rate)
    expected = {k - 1: math.ceil(4 + k * cost) for k in range(1, 41)}
    assert left_at(seen) == expected


def test_throughput_levels_off_at_the_rate() -> None:
    """Offered load below R all gets through; above R, delivered bits per tick -> R.

    Each message is 96 bits (12 bytes); R = 1000 bits per tick.  Over T ticks at most
    R * T bits can have finished (f_i <= T for every message that left by T), and a
    saturated queue finishes all but the message on the air: >= R * (T - 1) - 96 bits.
    """
    rate, ticks, bits = 1000, 200, 8 * content_bytes("y" * 11)
    for offered_per_tick in (2, 5, 9, 10, 15, 40):
        system, _ = medium()
        system.set_medium_params("bandwidth", {"tx_bits_per_tick": rate, "queue_messages": 0})
        got = 0
        for tick in range(1, ticks + 1):
            for _ in range(offered_per_tick):
                system.send("a", Kind.P2P, "b", "y" * 11)
            system.advance(tick)
            got += len(system.take_due("b"))
        delivered = got * bits
        assert delivered <= rate * ticks
        offered = offered_per_tick * bits * (ticks - 1)  # the last tick's are still on air
        assert delivered >= min(offered, rate * (ticks - 1) - bits)
        check(system)


def test_a_broadcast_is_charged_once_not_once_per_receiver() -> None:
    system, seen = medium()
    size = content_bytes("hi")
    system.set_medium_params("bandwidth", {"tx_bits_per_tick": 8 * size})  # one per tick
    for _ in range(3):
        system.send("a", Kind.BROADCAST, BROADCAST_ADDRESS, "hi")
    for tick in range(1, 5):
        system.advance(tick)
    for receiver in "bcde":
        assert left_at(seen, receiver) == {0: 1, 1: 2, 2: 3}


def test_overflow_reject_new_refuses_the_newest_and_counts_tx_queue_full() -> None:
    system, seen = medium()
    system.set_medium_params("bandwidth", {"tx_bits_per_tick": 8, "queue_messages": 3})
    results = [system.send("a", Kind.P2P, "b", i) for i in range(10)]
    assert [r.rejected for r in results] == [None] * 3 + [Reason.TX_QUEUE_FULL] * 7
    assert system.get_tx_queue("a")["messages"] == 3
    system.advance(100)
    assert [c.message.content for c in system.take_due("b")] == [0, 1, 2]
    messages = system.snapshot_stats()["messages"]
    assert isinstance(messages, dict)
    assert messages["rejected"] == {"tx_queue_full": 7}
    assert system.get_robot("a")["medium"]["dropped"] == {"tx_queue_full": 7}  # type: ignore[index]
    assert sum(isinstance(o, Rejected) and o.reason is Reason.TX_QUEUE_FULL for o in seen) == 7
    check(system)


def test_overflow_drop_oldest_keeps_the_newest() -> None:
    system, _ = medium()
    params = {"tx_bits_per_tick": 8, "queue_messages": 3, "overflow": "drop_oldest"}
    system.set_medium_params("bandwidth", params)
    assert all(system.send("a", Kind.P2P, "b", i).rejected is None for i in range(10))
    check(system)
    system.advance(100)
    assert [c.message.content for c in system.take_due("b")] == [7, 8, 9]
    assert system.stats.rejected == {Reason.TX_QUEUE_FULL: 7}
    check(system)


def test_the_byte_bound_counts_content_and_overhead() -> None:
    system, _ = medium()
    size = content_bytes("abc") + 4
    params = {"tx_bits_per_tick": 1, "overhead_bytes": 4, "queue_bytes": 3 * size}
    system.set_medium_params("bandwidth", params)
    results = [system.send("a", Kind.P2P, "b", "abc").rejected for _ in range(5)]
    assert results == [None, None, None, Reason.TX_QUEUE_FULL, Reason.TX_QUEUE_FULL]
    assert system.get_tx_queue("a")["bytes"] == 3 * size


def test_per_tick_delivered_bits_never_exceed_the_receive_capacity() -> None:
    """Four senders each send 1-3 messages of different sizes a tick to e, whose
    capacity takes about half; admitted in (sender, seq) order, first fit."""
    system, seen = medium()
    capacity = 400
    system.set_medium_params("rx_capacity", {"rx_bits_per_tick": capacity}, "robot", "e")
    sizes: dict[tuple[str, int], int] = {}
    seqs = dict.fromkeys("abcd", 0)  # each sender's messages are numbered from 0
    for tick in range(1, 60):
        for index, sender in enumerate("abcd"):
            for k in range(1 + (tick + index) % 3):
                content = "z" * (5 + 7 * ((tick * k + index) % 4))
                system.send(sender, Kind.P2P, "e", content)
                sizes[(sender, seqs[sender])] = 8 * content_bytes(content)
                seqs[sender] += 1
        system.advance(tick)
        got = system.take_due("e")
        assert sum(sizes[(c.sender, c.message.seq)] for c in got) <= capacity
        assert all(c.received_tick == tick for c in got)
    dropped = system.snapshot_stats()["copies"]["dropped"]  # type: ignore[index]
    assert dropped["rx_overload"] > 50  # the cap did bite
    assert system.get_robot("e")["medium"]["lost"]["rx_overload"] == dropped["rx_overload"]  # type: ignore[index]
    check(system)
    assert seen


def test_receive_capacity_admits_in_sender_then_seq_order_first_fit() -> None:
    system, _ = medium()
    system.set_medium_params("rx_capacity", {"rx_bits_per_tick": 8 * 25}, "robot", "e")
    system.send("d", Kind.P2P, "e", "d" * 9)  # 10 bytes
    system.send("a", Kind.P2P, "e", "a" * 14)  # 15 bytes: a first, fits (15 of 25)
    system.send("b", Kind.P2P, "e", "b" * 14)  # 15: does not fit (30 > 25)
    system.send("c", Kind.P2P, "e", "c" * 9)  # 10: fits (25 of 25)
    system.advance(1)
    assert [c.sender for c in system.take_due("e")] == ["a", "c"]
    assert system.stats.dropped == {Reason.RX_OVERLOAD: 2}


def test_nothing_older_than_the_ttl_is_ever_delivered() -> None:
    """A slow sender's queue (1 message a tick, 3 sent a tick) and a receiver that is
    away for a while: every delivered copy is at most ttl ticks old."""
    system, _ = medium()
    ttl = 6
    system.set_medium_params("expiry", {"ttl_ticks": ttl})
    system.set_medium_params("bandwidth", {"tx_bits_per_tick": 8 * content_bytes(0)}, "robot", "a")
    ages: list[int] = []
    for tick in range(1, 80):
        for _ in range(3):
            system.send("a", Kind.P2P, "b", 0)
            system.send("c", Kind.P2P, "d", 0)
        if tick == 20:
            system.disconnect("d")
        if tick == 40:
            system.register("d", 7)
        system.advance(tick)
        for receiver in "bd":
            ages += [tick - c.sent_tick for c in system.take_due(receiver)]
        check(system)
    assert max(ages) == ttl  # copies get right up to the TTL, never past it
    assert system.stats.rejected[Reason.EXPIRED] > 0  # in a's transmit queue
    assert system.stats.dropped[Reason.EXPIRED] > 0  # at d while it was away


def test_a_copy_waiting_past_the_ttl_is_dropped_without_the_boundary() -> None:
    """Expiry alone (no bandwidth, capacity or contention): delivery stays immediate."""
    system, _ = medium()
    system.set_medium_params("expiry", {"ttl_ticks": 2}, "robot", "a")
    system.set_delay(5)
    result = system.send("a", Kind.P2P, "b", 0)
    assert result.queued == ["b"]  # fanned out at once: no transmit queue
    system.advance(3)
    assert system.stats.dropped == {Reason.EXPIRED: 1}
    system.advance(6)
    assert system.take_due("b") == []


def test_a_copys_ttl_is_fixed_when_sent_and_outlives_unsetting_it() -> None:
    """Found by the medium's reference model: with the TTL unset after a copy was
    queued, the copy waited past the TTL it was sent with (expiry only ran while some
    TTL was set), breaking "nothing waits past its TTL"."""
    system, _ = medium()
    system.set_medium_params("expiry", {"ttl_ticks": 2})
    system.set_delay(5)
    system.send("a", Kind.P2P, "b", 0)
    system.set_medium_params("expiry", {"ttl_ticks": None})
    system.advance(3)
    assert system.stats.dropped == {Reason.EXPIRED: 1}
    assert system.stats.pending == 0
    check(system)


def test_medium_values_are_checked_and_named() -> None:
    system, _ = medium()
    bad: list[tuple[str, dict[str, object], str]] = [
        ("bandwidth", {"tx_bits_per_tick": -1}, "params.tx_bits_per_tick"),
        ("bandwidth", {"tx_bits_per_tick": 1.5}, "params.tx_bits_per_tick"),
        ("bandwidth", {"overflow": "drop_newest"}, "params.overflow"),
        ("contention", {"model": "csma"}, "params.model"),
        ("contention", {"capture_margin_db": -3}, "params.capture_margin_db"),
        ("contention", {"half_duplex": 1}, "params.half_duplex"),
        ("expiry", {"ttl_ticks": -1}, "params.ttl_ticks"),
        ("expiry", {"lifetime": 3}, "params.lifetime"),
        ("medium", {}, "model"),
    ]
    for model, params, argument in bad:
        with pytest.raises(InvalidArgumentError) as caught:
            system.set_medium_params(model, params)
        assert caught.value.argument == argument
    with pytest.raises(InvalidArgumentError, match="per robot"):
        system.set_medium_params("contention", {"model": "collision"}, "robot", "a")
    with pytest.raises(InvalidArgumentError, match="system-wide or per robot"):
        system.set_medium_params("bandwidth", {"tx_bits_per_tick": 8}, "pair", "a", "b")
    assert system.medium.params.any_set() is False  # nothing was applied


def test_off_by_default_nothing_changes() -> None:
    system, _ = medium()
    result = system.send("a", Kind.P2P, "b", "x")
    assert result.due_now == ["b"]
    assert "transmitting" not in system.snapshot_stats()["messages"]  # type: ignore[operator]
    assert "medium" not in system.get_robot("a")


def test_a_profile_sets_the_medium_system_wide_and_per_robot() -> None:
    system, _ = medium()
    profile: dict[str, object] = {
        "contention": {"model": "collision"},
        "robot": [{"name": "a", "bandwidth": {"tx_bits_per_tick": 80}, "jitter": {"amount": 1}}],
    }
    system.load_radio_profile(profile)
    assert system.get_medium_params("contention") == {"model": "collision"}
    assert system.get_medium_params("bandwidth", "robot", "a") == {"tx_bits_per_tick": 80}
    assert system.get_radio_params("jitter", "robot", "a") == {"amount": 1.0}
    assert system.medium.boundary
    bad: dict[str, object] = {"robot": [{"name": "b", "expiry": {"ttl_ticks": -2}}]}
    with pytest.raises(InvalidArgumentError) as caught:
        system.load_radio_profile(bad)
    assert caught.value.argument == "radio.robot[0].expiry.ttl_ticks"
    assert system.get_medium_params("expiry", "robot", "b") == {}  # nothing applied


def test_reset_empties_the_transmit_queues_and_applies_the_profile_anew() -> None:
    system, _ = medium()
    system.load_radio_profile({"bandwidth": {"tx_bits_per_tick": 8}})
    system.set_medium_params("expiry", {"ttl_ticks": 3})
    for _ in range(5):
        system.send("a", Kind.P2P, "b", 0)
    system.reset()
    assert system.get_tx_queue("a")["messages"] == 0
    assert system.get_medium_params("bandwidth") == {"tx_bits_per_tick": 8}  # the profile
    assert system.get_medium_params("expiry") == {}  # an op's change is gone
    check(system)
    system.send("a", Kind.P2P, "b", 0)
    assert system.get_tx_queue("a")["messages"] == 1  # the profile's medium is on again
    check(system)


def test_a_queued_message_is_dropped_when_its_sender_loses_its_link_or_goes() -> None:
    system, seen = medium()
    system.set_medium_params("bandwidth", {"tx_bits_per_tick": 8 * content_bytes(0)})
    for _ in range(3):
        system.send("a", Kind.P2P, "b", 0)
        system.send("c", Kind.P2P, "b", 0)
    system.advance(1)  # one of each has left
    system.shutdown_send_link("a")
    system.remove_robot("c")
    check(system)
    for tick in range(2, 6):
        system.advance(tick)
    assert system.stats.rejected == {Reason.SEND_LINK_DOWN: 2, Reason.REMOVED: 2}
    rejected = [(o.sender, o.reason) for o in seen if isinstance(o, Rejected)]
    assert sorted(rejected) == sorted(
        [("a", Reason.SEND_LINK_DOWN)] * 2 + [("c", Reason.REMOVED)] * 2
    )
    check(system)
