"""The radio path's common configuration, one loop per message instead of stages per copy.

Taken (``RadioPath.fan_out``) when every radio value is set at system scope, the
channel is path loss + ``threshold`` reception (no ramp, fading, coherence, duplication
or reorder), and nothing asks for copies one by one: no obstruction, link statistics,
outcome sink, delivery metadata, medium slot or pair parameter.  Everything else takes
the per-copy stages (``radio_path.py``).

It decides exactly as those stages do, in their order (links and capabilities ->
range -> path loss + shadowing + threshold -> the thesis's probability -> burst ->
queue bound -> delay), but a message's copies go through each stage together: one
``Keyed.copy_pairs`` call per stage draws every copy's draws 0 and 1 (the draws are
keyed functions, so drawing one the stages would not changes nothing), and counters
are added once per message.  What has state steps exactly as in the stages: a link's
burst chain once per copy that reaches burst, FIFO's last tick once per queued copy,
each link by one copy per message.  ``tests/core/radio/test_radio_fused.py`` runs
random scenarios through both and compares everything.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from itertools import repeat

from commserver.core.draws import (
    STREAM_BYTES,
    Keyed,
    Stream,
    copy_prefix,
    loss_draw,
    standard_normal,
)
from commserver.core.params import NEVER_DUE, ParamStore, Value
from commserver.core.pipeline import Pipeline, holds_state, threshold_channel
from commserver.core.radio import burst, duplicate, expiry, pathloss, ramp
from commserver.core.radio.context import LinkState, numbers_of
from commserver.core.records import RobotRecord
from commserver.core.state import ModelState
from commserver.core.types import CAPABILITY_BIT, Copy, Message, Reason, SendResult

FORCE_GENERAL = False  # tests: every message through the per-copy stages instead
# Below this many candidates the stages run copy by copy: the loop's setup per message
# (its lists, one call per stage) cost about as much as the stages for 2-3 copies
# (core_cost.py's p2p "rx threshold" row took 1.8x the stages' instructions fused).
MIN_COPIES = 4

# Read once: enum members go through the metaclass, module attributes through a dict.
_SHADOWING, _BURST, _JITTER = Stream.SHADOWING, Stream.BURST, Stream.JITTER
_RECEIVE_LINK_DOWN, _NO_CAPABILITY = Reason.RECEIVE_LINK_DOWN, Reason.NO_CAPABILITY
_OUT_OF_RANGE, _BELOW_SENSITIVITY = Reason.OUT_OF_RANGE, Reason.BELOW_SENSITIVITY
_LOST, _BURST_LOSS, _QUEUE_FULL = Reason.LOST, Reason.BURST_LOSS, Reason.QUEUE_FULL
_sqrt, _log, _cos, _log10, _ceil = math.sqrt, math.log, math.cos, math.log10, math.ceil
_TWO_PI = 2.0 * math.pi
_DRAW0 = b"0\x000"  # copy 0, draw 0: the end of a per-copy draw's key bytes
_new = tuple.__new__  # a named tuple without its Python-level __new__ (one per copy)

# zip(..., strict=False) throughout: each zips lists of one length by construction (the
# copies alive and their draws), and strict's check cost about 1 % of a copy's work.
Drops = list[tuple[Reason, list[int]]]  # per reason, the candidates (by index) it dropped


class Plan:
    """One parameter version's values as the fused loop reads them (floats, flags)."""

    __slots__ = (
        "amount",
        "burst",
        "d0",
        "exponent",
        "fifo",
        "log_distance",
        "loss_bad",
        "loss_good",
        "normal",
        "p",
        "r",
        "ref_loss",
        "sensitivity",
        "sigma",
        "speed",
        "stateful",
        "tx",
        "values",
    )

    def __init__(self, values: dict[str, Value]) -> None:
        nums = numbers_of(values)
        self.values = values
        self.log_distance = values["path_loss.kind"] == "log_distance"
        self.ref_loss, self.d0 = nums["path_loss.ref_loss_db"], nums["path_loss.ref_distance"]
        self.exponent, self.tx = nums["path_loss.exponent"], nums["path_loss.tx_power_dbm"]
        self.sigma = nums["path_loss.shadowing_sigma_db"]
        self.sensitivity = nums["reception.sensitivity_dbm"]
        self.burst = burst.active(values)
        self.p, self.r = nums["burst_loss.p"], nums["burst_loss.r"]
        self.loss_bad, self.loss_good = nums["burst_loss.loss_bad"], nums["burst_loss.loss_good"]
        self.speed, self.amount = nums["propagation.speed"], nums["jitter.amount"]
        self.normal = values["jitter.kind"] != "uniform"
        self.fifo = values["jitter.order"] == "fifo"
        self.stateful = holds_state(values)  # which links hold state of their own


def plan_of(params: ParamStore) -> Plan | None:
    """The plan for the store's current values, or None when the fused loop does not
    cover them (any scope but system, or a stage it does not run)."""
    if params.link or params.pair or params.robot:
        return None
    values = params.effective("", "")  # system scope only: the same for every link
    if ramp.active(values) or not pathloss.active(values) or duplicate.active(values):
        return None
    if values["reorder.prob"] or not threshold_channel(values):
        return None
    return Plan(values)


def fan_out(
    state: ModelState,
    pipeline: Pipeline,
    ttl: Value | None,
    plan: Plan,
    candidates: Sequence[str],
    near: dict[str, float] | None,
    range_limit: float | None,
    message: Message,
    result: SendResult,
) -> None:
    """Every candidate of one message through the stages together (see the module).

    ``near``: the range query's distances when the index chose the candidates (any
    other candidate's distance is computed); ``ttl``: the medium's TTL, None if off.
    Each stage takes the indices (into ``candidates``) of the copies still alive."""
    state.stats.created += len(candidates)
    drops: Drops = [(reason, []) for reason in _ORDER]
    sender, robots = message.sender, state.robots
    records = list(map(robots.__getitem__, candidates))
    # Pipeline.link makes a stateful link's state for every candidate it examines.
    links = _links(pipeline.states, sender, candidates) if plan.stateful else []
    dists = _distances(state, sender, candidates, near)
    alive = _reach(records, dists, CAPABILITY_BIT[message.kind], range_limit, drops)
    alive = _receive(state, plan, pipeline.hasher, message, candidates, dists, alive, drops)
    if plan.burst:
        alive = _burst(plan, pipeline.hasher, message, candidates, links, alive, drops)
    alive = _bound(records, state.queue_limit, alive, drops[_QUEUE_FULL_AT][1])
    expires = None if ttl is None else expiry.expires(ttl, message.sent_tick)
    base = state.system.delay  # no pair parameter: the system's delay
    placed = _ticks(plan, pipeline.hasher, message, candidates, dists, links, alive, base)
    _queue(state, message, candidates, records, alive, placed, expires, result)
    _count(state, result, drops)


# The reasons the loop drops for, each once; their counts go in first-drop order.
_ORDER = (
    _RECEIVE_LINK_DOWN,
    _NO_CAPABILITY,
    _OUT_OF_RANGE,
    _BELOW_SENSITIVITY,
    _LOST,
    _BURST_LOSS,
    _QUEUE_FULL,
)
_LINK_DOWN_AT, _CAPABILITY_AT, _RANGE_AT, _BELOW_AT, _LOST_AT, _BURST_AT, _QUEUE_FULL_AT = range(7)


def _links(
    states: dict[tuple[str, str], LinkState], sender: str, names: Sequence[str]
) -> list[LinkState]:
    """Each link's own state, made when missing (``Pipeline._state``'s rule)."""
    keys = list(zip(repeat(sender), names))
    found: list[LinkState | None] = list(map(states.get, keys))  # in C: most exist
    if None in found:  # LinkState has no __eq__: identity, so no state "equals" None
        for j, link in enumerate(found):
            if link is None:
                found[j] = states[keys[j]] = LinkState()
    return found  # type: ignore[return-value]


def _distances(
    state: ModelState, sender: str, candidates: Sequence[str], near: dict[str, float] | None
) -> list[float | None]:
    """``geometry.distance`` of each candidate: the range query's own where it has one."""
    geometry = state.geometry
    if near is None:
        return geometry.distances(sender, candidates)
    dists = list(map(near.get, candidates))
    if None in dists:  # one unable to receive (dropped before range), outside the query
        distance = geometry.distance
        dists = [
            distance(sender, n) if d is None else d for n, d in zip(candidates, dists, strict=False)
        ]
    return dists


def _reach(
    records: list[RobotRecord],
    dists: list[float | None],
    bit: int,
    range_limit: float | None,
    drops: Drops,
) -> list[int]:
    """links and capabilities -> range (a path-loss channel needs a distance)."""
    link_down, no_capability = drops[_LINK_DOWN_AT][1], drops[_CAPABILITY_AT][1]
    out_of_range, alive = drops[_RANGE_AT][1], []
    for i, receiver in enumerate(records):
        if not receiver.receive_link:
            link_down.append(i)
        elif not receiver.comm_type & bit:
            no_capability.append(i)
        elif (d := dists[i]) is None or (range_limit is not None and d > range_limit):
            out_of_range.append(i)
        else:
            alive.append(i)
    return alive


def _receive(
    state: ModelState,
    plan: Plan,
    keyed: Keyed,
    message: Message,
    candidates: Sequence[str],
    dists: list[float | None],
    alive: list[int],
    drops: Drops,
) -> list[int]:
    """path loss + shadowing + threshold reception (``Pipeline.channel``'s arithmetic,
    term by term), then the thesis's probability (``RadioPath._decide``)."""
    names = [candidates[i] for i in alive]
    sigma, tx, sensitivity = plan.sigma, plan.tx, plan.sensitivity
    draws = keyed.copy_pairs(_SHADOWING, message.sender, message.seq, names) if sigma else []
    loss_of = None if plan.log_distance else _loss_of(plan)
    ref, scale, d0 = plan.ref_loss, 10.0 * plan.exponent, plan.d0
    below, passed = drops[_BELOW_AT][1], []
    firsts, seconds = (draws[0::2], draws[1::2]) if sigma else (zeros := [0.0] * len(alive), zeros)
    for i, u1, u2 in zip(alive, firsts, seconds, strict=False):
        d: float = dists[i]  # type: ignore[assignment]
        # log-distance inline (Pipeline.channel's form; 10.0 * exponent first, as there)
        loss = ref + scale * _log10(max(d, d0) / d0) if loss_of is None else loss_of(d)
        # shadowing_db: sigma * Box-Muller of draws 0 and 1
        shadowing = sigma * (_sqrt(-2.0 * _log(1.0 - u1)) * _cos(_TWO_PI * u2)) if sigma else 0.0
        # - 0.0 (no obstruction's extra loss) and + 0.0 (no fading): the stages' terms,
        # kept so that a -0.0 sum stays what they give.
        rx = tx - loss - 0.0 + shadowing + 0.0
        if rx < sensitivity:
            below.append(i)
        else:
            passed.append(i)
    return _thesis(state, message, candidates, passed, drops[_LOST_AT][1])


def _loss_of(plan: Plan) -> Callable[[float], float]:
    """PL(d) in dB of a kind other than log-distance: ``pathloss.loss_db``."""
    values = plan.values
    return lambda distance: pathloss.loss_db(values, distance)


def _thesis(
    state: ModelState,
    message: Message,
    candidates: Sequence[str],
    alive: list[int],
    lost: list[int],
) -> list[int]:
    """The thesis's probability: no pair parameter here, so the system's (100 if unset:
    no draw)."""
    probability = state.system.delivery_prob
    if probability is None or probability >= 100:
        return alive
    key, sender, seq, passed = state.key, message.sender, message.seq, []
    for i in alive:
        if loss_draw(key, sender, seq, candidates[i]) >= probability:
            lost.append(i)
        else:
            passed.append(i)
    return passed


def _burst(
    plan: Plan,
    keyed: Keyed,
    message: Message,
    candidates: Sequence[str],
    links: list[LinkState],
    alive: list[int],
    drops: Drops,
) -> list[int]:
    """``burst.decide`` on each copy's link: step the chain (draw 0), lose the copy with
    the new state's loss probability (draw 1)."""
    names = [candidates[i] for i in alive]
    draws = keyed.copy_pairs(_BURST, message.sender, message.seq, names)
    p, r, loss_bad, loss_good = plan.p, plan.r, plan.loss_bad, plan.loss_good
    lost, passed = drops[_BURST_AT][1], []
    for i, step, draw in zip(alive, draws[0::2], draws[1::2], strict=False):
        link = links[i]
        bad = link.bad = step >= r if link.bad else step < p
        if draw < (loss_bad if bad else loss_good):
            lost.append(i)
        else:
            passed.append(i)
    return passed


def _bound(records: list[RobotRecord], limit: int, alive: list[int], full: list[int]) -> list[int]:
    """The queue bound (the stages' order: after burst, before the delay)."""
    passed = [i for i in alive if len(records[i].queue) < limit]
    if len(passed) < len(alive):  # nothing queued in between: the same lengths
        full.extend([i for i in alive if len(records[i].queue) >= limit])
    return passed


def _ticks(
    plan: Plan,
    keyed: Keyed,
    message: Message,
    candidates: Sequence[str],
    dists: list[float | None],
    links: list[LinkState],
    alive: list[int],
    base: int,
) -> list[int]:
    """``delay.place`` of each queued copy (copy 0, no reorder; ``base``: the system's
    delay): base + propagation + jitter, never before the base, FIFO per link."""
    sent, speed, amount = message.sent_tick, plan.speed, plan.amount
    if not amount:
        return [
            min(sent + max(base, base + (_ceil(dists[i] / speed) if speed else 0)), NEVER_DUE)  # type: ignore[operator]
            for i in alive
        ]
    draws = _jitter_draws(plan, keyed, message, [candidates[i] for i in alive])
    normal, fifo, ticks = plan.normal, plan.fifo, []
    for i, u1, u2 in zip(alive, draws[0::2], draws[1::2], strict=False):
        propagation = _ceil(dists[i] / speed) if speed else 0  # type: ignore[operator]
        if normal:
            jitter = round(amount * standard_normal(u1, u2))
        else:
            jitter = round(-amount + 2.0 * amount * u1)
        tick = min(sent + max(base, base + propagation + jitter), NEVER_DUE)
        if fifo:  # never before the link's last copy
            link = links[i]
            if tick < link.last_received:
                tick = link.last_received
            link.last_received = tick
        ticks.append(tick)
    return ticks


def _jitter_draws(plan: Plan, keyed: Keyed, message: Message, names: list[str]) -> list[float]:
    """Jitter's draws of each named copy: 0 and 1 (``normal``), flat as ``copy_pairs``
    gives them, or draw 0 alone (``uniform``: the stages draw no second, and one
    digest fewer per copy costs less than the call a batch saves)."""
    sender, seq = message.sender, message.seq
    if plan.normal:
        return keyed.copy_pairs(_JITTER, sender, seq, names)
    # copy_uniform's key bytes of copy 0, draw 0; a draw per copy, so [u0, u0', ...]
    # is indexed by 2 * j like the pairs: each u0 twice costs nothing but a reference.
    head, unit = STREAM_BYTES[_JITTER], keyed.unit
    return [
        u for name in names for u in (unit(head + copy_prefix(sender, seq, name) + _DRAW0),) * 2
    ]


def _queue(
    state: ModelState,
    message: Message,
    candidates: Sequence[str],
    records: list[RobotRecord],
    alive: list[int],
    ticks: list[int],
    expires: int | None,
    result: SendResult,
) -> None:
    """The copies into their queues (``RadioPath._queue`` without metadata or a sink)."""
    now, connected = state.tick, state.connected
    names = [candidates[i] for i in alive]
    for i, name, tick in zip(alive, names, ticks, strict=False):
        records[i].queue.push(_new(Copy, (message, name, tick, None, expires)))
    result.queued += names
    if ticks and min(ticks) <= now:  # else none is due now (a delay or jitter > 0)
        result.due_now += [
            n for n, t in zip(names, ticks, strict=False) if t <= now and n in connected
        ]
    state.stats.pending += len(alive)


def _count(state: ModelState, result: SendResult, drops: Drops) -> None:
    """Each reason's drops, once per message, in the order the stages would first have
    counted them copy by copy (a reason's first candidate), so the counters' key
    order is theirs too."""
    first = sorted((found[0], at) for at, (_, found) in enumerate(drops) if found)
    stats, dropped = state.stats, result.dropped
    for _, at in first:
        reason, found = drops[at]
        stats.drop(reason, len(found))
        dropped[reason] = dropped.get(reason, 0) + len(found)
