"""The keyed draws: ``Keyed``'s batched draws equal the documented per-copy key
(``copy_uniform``), and the C ``Keyed`` (``commserver.core._draws``) equals the
pure-Python one bit for bit, errors included."""

from __future__ import annotations

import hashlib
import os
import subprocess
import sys
import tracemalloc
from collections.abc import Callable
from typing import Any

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from commserver.core import draws
from commserver.core.draws import (
    Draws,
    Keyed,
    PureKeyed,
    Stream,
    copy_uniform,
    loss_draw,
    pure_loss_draw,
    seed_key,
    window_uniform,
)
from commserver.core.radio.context import CopyContext, LinkState

try:
    from commserver.core._draws import Keyed as CKeyed
except ImportError:
    CKeyed = None  # type: ignore[assignment,misc]

needs_c = pytest.mark.skipif(
    CKeyed is None,
    reason="the C extension commserver.core._draws is not built "
    "(pip install builds it where a C compiler is)",
)
# Every Keyed there is here: the pure one always, the C one where it was built.
TYPES: list[Callable[[bytes], Draws]] = [PureKeyed] + ([CKeyed] if CKeyed is not None else [])

# Any name a robot may have (no NUL), short and past one BLAKE2b block (128 bytes).
NAMES = st.text(st.characters(codec="utf-8", exclude_characters="\x00"), min_size=1, max_size=80)
# Any str that encodes: NUL, non-ASCII, and lengths around the block size (ASCII and
# two-byte characters), so a draw's bytes end on, just before and just after a block.
ANY_NAMES = st.one_of(
    st.text(st.characters(codec="utf-8"), max_size=300),
    st.integers(0, 300).map(lambda n: "r" * n),
    st.integers(0, 150).map(lambda n: "é" * n),
)
SEEDS = st.integers(-(2**127), 2**127 - 1)
SEQS = st.integers(0, 2**64)
BIG_SEQS = st.one_of(SEQS, st.integers(0, 10**400), st.integers(-(2**70), -1))
STREAMS = st.one_of(st.sampled_from(list(Stream)), st.integers(-(2**70), 2**70))
KEYS = st.one_of(SEEDS.map(seed_key), st.binary(max_size=64))
BOUNDARY_LENGTHS = (0, 1, 127, 128, 129, 255, 256, 257)


def reference_unit(key: bytes, data: bytes) -> float:
    """One draw as draws.py documents it: hashlib's keyed BLAKE2b-64, read big-endian."""
    digest = hashlib.blake2b(data, key=key, digest_size=8).digest()
    return int.from_bytes(digest, "big") * draws.UNIT


@pytest.mark.parametrize("make", TYPES)
@settings(max_examples=200, deadline=None)
@given(
    seed=SEEDS,
    sender=NAMES,
    seq=SEQS,
    receivers=st.lists(NAMES, max_size=6),
    stream=st.sampled_from(list(Stream)),
)
def test_copy_pairs_are_draws_0_and_1_of_each_receivers_original(
    make: Callable[[bytes], Draws],
    seed: int,
    sender: str,
    seq: int,
    receivers: list[str],
    stream: Stream,
) -> None:
    key = seed_key(seed)
    expected = [copy_uniform(key, stream, sender, seq, r, 0, k) for r in receivers for k in (0, 1)]
    assert make(key).copy_pairs(stream, sender, seq, receivers) == expected


@pytest.mark.parametrize("make", TYPES)
@settings(max_examples=200, deadline=None)
@given(seed=SEEDS, head=st.binary(max_size=300))
def test_pair_is_unit_of_head_then_0_and_head_then_1(
    make: Callable[[bytes], Draws], seed: int, head: bytes
) -> None:
    keyed = make(seed_key(seed))
    assert keyed.pair(head) == (keyed.unit(head + b"0"), keyed.unit(head + b"1"))


@pytest.mark.parametrize("make", TYPES)
@pytest.mark.parametrize("key_length", [0, 1, 16, 63, 64])
def test_unit_is_hashlibs_keyed_blake2b_at_every_length_around_the_blocks(
    make: Callable[[bytes], Draws], key_length: int
) -> None:
    """Every data length from 0 to 400 bytes: the empty draw (the key block is then the
    final one), one block, exactly one and two blocks, and one byte past them."""
    key = bytes(range(7, 7 + key_length))
    keyed = make(key)
    data = bytes((i * 131 + 17) % 256 for i in range(400))
    for n in range(401):
        assert keyed.unit(data[:n]) == reference_unit(key, data[:n]), n


def test_a_draw_is_a_known_number() -> None:
    """Pinned: a change of key bytes or of the digest's reading shows here, not only as
    a drift in the statistical suites."""
    for make in TYPES:
        (first, _second) = make(seed_key(7)).copy_pairs(Stream.BURST, "snd", 12, ["a"])
        assert first.hex() == "0x1.1e5b1d4f2a764p-1"


@needs_c
@settings(max_examples=300, deadline=None)
@given(key=KEYS, data=st.one_of(st.binary(max_size=600), st.sampled_from(BOUNDARY_LENGTHS)))
def test_c_unit_and_pair_equal_the_pure_ones(key: bytes, data: bytes | int) -> None:
    raw = b"\xff" * data if isinstance(data, int) else data
    c, pure = CKeyed(key), PureKeyed(key)
    assert c.unit(raw) == pure.unit(raw) == reference_unit(key, raw)
    assert c.pair(raw) == pure.pair(raw)


@needs_c
@settings(max_examples=300, deadline=None)
@given(
    seed=SEEDS,
    stream=STREAMS,
    sender=ANY_NAMES,
    seq=BIG_SEQS,
    receivers=st.one_of(st.lists(ANY_NAMES, max_size=5), st.tuples(ANY_NAMES, ANY_NAMES)),
)
def test_c_copy_pairs_equal_the_pure_ones(
    seed: int,
    stream: int,
    sender: str,
    seq: int,
    receivers: list[str] | tuple[str, str],
) -> None:
    """Streams beyond the enum, negative and past 64 bits, and sequence numbers past
    64 bits (formatted by the pure Keyed's fallback) give the same numbers too."""
    key = seed_key(seed)
    got = CKeyed(key).copy_pairs(stream, sender, seq, receivers)
    assert got == PureKeyed(key).copy_pairs(stream, sender, seq, receivers)


@needs_c
def test_c_copy_pairs_at_every_length_around_the_blocks() -> None:
    """A receiver name of every length 0..300: the draw's bytes (about 20 before the
    receiver) end on and either side of the first and second block boundaries."""
    key = seed_key(-3)
    c, pure = CKeyed(key), PureKeyed(key)
    for n in range(301):
        receivers = ["x" * n, "é" * (n // 2)]
        assert c.copy_pairs(Stream.FADING, "snd", 99, receivers) == pure.copy_pairs(
            Stream.FADING, "snd", 99, receivers
        ), n


@needs_c
def test_c_rounds_digests_to_floats_as_python_does() -> None:
    """A digest past 2**53 loses its low bits in the float; Python rounds half to even.
    20,000 draws include digests whose dropped bits are exactly a half (about one in
    2,048 of those with the top bit set): counted, so the check cannot pass vacuously."""
    key = seed_key(2**126)
    c = CKeyed(key)
    ties = high = 0
    for i in range(20_000):
        data = b"%d" % i
        value = int.from_bytes(hashlib.blake2b(data, key=key, digest_size=8).digest(), "big")
        high += value >= 2**63
        ties += value >= 2**63 and value & 0x7FF == 0x400
        assert c.unit(data) == value * draws.UNIT, i
    assert high > 9_000
    assert ties >= 1


@settings(max_examples=200, deadline=None)
@given(key=KEYS, sender=ANY_NAMES, seq=BIG_SEQS, receiver=ANY_NAMES)
def test_loss_draw_is_v1s(key: bytes, sender: str, seq: int, receiver: str) -> None:
    """loss_draw through the cached Keyed is v1's hashlib draw times 100/2**64 exactly."""
    assert loss_draw(key, sender, seq, receiver) == pure_loss_draw(key, sender, seq, receiver)


@pytest.mark.parametrize("make", TYPES)
@settings(max_examples=150, deadline=None)
@given(
    seed=SEEDS,
    names=st.tuples(ANY_NAMES, ANY_NAMES),
    seq=BIG_SEQS,
    stream=st.sampled_from(list(Stream)),
    copy=st.integers(0, 3),
    k=st.integers(0, 5),
    window=st.integers(-(2**70), 2**70),
)
def test_a_copys_draws_are_copy_uniform_and_window_uniform(
    make: Callable[[bytes], Draws],
    seed: int,
    names: tuple[str, str],
    seq: int,
    stream: Stream,
    copy: int,
    k: int,
    window: int,
) -> None:
    """CopyContext's draws with either Keyed are the documented per-copy and per-window keys."""
    key = seed_key(seed)
    sender, receiver = names
    ctx = CopyContext(key, make(key), sender, seq, receiver, 0, {}, LinkState())
    assert ctx.uniform(stream, k, copy) == copy_uniform(key, stream, sender, seq, receiver, copy, k)
    assert ctx.uniform_pair(stream, copy) == (
        copy_uniform(key, stream, sender, seq, receiver, copy, 0),
        copy_uniform(key, stream, sender, seq, receiver, copy, 1),
    )
    assert ctx.window_uniform(stream, window, k) == window_uniform(
        key, stream, sender, receiver, window, k
    )


def outcome(call: Callable[[], object]) -> tuple[str, Any]:
    """What a call gives: its value, or its error's type and message."""
    try:
        return ("value", call())
    except Exception as error:  # compared whole, whatever it is
        return (type(error).__name__, str(error))


SURROGATE = "a\udc80b"
ITERATOR = object()  # stands for a fresh iterator of receivers in each call
# (method, args, kwargs): odd types, surrogates, keywords and wrong counts.
BAD_CALLS: list[tuple[str, tuple[Any, ...], dict[str, Any]]] = [
    ("unit", ("text",), {}),
    ("unit", (None,), {}),
    ("unit", (bytearray(b"abc"),), {}),
    ("unit", (memoryview(b"abc"),), {}),
    ("unit", (), {"data": b"abc"}),
    ("unit", (), {}),
    ("unit", (b"a", b"b"), {}),
    ("pair", (bytearray(b"abc"),), {}),
    ("pair", (memoryview(b"abc"),), {}),
    ("pair", ("text",), {}),
    ("pair", (), {"head": b"x"}),
    ("copy_pairs", (Stream.LOSS, SURROGATE, 1, ["b"]), {}),
    ("copy_pairs", (Stream.LOSS, "a", 1, ["b", SURROGATE]), {}),
    ("copy_pairs", (Stream.LOSS, b"a", 1, ["b"]), {}),
    ("copy_pairs", (Stream.LOSS, "a", 1, ["b", 7]), {}),
    ("copy_pairs", (Stream.LOSS, "a", 1, "bc"), {}),
    ("copy_pairs", (Stream.LOSS, "a", 1, ITERATOR), {}),
    ("copy_pairs", (Stream.LOSS, "a", 1, None), {}),
    ("copy_pairs", (Stream.LOSS, "a", True, ["b"]), {}),
    ("copy_pairs", (Stream.LOSS, "a", 2.5, ["b"]), {}),
    ("copy_pairs", (Stream.LOSS, "a", "3", ["b"]), {}),
    ("copy_pairs", (Stream.LOSS, "a", None, ["b"]), {}),
    ("copy_pairs", (Stream.LOSS, "a", 10**5000, ["b"]), {}),
    ("copy_pairs", ("3", "a", 1, ["b"]), {}),
    ("copy_pairs", (2.5, "a", 1, ["b"]), {}),
    ("copy_pairs", (None, "a", 1, ["b"]), {}),
    ("copy_pairs", (10**5000, "a", 1, ["b"]), {}),
    ("copy_pairs", (Stream.LOSS, "a", 1), {}),
    ("copy_pairs", (), {"stream": 1, "sender": "a", "seq": 1, "receivers": ["b"]}),
]


@needs_c
@pytest.mark.parametrize(("method", "args", "kwargs"), BAD_CALLS)
def test_c_odd_input_gives_what_the_pure_keyed_gives(
    method: str, args: tuple[Any, ...], kwargs: dict[str, Any]
) -> None:
    """The same value or the same error (type and message) as the pure Keyed."""
    key = seed_key(1)

    def fresh() -> tuple[Any, ...]:
        return tuple(iter(["b", "c"]) if a is ITERATOR else a for a in args)

    c = outcome(lambda: getattr(CKeyed(key), method)(*fresh(), **kwargs))
    assert c == outcome(lambda: getattr(PureKeyed(key), method)(*fresh(), **kwargs))


@needs_c
@pytest.mark.parametrize("key", ["text", None, b"k" * 65, bytearray(b"k" * 16), 5])
def test_c_keyed_takes_the_keys_hashlib_takes(key: Any) -> None:
    c = outcome(lambda: CKeyed(key).unit(b"x"))
    assert c == outcome(lambda: PureKeyed(key).unit(b"x"))


STREAM_PAST_THE_ENUM = 10**6 + 1  # an int object of its own, whose references are counted


def run_many(keyed: Draws, sender: str, receivers: list[str], data: bytes) -> None:
    stream = STREAM_PAST_THE_ENUM
    for seq in range(100_000):
        keyed.unit(data)
        keyed.pair(data)
        keyed.copy_pairs(Stream.BURST if seq % 2 else stream, sender, seq, receivers)
    for seq in range(3_000):
        keyed.copy_pairs(Stream.BURST, sender, 2**70 + seq, receivers)  # formatted by str()
        keyed.unit(data=data)  # the pure Keyed's fallback: a keyword
        keyed.copy_pairs(Stream.BURST, sender, True, receivers)  # ... not an exact int


@needs_c
def test_c_keyed_leaks_neither_references_nor_memory() -> None:
    """300,000 fast-path calls, 3,000 with a sequence number past 64 bits and 6,000 handed
    to the pure Keyed: the inputs' reference counts are what they were, and traced
    memory grows by less than 64 KiB (one leaked object per call would be at least
    100 KiB; the tolerance is for tracemalloc's own bookkeeping)."""
    keyed = CKeyed(seed_key(5))
    sender, receivers, data = "sender-é" * 20, ["r1", "r-é" * 60], b"d" * 200
    inputs = (keyed, sender, receivers, data, STREAM_PAST_THE_ENUM, *receivers)
    run_many(keyed, sender, receivers, data)  # warm: the fallback's pure Keyed, caches
    counts = [sys.getrefcount(x) for x in inputs]
    tracemalloc.start()
    try:
        before = tracemalloc.get_traced_memory()[0]
        run_many(keyed, sender, receivers, data)
        grown = tracemalloc.get_traced_memory()[0] - before
    finally:
        tracemalloc.stop()
    assert [sys.getrefcount(x) for x in inputs] == counts
    assert grown < 64 * 1024


def imported_keyed(env: dict[str, str]) -> str:
    """Which Keyed a fresh interpreter's draws module uses, under env."""
    code = "from commserver.core import draws; print(draws.COMPILED, draws.Keyed.__module__)"
    done = subprocess.run(
        [sys.executable, "-c", code], env=env, capture_output=True, text=True, check=True
    )
    return done.stdout.strip()


def plain_env() -> dict[str, str]:
    """This environment without COMMSERVER_PURE_DRAWS."""
    return {k: v for k, v in os.environ.items() if k != "COMMSERVER_PURE_DRAWS"}


def test_the_environment_forces_the_pure_keyed() -> None:
    env = {**plain_env(), "COMMSERVER_PURE_DRAWS": "1"}
    assert imported_keyed(env) == "False commserver.core.draws"


@needs_c
def test_the_c_keyed_is_used_where_it_was_built() -> None:
    assert imported_keyed(plain_env()) == "True commserver.core._draws"


def test_compiled_says_which_keyed_is_in_use() -> None:
    in_c = Keyed.__module__ == "commserver.core._draws"
    pure: object = PureKeyed
    assert in_c is draws.COMPILED is (draws.Keyed is not pure)
