"""CommSystem binds its per-delivery operations from its parts onto the instance (so
delegating costs no call), but never over a subclass's override: the trace recorder
overrides ``send`` and ``take_due`` and must see every one of them."""

from __future__ import annotations

from commserver.core import CommSystem, Copy, Kind, SendResult


class Counting(CommSystem):
    def __init__(self) -> None:
        super().__init__(seed=1)
        self.calls: list[str] = []

    def send(self, sender: str, kind: Kind, to: str, content: object) -> SendResult:
        self.calls.append("send")
        return super().send(sender, kind, to, content)

    def take_due(self, name: str, limit: int | None = None) -> list[Copy]:
        self.calls.append("take_due")
        return super().take_due(name, limit)


def test_a_subclass_override_of_a_hot_operation_is_the_one_called() -> None:
    core = Counting()
    core.register("a", 7)
    core.register("b", 7)
    result = core.send("a", Kind.P2P, "b", b"x")
    taken = core.take_due("b")
    assert core.calls == ["send", "take_due"]
    assert result.due_now == ["b"]
    assert [c.message.content for c in taken] == [b"x"]
    assert core.peek_due("b") == []  # not overridden: the part's own, bound
