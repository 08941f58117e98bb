"""``commserver trace replay|report|export|show FILE``: read a decision trace.

Every failure is one line naming what went wrong (a file that is not a trace, a
``--set`` the core refuses), never a traceback.
"""

from __future__ import annotations

import argparse
import json
import os
import shlex
import sys
from pathlib import Path
from typing import Any

from commserver.exceptions import CommServerError
from commserver.protocol import trace as fmt
from commserver.quoting import quote

EXIT_DIFFERENT = 1
EXIT_USAGE = 2
EXIT_CUT = 3  # the trace is not whole: nothing can be said about what it lost
EXIT_PIPE = 141  # stdout was closed (trace show | head): as a shell reports SIGPIPE


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """The ``trace`` subcommands."""
    verbs = parser.add_subparsers(dest="verb", required=True)
    replay = verbs.add_parser("replay", help="replay the inputs; check or change outcomes")
    replay.add_argument("file", type=Path)
    replay.add_argument(
        "--set",
        action="append",
        default=[],
        metavar="'[@TICK] OP ARG=VALUE ...'",
        help="apply a control op from the start or from tick TICK (repeatable), e.g. "
        "--set '@40 set_delivery_prob prob=70'; report deliveries gained and lost",
    )
    replay.add_argument("--write", type=Path, help="write the counterfactual trace here")
    replay.add_argument("--json", action="store_true", help="the difference as JSON")
    report = verbs.add_parser("report", help="PNG figures and one HTML page")
    report.add_argument("file", type=Path)
    report.add_argument("--out", type=Path, required=True, help="directory to write")
    export = verbs.add_parser("export", help="tidy CSV tables: copies, messages, ticks")
    export.add_argument("file", type=Path)
    export.add_argument("--csv", type=Path, required=True, help="directory to write")
    show = verbs.add_parser("show", help="print records, filtered")
    show.add_argument("file", type=Path)
    show.add_argument("--robot", help="records naming this robot")
    show.add_argument("--link", help="SENDER,RECEIVER")
    show.add_argument("--from", dest="first", type=int, help="first tick")
    show.add_argument("--to", dest="last", type=int, help="last tick")
    show.add_argument("--reason", help="a drop or rejection reason")
    show.add_argument("--type", action="append", help="record type (repeatable)")
    show.add_argument(
        "--panel",
        action="store_true",
        help="serve the web panel over the trace instead (play, pause, step, seek)",
    )
    show.add_argument("--host", default="127.0.0.1", help="with --panel: default loopback only")
    show.add_argument("--port", type=int, default=8090, help="with --panel: the HTTP port")
    parser.set_defaults(run=run)


def run(args: argparse.Namespace) -> int:
    """Run one verb; errors are one line on stderr."""
    try:
        return int(VERBS[args.verb](args))
    except BrokenPipeError:  # the reader stopped reading: not an error of ours
        _quiet_stdout()
        return EXIT_PIPE
    except (CommServerError, ValueError) as exc:
        print(f"commserver trace: {getattr(exc, 'message', exc)}", file=sys.stderr)
        return EXIT_USAGE
    except OSError as exc:
        print(f"commserver trace: {exc.filename}: {exc.strerror}", file=sys.stderr)
        return EXIT_USAGE


def _quiet_stdout() -> None:
    """Point stdout at /dev/null, so the interpreter's final flush of what is still
    buffered does not fail (and print) a second time (the Python docs' recipe)."""
    devnull = os.open(os.devnull, os.O_WRONLY)
    os.dup2(devnull, sys.stdout.fileno())
    os.close(devnull)


def _records(path: Path) -> list[dict[str, Any]]:
    with path.open("rb") as f:
        records = list(fmt.read_records(f))
    if not records:
        raise ValueError(f"{path} is empty")
    return records


def parse_change(text: str) -> Any:
    """``[@TICK] OP ARG=VALUE ...`` as a replay Change."""
    from commserver.ctl import parse_ctl_args
    from commserver.trace.replay import Change

    words = shlex.split(text)
    at = None
    if words and words[0].startswith("@"):
        try:
            at = int(words.pop(0)[1:])
        except ValueError:
            raise ValueError(f"--set {quote(text)}: '@' must be followed by a tick") from None
    if not words:
        raise ValueError(f"--set {quote(text)}: no op")
    return Change(words[0], parse_ctl_args(words[1:]), at)


def _replay(args: argparse.Namespace) -> int:
    from commserver.trace import replay

    records = _records(args.file)
    if not args.set:
        result = replay.check(records)
        if result.mismatches:
            verdict = f"{result.mismatches} inputs differ"
        elif result.cut:
            verdict = "cut short, not comparable past its last record"
        else:
            verdict = "identical"
        print(f"replayed {result.inputs} inputs, {result.outcomes} outcomes: {verdict}")
        if result.first:
            print(f"first difference: {result.first}")
        if result.cut:
            print(f"commserver trace: {result.cut}", file=sys.stderr)
        if result.mismatches:
            return EXIT_DIFFERENT
        return EXIT_CUT if result.cut else 0
    diff = replay.counterfactual(records, [parse_change(s) for s in args.set])
    if args.write:
        args.write.write_bytes(fmt.encode_records(diff.records))
    print(json.dumps(_difference(diff), indent=2) if args.json else _describe(diff))
    return 0


def _difference(diff: Any) -> dict[str, Any]:
    return {
        "delivered_before": diff.delivered_before,
        "delivered_after": diff.delivered_after,
        "gained": dict(diff.gained),
        "lost": dict(diff.lost),
        "gained_links": {f"{a}->{b}": n for (a, b), n in sorted(diff.gained_links.items())},
        "lost_links": {f"{a}->{b}": n for (a, b), n in sorted(diff.lost_links.items())},
        "refused_inputs": diff.refused_inputs,
        "overridden_ops": diff.overridden,
    }


def _describe(diff: Any) -> str:
    d = _difference(diff)
    lines = [
        f"delivered: {d['delivered_before']} -> {d['delivered_after']} "
        f"(+{sum(d['gained'].values())} gained, -{sum(d['lost'].values())} lost)"
    ]
    for word in ("gained", "lost"):
        for reason, n in sorted(d[word].items(), key=lambda kv: -kv[1]):
            if reason in ("pending", "not_sent"):
                why = {"pending": "still queued at the end", "not_sent": "no such copy before"}
                lines.append(f"  {word} {n:6d}  {why[reason]}")
            else:
                why_word = "were dropped as" if word == "gained" else "now dropped as"
                lines.append(f"  {word} {n:6d}  {why_word} {reason}")
        for link, n in sorted(d[f"{word}_links"].items(), key=lambda kv: -kv[1])[:10]:
            lines.append(f"  {word} {n:6d}  on {link}")
    if d["overridden_ops"]:
        lines.append(f"  {d['overridden_ops']} of the trace's own ops left out (a --set pins them)")
    if d["refused_inputs"]:
        lines.append(f"  {d['refused_inputs']} inputs the changed model refused")
    return "\n".join(lines)


def _report(args: argparse.Namespace) -> int:
    from commserver.trace.analysis import tables
    from commserver.trace.report import write_report

    records = _records(args.file)
    for path in write_report(tables(records), records, args.out):
        print(f"wrote {path}")
    return 0


def _export(args: argparse.Namespace) -> int:
    from commserver.trace.analysis import tables
    from commserver.trace.export import write_csv

    for path in write_csv(tables(_records(args.file)), args.csv):
        print(f"wrote {path}")
    return 0


def _show(args: argparse.Namespace) -> int:
    from commserver.trace.show import Filter, shown

    if args.panel:  # the panel's playback face (server/playback.py) over this file
        from commserver.server import playback

        return playback.main([str(args.file), "--host", args.host, "--port", str(args.port)])

    link = None
    if args.link:
        sender, sep, receiver = args.link.partition(",")
        if not sep:
            raise ValueError(f"--link {quote(args.link)}: expected SENDER,RECEIVER")
        link = (sender, receiver)
    keep = Filter(
        args.robot,
        link,
        args.first,
        args.last,
        args.reason,
        frozenset(args.type) if args.type else None,
    )
    with args.file.open("rb") as f:
        for line in shown(fmt.read_records(f), keep):
            print(line)
    return 0


VERBS = {"replay": _replay, "report": _report, "export": _export, "show": _show}
