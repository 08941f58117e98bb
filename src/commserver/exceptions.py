"""Every exception commserver raises on purpose, split by whose fault it is.

Two questions are kept apart, as h11 and websockets do: *whose fault* is the class;
*whether the connection closes* is the instance's ``fatal`` flag, set where the error is
raised (a framing error is fatal, a bad request is not, and during the handshake every
refusal closes whatever its class).

::

    CommServerError                 base; ``code`` is the wire error code, ``fatal`` closes
    ├── PeerError                   the peer's fault: a warning and an error frame
    │   ├── ProtocolError           bytes or frames we cannot accept (fatal by default)
    │   │   └── BadRequest          control: a request that cannot be run as sent
    │   └── ModelError              a call the model refuses; nothing changed
    │       ├── InvalidArgumentError    invalid_args: a value out of its range, names it
    │       ├── UnknownRobotError       unknown_robot: a robot-level call on an unknown name
    │       ├── UnknownOpError          unknown_op: no control op of that name
    │       ├── NameInUseError          name_in_use: the name is held by a live connection
    │       ├── TickNotIncreasingError  tick_not_increasing: the clock only moves forward
    │       ├── LimitExceededError      too_many_groups: the peer asked for more than allowed
    │       │   └── TooManyWorldsError  too_many_worlds: create_world past --max-worlds
    │       ├── RateLimitedError        rate_limited: more messages per second than allowed
    │       ├── WorldExistsError        world_exists: create_world of a name in use
    │       └── UnknownWorldError       unknown_world: a hello or an op names no hosted world
    │           ├── WorldRemovedError   world_removed: remove_world closed the world's connections
    │           └── WorldLostError      world_lost: the process holding the world died
    ├── CapacityError               server_full: the server is at a limit; nobody's fault
    ├── ConfigError                 the operator's settings (``serve`` exits 2)
    ├── ListenError                 an endpoint cannot listen (also an OSError)
    └── ServerReplyError            client side: the server answered with an error frame

Anything else escaping a handler is our bug: it is logged with its traceback and the
peer only ever sees ``internal_error`` with no detail.
"""

from __future__ import annotations

import difflib
from collections.abc import Iterable
from typing import Any

from commserver.quoting import quote


class CommServerError(Exception):
    """Base of every deliberate commserver error; ``code`` is the wire error code."""

    code = "error"
    fatal = False  # whether the connection that caused it must close

    def __init__(self, message: str, *, code: str | None = None) -> None:
        super().__init__(message)
        if code is not None:
            self.code = code

    @property
    def message(self) -> str:
        """The human sentence sent to the peer."""
        return str(self)

    def __reduce__(self) -> tuple[Any, ...]:
        # Picklable whatever a subclass's __init__ takes (Ray hands a world host's errors
        # to the caller's process): rebuilt from its args and attributes, no __init__ call.
        return (_rebuild, (type(self), self.args), self.__dict__)


def _rebuild(cls: type[CommServerError], args: tuple[object, ...]) -> CommServerError:
    """An unpickled error: its class, message and (set after) attributes, as raised."""
    error = cls.__new__(cls, *args)
    error.args = args
    return error


class PeerError(CommServerError):
    """The peer's fault: logged as a warning and answered with an error frame."""


class ModelError(PeerError):
    """The communication model refuses a call; nothing changed."""

    code = "invalid_args"


class InvalidArgumentError(ModelError):
    """A value is outside what the model accepts; the message names the argument."""

    code = "invalid_args"

    def __init__(self, argument: str, problem: str) -> None:
        super().__init__(f"{argument}: {problem}")
        self.argument = argument


class UnknownRobotError(ModelError):
    """A robot-level operation named a robot that is not registered."""

    code = "unknown_robot"

    def __init__(self, name: str) -> None:
        super().__init__(f"no robot named {quote(name)} is registered")
        self.name = name


class NameInUseError(ModelError):
    """The name is registered and held by a live connection (OCL UniqueName)."""

    code = "name_in_use"

    def __init__(self, name: str) -> None:
        super().__init__(f"the name {quote(name)} is held by a connected robot")
        self.name = name


class TickNotIncreasingError(ModelError):
    """The clock only moves forward: a tick must be greater than the current one."""

    code = "tick_not_increasing"

    def __init__(self, tick: int, current: int) -> None:
        super().__init__(f"tick {tick} is not greater than the current tick {current}")


class LimitExceededError(ModelError):
    """The peer asked for more than a configured limit allows (too many groups)."""


class UnknownOpError(ModelError):
    """The op name is not one of the control panel's operations."""

    code = "unknown_op"

    def __init__(self, op: str, known: Iterable[str] = ()) -> None:
        hint = did_you_mean(op, known)
        super().__init__(f"unknown op {quote(op)}{hint}; list_ops names every op")


class RateLimitedError(ModelError):
    """A robot sent more messages per second than ``--rate-limit``; not accepted."""

    code = "rate_limited"


class TooManyWorldsError(LimitExceededError):
    """create_world past the server's ``--max-worlds``."""

    code = "too_many_worlds"


class WorldExistsError(ModelError):
    """create_world names a world that already exists."""

    code = "world_exists"


class UnknownWorldError(ModelError):
    """A hello or an op names a world this server does not host."""

    code = "unknown_world"


class WorldRemovedError(UnknownWorldError):
    """The world was removed (remove_world): its connections close with this code."""

    code = "world_removed"


class WorldLostError(UnknownWorldError):
    """The process that held the world died (a fleet worker, a Ray host): it is gone."""

    code = "world_lost"


class CapacityError(CommServerError):
    """The server is at a configured capacity (max robots, connections): not the
    caller's fault, and nothing it sent was wrong."""

    code = "server_full"


class ProtocolError(PeerError):
    """The peer broke the wire protocol; ``fatal`` ones close the connection."""

    code = "bad_frame"

    def __init__(self, message: str, *, code: str = "bad_frame", fatal: bool = True) -> None:
        super().__init__(message, code=code)
        self.fatal = fatal


class ConfigError(CommServerError):
    """A setting is unknown, of the wrong type or out of its bounds; names it."""

    code = "bad_config"


class ListenError(CommServerError, OSError):
    """An endpoint could not listen (most often: its port is in use)."""

    code = "cannot_listen"

    def __init__(self, endpoint: str, host: str, port: int, cause: OSError) -> None:
        reason = cause.strerror or str(cause)
        super().__init__(f"cannot listen on {host}:{port} for the {endpoint} endpoint: {reason}")
        self.endpoint, self.port = endpoint, port  # the cannot_listen log line names both


class ServerReplyError(CommServerError):
    """Raised by the clients when the server answers with an error."""

    def __init__(self, code: str, message: str) -> None:
        super().__init__(f"{code}: {message}", code=code)
        self.server_message = message


def did_you_mean(word: str, known: Iterable[str]) -> str:
    """`` (did you mean 'x'?)`` for the closest known word, or nothing."""
    close = difflib.get_close_matches(word, sorted(known), n=1, cutoff=0.6)
    return f" (did you mean {close[0]!r}?)" if close else ""
