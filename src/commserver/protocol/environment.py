"""Frames of the environment endpoint (default port 7101).

The environment's frames (hello, tick, update) are decoded and validated in one pass
by msgspec, as the robot's are: a 10,000-position tick is the endpoint's hot path.
The server's answers are pydantic models, validated only by the Python client.
Errors read as they always did (``environment_errors``): one sentence naming the field.
"""

from __future__ import annotations

import sys
from typing import Annotated, Any, Literal

import msgspec
from pydantic import Field, StrictInt, TypeAdapter

from commserver.protocol.codec import StructDecoder
from commserver.protocol.common import MAX_TEXT, Error, Frame, ServerWelcome
from commserver.protocol.environment_errors import describe_error

Text = Annotated[str, msgspec.Meta(max_length=MAX_TEXT)]
# Finite: NaN fails both bounds, an infinity one (pydantic's allow_inf_nan=False before).
Finite = Annotated[float, msgspec.Meta(ge=-sys.float_info.max, le=sys.float_info.max)]
Position = Annotated[tuple[Finite, ...], msgspec.Meta(min_length=2, max_length=3)]  # as held
DistanceRow = tuple[str, str, Finite | None]  # [a, b, d]
# {a, b, blocked, extra_loss_db, directed}: checked field by field by the core (radio v2)
ObstructionRow = dict[str, Any]


class EnvironmentFrame(msgspec.Struct, frozen=True, tag_field="type", gc=False):
    """Base of the environment's frames: strict types, unknown keys ignored.

    ``gc=False``: a frame never holds itself (see ``protocol.robot.Frame``).
    """

    @property
    def type(self) -> str:
        """The frame's ``type`` on the wire (its tag)."""
        tag: str = self.__struct_config__.tag  # type: ignore[assignment]
        return tag


class Hello(EnvironmentFrame, frozen=True, tag="hello"):
    """Environment -> server, first frame: the token and the world to join."""

    token: Text | None = None
    world: Text | None = None  # which world to join; None is "default"


class Tick(EnvironmentFrame, frozen=True, tag="tick"):
    """Environment -> server: apply geometry, advance the clock, deliver what is due."""

    tick: int
    distances: list[DistanceRow] | None = None
    positions: dict[str, Position] | None = None
    obstructions: list[ObstructionRow] | None = None


class Update(EnvironmentFrame, frozen=True, tag="update"):
    """Environment -> server: geometry only, the clock stays."""

    distances: list[DistanceRow] | None = None
    positions: dict[str, Position] | None = None
    obstructions: list[ObstructionRow] | None = None


class EnvironmentDecoder(StructDecoder[Any]):
    """msgspec's decoder of the three frames, its errors in the endpoint's words."""

    @staticmethod
    def error(exc: Exception, payload: bytes) -> Any:
        """One ProtocolError for what msgspec raised on ``payload``."""
        return describe_error(exc, payload, StructDecoder.error, Position)


class TickAck(Frame):
    """Server -> environment: the tick's deliveries were handed to the robot connections."""

    type: Literal["tick_ack"] = "tick_ack"
    tick: StrictInt
    delivered: StrictInt


class UpdateAck(Frame):
    """Server -> environment: the geometry update was applied."""

    type: Literal["update_ack"] = "update_ack"


Welcome = ServerWelcome
ClientFrame = Hello | Tick | Update
CLIENT_FRAMES: EnvironmentDecoder = EnvironmentDecoder(ClientFrame)  # type: ignore[arg-type]
ServerFrame = Annotated[Welcome | TickAck | UpdateAck | Error, Field(discriminator="type")]
SERVER_FRAMES: TypeAdapter[Welcome | TickAck | UpdateAck | Error] = TypeAdapter(ServerFrame)
