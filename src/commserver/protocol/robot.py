"""Frames of the robot endpoint (default port 7100), as msgspec structs.

The robot endpoint is the hot path: every message crosses it twice.  Its frames are
decoded and validated in one pass by msgspec (typed structs, a union tagged by
``type``) and ``deliver`` frames are encoded by the same library.  ``content`` is
kept as the sender's msgpack bytes (``msgspec.Raw``) from ``send`` to ``deliver``:
it is never decoded, so any msgpack value (integer or array map keys, float32, str8,
extension types) comes back byte for byte, and nothing is re-encoded.
"""

from __future__ import annotations

from typing import Annotated, Any, Literal

import msgspec

from commserver.core.types import Copy, CopyMeta, Kind
from commserver.exceptions import ProtocolError
from commserver.protocol.codec import StructDecoder, decode_reason, not_msgpack
from commserver.protocol.common import MAX_TEXT
from commserver.protocol.framing import DEFAULT_MAX_FRAME_BYTES, HEADER

Text = Annotated[str, msgspec.Meta(max_length=MAX_TEXT)]
NIL = msgspec.Raw(b"\xc0")  # the msgpack encoding of nil: content left out


class Frame(msgspec.Struct, frozen=True, tag_field="type", gc=False):
    """Base of every robot frame: strict types, unknown keys ignored.

    ``gc=False``: a frame holds strings, numbers and decoded content, never itself,
    so it can be in no reference cycle; untracked, it costs the collector nothing.
    """

    @property
    def type(self) -> str:
        """The frame's ``type`` on the wire (its tag)."""
        tag: str = self.__struct_config__.tag  # type: ignore[assignment]
        return tag


# --- robot -> server ----------------------------------------------------------------
class Hello(Frame, frozen=True, tag="hello"):
    """Robot -> server, first frame: register (or resume) ``name``."""

    name: Text
    comm_type: int
    token: Text | None = None
    step_markers: bool = False
    radio_metadata: bool = False  # radio v2: a ``radio`` field in each deliver
    world: Text | None = None  # which world to join; None is "default"


class Send(Frame, frozen=True, tag="send"):
    """Robot -> server: a message to ``to`` (a robot or ``broadcast``) or to ``group``.

    ``content`` is the sender's encoded msgpack value, passed through untouched.
    """

    to: Text | None = None
    group: Text | None = None
    content: msgspec.Raw = msgspec.field(default_factory=lambda: NIL)


class Join(Frame, frozen=True, tag="join"):
    """Robot -> server: join a multicast group."""

    group: Text


class Leave(Frame, frozen=True, tag="leave"):
    """Robot -> server: leave a multicast group."""

    group: Text


class Ping(Frame, frozen=True, tag="ping"):
    """Robot -> server: answered by a pong once every earlier frame was handled."""

    id: int | Text | None = None


class GetTxQueue(Frame, frozen=True, tag="get_tx_queue"):
    """Robot -> server: how deep is my transmit queue (the medium)?  Answered by tx_queue
    once every earlier frame was handled, so it counts the messages sent before it."""


class Bye(Frame, frozen=True, tag="bye"):
    """Robot -> server: close the connection cleanly."""


# --- server -> robot ----------------------------------------------------------------
class Welcome(Frame, frozen=True, tag="welcome"):
    """Server -> robot: registered; ``tick`` is the current tick; ``endpoint`` which
    endpoint answered (as in the environment and control welcomes)."""

    name: str
    comm_type: int
    tick: int
    resumed: bool = False
    endpoint: Literal["robot"] | None = None


class Deliver(Frame, frozen=True, tag="deliver"):
    """Server -> robot: one delivered copy (``from`` on the wire is ``from_`` here)."""

    kind: Literal["p2p", "broadcast", "multicast"]
    from_: str = msgspec.field(name="from")
    to: str
    sent_tick: int
    received_tick: int
    content: Any = None
    radio: dict[str, Any] | None = None  # only with radio_metadata in hello


class _PlainDeliver(Frame, frozen=True, tag="deliver"):
    """The wire layout of a ``deliver`` without ``radio`` (encoding only)."""

    kind: str
    from_: str = msgspec.field(name="from")
    to: str
    sent_tick: int
    received_tick: int
    content: Any = None


class Tick(Frame, frozen=True, tag="tick"):
    """Server -> robot (with step_markers): every delivery due at ``tick`` came before."""

    tick: int


class Joined(Frame, frozen=True, tag="joined"):
    """Server -> robot: the join took effect."""

    group: str


class Left(Frame, frozen=True, tag="left"):
    """Server -> robot: the leave took effect."""

    group: str


class Pong(Frame, frozen=True, tag="pong"):
    """Server -> robot: the answer to a ping, with its id."""

    id: int | str | None = None


class TxQueue(Frame, frozen=True, tag="tx_queue"):
    """Server -> robot: the robot's own transmit queue, in messages and bytes (L + O),
    at ``tick``; ``tx_bits_per_tick`` 0 = unlimited (nothing waits beyond the tick)."""

    tick: int
    messages: int
    bytes: int
    tx_bits_per_tick: int
    queue_messages: int
    queue_bytes: int


class Error(Frame, frozen=True, tag="error"):
    """Server -> robot: a request or the connection failed."""

    code: str
    message: str


ClientFrame = Hello | Send | Join | Leave | Ping | GetTxQueue | Bye
ServerFrame = Welcome | Deliver | Tick | Joined | Left | Pong | TxQueue | Error
CLIENT_FRAMES: StructDecoder[ClientFrame] = StructDecoder(ClientFrame)  # type: ignore[arg-type]
SERVER_FRAMES: StructDecoder[ServerFrame] = StructDecoder(ServerFrame)  # type: ignore[arg-type]

# --- deliver: the server -> robot size limit -----------------------------------------
MAX_SERVER_FRAME_BYTES = DEFAULT_MAX_FRAME_BYTES  # what every client is held to accept
_encoder = msgspec.msgpack.Encoder()


def envelope_bytes(max_name_length: int) -> int:
    """The largest ``deliver`` frame without its content, for names up to this length.

    Measured on the encoder itself (longest kind, longest names, largest ticks, and
    the ``radio`` metadata with every value at its widest), so it cannot drift from the
    frame's real layout.
    """
    name, wide = "n" * max_name_length, 2**64 - 1  # transmit too: the medium's part
    radio = CopyMeta(-1.5e308, -1.5e308, -1.5e308, -1.5e308, False, wide, wide, wide, wide)
    widest = Deliver("broadcast", name, name, wide, wide, NIL, radio.as_dict())
    return len(_encoder.encode(widest)) - len(NIL)


def max_content_bytes(max_name_length: int) -> int:
    """The largest ``content`` whose ``deliver`` frame fits the server -> client limit."""
    return MAX_SERVER_FRAME_BYTES - envelope_bytes(max_name_length)


def encode_deliver(copy: Copy, *, metadata: bool = False) -> bytes:
    """The whole ``deliver`` frame of a copy, length prefix included (the hot path).

    With ``metadata`` (the robot asked in hello) the frame carries ``radio``: distance,
    path loss, rx power, SNR, duplicate, and the delay's parts (radio v2).
    """
    m = copy.message
    if metadata:
        radio = None if copy.meta is None else copy.meta.as_dict()
        frame: Frame = Deliver(
            m.kind,  # type: ignore[arg-type]
            m.sender,
            m.to,
            m.sent_tick,
            copy.received_tick,
            m.content,
            radio,
        )
    else:
        frame = _PlainDeliver(m.kind, m.sender, m.to, m.sent_tick, copy.received_tick, m.content)
    payload = _encoder.encode(frame)
    return HEADER.pack(len(payload)) + payload


_P2P = Kind.P2P  # a module constant: on Python 3.11 Kind.P2P costs ~100 ns per read
# One delivery round's shared frames: id(message) -> (received tick, its deliver frame).
# The messages are alive for the round (their copies are in hand), so no id is reused.
SharedFrames = dict[int, tuple[int, bytes]]


def encode_delivers(copies: list[Copy], shared: SharedFrames) -> list[bytes]:
    """The ``deliver`` frames of copies without ``radio`` metadata, length prefixes
    included (the hot path: one loop, on locals, for a whole batch).

    A p2p message has one copy, so its frame is encoded here; a broadcast or multicast
    message is encoded once per received tick and kept in ``shared`` (one delivery
    round's) for its other receivers.
    """
    encode, pack, plain, p2p = _encoder.encode, HEADER.pack, _PlainDeliver, _P2P
    out: list[bytes] = []
    append = out.append
    # By index and by unpacking, not by field name: a named tuple's field read is a
    # descriptor call, its index a specialised instruction (a few hundred instructions
    # per copy on this path).
    for copy in copies:
        m = copy[0]
        if m[1] is p2p:  # "p2p": a plain string encodes without the enum's lookups
            sender, _, to, content, _, sent_tick = m
            payload = encode(plain("p2p", sender, to, sent_tick, copy[2], content))
            append(pack(len(payload)) + payload)
            continue
        # Keyed by the message's id alone (a tuple key cost ~600 instructions a copy),
        # the frame's received tick beside it: another tick (a pair delay) re-encodes.
        done = shared.get(id(m))
        if done is None or done[0] != copy[2]:
            done = shared[id(m)] = (copy[2], encode_deliver(copy))
        append(done[1])
    return out


_ANY = msgspec.msgpack.Decoder()
decode_content = _ANY.decode  # the session's inline form of check_content


def check_content(content: msgspec.Raw) -> None:
    """Refuse content that is not well-formed msgpack (a string that is not UTF-8): it
    is passed through as bytes, so every receiver's decoder would refuse it instead.
    A fatal ``not_msgpack``, as for such a string anywhere else in a frame."""
    try:
        _ANY.decode(content)
    except (msgspec.MsgspecError, RecursionError) as exc:
        raise content_error(exc) from None


def content_error(exc: Exception) -> ProtocolError:
    """The fatal ``not_msgpack`` of content that ``decode_content`` refused with ``exc``."""
    reason = "it nests deeper than the server decodes"
    if not isinstance(exc, RecursionError):
        reason = decode_reason(str(exc))
    return not_msgpack(f"'content': {reason}")
