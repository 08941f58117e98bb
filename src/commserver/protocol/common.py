"""Pieces shared by the three endpoints' frame models."""

from __future__ import annotations

from typing import Annotated, Any, Literal

from pydantic import BaseModel, ConfigDict, Field, StrictInt, StrictStr

MAX_TEXT = 4096  # a bound on any free-text field (tokens, names before validation)

Text = Annotated[StrictStr, Field(max_length=MAX_TEXT)]


class Frame(BaseModel):
    """Base of every frame: strict types, unknown keys ignored."""

    model_config = ConfigDict(strict=True, extra="ignore", allow_inf_nan=False, frozen=True)


class Error(Frame):
    """Server -> client: a request or the connection failed."""

    type: Literal["error"] = "error"
    code: StrictStr
    message: StrictStr


class ServerHello(Frame):
    """Client -> server on the environment and control endpoints."""

    type: Literal["hello"] = "hello"
    token: Text | None = None
    world: Text | None = None  # which world to join; None is "default"


class ServerWelcome(Frame):
    """Server -> client: the handshake succeeded."""

    type: Literal["welcome"] = "welcome"
    tick: StrictInt
    endpoint: Literal["environment", "control"] | None = None  # which endpoint answered


def error_frame(code: str, message: str) -> dict[str, Any]:
    """The map of an error frame."""
    return {"type": "error", "code": code, "message": message}
