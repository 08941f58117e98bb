"""The fuzzer's parts, sans server: inputs, the raw msgpack writer, classification, log watch."""

from __future__ import annotations

import random
from pathlib import Path
from typing import Any

import msgpack
import pytest
from hypothesis import given
from hypothesis import strategies as st

from commserver.protocol.framing import HEADER, FrameDecoder
from commserver.tools.fuzz.generate import (
    ENDPOINT_MODULES,
    FIELDS,
    HEALTH_NAMES,
    FuzzInput,
    Generator,
    Pools,
    client_models,
    frame_fields,
    type_of,
)
from commserver.tools.fuzz.health import identities_hold
from commserver.tools.fuzz.msgpack_raw import Raw, encode, nested
from commserver.tools.fuzz.run import problems_of
from commserver.tools.fuzz.wire import Answer
from commserver.tools.process import LogWatch

VALUES = st.recursive(
    st.none() | st.booleans() | st.integers(-(2**63), 2**64 - 1) | st.text(max_size=5),
    lambda inner: st.lists(inner, max_size=20) | st.dictionaries(st.text(max_size=3), inner),
    max_leaves=40,
)


def inputs(endpoint: str, count: int, seed: int = 1) -> list[FuzzInput]:
    generator = Generator(endpoint, random.Random(seed), Pools(), 1 << 20)
    return [generator.next() for _ in range(count)]


@pytest.mark.parametrize("endpoint", sorted(ENDPOINT_MODULES))
def test_every_field_of_every_client_frame_has_a_valid_value_maker(endpoint: str) -> None:
    fields = {
        name
        for model in client_models(ENDPOINT_MODULES[endpoint])
        for name, _required in frame_fields(model)
    }
    assert fields - {"type"} - set(FIELDS) == set(), "add the new field to generate.FIELDS"


@pytest.mark.parametrize("endpoint", sorted(ENDPOINT_MODULES))
def test_inputs_cover_every_frame_type_every_kind_and_are_whole_frames(endpoint: str) -> None:
    made = inputs(endpoint, 2000)
    types = {type_of(model) for model in client_models(ENDPOINT_MODULES[endpoint])}
    labelled = {i.label.split()[0] for i in made if i.kind == "frame"}
    assert types <= labelled
    assert {i.kind for i in made} == {"frame", "first", "raw"}
    for fuzz_input in made:
        if fuzz_input.kind != "raw":  # one complete frame each
            decoder = FrameDecoder(1 << 24)
            decoder.receive_data(fuzz_input.data)
            assert (len(decoder.frames_received()), decoder.buffered) == (1, 0)


def test_the_same_seed_makes_the_same_inputs() -> None:
    assert inputs("control", 300, seed=7) == inputs("control", 300, seed=7)
    assert inputs("control", 300, seed=7) != inputs("control", 300, seed=8)


def test_no_fuzzed_frame_names_the_health_pair() -> None:
    for endpoint in ENDPOINT_MODULES:
        for fuzz_input in inputs(endpoint, 1000):
            assert not any(name.encode() in fuzz_input.data for name in HEALTH_NAMES)


def test_the_issues_mutations_are_all_made() -> None:
    labels = " | ".join(i.label for e in ENDPOINT_MODULES for i in inputs(e, 3000))
    for wanted in (
        "nested 979",
        "nested 5000",
        "int key",
        "18446744073709551615",
        "-9223372036854775808",
        "nan",
        "inf",
        "huge geometry",
        "huge range",
        "truncated",
        "oversize header",
        "random bytes",
        "args missing one",
        "content=",
    ):
        assert wanted in labels, wanted


@given(VALUES)
def test_the_raw_writer_agrees_with_msgpack_on_plain_values(value: Any) -> None:
    assert encode(value) == msgpack.packb(value, use_bin_type=True)


def test_raw_pieces_go_where_no_packer_puts_them() -> None:
    deep = encode({"content": nested(5000)})
    assert deep.count(b"\x91") == 5000
    with_int_key = encode({"type": "send", Raw(b"\x01", "int key"): "x"})
    assert msgpack.unpackb(with_int_key, strict_map_key=False) == {"type": "send", 1: "x"}
    assert len(encode(list(range(70_000)))) > 70_000  # array32 header
    assert encode({f"k{i}": 0 for i in range(20)})[:3] == b"\xde\x00\x14"


def test_header_sizes_are_what_the_framing_expects() -> None:
    oversize = [i for i in inputs("robot", 3000) if i.label == "oversize header"]
    assert HEADER.unpack_from(oversize[0].data)[0] == (1 << 20) + 1


ROBOT_FRAME = FuzzInput("robot", "frame", b"", "send content=nested 979")


@pytest.mark.parametrize(
    ("fuzz_input", "answer", "problems"),
    [
        (ROBOT_FRAME, Answer(frames=[{"type": "pong", "id": 1}]), []),
        (
            ROBOT_FRAME,
            Answer(frames=[{"type": "error", "code": "internal_error"}]),
            ["internal_error"],
        ),
        (
            ROBOT_FRAME,
            Answer(frames=[{"type": "response", "ok": False, "error": {"code": "internal_error"}}]),
            ["internal_error"],
        ),
        (ROBOT_FRAME, Answer(timed_out=True), ["no_answer"]),
        (ROBOT_FRAME, Answer(closed=True), ["silent_close"]),
        (ROBOT_FRAME, Answer(closed=True, frames=[{"type": "error", "code": "not_msgpack"}]), []),
        (FuzzInput("robot", "frame", b"", "bye"), Answer(closed=True), []),
        (FuzzInput("robot", "frame", b"", "bye type=None"), Answer(closed=True), ["silent_close"]),
        (FuzzInput("robot", "raw", b"", "random bytes"), Answer(closed=True), []),
        (ROBOT_FRAME, Answer(undecodable=1), ["undecodable_server_frame"]),
    ],
)
def test_what_counts_as_a_finding(
    fuzz_input: FuzzInput, answer: Answer, problems: list[str]
) -> None:
    assert problems_of(fuzz_input, answer) == problems


def test_the_log_watch_counts_tracebacks_once_and_waits_for_whole_lines(tmp_path: Path) -> None:
    log = tmp_path / "server.log"
    log.write_text('{"event": "connected"}\n{"exception": "Traceback (most recent call last)')
    watch = LogWatch(log)
    assert watch.scan() == 0  # the traceback line is not finished yet
    with log.open("a") as f:
        f.write('"}\nFatal error: protocol.data_received() call failed.\n')
    assert (watch.scan(), watch.scan(), watch.tracebacks) == (2, 0, 2)


def test_identities() -> None:
    good = {
        "messages": {"accepted": 3, "fanned_out": 2, "rejected": {"x": 1}},
        "copies": {"created": 5, "delivered": 2, "pending": 1, "dropped": {"y": 2}},
    }
    bad = {**good, "copies": {**good["copies"], "pending": 0}}
    assert (identities_hold(good), identities_hold(bad)) == (True, False)
