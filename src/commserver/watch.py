"""``commserver watch``: a live terminal view of a running server, built on ``subscribe``.

Tick and tick rate, a robot table (connected, sent, received, drops), the links with
the most drops, and a tail of events, redrawn at most ``REFRESH`` times a second from
the event loop (rich's own refresh thread is off: the state is only touched here).
Plain text over SSH; Ctrl-C ends it with exit status 0.
"""

from __future__ import annotations

import asyncio
import time
from collections import Counter, deque
from dataclasses import dataclass, field
from typing import Any

from rich.console import Console, Group
from rich.live import Live
from rich.table import Table
from rich.text import Text

from commserver.client import ControlClient

REFRESH = 4.0  # redraws per second at most
ROWS = 15  # robots and links shown (the busiest)
TAIL = 8  # events shown


@dataclass
class RobotRow:
    """One robot as the view shows it."""

    connected: bool = False
    sent: int = 0
    received: int = 0
    drops: int = 0


@dataclass
class WatchState:
    """What the view knows, kept up to date from events."""

    tick: int = 0
    tick_rate: float = 0.0
    delivered: int = 0
    dropped: Counter[str] = field(default_factory=Counter)
    robots: dict[str, RobotRow] = field(default_factory=dict)
    link_drops: Counter[tuple[str, str]] = field(default_factory=Counter)
    tail: deque[str] = field(default_factory=lambda: deque(maxlen=TAIL))
    ticks_seen: int = 0
    events_dropped: int = 0  # the client's count: events this view read too slowly to see

    def apply(self, event: dict[str, Any]) -> None:
        """Fold one event into the state."""
        kind = event.get("kind")
        if kind == "tick":
            self._tick(event)
        elif kind == "robot":
            self.robots.setdefault(event["name"], RobotRow()).connected = (
                event["event"] == "connected"
            )
            self.tail.append(f"t{event['tick']} {event['name']} {event['event']}")
        elif kind == "control":
            self.tail.append(f"t{event['tick']} {event['op']} {event['args']} ({event['via']})")
        elif kind == "unsubscribed":
            self.tail.append(f"dropped from the stream: {event['reason']}")

    def _tick(self, event: dict[str, Any]) -> None:
        self.tick, self.tick_rate = event["tick"], event.get("tick_rate", 0.0)
        self.ticks_seen += 1
        self.delivered += event["delivered"]
        self.dropped.update(event["dropped"])
        for name, (sent, received, drops) in event.get("robots", {}).items():
            row = self.robots.setdefault(name, RobotRow(connected=True))
            row.sent, row.received, row.drops = (
                row.sent + sent,
                row.received + received,
                (row.drops + drops),
            )
        for sender, receiver, _delivered, dropped in event.get("links", []):
            if dropped:
                self.link_drops[(sender, receiver)] += dropped


def render(state: WatchState) -> Group:
    """The whole view as one rich renderable."""
    drops = ", ".join(f"{r}={n}" for r, n in sorted(state.dropped.items())) or "none"
    head = Text.assemble(
        ("tick ", "bold"),
        str(state.tick),
        f"   {state.tick_rate:.1f} ticks/s",
        f"   delivered {state.delivered}   dropped {drops}",
        (f"   {state.events_dropped} events missed (the view fell behind)", "bold")
        if state.events_dropped
        else "",
    )
    robots = Table("robot", "connected", "sent", "received", "drops", title="robots")
    busiest = sorted(state.robots.items(), key=lambda kv: -(kv[1].sent + kv[1].received))
    for name, row in busiest[:ROWS]:
        robots.add_row(
            name,
            "yes" if row.connected else "no",
            str(row.sent),
            str(row.received),
            str(row.drops),
        )
    links = Table("sender", "receiver", "drops", title="links with the most drops")
    for (sender, receiver), count in state.link_drops.most_common(ROWS):
        links.add_row(sender, receiver, str(count))
    tail = Text("\n".join(state.tail) or "(no events yet)")
    return Group(head, robots, links, Text("events", style="bold"), tail)


async def robot_rows(panel: ControlClient) -> dict[str, RobotRow]:
    """Every robot's counters as they are now (the events add to these)."""
    names = await panel.list_robots()
    records = await asyncio.gather(*(panel.get_robot(n) for n in names))
    return {r["name"]: RobotRow(r["connected"], r["sent"], r["received"], 0) for r in records}


async def watch(panel: ControlClient, console: Console, ticks: int | None = None) -> WatchState:
    """Subscribe and redraw until Ctrl-C, the server going, or ``ticks`` tick events."""
    state = WatchState()
    state.robots = await robot_rows(panel)
    subscribed = await panel.subscribe(links=True, positions=False)
    state.tick = subscribed["tick"]
    last = 0.0
    with Live(render(state), console=console, auto_refresh=False) as live:
        while ticks is None or state.ticks_seen < ticks:
            state.apply(await panel.next_event())
            state.events_dropped = panel.events_dropped
            if (now := time.monotonic()) - last >= 1 / REFRESH:
                live.update(render(state), refresh=True)
                last = now
        live.update(render(state), refresh=True)
    return state
