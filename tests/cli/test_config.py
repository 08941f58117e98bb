"""Configuration precedence: flag > environment variable > TOML file > default."""

from __future__ import annotations

from pathlib import Path

import pytest

from commserver.config import ConfigError, ServerConfig, resolve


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
