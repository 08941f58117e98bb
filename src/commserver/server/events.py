"""The live event source: what the radio did, per tick, to every subscriber at once.

One ``EventHub`` per world feeds the control endpoint's ``subscribe`` and the HTTP
``/api/events`` WebSocket (and so ``commserver watch`` and the web panel) of the panels
that joined that world: a subscriber sees its own world's ticks only, and every event
names its ``world``.  It never waits: a subscriber's ``offer`` either takes an event at
once or refuses it, and a subscriber that refuses (it stopped reading) is dropped from
the stream and told so, so a slow panel never slows a tick.

The per-tick summary is built from the core's counters (deltas since the last tick).
Per-copy ``detail`` records come from the core's outcomes feed (``core/outcomes.py``),
attached only while a subscriber asks for detail (the feed takes sends off their fast
path): every delivered and dropped copy, with the values that decided a drop.
Without detail, ``links`` come from the server's own hooks, ``sent`` (point-to-point
drops, whose receiver is the address) and ``delivered`` (copies handed out).  With no
subscriber, every hook is a single attribute test on ``active``.
"""

from __future__ import annotations

import random
import time
from collections import Counter, deque
from collections.abc import Iterable
from typing import Any

import structlog

from commserver.core import CommSystem, Copy, Kind
from commserver.core.outcomes import Delivered, Dropped, Outcome
from commserver.core.records import RobotRecord
from commserver.core.stats import Stats
from commserver.core.types import SendResult
from commserver.server.subscription import OPTION_KEYS, Subscriber, wanted

log = structlog.get_logger("commserver")
MAX_MESSAGES = 200  # sent messages listed per tick (for the panel's flashes), sampled beyond
MAX_LINKS = 2000  # links listed per tick, the busiest first
MAX_ROBOTS_ROW = 10_000  # robots listed per tick (every robot the server may hold)
RATE_WINDOW = 5.0  # seconds of ticks the tick rate is measured over


class TickWindow:
    """What happened since the last tick: messages, copies, links, per-copy records."""

    def __init__(self) -> None:
        self.messages: list[list[Any]] = []
        self.message_count = 0
        self.links: Counter[tuple[str, str, bool]] = Counter()  # (sender, receiver, delivered)
        self.robot_drops: Counter[str] = Counter()  # copies a sender's messages lost
        self.copies: list[dict[str, Any]] = []
        self.copy_count = 0


class EventHub:
    """Subscribers, and the per-tick window the hooks fill while any are subscribed."""

    def __init__(self, core: CommSystem, seed: int = 0, world: str = "default") -> None:
        self.core, self.world = core, world
        self.subscribers: list[Subscriber] = []
        self.active = False  # any subscriber: the hooks' one test
        self.per_copy = False  # a subscriber wants links or detail: follow every copy
        self.sample_limit = 0  # copy records kept per tick (the largest ``sample`` asked)
        self.feed = False  # True once the core's outcomes feed reports every copy
        self.dropped_subscribers = 0
        self.published = 0
        # Which records a sampled tick keeps; made at the first subscribe (draws happen
        # only while subscribed, so the sequence is the same) so an idle world, of
        # thousands, does not hold a Mersenne Twister's 2.5 KB state.
        self._seed = seed
        self._sampler: random.Random | None = None
        self._window = TickWindow()
        self._stats: Stats = core.stats  # the counters ``_last`` was taken from
        self._last = self._counters()
        # Per registered robot at the last published tick: its record (a name registered
        # again is a new record, counting from zero) and its sent and received counts.
        self._robot_last: dict[str, tuple[RobotRecord, int, int]] = {}
        self._started = time.monotonic()
        self._tick_times: deque[float] = deque()

    # --- subscribers -------------------------------------------------------------
    def subscribe(self, subscriber: Subscriber) -> None:
        """Start sending events to ``subscriber`` (twice is once)."""
        if not self.subscribers:  # the rows count from now: none was kept while idle
            self._robot_last = _robot_counts(self.core.records())
        if subscriber not in self.subscribers:
            self.subscribers.append(subscriber)
        if self._sampler is None:
            self._sampler = random.Random(self._seed)
        self._wanted_changed()

    def unsubscribe(self, subscriber: Subscriber) -> bool:
        """Stop sending; False when it was not subscribed."""
        if subscriber not in self.subscribers:
            return False
        self.subscribers.remove(subscriber)
        self._wanted_changed()
        return True

    def _wanted_changed(self) -> None:
        wants = self._wants()
        self.active = bool(self.subscribers)
        self.per_copy = bool(wants & {"links", "detail"})
        self.sample_limit = max(
            (s.options["sample"] for s in self.subscribers if s.options.get("detail")), default=0
        )
        # Detail follows every copy through the core's outcomes feed.  Links alone do not:
        # with the feed on, a range-limited broadcast examines every robot and reports
        # each out-of-range copy (100,000 records a tick for 1,000 robots), so links
        # count what the server hands out and the point-to-point drops it sees.
        detail = self.sample_limit > 0 or any(s.options.get("detail") for s in self.subscribers)
        if detail != self.feed:
            (self.core.attach_sink if detail else self.core.detach_sink)(self.on_outcome)
            self.feed = detail

    def on_outcome(self, outcome: Outcome) -> None:
        """The core's outcomes sink: each delivered or dropped copy, with what decided it."""
        if isinstance(outcome, Delivered):
            self.copy_outcome(outcome.sender, outcome.receiver, outcome.seq, "delivered")
        elif isinstance(outcome, Dropped):
            self.copy_outcome(
                outcome.sender,
                outcome.receiver,
                outcome.seq,
                str(outcome.reason),
                copy=outcome.copy or None,
                distance=outcome.distance,
                rx_power_dbm=outcome.rx_power_dbm,
                draw=outcome.draw,
            )

    def close(self) -> None:
        """The world is gone: tell each subscriber, as if dropped, and forget them all."""
        for subscriber in list(self.subscribers):
            self.unsubscribe(subscriber)
            subscriber.dropped("world_removed")

    def publish(self, event: dict[str, Any]) -> None:
        """Offer one event to every subscriber; drop the ones that cannot take it."""
        self.published += 1
        event["world"] = self.world
        for subscriber in list(self.subscribers):
            if not subscriber.offer(event):
                self.unsubscribe(subscriber)
                self.dropped_subscribers += 1
                log.warning("subscriber_dropped", reason="not_reading")
                subscriber.dropped()

    # --- hooks (each called only while active) -----------------------------------
    def sent(self, sender: str, kind: Kind, to: str, result: SendResult) -> None:
        """A robot's message was accepted: list it for flashes, count its drops."""
        window = self._window
        window.message_count += 1
        row = [sender, str(kind), to, result.rejected is None]
        if len(window.messages) < MAX_MESSAGES:
            window.messages.append(row)
        elif (slot := self._draw(window.message_count)) < MAX_MESSAGES:
            window.messages[slot] = row
        dropped = sum(result.dropped.values())
        if dropped:
            window.robot_drops[sender] += dropped
        if dropped and kind is Kind.P2P and self.per_copy and not self.feed:
            window.links[(sender, to, False)] += dropped  # a p2p drop's receiver is its address

    def delivered(self, copies: Iterable[Copy]) -> None:
        """Copies handed to their receivers' connections (unless the feed says so)."""
        if self.feed or not self.per_copy:
            return
        links = self._window.links
        for copy in copies:
            links[(copy.message.sender, copy.receiver, True)] += 1

    def copy_outcome(
        self, sender: str, receiver: str, seq: int, outcome: str, **values: object
    ) -> None:
        """One copy's fate (``delivered`` or a drop reason, with the values that decided
        it when known): the entry point of the core's outcomes feed."""
        window = self._window
        window.links[(sender, receiver, outcome == "delivered")] += 1
        window.copy_count += 1
        limit = self.sample_limit
        if not limit:
            return
        if len(window.copies) < limit:
            slot = len(window.copies)
            window.copies.append({})
        elif (slot := self._draw(window.copy_count)) >= limit:
            return  # reservoir sampling: every copy of the tick equally likely to be kept
        record = {"sender": sender, "receiver": receiver, "seq": seq, "outcome": outcome}
        record.update((k, v) for k, v in values.items() if v is not None)
        window.copies[slot] = record

    def _draw(self, count: int) -> int:
        """A uniform slot in 0..count-1 (reservoir sampling), from the seeded sampler."""
        if self._sampler is None:  # a hook driven with no subscriber (tests of the hub)
            self._sampler = random.Random(self._seed)
        return self._sampler.randrange(count)

    def control(self, op: str, args: dict[str, Any], via: str) -> None:
        """A control op changed the model."""
        if self.active:
            self.publish(
                {"kind": "control", "tick": self.core.tick, "op": op, "args": args, "via": via}
            )

    def robot(self, name: str, connected: bool) -> None:
        """A robot connected (or resumed) or disconnected."""
        if self.active:
            event = "connected" if connected else "disconnected"
            self.publish({"kind": "robot", "tick": self.core.tick, "event": event, "name": name})

    # --- the tick ----------------------------------------------------------------
    def end_tick(self, tick: int) -> dict[str, Any]:
        """Close the tick's window: log it, publish it, and return its summary."""
        if self.core.stats is not self._stats:  # a reset: every counter restarted at 0
            self._stats, self._last = self.core.stats, _counters_of(Stats())
            self._robot_last = {}
        now = self._counters()
        summary = _delta(now, self._last)
        summary["tick"] = tick
        self._tick_times.append(time.monotonic())
        summary["tick_rate"] = round(self.tick_rate(), 2)
        self._last = now
        log.debug(
            "tick",
            world=self.world,
            tick=tick,
            delivered=summary["delivered"],
            dropped=summary["dropped"],
            rejected=summary["rejected"],
        )
        if self.active:
            self._publish_tick(summary)
        self._window = TickWindow()
        return summary

    def tick_rate(self) -> float:
        """Ticks per second over the last RATE_WINDOW seconds (0 when time stands)."""
        now, times = time.monotonic(), self._tick_times
        while times and times[0] < now - RATE_WINDOW:
            times.popleft()
        span = min(RATE_WINDOW, now - self._started)
        return len(times) / span if span > 0 else 0.0

    def _publish_tick(self, summary: dict[str, Any]) -> None:
        window, wants = self._window, self._wants()
        event: dict[str, Any] = {"kind": "tick", "world": self.world, **summary}
        event["robots"] = self._robot_rows(window)
        event["messages"] = window.messages
        event["messages_total"] = window.message_count
        if "positions" in wants:
            event["positions"] = self._positions()
        if "links" in wants:
            event["links"] = _link_rows(window.links)
        if "detail" in wants:
            event["copies"] = window.copies
            event["copies_total"] = window.copy_count
        for subscriber in list(self.subscribers):
            hidden = {key for option in wants - wanted(subscriber) for key in OPTION_KEYS[option]}
            view = {k: v for k, v in event.items() if k not in hidden}
            if not subscriber.offer(view):
                self.unsubscribe(subscriber)
                self.dropped_subscribers += 1
                log.warning("subscriber_dropped", reason="not_reading")
                subscriber.dropped()
        self.published += 1

    def _wants(self) -> set[str]:
        wants: set[str] = set()
        for subscriber in self.subscribers:
            wants |= wanted(subscriber)
        return wants

    def _counters(self) -> dict[str, Any]:
        return _counters_of(self.core.stats)

    def _robot_rows(self, window: TickWindow) -> dict[str, list[int]]:
        """Per robot whose counts moved this tick: [sent, received, drops of its sends].

        The baseline is rebuilt from the registered robots each tick, so it holds no
        row for a removed name, and a record that is not the one of the last tick (the
        name was removed and registered again) counts from zero.
        """
        rows: dict[str, list[int]] = {}
        last = self._robot_last
        records = list(self.core.records())
        for record in records:
            before = last.get(record.name)
            base = (before[1], before[2]) if before is not None and before[0] is record else (0, 0)
            sent, received = record.sent - base[0], record.received - base[1]
            drops = window.robot_drops.get(record.name, 0)
            if (sent or received or drops) and len(rows) < MAX_ROBOTS_ROW:
                rows[record.name] = [sent, received, drops]
        self._robot_last = _robot_counts(records)
        return rows

    def _positions(self) -> dict[str, tuple[float, ...]]:
        # x, y as held (a slice, no rounding: round() cost more than the longer JSON).
        position = self.core.geometry.position
        return {
            r.name: where[:2]
            for r in self.core.records()
            if (where := position(r.name)) is not None
        }


def _counters_of(stats: Stats) -> dict[str, Any]:
    return {
        "accepted": stats.accepted,
        "delivered": stats.delivered,
        "dropped": Counter({str(r): n for r, n in stats.dropped.items()}),
        "rejected": Counter({str(r): n for r, n in stats.rejected.items()}),
    }


def _robot_counts(records: Iterable[RobotRecord]) -> dict[str, tuple[RobotRecord, int, int]]:
    """The rows' baseline: each registered robot's record, sent and received counts."""
    return {r.name: (r, r.sent, r.received) for r in records}


def _delta(now: dict[str, Any], last: dict[str, Any]) -> dict[str, Any]:
    return {
        "sent": now["accepted"] - last["accepted"],
        "delivered": now["delivered"] - last["delivered"],
        "dropped": dict(sorted((now["dropped"] - last["dropped"]).items())),
        "rejected": dict(sorted((now["rejected"] - last["rejected"]).items())),
    }


def _link_rows(links: Counter[tuple[str, str, bool]]) -> list[list[Any]]:
    """[sender, receiver, delivered, dropped] per link, the busiest MAX_LINKS first."""
    merged: dict[tuple[str, str], list[int]] = {}
    for (sender, receiver, ok), count in links.items():
        row = merged.setdefault((sender, receiver), [0, 0])
        row[0 if ok else 1] += count
    rows: list[list[Any]] = [[s, r, d, x] for (s, r), (d, x) in merged.items()]
    if len(rows) > MAX_LINKS:
        rows.sort(key=lambda row: -(row[2] + row[3]))
        del rows[MAX_LINKS:]
    return rows
