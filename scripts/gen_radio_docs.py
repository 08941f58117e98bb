#!/usr/bin/env python3
"""Write the "Radio ops" section of protocol/control.md from the model and op tables.

Every example is run on a real CommSystem (robots a and b) and its answer is the one
shown.  Run after changing core/radio/ or the radio rows of protocol/ops.py;
tests/protocol/test_radio_docs.py fails while the section is stale.  ``--check`` only
compares.
"""

from __future__ import annotations

import json
import sys
from pathlib import Path
from typing import Any

import doc_section
import param_docs

from commserver.core import CommSystem
from commserver.core.params import MAX_DELAY, MAX_MAGNITUDE, MAX_TICK, NEVER_DUE
from commserver.core.radio import MODELS, ROLE_MODELS, RULES
from commserver.core.radio.delay import MIN_SPEED
from commserver.core.radio.duplicate import MAX_PROB
from commserver.core.radio.pathloss import SPEED_OF_LIGHT
from commserver.core.radio.phy import NOISE_DENSITY_DBM_HZ, OQPSK_SYNC_DB
from commserver.core.radio.reception import MAX_SNR_DB, SNR_LIMIT_DB
from commserver.core.validate import THESIS
from commserver.protocol.ops import OPS, run_op

ROOT = Path(__file__).resolve().parent.parent
DOC = ROOT / "protocol" / "control.md"
START, END = "<!-- radio-ops:start -->", "<!-- radio-ops:end -->"
EXAMPLES: dict[str, dict[str, Any]] = {
    "ramp": {"full_range": 10, "zero_range": 30},
    "path_loss": {"kind": "log_distance", "exponent": 3.0, "shadowing_sigma_db": 4.0},
    "reception": {"kind": "logistic", "midpoint_dbm": -85.0},
    "burst_loss": {"p": 0.02, "r": 0.25},
    "duplication": {"prob": 0.05},
    "propagation": {"speed": 30.0},
    "jitter": {"amount": 2, "kind": "normal"},
    "reorder": {"prob": 0.1, "gap": 5},
}
ROBOT_EXAMPLES = {
    "path_loss": {"tx_power_dbm": 10.0},
    "reception": {"sensitivity_dbm": -85.0},
    "jitter": {"amount": 1},
}
# What each model computes, checked against core/radio/ (each stage's docstring says
# the same): the formulas, units and the corner cases a client cannot guess.
NOTES: dict[str, str] = {
    "ramp": (
        "p = clamp((zero_range - d) / (zero_range - full_range), 0, 1): 1 up to "
        "`full_range`, 0 from `zero_range` on, linear between; a copy is lost "
        "(`ramp_loss`) when its draw u >= p. Off while `zero_range` is 0. `full_range` "
        "must not pass `zero_range` (equal: a hard edge)."
    ),
    "path_loss": (
        "Prx = tx_power_dbm - PL(d) - extra_loss_db + shadowing (dBm), with "
        "d = max(distance, ref_distance) (d0) and `extra_loss_db` the environment's "
        "obstruction. `log_distance`: PL = ref_loss_db + 10 n log10(d / d0). "
        "`three_log` (ns-3's ThreeLogDistance): with edges d0 < d1 < d2 "
        "(`ref_distance`, `breakpoints`) and exponents n0, n1, n2, PL = ref_loss_db + "
        "10 n0 log10(min(d, d1) / d0) + 10 n1 log10(min(d, d2) / d1) [d > d1] + "
        "10 n2 log10(d / d2) [d > d2]: it uses `ref_loss_db` and `ref_distance` like "
        "log_distance, and ignores `exponent`. `friis` (free space): PL = "
        f"20 log10(4 pi d f / c) with f = `frequency_hz` and c = {SPEED_OF_LIGHT:,.0f} "
        "m/s, so distances are metres; it ignores `ref_loss_db` and the exponents (d0 "
        "still floors d). Shadowing: sigma N(0, 1) dB, drawn per copy when "
        "`coherence_ticks` W is 0, else once per directed link and window "
        "floor(tick / W): windows are aligned on multiples of W (ticks [kW, (k+1)W)), "
        "not on when the link first carried a copy; the tick is the one the copy was "
        "sent (with the medium on, the tick it went on the air). `fading` (`none` by "
        "default) adds a small-scale fading gain of mean 1 (in dB) to Prx: `nakagami` "
        "(power gain Gamma(m, 1/m), shape `nakagami_m`; 1 = Rayleigh, ns-3's "
        "NakagamiPropagationLossModel) or `rician` (`rician_k` K, the line-of-sight "
        "over scattered power, linear; 0 = Rayleigh), drawn from its own stream (so no "
        "other draw shifts) per copy when `fading_coherence_ticks` is 0, else once per "
        "directed link and window, aligned as for shadowing."
    ),
    "reception": (
        "Applies only where path loss gives a received power Prx. `threshold`: "
        "delivered if Prx >= `sensitivity_dbm`, else `below_sensitivity`. `logistic`: "
        "p = 1 / (1 + exp(-(Prx - midpoint_dbm) / width_db)). `subt_qpsk` (SubT's "
        "rule; `ber_qpsk` is its older name, an alias): snr_db = Prx - noise_floor_dbm, "
        "SNR = 10^(snr_db / 10) **linear** (not dB) in BER = erfc(sqrt(SNR)), and "
        "p = (1 - BER)^L with L the content's msgpack size in bytes (the medium's "
        f"overhead is not counted); past {MAX_SNR_DB:g} dB the BER is 0. It is not "
        "coherent QPSK: erfc(sqrt(SNR)) is twice QPSK's bit error rate, and the power "
        "is bytes, not bits. The standard kinds take snr_db = Prx - N with the noise "
        f"N = {NOISE_DENSITY_DBM_HZ:.2f} dBm/Hz + 10 log10(`bandwidth_hz`) + "
        "`noise_figure_db` (kT B + NF, ns-3's), over a frame of the content's msgpack "
        "bytes plus `overhead_bytes`: `wifi_ofdm` (802.11a/g at `ofdm_rate_mbps`, "
        "ns-3 3.37's NistErrorRateModel with its L-SIG + DATA layout), `wifi_dsss` "
        "(802.11b at `dsss_rate_mbps`, ns-3's DsssErrorRateModel, PLCP header + "
        "payload), `oqpsk_802154` (ns-3's LrWpanErrorModel, SHR + PHR + PSDU; at or "
        f"below {OQPSK_SYNC_DB:g} dB it never syncs), and the uncoded textbook `bpsk`, "
        "`qpsk`, `qam16`, `qam64` with p = (1 - BER)^bits; their SNR saturates at "
        f"+-{SNR_LIMIT_DB:g} dB. The two wifi kinds first apply ns-3's threshold "
        "preamble-detection gate while `preamble_detection` is true: a copy below "
        "`preamble_min_rssi_dbm` or `preamble_min_snr_db` is not detected "
        "(`below_sensitivity`). Every kind but `threshold` drops as `radio_loss` when "
        "the copy's draw u >= p. Under `sinr` contention (see the medium's "
        "`contention`) each rule is evaluated at the copy's SINR instead, and a copy "
        "lost only to the interference counts as `collision`."
    ),
    "burst_loss": (
        "A Gilbert-Elliott chain per directed link (netem's `loss gemodel`): each copy "
        "first steps the chain (good -> bad with p, bad -> good with r), then is lost "
        "(`burst_loss`) with `loss_bad` or `loss_good`. Long-run loss = (p loss_bad + "
        "r loss_good) / (p + r). Probabilities here are 0-1."
    ),
    "duplication": (
        f"`prob` P is a mean count of extra copies, 0 to {MAX_PROB:g} (not a "
        "probability once above 1): each copy gets floor(P) + [u < frac(P)] "
        "duplicates (netem's `duplicate`, widened past 1). A duplicate is never "
        "duplicated again; each copy gets its own jitter."
    ),
    "propagation": (
        "ceil(d / speed) ticks, `speed` in distance units per tick; 0 is off, otherwise "
        f"at least {MIN_SPEED:g}, so that d / speed stays finite for every distance "
        f"(at most {MAX_MAGNITUDE:g})."
    ),
    "jitter": (
        "J = `amount` ticks: `uniform` draws -J + 2J u, `normal` J N(0, 1); either is "
        "rounded to whole ticks with round-half-to-even (Python's `round`: 0.5 -> 0, "
        "1.5 -> 2). The floor is on the total: a copy is due at sent + max(base, base + "
        "propagation + jitter), never before its base delay, so the jitter part "
        "(metadata `delay.jitter`) can be negative when propagation is on (it eats into "
        "the propagation, never the base). With `order` fifo a copy never overtakes an "
        "earlier one on its directed link (it is held, and the hold counts as jitter)."
    ),
    "reorder": (
        "netem's reorder: after `gap` - 1 normal copies on a directed link, the next is "
        "sent at once (sent + propagation: it skips the base delay and the jitter) with "
        "probability `prob`, then the count starts again. `prob` is 0-1, unlike the "
        "thesis's delivery probability (`set_delivery_prob`), which is 0-100."
    ),
}
LINK_NOTES = (
    "`get_link_radio` gives every parameter of a directed link with its `source`: "
    "`link`, `pair`, `robot:sender` or `robot:receiver` (a role parameter set on that "
    "robot), `system`, or `default` (set nowhere); obstruction's two come from "
    "`environment`. `active` lists the stages that are on for that link. `link_stats` "
    "counts only while `set_link_stats` is on; while it is off a query still answers, "
    "with `enabled: false` and the rows counted while it was on (kept until `reset`). "
    "Delivery metadata (a robot's hello `radio_metadata`): `distance` is the pair's "
    "distance whenever the geometry knows one (null otherwise), even if no model uses "
    "it; `path_loss_db`, `rx_power_dbm` and `snr_db` are null unless path loss is on "
    "for the link, and `snr_db` is filled for every reception kind: Prx - "
    "`noise_floor_dbm` for `threshold`, `logistic` and `subt_qpsk`, Prx - (kT B + NF) "
    "for the standard kinds, without the interference of `sinr` contention in both."
)
SCOPE_ARGS = {
    "": {},
    "robot_": {"name": "a"},
    "pair_": {"robot1": "a", "robot2": "b"},
    "link_": {"sender": "a", "receiver": "b"},
}


def _line(system: CommSystem, op: str, args: dict[str, Any]) -> str:
    result = run_op(system, op, args)
    request = json.dumps({"op": op, "args": args})
    return f"→ {request}\n← {json.dumps(result, default=list)}"


def _model(system: CommSystem, model: str) -> list[str]:
    params = MODELS[model]
    out = [f"### `{model}`", "", NOTES[model], ""]
    out += [*param_docs.rows(params), *param_docs.rules(model, RULES), "", "```json"]
    for prefix, args in SCOPE_ARGS.items():
        if prefix == "robot_" and model not in ROLE_MODELS:
            continue
        example = ROBOT_EXAMPLES[model] if prefix == "robot_" else EXAMPLES[model]
        out.append(_line(system, f"set_{prefix}{model}", {**args, "params": example}))
        out.append(_line(system, f"get_{prefix}{model}", args))
    return [*out, "```", ""]


def section() -> str:
    """The generated section, markers included."""
    system = CommSystem()
    for name in ("a", "b"):
        system.register(name, 7)
    system.update_geometry([["a", "b", 12.0]])
    out = [
        START,
        "",
        "## Radio ops (radio v2)",
        "",
        "Every model is off by default. Each takes `params`, an object of some of its "
        "parameters (`null` unsets one at that scope); the setter answers with what is "
        "set at that scope. Scopes, most specific first: `link_` (directed: `a→b` only) > "
        "`pair_` (both ways) > `robot_` (only a sender's or receiver's own parameters) > "
        "system > the default. A bad value gets `invalid_args` naming it "
        "(`params.exponent`) and its bounds, and changes nothing; a robot, pair or link "
        "scope may name robots not registered yet (as a profile may): the values apply "
        "when they register.",
        "",
        "### Bounds, units and the never-due horizon",
        "",
        "Every parameter below has bounds chosen so that any accepted value is safe at "
        "send time (nothing can overflow or leave the float range). Distances and "
        f"ranges are at most {MAX_MAGNITUDE:g} (the environment's units). Ticks: the "
        f"environment's clock goes up to {MAX_TICK} (2^62; a later tick is refused with "
        "`invalid_args`); every delay, TTL and window is at most "
        f"{MAX_DELAY} ticks; a copy's due tick saturates at {NEVER_DUE} (2^63 - 1, the "
        "never-due horizon): a copy due there is never delivered, and every tick fits a "
        "signed 64-bit integer. The thesis's own parameters:",
        "",
        *param_docs.rows(THESIS),
        "",
    ]
    for model in MODELS:
        out += _model(system, model)
    out += ["### Effective parameters, link statistics", "", LINK_NOTES, "", "```json"]
    view = run_op(system, "get_link_radio", {"sender": "a", "receiver": "b"})
    assert isinstance(view, dict)
    short = {**view, "models": {"jitter": view["models"]["jitter"]}}
    out.append('→ {"op": "get_link_radio", "args": {"sender": "a", "receiver": "b"}}')
    out.append(f"← {json.dumps(short)}  (models abridged to jitter here)")
    out.append(_line(system, "set_link_stats", {"enabled": True}))
    system.send("a", "p2p", "b", "x")  # type: ignore[arg-type]
    for query in ({"sender": "a", "receiver": "b"}, {"robot": "a"}, {"top": 5}):
        out.append(_line(system, "link_stats", {"query": query}))
    out += ["```", "", f"Radio ops in all: {sum(1 for op in OPS if _is_radio(op))}.", "", END]
    return "\n".join(out) + "\n"


def _is_radio(op: str) -> bool:
    return op in ("get_link_radio", "set_link_stats", "link_stats") or any(
        op.endswith(model) for model in MODELS
    )


if __name__ == "__main__":
    sys.exit(doc_section.main(DOC, START, END, section, __doc__))
