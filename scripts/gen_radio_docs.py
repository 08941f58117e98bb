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
from commserver.core.radio import MODELS, ROLE_MODELS, RULES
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
    out = [f"### `{model}`", "", *param_docs.rows(params), *param_docs.rules(model, RULES)]
    out += ["", "```json"]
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
        "(`params.exponent`) and changes nothing.",
        "",
    ]
    for model in MODELS:
        out += _model(system, model)
    out += ["### Effective parameters, link statistics", "", "```json"]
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
