"""Issue 23 items 10 and 20: an error to a peer quotes its input only as a short prefix
(protocol/README.md), whatever op or argument carried it: a 300,000-character value,
a string of NULs (4 characters each in a repr) or a huge key never comes back whole,
and the error frame stays far below the 1 MiB server-frame limit."""

from __future__ import annotations

import re
from pathlib import Path

import pytest

from commserver.exceptions import ServerReplyError
from commserver.protocol.ops import OPS
from tests.server.harness import running

LONG = 300_000
VALUES = {
    "text": "x" * LONG,
    "nuls": "\0" * LONG,
    "list": ["x" * LONG],
    "key": {"x" * LONG: 1},
}
# Values inside ``params`` reach each model's own checks (issue 23 named these).
PARAMS = [
    {"half_duplex": "\0" * LONG},
    {"ttl_ticks": "\0" * LONG},
    {"kind": "x" * LONG},
    {"capture_margin_db": "x" * LONG},
    {"x" * LONG: 1},
]
MAX_MESSAGE = 600  # a message of its own, plus a prefix of at most quoting.LIMIT per value
ROBOT_ARGS = {"name": "a", "robot1": "a", "sender": "a", "robot2": "b", "receiver": "b"}
# subscribe's options are checked by server/subscription.py (issue 23 item 10's key
# message is fixed on the branch that owns it).
SKIP = {"subscribe", "unsubscribe"}


def _cases() -> list[tuple[str, str, object]]:
    cases: list[tuple[str, str, object]] = []
    for op, spec in OPS.items():
        if op in SKIP:
            continue
        for argument, _ in spec.args:
            cases += [(op, argument, value) for value in VALUES.values()]
            if argument == "params":
                cases += [(op, argument, params) for params in PARAMS]
    return cases


async def test_no_error_echoes_a_long_value_in_full() -> None:
    too_long = []
    async with running() as sim:
        await sim.robot("a")
        await sim.robot("b")
        panel = await sim.control()
        for op, argument, value in _cases():
            spec = OPS[op]
            args: dict[str, object] = {
                a: ROBOT_ARGS.get(a, {}) for a, _ in spec.args if a not in spec.defaults
            }
            args[argument] = value
            try:
                await panel.request(op, **args)
            except ServerReplyError as refused:
                if len(refused.server_message) > MAX_MESSAGE:
                    too_long.append((op, argument, len(refused.server_message)))
        assert (await panel.request("get_system"))["tick"] == 0  # the panel is still served
    assert too_long == []


def test_every_peer_facing_message_quotes_through_quoting() -> None:
    """No ``!r`` of a value in the modules that answer peers: quoting.quote is the one
    builder (a repr is unbounded; quote stops at quoting.LIMIT)."""
    root = Path(__file__).resolve().parents[2] / "src" / "commserver"
    internal = {  # a repr of the server's own data, never of a peer's
        "protocol/ops.py",  # op_signature: the op table's defaults
        "trace/replay.py",  # a mismatch, for the user replaying their own trace file
    }
    offenders = []
    for folder in ("core", "protocol", "trace"):
        for path in (root / folder).rglob("*.py"):
            if str(path.relative_to(root)) in internal:
                continue
            for number, line in enumerate(path.read_text().splitlines(), 1):
                if re.search(r"\{[^{}]*!r\}", line):
                    offenders.append(f"{path.relative_to(root)}:{number}: {line.strip()}")
    assert offenders == []


@pytest.mark.parametrize("value", ["\0" * LONG, "x" * LONG])
async def test_a_huge_model_name_in_a_profile_is_clipped(value: str) -> None:
    async with running() as sim:
        panel = await sim.control()
        with pytest.raises(ServerReplyError) as refused:
            await panel.request("create_world", name="w", radio={value: {}})
        assert refused.value.code == "invalid_args"
        assert len(refused.value.server_message) <= MAX_MESSAGE
