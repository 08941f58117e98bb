"""Reception: whether a copy at its received power gets through.

``threshold``: delivered if Prx >= sensitivity_dbm (else ``below_sensitivity``);
``logistic``: p = 1 / (1 + exp(-(Prx - midpoint_dbm) / width_db)) (Cooja-like PRR);
``ber_qpsk``: p = (1 - BER)^bytes with BER = erfc(sqrt(SNR)), SNR linear over
noise_floor_dbm, bytes the content's msgpack size: SubT's per-byte rule.  The last two
drop as ``radio_loss``.  Applies only where path loss gives a received power.
"""

from __future__ import annotations

import math

import msgpack

from commserver.core.draws import Stream
from commserver.core.params import Choice, Param, Real
from commserver.core.radio.context import CopyContext
from commserver.core.types import Reason

KINDS = ("threshold", "logistic", "ber_qpsk")
_POWER = Real(-1000, 1000)
PARAMS = (
    Param("reception", "kind", "threshold", Choice(*KINDS), doc="the reception rule"),
    Param(
        "reception",
        "sensitivity_dbm",
        -90.0,
        _POWER,
        role="receiver",
        doc="threshold: delivered if Prx >= this",
        unit="dBm",
    ),
    Param("reception", "midpoint_dbm", -92.0, _POWER, doc="logistic: p = 1/2 here", unit="dBm"),
    Param("reception", "width_db", 1.0, Real(1e-3, 1000), doc="logistic width w", unit="dB"),
    Param(
        "reception",
        "noise_floor_dbm",
        -90.0,
        _POWER,
        role="receiver",
        doc="ber_qpsk: N in SNR = Prx - N",
        unit="dBm",
    ),
)
# Above this SNR (dB), erfc(sqrt(SNR)) is 0 in double precision: computing 10^(SNR/10)
# past it would only risk an overflow (at about 3,080 dB).
MAX_SNR_DB = 100.0

# Members read once: an enum class attribute goes through its metaclass (~0.5 us here),
# and these run once or more per copy.
_BELOW_SENSITIVITY = Reason.BELOW_SENSITIVITY
_RADIO_LOSS = Reason.RADIO_LOSS
_RECEPTION = Stream.RECEPTION


def logistic(rx_power_dbm: float, midpoint_dbm: float, width_db: float) -> float:
    """The logistic reception probability."""
    z = (rx_power_dbm - midpoint_dbm) / width_db
    if z < -700:  # exp would overflow: the probability is 0 to double precision
        return 0.0
    return 1.0 / (1.0 + math.exp(-z))


def ber_qpsk(snr_db: float) -> float:
    """QPSK bit error rate erfc(sqrt(SNR)), SNR = 10^(snr_db / 10) linear (as SubT
    computes it); any finite snr_db is safe (past MAX_SNR_DB the rate is 0)."""
    return math.erfc(math.sqrt(10.0 ** (min(snr_db, MAX_SNR_DB) / 10.0)))


def content_bytes(content: object) -> int:
    """The content's size on the wire: a bytes-like content (raw msgpack, as the robot
    endpoint may pass it through) counts as itself, anything else as its msgpack."""
    try:
        return memoryview(content).nbytes  # type: ignore[arg-type]
    except TypeError:
        return len(msgpack.packb(content, use_bin_type=True))


def decide(ctx: CopyContext) -> Reason | None:
    """Apply the link's reception rule to the copy's received power."""
    assert ctx.rx_power_dbm is not None
    kind = ctx.values["reception.kind"]
    ctx.snr_db = ctx.rx_power_dbm - ctx.nums["reception.noise_floor_dbm"]
    if kind == "threshold":
        if ctx.rx_power_dbm < ctx.nums["reception.sensitivity_dbm"]:
            return _BELOW_SENSITIVITY
        return None
    if kind == "logistic":
        p = logistic(
            ctx.rx_power_dbm,
            ctx.nums["reception.midpoint_dbm"],
            ctx.nums["reception.width_db"],
        )
    else:
        p = (1.0 - ber_qpsk(ctx.snr_db)) ** content_bytes(ctx.content)
    ctx.draw = ctx.uniform(_RECEPTION)
    return _RADIO_LOSS if ctx.draw >= p else None
