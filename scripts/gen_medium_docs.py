#!/usr/bin/env python3
"""Write the "Medium ops" section of protocol/control.md from the medium's tables.

Every example is run on a real CommSystem (robots a, b and c) and its answer is the one
shown.  Run after changing core/medium.py, core/radio/{bandwidth,rxcap,contention,
expiry}.py or the medium rows of protocol/ops.py; tests/protocol/test_medium_docs.py
fails while the section is stale.  ``--check`` only compares.
"""

from __future__ import annotations

import json
import sys
from pathlib import Path
from typing import Any

import doc_section
import param_docs

from commserver.core import CommSystem, Kind
from commserver.core.medium import MODELS, ROBOT_MODELS
from commserver.protocol.ops import run_op

DOC = Path(__file__).resolve().parent.parent / "protocol" / "control.md"
START, END = "<!-- medium-ops:start -->", "<!-- medium-ops:end -->"
EXAMPLES: dict[str, dict[str, Any]] = {
    "bandwidth": {"tx_bits_per_tick": 8000, "overhead_bytes": 28, "queue_messages": 64},
    "rx_capacity": {"rx_bits_per_tick": 16000},
    "contention": {"model": "collision", "capture_margin_db": 6.0},
    "expiry": {"ttl_ticks": 20},
}
ROBOT_EXAMPLES: dict[str, dict[str, Any]] = {
    "bandwidth": {"tx_bits_per_tick": 800, "overflow": "drop_oldest"},
    "rx_capacity": {"rx_bits_per_tick": 4000},
    "contention": {"half_duplex": True},
    "expiry": {"ttl_ticks": 5},
}
# What a client cannot guess from the tables (checked against core/radio/ and
# core/medium_path.py).
NOTES = {
    "rx_capacity": (
        "Per receiver and tick, copies on the air are admitted in the canonical order: "
        "sender name, then the sender's seq, then the copy index (duplicates included). "
        "Each costs 8 (L + O) bits, L the content's msgpack size and O its sender's "
        "`bandwidth.overhead_bytes` (the overhead counts here too); a copy that does not "
        "fit what is left is dropped as `rx_overload`, and a later, smaller one may still "
        "fit."
    ),
    "contention": (
        "`half_duplex` acts on its own, with `model` `none` too: a receiver with it set "
        "hears nothing in a tick in which it transmits (`half_duplex`). `aloha` "
        "(`collision` is its older name, still accepted): a receiver that hears two or "
        "more senders in one tick loses every copy of that tick as `collision`, unless "
        "capture lets the strongest through. `sinr` hears the same senders but adds "
        "the others' received power, summed in mW, to each copy's noise, and the copy's "
        "own reception rule decides at that SINR (`threshold` and `logistic` at the "
        "power that gives that SINR over `noise_floor_dbm`), so a strong near sender "
        "survives a weak far one; a copy lost only to the interference counts as "
        "`collision`. Without path loss there are no powers and `sinr` acts as `aloha`. "
        "Either model's drop reason is `collision`."
    ),
}
INTRO = (
    "The medium's four models are off by default; with none on, the thesis model and "
    "radio part 1 behave exactly as before. They are set system-wide or per robot (a "
    "pair or a directed link has none). With bandwidth, receive capacity or contention "
    "on, each accepted message waits in its sender's transmit queue and a tick's "
    "transmissions are resolved together when the environment moves the clock, in the "
    "order (tick, sender, sender seq, receiver): see protocol/robot.md for what that "
    "means for delay-0 delivery. New drop reasons: `tx_queue_full` and `expired` (a "
    "message that never left its sender's queue: under `messages.rejected`), "
    "`half_duplex`, `collision`, `rx_overload` and `expired` (a copy: under "
    "`copies.dropped` and in `link_stats`). `stats` then also shows "
    "`messages.transmitting`, the messages in transmit queues: accepted = fanned_out + "
    "rejected + transmitting. `get_robot` shows each robot's `medium` part."
)


def _line(system: CommSystem, op: str, args: dict[str, Any]) -> str:
    result = run_op(system, op, args)
    return f"→ {json.dumps({'op': op, 'args': args})}\n← {json.dumps(result, default=list)}"


def _model(system: CommSystem, model: str) -> list[str]:
    out = [f"### `{model}`", "", *([NOTES[model], ""] if model in NOTES else [])]
    out += [*param_docs.rows(MODELS[model]), "", "```json"]
    out.append(_line(system, f"set_{model}", {"params": EXAMPLES[model]}))
    out.append(_line(system, f"get_{model}", {}))
    if model in ROBOT_MODELS:
        args = {"name": "a", "params": ROBOT_EXAMPLES[model]}
        out.append(_line(system, f"set_robot_{model}", args))
        out.append(_line(system, f"get_robot_{model}", {"name": "a"}))
    return [*out, "```", ""]


def section() -> str:
    """The generated section, markers included."""
    system = CommSystem()
    for name in ("a", "b", "c"):
        system.register(name, 7)
    out = [START, "", "## Medium ops (radio v2, part 2)", "", INTRO, ""]
    for model in MODELS:
        out += _model(system, model)
    for content in ("hello", "world", "again"):
        system.send("a", Kind.BROADCAST, "broadcast", content)
    out += ["### A robot's transmit queue", "", "```json"]
    out.append(_line(system, "get_tx_queue", {"name": "a"}))
    system.advance(1)
    robot = run_op(system, "get_robot", {"name": "a"})
    assert isinstance(robot, dict)
    out.append('→ {"op": "get_robot", "args": {"name": "a"}}')
    out.append(f"← {json.dumps({'medium': robot['medium']})}  (the medium part only)")
    out += ["```", "", END]
    return "\n".join(out) + "\n"


if __name__ == "__main__":
    sys.exit(doc_section.main(DOC, START, END, section, __doc__))
