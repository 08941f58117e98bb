"""The EventHub alone, over a bare core: subscribers, sampling, caps (no sockets)."""

from __future__ import annotations

from typing import Any

from commserver.core import CommSystem, Kind
from commserver.server import events
from commserver.server.events import EventHub
from commserver.server.subscription import subscribe_options


class Listener:
    """A subscriber that keeps what it is offered, or refuses once ``full``."""

    def __init__(self, full: bool = False, **options: Any) -> None:
        self.options = subscribe_options(options)
        self.full = full
        self.got: list[dict[str, Any]] = []
        self.told = 0
        self.reasons: list[str] = []

    def offer(self, event: dict[str, Any]) -> bool:
        if self.full:
            return False
        self.got.append(event)
        return True

    def dropped(self, reason: str = "slow_subscriber") -> None:
        self.told += 1
        self.reasons.append(reason)


def hub_with(*names: str) -> tuple[CommSystem, EventHub]:
    core = CommSystem(seed=3)
    for name in names:
        core.register(name, 7)
    return core, EventHub(core, seed=3)


def test_a_refusing_subscriber_is_dropped_once_and_the_others_go_on() -> None:
    core, hub = hub_with("a")
    slow, fine = Listener(), Listener()
    hub.subscribe(slow)
    hub.subscribe(fine)
    slow.full = True
    hub.control("set_delay", {"delay": 1}, "control")
    hub.control("set_delay", {"delay": 2}, "control")
    assert (slow.told, hub.dropped_subscribers, hub.subscribers) == (1, 1, [fine])
    assert [e["args"] for e in fine.got] == [{"delay": 1}, {"delay": 2}]
    assert core.tick == 0


def test_no_subscriber_means_inactive_hooks() -> None:
    _core, hub = hub_with("a")
    listener = Listener(detail=True)
    hub.subscribe(listener)
    assert (hub.active, hub.per_copy, hub.sample_limit) == (True, True, 200)
    hub.unsubscribe(listener)
    assert (hub.active, hub.per_copy, hub.sample_limit) == (False, False, 0)


def run_tick(core: CommSystem, hub: EventHub, sends: int) -> dict[str, Any]:
    for i in range(sends):
        result = core.send("a", Kind.P2P, "b", i)
        hub.sent("a", Kind.P2P, "b", result)
    core.advance(core.tick + 1)
    hub.delivered(core.take_due("b"))
    return hub.end_tick(core.tick)


def test_detail_keeps_a_uniform_sample_the_same_for_the_same_seed() -> None:
    picks = []
    for _ in range(2):
        core, hub = hub_with("a", "b")
        listener = Listener(detail=True, sample=5)
        hub.subscribe(listener)
        run_tick(core, hub, 100)
        tick = listener.got[-1]
        assert (tick["copies_total"], len(tick["copies"])) == (100, 5)
        picks.append(sorted(c["seq"] for c in tick["copies"]))
    assert picks[0] == picks[1]
    assert len(set(picks[0])) == 5


def test_each_subscriber_sees_only_what_it_asked_for() -> None:
    core, hub = hub_with("a", "b")
    core.update_geometry(positions={"a": [1.0, 2.0]})
    plain, full = Listener(positions=False), Listener(links=True, detail=True)
    hub.subscribe(plain)
    hub.subscribe(full)
    run_tick(core, hub, 1)
    assert {"positions", "links", "copies"} & set(plain.got[-1]) == set()
    assert full.got[-1]["positions"] == {"a": (1.0, 2.0)}  # a list once encoded
    assert full.got[-1]["links"] == [["a", "b", 1, 0]]


def test_links_are_capped_to_the_busiest(monkeypatch: Any) -> None:
    monkeypatch.setattr(events, "MAX_LINKS", 2)
    _core, hub = hub_with("a")
    hub.subscribe(Listener(links=True))
    for receiver, count in (("x", 1), ("y", 5), ("z", 3)):
        for seq in range(count):
            hub.copy_outcome("a", receiver, seq, "delivered")
    listener = hub.subscribers[0]
    hub.end_tick(1)
    assert isinstance(listener, Listener)
    assert listener.got[-1]["links"] == [["a", "y", 5, 0], ["a", "z", 3, 0]]


def test_summing_tick_summaries_gives_stats() -> None:
    core, hub = hub_with("a", "b")
    core.set_robot_delivery_prob("a", "b", 50)
    totals = {"delivered": 0, "lost": 0}
    for _ in range(20):
        tick = run_tick(core, hub, 10)
        totals["delivered"] += tick["delivered"]
        totals["lost"] += tick["dropped"].get("lost", 0)
    copies = core.snapshot_stats()["copies"]
    assert isinstance(copies, dict)
    assert totals == {"delivered": copies["delivered"], "lost": copies["dropped"]["lost"]}


def test_a_dropped_copy_record_carries_the_draw_that_decided_it() -> None:
    core, hub = hub_with("a", "b")
    core.set_robot_delivery_prob("a", "b", 0)
    listener = Listener(detail=True)
    hub.subscribe(listener)  # detail attaches the core's outcomes feed
    core.send("a", Kind.P2P, "b", "x")
    hub.end_tick(1)
    [record] = listener.got[-1]["copies"]
    assert {k: record[k] for k in ("sender", "receiver", "seq", "outcome")} == {
        "sender": "a",
        "receiver": "b",
        "seq": 0,
        "outcome": "lost",
    }
    assert 0 <= record["draw"] < 1  # the loss draw compared with the probability 0
    hub.unsubscribe(listener)
    assert (hub.feed, core.outcomes.active) == (False, False)  # detached again
