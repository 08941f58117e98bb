"""Frames of the robot endpoint (default port 7100)."""

from __future__ import annotations

from typing import Annotated, Any, Literal

import msgpack
from pydantic import Field, StrictBool, StrictInt, TypeAdapter, model_validator

from commserver.core.types import Copy
from commserver.protocol.common import Error, Frame, Text
from commserver.protocol.framing import encode_frame


class Hello(Frame):
    """Robot -> server, first frame: register (or resume) ``name``."""

    type: Literal["hello"] = "hello"
    name: Text
    comm_type: StrictInt
    token: Text | None = None
    step_markers: StrictBool = False
    radio_metadata: StrictBool = False  # radio v2: a ``radio`` field in each deliver


class Send(Frame):
    """Robot -> server: a message to ``to`` (a robot or ``broadcast``) or to ``group``."""

    type: Literal["send"] = "send"
    to: Text | None = None
    group: Text | None = None
    content: Any = None

    @model_validator(mode="after")
    def _one_address(self) -> Send:
        if (self.to is None) == (self.group is None):
            raise ValueError("give exactly one of 'to' (a robot or 'broadcast') and 'group'")
        return self


class Join(Frame):
    """Robot -> server: join a multicast group."""

    type: Literal["join"] = "join"
    group: Text


class Leave(Frame):
    """Robot -> server: leave a multicast group."""

    type: Literal["leave"] = "leave"
    group: Text


class Ping(Frame):
    """Robot -> server: answered by a pong once every earlier frame was handled."""

    type: Literal["ping"] = "ping"
    id: StrictInt | Text | None = None


class Pong(Frame):
    """Server -> robot: the answer to a ping, with its id."""

    type: Literal["pong"] = "pong"
    id: StrictInt | str | None = None


class Bye(Frame):
    """Robot -> server: close the connection cleanly."""

    type: Literal["bye"] = "bye"


class Welcome(Frame):
    """Server -> robot: registered; ``tick`` is the current tick."""

    type: Literal["welcome"] = "welcome"
    name: str
    comm_type: StrictInt
    tick: StrictInt
    resumed: StrictBool = False


class Deliver(Frame):
    """Server -> robot: one delivered copy."""

    type: Literal["deliver"] = "deliver"
    kind: Literal["p2p", "broadcast", "multicast"]
    from_: str = Field(alias="from")
    to: str
    content: Any = None
    sent_tick: StrictInt
    received_tick: StrictInt
    radio: dict[str, Any] | None = None  # only with radio_metadata in hello


class Tick(Frame):
    """Server -> robot (with step_markers): every delivery due at ``tick`` came before."""

    type: Literal["tick"] = "tick"
    tick: StrictInt


class Joined(Frame):
    """Server -> robot: the join took effect."""

    type: Literal["joined"] = "joined"
    group: str


class Left(Frame):
    """Server -> robot: the leave took effect."""

    type: Literal["left"] = "left"
    group: str


ClientFrame = Annotated[Hello | Send | Join | Leave | Ping | Bye, Field(discriminator="type")]
ServerFrame = Annotated[
    Welcome | Deliver | Tick | Joined | Left | Pong | Error, Field(discriminator="type")
]
CLIENT_FRAMES: TypeAdapter[Hello | Send | Join | Leave | Ping | Bye] = TypeAdapter(ClientFrame)
SERVER_FRAMES: TypeAdapter[Welcome | Deliver | Tick | Joined | Left | Pong | Error] = TypeAdapter(
    ServerFrame
)


def encode_deliver(copy: Copy, packer: msgpack.Packer, *, metadata: bool = False) -> bytes:
    """The whole ``deliver`` frame of a copy (built by hand: it is the hot path).

    With ``metadata`` (the robot asked in hello) the frame carries ``radio``: distance,
    path loss, rx power, SNR, duplicate, and the delay's parts (radio v2).
    """
    m = copy.message
    frame = {
        "type": "deliver",
        "kind": m.kind,  # a StrEnum: msgpack packs it as the plain string
        "from": m.sender,
        "to": m.to,
        "content": m.content,
        "sent_tick": m.sent_tick,
        "received_tick": copy.received_tick,
    }
    if metadata:
        frame["radio"] = None if copy.meta is None else copy.meta.as_dict()
    payload: bytes = packer.pack(frame)
    return encode_frame(payload)
