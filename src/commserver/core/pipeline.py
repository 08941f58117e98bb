"""The radio pipeline: which stages run on a directed link, and running them on a copy.

Parameters resolve once per directed link into a ``Link`` (cached until any parameter
changes).  ``active`` is False when no radio model is on, no obstruction is held, and
nothing (link statistics, an outcome sink, delivery metadata) asks for the per-copy
path: then ``CommSystem`` takes the thesis's fast path, untouched since v1.
"""

from __future__ import annotations

import math

from commserver.core.draws import Keyed, Stream
from commserver.core.params import ParamStore, Value
from commserver.core.radio import RULES, TABLE, burst, delay, duplicate, pathloss, ramp, reception
from commserver.core.radio.context import CopyContext, LinkState, numbers_of
from commserver.core.radio.delay import Placement
from commserver.core.radio.obstruction import Obstructions
from commserver.core.types import Reason

MAX_CACHED_LINKS = 200_000  # resolved links kept; past this the cache starts again
# Read once: module and enum attributes are looked up per copy otherwise.
_SHADOWING = Stream.SHADOWING
_BELOW_SENSITIVITY = Reason.BELOW_SENSITIVITY
_sqrt, _log, _cos, _log10 = math.sqrt, math.log, math.cos, math.log10
_TWO_PI = 2.0 * math.pi


class Link:
    """One directed link's effective parameters and which stages are on.

    ``loss_at``/``loss_db``: the path loss at the last distance seen on the link.  It
    depends only on the distance (and the link's parameters, fixed for a Link), and a
    distance changes only when positions do, once per tick: the copies of one tick on
    a link compute it once.  Reused only for the very same distance, so the value is
    exactly what computing it again gives.
    """

    __slots__ = (
        "burst",
        "duplication",
        "log_distance",
        "loss_at",
        "loss_db",
        "needs_distance",
        "nums",
        "path_loss",
        "ramp",
        "state",
        "threshold",
        "values",
    )
    nums: dict[str, float]
    ramp: bool
    path_loss: bool
    burst: bool
    duplication: bool
    needs_distance: bool
    threshold: bool
    log_distance: bool

    def __init__(
        self, values: dict[str, Value], state: LinkState, like: Link | None = None
    ) -> None:
        """``like``: a link with the very same ``values`` (shared, never written), whose
        derived numbers and flags are taken instead of computed again."""
        self.values, self.state = values, state
        self.loss_at = -1.0  # no distance is negative: the first copy computes it
        self.loss_db = 0.0
        if like is not None:
            self.nums, self.ramp, self.path_loss = like.nums, like.ramp, like.path_loss
            self.burst, self.duplication = like.burst, like.duplication
            self.needs_distance = like.needs_distance
            self.threshold, self.log_distance = like.threshold, like.log_distance
            return
        self.nums = numbers_of(values)
        self.ramp = ramp.active(values)
        self.path_loss = pathloss.active(values)
        self.burst = burst.active(values)
        self.duplication = duplicate.active(values)
        self.needs_distance = self.ramp or self.path_loss or bool(values["propagation.speed"])
        self.threshold = threshold_channel(values)
        self.log_distance = values["path_loss.kind"] == "log_distance"


def holds_state(values: dict[str, Value]) -> bool:
    """True when a link with these values needs state of its own: a stateful stage is on
    (burst's chain, jitter's FIFO tick, reorder's count)."""
    return bool(burst.active(values) or values["jitter.amount"] or values["reorder.prob"])


def threshold_channel(values: dict[str, Value]) -> bool:
    """True when the link's channel is the common one ``Pipeline.channel`` computes in
    one body: shadowing drawn per copy (or off), no fading, ``threshold`` reception."""
    return (
        values["path_loss.fading"] == "none"
        and values["reception.kind"] == "threshold"
        and not (values["path_loss.shadowing_sigma_db"] and values["path_loss.coherence_ticks"])
    )


class Pipeline:
    """Radio parameters, obstructions and per-link state, and the stages in order."""

    def __init__(self, key: bytes) -> None:
        self.key = key
        self.hasher = Keyed(key)
        self.params = ParamStore(TABLE, RULES)
        self.obstructions = Obstructions()
        self.states: dict[tuple[str, str], LinkState] = {}
        self._stateless = LinkState()  # never written: see _state
        self._links: dict[tuple[str, str], Link] = {}
        self._template: Link | None = None  # system scope only: every link's values
        self._version = -1
        self.forced = False  # something wants the per-copy path even with no model on
        self.active = False

    def refresh(self) -> None:
        """Recompute ``active`` and forget resolved links (after any change)."""
        self._links.clear()
        self.active = self.forced or self.params.any_set() or bool(self.obstructions.links)

    def link(self, sender: str, receiver: str) -> Link:
        """The resolved directed link (cached per parameter version)."""
        if self._version != self.params.version:
            self._links.clear()
            self._template = None
            self._version = self.params.version
        key = (sender, receiver)
        found = self._links.get(key)
        if found is None:
            if len(self._links) >= MAX_CACHED_LINKS:
                self._links.clear()
            found = self._links[key] = self._resolve(key)
        return found

    def _resolve(self, key: tuple[str, str]) -> Link:
        """A new Link; with only system-wide values set every link has the same values,
        so they (and what derives from them) are resolved once per parameter version."""
        params = self.params
        if params.link or params.pair or params.robot:
            values = params.effective(*key)
            return Link(values, self._state(key, values))
        template = self._template
        if template is None:
            values = params.effective(*key)
            template = self._template = Link(values, self._stateless)
        return Link(template.values, self._state(key, template.values), template)

    def _state(self, key: tuple[str, str], values: dict[str, Value]) -> LinkState:
        """The link's own state if a stateful stage is on (burst, FIFO jitter, reorder);
        else a shared one that no stage touches, so a big world holds no state per link."""
        if not holds_state(values):
            return self._stateless
        state = self.states.get(key)
        if state is None:
            state = self.states[key] = LinkState()
        return state

    def context(
        self, link: Link, sender: str, seq: int, receiver: str, sent_tick: int
    ) -> CopyContext:
        """A fresh context for one copy on ``link``."""
        return CopyContext(
            self.key,
            self.hasher,
            sender,
            seq,
            receiver,
            sent_tick,
            link.values,
            link.state,
            link.nums,
        )

    @staticmethod
    def channel(link: Link, ctx: CopyContext) -> Reason | None:
        """The stages between range and the thesis's probability: ramp, path loss +
        reception.  ``ctx.distance`` is known when ``link.needs_distance``.

        On a ``threshold_channel`` link, for a copy without interference,
        ``pathloss.receive_power`` and ``reception.decide`` run in this one body: the
        same arithmetic in the same order and the same draws, two calls fewer per copy
        (``tests/core/radio/test_fused.py`` checks it against them)."""
        if link.ramp:
            reason = ramp.decide(ctx)
            if reason is not None:
                return reason
        if not link.path_loss:
            return None
        distance = ctx.distance
        if distance == link.loss_at:  # once per link and tick (see Link)
            loss_db = link.loss_db
        else:
            assert distance is not None
            if link.log_distance:  # pathloss.loss_db's log_distance, from the floats
                nums = ctx.nums
                d0 = nums["path_loss.ref_distance"]
                loss_db = nums["path_loss.ref_loss_db"] + 10.0 * nums[
                    "path_loss.exponent"
                ] * _log10(max(distance, d0) / d0)
            else:
                loss_db = pathloss.loss_db(ctx.values, distance)
            link.loss_db, link.loss_at = loss_db, distance
        if not link.threshold or ctx.interference_mw:
            pathloss.receive_power(ctx, loss_db)
            return reception.decide(ctx)
        nums = ctx.nums
        ctx.path_loss_db = loss_db
        sigma = nums["path_loss.shadowing_sigma_db"]
        if sigma:  # shadowing_db: sigma * Box-Muller of draws 0 and 1
            u1, u2 = ctx.uniform_pair(_SHADOWING)
            shadowing = sigma * (_sqrt(-2.0 * _log(1.0 - u1)) * _cos(_TWO_PI * u2))
        else:
            shadowing = 0.0
        # + 0.0: fading_db's term, kept so that a -0.0 sum stays what receive_power gives.
        rx = ctx.rx_power_dbm = (
            nums["path_loss.tx_power_dbm"] - loss_db - ctx.extra_loss_db + shadowing + 0.0
        )
        ctx.snr_db = rx - nums["reception.noise_floor_dbm"]  # threshold: noise_floor's SNR
        return _BELOW_SENSITIVITY if rx < nums["reception.sensitivity_dbm"] else None

    @staticmethod
    def after_probability(link: Link, ctx: CopyContext) -> Reason | None:
        """The stages between the thesis's probability and the queue bound: burst."""
        return burst.decide(ctx) if link.burst else None

    @staticmethod
    def copies(link: Link, ctx: CopyContext) -> int:
        """How many copies leave the queue bound: 1, plus duplicates when that is on."""
        return 1 + (duplicate.extra_copies(ctx) if link.duplication else 0)

    @staticmethod
    def place(ctx: CopyContext, copy: int, base: int) -> Placement:
        """When copy ``copy`` (0 = the original) is due: base + propagation + jitter."""
        return delay.place(ctx, copy, base)

    def forget(self, name: str) -> None:
        """Drop every parameter, obstruction and link state naming a removed robot."""
        self.params.forget(name)
        self.obstructions.forget(name)
        self.states = {k: v for k, v in self.states.items() if name not in k}
        self.refresh()
