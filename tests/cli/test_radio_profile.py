"""The [radio] profile: a TOML file (serve --radio, or inside --config), checked whole."""

from __future__ import annotations

import re
import tomllib
from pathlib import Path

import pytest

from commserver import profiles
from commserver.cli import main
from commserver.config import ConfigError, load_radio_profile, resolve


def write(tmp_path: Path, text: str, name: str = "radio.toml") -> Path:
    path = tmp_path / name
    path.write_text(text)
    return path


def test_a_profile_is_read_and_checked(tmp_path: Path) -> None:
    path = write(tmp_path, "[radio.burst_loss]\np = 0.01\nr = 0.3\n")
    assert load_radio_profile(path) == {"burst_loss": {"p": 0.01, "r": 0.3}}
    assert resolve({"radio": str(path)}, environ={}).radio == str(path)


@pytest.mark.parametrize(
    ("text", "named"),
    [
        ("[radio.path_loss]\nshadowing_sigma_db = -2\n", "radio.path_loss.shadowing_sigma_db"),
        ("[radio.burst_loss]\np = 1.2\n", "radio.burst_loss.p"),
        ('[radio.path_loss]\nkind = "okumura"\n', "radio.path_loss.kind"),
        ("[radio.weather]\nrain = 1\n", "radio.weather"),
        ('[radio]\nlink_stats = "yes"\n', "radio.link_stats"),
        ("[other]\n", "no [radio] table"),
    ],
)
def test_a_bad_profile_names_what_is_wrong(tmp_path: Path, text: str, named: str) -> None:
    with pytest.raises(ConfigError, match=named.replace("[", r"\[").replace("]", r"\]")):
        load_radio_profile(write(tmp_path, text))


def test_a_radio_table_inside_the_config_file_is_its_profile(tmp_path: Path) -> None:
    path = write(tmp_path, "seed = 4\n\n[radio.jitter]\namount = 2.0\n", "server.toml")
    config = resolve({}, environ={}, config_file=path)
    assert (config.seed, config.radio) == (4, str(path))


def test_serve_refuses_a_bad_profile_with_a_usage_error(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    path = write(tmp_path, "[radio.reorder]\ngap = 0\n")
    assert main(["serve", "--radio", str(path), "--robot-port", "0"]) == 2
    assert "radio.reorder.gap" in capsys.readouterr().err


@pytest.mark.parametrize("shipped", [False, True])
def test_serve_radio_profile_and_nested_ctl_arguments_end_to_end(
    tmp_path: Path, shipped: bool
) -> None:
    import json
    import subprocess

    from tests.cli.test_cli import PYTHON, WAIT, free_port

    profile = "subt" if shipped else write(tmp_path, '[radio.path_loss]\nkind = "friis"\n')
    control = free_port()
    ports = ["--robot-port", str(free_port()), "--environment-port", str(free_port())]
    server = subprocess.Popen(
        [
            *PYTHON,
            "serve",
            "--radio",
            str(profile),
            *ports,
            "--control-port",
            str(control),
            "--http-port",
            "",  # no panel: the fixed 7180 may be held by another server on the machine
            "--log-format",
            "json",
        ],
        stderr=subprocess.PIPE,
        text=True,
    )
    try:
        assert server.stderr is not None
        seen = 0
        while seen < 3:  # the server says when each endpoint listens
            line = server.stderr.readline()
            assert line, "serve exited before listening"
            seen += '"listening"' in line

        def ctl(*args: str) -> object:
            done = subprocess.run(
                [*PYTHON, "ctl", *args, "--port", str(control), "--json"],
                capture_output=True,
                text=True,
                timeout=WAIT,
                check=True,
            )
            return json.loads(done.stdout)

        if shipped:  # by name: the packaged subt.toml
            assert ctl("get_reception") == {"kind": "subt_qpsk", "noise_floor_dbm": -90.0}
        else:
            assert ctl("get_path_loss") == {"kind": "friis"}
        assert ctl("set_jitter", 'params={"amount": 2, "order": "reorder"}') == {
            "amount": 2.0,
            "order": "reorder",
        }
    finally:
        server.kill()
        server.wait(WAIT)
        if server.stderr is not None:
            server.stderr.close()


SCOPED_PROFILE = """\
[radio.path_loss]
kind = "log_distance"

[[radio.robot]]
name = "base"
path_loss = { tx_power_dbm = 30.0 }

[[radio.pair]]
robot1 = "base"
robot2 = "scout"
jitter = { amount = 1.0 }

[[radio.link]]
sender = "scout"
receiver = "base"
burst_loss = { p = 0.2, r = 0.5 }
"""


def test_a_profile_sets_robot_pair_and_directed_link_scopes_before_robots_exist(
    tmp_path: Path,
) -> None:
    from commserver.core import CommSystem

    system = CommSystem()
    system.load_radio_profile(load_radio_profile(write(tmp_path, SCOPED_PROFILE)))
    system.register("base", 7)
    system.register("scout", 7)
    up = system.effective_radio("base", "scout")["models"]
    down = system.effective_radio("scout", "base")["models"]
    assert isinstance(up, dict)
    assert isinstance(down, dict)
    assert up["path_loss"]["tx_power_dbm"] == {"value": 30.0, "source": "robot:sender"}
    assert up["jitter"]["amount"] == down["jitter"]["amount"] == {"value": 1.0, "source": "pair"}
    assert down["burst_loss"]["p"] == {"value": 0.2, "source": "link"}
    assert up["burst_loss"]["p"] == {"value": 0.0, "source": "default"}


@pytest.mark.parametrize(
    ("text", "named"),
    [
        (
            '[[radio.link]]\nsender = "a"\nreceiver = "b"\nburst_loss = { p = 3 }\n',
            "radio.link[0].burst_loss.p",
        ),
        ('[[radio.link]]\nsender = "a"\nburst_loss = { p = 0.1 }\n', "radio.link[0].receiver"),
        ('[[radio.robot]]\nname = "a"\nramp = { zero_range = 3 }\n', "radio.robot[0].ramp"),
        ('[[radio.pair]]\nrobot1 = "a"\nrobot2 = "a"\n', "radio.pair[0].robot2"),
        ('[radio.link]\nsender = "a"\n', "radio.link"),
    ],
)
def test_a_bad_scoped_entry_names_its_place(tmp_path: Path, text: str, named: str) -> None:
    with pytest.raises(ConfigError, match=re.escape(named)):
        load_radio_profile(write(tmp_path, text))


@pytest.mark.parametrize("name", profiles.names())
def test_every_shipped_profile_loads_by_name_and_says_what_it_models(name: str) -> None:
    text = profiles.text(name)
    assert text is not None
    assert text.startswith(f"# {name}: ")  # the first line names what it models
    assert "Left out" in text  # and each says what it leaves out
    assert load_radio_profile(name) == tomllib.loads(text)["radio"]


def test_a_file_of_a_profiles_name_wins_over_the_shipped_one(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    monkeypatch.chdir(tmp_path)
    write(tmp_path, "[radio.jitter]\namount = 1.0\n", "subt")
    assert load_radio_profile("subt") == {"jitter": {"amount": 1.0}}


def test_an_unknown_profile_name_lists_the_shipped_ones() -> None:
    with pytest.raises(ConfigError, match="the shipped profiles are 802154, netem-like"):
        load_radio_profile("wifi-z")
