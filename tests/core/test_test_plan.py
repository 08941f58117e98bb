"""The thesis's test plan (Chapter 7): unit tests T-001..T-021 and scenarios 1-16.

Each test is named after its row and asserts the pass criteria; the fail criteria
are the negations, asserted where they say something the pass criteria do not.
"""

from __future__ import annotations

import pytest

from commserver.core import BROADCAST_ADDRESS, Capability, CommSystem, Kind, Reason
from commserver.exceptions import InvalidArgumentError, NameInUseError, UnknownRobotError

BOTH = 3  # the seed's BROADCASTANDP2P
PROBABILITY_DRAWS = 10_000
# Binomial sd at n = 10,000 is at most 0.005; 0.015 is three of them.
PROBABILITY_TOLERANCE = 0.015


def contents(system: CommSystem, name: str) -> list[object]:
    return [c.message.content for c in system.take_due(name)]


def robots(system: CommSystem, *names: str, comm_type: int = BOTH) -> None:
    for name in names:
        system.register(name, comm_type)


# --- 7.1 unit tests -----------------------------------------------------------------
@pytest.mark.parametrize(
    ("comm_type", "broadcast", "p2p"), [(1, True, False), (2, False, True), (3, True, True)]
)
def test_t001_register_robot(
    system: CommSystem, comm_type: int, broadcast: bool, p2p: bool
) -> None:
    system.register("robotA", comm_type)
    record = system.get_robot("robotA")
    assert (record["name"], system.list_robots()) == ("robotA", ["robotA"])
    capability = Capability(record["comm_type"])  # type: ignore[arg-type]
    assert (bool(capability & Capability.BROADCAST), bool(capability & Capability.P2P)) == (
        broadcast,
        p2p,
    )


def test_t001_register_robot_fails_on_duplicate_name(system: CommSystem) -> None:
    system.register("robotA", 1)
    with pytest.raises(NameInUseError, match="robotA"):
        system.register("robotA", 2)
    assert system.list_robots() == ["robotA"]


def test_t002_sending_broadcast_message(system: CommSystem) -> None:
    robots(system, "a", "b", "c", "d")
    system.send("a", Kind.BROADCAST, BROADCAST_ADDRESS, "hi")
    assert [len(r.queue) for r in system.records()] == [0, 1, 1, 1]


def test_t003_sending_point_to_point_message(system: CommSystem) -> None:
    robots(system, "a", "b", "c")
    payload = {"x": [1, 2, 3]}
    system.send("a", Kind.P2P, "b", payload)
    queued = {r.name: [c.message.content for c in r.queue] for r in system.records()}
    assert queued == {"a": [], "b": [payload], "c": []}


def test_t004_receiving_broadcast_message(system: CommSystem) -> None:
    robots(system, "a", "b")
    system.send("a", Kind.BROADCAST, BROADCAST_ADDRESS, "now")
    system.set_delay(2)
    system.send("a", Kind.BROADCAST, BROADCAST_ADDRESS, "later")
    assert contents(system, "b") == ["now"]
    assert system.get_robot("b")["queued"] == 1


def test_t005_receiving_point_to_point_message(system: CommSystem) -> None:
    robots(system, "a", "b", "c")
    system.send("a", Kind.P2P, "b", "for-b")
    system.send("a", Kind.P2P, "c", "for-c")
    taken = system.take_due("b")
    assert [(c.receiver, c.message.to, c.message.content) for c in taken] == [("b", "b", "for-b")]
    assert system.get_robot("b")["queued"] == 0


def test_t006_start_up_all_links(system: CommSystem) -> None:
    system.shutdown_all_links()
    system.startup_all_links()
    assert system.get_system()["link_enabled"] is True


def test_t007_shutdown_all_links(system: CommSystem) -> None:
    system.shutdown_all_links()
    assert system.get_system()["link_enabled"] is False


def test_t008_set_system_range(system: CommSystem) -> None:
    system.set_range(20)
    assert system.get_system()["range"] == 20


def test_t009_set_system_delay(system: CommSystem) -> None:
    system.set_delay(3)
    assert system.get_system()["delay"] == 3


def test_t010_set_system_delivery_probability(system: CommSystem) -> None:
    system.set_delivery_prob(75)
    assert system.get_system()["delivery_prob"] == 75


def test_t011_start_up_robots_send_link(system: CommSystem) -> None:
    robots(system, "a")
    system.shutdown_send_link("a")
    system.startup_send_link("a")
    assert system.get_robot("a")["send_link"] is True


def test_t012_shutdown_robots_send_link(system: CommSystem) -> None:
    robots(system, "a")
    system.shutdown_send_link("a")
    assert system.get_robot("a")["send_link"] is False


def test_t013_start_up_robots_receive_link(system: CommSystem) -> None:
    robots(system, "a")
    system.shutdown_receive_link("a")
    system.startup_receive_link("a")
    assert system.get_robot("a")["receive_link"] is True


def test_t014_shutdown_robots_receive_link(system: CommSystem) -> None:
    robots(system, "a")
    system.shutdown_receive_link("a")
    assert system.get_robot("a")["receive_link"] is False


def test_t015_enable_broadcast_capability(system: CommSystem) -> None:
    robots(system, "a", comm_type=2)
    system.enable_broadcast("a")
    assert system.get_robot("a")["comm_type"] == 3


def test_t016_disable_broadcast_capability(system: CommSystem) -> None:
    robots(system, "a")
    system.disable_broadcast("a")
    assert system.get_robot("a")["comm_type"] == 2


def test_t017_enable_point_to_point_capability(system: CommSystem) -> None:
    robots(system, "a", comm_type=1)
    system.enable_p2p("a")
    assert system.get_robot("a")["comm_type"] == 3


def test_t018_disable_point_to_point_capability(system: CommSystem) -> None:
    robots(system, "a")
    system.disable_p2p("a")
    assert system.get_robot("a")["comm_type"] == 1


def test_t019_set_robot_range(system: CommSystem) -> None:
    robots(system, "a")
    system.set_robot_range("a", 15)
    assert system.get_robot("a")["range"] == 15


def test_t020_set_robot_delay_applies_both_ways(system: CommSystem) -> None:
    robots(system, "robot1", "robot2")
    system.set_robot_delay("robot1", "robot2", 4)
    assert (
        system.get_robot_delay("robot1", "robot2"),
        system.get_robot_delay("robot2", "robot1"),
    ) == (4, 4)


def test_t021_set_robot_delivery_probability_applies_both_ways(system: CommSystem) -> None:
    robots(system, "robot1", "robot2")
    system.set_robot_delivery_prob("robot2", "robot1", 40)
    assert (
        system.get_robot_delivery_prob("robot1", "robot2"),
        system.get_robot_delivery_prob("robot2", "robot1"),
    ) == (40, 40)


def test_robot_level_operation_on_unknown_robot_names_it(system: CommSystem) -> None:
    # Links and range may be preset for a name not registered yet; a capability needs
    # the robot itself (its comm_type comes with its hello).
    with pytest.raises(UnknownRobotError, match="'ghost'"):
        system.disable_broadcast("ghost")


@pytest.mark.parametrize("bad", [-1, 101, float("nan"), float("inf"), "50", True])
def test_bad_probability_is_refused_and_changes_nothing(system: CommSystem, bad: object) -> None:
    system.set_delivery_prob(60)
    with pytest.raises(InvalidArgumentError, match="prob"):
        system.set_delivery_prob(bad)  # type: ignore[arg-type]
    assert system.get_system()["delivery_prob"] == 60


# --- 7.2 integration scenarios ------------------------------------------------------
def broadcast_round(system: CommSystem, names: list[str]) -> dict[str, set[str]]:
    """Every robot broadcasts once; returns receiver -> senders heard at this tick."""
    for name in names:
        system.send(name, Kind.BROADCAST, BROADCAST_ADDRESS, name)
    return {n: {c.sender for c in system.take_due(n)} for n in names}


NAMES = ["a", "b", "c", "d"]


def test_scenario_01_default_broadcast(system: CommSystem) -> None:
    robots(system, *NAMES, comm_type=1)
    heard = broadcast_round(system, NAMES)
    assert heard == {n: set(NAMES) - {n} for n in NAMES}


def test_scenario_02_disable_broadcast_capability(system: CommSystem) -> None:
    robots(system, *NAMES, comm_type=1)
    system.disable_broadcast("d")
    heard = broadcast_round(system, NAMES)
    assert heard == {"a": {"b", "c"}, "b": {"a", "c"}, "c": {"a", "b"}, "d": set()}


def test_scenario_03_default_point_to_point(system: CommSystem) -> None:
    robots(system, *NAMES, comm_type=2)
    system.send("a", Kind.P2P, "c", "hello c")
    assert {n: contents(system, n) for n in NAMES} == {"a": [], "b": [], "c": ["hello c"], "d": []}


def test_scenario_04_disable_point_to_point_capability(system: CommSystem) -> None:
    robots(system, *NAMES, comm_type=2)
    system.disable_p2p("d")
    to_d = system.send("a", Kind.P2P, "d", "to d")
    from_d = system.send("d", Kind.P2P, "a", "from d")
    assert (to_d.dropped, from_d.rejected) == ({Reason.NO_CAPABILITY: 1}, Reason.NO_CAPABILITY)
    assert {n: contents(system, n) for n in NAMES} == {n: [] for n in NAMES}


def test_scenario_05_disable_system_link(system: CommSystem) -> None:
    robots(system, *NAMES)
    system.shutdown_all_links()
    system.send("a", Kind.P2P, "b", "p2p")
    assert broadcast_round(system, NAMES) == {n: set() for n in NAMES}


def test_scenario_06_disable_outgoing_link(system: CommSystem) -> None:
    robots(system, *NAMES)
    system.shutdown_send_link("a")
    assert system.send("a", Kind.P2P, "b", "x").rejected is Reason.SEND_LINK_DOWN
    heard = broadcast_round(system, NAMES)
    assert all("a" not in senders for senders in heard.values())


def test_scenario_07_disable_incoming_link(system: CommSystem) -> None:
    robots(system, *NAMES)
    system.shutdown_receive_link("b")
    system.send("a", Kind.P2P, "b", "x")
    heard = broadcast_round(system, NAMES)
    assert heard["b"] == set()
    assert heard["a"] == {"b", "c", "d"}


def deliver_tick(system: CommSystem, sender: str, receiver: str, until: int = 20) -> int | None:
    """Send p2p at the current tick; return the tick at which the receiver got it."""
    system.send(sender, Kind.P2P, receiver, "timed")
    for _ in range(until):
        taken = system.take_due(receiver)
        if taken:
            assert taken[0].received_tick == system.tick
            return system.tick
        system.advance(system.tick + 1)
    return None


def test_scenario_08_system_delay(system: CommSystem) -> None:
    robots(system, "a", "b")
    system.advance(5)
    system.set_delay(3)
    assert deliver_tick(system, "a", "b") == 5 + 3


def test_scenario_09_robot_delay(system: CommSystem) -> None:
    robots(system, "a", "b")
    system.advance(5)
    system.set_robot_delay("a", "b", 2)
    assert deliver_tick(system, "a", "b") == 5 + 2


def test_scenario_10_system_and_robot_delay(system: CommSystem) -> None:
    robots(system, "a", "b")
    system.advance(5)
    system.set_delay(3)
    system.set_robot_delay("b", "a", 2)
    assert deliver_tick(system, "a", "b") == 5 + 3 + 2


def place_on_line(system: CommSystem) -> None:
    """a at 0, b at 5, c at 10, d at 20 on the x axis."""
    system.update_geometry(positions={"a": [0, 0], "b": [5, 0], "c": [10, 0], "d": [20, 0]})


def test_scenario_11_system_range(system: CommSystem) -> None:
    robots(system, *NAMES)
    place_on_line(system)
    system.set_range(10)
    system.send("a", Kind.BROADCAST, BROADCAST_ADDRESS, "x")
    assert {n for n in NAMES if contents(system, n)} == {"b", "c"}


def test_scenario_12_robot_range(system: CommSystem) -> None:
    robots(system, *NAMES)
    place_on_line(system)
    system.set_robot_range("a", 5)
    system.send("a", Kind.BROADCAST, BROADCAST_ADDRESS, "x")
    assert {n for n in NAMES if contents(system, n)} == {"b"}


def test_scenario_13_system_and_robot_range_add_up(system: CommSystem) -> None:
    robots(system, *NAMES)
    place_on_line(system)
    system.set_range(5)
    system.set_robot_range("a", 5)
    result = system.send("a", Kind.BROADCAST, BROADCAST_ADDRESS, "x")
    assert {n for n in NAMES if contents(system, n)} == {"b", "c"}
    assert result.dropped == {Reason.OUT_OF_RANGE: 1}


def delivered_fraction(system: CommSystem) -> float:
    """a sends b PROBABILITY_DRAWS point-to-point messages; the fraction b gets."""
    delivered = 0
    for _ in range(PROBABILITY_DRAWS):
        system.send("a", Kind.P2P, "b", None)
        delivered += len(system.take_due("b"))
    return delivered / PROBABILITY_DRAWS


def test_scenario_14_system_delivery_probability(system: CommSystem) -> None:
    robots(system, "a", "b")
    system.set_delivery_prob(30)
    assert delivered_fraction(system) == pytest.approx(0.30, abs=PROBABILITY_TOLERANCE)


def test_scenario_15_robot_delivery_probability(system: CommSystem) -> None:
    robots(system, "a", "b")
    system.set_robot_delivery_prob("a", "b", 70)
    assert delivered_fraction(system) == pytest.approx(0.70, abs=PROBABILITY_TOLERANCE)


def test_scenario_16_system_and_robot_probability_average(system: CommSystem) -> None:
    robots(system, "a", "b")
    system.set_delivery_prob(30)
    system.set_robot_delivery_prob("a", "b", 70)
    assert delivered_fraction(system) == pytest.approx(0.50, abs=PROBABILITY_TOLERANCE)


@pytest.mark.parametrize(("prob", "expected"), [(0, 0.0), (100, 1.0)])
def test_probability_extremes_are_exact(system: CommSystem, prob: int, expected: float) -> None:
    robots(system, "a", "b")
    system.set_delivery_prob(prob)
    assert delivered_fraction(system) == expected
