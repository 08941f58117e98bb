"""The ``commserver`` command: serve, ctl, demo, bench."""

from __future__ import annotations

import argparse
import asyncio
import gc
import json
import signal
import sys
from collections.abc import Callable, Coroutine, Sequence
from pathlib import Path
from typing import Any

from commserver import __version__
from commserver.config import FIELDS, ConfigError, ServerConfig, env_name, resolve

EXIT_USAGE = 2


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of the console script."""
    args = _parser().parse_args(argv)
    if args.command is None:
        _parser().print_help()
        return EXIT_USAGE
    result: int = args.run(args)
    return result


def _parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="commserver",
        description=("A standalone server that emulates the radio between simulated robots."),
    )
    parser.add_argument("--version", action="version", version=f"commserver {__version__}")
    commands = parser.add_subparsers(dest="command")
    _add_serve(commands.add_parser("serve", help="run the server in the foreground"))
    _add_ctl(commands.add_parser("ctl", help="send one control-panel op"))
    demo = commands.add_parser("demo", help="run an in-process demonstration")
    demo.add_argument("--ticks", type=int, default=17, help="how many ticks to run")
    demo.set_defaults(run=_run_demo)
    bench = commands.add_parser("bench", help="run the benchmark (see scripts/bench.py)")
    bench.add_argument("bench_args", nargs=argparse.REMAINDER)
    bench.set_defaults(run=_run_bench)
    return parser


# --- serve ------------------------------------------------------------------------
SERVE_FLAGS = [
    "host",
    "robot_port",
    "environment_port",
    "control_port",
    "seed",
    "max_frame_bytes",
    "queue_limit",
    "robot_token",
    "environment_token",
    "control_token",
    "clock",
    "max_robots",
    "max_connections",
    "handshake_timeout",
    "frame_timeout",
    "max_name_length",
    "max_groups_per_robot",
    "max_outbox_frames",
    "max_outbox_bytes",
    "slow_consumer",
    "slow_consumer_grace",
    "rate_limit",
    "rate_burst",
    "shutdown_timeout",
    "log_format",
    "log_level",
]


def _add_serve(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--config", type=Path, help="a TOML file of settings")
    defaults = ServerConfig()
    for name in SERVE_FLAGS:
        spec = FIELDS[name]
        parser.add_argument(
            "--" + name.replace("_", "-"),
            dest=name,
            default=None,
            metavar=name.upper(),
            help=f"{spec.metadata['help']} (default {getattr(defaults, name)!r}; "
            f"env {env_name(name)})",
        )
    parser.set_defaults(run=_run_serve)


def _run_serve(args: argparse.Namespace) -> int:
    from commserver.logs import configure_logging

    try:
        config = resolve(
            {name: getattr(args, name) for name in SERVE_FLAGS}, config_file=args.config
        )
    except ConfigError as exc:
        print(f"commserver: {exc}", file=sys.stderr)
        return EXIT_USAGE
    configure_logging(config.log_format, config.log_level)
    try:
        _event_loop_runner(config.loop)(serve(config))
    except ImportError:
        print(
            "commserver: --loop uvloop needs the 'fast' extra (pip install 'commserver[fast]')",
            file=sys.stderr,
        )
        return EXIT_USAGE
    except OSError as exc:
        _log_serve_error(exc)
        return EXIT_USAGE
    return 0


def _log_serve_error(exc: OSError) -> None:
    # Through the configured logger, so with --log-format json this line is JSON like
    # every other line of the server (the container's logs stay machine-readable).
    import structlog

    from commserver.server.app import ListenError

    log = structlog.get_logger("commserver")
    if isinstance(exc, ListenError):
        log.error("cannot_listen", endpoint=exc.endpoint, port=exc.port, error=str(exc))
    else:
        log.error("serve_failed", error=str(exc))


def _event_loop_runner(kind: str) -> Callable[[Coroutine[Any, Any, None]], None]:
    if kind == "uvloop":
        import uvloop  # type: ignore[import-not-found,unused-ignore]

        return uvloop.run  # type: ignore[no-any-return,unused-ignore]
    return asyncio.run


def _tune_gc() -> None:
    # A tick can allocate tens of thousands of small objects; with the default
    # threshold (700) the cyclic collector then runs full passes over the whole heap
    # mid-tick.  The benchmark's 10,000-position tick showed 110 ms worst cases that
    # vanish with a larger first-generation threshold.  Start-up objects are frozen
    # out of the collector's view for the same reason.
    gc.freeze()
    gc.set_threshold(100_000, 50, 100)


async def serve(config: ServerConfig) -> None:
    """Run until SIGINT or SIGTERM, then shut down in order."""
    from commserver.server import CommServer

    server = CommServer(config)
    stop = asyncio.Event()
    loop = asyncio.get_running_loop()
    for signum in (signal.SIGINT, signal.SIGTERM):
        # Installed before the endpoints listen: a signal that arrives as soon as the
        # "listening" lines are out must still shut down in order, not kill the process.
        loop.add_signal_handler(signum, stop.set)
    await server.start()
    _tune_gc()
    await stop.wait()
    await server.close()


# --- ctl --------------------------------------------------------------------------
def _add_ctl(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("op", help="the op, e.g. set_delay; list_ops lists them all")
    parser.add_argument(
        "args",
        nargs="*",
        metavar="key=value",
        help="arguments; values are read as JSON where they parse",
    )
    parser.add_argument("--host", default="127.0.0.1")
    parser.add_argument("--port", type=int, default=7102)
    parser.add_argument("--token", default=None, help=f"or env {env_name('control_token')}")
    parser.add_argument("--json", action="store_true", help="print the raw JSON result")
    parser.set_defaults(run=_run_ctl)


def parse_ctl_args(pairs: Sequence[str]) -> dict[str, Any]:
    """``key=value`` pairs; values parse as JSON where they can, else stay strings."""
    out: dict[str, Any] = {}
    for pair in pairs:
        key, sep, raw = pair.partition("=")
        if not sep or not key:
            raise ValueError(f"expected key=value, got {pair!r}")
        try:
            out[key] = json.loads(raw)
        except json.JSONDecodeError:
            out[key] = raw
    return out


def _run_ctl(args: argparse.Namespace) -> int:
    import os

    from commserver.client import ControlClient, ServerReplyError

    try:
        op_args = parse_ctl_args(args.args)
    except ValueError as exc:
        print(f"commserver ctl: {exc}", file=sys.stderr)
        return EXIT_USAGE
    token = args.token or os.environ.get(env_name("control_token"))

    async def run() -> Any:
        async with ControlClient(args.host, args.port, token=token) as panel:
            return await panel.request(args.op, **op_args)

    try:
        result = asyncio.run(run())
    except ServerReplyError as exc:
        print(f"error {exc.code}: {exc.server_message}", file=sys.stderr)
        return 1
    except OSError as exc:
        print(f"commserver ctl: cannot reach {args.host}:{args.port}: {exc}", file=sys.stderr)
        return 1
    print(json.dumps(result, indent=2, sort_keys=True) if args.json else render(result))
    return 0


def render(value: Any) -> str:
    """A result as a readable table: maps as key/value rows, nested keys dotted."""
    if isinstance(value, dict):
        rows = list(_flatten(value))
        if not rows:
            return "(empty)"
        width = max(len(k) for k, _ in rows)
        return "\n".join(f"{k.ljust(width)}  {v}" for k, v in rows)
    if isinstance(value, list):
        return "\n".join(str(item) for item in value) or "(none)"
    return "ok" if value is None else str(value)


def _flatten(value: dict[str, Any], prefix: str = "") -> list[tuple[str, str]]:
    rows: list[tuple[str, str]] = []
    for key, item in value.items():
        if isinstance(item, dict) and item:
            rows += _flatten(item, f"{prefix}{key}.")
        else:
            rows.append(
                (prefix + str(key), json.dumps(item) if not isinstance(item, str) else item)
            )
    return rows


# --- demo and bench ---------------------------------------------------------------
def _run_demo(args: argparse.Namespace) -> int:
    from commserver.demo import run_demo

    return asyncio.run(run_demo(ticks=args.ticks))


def _run_bench(args: argparse.Namespace) -> int:
    from commserver.bench import main as bench_main

    return bench_main(args.bench_args)


if __name__ == "__main__":
    sys.exit(main())
