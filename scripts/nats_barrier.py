#!/usr/bin/env python3
"""Prototype of the sharded world's tick barrier over NATS (docs/scaling.md, "One huge world").

It starts its own ``nats-server`` on 127.0.0.1 and an ephemeral port, then S shard processes.
Robots stand on a line; shard k owns the k-th slice.  Every tick every robot broadcasts one
message (delay 1 tick, the lookahead).  A shard decides its own senders' copies to its own
receivers, and sends each message that may reach another shard ONCE to that shard, in one
batch per shard pair per tick; the batch, empty or not, is also the barrier token.  The
receiving shard runs range and loss checks for its own receivers in a canonical order
(sender, sequence number), with the project's keyed loss draw, so the deliveries do not
depend on the number of shards.  The run checks that: it recomputes the same world in one
process and compares digests.

    python scripts/nats_barrier.py --shards 2 --ticks 2000             # the pure barrier
    python scripts/nats_barrier.py --shards 2 --ticks 200 --robots 1000  # with border traffic
    python scripts/nats_barrier.py --shards 2 --ticks 2000 --delay 4   # one exchange per 4 ticks

With ``--delay D`` every copy is due D ticks after it was sent, so the lookahead is D and
the shards exchange once per window of D ticks instead of once per tick.

Prints one JSON object: barrier latency per exchange (median, p99, in ms) and per tick,
shard compute and imbalance per exchange, cross-border messages per tick, codec cost per
cross-border message, and whether the sharded deliveries equal the single-process ones.
Exits 1 when they differ, 2 when nats-server or nats-py is missing.  Every wait is bounded;
the script stops the server and the shards it started on every exit path.
"""

from __future__ import annotations

import argparse
import asyncio
import hashlib
import json
import shutil
import subprocess
import sys
import tempfile
import time
from bisect import bisect_left, bisect_right
from collections import defaultdict
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import msgpack

from commserver.core.draws import loss_draw, seed_key

WAIT = 30  # seconds any one step (server start, a shard's barrier) may take before giving up
WARMUP = 5  # first ticks left out of the latency figures (connection set-up, imports warming)
MASK = (1 << 64) - 1


@dataclass(frozen=True)
class World:
    """The prototype world: robots on a line, a broadcast range, a delivery probability."""

    robots: int
    length: float = 1000.0
    radio_range: float = 30.0
    probability: float = 80.0  # percent, as the thesis's loss parameter
    seed: int = 0
    delay: int = 1  # ticks; the lookahead, so also the window between two exchanges

    def x(self, robot: int) -> float:
        """Robot i stands at a fixed, evenly spread position (index order = position order)."""
        return self.length * (robot + 0.5) / max(self.robots, 1)

    def owner(self, robot: int, shards: int) -> int:
        """The shard owning a robot: the slice of the line it stands in."""
        return min(int(self.x(robot) / self.length * shards), shards - 1)


@dataclass
class Shard:
    """One shard's robots, its pending copies and its digest of what it delivered."""

    world: World
    index: int
    shards: int
    key: bytes = b""
    owned: list[int] = field(default_factory=list)
    xs: list[float] = field(default_factory=list)
    pending: list[tuple[int, int, int, int]] = field(default_factory=list)  # due, to, from, seq
    digest: int = 0
    delivered: int = 0

    def __post_init__(self) -> None:
        self.key = seed_key(self.world.seed)
        w = self.world
        self.owned = [r for r in range(w.robots) if w.owner(r, self.shards) == self.index]
        self.xs = [w.x(r) for r in self.owned]  # ascending, as robots stand in index order

    def send_all(self, tick: int) -> dict[int, list[tuple[int, int, float]]]:
        """Every owned robot broadcasts: local copies decided here, the rest batched per shard."""
        out: dict[int, list[tuple[int, int, float]]] = defaultdict(list)
        messages = [(s, tick, x) for s, x in zip(self.owned, self.xs, strict=True)]
        self.receive(messages)
        for sender, seq, x in messages:
            for shard in self._shards_in_range(x):
                if shard != self.index:
                    out[shard].append((sender, seq, x))
        return out

    def _shards_in_range(self, x: float) -> range:
        w, n = self.world, self.shards
        lo = max(int((x - w.radio_range) / w.length * n), 0)
        hi = min(int((x + w.radio_range) / w.length * n), n - 1)
        return range(lo, hi + 1)

    def receive(self, messages: list[tuple[int, int, float]]) -> None:
        """Range and loss checks for this shard's receivers, in canonical (sender, seq) order."""
        r, p = self.world.radio_range, self.world.probability
        for sender, seq, x in sorted(messages):
            lo, hi = bisect_left(self.xs, x - r), bisect_right(self.xs, x + r)
            for receiver in self.owned[lo:hi]:
                if (
                    receiver != sender
                    and loss_draw(self.key, f"r{sender}", seq, f"r{receiver}") < p
                ):
                    self.pending.append((seq + self.world.delay, receiver, sender, seq))

    def deliver(self, tick: int) -> None:
        """Hand out what is due at ``tick`` (sent ``delay`` ticks earlier) into the digest."""
        by_receiver: dict[int, list[tuple[int, int]]] = defaultdict(list)
        for due, receiver, sender, seq in self.pending:
            if due == tick:
                by_receiver[receiver].append((sender, seq))
        for receiver, copies in by_receiver.items():
            copies.sort()  # the canonical order at the boundary: arrival order is not part of it
            text = json.dumps([tick, receiver, copies]).encode()
            self.digest = (
                self.digest + int.from_bytes(hashlib.blake2b(text, digest_size=8).digest(), "big")
            ) & MASK
            self.delivered += len(copies)
        self.pending = [c for c in self.pending if c[0] > tick]


def reference(world: World, ticks: int) -> tuple[int, int]:
    """The same run in one process with one shard: the digest every shard count must match."""
    shard = Shard(world, 0, 1)
    for tick in range(ticks):
        shard.deliver(tick)
        shard.send_all(tick)
    for tick in range(ticks, ticks + world.delay):
        shard.deliver(tick)
    return shard.digest, shard.delivered


# --- a shard process --------------------------------------------------------------
async def run_shard(url: str, world: World, index: int, shards: int, ticks: int) -> dict[str, Any]:
    import nats

    shard = Shard(world, index, shards)
    inbox: dict[int, dict[int, bytes]] = defaultdict(dict)
    arrived = asyncio.Event()

    async def on_batch(msg: Any) -> None:
        # Subject barrier.<to>.<from>.<window>: the payload is decoded later, outside the wait.
        _, _, sender, window = msg.subject.split(".")
        inbox[int(window)][int(sender)] = msg.data
        arrived.set()

    nc = await nats.connect(url, connect_timeout=WAIT)
    try:
        await nc.subscribe(f"barrier.{index}.>", cb=on_batch)
        await nc.flush(timeout=WAIT)
        print("ready", flush=True)
        await asyncio.wait_for(
            asyncio.get_running_loop().run_in_executor(None, sys.stdin.readline), WAIT
        )
        timings: dict[str, list[float]] = {"barrier": [], "compute": [], "codec": []}
        border, window = 0, world.delay  # copies sent in a window are due after it ends
        out: dict[int, list[tuple[int, int, float]]] = defaultdict(list)
        compute = 0.0
        for tick in range(ticks):
            t0 = time.perf_counter()
            shard.deliver(tick)
            for peer, batch in shard.send_all(tick).items():
                out[peer] += batch
            compute += time.perf_counter() - t0
            if (tick + 1) % window and tick != ticks - 1:
                continue
            t1 = time.perf_counter()
            payloads = {p: msgpack.packb(out.pop(p, [])) for p in range(shards) if p != index}
            t2 = time.perf_counter()
            w = tick // window
            for peer, payload in payloads.items():
                await nc.publish(f"barrier.{peer}.{index}.{w}", payload)
            await nc.flush(timeout=WAIT)
            while len(inbox[w]) < shards - 1:  # the barrier: every peer's batch of this window
                arrived.clear()
                try:
                    await asyncio.wait_for(arrived.wait(), WAIT)
                except TimeoutError:  # say what is missing: the only account of a hang
                    raise TimeoutError(
                        f"shard {index}, tick {tick}, window {w}: batches from shards "
                        f"{sorted(inbox[w])} of {shards - 1} peers after {WAIT} s; windows "
                        f"waiting: {sorted(k for k, v in inbox.items() if v)}"
                    ) from None
            t3 = time.perf_counter()
            batches = [msgpack.unpackb(data) for data in inbox.pop(w).values()]
            t4 = time.perf_counter()
            for batch in batches:
                border += len(batch)
                shard.receive([tuple(m) for m in batch])
            t5 = time.perf_counter()
            timings["barrier"].append(t3 - t2)
            timings["compute"].append(compute + (t5 - t4))
            timings["codec"].append((t2 - t1) + (t4 - t3))
            compute = 0.0
        for tick in range(ticks, ticks + window):
            shard.deliver(tick)
    finally:
        await nc.close()
    return {**timings, "digest": shard.digest, "delivered": shard.delivered, "border": border}


# --- the coordinator --------------------------------------------------------------
def start_nats(workdir: Path) -> tuple[subprocess.Popen[bytes], str]:
    """nats-server on 127.0.0.1 and a port the OS picks; its URL read from the ports file."""
    binary = shutil.which("nats-server")
    if binary is None:
        raise FileNotFoundError(
            "nats-server is not installed (Debian: apt-get install nats-server)"
        )
    proc = subprocess.Popen(
        [binary, "-a", "127.0.0.1", "-p", "-1", "--ports_file_dir", str(workdir)],
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
    )
    deadline = time.monotonic() + WAIT
    while time.monotonic() < deadline:
        for ports in workdir.glob("*.ports"):
            text = ports.read_text()
            if text.strip():
                return proc, json.loads(text)["nats"][0]
        if proc.poll() is not None:
            raise RuntimeError(f"nats-server exited with code {proc.returncode}")
        time.sleep(0.01)  # polling for a file the server writes; bounded by the deadline above
    proc.kill()
    raise TimeoutError("nats-server did not write its ports file in time")


def stop(proc: subprocess.Popen[Any]) -> None:
    """Terminate a child, then kill it if it does not exit in time."""
    if proc.poll() is None:
        proc.terminate()
        try:
            proc.wait(timeout=5)
        except subprocess.TimeoutExpired:
            proc.kill()
            proc.wait()


def run(args: argparse.Namespace) -> dict[str, Any]:
    world = World(args.robots, seed=args.seed, delay=args.delay)
    with tempfile.TemporaryDirectory() as tmp:
        server, url = start_nats(Path(tmp))
        workers: list[subprocess.Popen[str]] = []
        try:
            for i in range(args.shards):
                cmd = [sys.executable, __file__, "--worker", str(i), "--url", url]
                cmd += ["--shards", str(args.shards), "--ticks", str(args.ticks)]
                cmd += ["--robots", str(args.robots), "--seed", str(args.seed)]
                cmd += ["--delay", str(args.delay)]
                workers.append(
                    subprocess.Popen(cmd, stdin=subprocess.PIPE, stdout=subprocess.PIPE, text=True)
                )
            for w in workers:  # every shard subscribed before anyone publishes tick 0
                assert w.stdout is not None
                if w.stdout.readline().strip() != "ready":
                    raise RuntimeError("a shard failed to start")
            for w in workers:
                assert w.stdin is not None
                w.stdin.write("go\n")
                w.stdin.flush()
            results = []
            for w in workers:
                out, _ = w.communicate(timeout=WAIT + args.ticks)
                if w.returncode != 0:
                    raise RuntimeError(f"a shard exited with code {w.returncode}")
                results.append(json.loads(out))
        finally:
            for w in workers:
                stop(w)
            stop(server)
    return summarise(args, world, results)


def per_exchange(results: list[dict[str, Any]], key: str, combine: Any = max) -> list[float]:
    """One figure per exchange (ms) over the shards, warm-up exchanges left out."""
    rows = [combine(vals) * 1000 for vals in zip(*(r[key] for r in results), strict=True)]
    return rows[WARMUP:] or [0.0]


def spread(values: list[float]) -> float:
    return max(values) - min(values)


def pct(values: list[float], q: float) -> float:
    ordered = sorted(values)
    return round(ordered[min(len(ordered) - 1, int(len(ordered) * q))], 3)


def summarise(
    args: argparse.Namespace, world: World, results: list[dict[str, Any]]
) -> dict[str, Any]:
    # A tick's barrier is over when the slowest shard has every batch: the max over shards.
    barrier = per_exchange(results, "barrier")
    window = world.delay
    codec_s = sum(sum(r["codec"]) for r in results)
    border = sum(r["border"] for r in results)
    digest = sum(r["digest"] for r in results) & MASK
    delivered = sum(r["delivered"] for r in results)
    ref_digest, ref_delivered = reference(world, args.ticks)
    return {
        "shards": args.shards,
        "ticks": args.ticks,
        "robots": args.robots,
        "window_ticks": window,
        "exchanges": len(results[0]["barrier"]),
        "barrier_ms_median": pct(barrier, 0.5),
        "barrier_ms_p99": pct(barrier, 0.99),
        "barrier_ms_per_tick_median": round(pct(barrier, 0.5) / window, 3),
        "compute_ms_median": pct(per_exchange(results, "compute"), 0.5),
        "imbalance_ms_median": pct(per_exchange(results, "compute", spread), 0.5),
        "border_messages_per_tick": round(border / args.ticks, 1),
        "codec_us_per_border_message": round(codec_s * 1e6 / border, 2) if border else None,
        "delivered": delivered,
        "same_as_one_shard": (digest, delivered) == (ref_digest, ref_delivered),
    }


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--shards", type=int, default=2, help="shard processes (default 2)")
    parser.add_argument("--ticks", type=int, default=2000, help="ticks to run (default 2000)")
    parser.add_argument(
        "--robots", type=int, default=0, help="robots on the line (0: pure barrier)"
    )
    parser.add_argument("--seed", type=int, default=7, help="seed of the loss draws")
    parser.add_argument(
        "--delay", type=int, default=1, help="delay in ticks = lookahead = ticks per exchange"
    )
    parser.add_argument("--worker", type=int, help=argparse.SUPPRESS)
    parser.add_argument("--url", help=argparse.SUPPRESS)
    args = parser.parse_args(argv)
    if args.worker is not None:
        world = World(args.robots, seed=args.seed, delay=args.delay)
        result = asyncio.run(run_shard(args.url, world, args.worker, args.shards, args.ticks))
        print(json.dumps(result))
        return 0
    if args.shards < 2 or args.ticks < 1 or args.delay < 1:
        parser.error("--shards must be at least 2, --ticks and --delay at least 1")
    try:
        import nats  # noqa: F401  (checked here so a missing client is one clear line)
    except ImportError:
        print("nats_barrier: needs nats-py (pip install nats-py)", file=sys.stderr)
        return 2
    try:
        summary = run(args)
    except FileNotFoundError as exc:
        print(f"nats_barrier: {exc}", file=sys.stderr)
        return 2
    print(json.dumps(summary))
    return 0 if summary["same_as_one_shard"] else 1


if __name__ == "__main__":
    sys.exit(main())
