"""SINR contention (``contention.model = "sinr"``): interference instead of "two heard".

Per receiver and tick, every other transmission it hears (within interference range,
as for ``aloha``) adds its received power, summed in linear mW, to the noise of each
copy; the copy's own reception rule is then evaluated at that SINR (``reception``):
the SNR kinds take SNR -> SINR, the power kinds (``threshold``, ``logistic``) the power
that would give that SINR without interference, Prx - 10 log10(1 + I / N), with N their
noise_floor_dbm.  So a strong near sender survives a weak far one, as in ns-3, and a
copy the rule passes without interference but not with it is lost as ``collision``.
Powers are each sender's first transmission in the tick (the same keyed draws its
copies get).  Without path loss there are no powers: then it falls back to ``aloha``.
Deterministic: sums run in sorted sender order.
"""

from __future__ import annotations

import math
from collections.abc import Iterable

from commserver.core.radio.contention import Power


def to_mw(dbm: float) -> float:
    """dBm -> mW (0 for powers far below any noise, never an overflow)."""
    return math.pow(10.0, min(dbm, 1000.0) / 10.0)


def interference(heard: Iterable[str], power: Power, receiver: str) -> dict[str, float] | None:
    """sender -> the summed power (mW) of the other senders the receiver hears in the
    tick; None when a power is unknown (no path loss: SINR cannot be computed)."""
    senders = sorted(set(heard))
    if len(senders) < 2:
        return {}
    powers: list[float] = []
    for sender in senders:
        dbm = power(sender, receiver)
        if dbm is None:
            return None
        powers.append(to_mw(dbm))
    # the others' sum directly (not total - own): no cancellation when one dominates
    return {
        sender: math.fsum(p for j, p in enumerate(powers) if j != i)
        for i, sender in enumerate(senders)
    }


def effective_dbm(rx_power_dbm: float, noise_dbm: float, interference_mw: float) -> float:
    """The power that gives the same SINR with no interference:
    Prx - 10 log10(1 + I / N)."""
    if not interference_mw:
        return rx_power_dbm
    return rx_power_dbm - 10.0 * math.log10(1.0 + interference_mw / to_mw(noise_dbm))
