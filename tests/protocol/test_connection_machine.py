"""A stateful test of the robot ``Connection`` against a reference model of the table.

Hypothesis drives one connection with hello, ping, an unknown frame, bytes that are
not msgpack, bye, a kick and EOF in any order; the model (a few lines per input, read
straight off protocol/robot.md) says what the peer must read and which state follows.
"""

from __future__ import annotations

from typing import Any

from hypothesis import settings
from hypothesis import strategies as st
from hypothesis.stateful import RuleBasedStateMachine, invariant, precondition, rule

from commserver.protocol.connection import State
from commserver.protocol.framing import HEADER
from tests.protocol.driver import Hub, frame

HELLO = frame(type="hello", name="m", comm_type=7)


class Model:
    """What the connection should do, by the table."""

    def __init__(self) -> None:
        self.state = State.AWAIT_HELLO
        self.eof = False

    def frame(self, answer_open: dict[str, Any] | None, *, hello: bool = False) -> list[Any]:
        if self.state is State.CLOSING:
            return []
        if self.state is State.AWAIT_HELLO:
            if hello:
                self.state = State.OPEN
                return ["welcome"]
            self.state = State.CLOSING
            return [("error", "hello_required")]
        if answer_open is None:  # bye
            self.state = State.CLOSING
            return []
        return [answer_open["expect"]]

    def final(self, code: str) -> list[Any]:
        if self.state is State.CLOSING:
            return []
        self.state = State.CLOSING
        return [("error", code)]


class ConnectionMachine(RuleBasedStateMachine):
    def __init__(self) -> None:
        super().__init__()
        self.driver = Hub().connect("robot")
        self.model = Model()

    def check(self, expected: list[Any]) -> None:
        got = []
        for f in self.driver.read():
            got.append(("error", f["code"]) if f["type"] == "error" else f["type"])
        assert got == expected

    @precondition(lambda self: not self.model.eof)
    @rule()
    def hello(self) -> None:
        self.driver.feed(HELLO)
        expected = self.model.frame({"expect": ("error", "invalid_message")}, hello=True)
        self.check(expected)

    @precondition(lambda self: not self.model.eof)
    @rule(ident=st.integers(0, 9))
    def ping(self, ident: int) -> None:
        self.driver.feed(frame(type="ping", id=ident))
        self.check(self.model.frame({"expect": "pong"}))

    @precondition(lambda self: not self.model.eof)
    @rule()
    def unknown(self) -> None:
        self.driver.feed(frame(type="warp"))
        self.check(self.model.frame({"expect": ("error", "unknown_type")}))

    @precondition(lambda self: not self.model.eof)
    @rule()
    def garbage(self) -> None:
        self.driver.feed(HEADER.pack(1) + b"\xc1")
        self.check(self.model.final("not_msgpack"))

    @precondition(lambda self: not self.model.eof)
    @rule()
    def bye(self) -> None:
        self.driver.feed(frame(type="bye"))
        self.check(self.model.frame(None))

    @rule()
    def kick(self) -> None:
        self.driver.conn.kick("removed", "the control panel removed this robot")
        self.driver.pump()
        self.check(self.model.final("removed"))

    @precondition(lambda self: not self.model.eof)
    @rule()
    def eof(self) -> None:
        self.driver.eof()
        self.model.eof = True
        if self.model.state is not State.CLOSING:
            self.model.state = State.CLOSING
        self.check([])

    @invariant()
    def same_state(self) -> None:
        assert self.driver.conn.state is self.model.state
        assert self.driver.conn.close_expected() == (self.model.state is State.CLOSING)


ConnectionMachine.TestCase.settings = settings(max_examples=150, stateful_step_count=12)
TestConnectionMachine = ConnectionMachine.TestCase
