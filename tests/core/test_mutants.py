"""The stateful test can fail: broken models, each caught by its reference.

Each mutant is a CommSystem with one rule broken the way an issue named (every copy
lost, delays ignored, multicast sent to everyone; and, for the medium, a message
rejected at the tick boundary that still collides, deafens its half-duplex sender and
uses air time: issue 23 item 4).  The accounting identities and the OCL invariants
alone hold for all of them; the reference comparison catches them.
"""

from __future__ import annotations

import pytest
from hypothesis import HealthCheck, Phase, settings
from hypothesis.stateful import run_state_machine_as_test

from commserver.core import CommSystem, Kind, Message, Reason, SendResult
from commserver.core.radio import expiry
from commserver.core.radio.bandwidth import Entry
from commserver.core.records import RobotRecord
from tests.core.test_stateful import CommModel
from tests.core.test_stateful_radio import MediumCommModel


class LosesEverything(CommSystem):
    def _offer(
        self, message: Message, receiver: RobotRecord, range_limit: float | None
    ) -> Reason | int:
        return Reason.LOST


class IgnoresDelays(CommSystem):
    def set_delay(self, delay: int) -> None:
        super().set_delay(0)

    def set_robot_delay(self, robot1: str, robot2: str, delay: int | None) -> None:
        super().set_robot_delay(robot1, robot2, None)


class MulticastsToEveryone(CommSystem):
    def _fan_out(self, record: RobotRecord, message: Message, result: SendResult) -> None:
        if message.kind is not Kind.MULTICAST:
            super()._fan_out(record, message, result)
            return
        groups = self._groups  # for this message, its group holds every robot
        self._groups = {**groups, message.to: set(self._robots)}
        try:
            super()._fan_out(record, message, result)
        finally:
            self._groups = groups


class RejectedMessageCollides(CommSystem):
    """The medium before issue 23 item 4 (its code as it was): ``_departing`` dropped
    only expired messages, so contention counted every other departing one as on the
    air, and ``_go`` ran the sender checks only afterwards."""

    def _departing(self, name: str, tick: int) -> list[tuple[str, Entry]]:
        queue, rate = self.medium.robot(name).queue, self._rate(name)
        ttl = self.medium.of(name)["expiry.ttl_ticks"]
        out: list[tuple[str, Entry]] = []
        while queue.entries and queue.departure(rate, tick) == tick:
            finish, entry = queue.finish(rate), queue.pop()
            last = expiry.expires(ttl, entry.message.sent_tick)
            if last is not None and tick > last:
                self.tick = tick
                self._drop_message(name, entry.message, Reason.EXPIRED)
                continue
            queue.busy = finish
            out.append((name, entry))
        return out

    def _go(self, name: str, message: Message) -> None:
        reason = self._sender_check(self._robots[name], message.kind, message.to)
        if reason is not None:
            self._drop_message(name, message, reason)
            return
        super()._go(name, message)


QUICK = settings(
    max_examples=200,
    stateful_step_count=50,
    deadline=None,
    phases=[Phase.generate],  # no shrinking: only that it fails matters here
    database=None,
    derandomize=True,  # the same examples every run: a catch that cannot flake
    suppress_health_check=[HealthCheck.too_slow],
)


@pytest.mark.parametrize(
    ("mutant", "model"),
    [
        (LosesEverything, CommModel),
        (IgnoresDelays, CommModel),
        (MulticastsToEveryone, CommModel),
        (RejectedMessageCollides, MediumCommModel),
    ],
)
def test_the_reference_catches_a_broken_model(
    mutant: type[CommSystem], model: type[CommModel]
) -> None:
    machine = type(f"{mutant.__name__}Model", (model,), {"factory": mutant})
    with pytest.raises(AssertionError):
        run_state_machine_as_test(machine, settings=QUICK)
