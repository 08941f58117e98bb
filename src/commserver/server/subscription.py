"""What a subscriber to the live events is, and the options it may ask for.

Shared by the control endpoint's ``subscribe`` and the ``/api/events`` WebSocket
(protocol/control.md, "Live events").  A subscriber belongs to one world: the one its
control connection said hello to, or the WebSocket's ``?world=`` (default ``default``).
"""

from __future__ import annotations

from typing import Any, Protocol

from commserver.exceptions import InvalidArgumentError
from commserver.quoting import clip, quote

DETAIL_SAMPLE = 200  # per-copy records per tick at most, unless a subscriber asks otherwise
OPTION_KEYS = {
    "positions": ("positions",),
    "links": ("links",),
    "detail": ("copies", "copies_total"),
}
SUBSCRIBE_OPTIONS = {"detail": bool, "links": bool, "positions": bool, "sample": int}


class Subscriber(Protocol):
    """Where events go: a control connection, a WebSocket, a test."""

    options: dict[str, Any]

    def offer(self, event: dict[str, Any]) -> bool:
        """Take one event now, or return False (this subscriber is then dropped)."""

    def dropped(self, reason: str = "slow_subscriber") -> None:
        """Tell the subscriber it was dropped from the stream: for not keeping up, or
        ``world_removed`` when its world went (remove_world)."""


def subscribe_options(args: dict[str, Any]) -> dict[str, Any]:
    """The checked options of a ``subscribe``: detail, links, positions, sample."""
    options: dict[str, Any] = {
        "detail": False,
        "links": False,
        "positions": True,
        "sample": DETAIL_SAMPLE,
    }
    for key, value in args.items():
        kind = SUBSCRIBE_OPTIONS.get(key)
        if kind is None:  # the peer's key: quoted by a short prefix, never in full
            raise InvalidArgumentError(clip(key), f"subscribe takes no option {quote(key)}")
        if type(value) is not kind:
            raise InvalidArgumentError(key, f"must be a {kind.__name__}, not {quote(value)}")
        options[key] = value
    if not 0 <= options["sample"] <= 100_000:
        raise InvalidArgumentError("sample", f"must be 0 to 100000, not {options['sample']!r}")
    return options


def check_unsubscribe_args(args: dict[str, Any]) -> None:
    """``unsubscribe`` takes no argument: refuse one, naming it by a short prefix."""
    if args:
        raise InvalidArgumentError(clip(sorted(args)[0]), "unsubscribe takes no argument")


def wanted(subscriber: Subscriber) -> set[str]:
    """The optional parts of a tick event this subscriber asked for."""
    return {key for key in OPTION_KEYS if subscriber.options.get(key)}
