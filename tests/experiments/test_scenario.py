"""Scenario files: the documented example loads; every kind of error names line and key."""

from __future__ import annotations

from pathlib import Path

import pytest

from commserver.core import CommSystem
from commserver.experiments.locate import KeyLines
from commserver.experiments.scenario import ScenarioError, Step, apply_setup, load, loads
from commserver.protocol.ops import run_op

EXAMPLE = Path(__file__).parents[2] / "examples" / "scenarios" / "relay-failure.toml"


def test_the_documented_example_loads_with_every_table_compiled_to_ops() -> None:
    scenario = load(EXAMPLE)
    assert scenario.file.scenario.name == "relay-failure"
    assert len(scenario.robots) == 25  # r00..r23 and relay
    assert list(scenario.robots)[:2] == ["r00", "r01"]
    assert scenario.setup[:3] == [
        Step("set_range", {"range": 20.0}, ("system", "range")),
        Step("set_delay", {"delay": 1}, ("system", "delay")),
        Step("set_delivery_prob", {"prob": 95.0}, ("system", "delivery_prob")),
    ]
    assert [(e.tick, e.op, e.every, e.until) for e in scenario.entries] == [
        (300, "shutdown_send_link", None, None),
        (600, "startup_send_link", None, None),
        (100, "set_delivery_prob", 200, 700),
        (200, "set_delivery_prob", 200, 800),
    ]


def test_setup_leaves_declared_robots_disconnected_for_serve() -> None:
    scenario = load(EXAMPLE)
    core = CommSystem(0)
    apply_setup(scenario, core, connected=False)
    relay = core.get_robot("relay")
    assert (relay["connected"], relay["range"], relay["groups"]) == (
        False,
        60.0,
        ["relays", "team-a", "team-b"],
    )
    assert core.get_robot_delay("r00", "relay") == 2
    assert core.get_system()["delivery_prob"] == 95.0
    assert core.register("relay", 7) is True  # connecting resumes the prepared record


def test_tick_zero_entries_run_at_setup_after_the_tables() -> None:
    text = '[system]\ndelay = 1\n[[at]]\ntick = 0\nop = "set_delay"\nargs = { delay = 4 }\n'
    core = CommSystem(0)
    apply_setup(loads(text), core, connected=True)
    assert core.get_system()["delay"] == 4


SYSTEM_DELAY = "[system]\ndelay = 1\n"
AT = '[robots.a]\n\n[[at]]\ntick = 5\nop = "set_delay"\nargs = { delay = 1 }\n\n'

ERRORS = [
    ("not toml", "x = [\n", "s.toml: not valid TOML"),
    (
        "unknown table",
        "[sytem]\ndelay = 1\n",
        "s.toml:1: sytem: no such table (did you mean 'system'?); a scenario has scenario, system,",
    ),
    (
        "unknown key",
        "[system]\ndelya = 1\n",
        "s.toml:2: system.delya: no such key (did you mean 'delay'?); [system] takes range, delay,",
    ),
    (
        "unknown key of a robot",
        "[robots.a]\nrnge = 3\n",
        "s.toml:2: robots.a.rnge: no such key (did you mean 'range'?); robots.a takes comm_type,",
    ),
    (
        "unknown key of an array entry",
        '[[traffic]]\npattern = "broadcast"\nevry = 3\n',
        "s.toml:3: [[traffic]] entry 1, evry: no such key (did you mean 'every'?); [[traffic]]",
    ),
    (
        "wrong type",
        '[system]\nrange = "far"\n',
        "s.toml:2: system.range: Input should be a valid number",
    ),
    (
        "value the model refuses",
        "[system]\ndelay = -1\n",
        "s.toml:2: system.delay: delay: must be an integer 0 to 1000000000000",
    ),
    (
        "missing key",
        AT + '[[at]]\nop = "set_delay"\n',
        "s.toml:8: [[at]] entry 2, tick: Field required",
    ),
    (
        "unknown op",
        AT + '[[at]]\ntick = 6\nop = "set_dleay"\n',
        "s.toml:10: [[at]] entry 2, op: unknown op 'set_dleay'",
    ),
    (
        "unknown argument",
        AT + '[[at]]\ntick = 6\nop = "set_delay"\nargs = { dealy = 2 }\n',
        "s.toml:11: [[at]] entry 2, args.dealy: dealy: set_delay takes no argument 'dealy'",
    ),
    (
        "missing argument",
        AT + '[[at]]\ntick = 6\nop = "set_delay"\n',
        "s.toml:8: [[at]] entry 2, args: delay: set_delay needs the argument 'delay'",
    ),
    (
        "bad argument",
        AT + '[[at]]\ntick = 6\nop = "set_delivery_prob"\nargs = { prob = 150 }\n',
        "s.toml:11: [[at]] entry 2, args.prob: prob: must be a number 0 to 100",
    ),
    (
        "undeclared robot",
        AT + '[[at]]\ntick = 6\nop = "shutdown_send_link"\nargs = { name = "ghost" }\n',
        "s.toml:11: [[at]] entry 2, args.name: no robot named 'ghost' is declared",
    ),
    (
        "until without every",
        AT + '[[at]]\ntick = 6\nuntil = 9\nop = "set_delay"\nargs = { delay = 2 }\n',
        "s.toml:8: [[at]] entry 2: 'until' needs 'every'",
    ),
    (
        "until before tick",
        '[[at]]\ntick = 6\nevery = 1\nuntil = 2\nop = "stats"\n',
        "s.toml:1: [[at]] entry 1: 'until' (2) is before 'tick' (6)",
    ),
    (
        "group of an undeclared robot",
        '[groups]\nteam = ["a"]\n',
        "s.toml:2: groups.team: no robot named 'a'",
    ),
    (
        "bad comm_type",
        "[robots.a]\ncomm_type = 9\n",
        "s.toml:2: robots.a.comm_type: robot 'a': comm_type: must be",
    ),
    (
        "bad robot name",
        '[robots."a b"]\n',
        "s.toml:1: robots.a b: robot 'a b': name: may contain only",
    ),
    (
        "pair with itself",
        '[robots.a]\n[[pairs]]\nrobot1 = "a"\nrobot2 = "a"\ndelay = 1\n',
        "s.toml:4: [[pairs]] entry 1, robot2: robot2: must name a robot other than robot1",
    ),
    (
        "traffic from an undeclared robot",
        '[[traffic]]\npattern = "broadcast"\nsenders = ["z"]\n',
        "s.toml:3: [[traffic]] entry 1, senders: no robot named 'z'",
    ),
    (
        "p2p without to",
        '[[traffic]]\npattern = "p2p"\n',
        "s.toml:1: [[traffic]] entry 1: pattern 'p2p' and 'to' go together",
    ),
    (
        "pair with an undeclared robot",
        '[robots.a]\n[[pairs]]\nrobot1 = "a"\nrobot2 = "zz"\ndelay = 1\n',
        "s.toml:4: [[pairs]] entry 1, robot2: no robot named 'zz' is declared",
    ),
    ("bad box", "[motion]\nbox = [0, 5]\n", "s.toml:1: motion: every side of 'box' must be > 0"),
]


@pytest.mark.parametrize(("text", "expected"), [e[1:] for e in ERRORS], ids=[e[0] for e in ERRORS])
def test_each_kind_of_error_names_the_line_and_key(text: str, expected: str) -> None:
    with pytest.raises(ScenarioError) as caught:
        loads(text, source="s.toml")
    assert str(caught.value).startswith(expected), str(caught.value)


def test_an_unreadable_file_is_a_scenario_error(tmp_path: Path) -> None:
    with pytest.raises(ScenarioError, match="cannot read scenario file"):
        load(tmp_path / "missing.toml")


def test_bad_trajectories_name_their_line(tmp_path: Path) -> None:
    (tmp_path / "walk.csv").write_text("tick,robot,x,y\n1,a,0,0\n2,a,zero,0\n")
    (tmp_path / "s.toml").write_text('[motion]\nmodel = "trajectories"\nfile = "walk.csv"\n')
    with pytest.raises(Exception, match=r"walk.csv:3: tick must be an integer"):
        load(tmp_path / "s.toml")


def test_key_lines_follow_tables_arrays_and_dotted_keys() -> None:
    text = '[a]\nx = 1\n\n[[b]]\ny = { z = 1 }\n[[b]]\n"q" = 2\nc.d = 3\n'
    lines = KeyLines(text)
    assert [
        lines.line_of(("a", "x")),
        lines.line_of(("b", 0, "y", "z")),
        lines.line_of(("b", 1)),
        lines.line_of(("b", 1, "q")),
        lines.line_of(("b", 1, "c", "d")),
        lines.line_of(("nowhere",)),
    ] == [2, 5, 6, 7, 8, None]


def test_the_radio_table_goes_to_the_radio_models_and_a_bad_value_names_its_line() -> None:
    scenario = loads('[radio.path_loss]\nkind = "log_distance"\nexponent = 3.0\n')
    core = CommSystem(0)
    apply_setup(scenario, core, connected=True)
    assert run_op(core, "get_path_loss", {}) == {"kind": "log_distance", "exponent": 3.0}
    with pytest.raises(ScenarioError, match=r"^s.toml:3: radio.path_loss.exponent: must be"):
        loads('[radio.path_loss]\nkind = "log_distance"\nexponent = "x"\n', source="s.toml")
    nested = '[robots.r0]\n\n[[radio.robot]]\nname = "r0"\npath_loss = { tx_power_dbm = "x" }\n'
    with pytest.raises(ScenarioError, match=r"^s.toml:5: radio.robot\[0\].path_loss.tx_power_dbm"):
        loads(nested, source="s.toml")


def test_every_table_key_names_a_real_op_and_its_argument() -> None:
    from commserver.experiments.scenario import LINK_OPS, PAIR_OPS, ROBOT_OPS, SYSTEM_OPS
    from commserver.protocol.ops import OPS

    valued = [*SYSTEM_OPS.values(), *ROBOT_OPS.values(), *PAIR_OPS.values()]
    assert all(argument in [a for a, _ in OPS[op].args] for op, argument in valued)
    assert all(op in OPS for op in LINK_OPS.values())
