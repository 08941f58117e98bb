"""Configuration precedence: flag > environment variable > TOML file > default."""

from __future__ import annotations

import re
from pathlib import Path

import pytest

from commserver.cli import main
from commserver.config import FIELDS, ConfigError, ServerConfig, resolve, unknown_environment


@pytest.fixture
def toml(tmp_path: Path) -> Path:
    path = tmp_path / "commserver.toml"
    path.write_text(
        '[commserver]\nseed = 3\nhost = "0.0.0.0"\nhandshake_timeout = 2.5\n'
        'control_token = "from-file"\nqueue_limit = 50\n'
    )
    return path


def test_defaults_apply_when_nothing_is_given() -> None:
    assert resolve({}, environ={}) == ServerConfig()


def test_file_beats_default(toml: Path) -> None:
    config = resolve({}, environ={}, config_file=toml)
    assert (config.seed, config.host, config.handshake_timeout, config.control_token) == (
        3,
        "0.0.0.0",
        2.5,
        "from-file",
    )


def test_environment_beats_file(toml: Path) -> None:
    environ = {
        "COMMSERVER_SEED": "4",
        "COMMSERVER_HOST": "::1",
        "COMMSERVER_HANDSHAKE_TIMEOUT": "1.5",
        "COMMSERVER_CONTROL_TOKEN": "from-env",
    }
    config = resolve({}, environ=environ, config_file=toml)
    assert (
        config.seed,
        config.host,
        config.handshake_timeout,
        config.control_token,
        config.queue_limit,
    ) == (4, "::1", 1.5, "from-env", 50)


def test_flag_beats_environment(toml: Path) -> None:
    flags = {
        "seed": "5",
        "host": "127.0.0.2",
        "handshake_timeout": "0.5",
        "control_token": "from-flag",
    }
    environ = {"COMMSERVER_SEED": "4", "COMMSERVER_CONTROL_TOKEN": "from-env"}
    config = resolve(flags, environ=environ, config_file=toml)
    assert (config.seed, config.host, config.handshake_timeout, config.control_token) == (
        5,
        "127.0.0.2",
        0.5,
        "from-flag",
    )


def test_unknown_file_key_is_named(tmp_path: Path) -> None:
    path = tmp_path / "bad.toml"
    path.write_text("sede = 1\n")
    with pytest.raises(ConfigError, match="'sede'"):
        resolve({}, environ={}, config_file=path)


def test_bad_number_is_named() -> None:
    with pytest.raises(ConfigError, match="queue_limit"):
        resolve({"queue_limit": "lots"}, environ={})


def test_bad_policy_is_named() -> None:
    with pytest.raises(ConfigError, match="slow_consumer"):
        resolve({"slow_consumer": "ignore"}, environ={})


# --- item 9.9: one field table, every field checked ----------------------------------
@pytest.mark.parametrize(
    ("flags", "environ", "message"),
    [
        ({"log_level": "verbose"}, {}, "log_level: must be one of debug, info, warning, error"),
        ({}, {"COMMSERVER_LOG_LEVEL": "verbose"}, "COMMSERVER_LOG_LEVEL: must be one of"),
        ({"shutdown_timeout": "-1"}, {}, "shutdown_timeout: must be at least 0"),
        ({"frame_timeout": "0"}, {}, "frame_timeout: must be at least"),
        ({"robot_port": "70000"}, {}, "robot_port: must be at most 65535"),
        ({"queue_limit": "2.5"}, {}, "queue_limit: expected an integer"),
        ({"rate_limit": "nan"}, {}, "rate_limit: expected a number"),
        ({"loop": "trio"}, {}, "loop: must be one of asyncio, uvloop"),
    ],
)
def test_every_field_is_checked_by_name(
    flags: dict[str, str], environ: dict[str, str], message: str
) -> None:
    with pytest.raises(ConfigError, match=message):
        resolve(flags, environ=environ)


def test_a_toml_number_of_the_wrong_kind_is_refused(tmp_path: Path) -> None:
    path = tmp_path / "c.toml"
    path.write_text("queue_limit = 2.5\n")
    with pytest.raises(ConfigError, match="queue_limit: expected an integer"):
        resolve({}, environ={}, config_file=path)


def test_an_unknown_commserver_variable_is_warned_by_name() -> None:
    warnings = unknown_environment({"COMMSERVER_CONTROLPORT": "1", "COMMSERVER_SEED": "2"})
    assert warnings == [
        "unknown environment variable COMMSERVER_CONTROLPORT is ignored "
        "(did you mean COMMSERVER_CONTROL_PORT?)"
    ]


def test_a_toml_typo_suggests_the_setting(tmp_path: Path) -> None:
    path = tmp_path / "bad.toml"
    path.write_text("sede = 1\n")
    with pytest.raises(ConfigError, match="did you mean 'seed'"):
        resolve({}, environ={}, config_file=path)


@pytest.mark.parametrize("command", ["serve", "fleet"])
def test_serve_has_a_flag_for_every_field(capsys: pytest.CaptureFixture[str], command: str) -> None:
    # Every field has a flag; serve's help leaves out the fleet-only ones (procs).
    with pytest.raises(SystemExit):
        main([command, "--help"])
    flags = set(re.findall(r"^  --([a-z-]+)", capsys.readouterr().out, re.MULTILINE))
    fleet_only = {name for name, spec in FIELDS.items() if spec.metadata.get("fleet_only")}
    shown = FIELDS.keys() - (fleet_only if command == "serve" else set())
    assert flags - {"help", "config"} == {name.replace("_", "-") for name in shown}


def test_a_missing_or_broken_config_file_is_one_sentence(tmp_path: Path) -> None:
    with pytest.raises(ConfigError) as missing:
        resolve({}, environ={}, config_file=tmp_path / "nope.toml")
    assert (
        str(missing.value)
        == f"cannot read config file {tmp_path / 'nope.toml'}: No such file or directory"
    )
    broken = tmp_path / "broken.toml"
    broken.write_text("seed = = 1\n")
    with pytest.raises(ConfigError, match=r"is not valid TOML: .*line 1"):
        resolve({}, environ={}, config_file=broken)
