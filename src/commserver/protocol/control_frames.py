"""Frames of the control-panel endpoint (default port 7102)."""

from __future__ import annotations

from typing import Annotated, Any, Literal

from pydantic import Field, StrictBool, StrictInt, StrictStr, TypeAdapter

from commserver.exceptions import ProtocolError
from commserver.protocol.common import MAX_TEXT, Error, Frame, ServerHello, ServerWelcome, Text
from commserver.protocol.messages import TYPE_WORDS

MAX_ID_LENGTH = 256
RequestId = StrictInt | Annotated[StrictStr, Field(max_length=MAX_ID_LENGTH)]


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
    id: RequestId | None  # null when the request had no usable id
    ok: StrictBool
    result: Any = None
    error: ResponseError | None = None


class Event(Frame):
    """Server -> a subscribed control panel: one live event (protocol/control.md)."""

    type: Literal["event"] = "event"
    event: dict[StrictStr, Any]


class RawRequest(Frame):
    """A request as read before it is checked: anything in ``id``, ``op`` and ``args``,
    so that even a malformed request is answered by a response (item 9.7)."""

    type: Literal["request"] = "request"
    id: Any = None
    op: Any = None
    args: Any = None


class BadRequest(ProtocolError):
    """A request the server cannot run as sent; answered by a failed response."""

    def __init__(self, request_id: int | str | None, message: str) -> None:
        super().__init__(message, code="invalid_message", fatal=False)
        self.request_id = request_id


def usable_id(value: object) -> int | str | None:
    """The request's id if a response can echo it, else None (answered with id null)."""
    if isinstance(value, int) and not isinstance(value, bool):
        return value
    if isinstance(value, str) and len(value) <= MAX_ID_LENGTH:
        return value
    return None


def check_request(raw: RawRequest) -> Request:
    """The request, checked; BadRequest names the first field that is wrong."""
    request_id = usable_id(raw.id)
    problem = _id_problem(raw.id, request_id) or _op_problem(raw.op) or _args_problem(raw.args)
    if problem is not None:
        raise BadRequest(request_id, problem)
    assert request_id is not None
    return Request(id=request_id, op=raw.op, args=raw.args or {})


def _id_problem(value: object, request_id: int | str | None) -> str | None:
    if request_id is not None:
        return None
    wanted = f"an integer or a string of at most {MAX_ID_LENGTH} characters"
    if value is None:
        return f"a request needs an 'id': {wanted}"
    return f"'id' must be {wanted}, not {_what(value)}"


def _op_problem(value: object) -> str | None:
    if value is None:
        return "a request needs an 'op': the name of an operation (list_ops names them)"
    if not isinstance(value, str) or len(value) > MAX_TEXT:
        return f"'op' must be the name of an operation (a string), not {_what(value)}"
    return None


def _args_problem(value: object) -> str | None:
    if value is None:
        return None
    if not isinstance(value, dict) or not all(isinstance(k, str) for k in value):
        return f"'args' must be a map from argument names to values, not {_what(value)}"
    return None


def _what(value: object) -> str:
    if isinstance(value, str):
        return f"a string of {len(value)} characters"
    return TYPE_WORDS.get(type(value), "another type")


Hello = ServerHello
Welcome = ServerWelcome
WIRE_FRAMES: TypeAdapter[Hello | RawRequest] = TypeAdapter(
    Annotated[Hello | RawRequest, Field(discriminator="type")]
)  # what the server parses; CLIENT_FRAMES is the documented (and schema) form
ClientFrame = Annotated[Hello | Request, Field(discriminator="type")]
ServerFrame = Annotated[Welcome | Response | Event | Error, Field(discriminator="type")]
CLIENT_FRAMES: TypeAdapter[Hello | Request] = TypeAdapter(ClientFrame)
SERVER_FRAMES: TypeAdapter[Welcome | Response | Event | Error] = TypeAdapter(ServerFrame)
