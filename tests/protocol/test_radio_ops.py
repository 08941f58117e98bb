"""Radio v2 ops: one per model and scope, in list_ops; bad values get invalid_args naming
the argument, and a refused op changes nothing."""

from __future__ import annotations

from typing import Any

import pytest

from commserver.core import CommSystem
from commserver.core.radio import MODELS, ROLE_MODELS
from commserver.exceptions import InvalidArgumentError
from commserver.protocol.ops import OPS, run_op


@pytest.fixture
def system() -> CommSystem:
    s = CommSystem()
    for name in ("a", "b"):
        s.register(name, 3)
    return s


def test_every_model_has_a_setter_and_getter_at_every_scope() -> None:
    listing = run_op(CommSystem(), "list_ops", {})
    assert isinstance(listing, dict)
    for model in MODELS:
        scopes = ["", "pair_", "link_"] + (["robot_"] if model in ROLE_MODELS else [])
        for prefix in scopes:
            for verb in ("set", "get"):
                assert f"{verb}_{prefix}{model}" in listing
    for op in ("get_link_radio", "set_link_stats", "link_stats"):
        assert op in OPS


@pytest.mark.parametrize(
    ("op", "args", "argument"),
    [
        ("set_path_loss", {"params": {"shadowing_sigma_db": -1}}, "params.shadowing_sigma_db"),
        ("set_burst_loss", {"params": {"p": 1.5}}, "params.p"),
        ("set_burst_loss", {"params": {"r": -0.1}}, "params.r"),
        ("set_path_loss", {"params": {"kind": "two_ray"}}, "params.kind"),
        ("set_reception", {"params": {"kind": "psk8"}}, "params.kind"),
        ("set_jitter", {"params": {"order": "random"}}, "params.order"),
        ("set_reorder", {"params": {"gap": 0}}, "params.gap"),
        ("set_duplication", {"params": {"prob": 99}}, "params.prob"),
        ("set_path_loss", {"params": {"exponents": [1, 2]}}, "params.exponents"),
        ("set_path_loss", {"params": {"warp": 9}}, "params.warp"),
        ("set_ramp", {"params": [1, 2]}, "params"),
        ("set_robot_path_loss", {"name": "a", "params": {"exponent": 3}}, "params.exponent"),
        ("set_pair_jitter", {"robot1": "a", "robot2": "a", "params": {}}, "robot2"),
        ("link_stats", {"query": {"top": 0}}, "query.top"),
        ("link_stats", {"query": {"colour": "red"}}, "query"),
        ("set_link_stats", {"enabled": "yes"}, "enabled"),
        ("set_propagation", {"params": {"speed": float("nan")}}, "params.speed"),
    ],
)
def test_bad_values_name_the_argument_and_change_nothing(
    system: CommSystem, op: str, args: dict[str, Any], argument: str
) -> None:
    run_op(system, "set_path_loss", {"params": {"kind": "log_distance"}})
    before = system.effective_radio("a", "b")
    with pytest.raises(InvalidArgumentError) as info:
        run_op(system, op, args)
    assert info.value.code == "invalid_args"
    assert info.value.argument == argument
    assert system.effective_radio("a", "b") == before


def test_a_name_not_registered_yet_is_accepted_as_a_profile_accepts_it(
    system: CommSystem,
) -> None:
    args = {"sender": "a", "receiver": "ghost", "params": {"amount": 2}}
    assert run_op(system, "set_link_jitter", args) == {"amount": 2.0}
    assert run_op(system, "set_robot_jitter", {"name": "ghost", "params": {"amount": 1}})
    system.register("ghost", 7)  # registering later: the settings are already there
    jitter = system.effective_radio("a", "ghost")["models"]
    assert isinstance(jitter, dict)
    assert jitter["jitter"]["amount"] == {"value": 2.0, "source": "link"}


def test_a_bad_robot_name_is_refused_naming_its_argument(system: CommSystem) -> None:
    with pytest.raises(InvalidArgumentError, match=r"^receiver: may contain only"):
        run_op(system, "set_link_jitter", {"sender": "a", "receiver": "gh ost", "params": {}})
    with pytest.raises(InvalidArgumentError, match=r"^robot2: must name a robot other than a"):
        run_op(system, "set_pair_jitter", {"robot1": "a", "robot2": "a", "params": {}})


def test_a_setter_answers_with_its_scope_and_null_unsets(system: CommSystem) -> None:
    args = {"sender": "a", "receiver": "b", "params": {"amount": 2, "kind": "normal"}}
    assert run_op(system, "set_link_jitter", args) == {"amount": 2.0, "kind": "normal"}
    args["params"] = {"kind": None}
    assert run_op(system, "set_link_jitter", args) == {"amount": 2.0}
    assert run_op(system, "get_link_jitter", {"sender": "b", "receiver": "a"}) == {}


def test_effective_parameters_say_where_each_value_came_from(system: CommSystem) -> None:
    run_op(system, "set_path_loss", {"params": {"kind": "log_distance", "exponent": 3}})
    run_op(system, "set_robot_path_loss", {"name": "a", "params": {"tx_power_dbm": 10}})
    run_op(system, "set_pair_path_loss", {"robot1": "b", "robot2": "a", "params": {"exponent": 2}})
    run_op(
        system,
        "set_link_path_loss",
        {"sender": "a", "receiver": "b", "params": {"ref_loss_db": 30}},
    )
    run_op(system, "set_robot_reception", {"name": "b", "params": {"sensitivity_dbm": -80}})
    view = run_op(system, "get_link_radio", {"sender": "a", "receiver": "b"})
    assert isinstance(view, dict)
    path_loss, reception = view["models"]["path_loss"], view["models"]["reception"]
    assert path_loss["kind"] == {"value": "log_distance", "source": "system"}
    assert path_loss["exponent"] == {"value": 2.0, "source": "pair"}
    assert path_loss["ref_loss_db"] == {"value": 30.0, "source": "link"}
    assert path_loss["tx_power_dbm"] == {"value": 10.0, "source": "robot:sender"}
    assert path_loss["ref_distance"] == {"value": 1.0, "source": "default"}
    assert reception["sensitivity_dbm"] == {"value": -80.0, "source": "robot:receiver"}
    assert view["active"] == ["path_loss"]
    reverse = run_op(system, "get_link_radio", {"sender": "b", "receiver": "a"})
    assert isinstance(reverse, dict)
    assert reverse["models"]["path_loss"]["ref_loss_db"]["source"] == "default"  # directed
    assert reverse["models"]["path_loss"]["tx_power_dbm"]["source"] == "default"


def test_link_stats_by_link_robot_and_top(system: CommSystem) -> None:
    system.register("c", 3)
    run_op(system, "set_link_stats", {"enabled": True})
    system.shutdown_receive_link("c")
    for _ in range(3):
        system.send("a", "broadcast", "broadcast", "x")  # type: ignore[arg-type]
    system.advance(1)
    system.take_due("b")
    one = run_op(system, "link_stats", {"query": {"sender": "a", "receiver": "b"}})
    assert one == {
        "enabled": True,
        "links": [{"sender": "a", "receiver": "b", "attempts": 3, "delivered": 3, "dropped": {}}],
    }
    top = run_op(system, "link_stats", {"query": {"top": 1}})
    assert isinstance(top, dict)
    assert top["links"] == [
        {
            "sender": "a",
            "receiver": "c",
            "attempts": 3,
            "delivered": 0,
            "dropped": {"receive_link_down": 3},
        }
    ]
    robot = run_op(system, "link_stats", {"query": {"robot": "c"}})
    assert isinstance(robot, dict)
    assert [row["receiver"] for row in robot["links"]] == ["c"]


RADIO_OPS = sorted(op for op in OPS if any(op.endswith(model) for model in MODELS))
NAMES = {"name": "a", "robot1": "a", "robot2": "b", "sender": "a", "receiver": "b"}


@pytest.mark.parametrize("op", RADIO_OPS)
def test_every_radio_op_runs_and_refuses_a_non_object(system: CommSystem, op: str) -> None:
    args: dict[str, Any] = {arg: NAMES[arg] for arg, _ in OPS[op].args if arg in NAMES}
    if op.startswith("set_"):
        assert run_op(system, op, {**args, "params": {}}) == {}
        with pytest.raises(InvalidArgumentError) as info:
            run_op(system, op, {**args, "params": "loud"})
        assert info.value.argument == "params"
    else:
        assert run_op(system, op, args) == {}


def test_reset_turns_the_radio_back_to_its_profile(system: CommSystem) -> None:
    system.load_radio_profile({"jitter": {"amount": 1.0}})
    run_op(system, "set_path_loss", {"params": {"kind": "friis"}})
    run_op(system, "set_link_stats", {"enabled": True})
    system.update_geometry(obstructions=[{"a": "a", "b": "b", "blocked": True}])
    run_op(system, "reset", {})
    assert run_op(system, "get_path_loss", {}) == {}
    assert run_op(system, "get_jitter", {}) == {"amount": 1.0}  # the profile applies anew
    assert system.radio.obstructions.links == {}
    assert run_op(system, "link_stats", {}) == {"enabled": False, "links": []}
