"""The ``commserver`` command: serve, ctl, watch, demo, bench."""

from __future__ import annotations

import argparse
import asyncio
import gc
import os
import sys
from collections.abc import Coroutine, Sequence
from pathlib import Path
from typing import TYPE_CHECKING, Any

from commserver import __version__
from commserver.argtypes import positive
from commserver.config import (
    FIELDS,
    ConfigError,
    ServerConfig,
    choices,
    env_name,
    resolve,
    unknown_environment,
)
from commserver.exceptions import CommServerError

if TYPE_CHECKING:
    from commserver.experiments.scenario import Scenario

EXIT_USAGE = 2
UVLOOP_MISSING = "commserver: --loop uvloop needs the 'fast' extra (pip install 'commserver[fast]')"


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of the console script."""
    args = _parser().parse_args(argv)
    if args.command is None:
        _parser().print_help()
        return EXIT_USAGE
    try:
        result: int = args.run(args)
    except BrokenPipeError:
        # The reader went away (``commserver demo | head -1``): not an error of ours.
        # Point stdout at /dev/null so the interpreter's last flush does not fail too.
        os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
        return 0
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
    _add_fleet(commands.add_parser("fleet", help="run worker processes behind one set of ports"))
    _add_watch(commands.add_parser("watch", help="a live terminal view of a running server"))
    demo = commands.add_parser("demo", help="run an in-process demonstration")
    demo.add_argument(
        "--ticks", type=positive, default=16, help="how many ticks to run (default 16)"
    )
    demo.set_defaults(run=_run_demo)
    _add_trace(commands.add_parser("trace", help="replay, report, export or show a trace"))
    bench = commands.add_parser("bench", help="run the benchmark (see scripts/bench.py)")
    bench.add_argument("bench_args", nargs=argparse.REMAINDER)
    bench.set_defaults(run=_run_bench)
    from commserver.bridge.cli import add_bridge, add_net
    from commserver.experiments.cli import add_run

    add_net(commands.add_parser("net", help="IP mode: each robot in a network namespace (root)"))
    add_bridge(commands.add_parser("bridge", help="robots' UDP applications over the radio"))

    add_run(commands.add_parser("run", help="run a scenario headless, or sweep it"))
    return parser


# --- serve ------------------------------------------------------------------------
def _add_serve(parser: argparse.ArgumentParser, *, fleet: bool = False) -> None:
    """One flag per field of ServerConfig: the field table is the only list of settings
    (a ``fleet_only`` field, ``procs``, is left out of serve's help: serve takes it only
    to warn that it runs one process).  An unset default reads as the field's ``unset``
    words, else "off"."""
    parser.add_argument("--config", type=Path, help="a TOML file of settings")
    defaults = ServerConfig()
    for name, spec in FIELDS.items():
        hidden = bool(spec.metadata.get("fleet_only")) and not fleet
        allowed = choices(name)
        default = getattr(defaults, name)
        if default is False:  # a switch: given means on
            parser.add_argument(
                "--" + name.replace("_", "-"),
                dest=name,
                action="store_const",
                const=True,
                default=None,
                help=f"{spec.metadata['help']} (default off; env {env_name(name)}=true)",
            )
            continue
        parser.add_argument(
            "--" + name.replace("_", "-"),
            dest=name,
            default=None,
            metavar="{" + ",".join(allowed) + "}" if allowed else name.upper(),
            help=argparse.SUPPRESS
            if hidden
            else f"{spec.metadata['help']} "
            f"(default {spec.metadata.get('unset', 'off') if default is None else default}; "
            f"env {env_name(name)})",
        )
    parser.set_defaults(run=_run_serve)


def _run_serve(args: argparse.Namespace) -> int:
    from commserver.logs import configure_logging
    from commserver.server.runner import event_loop_runner

    for warning in unknown_environment():
        print(f"commserver: warning: {warning}", file=sys.stderr)
    try:
        config = resolve({name: getattr(args, name) for name in FIELDS}, config_file=args.config)
    except ConfigError as exc:
        print(f"commserver: {exc}", file=sys.stderr)
        return EXIT_USAGE
    if args.command == "serve" and config.procs not in (None, 1):
        print(
            f"commserver: warning: procs={config.procs} is for commserver fleet; "
            "serve runs one process",
            file=sys.stderr,
        )
    scenario = None
    if config.scenario is not None:
        from commserver.experiments.scenario import ScenarioError, load

        try:
            scenario = load(config.scenario)
        except ScenarioError as exc:
            print(f"commserver: {exc}", file=sys.stderr)
            return EXIT_USAGE
    configure_logging(config.log_format, config.log_level)
    try:
        event_loop_runner(config.loop)(serve(config, scenario))
    except ImportError:
        print(UVLOOP_MISSING, file=sys.stderr)
        return EXIT_USAGE
    except OSError as exc:
        _log_serve_error(exc)
        return EXIT_USAGE
    except CommServerError as exc:  # a scenario's setup this server's limits refuse
        import structlog

        structlog.get_logger("commserver").error("scenario_refused", error=exc.message)
        return EXIT_USAGE
    return 0


def _log_serve_error(exc: OSError) -> None:
    # Through the configured logger, so with --log-format json this line is JSON like
    # every other line of the server (the container's logs stay machine-readable).
    import structlog

    from commserver.exceptions import ListenError

    log = structlog.get_logger("commserver")
    if isinstance(exc, ListenError):
        log.error("cannot_listen", endpoint=exc.endpoint, port=exc.port, error=str(exc))
    else:
        log.error("serve_failed", error=str(exc))


def _tune_gc() -> None:
    # A tick can allocate tens of thousands of small objects; with the default
    # threshold (700) the cyclic collector then runs full passes over the whole heap
    # mid-tick.  The benchmark's 10,000-position tick showed 110 ms worst cases that
    # vanish with a larger first-generation threshold.  Start-up objects are frozen
    # out of the collector's view for the same reason.
    gc.freeze()
    gc.set_threshold(100_000, 50, 100)


def _announce_panel(config: ServerConfig, url: str | None, token: str | None = None) -> None:
    # A person reads the console: one plain line.  JSON logs (the container) must stay
    # one JSON event per line, so there it is a log event with the URL as a field.
    # A control token the server made up (trust.expose) is shown here, once, and
    # nowhere else: with the panel URL that carries it, as Jupyter does.
    import structlog

    log = structlog.get_logger("commserver")
    with_token = None if url is None or token is None else f"{url}?token={token}"
    if config.log_format == "json":
        if url is not None:
            log.info("panel", url=url)
        if token is not None:
            log.warning("control_token_generated", control_token=token, panel=with_token)
        return
    if url is not None:
        print(f"commserver panel: {url}", flush=True)
    if token is not None:
        print(
            f"commserver control token (made up at start: clients on other machines need "
            f"it; set --control-token to choose one): {token}",
            flush=True,
        )
        if with_token is not None:
            print(f"commserver panel with the token: {with_token}", flush=True)


async def serve(config: ServerConfig, scenario: Scenario | None = None) -> None:
    """Run until SIGINT or SIGTERM, then shut down in order."""
    from commserver.server import CommServer
    from commserver.server.runner import stop_on_signals
    from commserver.server.trust import expose

    config, made_up = expose(config)  # a network face without a token gets one
    server = CommServer(config)
    if scenario is not None:
        from commserver.experiments.serve import LiveScenario

        LiveScenario(server, scenario)  # its setup runs before the endpoints listen
    # Installed before the endpoints listen: a signal that arrives as soon as the
    # "listening" lines are out must still shut down in order, not kill the process.
    stop = stop_on_signals()
    await server.start()
    if "http" in server.ports or made_up:
        _announce_panel(config, server.panel_url() if "http" in server.ports else None, made_up)
    _tune_gc()
    await stop.wait()
    await server.close()


# --- fleet ------------------------------------------------------------------------
def _add_fleet(parser: argparse.ArgumentParser) -> None:
    """The serve flags; ``--procs`` is among them (the field table's ``procs``)."""
    _add_serve(parser, fleet=True)
    parser.set_defaults(run=_run_fleet)


def _run_fleet(args: argparse.Namespace) -> int:
    import structlog

    from commserver.cpus import available_cpus
    from commserver.logs import configure_logging
    from commserver.server.runner import event_loop_runner

    try:
        config = resolve({name: getattr(args, name) for name in FIELDS}, config_file=args.config)
    except ConfigError as exc:
        print(f"commserver: {exc}", file=sys.stderr)
        return EXIT_USAGE
    procs = config.procs or available_cpus()
    if procs == 1:
        return _run_serve(args)  # one process: exactly the single server, every feature
    for warning in unknown_environment():
        print(f"commserver: warning: {warning}", file=sys.stderr)
    if config.trace is not None or config.scenario is not None:
        print(
            "commserver: trace and scenario need one process: use --procs 1 or commserver serve",
            file=sys.stderr,
        )
        return EXIT_USAGE
    if config.tls_cert is not None:  # the front reads each hello before a worker would
        print(
            "commserver: TLS needs one process: use --procs 1 or commserver serve", file=sys.stderr
        )
        return EXIT_USAGE
    configure_logging(config.log_format, config.log_level)
    chosen_by = "procs setting" if config.procs else "CPUs available (affinity, cgroup quota)"
    structlog.get_logger("commserver").info("fleet", procs=procs, chosen_by=chosen_by)
    try:
        run = event_loop_runner(config.loop)  # the front's loop; each worker's alike
    except ImportError:
        print(UVLOOP_MISSING, file=sys.stderr)
        return EXIT_USAGE
    try:
        run(fleet(config, procs))
    except OSError as exc:
        _log_serve_error(exc)
        return EXIT_USAGE
    return 0


async def fleet(config: ServerConfig, procs: int) -> None:
    """Run a fleet until SIGINT or SIGTERM, then stop every worker."""
    from commserver.server.fleet import Fleet
    from commserver.server.runner import stop_on_signals
    from commserver.server.trust import expose

    config, made_up = expose(config)  # made up here: every worker checks the same one
    front = Fleet(config, procs)
    stop = stop_on_signals()
    await front.start()
    if made_up:
        port = front.ports.get("http")
        _announce_panel(config, None if port is None else f"http://127.0.0.1:{port}/", made_up)
    await stop.wait()
    await front.close()


# --- ctl --------------------------------------------------------------------------
def _add_ctl(parser: argparse.ArgumentParser) -> None:
    from commserver import ctl

    ctl.add_arguments(parser)
    parser.set_defaults(run=ctl.run)


# --- trace ------------------------------------------------------------------------
def _add_trace(parser: argparse.ArgumentParser) -> None:
    from commserver.trace import cli as trace_cli

    trace_cli.add_arguments(parser)


# --- watch ------------------------------------------------------------------------
def _add_watch(parser: argparse.ArgumentParser) -> None:
    from commserver.ctl import add_connection_arguments

    add_connection_arguments(parser)  # the control endpoint, found as ctl finds it
    parser.add_argument("--ticks", type=int, default=None, help="stop after this many ticks")
    parser.set_defaults(run=_run_watch)


async def until_signalled(work: Coroutine[Any, Any, object]) -> None:
    """Run ``work`` until it ends or SIGINT/SIGTERM arrives (``stop_on_signals``)."""
    from commserver.server.runner import STOP_SIGNALS, stop_on_signals

    stop = stop_on_signals()
    task, stopped = asyncio.ensure_future(work), asyncio.ensure_future(stop.wait())
    try:
        await asyncio.wait((task, stopped), return_when=asyncio.FIRST_COMPLETED)
    finally:
        for signum in STOP_SIGNALS:
            asyncio.get_running_loop().remove_signal_handler(signum)
        stopped.cancel()
        if not task.done():
            task.cancel()
            await asyncio.gather(task, return_exceptions=True)  # it ends before we return
    if not task.cancelled():
        task.result()  # the watch's own end, or its error


def _run_watch(args: argparse.Namespace) -> int:
    from rich.console import Console

    from commserver.client import ControlClient, ServerReplyError
    from commserver.ctl import connect_failure, resolve_connection
    from commserver.watch import watch

    try:
        resolve_connection(args)
    except ConfigError as exc:
        print(f"commserver watch: {exc}", file=sys.stderr)
        return EXIT_USAGE
    panel = ControlClient(
        args.host, args.port, token=args.token, world=args.world, tls=args.tls, ca_file=args.ca
    )

    async def run() -> None:
        async with panel:
            await until_signalled(watch(panel, Console(), args.ticks))

    try:
        asyncio.run(run())
    except KeyboardInterrupt:
        return 0  # Ctrl-C is how a watch ends
    except ServerReplyError as exc:
        # Another endpoint is named as ctl names it; a refusal gives its code.
        said = exc.server_message if exc.code == "wrong_endpoint" else str(exc)
        print(f"commserver watch: {said}", file=sys.stderr)
        return 1
    except OSError as exc:
        print(f"commserver watch: {connect_failure(panel.where, exc)}", file=sys.stderr)
        return 1
    return 0


# --- demo and bench ---------------------------------------------------------------
def _run_demo(args: argparse.Namespace) -> int:
    from commserver.demo import run_demo

    return asyncio.run(run_demo(ticks=args.ticks))


def _run_bench(args: argparse.Namespace) -> int:
    from commserver.bench import main as bench_main

    return bench_main(args.bench_args)


if __name__ == "__main__":
    sys.exit(main())
