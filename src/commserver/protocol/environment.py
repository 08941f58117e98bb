"""Frames of the environment endpoint (default port 7101)."""

from __future__ import annotations

from typing import Annotated, Any, Literal

from pydantic import Field, StrictFloat, StrictInt, StrictStr, TypeAdapter

from commserver.protocol.common import Error, Frame, ServerHello, ServerWelcome

DistanceRow = Annotated[
    tuple[StrictStr, StrictStr, StrictFloat | None], Field(strict=False)
]  # [a, b, d]: a msgpack array, so the tuple must accept a list
Position = Annotated[list[StrictFloat], Field(min_length=2, max_length=3)]
# {a, b, blocked, extra_loss_db, directed}: checked field by field by the core (radio v2)
ObstructionRow = dict[StrictStr, Any]


class Tick(Frame):
    """Environment -> server: apply geometry, advance the clock, deliver what is due."""

    type: Literal["tick"] = "tick"
    tick: StrictInt
    distances: list[DistanceRow] | None = None
    positions: dict[StrictStr, Position] | None = None
    obstructions: list[ObstructionRow] | None = None


class Update(Frame):
    """Environment -> server: geometry only, the clock stays."""

    type: Literal["update"] = "update"
    distances: list[DistanceRow] | None = None
    positions: dict[StrictStr, Position] | None = None
    obstructions: list[ObstructionRow] | None = None


class TickAck(Frame):
    """Server -> environment: the tick's deliveries were handed to the robot connections."""

    type: Literal["tick_ack"] = "tick_ack"
    tick: StrictInt
    delivered: StrictInt


class UpdateAck(Frame):
    """Server -> environment: the geometry update was applied."""

    type: Literal["update_ack"] = "update_ack"


Hello = ServerHello
Welcome = ServerWelcome
ClientFrame = Annotated[Hello | Tick | Update, Field(discriminator="type")]
ServerFrame = Annotated[Welcome | TickAck | UpdateAck | Error, Field(discriminator="type")]
CLIENT_FRAMES: TypeAdapter[Hello | Tick | Update] = TypeAdapter(ClientFrame)
SERVER_FRAMES: TypeAdapter[Welcome | TickAck | UpdateAck | Error] = TypeAdapter(ServerFrame)
