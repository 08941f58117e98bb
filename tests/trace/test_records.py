"""Trace records: every type round-trips, the spec's examples match the table, and the
reader takes a trace whole, byte by byte, cut off, and refuses what is not a trace."""

from __future__ import annotations

import io
import json
import re
from pathlib import Path
from typing import Any

import pytest
from hypothesis import given
from hypothesis import strategies as st

from commserver.core.outcomes import Delivered, Dropped, Queued, Rejected
from commserver.core.types import Reason
from commserver.exceptions import ProtocolError
from commserver.protocol import trace as fmt

SPEC = Path(__file__).resolve().parents[2] / "protocol" / "trace.md"


def examples() -> list[dict[str, Any]]:
    """Every JSON example of protocol/trace.md."""
    blocks = re.findall(r"```json\n(.*?)```", SPEC.read_text(), re.S)
    return [json.loads(block) for block in blocks]


def test_the_spec_has_an_example_of_every_record_with_only_its_fields() -> None:
    found = examples()
    assert {r["type"] for r in found} == set(fmt.RECORDS)
    for record in found:
        assert set(record) - {"type", "failed"} <= set(fmt.RECORDS[record["type"]]), record


@pytest.mark.parametrize("record", examples(), ids=lambda r: str(r["type"]))
def test_every_record_round_trips(record: dict[str, Any]) -> None:
    header = examples()[0]
    data = fmt.encode_records([header, record])
    assert fmt.decode_records(data) == [header, record]


def test_a_send_with_content_keeps_the_bytes() -> None:
    header = examples()[0]
    send = {"type": "send", "tick": 0, "sender": "a", "seq": 0, "kind": "p2p", "to": "b"}
    send |= {"size": 3, "content": b"\x93\x01\x02\x03"[:3]}
    assert fmt.decode_records(fmt.encode_records([header, send]))[1]["content"] == b"\x93\x01\x02"


names = st.text(min_size=1, max_size=8)
ticks = st.integers(0, 2**40)
floats = st.floats(allow_nan=False, allow_infinity=False)
outcomes = st.one_of(
    st.builds(Rejected, ticks, names, ticks, st.sampled_from(Reason)),
    st.builds(Queued, ticks, names, ticks, names, st.integers(0, 5), ticks),
    st.builds(
        Dropped,
        ticks,
        names,
        ticks,
        names,
        st.sampled_from(Reason),
        st.integers(0, 5),
        st.none() | floats,
        st.none() | floats,
        st.none() | floats,
    ),
    st.builds(Delivered, ticks, names, ticks, names, ticks),
)


@given(outcomes)
def test_outcome_records_round_trip_with_every_value(outcome: Any) -> None:
    record = fmt.outcome_record(outcome)
    (decoded,) = fmt.decode_records(fmt.encode_records([examples()[0], record]))[1:]
    kind = type(outcome)
    fields = {k: v for k, v in decoded.items() if k != "type"}
    for name in kind.__dataclass_fields__:  # left-out fields are the null ones
        fields.setdefault(name, None)
    assert kind(**fields) == outcome


def test_read_records_streams_whole_byte_by_byte_and_stops_at_a_cut() -> None:
    records = examples()
    data = fmt.encode_records(records)

    class Trickle(io.BytesIO):
        def read(self, size: int | None = -1) -> bytes:
            return super().read(1)

    assert list(fmt.read_records(io.BytesIO(data))) == records
    assert list(fmt.read_records(Trickle(data))) == records
    cut = data[:-3]  # a trace still being written: its last frame is not complete yet
    assert list(fmt.read_records(io.BytesIO(cut))) == records[:-1]
    with pytest.raises(ProtocolError, match="ends inside a record"):
        fmt.decode_records(cut)


@pytest.mark.parametrize(
    ("data", "words"),
    [
        (fmt.encode_records([{"type": "send"}]), "no header record first"),
        (fmt.encode_records([{**examples()[0], "version": 99}]), "this build reads version 1"),
        (fmt.encode_records([examples()[0], {"type": "nonsense"}]), "unknown trace record"),
        (fmt.encode_records([examples()[0]]) + b"\x00\x00\x00\x01\xc1", "not msgpack"),
        (fmt.encode_records([examples()[0], {"no": "type"}]), "string 'type'"),
    ],
)
def test_what_is_not_a_trace_is_refused_by_name(data: bytes, words: str) -> None:
    with pytest.raises(ProtocolError, match=words):
        fmt.decode_records(data)
