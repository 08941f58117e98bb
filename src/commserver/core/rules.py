"""The thesis's rules (SRS 3.2.3-3.2.16, User Manual 4.2), shared by every path.

The sender checks, in order: system link, send link, capability, and for p2p an
unknown or self receiver.  They run on every message before anything else sees it:
``send`` runs them before the fast path, the radio path or the medium's transmit
queue, and the medium runs them again when a queued message leaves (``medium_path``).

range = system + the sender's range (the set ones; unlimited if neither);
delay = system + pair delay (unset = 0); probability = the average of the set ones of
system and pair (100 if neither).
"""

from __future__ import annotations

from collections.abc import Iterable

from commserver.core.fanout import candidates as fan_out_candidates
from commserver.core.records import PairParams, RobotRecord, pair_key
from commserver.core.state import ModelState
from commserver.core.types import CAPABILITY_BIT, Kind, Message, Reason

# Read once: on Python 3.11 ``Kind.P2P`` goes through the enum metaclass's __getattr__.
_P2P = Kind.P2P


class ThesisRules:
    """Sender checks; effective range, delay and probability of a copy; candidates."""

    __slots__ = ("_pairs", "_robots", "_state", "_system")

    def __init__(self, state: ModelState) -> None:
        self._state = state
        self._system = state.system  # held: never replaced (see ``state.py``)
        self._robots = state.robots
        self._pairs = state.pairs

    def sender_check(self, record: RobotRecord, kind: Kind, to: str) -> Reason | None:
        """The first sender-side reason to reject the message, or None."""
        if not self._system.link_enabled:
            return Reason.SYSTEM_LINK_DOWN
        if not record.send_link:
            return Reason.SEND_LINK_DOWN
        if not record.comm_type & CAPABILITY_BIT[kind]:
            return Reason.NO_CAPABILITY
        if kind is _P2P and to not in self._robots:
            return Reason.UNKNOWN_RECEIVER
        if kind is _P2P and to == record.name:
            return Reason.SELF_ADDRESS
        return None

    def effective_range(self, sender: RobotRecord) -> float | None:
        """Sum of the set ones of system range and the sender's range; None if neither."""
        system_range, robot_range = self._system.range, sender.range
        if system_range is None:
            return robot_range
        return system_range if robot_range is None else system_range + robot_range

    def effective_delay(self, sender: str, receiver: str) -> int:
        """System delay plus the pair's delay (unset = 0)."""
        return self.delay(self._pairs.get(pair_key(sender, receiver)))

    def delay(self, pair: PairParams | None) -> int:
        """System delay plus this pair's delay (None: no pair parameter set)."""
        return self._system.delay + (pair.delay or 0 if pair is not None else 0)

    def effective_probability(self, sender: str, receiver: str) -> float:
        """Average of the set ones of system and pair probability; 100 when neither."""
        pair = self._pairs.get(pair_key(sender, receiver))
        return self.probability(pair.delivery_prob if pair is not None else None)

    def probability(self, pair_prob: float | None) -> float:
        """Average of the system probability and this pair's, the set ones of them."""
        system_prob = self._system.delivery_prob
        if system_prob is None:
            return 100.0 if pair_prob is None else pair_prob
        return system_prob if pair_prob is None else (system_prob + pair_prob) / 2

    def candidates(
        self, message: Message, range_limit: float | None, *, index: bool = True
    ) -> tuple[Iterable[str], int | None]:
        """Broadcast and multicast receivers to examine (``fanout.candidates``), for the
        v1 fast path and the radio path alike."""
        state = self._state
        return fan_out_candidates(
            state.robots,
            state.groups,
            state.geometry,
            state.unable[Kind.BROADCAST],
            message,
            range_limit,
            index=index,
        )
