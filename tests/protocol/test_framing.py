"""The frame decoder fed whole, one byte at a time, and with trailing garbage."""

from __future__ import annotations

import pytest
from hypothesis import given
from hypothesis import strategies as st

from commserver.exceptions import ProtocolError
from commserver.protocol.framing import HEADER, FrameDecoder, encode_frame

PAYLOADS = [b"\x81\xa4type\xa3bye", b"x" * 300, b"\x00"]


def feed(decoder: FrameDecoder, data: bytes, step: int) -> list[bytes]:
    out: list[bytes] = []
    for i in range(0, len(data), step):
        decoder.receive_data(data[i : i + step])
        out += decoder.frames_received()
    return out


def test_whole_stream_decodes_every_frame() -> None:
    stream = b"".join(encode_frame(p) for p in PAYLOADS)
    assert feed(FrameDecoder(), stream, len(stream)) == PAYLOADS


def test_one_byte_at_a_time_decodes_every_frame() -> None:
    stream = b"".join(encode_frame(p) for p in PAYLOADS)
    assert feed(FrameDecoder(), stream, 1) == PAYLOADS


def test_trailing_partial_frame_is_held_not_emitted() -> None:
    decoder = FrameDecoder()
    stream = encode_frame(b"abc") + HEADER.pack(10) + b"gar"
    assert (feed(decoder, stream, 4), decoder.buffered) == ([b"abc"], 4 + 3)


def test_a_header_alone_counts_as_a_frame_in_progress() -> None:
    decoder = FrameDecoder()
    decoder.receive_data(HEADER.pack(10))
    assert (decoder.frames_received(), decoder.buffered) == ([], 4)


def test_oversize_length_is_refused_at_the_header() -> None:
    decoder = FrameDecoder(max_frame_bytes=100)
    with pytest.raises(ProtocolError, match="101 bytes exceeds the limit of 100") as info:
        decoder.receive_data(HEADER.pack(101))
    assert (info.value.code, info.value.fatal, decoder.buffered) == ("frame_too_large", True, 0)


def test_huge_length_is_refused_before_any_body_arrives() -> None:
    decoder = FrameDecoder()
    with pytest.raises(ProtocolError) as info:
        decoder.receive_data(HEADER.pack(2**32 - 1)[:4])
    assert info.value.code == "frame_too_large"


def test_zero_length_is_a_bad_frame() -> None:
    with pytest.raises(ProtocolError) as info:
        FrameDecoder().receive_data(HEADER.pack(0))
    assert info.value.code == "bad_frame"


def test_decoder_refuses_data_after_a_failure() -> None:
    decoder = FrameDecoder(max_frame_bytes=4)
    with pytest.raises(ProtocolError):
        decoder.receive_data(HEADER.pack(5))
    with pytest.raises(ProtocolError):
        decoder.receive_data(encode_frame(b"ok"))


@given(st.lists(st.binary(min_size=1, max_size=200), max_size=20), st.integers(1, 50))
def test_any_split_gives_the_same_frames(payloads: list[bytes], step: int) -> None:
    stream = b"".join(encode_frame(p) for p in payloads)
    assert feed(FrameDecoder(), stream, step) == payloads


def test_an_oversize_header_split_across_reads_is_refused_at_its_last_byte() -> None:
    decoder = FrameDecoder(max_frame_bytes=100)
    header = HEADER.pack(101)
    decoder.receive_data(encode_frame(b"ok") + header[:2])
    decoder.receive_data(header[2:3])
    assert (decoder.frames_received(), decoder.buffered) == ([b"ok"], 3)
    with pytest.raises(ProtocolError) as info:
        decoder.receive_data(header[3:])
    assert (info.value.code, decoder.buffered) == ("frame_too_large", 0)


def test_frames_are_bytes_whichever_read_completes_them() -> None:
    stream = encode_frame(b"first") + encode_frame(b"second")
    frames = feed(FrameDecoder(), stream, 7)
    assert [type(f) for f in frames] == [bytes, bytes]
