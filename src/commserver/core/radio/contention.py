"""Contention: transmissions that overlap at a receiver in the same tick collide.

``aloha`` (``collision`` is its older name; Cooja's UDGM, slotted ALOHA): a receiver
hears every transmission whose sender is within the sender's interference_range of it
(0 = twice the sender's range; unlimited range = heard everywhere; a blocked pair is not
heard).  When it hears two or more senders in one tick, every copy it would get in that
tick is lost (``collision``), unless capture is on (capture_margin_db a number, the
receiver's) and the strongest sender's received power beats the next by at least the
margin: that one gets through.  Powers come from path loss (a sender's power in a tick
is that of its first transmission in it); without path loss there is nothing to compare
and no capture.  Several messages of one sender in one tick are one transmitter: they
never collide with each other.  ``sinr`` hears the same senders but decides by their
summed interference at each copy's reception rule (``sinr.py``).  ``half_duplex``
(gz-sim's busy receiver): a robot that transmits in a tick hears nothing in it
(``half_duplex``), with or without a contention model.
"""

from __future__ import annotations

from collections.abc import Callable, Iterable

from commserver.core.params import MAX_MAGNITUDE, Choice, Flag, Param, Real
from commserver.core.types import Reason

MODELS = ("none", "aloha", "collision", "sinr")
ALOHA = ("aloha", "collision")  # the v2 rule and its first name
PARAMS = (
    Param(
        "contention",
        "model",
        "none",
        Choice(*MODELS),
        doc="none, aloha (collision is its older name) or sinr",
    ),
    Param(
        "contention",
        "interference_range",
        0.0,
        Real(0, MAX_MAGNITUDE),
        role="sender",
        doc="0 = 2x range",
        unit="distance",
    ),
    Param(
        "contention",
        "capture_margin_db",
        "none",
        Real(0, 1000, word="none"),
        role="receiver",
        doc="'none' = off",
        unit="dB",
    ),
    Param(
        "contention",
        "half_duplex",
        False,
        Flag(),
        role="receiver",
        doc="deaf while sending (with any contention model, none included)",
    ),
)

Power = Callable[[str, str], float | None]  # (sender, receiver) -> rx power, None = unknown


def losers(
    heard: Iterable[str], power: Power, receiver: str, capture_db: float | None
) -> tuple[set[str], str | None]:
    """The senders a receiver hears in one tick -> (colliding senders, captured winner).

    Fewer than two heard: nobody collides.  Otherwise all collide, except the strongest
    when capture is on and it beats the runner-up by ``capture_db``.
    """
    senders = sorted(set(heard))
    if len(senders) < 2:
        return set(), None
    if capture_db is not None:
        powers = [(power(s, receiver), s) for s in senders]
        if all(p is not None for p, _ in powers):
            ranked = sorted(powers, key=lambda ps: (-ps[0], ps[1]))  # type: ignore[operator]
            (best, winner), (second, _) = ranked[0], ranked[1]
            if best - second >= capture_db:  # type: ignore[operator]
                return set(senders) - {winner}, winner
    return set(senders), None


def reason_for(
    sender: str, receiver: str, transmitting: set[str], half_duplex: bool, colliding: set[str]
) -> Reason | None:
    """Why a copy sender -> receiver is lost on the medium this tick, if it is."""
    if half_duplex and receiver in transmitting:
        return Reason.HALF_DUPLEX
    if sender in colliding:
        return Reason.COLLISION
    return None
