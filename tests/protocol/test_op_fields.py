"""The forms' description of each op (protocol/op_fields.py) against the op table."""

from __future__ import annotations

from commserver.core import medium, radio
from commserver.protocol.op_fields import describe
from commserver.protocol.ops import OPS


def test_every_op_has_a_field_per_argument_and_a_topic() -> None:
    for name, op in OPS.items():
        row = describe(name, op)
        assert [f["name"] for f in row["fields"]] == [arg for arg, _ in op.args], name
        assert {f["name"] for f in row["fields"] if f.get("optional")} == set(op.defaults), name
        assert all(f["type"] in {"string", "boolean", "number", "json"} for f in row["fields"])
        assert row["topic"], name


def test_a_radio_setter_lists_its_models_parameters_with_their_defaults() -> None:
    row = describe("set_path_loss", OPS["set_path_loss"])
    assert [p["name"] for p in row["params"]] == [p.name for p in radio.MODELS["path_loss"]]
    exponent = next(p for p in row["params"] if p["name"] == "exponent")
    assert (exponent["type"], exponent["default"]) == ("number", 2.5)
    breakpoints = next(p for p in row["params"] if p["name"] == "breakpoints")
    assert (breakpoints["type"], breakpoints["default"]) == ("numbers", [200.0, 500.0])
    assert row["topic"] == "radio: path_loss"


def test_a_parameters_unit_and_bounds_come_from_the_parameter_table() -> None:
    for model, params in {**radio.MODELS, **medium.MODELS}.items():
        row = describe(f"set_{model}", OPS[f"set_{model}"])
        for param, shown in zip(params, row["params"], strict=True):
            assert shown["unit"] == param.unit, param.key
            assert shown["accepts"] == param.check.describe(), param.key
    exponent = next(
        p
        for p in describe("set_path_loss", OPS["set_path_loss"])["params"]
        if p["name"] == "exponent"
    )
    assert (exponent["min"], exponent["max"]) == (0.0, 20.0)
    kind = next(
        p for p in describe("set_path_loss", OPS["set_path_loss"])["params"] if p["name"] == "kind"
    )
    assert "log_distance" in kind["options"]


def test_per_robot_setters_offer_only_the_parameters_a_robot_can_hold() -> None:
    for model, params in {**radio.MODELS, **medium.MODELS}.items():
        name = f"set_robot_{model}"
        if name not in OPS:
            continue
        row = describe(name, OPS[name])
        assert [p["name"] for p in row["params"]] == [p.name for p in params if p.role], name


def test_topics_group_the_ops() -> None:
    topics = {name: describe(name, op)["topic"] for name, op in OPS.items()}
    assert (topics["create_world"], topics["set_delay"], topics["get_robot"]) == (
        "worlds",
        "system",
        "robots",
    )
    assert (topics["get_link_radio"], topics["set_robot_delay"]) == ("links", "pairs")
    assert topics["set_bandwidth"] == "medium: bandwidth"
