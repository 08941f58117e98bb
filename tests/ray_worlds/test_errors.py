"""Every commserver error crosses a process boundary as raised: Ray pickles a world
host's errors to hand them to the caller (``CommServerError.__reduce__``)."""

from __future__ import annotations

import pickle

import pytest

from commserver import exceptions
from commserver.exceptions import CommServerError, ListenError, ProtocolError


@pytest.mark.parametrize(
    "error",
    [
        exceptions.InvalidArgumentError("name", "too long"),
        exceptions.UnknownRobotError("r1"),
        exceptions.TickNotIncreasingError(3, 5),
        ProtocolError("bad", code="too_big", fatal=False),
        ListenError("robot", "h", 1, OSError(98, "in use")),
        exceptions.ServerReplyError("unknown_world", "no world named 'w'"),
        exceptions.LimitExceededError("too many", code="too_many_worlds"),
    ],
    ids=lambda e: type(e).__name__,
)
def test_every_error_pickles_as_raised(error: CommServerError) -> None:
    again = pickle.loads(pickle.dumps(error))
    assert (type(again), str(again), again.code, again.fatal, vars(again)) == (
        type(error),
        str(error),
        error.code,
        error.fatal,
        vars(error),
    )
