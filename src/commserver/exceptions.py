"""Every exception commserver raises on purpose, split by whose fault it is.

::

    CommServerError                 base; ``code`` is the snake_case wire error code
    ├── ModelError                  a call the model refuses (the caller's fault)
    │   ├── InvalidArgumentError    invalid_args: a value out of its range, names the argument
    │   ├── UnknownRobotError       unknown_robot: a robot-level call on an unregistered name
    │   ├── NameInUseError          name_in_use: register while the name is held live
    │   ├── TickNotIncreasingError  tick_not_increasing: advance() not strictly increasing
    │   └── LimitExceededError      a configured limit was hit (server_full, too_many_groups)
    ├── ProtocolError               the peer sent bytes or frames we cannot accept
    │                               (``fatal`` says whether the connection must close)
    └── ServerReplyError            client side: the server answered with an error frame

The peer's faults (``ModelError``, ``ProtocolError``) are logged as warnings and sent
back as error frames.  Anything else escaping a handler is our bug: it is logged with
its traceback and the peer only ever sees ``internal_error`` with no detail.
"""

from __future__ import annotations

from commserver.quoting import quote


class CommServerError(Exception):
    """Base of every deliberate commserver error; ``code`` is the wire error code."""

    code = "error"

    def __init__(self, message: str, *, code: str | None = None) -> None:
        super().__init__(message)
        if code is not None:
            self.code = code

    @property
    def message(self) -> str:
        """The human sentence sent to the peer."""
        return str(self)


class ModelError(CommServerError):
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
    """A configured limit (max robots, max groups per robot, ...) was hit."""


class ProtocolError(CommServerError):
    """The peer broke the wire protocol; ``fatal`` ones close the connection."""

    code = "bad_frame"

    def __init__(self, message: str, *, code: str = "bad_frame", fatal: bool = True) -> None:
        super().__init__(message, code=code)
        self.fatal = fatal


class ServerReplyError(CommServerError):
    """Raised by the clients when the server answers with an error."""

    def __init__(self, code: str, message: str) -> None:
        super().__init__(f"{code}: {message}", code=code)
        self.server_message = message
