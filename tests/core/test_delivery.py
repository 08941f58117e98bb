"""Delivery timing, queues, resume, multicast and accounting of the core."""

from __future__ import annotations

import pytest

from commserver.core import BROADCAST_ADDRESS, CommSystem, Kind, Reason
from commserver.exceptions import InvalidArgumentError, TickNotIncreasingError
from tests.core.invariants import identities


def test_delay_zero_is_deliverable_in_the_same_tick(system: CommSystem) -> None:
    system.register("a", 3)
    system.register("b", 3)
    result = system.send("a", Kind.P2P, "b", "now")
    assert result.due_now == ["b"]


def test_skipped_ticks_still_deliver_copies_due_in_between(system: CommSystem) -> None:
    system.register("a", 3)
    system.register("b", 3)
    system.set_delay(2)
    system.send("a", Kind.P2P, "b", "x")
    assert system.advance(10) == ["b"]
    assert [c.received_tick for c in system.take_due("b")] == [2]


def test_queue_orders_by_received_tick_then_arrival(system: CommSystem) -> None:
    for name in ("a", "b", "c"):
        system.register(name, 3)
    system.set_robot_delay("a", "c", 3)
    system.send("a", Kind.P2P, "c", "slow")
    system.send("b", Kind.P2P, "c", "fast-1")
    system.send("b", Kind.P2P, "c", "fast-2")
    system.advance(3)
    assert [c.message.content for c in system.take_due("c")] == ["fast-1", "fast-2", "slow"]


def test_advance_must_be_strictly_increasing_and_changes_nothing(system: CommSystem) -> None:
    system.advance(4)
    with pytest.raises(TickNotIncreasingError, match="4"):
        system.advance(4)
    assert system.tick == 4


def test_disconnected_robot_keeps_copies_until_it_resumes(system: CommSystem) -> None:
    system.register("a", 3)
    system.register("b", 3)
    system.disconnect("b")
    system.send("a", Kind.P2P, "b", "while away")
    assert (system.due_robots(), system.take_due("b")) == ([], [])
    assert system.register("b", 1) is True
    assert [c.message.content for c in system.take_due("b")] == []  # p2p needs p2p: purged
    assert system.stats.dropped[Reason.NO_CAPABILITY] == 1


def test_resume_with_same_capabilities_delivers_pending(system: CommSystem) -> None:
    system.register("a", 3)
    system.register("b", 3)
    system.disconnect("b")
    system.send("a", Kind.P2P, "b", "while away")
    system.register("b", 3)
    assert [c.message.content for c in system.take_due("b")] == ["while away"]


def test_receive_link_toggled_while_in_flight_drops_the_copy(system: CommSystem) -> None:
    system.register("a", 3)
    system.register("b", 3)
    system.set_delay(5)
    system.send("a", Kind.P2P, "b", "x")
    system.shutdown_receive_link("b")
    system.startup_receive_link("b")
    system.advance(5)
    assert (system.take_due("b"), system.stats.dropped[Reason.RECEIVE_LINK_DOWN]) == ([], 1)


def test_queue_full_drops_and_counts(system: CommSystem) -> None:
    small = CommSystem(queue_limit=2)
    small.register("a", 3)
    small.register("b", 3)
    outcomes = [small.send("a", Kind.P2P, "b", i).dropped for i in range(3)]
    assert outcomes == [{}, {}, {Reason.QUEUE_FULL: 1}]


def test_multicast_reaches_members_but_not_the_sender(system: CommSystem) -> None:
    for name in ("a", "b", "c", "d"):
        system.register(name, 7)
    for name in ("a", "b", "c"):
        system.add_to_group("team", name)
    result = system.send("a", Kind.MULTICAST, "team", "go")
    assert sorted(result.queued) == ["b", "c"]


def test_multicast_sender_need_not_be_a_member(system: CommSystem) -> None:
    for name in ("a", "b"):
        system.register(name, 7)
    system.add_to_group("team", "b")
    assert system.send("a", Kind.MULTICAST, "team", "go").queued == ["b"]


def test_group_is_gone_when_empty(system: CommSystem) -> None:
    system.register("a", 7)
    system.add_to_group("team", "a")
    system.remove_from_group("team", "a")
    assert system.list_groups() == {}


@pytest.mark.parametrize(
    ("setup", "reason"),
    [
        (lambda s: s.shutdown_all_links(), Reason.SYSTEM_LINK_DOWN),
        (lambda s: s.shutdown_send_link("a"), Reason.SEND_LINK_DOWN),
        (lambda s: s.disable_p2p("a"), Reason.NO_CAPABILITY),
    ],
)
def test_sender_side_rejections_are_counted(system: CommSystem, setup, reason: Reason) -> None:  # type: ignore[no-untyped-def]
    system.register("a", 3)
    system.register("b", 3)
    setup(system)
    assert system.send("a", Kind.P2P, "b", "x").rejected is reason
    assert system.stats.rejected[reason] == 1


def test_p2p_to_unknown_and_to_self_are_rejected(system: CommSystem) -> None:
    system.register("a", 3)
    assert [system.send("a", Kind.P2P, to, "x").rejected for to in ("zz", "a")] == [
        Reason.UNKNOWN_RECEIVER,
        Reason.SELF_ADDRESS,
    ]


def test_range_with_unknown_distance_is_out_of_range(system: CommSystem) -> None:
    system.register("a", 3)
    system.register("b", 3)
    system.set_range(100)
    assert system.send("a", Kind.BROADCAST, BROADCAST_ADDRESS, "x").dropped == {
        Reason.OUT_OF_RANGE: 1
    }


def test_explicit_distance_overrides_positions(system: CommSystem) -> None:
    system.update_geometry(distances=[["a", "b", 50]], positions={"a": [0, 0], "b": [1, 0]})
    assert system.geometry.distance("b", "a") == 50


def test_geometry_update_is_all_or_nothing(system: CommSystem) -> None:
    with pytest.raises(InvalidArgumentError, match="positions"):
        system.update_geometry(positions={"a": [0, 0], "b": [float("nan"), 0]})
    assert system.geometry.position("a") is None


def test_removed_robot_pending_copies_are_counted(system: CommSystem) -> None:
    system.register("a", 3)
    system.register("b", 3)
    system.send("a", Kind.P2P, "b", "x")
    system.remove_robot("b")
    ok, snapshot = identities(system)
    assert (ok, snapshot["copies"]) == (
        True,
        {"created": 1, "delivered": 0, "pending": 0, "dropped": {"removed": 1}},
    )


@pytest.mark.parametrize("bad", [[10**400, 0], [0.0, float("inf")], [True, 0], ["1", 2], [1]])
def test_bad_positions_are_refused_by_name(system: CommSystem, bad: list[object]) -> None:
    with pytest.raises(InvalidArgumentError, match=r"positions\.r1"):
        system.update_geometry(positions={"r1": bad})


def test_integer_and_3d_positions_are_accepted(system: CommSystem) -> None:
    system.update_geometry(positions={"a": [3, 4], "b": [0.0, 0.0, 0.0]})
    assert system.geometry.distance("a", "b") == 5.0


def test_effective_parameters_follow_the_user_manual(system: CommSystem) -> None:
    system.register("a", 3)
    system.register("b", 3)
    system.set_delay(2)
    system.set_delivery_prob(30)
    system.set_robot_delay("b", "a", 3)
    system.set_robot_delivery_prob("a", "b", 70)
    assert (system.effective_delay("a", "b"), system.effective_probability("b", "a")) == (5, 50.0)


def test_effective_probability_is_100_when_nothing_is_set(system: CommSystem) -> None:
    system.register("a", 3)
    system.register("b", 3)
    assert system.effective_probability("a", "b") == 100.0
