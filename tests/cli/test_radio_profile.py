"""The [radio] profile: a TOML file (serve --radio, or inside --config), checked whole."""

from __future__ import annotations

from pathlib import Path

import pytest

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


def test_serve_radio_profile_and_nested_ctl_arguments_end_to_end(tmp_path: Path) -> None:
    import json
    import subprocess

    from tests.cli.test_cli import PYTHON, WAIT, free_port

    profile = write(tmp_path, '[radio.path_loss]\nkind = "friis"\n')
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
