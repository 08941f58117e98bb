"""The outcome feed: one typed record per decision, to every attached sink, in order."""

from __future__ import annotations

import pytest

from commserver.core import BROADCAST_ADDRESS, CommSystem, Kind, Reason
from commserver.core.outcomes import Delivered, Dropped, Outcome, OutcomeFeed, Queued, Rejected


@pytest.fixture
def system() -> CommSystem:
    s = CommSystem(seed=3)
    for name in ("a", "b", "c"):
        s.register(name, 7)
    s.update_geometry([["a", "b", 10.0], ["a", "c", 50.0]])
    return s


def test_no_sink_no_records_and_the_fast_path(system: CommSystem) -> None:
    assert not system.outcomes.active
    assert not system.radio.active


def test_each_decision_is_one_record(system: CommSystem) -> None:
    got: list[Outcome] = []
    system.attach_sink(got.append)
    system.set_radio_params("path_loss", {"kind": "log_distance"})
    system.set_radio_params("reception", {"sensitivity_dbm": -60})  # b at 10 m: -45 dBm
    system.set_delay(2)
    system.shutdown_send_link("c")
    system.send("c", Kind.P2P, "a", "no")
    system.send("a", Kind.BROADCAST, BROADCAST_ADDRESS, "hi")
    system.advance(2)
    system.take_due("b")
    assert got[0] == Rejected(0, "c", 0, Reason.SEND_LINK_DOWN)
    queued, dropped, delivered = got[1:]
    assert queued == Queued(0, "a", 0, "b", 0, 2)
    assert isinstance(dropped, Dropped)
    assert (dropped.receiver, dropped.reason, dropped.distance) == (
        "c",
        Reason.BELOW_SENSITIVITY,
        50.0,
    )
    assert dropped.rx_power_dbm == pytest.approx(20 - 40 - 25 * 1.69897, abs=1e-3)
    assert delivered == Delivered(2, "a", 0, "b", 2)


def test_a_loss_draw_is_in_the_dropped_record(system: CommSystem) -> None:
    got: list[Outcome] = []
    system.attach_sink(got.append)
    system.set_delivery_prob(0)
    system.send("a", Kind.P2P, "b", "x")
    (record,) = got
    assert isinstance(record, Dropped)
    assert record.reason is Reason.LOST
    assert record.draw is not None
    assert 0 <= record.draw < 1


def test_purged_copies_are_dropped_records_and_detach_stops_the_feed(system: CommSystem) -> None:
    got: list[Outcome] = []
    system.attach_sink(got.append)
    system.set_delay(5)
    system.send("a", Kind.P2P, "b", "x")
    system.shutdown_receive_link("b")
    assert got[-1] == Dropped(0, "a", 0, "b", Reason.RECEIVE_LINK_DOWN)
    system.detach_sink(got.append)
    system.send("a", Kind.P2P, "c", "y")
    assert len(got) == 2
    assert not system.outcomes.active


def test_sinks_see_records_in_the_order_attached() -> None:
    feed, seen = OutcomeFeed(), list[tuple[str, Outcome]]()
    feed.attach(lambda o: seen.append(("first", o)))
    feed.attach(lambda o: seen.append(("second", o)))
    record = Rejected(1, "a", 0, Reason.NO_CAPABILITY)
    feed.emit(record)
    assert seen == [("first", record), ("second", record)]
