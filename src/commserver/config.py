"""Server configuration: every setting with its default, its flag, its variable, its key.

Precedence: command-line flag > environment variable ``COMMSERVER_<NAME>`` > TOML file
(top-level keys, or a ``[commserver]`` table) > default.
"""

from __future__ import annotations

import dataclasses
import difflib
import math
import os
import tomllib
import types
import typing
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Literal

from commserver import profiles
from commserver.exceptions import ConfigError
from commserver.quoting import quote

__all__ = ["ConfigError", "ServerConfig", "resolve"]


@dataclass(frozen=True, slots=True)
class ServerConfig:
    """Everything the server can be told; each field's metadata holds its help text."""

    host: str = field(default="127.0.0.1", metadata={"help": "bind address of all endpoints"})
    robot_port: int = field(
        default=7100, metadata={"help": "robot endpoint port (0 = any)", "min": 0, "max": 65535}
    )
    environment_port: int = field(
        default=7101, metadata={"help": "environment endpoint port", "min": 0, "max": 65535}
    )
    control_port: int = field(
        default=7102, metadata={"help": "control-panel endpoint port", "min": 0, "max": 65535}
    )
    http_port: int | None = field(
        default=7180,
        metadata={
            "help": "HTTP endpoint: web panel, REST API, events (empty = off)",
            "min": 0,
            "max": 65535,
        },
    )
    metrics_port: int | None = field(
        default=None,
        metadata={"help": "Prometheus /metrics port", "min": 0, "max": 65535},
    )
    seed: int = field(default=0, metadata={"help": "seed of the per-copy loss draws"})
    max_frame_bytes: int = field(
        default=1 << 20, metadata={"help": "largest frame accepted", "min": 64}
    )
    queue_limit: int = field(
        default=10_000, metadata={"help": "pending copies per robot", "min": 1}
    )
    robot_token: str | None = field(default=None, metadata={"help": "token robots must send"})
    environment_token: str | None = field(default=None, metadata={"help": "environment token"})
    control_token: str | None = field(default=None, metadata={"help": "control-panel token"})
    trust_loopback: bool = field(
        default=False,
        metadata={
            "help": "control clients on loopback need no control token (set when the "
            "server made the token up: it guards the network, docs/security.md)"
        },
    )
    allowed_origin: str | None = field(
        default=None,
        metadata={"help": "comma-separated web origins besides its own that may use the HTTP API"},
    )
    allowed_host: str | None = field(
        default=None,
        metadata={"help": "comma-separated Host names the HTTP endpoint answers besides loopback"},
    )
    tls_cert: str | None = field(
        default=None, metadata={"help": "TLS certificate chain (PEM) of every endpoint"}
    )
    tls_key: str | None = field(default=None, metadata={"help": "TLS private key (PEM)"})
    clock: float | None = field(
        default=None,
        metadata={
            "help": "seconds per tick of an internal clock while no environment is connected",
            "min": 0.001,
        },
    )
    max_robots: int = field(
        default=10_000, metadata={"help": "registered robots at most", "min": 1}
    )
    max_connections: int = field(
        default=11_000,
        metadata={"help": "open connections per endpoint at most (a fleet: in total)", "min": 1},
    )
    handshake_timeout: float = field(
        default=5.0, metadata={"help": "seconds to send hello", "min": 0.001}
    )
    frame_timeout: float = field(
        default=30.0,
        metadata={"help": "seconds a frame may take from its first byte to its last", "min": 0.001},
    )
    op_timeout: float = field(
        default=35.0,
        metadata={
            "help": "seconds an op's answer may take when it waits on another process "
            "(a fleet's world ops); then the error op_timeout",
            "min": 0.001,
        },
    )
    max_name_length: int = field(default=64, metadata={"help": "robot and group names", "min": 1})
    max_groups_per_robot: int = field(
        default=64, metadata={"help": "groups one robot joins", "min": 0}
    )
    max_outbox_frames: int = field(
        default=4096, metadata={"help": "frames waiting for one slow connection", "min": 1}
    )
    max_outbox_bytes: int = field(
        default=4 << 20, metadata={"help": "bytes waiting for one slow connection", "min": 1}
    )
    slow_consumer: Literal["drop", "disconnect"] = field(
        default="drop",
        metadata={
            "help": "drop: count and drop copies a full outbox cannot "
            "take; disconnect: close it after the grace period"
        },
    )
    slow_consumer_grace: float = field(
        default=5.0,
        metadata={"help": "seconds a full outbox is tolerated (disconnect policy)", "min": 0},
    )
    rate_limit: float | None = field(
        default=None,
        metadata={"help": "messages per second per robot (token bucket)", "min": 0.001},
    )
    rate_burst: int = field(default=100, metadata={"help": "token bucket size", "min": 1})
    shutdown_timeout: float = field(
        default=5.0, metadata={"help": "seconds to flush and close on shutdown", "min": 0}
    )
    loop: Literal["asyncio", "uvloop"] = field(
        default="asyncio", metadata={"help": "event loop: asyncio, or uvloop (extra 'fast')"}
    )
    log_format: Literal["console", "json"] = field(
        default="console", metadata={"help": "console or json"}
    )
    log_level: Literal["debug", "info", "warning", "error"] = field(
        default="info", metadata={"help": "debug, info, warning or error"}
    )
    radio: str | None = field(
        default=None,
        metadata={
            "help": "a TOML radio profile (its [radio] table sets the radio models), or a "
            f"shipped one by name: {', '.join(profiles.names())}"
        },
    )
    trace: str | None = field(
        default=None,
        metadata={"help": "write the decision trace to this file (protocol/trace.md)"},
    )
    trace_content: bool = field(
        default=False,
        metadata={"help": "the trace keeps each message's content, not only its hash"},
    )
    scenario_world: str | None = field(
        default=None,
        metadata={
            "help": "the world --scenario runs on (created at start when it is not "
            "'default'); default: the default world"
        },
    )
    max_worlds: int = field(
        default=1_000,
        metadata={"help": "worlds one server (or fleet worker) hosts at most", "min": 1},
    )
    scenario: str | None = field(
        default=None,
        metadata={
            "help": "a scenario TOML file: its setup before the endpoints listen, "
            "its [[at]] timeline on the clock"
        },
    )
    procs: int | None = field(
        default=None,
        metadata={
            "help": "worker processes; 1 runs one server as serve does",
            "unset": "one per CPU this process may use, by affinity and cgroup quota",
            "fleet_only": True,
            "min": 1,
        },
    )

    def endpoint_ports(self) -> dict[str, int]:
        """Endpoint name to port."""
        return {
            "robot": self.robot_port,
            "environment": self.environment_port,
            "control": self.control_port,
        }


FIELDS = {f.name: f for f in dataclasses.fields(ServerConfig)}
HINTS = typing.get_type_hints(ServerConfig)
ENV_PREFIX = "COMMSERVER_"
WORLD_VARIABLE = "COMMSERVER_WORLD"  # the world `ctl`, `watch` and the clients act on
# Variables the clients and `commserver ctl` read (where to connect), not unknown to serve.
OTHER_ENV = {f"COMMSERVER_{e}_HOST" for e in ("ROBOT", "ENVIRONMENT", "CONTROL")}
OTHER_ENV.add(WORLD_VARIABLE)


def client_variable(endpoint: str | None, setting: str) -> str:
    """The variable a client reads: ``COMMSERVER_CONTROL_PORT``, ... (``endpoint`` None:
    ``COMMSERVER_WORLD``)."""
    return WORLD_VARIABLE if endpoint is None else f"{ENV_PREFIX}{endpoint}_{setting}".upper()


def client_setting(
    endpoint: str | None, setting: str, environ: Mapping[str, str] | None = None
) -> Any:
    """Where a client connects, from the environment: host, port or token of an
    endpoint, or the world (``endpoint`` None); None when unset or empty.  A port that
    is not one is a ConfigError naming the variable, never a traceback."""
    environ = os.environ if environ is None else environ
    variable = client_variable(endpoint, setting)
    raw = environ.get(variable) or None
    if raw is None or setting != "port":
        return raw
    try:
        port = int(raw, 10)
    except ValueError:
        port = -1
    if not 0 <= port <= 65535:
        raise ConfigError(f"{variable}: expected a port number 0-65535, got {quote(raw)}")
    return port


def env_name(name: str) -> str:
    """The environment variable of a setting."""
    return ENV_PREFIX + name.upper()


def choices(name: str) -> tuple[str, ...]:
    """The allowed values of a setting whose type is a Literal (else empty)."""
    kind = HINTS[name]
    return typing.get_args(kind) if typing.get_origin(kind) is Literal else ()


def _kinds(name: str) -> tuple[object, ...]:
    kind = HINTS[name]
    return typing.get_args(kind) if typing.get_origin(kind) is types.UnionType else (kind,)


def _coerce(name: str, value: Any, label: str | None = None) -> Any:
    """A value from a flag, a variable (strings) or TOML as the setting's type; an error
    names ``label`` (the variable a value came from), else the setting."""
    try:
        return _coerce_value(name, value)
    except ConfigError as exc:
        if label is None:
            raise
        raise ConfigError(label + str(exc)[len(name) :]) from None


def _coerce_value(name: str, value: Any) -> Any:
    kinds = _kinds(name)
    if value is None or (value == "" and type(None) in kinds):
        return None
    if bool in kinds:
        return _boolean(name, value)
    if int in kinds:
        return _number(name, value, int, "an integer")
    if float in kinds:
        return _number(name, value, float, "a number")
    return value if isinstance(value, str) else _refuse(name, value, "a string")


def _boolean(name: str, value: Any) -> bool:
    # A flag gives True; a variable or TOML may say true/false, 1/0, yes/no.
    if isinstance(value, bool):
        return value
    words = {"true": True, "1": True, "yes": True, "false": False, "0": False, "no": False}
    if isinstance(value, str) and value.lower() in words:
        return words[value.lower()]
    return _refuse(name, value, "true or false")


def _number(name: str, value: Any, kind: type[float], words: str) -> Any:
    if isinstance(value, bool) or not isinstance(value, str | int | float):
        _refuse(name, value, words)
    try:
        number = kind(value) if isinstance(value, str) else value
    except ValueError:
        _refuse(name, value, words)
    if kind is int and (isinstance(number, float) or not isinstance(number, int)):
        _refuse(name, value, words)  # 2.5 is not an integer; 2.0 in TOML is not either
    if not math.isfinite(number):
        _refuse(name, value, words)
    return kind(number)


def _refuse(name: str, value: object, words: str) -> typing.NoReturn:
    raise ConfigError(f"{name}: expected {words}, got {value!r}")


def _check(config: ServerConfig, labels: Mapping[str, str] | None = None) -> ServerConfig:
    """Every setting against its type's choices and its field's bounds, and the radio
    profile against the radio models; an error names the variable a value came from
    (``labels``), else the setting."""
    labels = labels or {}
    for name, spec in FIELDS.items():
        value, label = getattr(config, name), labels.get(name, name)
        allowed = choices(name)
        if allowed and value not in allowed:
            raise ConfigError(f"{label}: must be one of {', '.join(allowed)}, not {quote(value)}")
        if value is None or not isinstance(value, int | float):
            continue
        low, high = spec.metadata.get("min"), spec.metadata.get("max")
        if low is not None and value < low:
            raise ConfigError(f"{label}: must be at least {low}, not {value!r}")
        if high is not None and value > high:
            raise ConfigError(f"{label}: must be at most {high}, not {value!r}")
    if (config.tls_cert is None) != (config.tls_key is None):
        raise ConfigError("tls_cert and tls_key: give both (TLS on) or neither (TLS off)")
    if config.radio is not None:
        load_radio_profile(config.radio)
    return config


def unknown_environment(environ: Mapping[str, str] | None = None) -> list[str]:
    """A warning for each ``COMMSERVER_*`` variable that names no setting."""
    environ = os.environ if environ is None else environ
    known = {env_name(name) for name in FIELDS} | OTHER_ENV
    out = []
    for variable in sorted(v for v in environ if v.startswith(ENV_PREFIX) and v not in known):
        close = difflib.get_close_matches(variable, sorted(known), n=1)
        hint = f" (did you mean {close[0]}?)" if close else ""
        out.append(f"unknown environment variable {variable} is ignored{hint}")
    return out


def load_toml(path: Path) -> dict[str, Any]:
    """Settings from a TOML file: top-level keys or a [commserver] table."""
    try:
        data = tomllib.loads(path.read_text())
    except OSError as exc:
        raise ConfigError(f"cannot read config file {path}: {exc.strerror or exc}") from exc
    except tomllib.TOMLDecodeError as exc:
        raise ConfigError(f"config file {path} is not valid TOML: {exc}") from exc
    table = dict(data.get("commserver", data))
    if isinstance(table.get("radio"), dict):  # a [radio] profile inside the config file
        table["radio"] = str(path)
    unknown = sorted(set(table) - set(FIELDS))
    if unknown:
        close = difflib.get_close_matches(unknown[0], sorted(FIELDS), n=1)
        hint = f" (did you mean {close[0]!r}?)" if close else ""
        raise ConfigError(f"{path}: unknown setting {unknown[0]!r}{hint}")
    return table


def load_radio_profile(path: str | Path) -> dict[str, Any]:
    """The ``[radio]`` table of a TOML file, checked against the radio models; a name
    that is no file but a shipped profile (``wifi-a-6mbps``, see commserver.profiles)
    loads that profile."""
    from commserver.core import CommSystem
    from commserver.exceptions import InvalidArgumentError

    shipped = None if Path(path).exists() else profiles.text(str(path))
    try:
        data = tomllib.loads(shipped if shipped is not None else Path(path).read_text())
    except OSError as exc:
        raise ConfigError(
            f"cannot read radio profile {path}: {exc.strerror or exc} "
            f"(the shipped profiles are {', '.join(profiles.names())})"
        ) from exc
    except tomllib.TOMLDecodeError as exc:
        raise ConfigError(f"radio profile {path} is not valid TOML: {exc}") from exc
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
    labels: dict[str, str] = {}  # setting -> the variable its value came from
    for name in FIELDS:
        if env_name(name) in environ:
            merged[name], labels[name] = environ[env_name(name)], env_name(name)
    given = {k: v for k, v in flags.items() if v is not None and k in FIELDS}
    merged.update(given)
    for name in given:
        labels.pop(name, None)
    config = ServerConfig(**{k: _coerce(k, v, labels.get(k)) for k, v in merged.items()})
    return _check(config, labels)
