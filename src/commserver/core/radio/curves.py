"""Expected delivered share of the channel stages at a distance: the curve a run's
delivered share estimates (for plots and the ns-3 comparison, not the hot path).

share(d) = E_g[ detected(Prx(d) g) * success(Prx(d) g) ] for the reception kinds that
draw (the standard kinds, ``logistic``, ``subt_qpsk``) and ``threshold``, with the
expectation over Nakagami-m fading (or none) taken by quadrature.  Shadowing, Rician
fading, ramps and the thesis's probability are not folded in: those raise ValueError.
"""

from __future__ import annotations

import math
from collections.abc import Mapping

from commserver.core.params import Value
from commserver.core.radio import TABLE, pathloss, reception
from commserver.core.radio.context import numbers_of

_POINTS = 6000  # quadrature points over ln g in [-40, 4]: the Gamma pdf is below 1e-15 past


def resolved(params: Mapping[str, Mapping[str, Value]]) -> dict[str, Value]:
    """Every parameter's value: the table's defaults, then ``{model: {name: value}}``
    (checked as the ops check them)."""
    values = {key: p.default for key, p in TABLE.items()}
    for model, names in params.items():
        for name, value in names.items():
            param = TABLE[f"{model}.{name}"]
            values[param.key] = param.check(value, f"{model}.{name}")
    return values


def _success(values: Mapping[str, Value], nums: Mapping[str, float], rx: float, size: int) -> float:
    kind = str(values["reception.kind"])
    if kind == "threshold":
        return 1.0 if rx >= nums["reception.sensitivity_dbm"] else 0.0
    if kind == "logistic":
        return reception.logistic(rx, nums["reception.midpoint_dbm"], nums["reception.width_db"])
    if kind in reception.SUBT:
        snr_db = rx - nums["reception.noise_floor_dbm"]
        return math.pow(1.0 - reception.ber_qpsk(snr_db), size)
    snr_db = rx - reception.noise_dbm(nums)
    if kind in ("wifi_ofdm", "wifi_dsss") and not reception.detected(values, nums, rx, snr_db):
        return 0.0
    return reception.standard_success(kind, nums, snr_db, size)


def share(values: Mapping[str, Value], distance: float, size: int) -> float:
    """The expected delivered share of ``size``-byte contents at ``distance``."""
    if values["path_loss.kind"] == "off":
        raise ValueError("the curve needs a path loss")
    if values["path_loss.shadowing_sigma_db"] or values["path_loss.fading"] == "rician":
        raise ValueError("shadowing and Rician fading are not folded into the curve")
    nums = numbers_of(values)
    rx = nums["path_loss.tx_power_dbm"] - pathloss.loss_db(values, distance)
    if values["path_loss.fading"] == "none":
        return _success(values, nums, rx, size)
    m = nums["path_loss.nakagami_m"]
    step = 44.0 / _POINTS
    total = 0.0
    for i in range(_POINTS):
        t = -40.0 + (i + 0.5) * step  # midpoint rule in t = ln g
        g = math.exp(t)
        # Gamma(m, 1/m) density of g, times dg = g dt
        log_pdf = m * math.log(m) + (m - 1.0) * t - m * g - math.lgamma(m)
        weight = math.exp(log_pdf + t) * step
        total += weight * _success(values, nums, rx + 10.0 * t / math.log(10.0), size)
    return total
