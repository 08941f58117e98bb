"""``Keyed``'s batched draws equal the documented per-copy key (``copy_uniform``)."""

from __future__ import annotations

from hypothesis import given, settings
from hypothesis import strategies as st

from commserver.core.draws import Keyed, Stream, copy_uniform, seed_key

# Any name a robot may have (no NUL), short and past one BLAKE2b block (128 bytes).
NAMES = st.text(st.characters(codec="utf-8", exclude_characters="\x00"), min_size=1, max_size=80)
SEEDS = st.integers(-(2**127), 2**127 - 1)
SEQS = st.integers(0, 2**64)


@settings(max_examples=200, deadline=None)
@given(
    seed=SEEDS,
    sender=NAMES,
    seq=SEQS,
    receivers=st.lists(NAMES, max_size=6),
    stream=st.sampled_from(list(Stream)),
)
def test_copy_pairs_are_draws_0_and_1_of_each_receivers_original(
    seed: int, sender: str, seq: int, receivers: list[str], stream: Stream
) -> None:
    key = seed_key(seed)
    expected = [copy_uniform(key, stream, sender, seq, r, 0, k) for r in receivers for k in (0, 1)]
    assert Keyed(key).copy_pairs(stream, sender, seq, receivers) == expected


@settings(max_examples=200, deadline=None)
@given(seed=SEEDS, head=st.binary(max_size=300))
def test_pair_is_unit_of_head_then_0_and_head_then_1(seed: int, head: bytes) -> None:
    keyed = Keyed(seed_key(seed))
    assert keyed.pair(head) == (keyed.unit(head + b"0"), keyed.unit(head + b"1"))


def test_a_draw_is_a_known_number() -> None:
    """Pinned: a change of key bytes or of the digest's reading shows here, not only as
    a drift in the statistical suites."""
    (first, _second) = Keyed(seed_key(7)).copy_pairs(Stream.BURST, "snd", 12, ["a"])
    assert first.hex() == "0x1.1e5b1d4f2a764p-1"
