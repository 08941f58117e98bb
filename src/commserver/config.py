"""Server configuration: every setting with its default, its flag, its variable, its key.

Precedence: command-line flag > environment variable ``COMMSERVER_<NAME>`` > TOML file
(top-level keys, or a ``[commserver]`` table) > default.
"""

from __future__ import annotations

import dataclasses
import os
import tomllib
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Literal

from commserver.exceptions import CommServerError

SlowConsumerPolicy = Literal["drop", "disconnect"]


class ConfigError(CommServerError):
    """A configuration value is missing its meaning or has the wrong type."""

    code = "bad_config"


@dataclass(frozen=True, slots=True)
class ServerConfig:
    """Everything the server can be told; each field's metadata holds its help text."""

    host: str = field(default="127.0.0.1", metadata={"help": "bind address of all endpoints"})
    robot_port: int = field(default=7100, metadata={"help": "robot endpoint port (0 = any)"})
    environment_port: int = field(default=7101, metadata={"help": "environment endpoint port"})
    control_port: int = field(default=7102, metadata={"help": "control-panel endpoint port"})
    seed: int = field(default=0, metadata={"help": "seed of the per-copy loss draws"})
    max_frame_bytes: int = field(default=1 << 20, metadata={"help": "largest frame accepted"})
    queue_limit: int = field(default=10_000, metadata={"help": "pending copies per robot"})
    robot_token: str | None = field(default=None, metadata={"help": "token robots must send"})
    environment_token: str | None = field(default=None, metadata={"help": "environment token"})
    control_token: str | None = field(default=None, metadata={"help": "control-panel token"})
    clock: float | None = field(
        default=None,
        metadata={
            "help": "seconds per tick of an internal clock while no "
            "environment is connected (off by default)"
        },
    )
    max_robots: int = field(default=10_000, metadata={"help": "registered robots at most"})
    max_connections: int = field(
        default=11_000, metadata={"help": "open connections per endpoint at most"}
    )
    handshake_timeout: float = field(default=5.0, metadata={"help": "seconds to send hello"})
    frame_timeout: float = field(
        default=30.0, metadata={"help": "seconds a half-received frame may stall"}
    )
    max_name_length: int = field(default=64, metadata={"help": "robot and group names"})
    max_groups_per_robot: int = field(default=64, metadata={"help": "groups one robot joins"})
    max_outbox_frames: int = field(
        default=4096, metadata={"help": "frames waiting for one slow connection"}
    )
    max_outbox_bytes: int = field(
        default=4 << 20, metadata={"help": "bytes waiting for one slow connection"}
    )
    slow_consumer: SlowConsumerPolicy = field(
        default="drop",
        metadata={
            "help": "drop: count and drop copies a full outbox cannot "
            "take; disconnect: close it after the grace period"
        },
    )
    slow_consumer_grace: float = field(
        default=5.0, metadata={"help": "seconds a full outbox is tolerated (disconnect policy)"}
    )
    rate_limit: float | None = field(
        default=None, metadata={"help": "messages per second per robot (token bucket)"}
    )
    rate_burst: int = field(default=100, metadata={"help": "token bucket size"})
    shutdown_timeout: float = field(
        default=5.0, metadata={"help": "seconds to flush and close on shutdown"}
    )
    loop: Literal["asyncio", "uvloop"] = field(
        default="asyncio", metadata={"help": "event loop: asyncio, or uvloop (extra 'fast')"}
    )
    log_format: Literal["console", "json"] = field(
        default="console", metadata={"help": "console or json"}
    )
    log_level: str = field(default="info", metadata={"help": "debug, info, warning, error"})
    radio: str | None = field(
        default=None,
        metadata={"help": "a TOML radio profile: its [radio] table sets the radio models"},
    )

    def endpoint_ports(self) -> dict[str, int]:
        """Endpoint name to port."""
        return {
            "robot": self.robot_port,
            "environment": self.environment_port,
            "control": self.control_port,
        }


FIELDS = {f.name: f for f in dataclasses.fields(ServerConfig)}
ENV_PREFIX = "COMMSERVER_"


def env_name(name: str) -> str:
    """The environment variable of a setting."""
    return ENV_PREFIX + name.upper()


def _coerce(name: str, value: Any) -> Any:
    kind = str(FIELDS[name].type)
    if value is None or (isinstance(value, str) and value == "" and "None" in kind):
        return None
    try:
        if kind.startswith("int"):
            return int(value)
        if kind.startswith("float"):
            return float(value)
    except (TypeError, ValueError) as exc:
        raise ConfigError(f"{name}: expected a number, got {value!r}") from exc
    if "Literal" in kind or kind.startswith("str") or kind == "SlowConsumerPolicy":
        return str(value)
    return value


def _check(config: ServerConfig) -> ServerConfig:
    if config.slow_consumer not in ("drop", "disconnect"):
        raise ConfigError(f"slow_consumer: 'drop' or 'disconnect', not {config.slow_consumer!r}")
    if config.loop not in ("asyncio", "uvloop"):
        raise ConfigError(f"loop: 'asyncio' or 'uvloop', not {config.loop!r}")
    if config.log_format not in ("console", "json"):
        raise ConfigError(f"log_format: 'console' or 'json', not {config.log_format!r}")
    for name in ("max_frame_bytes", "queue_limit", "max_outbox_frames", "max_robots"):
        if getattr(config, name) < 1:
            raise ConfigError(f"{name}: must be at least 1")
    if config.radio is not None:
        load_radio_profile(config.radio)
    return config


def load_toml(path: Path) -> dict[str, Any]:
    """Settings from a TOML file: top-level keys or a [commserver] table."""
    try:
        data = tomllib.loads(path.read_text())
    except (OSError, tomllib.TOMLDecodeError) as exc:
        raise ConfigError(f"cannot read config file {path}: {exc}") from exc
    table = dict(data.get("commserver", data))
    if isinstance(table.get("radio"), dict):  # a [radio] profile inside the config file
        table["radio"] = str(path)
    unknown = sorted(set(table) - set(FIELDS))
    if unknown:
        raise ConfigError(f"{path}: unknown setting {unknown[0]!r}")
    return table


def load_radio_profile(path: str | Path) -> dict[str, Any]:
    """The ``[radio]`` table of a TOML file, checked against the radio models."""
    from commserver.core import CommSystem
    from commserver.exceptions import InvalidArgumentError

    try:
        data = tomllib.loads(Path(path).read_text())
    except (OSError, tomllib.TOMLDecodeError) as exc:
        raise ConfigError(f"cannot read radio profile {path}: {exc}") from exc
    profile = data.get("radio")
    if not isinstance(profile, dict):
        raise ConfigError(f"{path}: no [radio] table")
    try:
        CommSystem().load_radio_profile(profile)  # checks every value, names the bad one
    except InvalidArgumentError as exc:
        raise ConfigError(f"{path}: {exc.message}") from exc
    return profile


def resolve(
    flags: Mapping[str, Any],
    environ: Mapping[str, str] | None = None,
    config_file: Path | None = None,
) -> ServerConfig:
    """Merge default < TOML file < environment < flags (flags given as None are unset)."""
    environ = os.environ if environ is None else environ
    merged: dict[str, Any] = load_toml(config_file) if config_file else {}
    for name in FIELDS:
        if env_name(name) in environ:
            merged[name] = environ[env_name(name)]
    merged.update({k: v for k, v in flags.items() if v is not None and k in FIELDS})
    return _check(ServerConfig(**{k: _coerce(k, v) for k, v in merged.items()}))
