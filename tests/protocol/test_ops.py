"""Control ops: names and args to core calls, with errors that name what was wrong."""

from __future__ import annotations

import pytest

from commserver.core import CommSystem
from commserver.exceptions import InvalidArgumentError, UnknownRobotError
from commserver.protocol.ops import OPS, UnknownOpError, run_op


@pytest.fixture
def system() -> CommSystem:
    s = CommSystem()
    s.register("a", 3)
    s.register("b", 3)
    return s


def test_minus_one_range_means_unlimited(system: CommSystem) -> None:
    run_op(system, "set_range", {"range": 20})
    assert run_op(system, "set_range", {"range": -1}) == system.get_system()
    assert system.get_system()["range"] is None


def test_robot_setter_answers_with_the_record(system: CommSystem) -> None:
    result = run_op(system, "shutdown_send_link", {"name": "a"})
    assert isinstance(result, dict)
    assert result["send_link"] is False


def test_pair_setter_answers_with_both_pair_parameters(system: CommSystem) -> None:
    assert run_op(system, "set_robot_delay", {"robot1": "b", "robot2": "a", "delay": 2}) == {
        "robot1": "b",
        "robot2": "a",
        "delay": 2,
        "delivery_prob": None,
    }


def test_unknown_op(system: CommSystem) -> None:
    with pytest.raises(UnknownOpError, match="'teleport'"):
        run_op(system, "teleport", {})


def test_missing_argument_is_named(system: CommSystem) -> None:
    with pytest.raises(InvalidArgumentError, match="'delay'") as info:
        run_op(system, "set_delay", {})
    assert info.value.code == "invalid_args"


def test_unexpected_argument_is_named(system: CommSystem) -> None:
    with pytest.raises(InvalidArgumentError, match="'dealy'"):
        run_op(system, "set_delay", {"dealy": 3})


def test_bad_value_is_named_and_changes_nothing(system: CommSystem) -> None:
    with pytest.raises(InvalidArgumentError, match="delay"):
        run_op(system, "set_delay", {"delay": -2})
    assert system.get_system()["delay"] == 0


def test_unknown_robot(system: CommSystem) -> None:
    with pytest.raises(UnknownRobotError, match="'zed'"):
        run_op(system, "get_robot", {"name": "zed"})


def test_every_op_is_listed_with_its_arguments(system: CommSystem) -> None:
    listed = run_op(system, "list_ops", {})
    assert isinstance(listed, dict)
    assert (sorted(listed), listed["set_robot_delay"].split(" -")[0]) == (
        sorted(OPS),
        "set_robot_delay(robot1, robot2, delay)",
    )
