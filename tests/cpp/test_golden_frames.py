"""protocol/golden/: the shared golden frames are what the Python codec writes, byte for
byte, and each is a frame its endpoint's decoder accepts (the C++ client's tests read
the same files: clients/cpp/tests/test_wire.cpp)."""

from __future__ import annotations

import importlib.util
import json
from pathlib import Path
from types import ModuleType
from typing import Any

import pytest

from commserver.protocol import control_frames as control
from commserver.protocol import environment, robot
from commserver.protocol.codec import StructDecoder, unpack, validate
from commserver.protocol.framing import FrameDecoder

SCRIPT = Path(__file__).resolve().parents[2] / "scripts" / "gen_golden.py"


def load_generator() -> ModuleType:
    spec = importlib.util.spec_from_file_location("gen_golden", SCRIPT)
    assert spec is not None
    assert spec.loader is not None
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


GEN = load_generator()
NAMES = sorted(GEN.FRAMES)
ENDPOINTS = {"robot": robot, "environment": environment, "control": control}


@pytest.mark.parametrize("name", NAMES)
def test_the_file_is_what_the_codec_writes(name: str) -> None:
    assert (GEN.GOLDEN_DIR / f"{name}.bin").read_bytes() == GEN.frame_bytes(name), (
        "run scripts/gen_golden.py"
    )


def test_the_manifest_is_current_and_lists_every_file() -> None:
    assert (GEN.GOLDEN_DIR / "manifest.json").read_text() == GEN.manifest()
    listed = {row["file"] for row in json.loads(GEN.manifest())}
    assert listed == {p.name for p in GEN.GOLDEN_DIR.glob("*.bin")}


@pytest.mark.parametrize("name", NAMES)
def test_each_file_decodes_back_to_its_frame_whatever_the_chunking(name: str) -> None:
    data = (GEN.GOLDEN_DIR / f"{name}.bin").read_bytes()
    frame = GEN.FRAMES[name][2]
    for chunk in (1, 3, len(data)):
        decoder = FrameDecoder()
        payloads: list[bytes] = []
        for start in range(0, len(data), chunk):
            decoder.receive_data(data[start : start + chunk])
            payloads += decoder.frames_received()
        assert [unpack(p) for p in payloads] == [frame]
        assert decoder.buffered == 0


@pytest.mark.parametrize("name", NAMES)
def test_its_endpoint_accepts_it(name: str) -> None:
    endpoint, direction, frame = GEN.FRAMES[name]
    module = ENDPOINTS[endpoint]
    adapter: Any = module.CLIENT_FRAMES if direction == "client" else module.SERVER_FRAMES
    payload = GEN.frame_bytes(name)[4:]
    decoded = adapter(payload) if isinstance(adapter, StructDecoder) else validate(adapter, frame)
    assert decoded.type == frame["type"]


def test_the_content_kinds_cover_every_msgpack_family() -> None:
    payload = GEN.frame_bytes("send_content_kinds")
    # first bytes of each family the content must carry through unchanged
    for marker in (b"\xd3", b"\xcf", b"\xcb", b"\xc0", b"\xc3", b"\xc4", b"\xd9", b"\xd0"):
        assert marker in payload
