"""The standard PHY error rates against closed forms, and the reception kinds that use
them end to end (each share within 4 standard errors, fixed seeds: see helpers.SIGMAS)."""

from __future__ import annotations

import itertools
import math

import pytest

from commserver.core.radio import pathloss, phy, reception
from commserver.exceptions import InvalidArgumentError
from tests.core.radio.helpers import binomial_bound, drops, pair_system, send_many

N = 4000


def test_the_noise_floor_is_kt_b_plus_the_noise_figure() -> None:
    # -174 dBm/Hz + 73.01 dB (20 MHz) + 7 dB, to ns-3's Boltzmann constant (0.03 dB)
    assert phy.noise_floor_dbm(20e6, 7.0) == pytest.approx(
        -174 + 10 * math.log10(20e6) + 7, abs=0.03
    )
    assert phy.noise_floor_dbm(2e6, 0.0) - phy.noise_floor_dbm(20e6, 0.0) == pytest.approx(-10.0)


@pytest.mark.parametrize("snr", [0.1, 1.0, 4.0, 10.0])
def test_uncoded_bit_error_rates_are_the_textbook_ones(snr: float) -> None:

    def q(x: float) -> float:  # the Gaussian tail Q(x)
        return 0.5 * math.erfc(x / math.sqrt(2))

    assert phy.uncoded_ber("bpsk", snr) == pytest.approx(q(math.sqrt(2 * snr)), rel=1e-12)
    # QPSK at symbol SNR 2 gamma is BPSK at gamma (each of I and Q is a BPSK)
    assert phy.uncoded_ber("qpsk", 2 * snr) == pytest.approx(
        phy.uncoded_ber("bpsk", snr), rel=1e-12
    )
    for kind, m in (("qam16", 16), ("qam64", 64)):
        k = math.log2(m)
        textbook = 4 / k * (1 - 1 / math.sqrt(m)) * q(math.sqrt(3 * snr / (m - 1)))
        assert phy.uncoded_ber(kind, snr) == pytest.approx(textbook, rel=1e-12)


def test_the_convolutional_bound_is_its_distance_spectrum() -> None:
    p = 1e-3
    d = math.sqrt(4 * p * (1 - p))
    assert phy.calculate_pe(p, 1) == pytest.approx(
        0.5
        * sum(
            w * d**dist
            for w, dist in zip(
                (36, 211, 1404, 11633, 77433, 502690, 3322763, 21292910, 134365911),
                range(10, 27, 2),
                strict=True,
            )
        ),
        rel=1e-12,
    )
    # rate 3/4 at a tiny p: the free-distance term (d = 5, weight 42) dominates
    tiny = math.sqrt(4 * 1e-8 * (1 - 1e-8))
    assert phy.calculate_pe(1e-8, 3) == pytest.approx(42 * tiny**5 / 6, rel=0.01)


def test_frame_bit_counts_follow_the_phys() -> None:
    # 802.11a 6 Mb/s: SERVICE 16 + PSDU + tail 6 padded to 24-bit symbols
    assert phy.ofdm_payload_bits(6.0, 1088) == math.ceil((16 + 8 * 1088 + 6) / 24) * 24 == 8736
    assert phy.ofdm_payload_bits(54.0, 100) == math.ceil(822 / 216) * 216
    # 802.11b: the rate times the payload's whole microseconds
    assert phy.dsss_payload_bits(1.0, 100) == 800
    assert phy.dsss_payload_bits(11.0, 100) == int(11 * math.ceil(800 / 11))


def test_oqpsk_never_syncs_at_or_below_minus_5_db() -> None:
    assert phy.oqpsk_802154_success(10 ** (-5.0 / 10), 20) == 0.0
    assert phy.oqpsk_802154_success(10 ** (-4.9 / 10), 20) > 0.0
    assert phy.oqpsk_chunk_success(0.0, 1) == pytest.approx(0.5)  # BER 1/2 at no signal


def test_success_falls_with_size_and_rises_with_snr() -> None:
    for kind in ("wifi_ofdm", "wifi_dsss", "oqpsk_802154", *phy.UNCODED):
        nums = {
            "reception.overhead_bytes": 0.0,
            "reception.ofdm_rate_mbps": 6.0,
            "reception.dsss_rate_mbps": 11.0,
        }
        low = [reception.standard_success(kind, nums, snr, 64) for snr in range(-5, 30)]
        big = [reception.standard_success(kind, nums, snr, 1024) for snr in range(-5, 30)]
        # non-decreasing up to the CCK integral's quadrature error (GSL's own: 1e-7 rel.)
        assert all(b >= a - 1e-9 for a, b in itertools.pairwise(low)), kind
        assert all(b <= s for b, s in zip(big, low, strict=True)), kind
        assert low[-1] == pytest.approx(1.0), kind
        assert low[0] < 0.5, kind


def rx_dbm(distance: float) -> float:
    return 20.0 - (40.0 + 25 * math.log10(distance))  # path_loss defaults


@pytest.mark.parametrize("kind", ["wifi_ofdm", "wifi_dsss", "oqpsk_802154", "qpsk", "qam16"])
def test_a_standard_kind_delivers_its_formula_end_to_end(kind: str) -> None:
    distance, content = 30.0, b"x" * 40
    nums = {
        "reception.overhead_bytes": 24.0,
        "reception.ofdm_rate_mbps": 6.0,
        "reception.dsss_rate_mbps": 2.0,
    }
    # pick the noise figure that puts p in the middle, where the test is informative
    target = next(
        snr / 4
        for snr in range(-40, 160)
        if reception.standard_success(kind, nums, snr / 4, 40) >= 0.5
    )
    bandwidth = 20e6
    nf = rx_dbm(distance) - target - phy.noise_floor_dbm(bandwidth, 0.0)
    system = pair_system(distance, metadata=False)
    system.set_radio_params("path_loss", {"kind": "log_distance"})
    system.set_radio_params(
        "reception",
        {
            "kind": kind,
            "noise_figure_db": nf,
            "bandwidth_hz": bandwidth,
            "overhead_bytes": 24,
            "dsss_rate_mbps": 2.0,
            "preamble_detection": False,
        },
    )
    p = reception.standard_success(kind, nums, target, 40)
    assert 0.2 < p < 0.8
    share = len(send_many(system, N, content)) / N
    assert abs(share - p) <= binomial_bound(p, N)
    assert set(drops(system)) == {"radio_loss"}


def test_the_preamble_gate_drops_below_its_power_as_below_sensitivity() -> None:
    system = pair_system(30.0, metadata=False)
    system.set_radio_params("path_loss", {"kind": "log_distance"})
    system.set_radio_params(
        "reception", {"kind": "wifi_ofdm", "preamble_min_rssi_dbm": rx_dbm(30.0) + 0.1}
    )
    assert send_many(system, 50) == []
    assert drops(system) == {"below_sensitivity": 50}
    system.set_radio_params("reception", {"preamble_min_rssi_dbm": rx_dbm(30.0) - 0.1})
    assert len(send_many(system, 50)) == 50  # SNR ~33 dB: nothing lost


def test_ber_qpsk_is_subt_qpsk() -> None:
    shares = []
    for kind in ("ber_qpsk", "subt_qpsk"):
        system = pair_system(30.0, metadata=False)
        system.set_radio_params("path_loss", {"kind": "log_distance"})
        system.set_radio_params("reception", {"kind": kind, "noise_floor_dbm": rx_dbm(30.0) - 4})
        shares.append([c.message.seq for c in send_many(system, 500, "x" * 40)])
    assert shares[0] == shares[1]
    assert 0 < len(shares[0]) < 500


@pytest.mark.parametrize(
    ("params", "word"),
    [
        ({"ofdm_rate_mbps": 7}, "must be one of 6, 9, 12, 18, 24, 36, 48, 54, not 7"),
        ({"dsss_rate_mbps": 6}, "must be one of 1, 2, 5.5, 11, not 6"),
        # a rate is a number: neither its name nor true (1) passes as one
        ({"ofdm_rate_mbps": "6"}, "must be one of 6, 9, 12, 18, 24, 36, 48, 54, not '6'"),
        ({"dsss_rate_mbps": True}, "must be one of 1, 2, 5.5, 11, not True"),
        ({"bandwidth_hz": 0}, "must be a number 1 to 1e\\+15, not 0"),
        ({"overhead_bytes": 10**12 + 1}, "must be an integer 0 to 1000000000000, not"),
        ({"noise_figure_db": -1}, "must be a number 0 to 100, not -1"),
        ({"preamble_detection": 1}, "must be true or false, not 1"),
        ({"kind": "qam256"}, "must be one of"),
    ],
)
def test_bad_values_are_named(params: dict[str, object], word: str) -> None:
    system = pair_system(1.0, metadata=False)
    with pytest.raises(InvalidArgumentError, match=word):
        system.set_radio_params("reception", params)


@pytest.mark.parametrize(
    ("params", "word"),
    [
        ({"fading": "rayleigh"}, "must be one of none, nakagami, rician"),
        ({"nakagami_m": 0.4}, "must be a number 0.5 to 1e\\+06, not 0.4"),
        ({"rician_k": -1}, "must be a number 0 to 1e\\+06, not -1"),
        ({"fading_coherence_ticks": 1.5}, "must be an integer 0 to 1000000000000, not 1.5"),
    ],
)
def test_bad_fading_values_are_named(params: dict[str, object], word: str) -> None:
    system = pair_system(1.0, metadata=False)
    with pytest.raises(InvalidArgumentError, match=word):
        system.set_radio_params("path_loss", params)


@pytest.mark.parametrize("kind", ["wifi_ofdm", "wifi_dsss", "oqpsk_802154", *phy.UNCODED])
@pytest.mark.parametrize("tx_power_dbm", [pathloss.POWER_DBM.low, pathloss.POWER_DBM.high])
def test_every_accepted_extreme_is_handled(kind: str, tx_power_dbm: float) -> None:
    """A value we accept, we handle: the SNR saturates, sizes stay floats."""
    for rate in (2.0, 11.0):
        system = pair_system(1e12, metadata=False)
        system.set_radio_params(
            "path_loss",
            {
                "kind": "log_distance",
                "tx_power_dbm": tx_power_dbm,
                "fading": "nakagami",
                "nakagami_m": 1e6,
            },
        )
        system.set_radio_params(
            "reception",
            {
                "kind": kind,
                "overhead_bytes": 10**12,
                "noise_figure_db": 100,
                "bandwidth_hz": 1e15,
                "dsss_rate_mbps": rate,
                "preamble_detection": False,
            },
        )
        # SNR saturates at +-300 dB: there even 8e12 bits all survive, or none do
        expected = 5 if tx_power_dbm > 0 else 0
        assert len(send_many(system, 5)) == expected
        system.set_radio_params("reception", {"overhead_bytes": 0, "noise_figure_db": 0})
        assert len(send_many(system, 5, b"x" * 100)) == expected  # SNR +-300 dB: 1 or 0
