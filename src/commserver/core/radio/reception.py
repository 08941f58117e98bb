"""Reception: whether a copy at its received power gets through.

``threshold``: delivered if Prx >= sensitivity_dbm (else ``below_sensitivity``);
``logistic``: p = 1 / (1 + exp(-(Prx - midpoint_dbm) / width_db)) (Cooja-like PRR);
``subt_qpsk`` (``ber_qpsk`` is its older name, an alias): SubT's per-byte rule,
p = (1 - erfc(sqrt(SNR)))^bytes, SNR linear over noise_floor_dbm and bytes the
content's msgpack size.  It is not coherent QPSK: erfc(sqrt(SNR)) is twice QPSK's bit
error rate at Eb/N0 = SNR, and the power is bytes, not bits.

The standard kinds take SNR = Prx - (kT B + noise_figure_db), kT = -173.98 dBm/Hz,
over a frame of the content's bytes plus ``overhead_bytes`` (``phy`` has the formulas):
``wifi_ofdm`` (802.11a/g, ns-3's NistErrorRateModel at ofdm_rate_mbps), ``wifi_dsss``
(802.11b, ns-3's DsssErrorRateModel at dsss_rate_mbps), ``oqpsk_802154`` (ns-3's
LrWpanErrorModel), and the uncoded textbook ``bpsk``, ``qpsk``, ``qam16``, ``qam64``
with p = (1 - p_b)^bits.  The two wifi kinds first apply ns-3's default preamble
detection gate when ``preamble_detection`` is on: a copy below preamble_min_rssi_dbm or
preamble_min_snr_db is not detected (``below_sensitivity``).  Random losses drop as
``radio_loss``.  Applies only where path loss gives a received power.
"""

from __future__ import annotations

import math
from collections.abc import Mapping

import msgpack

from commserver.core.draws import Stream
from commserver.core.params import MAX_COUNT, Choice, Flag, Integer, Param, Real, Value
from commserver.core.radio import phy, sinr
from commserver.core.radio.context import CopyContext
from commserver.core.types import Reason

KINDS = (
    "threshold",
    "logistic",
    "subt_qpsk",
    "ber_qpsk",  # the v2 name of subt_qpsk, kept as an alias
    "wifi_ofdm",
    "wifi_dsss",
    "oqpsk_802154",
    *phy.UNCODED,
)
SUBT = ("subt_qpsk", "ber_qpsk")
DERIVED_NOISE = ("wifi_ofdm", "wifi_dsss", "oqpsk_802154", *phy.UNCODED)
_POWER = Real(-1000, 1000)
# Every accepted value is safe at send time: the SNR saturates (subt_qpsk at MAX_SNR_DB,
# the standard kinds at +-SNR_LIMIT_DB, see standard_success), kT B + NF stays finite
# for any bandwidth and noise figure here, and a frame of MAX_COUNT bytes is a float.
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
        doc="subt_qpsk: N in SNR = Prx - N (threshold, logistic: the noise under sinr)",
        unit="dBm",
    ),
    Param(
        "reception",
        "noise_figure_db",
        7.0,
        Real(0, 100),
        role="receiver",
        doc="standard kinds: NF in the noise kT B + NF (ns-3 wifi's 7)",
        unit="dB",
    ),
    Param(
        "reception",
        "bandwidth_hz",
        20e6,
        Real(1, 1e15),
        doc="standard kinds: the noise bandwidth B",
        unit="Hz",
    ),
    Param(
        "reception",
        "overhead_bytes",
        0,
        Integer(0, MAX_COUNT),
        doc="standard kinds: bytes on air beyond the content (MAC, IP...)",
        unit="bytes",
    ),
    Param(
        "reception",
        "ofdm_rate_mbps",
        6.0,
        Choice(*phy.OFDM_RATES),
        doc="wifi_ofdm: the 802.11a/g rate",
        unit="Mb/s",
    ),
    Param(
        "reception",
        "dsss_rate_mbps",
        1.0,
        Choice(*phy.DSSS_RATES),
        doc="wifi_dsss: the 802.11b rate",
        unit="Mb/s",
    ),
    Param(
        "reception",
        "preamble_detection",
        True,
        Flag(),
        role="receiver",
        doc="wifi kinds: ns-3's threshold preamble-detection gate",
    ),
    Param(
        "reception",
        "preamble_min_rssi_dbm",
        -82.0,
        _POWER,
        role="receiver",
        doc="gate: detected from this power",
        unit="dBm",
    ),
    Param(
        "reception",
        "preamble_min_snr_db",
        4.0,
        _POWER,
        role="receiver",
        doc="gate: and from this SNR",
        unit="dB",
    ),
)
# Above this SNR (dB), erfc(sqrt(SNR)) is 0 in double precision: computing 10^(SNR/10)
# past it would only risk an overflow (at about 3,080 dB).
MAX_SNR_DB = 100.0

# Members read once: an enum class attribute goes through its metaclass (~0.5 us here),
# and these run once or more per copy.
_BELOW_SENSITIVITY = Reason.BELOW_SENSITIVITY
_RADIO_LOSS = Reason.RADIO_LOSS
_COLLISION = Reason.COLLISION
_RECEPTION = Stream.RECEPTION


def logistic(rx_power_dbm: float, midpoint_dbm: float, width_db: float) -> float:
    """The logistic reception probability."""
    z = (rx_power_dbm - midpoint_dbm) / width_db
    if z < -700:  # exp would overflow: the probability is 0 to double precision
        return 0.0
    return 1.0 / (1.0 + math.exp(-z))


def ber_qpsk(snr_db: float) -> float:
    """SubT's per-byte error rate erfc(sqrt(SNR)), SNR = 10^(snr_db / 10) linear.  SubT
    calls it the QPSK bit error rate; coherent QPSK's is half of it (``phy.bpsk_ber`` at
    Eb/N0 = SNR).  Any finite snr_db is safe (past MAX_SNR_DB the rate is 0)."""
    return math.erfc(math.sqrt(10.0 ** (min(snr_db, MAX_SNR_DB) / 10.0)))


def content_bytes(content: object) -> int:
    """The content's size on the wire: a bytes-like content (raw msgpack, as the robot
    endpoint may pass it through) counts as itself, anything else as its msgpack."""
    try:
        return memoryview(content).nbytes  # type: ignore[arg-type]
    except TypeError:
        return len(msgpack.packb(content, use_bin_type=True))


def decide(ctx: CopyContext) -> Reason | None:
    """Apply the link's reception rule to the copy's received power (at its SINR when
    ``sinr`` contention put interference on it: see ``sinr.py``)."""
    assert ctx.rx_power_dbm is not None
    kind = ctx.values["reception.kind"]
    nums = ctx.nums
    rx = ctx.rx_power_dbm
    noise = nums["reception.noise_floor_dbm"] if kind in _POWER_KINDS else noise_dbm(nums)
    ctx.snr_db = rx - noise  # without interference (what the copy's metadata shows)
    interference = ctx.interference_mw
    if kind == "threshold":
        if rx < nums["reception.sensitivity_dbm"]:
            return _BELOW_SENSITIVITY
        if (
            interference
            and sinr.effective_dbm(rx, noise, interference) < nums["reception.sensitivity_dbm"]
        ):
            return _COLLISION
        return None
    p = _probability(str(kind), ctx, rx, noise, 0.0)
    if p is None:
        return _BELOW_SENSITIVITY  # the preamble is not detected: nothing to decode
    clean = p
    if interference:
        p = _probability(str(kind), ctx, rx, noise, interference)
        if p is None:
            return _COLLISION  # detected alone, not under the interference
    ctx.draw = ctx.uniform(_RECEPTION)
    if ctx.draw < p:
        return None
    # lost: to interference if it would have got through without it
    return _COLLISION if ctx.draw < clean else _RADIO_LOSS


def _probability(
    kind: str, ctx: CopyContext, rx: float, noise: float, interference: float
) -> float | None:
    """The rule's success probability at the power ``rx`` with ``interference`` mW on
    top of the noise; None when the wifi preamble gate does not detect the copy."""
    nums = ctx.nums
    effective = sinr.effective_dbm(rx, noise, interference)
    if kind == "logistic":
        return logistic(effective, nums["reception.midpoint_dbm"], nums["reception.width_db"])
    snr_db = effective - noise
    if kind in SUBT:
        return math.pow(1.0 - ber_qpsk(snr_db), content_bytes(ctx.content))
    if kind in _GATED and not detected(ctx.values, nums, rx, snr_db):
        return None  # ns-3's gate: the signal's power, and the SINR
    return standard_success(kind, nums, snr_db, content_bytes(ctx.content))


_POWER_KINDS = ("threshold", "logistic", *SUBT)
_GATED = ("wifi_ofdm", "wifi_dsss")
SNR_LIMIT_DB = 300.0


def noise_dbm(nums: Mapping[str, float]) -> float:
    """The standard kinds' noise floor: kT B + NF."""
    return phy.noise_floor_dbm(nums["reception.bandwidth_hz"], nums["reception.noise_figure_db"])


def detected(
    values: Mapping[str, Value], nums: Mapping[str, float], rx_power_dbm: float, snr_db: float
) -> bool:
    """ns-3's ThresholdPreambleDetectionModel: detected when the gate is off, or when both
    the power and the SNR reach their thresholds (ns-3 3.37: -82 dBm and 4 dB)."""
    if not values["reception.preamble_detection"]:
        return True
    return (
        rx_power_dbm >= nums["reception.preamble_min_rssi_dbm"]
        and snr_db >= nums["reception.preamble_min_snr_db"]
    )


def standard_success(kind: str, nums: Mapping[str, float], snr_db: float, size: int) -> float:
    """A standard kind's frame success at ``snr_db`` for ``size`` content bytes (plus
    ``overhead_bytes``): the frame layouts and error rates of ``phy``."""
    # Saturate: past +-300 dB every kind's success is exactly 1 or its floor, and 10^(x/10)
    # must stay a float for any accepted power.
    snr = 10.0 ** (min(max(snr_db, -SNR_LIMIT_DB), SNR_LIMIT_DB) / 10.0)
    frame = size + int(nums["reception.overhead_bytes"])
    if kind == "wifi_ofdm":
        return phy.wifi_ofdm_success(nums["reception.ofdm_rate_mbps"], snr, frame)
    if kind == "wifi_dsss":
        return phy.wifi_dsss_success(nums["reception.dsss_rate_mbps"], snr, frame)
    if kind == "oqpsk_802154":
        return phy.oqpsk_802154_success(snr, frame)
    return phy.packet_success(phy.uncoded_ber(kind, snr), 8 * frame)
