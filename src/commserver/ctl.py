"""``commserver ctl``: one control-panel op, or with no op an interactive shell.

Where to connect comes from ``--host/--port/--token``, else the variables ``commserver
serve`` reads (``COMMSERVER_CONTROL_HOST``, ``_PORT``, ``_TOKEN``), else the defaults;
the world from ``--world``, else ``COMMSERVER_WORLD``, else ``default``.  The variables
are read when ctl runs, not when the parser is built (every command builds it), so a
malformed one is ctl's one-line error, never a traceback of another command.
Every failure is one line naming what went wrong, never a traceback.
"""

from __future__ import annotations

import argparse
import asyncio
import json
import os
import shlex
import sys
from collections.abc import Sequence
from pathlib import Path
from typing import Any

from commserver.client import ControlClient, ServerReplyError
from commserver.config import ConfigError, client_setting, client_variable
from commserver.exceptions import did_you_mean
from commserver.protocol.ops import OPS
from commserver.render import render

EXIT_FAILED, EXIT_USAGE = 1, 2
CONNECT_TIMEOUT = 10.0  # seconds for the handshake: a port that accepts but never answers
HISTORY = Path.home() / ".commserver_history"
QUIT = {"quit", "exit"}


class CtlError(Exception):
    """A failure to report on one line (exit 1)."""


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """The ctl flags; their defaults come from the environment like serve's."""
    parser.add_argument("op", nargs="?", help="the op, e.g. set_delay; none: a shell")
    parser.add_argument(
        "args", nargs="*", metavar="key=value", help="arguments; values parse as JSON if they can"
    )
    add_connection_arguments(parser)
    parser.add_argument("--json", action="store_true", help="print results as indented JSON")


def add_connection_arguments(parser: argparse.ArgumentParser) -> None:
    """``--host --port --token --world --tls --ca``, shared by ctl and watch.  Each is None when not
    given; ``resolve_connection`` then reads its variable.  The help shows the variable's
    text unparsed, so building the parser can never fail."""
    shown = {key: os.environ.get(client_variable("control", key)) for key in ("host", "port")}
    host, port = shown["host"] or "127.0.0.1", shown["port"] or "7102"
    world = os.environ.get(client_variable(None, "world")) or "default"
    parser.add_argument(
        "--host", default=None, help=f"(default {host}; env {client_variable('control', 'host')})"
    )
    parser.add_argument(
        "--port",
        type=port_number,
        default=None,
        help=f"(default {port}; env {client_variable('control', 'port')})",
    )
    parser.add_argument(
        "--token", default=None, help=f"(default: env {client_variable('control', 'token')})"
    )
    parser.add_argument(
        "--world",
        default=None,
        help=f"the world to act on (default {world}; env {client_variable(None, 'world')})",
    )
    parser.add_argument("--tls", action="store_true", help="connect over TLS (serve --tls-cert)")
    parser.add_argument(
        "--ca", default=None, help="CA certificate (PEM) to check it by; implies --tls"
    )


def port_number(text: str) -> int:
    """An argparse type: a TCP port, 0-65535."""
    try:
        port = int(text, 10)
    except ValueError:
        port = -1
    if not 0 <= port <= 65535:
        raise argparse.ArgumentTypeError(f"expected a port number 0-65535, got {text!r}")
    return port


def resolve_connection(args: argparse.Namespace) -> None:
    """Fill ``host``, ``port``, ``token`` and ``world`` not given as flags from their
    variables, then the defaults (ConfigError naming a malformed variable)."""
    args.host = args.host or client_setting("control", "host") or "127.0.0.1"
    if args.port is None:
        args.port = client_setting("control", "port") or 7102
    args.token = args.token or client_setting("control", "token")
    args.world = args.world or client_setting(None, "world")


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


def run(args: argparse.Namespace) -> int:
    """Run one op, or the shell when no op is given."""
    try:
        resolve_connection(args)
    except ConfigError as exc:
        print(f"commserver ctl: {exc}", file=sys.stderr)
        return EXIT_USAGE
    if args.op is None:
        return shell(args)
    try:
        op_args = parse_ctl_args(args.args)
    except ValueError as exc:
        print(f"commserver ctl: {exc}", file=sys.stderr)
        return EXIT_USAGE

    async def one() -> Any:
        panel = await connect(args)
        try:
            return await panel.request(args.op, **op_args)
        finally:
            await panel.close()

    try:
        result = asyncio.run(one())
    except (CtlError, ServerReplyError) as exc:
        print(_failure(exc), file=sys.stderr)
        return EXIT_FAILED
    print(show(result, as_json=args.json))
    return 0


def show(result: Any, *, as_json: bool) -> str:
    """A result as JSON (``--json``) or as the readable table."""
    return json.dumps(result, indent=2, sort_keys=True) if as_json else render(result)


def _failure(exc: Exception) -> str:
    if isinstance(exc, ServerReplyError):
        return f"error {exc.code}: {exc.server_message}"
    return f"commserver ctl: {exc}"


async def connect(args: argparse.Namespace) -> ControlClient:
    """A connected panel, or CtlError saying what answered instead (the client's own
    words for a closed port or another endpoint, as every client says them)."""
    tls = getattr(args, "tls", False)  # the README's cheat sheet builds its own Namespace
    panel = ControlClient(
        args.host,
        args.port,
        token=args.token,
        world=args.world,
        tls=tls,
        ca_file=getattr(args, "ca", None),
    )
    where = panel.where
    try:
        async with asyncio.timeout(CONNECT_TIMEOUT):
            await panel.connect()
    except TimeoutError:
        raise CtlError(f"{where} accepted but never answered the handshake") from None
    except OSError as exc:
        raise CtlError(connect_failure(where, exc)) from None
    except ServerReplyError as exc:
        raise CtlError(_refused(where, exc)) from None
    return panel


def connect_failure(where: str, exc: OSError) -> str:
    """A connection that could not be opened, in one line."""
    if isinstance(exc, ConnectionRefusedError):
        return str(exc.strerror)  # the client's "nothing listens on ..."
    return f"cannot reach {where}: {exc.strerror or exc}"


def _refused(where: str, exc: ServerReplyError) -> str:
    if exc.code == "wrong_endpoint":
        return exc.server_message
    if exc.code == "connection_closed":
        return f"{where} closed the connection: is it a commserver control endpoint?"
    return f"{where} refused the connection: {exc.code}: {exc.server_message}"


# --- the interactive shell -----------------------------------------------------------
def completions(text: str, line: str) -> list[str]:
    """What may complete ``text`` at the end of ``line``: an op name first, then that
    op's argument names (as ``name=``)."""
    words = line.split()
    if not words or (len(words) == 1 and not line.endswith(" ")):
        return sorted(name for name in [*OPS, *QUIT, "help"] if name.startswith(text))
    spec = OPS.get(words[0])
    if spec is None:
        return []
    given = {word.partition("=")[0] for word in words[1:]}
    return [f"{arg}=" for arg, _ in spec.args if arg.startswith(text) and arg not in given - {text}]


def shell(args: argparse.Namespace) -> int:
    """Read ops line by line over one connection, until quit or end of input."""
    interactive = sys.stdin.isatty()
    if interactive:
        _set_up_readline()
    with asyncio.Runner() as runner:
        try:
            panel = runner.run(connect(args))
        except CtlError as exc:
            print(_failure(exc), file=sys.stderr)
            return EXIT_FAILED
        if interactive:
            print(f"connected to {args.host}:{args.port}; help lists the ops, quit leaves")
        try:
            while (line := _read_line(interactive)) is not None:
                if line.strip() in QUIT:
                    break
                if line.strip():
                    print(runner.run(_answer(panel, line, args.json)))
        finally:
            runner.run(panel.close())
    return 0


def _read_line(interactive: bool) -> str | None:
    try:
        return input("commserver> " if interactive else "")
    except EOFError:
        return None
    except KeyboardInterrupt:
        print()
        return ""


async def _answer(panel: ControlClient, line: str, as_json: bool) -> str:
    """One shell line's output: the result, or the error on one line."""
    try:
        op, *pairs = shlex.split(line)
        if op == "help":
            return "\n".join((await panel.list_ops()).values())
        if op not in OPS:
            return f"unknown op {op!r}{did_you_mean(op, OPS)}; help lists them"
        return show(await panel.request(op, **parse_ctl_args(pairs)), as_json=as_json)
    except ValueError as exc:
        return f"commserver ctl: {exc}"
    except ServerReplyError as exc:
        if exc.code == "connection_closed":
            raise SystemExit(f"commserver ctl: {exc.server_message}") from None
        return _failure(exc)


def _set_up_readline() -> None:
    import atexit
    import readline

    def complete(text: str, state: int) -> str | None:
        options = completions(text, readline.get_line_buffer())
        return options[state] if state < len(options) else None

    readline.set_completer(complete)
    readline.set_completer_delims(" ")
    readline.parse_and_bind("tab: complete")
    if HISTORY.exists():
        readline.read_history_file(HISTORY)
    atexit.register(readline.write_history_file, HISTORY)
