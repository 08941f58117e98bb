"""Control ops: names and args to core calls, with errors that name what was wrong."""

from __future__ import annotations

import inspect
import subprocess
import sys
from pathlib import Path
from typing import Any

import pytest

from commserver.client import ControlClient
from commserver.client.control_client import RADIO_SCOPE_PREFIX, radio_scope
from commserver.core import CommSystem, Kind
from commserver.core.medium import MODELS as MEDIUM_MODELS
from commserver.core.radio import MODELS
from commserver.exceptions import InvalidArgumentError, UnknownOpError, UnknownRobotError
from commserver.protocol.ops import OPS, op_signature, run_op


@pytest.fixture
def system() -> CommSystem:
    s = CommSystem()
    s.register("a", 3)
    s.register("b", 3)
    return s


def test_minus_one_range_means_not_set_so_the_robots_own_range_applies(
    system: CommSystem,
) -> None:
    # The words match the rule: -1 is "not set", and ranges add up (User Manual 4.2).
    run_op(system, "set_robot_range", {"name": "a", "range": 5})
    run_op(system, "set_range", {"range": -1})
    system.update_geometry([["a", "b", 6.0]])
    assert system.send("a", Kind.P2P, "b", "x").queued == []  # 6 > 5: out of range
    assert "not set" in op_signature("set_range")


def test_minus_one_range_is_stored_as_not_set(system: CommSystem) -> None:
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


def _state(system: CommSystem) -> object:
    """Everything a control panel can read, as one comparable value."""
    return (
        system.get_system(),
        system.list_pairs(),
        system.list_groups(),
        [system.get_robot(n) for n in system.list_robots()],
        system.snapshot_stats(),
    )


# A sample value for each argument name an op may take (robots a and b are registered).
SAMPLE: dict[str, object] = {
    "name": "a",
    "robot1": "a",
    "robot2": "b",
    "sender": "a",
    "receiver": "b",
    "group": "g",
    "query": {"top": 5},
}
READ_PREFIXES = ("get_", "list_", "is_")


def sample_args(op: str) -> dict[str, object]:
    missing = [arg for arg, _ in OPS[op].args if arg not in SAMPLE and arg not in OPS[op].defaults]
    assert not missing, f"add a sample value for {missing} to SAMPLE"
    return {arg: SAMPLE[arg] for arg, _ in OPS[op].args if arg in SAMPLE}


@pytest.mark.parametrize(
    "op", sorted(name for name, spec in OPS.items() if spec.read_only and not spec.server)
)  # the server ops (worlds) run on a WorldHost: tests/server/test_worlds.py
def test_a_read_only_op_changes_nothing(system: CommSystem, op: str) -> None:
    # Item 9.5: get_robot_delay and get_robot_delivery_prob used to store an empty
    # pair record, which list_pairs then showed and which took sends off their fast path.
    before = _state(system)
    run_op(system, op, sample_args(op))
    assert _state(system) == before


def test_reading_an_unset_pair_stores_nothing(system: CommSystem) -> None:
    assert run_op(system, "get_robot_delay", {"robot1": "a", "robot2": "b"}) is None
    assert run_op(system, "get_robot_delivery_prob", {"robot1": "b", "robot2": "a"}) is None
    assert system.list_pairs() == []


def test_a_pair_unset_again_is_gone_from_list_pairs(system: CommSystem) -> None:
    run_op(system, "set_robot_delay", {"robot1": "b", "robot2": "a", "delay": 2})
    assert system.list_pairs() == [
        {"robot1": "a", "robot2": "b", "delay": 2, "delivery_prob": None}
    ]
    run_op(system, "set_robot_delay", {"robot1": "a", "robot2": "b", "delay": None})
    assert system.list_pairs() == []


def test_an_op_is_read_only_exactly_when_its_name_says_it_reads() -> None:
    read_only = {name for name, spec in OPS.items() if spec.read_only}
    reads = {
        name for name in OPS if name.startswith(READ_PREFIXES) or name in ("stats", "link_stats")
    }
    assert read_only == reads
    assert {"get_robot_delay", "get_robot_delivery_prob", "list_pairs", "get_config"} <= reads


def test_every_op_is_a_control_client_method_with_the_same_arguments() -> None:
    # One table: the ControlClient's methods are checked against it, both ways.
    methods = {
        name
        for name, member in inspect.getmembers(ControlClient, inspect.iscoroutinefunction)
        if not name.startswith("_")
        and name not in {"connect", "close", "request", "send_frame", "reply"}
    }
    # The per-model radio and medium ops (set_/get_ + scope + model) are one typed method
    # pair per model (client/models.py), the scope a keyword; set_radio/get_radio too.
    per_model = {
        f"{verb}_{prefix}{model}": (verb, model, prefix)
        for verb in ("set", "get")
        for model in (*MODELS, *MEDIUM_MODELS)
        for prefix in RADIO_SCOPE_PREFIX.values()
        if f"{verb}_{prefix}{model}" in OPS
    }
    typed = {f"{verb}_{model}" for verb, model, _ in per_model.values()}
    assert methods - {"set_radio", "get_radio"} == (set(OPS) - set(per_model)) | typed
    for name, spec in OPS.items():
        if name in per_model:
            where = {arg: "x" for arg, _ in spec.args if arg != "params"}
            assert radio_scope(where) == per_model[name][2], name
            continue
        parameters = list(inspect.signature(getattr(ControlClient, name)).parameters)[1:]
        assert parameters == [arg for arg, _ in spec.args], name


SCOPE_KEYWORD: dict[str, dict[str, Any]] = {
    "": {},
    "robot_": {"robot": "a"},
    "pair_": {"pair": ("a", "b")},
    "link_": {"link": ("a", "b")},
}


async def test_every_per_model_op_is_reached_by_its_typed_method_with_the_op_s_arguments() -> None:
    # Each set_/get_ + scope + model op of the table, called through its typed method with
    # that scope's keyword, is the request of that op name with exactly the op's arguments.
    sent: list[tuple[str, dict[str, Any]]] = []

    class Recording(ControlClient):
        async def request(self, op: str, **args: Any) -> Any:
            sent.append((op, args))
            return {}

    panel = Recording()
    for verb in ("set", "get"):
        for model in (*MODELS, *MEDIUM_MODELS):
            for prefix, scope in SCOPE_KEYWORD.items():
                op = f"{verb}_{prefix}{model}"
                method = getattr(panel, f"{verb}_{model}")
                if op not in OPS:
                    with pytest.raises(TypeError):  # the method has no such scope keyword
                        await method(*([{}] if verb == "set" else []), **scope)
                    continue
                await method(*([{"k": 1}] if verb == "set" else []), **scope)
                name, args = sent.pop()
                assert name == op
                assert sorted(args) == sorted(arg for arg, _ in OPS[op].args)


async def test_a_typed_model_method_refuses_two_scopes_at_once() -> None:
    panel = ControlClient()
    with pytest.raises(ValueError, match="give one of robot=, pair=, link="):
        await panel.set_path_loss({}, robot="a", link=("a", "b"))


def test_the_typed_model_methods_are_generated_from_the_current_tables() -> None:
    script = Path(__file__).resolve().parents[2] / "scripts" / "gen_client_models.py"
    result = subprocess.run([sys.executable, str(script), "--check"], check=False)
    assert result.returncode == 0, "stale: run python scripts/gen_client_models.py"


def test_reset_restores_defaults_and_keeps_robots(system: CommSystem) -> None:
    fresh = CommSystem()
    fresh.register("a", 3)
    fresh.register("b", 3)
    system.set_delay(3)
    system.set_delivery_prob(50)
    system.set_robot_range("a", 4)
    system.set_robot_delay("a", "b", 2)
    system.set_robot_range("later", 1)
    system.add_to_group("g", "a")
    system.send("a", Kind.P2P, "b", "x")
    assert run_op(system, "reset", {}) == {"removed": []}
    assert _state(system) == _state(fresh)
    with pytest.raises(UnknownRobotError):
        system.get_robot("later")  # the preset went too


def test_reset_restarts_the_draws_of_a_fresh_server() -> None:
    # Message numbers restart, so the same sends after a reset meet the same draws.
    def losses(system: CommSystem) -> list[list[str]]:
        system.set_delivery_prob(50)
        return [system.send("a", Kind.BROADCAST, "broadcast", i).queued for i in range(20)]

    system = CommSystem(seed=3)
    for name in ("a", "b", "c"):
        system.register(name, 1)
    first = losses(system)
    run_op(system, "reset", {})
    assert losses(system) == first


def test_reset_puts_the_radio_models_back_to_their_defaults(system: CommSystem) -> None:
    before = run_op(system, "get_link_radio", {"sender": "a", "receiver": "b"})
    run_op(system, "set_path_loss", {"params": {"kind": "log_distance"}})
    run_op(system, "set_link_jitter", {"sender": "a", "receiver": "b", "params": {"amount": 2}})
    run_op(system, "set_link_stats", {"enabled": True})
    system.send("a", Kind.P2P, "b", "x")
    run_op(system, "reset", {})
    assert run_op(system, "get_link_radio", {"sender": "a", "receiver": "b"}) == before
    assert run_op(system, "link_stats", {"query": {"top": 5}}) == {"enabled": False, "links": []}


def test_reset_may_remove_every_robot(system: CommSystem) -> None:
    assert run_op(system, "reset", {"remove_robots": True}) == {"removed": ["a", "b"]}
    assert system.list_robots() == []


def test_reset_refuses_a_non_boolean(system: CommSystem) -> None:
    with pytest.raises(InvalidArgumentError, match="remove_robots"):
        run_op(system, "reset", {"remove_robots": "yes"})


def test_get_config_reports_the_seed() -> None:
    config = run_op(CommSystem(seed=42, queue_limit=7), "get_config", {})
    assert isinstance(config, dict)
    assert (config["seed"], config["queue_limit"]) == (42, 7)
