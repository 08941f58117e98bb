"""``scripts/fuzz``: fuzz a fresh server at volume, or replay one saved finding.

scripts/fuzz                        # 100,000 inputs per endpoint
scripts/fuzz --per-endpoint 1000    # the suite's quick mode is of this size
scripts/fuzz --replay fuzz-findings/finding-0000.bin
"""

from __future__ import annotations

import argparse
import json
import socket
import sys
import tempfile
from pathlib import Path

from commserver.tools.fuzz.http_wire import HttpConn, half_close_and_read
from commserver.tools.fuzz.run import Fuzzer
from commserver.tools.fuzz.wire import ANSWER_TIMEOUT, Answer, Conn
from commserver.tools.process import launch, stop_on_sigterm


def main(argv: list[str] | None = None) -> int:
    """Run; exit status 1 when anything was found."""
    args = parser().parse_args(argv)
    stop_on_sigterm()
    if args.replay:
        return replay(Path(args.replay), args.server_source)
    workdir = Path(args.out)
    workdir.mkdir(parents=True, exist_ok=True)
    source = Path(args.server_source) if args.server_source else None
    trace_dir = workdir / "tracemalloc" if args.tracemalloc else None
    http = not args.no_http  # --no-http: a --server-source older than the HTTP face
    server = launch(workdir / "server.log", tuple(args.server_arg), source, trace_dir, http=http)
    try:
        fuzzer = Fuzzer(
            server,
            workdir,
            seed=args.seed,
            check_every=args.check_every,
            trace=args.tracemalloc,
            progress=not args.quiet,
        )
        report = fuzzer.run(args.per_endpoint)
    finally:
        code = server.stop()
    summary = report.summary() | {"server_exit_code": code, "server_log": str(server.log.path)}
    print(json.dumps(summary, indent=2))
    return 1 if report.findings or code != 0 else 0


def parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="scripts/fuzz", description=__doc__.split("\n")[0])
    p.add_argument("--per-endpoint", type=int, default=100_000, help="inputs per endpoint")
    p.add_argument("--check-every", type=int, default=1000, help="inputs per endpoint per check")
    p.add_argument("--seed", type=int, default=0, help="seed of the generated inputs")
    p.add_argument("--out", default="fuzz-findings", help="findings, notes and server log")
    p.add_argument(
        "--server-arg", action="append", default=[], help="an extra flag for commserver serve"
    )
    p.add_argument(
        "--server-source", help="a src/ directory to run the server from (e.g. an old commit)"
    )
    p.add_argument("--replay", metavar="FINDING.bin", help="replay one saved finding")
    p.add_argument("--no-http", action="store_true", help="the three TCP endpoints only")
    p.add_argument("--quiet", action="store_true", help="no line per check on stderr")
    p.add_argument(
        "--tracemalloc",
        action="store_true",
        help="trace the server's allocations; print the sites that grew after the first check",
    )
    return p


def replay(path: Path, source: str | None = None) -> int:
    """Send a finding's bytes to a fresh server; print what came back and any traceback."""
    note = json.loads(path.with_suffix(".json").read_text())
    with tempfile.TemporaryDirectory() as tmp:
        server = launch(
            Path(tmp) / "server.log",
            source=Path(source) if source else None,
            http=note["endpoint"] == "http",
        )
        try:
            answer = _send_and_read(server.ports[note["endpoint"]], note["endpoint"], path)
            for frame in answer.frames:
                print(frame)
            print(f"closed={answer.closed} reset={answer.reset} timed_out={answer.timed_out}")
        finally:
            server.stop()
            server.log.scan()
        for line in server.log.excerpts:
            print(line)
        print(f"tracebacks in the server log: {server.log.tracebacks}")
    return 1 if server.log.tracebacks else 0


def _send_and_read(port: int, endpoint: str, path: Path) -> Answer:
    """The finding's bytes, a half-close, and everything the server says until it closes."""
    answer = Answer()
    if endpoint == "http":
        http_conn = HttpConn(port)
        http_conn.send(path.read_bytes())
        half_close_and_read(http_conn, answer)
        http_conn.close()
        return answer
    conn = Conn(port)
    conn.send(path.read_bytes())
    conn.sock.shutdown(socket.SHUT_WR)
    conn.read_until(lambda f: False, answer, ANSWER_TIMEOUT)
    conn.close()
    return answer


if __name__ == "__main__":
    sys.exit(main())
