"""Obstruction, burst loss, duplication, propagation, jitter and reorder: each row's
statistic, with its bound derived here (4 standard errors, fixed seeds)."""

from __future__ import annotations

import math
from itertools import groupby

import pytest

from commserver.core import CommSystem, Kind
from tests.core.radio.helpers import SIGMAS, binomial_bound, drops, pair_system, send_many

N = 4000


def test_a_blocked_pair_gets_nothing_and_each_copy_says_blocked() -> None:
    system = pair_system(5.0, metadata=False)
    system.update_geometry(obstructions=[{"a": "a", "b": "b", "blocked": True}])
    assert send_many(system, 200) == []
    assert drops(system) == {"blocked": 200}


def test_a_directed_block_leaves_the_reverse_link_alone() -> None:
    system = pair_system(5.0, metadata=False)
    system.update_geometry(obstructions=[{"a": "a", "b": "b", "blocked": True, "directed": True}])
    system.send("b", Kind.P2P, "a", "back")
    assert [c.message.content for c in system.take_due("a")] == ["back"]


def test_extra_loss_lowers_every_copys_power_by_exactly_that() -> None:
    def powers(extra: float) -> list[float]:
        system = pair_system(40.0, seed=5)
        system.set_radio_params("path_loss", {"kind": "log_distance", "shadowing_sigma_db": 6})
        system.set_radio_params("reception", {"sensitivity_dbm": -1000})
        system.update_geometry(obstructions=[{"a": "a", "b": "b", "extra_loss_db": extra}])
        return [c.meta.rx_power_dbm for c in send_many(system, 500) if c.meta is not None]  # type: ignore[misc]

    clear, walled = powers(0.0), powers(12.5)
    assert len(clear) == len(walled) == 500
    assert all(a - b == pytest.approx(12.5) for a, b in zip(clear, walled, strict=True))


def burst_run(p: float, r: float, n: int) -> list[bool]:
    """Whether each of n copies on one link was delivered, in order."""
    system = pair_system(1.0, metadata=False)
    system.set_radio_params("burst_loss", {"p": p, "r": r})
    delivered = {c.message.content for c in send_many_numbered(system, n)}
    return [i in delivered for i in range(n)]


def send_many_numbered(system: CommSystem, n: int) -> list:  # type: ignore[type-arg]
    for i in range(n):
        system.send("a", Kind.P2P, "b", i)
    return system.take_due("b")


def test_gilbert_elliott_loss_rate_and_run_lengths() -> None:
    p, r, n = 0.05, 0.25, 20_000
    got = burst_run(p, r, n)
    pi_bad = p / (p + r)  # loss_bad 1, loss_good 0
    # A two-state chain's sample mean has variance pi(1 - pi)(1 + l)/(1 - l)/n, l = 1-p-r.
    lam = 1 - p - r
    rate_se = math.sqrt(pi_bad * (1 - pi_bad) * (1 + lam) / (1 - lam) / n)
    assert abs(got.count(False) / n - pi_bad) <= SIGMAS * rate_se
    runs = [(ok, len(list(g))) for ok, g in groupby(got)]
    bad = [length for ok, length in runs[1:-1] if not ok]  # whole runs only
    good = [length for ok, length in runs[1:-1] if ok]
    # run lengths are geometric: mean 1/q, standard deviation sqrt(1-q)/q
    for lengths, q in ((bad, r), (good, p)):
        mean, sd = 1 / q, math.sqrt(1 - q) / q
        assert abs(sum(lengths) / len(lengths) - mean) <= SIGMAS * sd / math.sqrt(len(lengths))


def test_burst_drops_are_counted_as_burst_loss() -> None:
    system = pair_system(1.0, metadata=False)
    system.set_radio_params("burst_loss", {"p": 0.5, "r": 0.5})
    received = len(send_many(system, 1000))
    assert drops(system) == {"burst_loss": 1000 - received}


def test_duplication_mean_extra_copies_and_the_identities() -> None:
    system = pair_system(1.0)
    system.set_radio_params("duplication", {"prob": 1.3})
    copies = send_many(system, N)
    extra = len(copies) - N
    # extra copies = 1 + Bernoulli(0.3) each: standard error sqrt(0.3 * 0.7 / N)
    assert abs(extra / N - 1.3) <= binomial_bound(0.3, N)
    assert sum(1 for c in copies if c.meta is not None and c.meta.duplicate) == extra
    stats = system.snapshot_stats()["copies"]
    assert stats == {"created": N + extra, "delivered": N + extra, "pending": 0, "dropped": {}}


def test_propagation_adds_ceil_distance_over_speed() -> None:
    def delay(distance: float) -> int:
        system = pair_system(distance)
        system.set_radio_params("propagation", {"speed": 10})
        system.set_delay(2)
        (copy,) = send_many(system, 1)
        return copy.received_tick - copy.sent_tick

    d1, d2 = 25.0, 73.0
    assert delay(d1) == 2 + 3
    assert delay(d2) - delay(d1) == math.ceil(d2 / 10) - math.ceil(d1 / 10)


def jittered(order: str, n: int) -> list[tuple[int, int]]:
    """(sent tick, received tick) of n copies sent one per tick with jitter +-3."""
    system = pair_system(1.0)
    system.set_delay(4)
    system.set_radio_params("jitter", {"amount": 3, "order": order})
    for tick in range(1, n + 1):
        system.advance(tick)
        system.send("a", Kind.P2P, "b", tick)
    system.advance(n + 100)
    return [(c.sent_tick, c.received_tick) for c in system.take_due("b")]


def test_fifo_jitter_never_reorders_a_link() -> None:
    got = sorted(jittered("fifo", 2000))
    received = [r for _, r in got]
    assert received == sorted(received)
    assert len({r - s for s, r in got}) > 1  # and the jitter did spread the delays


def rounded_uniform_pmf(amount: int) -> dict[int, float]:
    """P(max(0, round(U(-J, J))) = k): the extra delay on top of the base delay."""
    pmf: dict[int, float] = {}
    for k in range(-amount, amount + 1):
        low, high = max(k - 0.5, -amount), min(k + 0.5, amount)
        pmf[max(0, k)] = pmf.get(max(0, k), 0.0) + (high - low) / (2 * amount)
    return pmf


def test_reorder_order_inversion_share_matches_the_distribution() -> None:
    n = 6000
    got = dict(jittered("reorder", n))
    pmf = rounded_uniform_pmf(3)
    # disjoint pairs (2i+1, 2i+2), sent a tick apart: inverted when D1 > 1 + D2
    p = sum(pa * pb for a, pa in pmf.items() for b, pb in pmf.items() if a > 1 + b)
    pairs = n // 2
    inverted = sum(got[2 * i + 1] > got[2 * i + 2] for i in range(pairs))
    assert abs(inverted / pairs - p) <= binomial_bound(p, pairs)


def test_reorder_share_that_overtakes() -> None:
    prob, base, n = 0.25, 5, 8000
    system = pair_system(1.0)
    system.set_delay(base)
    system.set_radio_params("reorder", {"prob": prob})
    for tick in range(1, n + 1):
        system.advance(tick)
        system.send("a", Kind.P2P, "b", tick)
    system.advance(n + 100)
    arrival = {c.sent_tick: c.received_tick for c in system.take_due("b")}
    overtakes = sum(
        any(arrival[s] > arrival[t] for s in range(max(1, t - base), t)) for t in range(1, n + 1)
    )
    # a reordered copy (due at once) overtakes unless the base - 1 copies before it were
    # all reordered too
    p = prob * (1 - prob ** (base - 1))
    assert abs(overtakes / n - p) <= binomial_bound(p, n)


def test_reorder_gap_reorders_every_gapth_copy_when_prob_is_one() -> None:
    system = pair_system(1.0)
    system.set_delay(5)
    system.set_radio_params("reorder", {"prob": 1, "gap": 3})
    copies = send_many(system, 9)
    shortcut = [c.message.seq for c in copies if c.received_tick == c.sent_tick]
    assert shortcut == [2, 5, 8]


def test_the_queue_bound_comes_before_duplication_and_holds_duplicates_too() -> None:
    system = CommSystem(seed=2, queue_limit=5)
    system.register("a", 7)
    system.register("b", 7)
    system.set_delay(9)  # nothing is due: the queue fills
    system.set_radio_params("duplication", {"prob": 1})
    for i in range(4):
        system.send("a", Kind.P2P, "b", i)
    # 5 fit: 0, 0', 1, 1', 2; then 2' is full, and 3 is refused before it is duplicated
    assert drops(system) == {"queue_full": 2}
    assert system.snapshot_stats()["copies"] == {
        "created": 7,
        "delivered": 0,
        "pending": 5,
        "dropped": {"queue_full": 2},
    }


def test_obstruction_rows_are_bounded_and_refused_whole(monkeypatch: pytest.MonkeyPatch) -> None:
    from commserver.core.radio import obstruction
    from commserver.exceptions import InvalidArgumentError

    monkeypatch.setattr(obstruction, "MAX_LINKS", 4)
    system = pair_system(1.0, metadata=False)
    system.update_geometry(obstructions=[{"a": "a", "b": "b", "blocked": True}])  # 2 links
    rows = [{"a": "x", "b": "y", "blocked": True}, {"a": "x", "b": "z", "extra_loss_db": 1.0}]
    with pytest.raises(InvalidArgumentError, match="at most 4") as info:
        system.update_geometry(obstructions=rows)
    assert info.value.argument == "obstructions"
    assert len(system.radio.obstructions.links) == 2  # nothing of the refused rows applied
    system.update_geometry(obstructions=rows[:1])  # 4 links: still within the bound
