"""Value types of the communication model: kinds, capability bits, drop reasons, copies."""

from __future__ import annotations

from enum import IntFlag, StrEnum
from typing import NamedTuple


class Capability(IntFlag):
    """A robot's ``comm_type`` bit mask; the seed's 1, 2 and 3 keep their meaning."""

    BROADCAST = 1
    P2P = 2
    MULTICAST = 4


ALL_CAPABILITIES = Capability.BROADCAST | Capability.P2P | Capability.MULTICAST


class Kind(StrEnum):
    """How a message is addressed."""

    P2P = "p2p"
    BROADCAST = "broadcast"
    MULTICAST = "multicast"

    @property
    def capability(self) -> int:
        """The capability bit a robot needs to send or receive this kind."""
        return CAPABILITY_BIT[self]


# Plain ints, looked up directly on hot paths: the bit tests run once per copy, and
# both IntFlag arithmetic and enum properties are slow there.
CAPABILITY_BIT = {
    Kind.P2P: int(Capability.P2P),
    Kind.BROADCAST: int(Capability.BROADCAST),
    Kind.MULTICAST: int(Capability.MULTICAST),
}

BROADCAST_ADDRESS = "broadcast"


class Reason(StrEnum):
    """Why a message was rejected (sender side) or a copy dropped (copy side)."""

    # sender side, checked in this order (SRS 3.2.5-3.2.17, sendMessage precond_5..8)
    SYSTEM_LINK_DOWN = "system_link_down"
    SEND_LINK_DOWN = "send_link_down"
    NO_CAPABILITY = "no_capability"
    UNKNOWN_RECEIVER = "unknown_receiver"
    SELF_ADDRESS = "self_address"
    TX_QUEUE_FULL = "tx_queue_full"  # radio v2 medium: the sender's transmit queue is full
    # copy side
    RECEIVE_LINK_DOWN = "receive_link_down"
    BLOCKED = "blocked"  # radio v2: the environment says a wall is in the way
    OUT_OF_RANGE = "out_of_range"
    RAMP_LOSS = "ramp_loss"
    BELOW_SENSITIVITY = "below_sensitivity"
    RADIO_LOSS = "radio_loss"  # a probabilistic reception kind (logistic, subt_qpsk, the PHY kinds)
    LOST = "lost"
    BURST_LOSS = "burst_loss"
    HALF_DUPLEX = "half_duplex"  # medium: the receiver was transmitting in that tick
    # medium: aloha, two or more senders heard in one tick; sinr, lost to their interference
    COLLISION = "collision"
    RX_OVERLOAD = "rx_overload"  # medium: past the receiver's bits per tick
    QUEUE_FULL = "queue_full"
    REMOVED = "removed"
    SLOW_CONSUMER = "slow_consumer"
    EXPIRED = "expired"  # medium: older than the sender's TTL (a message or a copy)


class Message(NamedTuple):
    """One message as a robot sent it; ``to`` is a robot name, ``broadcast`` or a group."""

    sender: str
    kind: Kind
    to: str
    content: object
    seq: int
    sent_tick: int


class CopyMeta(NamedTuple):
    """How the radio made a copy (radio v2, when delivery metadata is on).

    Values a stage did not compute are None (no path loss: no rx power).  The delay is
    received_tick - sent_tick = base + propagation + jitter (+ transmit with the medium
    on: the ticks from sending to leaving the sender's transmit queue).
    """

    distance: float | None
    path_loss_db: float | None
    rx_power_dbm: float | None
    snr_db: float | None
    duplicate: bool
    base: int
    propagation: int
    jitter: int
    transmit: int | None = None

    def as_dict(self) -> dict[str, object]:
        """The ``radio`` field of a deliver frame."""
        delay = {"base": self.base, "propagation": self.propagation, "jitter": self.jitter}
        if self.transmit is not None:
            delay["transmit"] = self.transmit
        return {
            "distance": self.distance,
            "path_loss_db": self.path_loss_db,
            "rx_power_dbm": self.rx_power_dbm,
            "snr_db": self.snr_db,
            "duplicate": self.duplicate,
            "delay": delay,
        }


class Copy(NamedTuple):
    """One receiver's copy of a message, waiting in that receiver's queue.

    Message and Copy are named tuples: immutable, and cheap to make once per copy.
    ``meta`` is filled only on the radio pipeline's path with metadata on.
    """

    message: Message
    receiver: str
    received_tick: int
    meta: CopyMeta | None = None
    expires: int | None = None  # medium: the last tick it may be delivered (the TTL)

    @property
    def sender(self) -> str:
        """The sending robot's name."""
        return self.message.sender

    @property
    def kind(self) -> Kind:
        """The message's kind."""
        return self.message.kind

    @property
    def sent_tick(self) -> int:
        """The tick at which the message was sent (sendMessage postcond_1)."""
        return self.message.sent_tick


class SendResult:
    """What ``CommSystem.send`` did with one message (a plain class: one per message)."""

    __slots__ = ("dropped", "due_now", "queued", "rejected")

    def __init__(
        self,
        rejected: Reason | None = None,
        queued: list[str] | None = None,
        due_now: list[str] | None = None,
        dropped: dict[Reason, int] | None = None,
    ) -> None:
        self.rejected = rejected
        self.queued: list[str] = [] if queued is None else queued
        self.due_now: list[str] = [] if due_now is None else due_now
        self.dropped: dict[Reason, int] = {} if dropped is None else dropped
