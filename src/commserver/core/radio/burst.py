"""Burst loss: a Gilbert-Elliott chain per directed link (netem's ``loss gemodel``).

Two states, good and bad; each copy on the link first steps the chain (good -> bad with
probability p, bad -> good with r), then is lost with loss_good or loss_bad.  Long-run
loss = (p * loss_bad + r * loss_good) / (p + r); mean bad run 1/r, mean good run 1/p.
The chain of a->b is stepped only by a's copies to b, in a's order: interleaving with
other senders never changes it.
"""

from __future__ import annotations

from collections.abc import Mapping

from commserver.core.draws import Stream
from commserver.core.params import Param, Real, Value
from commserver.core.radio.context import CopyContext
from commserver.core.types import Reason

_UNIT = Real(0, 1)
PARAMS = (
    Param("burst_loss", "p", 0.0, _UNIT, doc="good -> bad per copy"),
    Param("burst_loss", "r", 1.0, _UNIT, doc="bad -> good per copy"),
    Param("burst_loss", "loss_bad", 1.0, _UNIT, doc="loss probability in the bad state"),
    Param("burst_loss", "loss_good", 0.0, _UNIT, doc="loss probability in the good state"),
)

# Members read once: an enum class attribute goes through its metaclass (~0.5 us here),
# and these run once or more per copy.
_BURST_LOSS = Reason.BURST_LOSS
_BURST = Stream.BURST


def active(values: Mapping[str, Value]) -> bool:
    """On when the chain can leave the good state or the good state loses."""
    return bool(values["burst_loss.p"] or values["burst_loss.loss_good"])


def decide(ctx: CopyContext) -> Reason | None:
    """Step the link's chain (draw 0), then lose the copy with the new state's loss
    probability (draw 1)."""
    state, nums = ctx.state, ctx.nums
    step, ctx.draw = ctx.uniform_pair(_BURST)  # both always drawn: one call for the two
    if state.bad:
        bad = state.bad = step >= nums["burst_loss.r"]
    else:
        bad = state.bad = step < nums["burst_loss.p"]
    loss = nums["burst_loss.loss_bad"] if bad else nums["burst_loss.loss_good"]
    return _BURST_LOSS if ctx.draw < loss else None
