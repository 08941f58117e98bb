"""Length-prefixed framing, sans I/O: a 4-byte big-endian length N, then N bytes.

``FrameDecoder.receive_data()`` takes bytes as they arrive; ``frames_received()``
returns the complete payloads.  A length outside 1..max_frame_bytes is refused as
soon as its 4-byte header is read, before any of its body is buffered.
"""

from __future__ import annotations

import struct

from commserver.exceptions import ProtocolError

HEADER = struct.Struct(">I")
DEFAULT_MAX_FRAME_BYTES = 1 << 20


def encode_frame(payload: bytes) -> bytes:
    """Prefix a payload with its length."""
    return HEADER.pack(len(payload)) + payload


class FrameDecoder:
    """Incremental decoder; after a ProtocolError it refuses all further data."""

    def __init__(self, max_frame_bytes: int = DEFAULT_MAX_FRAME_BYTES) -> None:
        self.max_frame_bytes = max_frame_bytes
        self._buffer = bytearray()  # an incomplete frame, from its header on
        self._frames: list[bytes] = []
        self._wanted = HEADER.size  # bytes the buffered frame needs before it can be parsed
        self._failed: ProtocolError | None = None

    def receive_data(self, data: bytes) -> None:
        """Feed bytes; raises ProtocolError (fatal) on a bad or oversize length."""
        if self._failed is not None:
            raise self._failed
        try:
            if self._buffer:
                self._buffer += data
                if len(self._buffer) < self._wanted:
                    return  # still inside one header or body: nothing to parse yet
                data, self._buffer = bytes(self._buffer), bytearray()
            consumed = self._parse(data)
            if consumed < len(data):
                self._buffer += memoryview(data)[consumed:]
        except ProtocolError as exc:
            self._failed = exc
            self._buffer.clear()
            raise

    def frames_received(self) -> list[bytes]:
        """The complete payloads decoded since the last call."""
        frames, self._frames = self._frames, []
        return frames

    @property
    def buffered(self) -> int:
        """Bytes of an incomplete frame held, its header included (0 between frames)."""
        return len(self._buffer)

    def _parse(self, data: bytes) -> int:
        """Emit the complete frames in ``data`` (which starts at a header); return how
        many bytes were used, and note what the incomplete rest still wants."""
        # The hot loop of every endpoint: locals only, one length check per frame, and
        # a slice of a bytes chunk is already the frame (no second copy).
        offset, size, append = 0, len(data), self._frames.append
        unpack_from, limit = HEADER.unpack_from, self.max_frame_bytes
        while size - offset >= 4:
            (length,) = unpack_from(data, offset)
            if length == 0 or length > limit:
                self._check_length(length)  # before any of the body is buffered
            end = offset + 4 + length
            if end > size:
                self._wanted = end - offset
                return offset
            append(data[offset + 4 : end])
            offset = end
        self._wanted = HEADER.size
        return offset

    def _check_length(self, length: int) -> None:
        if length == 0:
            raise ProtocolError("frame length 0: a frame holds one msgpack map", code="bad_frame")
        if length > self.max_frame_bytes:
            raise ProtocolError(
                f"frame of {length} bytes exceeds the limit of {self.max_frame_bytes} bytes",
                code="frame_too_large",
            )
