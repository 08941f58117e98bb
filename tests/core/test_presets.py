"""Parameters set for names that have not registered yet (a scenario set up before the
robots connect): what get_robot shows, and that registration takes them over."""

from __future__ import annotations

import pytest

from commserver.core import BROADCAST_ADDRESS, CommSystem, Kind
from commserver.exceptions import InvalidArgumentError, UnknownRobotError


def test_a_preset_is_shown_unregistered_and_taken_over_by_the_hello() -> None:
    system = CommSystem()
    system.set_robot_range("scout", 5)
    system.shutdown_receive_link("scout")
    preset = system.get_robot("scout")
    assert (preset["registered"], preset["connected"], preset["comm_type"]) == (False, False, 0)
    assert (preset["range"], preset["receive_link"]) == (5, False)
    assert system.list_robots() == []
    assert not system.is_robot_exist("scout")
    assert system.register("scout", 3) is False  # a new robot, not a resume
    record = system.get_robot("scout")
    assert (record["registered"], record["range"], record["receive_link"]) == (True, 5, False)
    assert record["comm_type"] == 3


def test_a_preset_receiver_gets_no_copies_before_it_registers() -> None:
    system = CommSystem()
    system.register("a", 7)
    system.set_robot_range("b", 5)
    result = system.send("a", Kind.BROADCAST, BROADCAST_ADDRESS, "hi")
    assert result.queued == []


def test_pair_parameters_may_name_robots_not_registered_yet() -> None:
    system = CommSystem()
    system.set_robot_delivery_prob("scout-1", "scout-2", 80)
    assert system.list_pairs() == [
        {"robot1": "scout-1", "robot2": "scout-2", "delay": None, "delivery_prob": 80}
    ]
    system.register("scout-1", 7)
    system.register("scout-2", 7)
    assert system.effective_probability("scout-2", "scout-1") == 80


def test_a_preset_name_follows_the_naming_rules() -> None:
    system = CommSystem()
    with pytest.raises(InvalidArgumentError, match="name"):
        system.set_robot_range("bad name", 5)
    with pytest.raises(InvalidArgumentError, match="robot1"):
        system.set_robot_delay("broadcast", "b", 1)


def test_remove_robot_forgets_a_preset_and_its_pairs() -> None:
    system = CommSystem()
    system.set_robot_range("scout", 5)
    system.set_robot_delay("scout", "other", 2)
    system.remove_robot("scout")
    assert system.list_pairs() == []
    with pytest.raises(UnknownRobotError):
        system.get_robot("scout")
