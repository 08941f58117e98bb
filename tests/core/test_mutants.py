"""The stateful test can fail: broken models, each caught by its reference.

Each mutant is a CommSystem built with one of its parts swapped for a copy with one
rule broken the way an issue named (every copy lost, delays ignored, multicast sent to
everyone; and, for the medium, a message rejected at the tick boundary that still
collides, deafens its half-duplex sender and uses air time: issue 23 item 4).  The
accounting identities and the OCL invariants alone hold for all of them; the reference
comparison catches them.
"""

from __future__ import annotations

from collections.abc import Callable
from functools import partial

import pytest
from hypothesis import HealthCheck, Phase, settings
from hypothesis.stateful import run_state_machine_as_test

from commserver.core import CommSystem, Kind, Message, Reason, SendResult
from commserver.core.medium_path import MediumPath
from commserver.core.radio import expiry
from commserver.core.radio.bandwidth import Entry
from commserver.core.records import RobotRecord
from commserver.core.slot import Slot
from commserver.core.system import Parts
from commserver.core.thesis_params import ThesisParams
from commserver.core.traffic import Traffic
from tests.core.test_stateful import CommModel
from tests.core.test_stateful_radio import MediumCommModel


class LosesEverything(Traffic):
    def _offer(
        self, message: Message, receiver: RobotRecord, range_limit: float | None
    ) -> Reason | int:
        return Reason.LOST


class IgnoresDelays(ThesisParams):
    def set_delay(self, delay: int) -> None:
        super().set_delay(0)

    def set_robot_delay(self, robot1: str, robot2: str, delay: int | None) -> None:
        super().set_robot_delay(robot1, robot2, None)


class MulticastsToEveryone(Traffic):
    def _fan_out(self, record: RobotRecord, message: Message, result: SendResult) -> None:
        if message.kind is not Kind.MULTICAST:
            super()._fan_out(record, message, result)
            return
        state = self._state
        groups = state.groups  # for this message, its group holds every robot
        state.groups = {**groups, message.to: set(state.robots)}
        try:
            super()._fan_out(record, message, result)
        finally:
            state.groups = groups


class RejectedMessageCollides(MediumPath):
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
                self._state.tick = tick
                self.drop_message(name, entry.message, Reason.EXPIRED)
                continue
            queue.busy = finish
            out.append((name, entry))
        return out

    def _go(self, name: str, message: Message, slot: Slot) -> None:
        reason = self._rules.sender_check(self._state.robots[name], message.kind, message.to)
        if reason is not None:
            self.drop_message(name, message, reason)
            return
        super()._go(name, message, slot)


def with_part(**part: type[object]) -> Callable[..., CommSystem]:
    """A CommSystem factory whose named part is the mutant (the rest as shipped)."""
    return partial(CommSystem, parts=Parts(**part))  # type: ignore[arg-type]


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
    ("part", "mutant", "model"),
    [
        ("traffic", LosesEverything, CommModel),
        ("thesis_params", IgnoresDelays, CommModel),
        ("traffic", MulticastsToEveryone, CommModel),
        ("medium_path", RejectedMessageCollides, MediumCommModel),
    ],
)
def test_the_reference_catches_a_broken_model(
    part: str, mutant: type[object], model: type[CommModel]
) -> None:
    factory = with_part(**{part: mutant})
    assert isinstance(getattr(factory(), f"_{part}"), mutant)  # the mutant is the one in use
    machine = type(f"{mutant.__name__}Model", (model,), {"factory": staticmethod(factory)})
    with pytest.raises(AssertionError):
        run_state_machine_as_test(machine, settings=QUICK)
