"""The stateful test can fail: three broken models, each caught by its reference.

Each mutant is a CommSystem with one rule broken the way the issue named (every copy
lost, delays ignored, multicast sent to everyone).  The accounting identities and the
OCL invariants alone hold for all three; the reference comparison catches them.
"""

from __future__ import annotations

import pytest
from hypothesis import HealthCheck, Phase, settings
from hypothesis.stateful import run_state_machine_as_test

from commserver.core import CommSystem, Kind, Message, Reason, SendResult
from commserver.core.records import RobotRecord
from tests.core.test_stateful import CommModel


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


QUICK = settings(
    max_examples=200,
    stateful_step_count=50,
    deadline=None,
    phases=[Phase.generate],  # no shrinking: only that it fails matters here
    database=None,
    suppress_health_check=[HealthCheck.too_slow],
)


@pytest.mark.parametrize("mutant", [LosesEverything, IgnoresDelays, MulticastsToEveryone])
def test_the_reference_catches_a_broken_model(mutant: type[CommSystem]) -> None:
    machine = type(f"{mutant.__name__}Model", (CommModel,), {"factory": mutant})
    with pytest.raises(AssertionError):
        run_state_machine_as_test(machine, settings=QUICK)
