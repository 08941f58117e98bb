"""Standard PHY error rates: packet success against SNR, as ns-3 3.37 computes them.

Pure functions of a linear SNR (signal over noise in the channel bandwidth) and a size.
Each is a port of one ns-3 source, formula for formula, and tests/core/data/
ns3_error_rates.csv (ns-3's own values, printed by scripts/ns3/error-rates.cc) checks it:

- ``nist_chunk_success``: src/wifi/model/nist-error-rate-model.cc (802.11a/g OFDM: the
  uncoded BPSK/QPSK/QAM bit error rate, then the convolutional code's union bound over
  its distance spectrum, ``CalculatePe``, then (1 - pe)^bits);
- ``dsss_chunk_success``: src/wifi/model/non-ht/dsss-error-rate-model.cc (802.11b; 5.5
  and 11 Mb/s by the CCK symbol-error integrals of its GSL build, which Debian's is);
- ``oqpsk_chunk_success``: src/lr-wpan/model/lr-wpan-error-model.cc (802.15.4 2.4 GHz);
- ``uncoded_ber``: the textbook coherent BPSK/QPSK/square-QAM bit error rates (the same
  expressions as ns-3's uncoded ``GetBpskBer``/``GetQpskBer``/``GetQamBer``).

Frame layouts (which bits are counted, at which rate) follow the ns-3 PHYs and are in
``wifi_ofdm_success``, ``wifi_dsss_success`` and ``oqpsk_802154_success``.
"""

from __future__ import annotations

import math
from functools import lru_cache

BOLTZMANN = 1.3803e-23  # J/K: ns-3's constant (interference-helper.cc), not CODATA's
NOISE_DENSITY_DBM_HZ = 10.0 * math.log10(BOLTZMANN * 290.0 * 1000.0)  # kT at 290 K, -173.98


def noise_floor_dbm(bandwidth_hz: float, noise_figure_db: float) -> float:
    """Thermal noise in the band plus the receiver's noise figure:
    kT(290 K) + 10 log10(B) + NF, in dBm (ns-3's ``CalculateSnr`` noise floor)."""
    return NOISE_DENSITY_DBM_HZ + 10.0 * math.log10(bandwidth_hz) + noise_figure_db


# --- uncoded bit error rates (ns-3's GetBpskBer / GetQpskBer / GetQamBer) --------------


def bpsk_ber(snr: float) -> float:
    """Coherent BPSK: 1/2 erfc(sqrt(SNR))."""
    return 0.5 * math.erfc(math.sqrt(snr))


def qpsk_ber(snr: float) -> float:
    """Coherent Gray QPSK, SNR per symbol: 1/2 erfc(sqrt(SNR / 2))."""
    return 0.5 * math.erfc(math.sqrt(snr / 2.0))


def qam_ber(size: int, snr: float) -> float:
    """Square Gray M-QAM, SNR per symbol:
    (sqrt(M) - 1) / (sqrt(M) log2 sqrt(M)) * erfc(sqrt(3 SNR / (2 (M - 1))))."""
    root = math.isqrt(size)
    z = math.sqrt(snr / ((2 * (size - 1)) // 3))  # ns-3's integer division; exact for 4^k
    return (root - 1) / (root * math.log2(root)) * math.erfc(z)


UNCODED = {"bpsk": 2, "qpsk": 4, "qam16": 16, "qam64": 64}  # kind -> constellation size


def uncoded_ber(kind: str, snr: float) -> float:
    """The bit error rate of one of the ``UNCODED`` kinds at a linear SNR."""
    size = UNCODED[kind]
    if size == 2:
        return bpsk_ber(snr)
    if size == 4:
        return qpsk_ber(snr)
    return qam_ber(size, snr)


def packet_success(ber: float, bits: int) -> float:
    """(1 - p_b)^bits: every bit independent (no code)."""
    return math.pow(1.0 - min(ber, 1.0), bits)


# --- 802.11a/g OFDM: ns-3's NistErrorRateModel ------------------------------------------

# rate in Mb/s -> (constellation size, ns-3's "b value" of the code rate, data bits per
# OFDM symbol at 20 MHz).  b: 1 = rate 1/2, 2 = 2/3, 3 = 3/4.
OFDM_RATES: dict[float, tuple[int, int, int]] = {
    6.0: (2, 1, 24),
    9.0: (2, 3, 36),
    12.0: (4, 1, 48),
    18.0: (4, 3, 72),
    24.0: (16, 1, 96),
    36.0: (16, 3, 144),
    48.0: (64, 2, 192),
    54.0: (64, 3, 216),
}
# The union bound's first terms: (free distance, ...) weights of each code's spectrum.
_SPECTRUM: dict[int, tuple[int, tuple[float, ...]]] = {
    # code rate 1/2, distances 10, 12, ..., 26 (table 3.1.1); scaled by 1/2
    1: (10, (36.0, 211.0, 1404.0, 11633.0, 77433.0, 502690.0, 3322763.0, 21292910.0, 134365911.0)),
    # code rate 2/3, distances 6..15 (table 3.1.2); scaled by 1/(2b)
    2: (6, (3.0, 70.0, 285.0, 1276.0, 6160.0, 27128.0, 117019.0, 498860.0, 2103891.0, 8784123.0)),
    # code rate 3/4, distances 5..14 (table 3.1.2); scaled by 1/(2b)
    3: (
        5,
        (
            42.0,
            201.0,
            1492.0,
            10469.0,
            62935.0,
            379644.0,
            2253373.0,
            13073811.0,
            75152755.0,
            428005675.0,
        ),
    ),
}


def _horner(coefficients: tuple[float, ...], x: float) -> float:
    total = 0.0
    for c in reversed(coefficients):
        total = total * x + c
    return total


def calculate_pe(p: float, b_value: int) -> float:
    """ns-3's ``CalculatePe``: the coded bit error bound from the uncoded rate ``p``,
    sum of a_d D^d with D = sqrt(4 p (1 - p)) (hard-decision Viterbi).  Evaluated by
    Horner's rule (ns-3 sums the powers one by one: the same value to a few ulps)."""
    d = math.sqrt(4.0 * p * (1.0 - p))
    start, weights = _SPECTRUM[b_value]
    if b_value == 1:  # rate 1/2's distances step by 2: a polynomial in D^2
        return 0.5 * d**start * _horner(weights, d * d)
    return d**start * _horner(weights, d) / (2.0 * b_value)


def nist_chunk_success(rate_mbps: float, snr: float, nbits: int) -> float:
    """ns-3's ``NistErrorRateModel::GetChunkSuccessRate`` for an OFDM rate: the success
    of ``nbits`` bits at a linear SNR."""
    size, b_value, _ = OFDM_RATES[rate_mbps]
    if size == 2:
        ber = bpsk_ber(snr)
    elif size == 4:
        ber = qpsk_ber(snr)
    else:
        ber = qam_ber(size, snr)
    if ber == 0.0:
        return 1.0
    pe = min(calculate_pe(ber, b_value), 1.0)
    return math.pow(1.0 - pe, nbits)


def ofdm_payload_bits(rate_mbps: float, psdu_bytes: int) -> int:
    """The DATA field's bits as ns-3 counts them: SERVICE (16) + PSDU + tail (6), padded
    to whole OFDM symbols, times the data bits per symbol."""
    ndbps = OFDM_RATES[rate_mbps][2]
    return -(-(16 + 8 * psdu_bytes + 6) // ndbps) * ndbps


def wifi_ofdm_success(rate_mbps: float, snr: float, psdu_bytes: int) -> float:
    """One 802.11a frame: the L-SIG header (24 bits, BPSK rate 1/2, ns-3's
    ``OfdmPhy::EndReceiveHeader``) and the DATA field, both at ``snr``.  The preamble
    is not decoded in ns-3 (only detected: see the gate in ``reception``)."""
    header = nist_chunk_success(6.0, snr, 24)
    return header * nist_chunk_success(rate_mbps, snr, ofdm_payload_bits(rate_mbps, psdu_bytes))


# --- 802.11b DSSS: ns-3's DsssErrorRateModel (GSL build) --------------------------------

DSSS_RATES = (1.0, 2.0, 5.5, 11.0)
_CHIP_RATIO = 22_000_000.0  # ns-3 scales SNR to Eb/N0 by 22 MHz over the symbol rate


def _dqpsk_function(x: float) -> float:
    return (
        ((math.sqrt(2.0) + 1.0) / math.sqrt(8.0 * math.pi * math.sqrt(2.0)))
        * (1.0 / math.sqrt(x))
        * math.exp(-(2.0 - math.sqrt(2.0)) * x)
    )


def _gauss_legendre(n: int) -> tuple[tuple[float, ...], tuple[float, ...]]:
    """Nodes and weights of n-point Gauss-Legendre on [-1, 1] (Newton on P_n)."""
    nodes, weights = [], []
    for i in range(1, n + 1):
        x = math.cos(math.pi * (i - 0.25) / (n + 0.5))
        for _ in range(100):
            p0, p1 = 1.0, x
            for k in range(2, n + 1):
                p0, p1 = p1, ((2 * k - 1) * x * p1 - (k - 1) * p0) / k
            dp = n * (x * p1 - p0) / (x * x - 1.0)
            step = p1 / dp
            x -= step
            if abs(step) < 1e-16:
                break
        nodes.append(x)
        weights.append(2.0 / ((1.0 - x * x) * dp * dp))
    return tuple(nodes), tuple(weights)


_GL_NODES, _GL_WEIGHTS = _gauss_legendre(24)
_SQRT1_2 = math.sqrt(0.5)
_INV_SQRT_2PI = 1.0 / math.sqrt(2.0 * math.pi)


@lru_cache(maxsize=4096)
def symbol_error_16cck(e2: float) -> float:
    """ns-3's ``SymbolErrorProb16Cck`` (Pursley and Royster, eq. 18):
    1 - int_{-beta}^{inf} (2 Phi(x + beta) - 1)^7 phi(x) dx, beta = sqrt(2 e2).

    GSL's qagiu there; here composite 24-point Gauss-Legendre over x + beta in
    [max(0, beta - 10), beta + 10] (phi is below 1e-22 outside), 16 panels."""
    beta = math.sqrt(2.0 * e2)
    if beta > 40.0:  # SEP < 14 Q(40) ~ 1e-348: 0 in double (and t would lose its digits)
        return 0.0
    low, high = max(0.0, beta - 10.0), beta + 10.0
    panels = 16
    width = (high - low) / panels
    total = 0.0
    for panel in range(panels):
        mid = low + (panel + 0.5) * width
        for node, weight in zip(_GL_NODES, _GL_WEIGHTS, strict=True):
            t = mid + 0.5 * width * node  # t = x + beta
            x = t - beta
            total += weight * math.erf(t * _SQRT1_2) ** 7 * math.exp(-0.5 * x * x)
    integral = total * 0.5 * width * _INV_SQRT_2PI
    return min(max(1.0 - integral, 0.0), 1.0)  # quadrature rounding stays a probability


def dsss_chunk_success(rate_mbps: float, snr: float, nbits: int) -> float:
    """ns-3's DSSS chunk success rates (``DsssErrorRateModel``) at a linear SNR."""
    if rate_mbps == 1.0:
        ber = 0.5 * math.exp(-snr * _CHIP_RATIO / 1e6)  # DBPSK, 1 Msym/s
        return math.pow(1.0 - ber, nbits)
    if rate_mbps == 2.0:
        # DQPSK, 2 bits per symbol.  Ferrari and Corazza's bound passes 1 below about
        # -23 dB SNR (and is infinite at 0): capped at 1 there, where ns-3 would return
        # a success rate outside [0, 1].
        ber = _dqpsk_function(max(snr, 1e-300) * _CHIP_RATIO / 1e6 / 2.0)
        return packet_success(ber, nbits)
    if rate_mbps == 5.5:
        ebn0 = snr * _CHIP_RATIO / 1_375_000.0 / 4.0
        sep = symbol_error_16cck(4.0 * ebn0 / 2.0)
        return min(1.0, math.pow(1.0 - sep, nbits / 4.0))
    ebn0 = snr * _CHIP_RATIO / 1_375_000.0 / 8.0
    sep = 1.0 - (1.0 - symbol_error_16cck(8.0 * ebn0 / 2.0 / 2.0)) ** 2.0
    return min(1.0, math.pow(1.0 - sep, nbits / 8.0))


def dsss_payload_bits(rate_mbps: float, psdu_bytes: int) -> int:
    """ns-3's payload bits: the rate times the payload's whole microseconds."""
    micros = math.ceil(psdu_bytes * 8.0 / rate_mbps)
    return int(rate_mbps * micros)


def wifi_dsss_success(rate_mbps: float, snr: float, psdu_bytes: int) -> float:
    """One 802.11b frame with the long preamble: the PLCP header (48 bits at 1 Mb/s
    DBPSK) and the payload at its rate (the 144-bit SYNC/SFD is detected, not decoded)."""
    header = dsss_chunk_success(1.0, snr, 48)
    return header * dsss_chunk_success(rate_mbps, snr, dsss_payload_bits(rate_mbps, psdu_bytes))


# --- IEEE 802.15.4 2.4 GHz O-QPSK: ns-3's LrWpanErrorModel ------------------------------

# (-1)^k C(16, k) and 20 (1/k - 1) for k = 2..16: the terms of the BER sum below
_OQPSK_TERMS = tuple((math.comb(16, k) * (-1) ** k, 20.0 * (1.0 / k - 1.0)) for k in range(2, 17))
OQPSK_SYNC_DB = -5.0  # ns-3's LrWpanPhy::StartRx: at or below -5 dB SINR it never syncs
OQPSK_PHY_BYTES = 6  # SHR (preamble 4 + SFD 1) and PHR (1): received with the PSDU


def oqpsk_chunk_success(snr: float, nbits: int) -> float:
    """ns-3's ``LrWpanErrorModel::GetChunkSuccessRate`` (802.15.4-2006 E.4.1.8):
    BER = 8/15 * 1/16 * sum_{k=2}^{16} (-1)^k C(16, k) exp(20 SNR (1/k - 1))."""
    ber = 0.0
    for coefficient, rate in _OQPSK_TERMS:  # in ns-3's order, k = 2..16
        ber += coefficient * math.exp(rate * snr)
    ber = min(ber * 8.0 / 15.0 / 16.0, 1.0)
    # The alternating sum cancels to a few ulps below 0 at high SNR: that is BER 0.
    return math.pow(1.0 - max(ber, 0.0), nbits)


def oqpsk_802154_success(snr: float, psdu_bytes: int) -> float:
    """One 802.15.4 frame (SHR + PHR + PSDU at 250 kb/s), 0 at or below -5 dB."""
    if snr <= 10.0 ** (OQPSK_SYNC_DB / 10.0):
        return 0.0
    return oqpsk_chunk_success(snr, 8 * (OQPSK_PHY_BYTES + psdu_bytes))
