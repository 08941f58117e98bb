"""The hierarchy drawn in exceptions.py is the real one, and fault is apart from fatality."""

from __future__ import annotations

import re

import pytest

from commserver import exceptions
from commserver.exceptions import (
    CapacityError,
    CommServerError,
    ConfigError,
    LimitExceededError,
    ListenError,
    ModelError,
    PeerError,
    ProtocolError,
    RateLimitedError,
    TooManyWorldsError,
    UnknownOpError,
    UnknownWorldError,
    WorldExistsError,
    WorldLostError,
    WorldRemovedError,
)
from commserver.protocol.control_frames import BadRequest


def drawn_tree() -> dict[str, str]:
    """Class name -> its parent, read from the module docstring's drawing."""
    assert exceptions.__doc__ is not None
    parents: dict[str, str] = {}
    stack: list[tuple[int, str]] = []
    for line in exceptions.__doc__.splitlines():
        match = re.match(r"^(\s*(?:[│ ]\s*)*)(?:[├└]── )?([A-Z][A-Za-z]+Error|BadRequest)\b", line)
        if not match:
            continue
        depth = match.start(2)
        while stack and stack[-1][0] >= depth:
            stack.pop()
        if stack:
            parents[match.group(2)] = stack[-1][1]
        stack.append((depth, match.group(2)))
    return parents


def test_the_drawing_matches_the_classes() -> None:
    classes = {**vars(exceptions), "BadRequest": BadRequest}
    drawn = drawn_tree()
    assert len(drawn) >= 15
    for name, parent in drawn.items():
        assert classes[parent] in classes[name].__bases__, (name, parent)


@pytest.mark.parametrize(
    ("error", "fault"),
    [
        (UnknownOpError("x"), ModelError),
        (RateLimitedError("too fast"), ModelError),
        (ProtocolError("bad"), PeerError),
        (CapacityError("full"), CommServerError),
        (ConfigError("bad setting"), CommServerError),
        (UnknownWorldError("nowhere"), ModelError),
        (WorldExistsError("twice"), ModelError),
        (TooManyWorldsError("full"), LimitExceededError),
        (WorldRemovedError("removed"), UnknownWorldError),
        (WorldLostError("its worker died"), UnknownWorldError),
    ],
)
def test_every_deliberate_error_is_in_the_tree(error: CommServerError, fault: type) -> None:
    assert isinstance(error, fault)


def test_server_full_is_not_the_callers_fault() -> None:
    assert not issubclass(CapacityError, PeerError)


def test_whether_to_close_is_the_instances_not_the_classes() -> None:
    assert (ProtocolError("x").fatal, ProtocolError("x", fatal=False).fatal) == (True, False)
    assert ModelError("x").fatal is False


def test_a_listen_error_is_also_an_os_error() -> None:
    assert isinstance(ListenError("robot", "h", 1, OSError(98, "in use")), OSError)


def test_each_world_error_has_its_wire_code() -> None:
    codes = [
        cls("x").code
        for cls in (
            UnknownWorldError,
            WorldExistsError,
            TooManyWorldsError,
            WorldRemovedError,
            WorldLostError,
        )
    ]
    assert codes == [
        "unknown_world",
        "world_exists",
        "too_many_worlds",
        "world_removed",
        "world_lost",
    ]
