"""Frames of the control-panel endpoint (default port 7102)."""

from __future__ import annotations

from typing import Annotated, Any, Literal

from pydantic import Field, StrictBool, StrictInt, StrictStr, TypeAdapter

from commserver.protocol.common import Error, Frame, ServerHello, ServerWelcome, Text

RequestId = StrictInt | Annotated[StrictStr, Field(max_length=256)]


class Request(Frame):
    """Control panel -> server: run ``op`` with ``args``; answered by a Response."""

    type: Literal["request"] = "request"
    id: RequestId
    op: Text
    args: dict[StrictStr, Any] = Field(default_factory=dict)


class ResponseError(Frame):
    """Why an operation failed."""

    code: StrictStr
    message: StrictStr


class Response(Frame):
    """Server -> control panel: the outcome of the request with the same ``id``."""

    type: Literal["response"] = "response"
    id: RequestId
    ok: StrictBool
    result: Any = None
    error: ResponseError | None = None


class Event(Frame):
    """Server -> a subscribed control panel: one live event (protocol/control.md)."""

    type: Literal["event"] = "event"
    event: dict[StrictStr, Any]


Hello = ServerHello
Welcome = ServerWelcome
ClientFrame = Annotated[Hello | Request, Field(discriminator="type")]
ServerFrame = Annotated[Welcome | Response | Event | Error, Field(discriminator="type")]
CLIENT_FRAMES: TypeAdapter[Hello | Request] = TypeAdapter(ClientFrame)
SERVER_FRAMES: TypeAdapter[Welcome | Response | Event | Error] = TypeAdapter(ServerFrame)
