"""Every accepted combination is safe (issue 23 items 1, 2, 3, 17): parameters drawn
at the ends of their bounds, in a seeded random mix, never make a send, a tick or a
trace record raise, and copies.created == delivered + pending + dropped after every
step.  The mix is fixed by its seed, so the test is the same on every run."""

from __future__ import annotations

import contextlib
import random
from typing import Any

from commserver.core import medium, radio
from commserver.core.draws import Keyed
from commserver.core.params import (
    MAX_TICK,
    NEVER_DUE,
    Choice,
    Flag,
    Integer,
    Param,
    ParamStore,
    Real,
    Reals,
)
from commserver.core.radio import delay, reception
from commserver.core.radio.context import CopyContext, LinkState
from commserver.core.types import Kind
from commserver.exceptions import InvalidArgumentError
from commserver.protocol import trace as fmt
from commserver.trace.recorder import TracedCore, header, records_of

COMBINATIONS = 150
DISTANCES = (0.0, 1e-6, 1.0, 1e12)


def extremes(param: Param) -> list[Any]:
    """The values at the ends of a parameter's bounds (and its off value, its word)."""
    bounds = param.check
    if isinstance(bounds, Real):
        out: list[Any] = [bounds.low if not bounds.above else bounds.low * 1.000001, bounds.high]
        out += [v for v in (bounds.off, bounds.word) if v is not None]
        return out
    if isinstance(bounds, Integer):
        return [bounds.low, bounds.high, *([bounds.word] if bounds.word else [])]
    if isinstance(bounds, Choice):
        return list(bounds.options)
    if isinstance(bounds, Flag):
        return [False, True]
    assert isinstance(bounds, Reals)
    low, high = bounds.each.low or 1e-6, bounds.each.high
    return [[low] * bounds.length, [high] * bounds.length, [low, high / 2, high][: bounds.length]]


def _identity(core: TracedCore) -> None:
    copies = core.snapshot_stats()["copies"]
    assert isinstance(copies, dict)
    dropped = sum(copies["dropped"].values())
    assert copies["created"] == copies["delivered"] + copies["pending"] + dropped, copies


def _configure(core: TracedCore, rng: random.Random) -> None:
    for table, setter in (
        (radio.MODELS, core.set_radio_params),
        (medium.MODELS, core.set_medium_params),
    ):
        for model, params in table.items():
            for param in params:
                # One at a time: a value a rule refuses is skipped, the rest stay.
                with contextlib.suppress(InvalidArgumentError):
                    setter(model, {param.name: rng.choice(extremes(param))})
    core.set_delay(rng.choice([0, 10**12]))
    core.set_robot_delay("a", "b", rng.choice([0, 10**12]))


def test_parameters_at_their_bounds_never_break_a_send_a_tick_or_the_trace() -> None:
    rng = random.Random(23)
    for _ in range(COMBINATIONS):
        core = TracedCore(seed=rng.randrange(2**32))
        first = header(core, {}, content=False, limits={})
        for name in ("a", "b", "c"):
            core.register(name, 7)
        _configure(core, rng)
        distance = rng.choice(DISTANCES)
        core.update_geometry([["a", "b", distance], ["a", "c", rng.choice(DISTANCES)]])
        tick = rng.choice([1, MAX_TICK - 3])
        for step in range(3):
            core.send("a", Kind.BROADCAST, "broadcast", "x" * rng.choice([1, 500]))
            core.send("b", Kind.P2P, "a", "y")
            _identity(core)
            core.advance(tick + step)
            for name in ("a", "b", "c"):
                for copy in core.take_due(name):
                    assert copy.received_tick <= NEVER_DUE
            _identity(core)
        records = records_of(core, first)  # every record encodes (ints within 64 bits)
        assert records[-1]["type"] == "end"
        assert fmt.decode_records(fmt.encode_records(records)) == records


def test_ber_qpsk_takes_any_finite_snr() -> None:
    """Past MAX_SNR_DB the rate is 0 (10^(SNR/10) itself would overflow at ~3,080 dB)."""
    assert reception.ber_qpsk(1e6) == 0.0
    assert reception.ber_qpsk(reception.MAX_SNR_DB) == 0.0
    assert reception.ber_qpsk(-1e6) == 1.0


def test_a_due_tick_saturates_at_the_never_due_horizon() -> None:
    store = ParamStore(radio.TABLE, radio.RULES)
    values = store.effective("a", "b")
    ctx = CopyContext(b"k" * 16, Keyed(b"k" * 16), "a", 0, "b", NEVER_DUE - 1, values, LinkState())
    assert delay.place(ctx, 0, 10**12).received_tick == NEVER_DUE
