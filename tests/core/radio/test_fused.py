"""The fused stage bodies against the straightforward stages, on random scenarios.

``Pipeline.channel`` computes a threshold link's received power and reception in one
body, ``burst.decide`` and the jitter take two draws with one call
(``CopyContext.uniform_pair``), and ``delay.place`` runs propagation, reorder, jitter
and FIFO in one body.  Each must give bit-identical numbers and the same reason as the
stages they replace: the references here are the general ``pathloss.receive_power`` +
``reception.decide``, and the documented per-copy key (``draws.copy_uniform``) with the
formulas written out, copy after copy on one link's state.
"""

from __future__ import annotations

import math

from hypothesis import given, settings
from hypothesis import strategies as st

from commserver.core import radio
from commserver.core.draws import Keyed, Stream, copy_uniform, seed_key, standard_normal
from commserver.core.params import NEVER_DUE, ParamStore, Value
from commserver.core.pipeline import Link, Pipeline
from commserver.core.radio import burst, delay, pathloss, reception
from commserver.core.radio.context import CopyContext, LinkState
from commserver.core.types import Reason

NAMES = st.text(st.characters(codec="utf-8", exclude_characters="\x00"), min_size=1, max_size=12)
SEEDS = st.integers(-(2**63), 2**63 - 1)
SEQS = st.integers(0, 2**40)
TICKS = st.integers(0, 10**6)


def finite(low: float, high: float) -> st.SearchStrategy[float]:
    return st.floats(low, high, allow_nan=False, allow_infinity=False)


def defaults() -> dict[str, Value]:
    return dict(ParamStore(radio.TABLE, radio.RULES).effective("a", "b"))


def context(
    seed: int, names: tuple[str, str], seq: int, tick: int, values: dict[str, Value]
) -> CopyContext:
    key = seed_key(seed)
    return CopyContext(key, Keyed(key), names[0], seq, names[1], tick, values, LinkState())


def bits(x: float | None) -> str | None:
    """A float's exact bits (so -0.0 and 0.0 differ)."""
    return None if x is None else x.hex()


@settings(max_examples=300, deadline=None)
@given(
    seed=SEEDS,
    names=st.tuples(NAMES, NAMES),
    seq=SEQS,
    stream=st.sampled_from(list(Stream)),
    copy=st.integers(0, 5),
)
def test_uniform_and_uniform_pair_are_the_keyed_draws(
    seed: int, names: tuple[str, str], seq: int, stream: Stream, copy: int
) -> None:
    ctx = context(seed, names, seq, 0, defaults())
    first, second = ctx.uniform_pair(stream, copy)
    key = seed_key(seed)
    assert first == copy_uniform(key, stream, names[0], seq, names[1], copy, 0)
    assert second == copy_uniform(key, stream, names[0], seq, names[1], copy, 1)
    for k in range(3):
        assert ctx.uniform(stream, k, copy) == copy_uniform(
            key, stream, names[0], seq, names[1], copy, k
        )


@settings(max_examples=400, deadline=None)
@given(
    seed=SEEDS,
    names=st.tuples(NAMES, NAMES),
    seq=SEQS,
    kind=st.sampled_from(["log_distance", "three_log", "friis"]),
    sigma=st.one_of(st.just(0.0), finite(0, 100)),
    tx=finite(-1000, 1000),
    sensitivity=finite(-1000, 1000),
    noise=finite(-1000, 1000),
    extra=st.one_of(st.just(0.0), finite(0, 500)),
    distance=finite(0, 1e6),
)
def test_the_fused_threshold_channel_is_receive_power_then_reception(
    seed: int,
    names: tuple[str, str],
    seq: int,
    kind: str,
    sigma: float,
    tx: float,
    sensitivity: float,
    noise: float,
    extra: float,
    distance: float,
) -> None:
    values = defaults()
    values.update(
        {
            "path_loss.kind": kind,
            "path_loss.shadowing_sigma_db": sigma,
            "path_loss.tx_power_dbm": tx,
            "reception.sensitivity_dbm": sensitivity,
            "reception.noise_floor_dbm": noise,
        }
    )
    link = Link(values, LinkState())
    assert link.threshold
    assert link.path_loss
    fused, plain = (context(seed, names, seq, 3, values) for _ in range(2))
    for ctx in (fused, plain):
        ctx.distance, ctx.extra_loss_db = distance, extra
    reason = Pipeline.channel(link, fused)
    pathloss.receive_power(plain, pathloss.loss_db(values, distance))
    assert reason == reception.decide(plain)
    for field in ("path_loss_db", "rx_power_dbm", "snr_db", "draw"):
        assert bits(getattr(fused, field)) == bits(getattr(plain, field)), field


def test_a_link_off_the_threshold_channel_takes_the_general_stages() -> None:
    for change in (
        {"reception.kind": "logistic"},
        {"path_loss.fading": "nakagami"},
        {"path_loss.shadowing_sigma_db": 6.0, "path_loss.coherence_ticks": 5},
    ):
        values = {**defaults(), "path_loss.kind": "log_distance", **change}
        assert not Link(values, LinkState()).threshold, change


@settings(max_examples=200, deadline=None)
@given(
    seed=SEEDS,
    names=st.tuples(NAMES, NAMES),
    seq=SEQS,
    p=st.floats(0, 1),
    r=st.floats(0, 1),
    loss_bad=st.floats(0, 1),
    loss_good=st.floats(0, 1),
    copies=st.integers(1, 30),
)
def test_burst_decide_steps_the_chain_as_its_two_keyed_draws_say(
    seed: int,
    names: tuple[str, str],
    seq: int,
    p: float,
    r: float,
    loss_bad: float,
    loss_good: float,
    copies: int,
) -> None:
    values = defaults()
    values.update(
        {
            "burst_loss.p": p,
            "burst_loss.r": r,
            "burst_loss.loss_bad": loss_bad,
            "burst_loss.loss_good": loss_good,
        }
    )
    key, state, bad = seed_key(seed), LinkState(), False
    for n in range(copies):
        ctx = context(seed, names, seq + n, 0, values)
        ctx.state = state
        reason = burst.decide(ctx)
        step = copy_uniform(key, Stream.BURST, names[0], seq + n, names[1], 0, 0)
        bad = step >= r if bad else step < p
        draw = copy_uniform(key, Stream.BURST, names[0], seq + n, names[1], 0, 1)
        assert state.bad == bad
        assert ctx.draw == draw
        assert reason == (Reason.BURST_LOSS if draw < (loss_bad if bad else loss_good) else None)


def reference_place(
    key: bytes, ctx: CopyContext, copy: int, base: int, state: LinkState
) -> tuple[int, int, int, int]:
    """delay.place as the module documents it, stage by stage, from copy_uniform."""
    values, sent = ctx.values, ctx.sent_tick

    def uniform(stream: Stream, k: int) -> float:
        return copy_uniform(key, stream, ctx.sender, ctx.seq, ctx.receiver, copy, k)

    speed = float(values["propagation.speed"])  # type: ignore[arg-type]
    propagation = math.ceil(ctx.distance / speed) if speed and ctx.distance is not None else 0
    prob, gap = float(values["reorder.prob"]), int(values["reorder.gap"])  # type: ignore[arg-type]
    if prob:
        if state.since_reorder >= gap - 1 and uniform(Stream.REORDER, 0) < prob:
            state.since_reorder = 0
            return (min(sent + propagation, NEVER_DUE), base, propagation, -base)
        state.since_reorder += 1
    amount = float(values["jitter.amount"])  # type: ignore[arg-type]
    jitter = 0
    if amount:
        u1 = uniform(Stream.JITTER, 0)
        if values["jitter.kind"] == "uniform":
            jitter = round(-amount + 2.0 * amount * u1)
        else:
            jitter = round(amount * standard_normal(u1, uniform(Stream.JITTER, 1)))
    tick = min(sent + max(base, base + propagation + jitter), NEVER_DUE)
    if amount and values["jitter.order"] == "fifo":
        tick = max(tick, state.last_received)
        state.last_received = tick
    return (tick, base, propagation, tick - sent - base - propagation)


@settings(max_examples=300, deadline=None)
@given(
    seed=SEEDS,
    names=st.tuples(NAMES, NAMES),
    seq=SEQS,
    tick=TICKS,
    speed=st.one_of(st.just(0.0), finite(1e-6, 1e6)),
    distance=st.one_of(st.none(), finite(0, 1e6)),
    amount=st.one_of(st.just(0.0), finite(0, 50)),
    jitter_kind=st.sampled_from(["uniform", "normal"]),
    order=st.sampled_from(["fifo", "reorder"]),
    reorder=st.one_of(st.just(0.0), st.floats(0, 1)),
    gap=st.integers(1, 4),
    base=st.integers(0, 20),
    copies=st.lists(st.integers(0, 3), min_size=1, max_size=20),
)
def test_delay_place_is_propagation_reorder_jitter_and_fifo(
    seed: int,
    names: tuple[str, str],
    seq: int,
    tick: int,
    speed: float,
    distance: float | None,
    amount: float,
    jitter_kind: str,
    order: str,
    reorder: float,
    gap: int,
    base: int,
    copies: list[int],
) -> None:
    values = defaults()
    values.update(
        {
            "propagation.speed": speed,
            "jitter.amount": amount,
            "jitter.kind": jitter_kind,
            "jitter.order": order,
            "reorder.prob": reorder,
            "reorder.gap": gap,
        }
    )
    key, fused_state, plain_state = seed_key(seed), LinkState(), LinkState()
    for n, copy in enumerate(copies):
        ctx = context(seed, names, seq + n, tick + n // 3, values)
        ctx.distance, ctx.state = distance, fused_state
        placed = delay.place(ctx, copy, base)
        assert tuple(placed) == reference_place(key, ctx, copy, base, plain_state)
        assert (fused_state.last_received, fused_state.since_reorder) == (
            plain_state.last_received,
            plain_state.since_reorder,
        )
