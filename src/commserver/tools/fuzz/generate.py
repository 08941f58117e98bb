"""Fuzz inputs for each endpoint, sans I/O: valid frames from the protocol models, mutated.

Frame types and their fields come from each endpoint's ``CLIENT_FRAMES`` models, so a
field added to the protocol is fuzzed as soon as ``FIELDS`` says what a valid value
of it looks like (a test fails until it does).  Every input is drawn from one seeded
``random.Random``: the same seed gives the same inputs.
"""

from __future__ import annotations

import math
import random
import typing
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any, Literal

import msgspec
from pydantic import BaseModel

from commserver.protocol import control_frames as control
from commserver.protocol import environment, robot
from commserver.protocol.framing import HEADER, encode_frame
from commserver.protocol.ops import OPS
from commserver.tools.fuzz.msgpack_raw import RAW_VALUES, Raw, encode

Kind = Literal["frame", "first", "raw"]
HEALTH_NAMES = ("health-a", "health-b")  # the health pair; never in a fuzzed frame


@dataclass(frozen=True, slots=True)
class FuzzInput:
    """Bytes for one endpoint: on the open session (frame), as a first frame, or raw."""

    endpoint: str
    kind: Kind
    data: bytes
    label: str


@dataclass
class Pools:
    """The names and ticks valid frames draw from (the health pair is never among them)."""

    names: list[str] = field(default_factory=lambda: [f"fz{i}" for i in range(80)])
    groups: list[str] = field(default_factory=lambda: [f"g{i}" for i in range(8)])
    tick: int = 0
    active: str = "fz0"  # the robot name the fuzzer's robot session uses now

    def robot_name(self, rng: random.Random) -> str:
        """A pool name, the active robot's half the time (so its geometry is fuzzed)."""
        return self.active if rng.random() < 0.5 else rng.choice(self.names)

    def next_tick(self) -> int:
        self.tick += 1
        return self.tick


Values = Callable[[random.Random, Pools], object]


def small_value(rng: random.Random, depth: int = 0) -> object:
    """A random msgpack value of a few leaves."""
    roll = rng.random()
    if depth < 3 and roll < 0.15:
        return [small_value(rng, depth + 1) for _ in range(rng.randrange(4))]
    if depth < 3 and roll < 0.3:
        return {f"k{i}": small_value(rng, depth + 1) for i in range(rng.randrange(4))}
    return rng.choice(SCALARS)


SCALARS: tuple[object, ...] = (
    None,
    True,
    False,
    0,
    1,
    -1,
    7,
    2**64 - 1,
    -(2**63),
    2**63,
    0.5,
    -0.0,
    math.nan,
    math.inf,
    -math.inf,
    1.7976931348623157e308,
    -1.7976931348623157e308,
    1e308,
    5e-324,
    1e12,
    1e13,
    "",
    "x",
    "broadcast",
    "hello",
    "\x00",
    "ü" * 5,
    "a" * 65,
    b"",
    b"\xff\x00",
    [],
    {},
)


def nasty(rng: random.Random) -> tuple[object, str]:
    """A value a well-behaved client would not send, and how to name it."""
    roll = rng.random()
    if roll < 0.35:
        value = rng.choice(SCALARS)
        return value, _short(value)
    if roll < 0.65:
        raw = rng.choice(RAW_VALUES)
        return raw, raw.note
    if roll < 0.75:
        size = rng.choice((300, 5000, 70_000))
        return "s" * size, f"{size}-char string"
    value = small_value(rng)
    return value, _short(value)


def _short(value: object) -> str:
    text = repr(value)
    return text if len(text) <= 40 else text[:37] + "..."


def _names(rng: random.Random, pools: Pools) -> str:
    return rng.choice(pools.names)


def _distances(rng: random.Random, pools: Pools) -> list[list[object]]:
    return [
        [_names(rng, pools), _names(rng, pools), rng.choice((None, 1.0, 50.0, rng.random() * 100))]
        for _ in range(rng.randrange(4))
    ]


def _positions(rng: random.Random, pools: Pools) -> dict[str, list[float]]:
    return {
        pools.robot_name(rng): [rng.uniform(-500, 500), rng.uniform(-500, 500)]
        for _ in range(rng.randrange(6))
    }


def _obstructions(rng: random.Random, pools: Pools) -> list[dict[str, object]]:
    return [
        {
            "a": pools.robot_name(rng),
            "b": pools.robot_name(rng),
            "blocked": rng.random() < 0.3,
            "extra_loss_db": rng.choice((0.0, 3.0, 20.0)),
            "directed": rng.random() < 0.5,
        }
        for _ in range(rng.randrange(3))
    ]


# What a valid value of each client frame field looks like.  ``args`` is built per op.
FIELDS: dict[str, Values] = {
    "name": _names,
    "comm_type": lambda rng, _p: rng.randint(1, 7),
    "token": lambda _r, _p: None,
    "step_markers": lambda rng, _p: rng.random() < 0.5,
    "to": lambda rng, p: rng.choice([*p.names[:10], "broadcast"]),
    "group": lambda rng, p: rng.choice(p.groups),
    "content": lambda rng, _p: small_value(rng),
    "id": lambda rng, _p: rng.randrange(1 << 31),
    "tick": lambda _r, p: p.next_tick(),
    "distances": _distances,
    "positions": _positions,
    "obstructions": _obstructions,
    "radio_metadata": lambda rng, _p: rng.random() < 0.5,
    "world": lambda rng, _p: rng.choice((None, "default")),  # the one world that always exists
    "op": lambda rng, _p: rng.choice(sorted(OPS)),
    "args": lambda _r, _p: {},
}


def _any_value(rng: random.Random, _pools: Pools) -> object:
    return small_value(rng)


# Valid values of the control ops' arguments, by argument name (others: any value).
ARGS: dict[str, Values] = {
    "name": _names,
    "robot1": _names,
    "robot2": _names,
    "group": lambda rng, p: rng.choice(p.groups),
    "range": lambda rng, _p: rng.choice((None, -1, 0, 5.0, 100, 1e12, 1e308)),
    "delay": lambda rng, _p: rng.choice((None, 0, 1, 3)),
    "prob": lambda rng, _p: rng.choice((None, 0, 50.0, 100)),
}


def client_models(module: Any) -> list[Any]:
    """The frame models a client may send to an endpoint, from its ``ClientFrame``
    (pydantic models in an ``Annotated`` union, or the robot endpoint's msgspec structs)."""
    union = module.ClientFrame
    if typing.get_origin(union) is typing.Annotated:
        union = typing.get_args(union)[0]
    return list(typing.get_args(union))


def frame_fields(model: Any) -> list[tuple[str, bool]]:
    """(wire name, required) of each field but ``type``."""
    if isinstance(model, type) and issubclass(model, msgspec.Struct):
        return [(f.encode_name, f.required) for f in msgspec.structs.fields(model)]
    return [(n, i.is_required()) for n, i in model.model_fields.items() if n != "type"]


ENDPOINT_MODULES: dict[str, Any] = {
    "robot": robot,
    "environment": environment,
    "control": control,
}


class Generator:
    """The inputs of one endpoint: mutated frames, first frames and raw bytes."""

    def __init__(
        self, endpoint: str, rng: random.Random, pools: Pools, max_frame_bytes: int
    ) -> None:
        self.endpoint = endpoint
        self.rng = rng
        self.pools = pools
        self.max_frame_bytes = max_frame_bytes
        self.models = client_models(ENDPOINT_MODULES[endpoint])
        self.hello_model = next(m for m in self.models if type_of(m) == "hello")

    def next(self) -> FuzzInput:
        """One input: 80% a frame on an open session, 10% a first frame, 10% raw bytes."""
        roll = self.rng.random()
        if roll < 0.1:
            return self.raw()
        if roll < 0.2:
            frame, label = self.mutated(self.hello_model, rate=0.7)
            return FuzzInput(self.endpoint, "first", encode_frame(encode(frame)), label)
        model = self.rng.choice(self.models)
        frame, label = self.mutated(model, rate=0.8)
        return FuzzInput(self.endpoint, "frame", encode_frame(encode(frame)), label)

    # --- frames -----------------------------------------------------------------
    def valid(self, model: type[BaseModel]) -> dict[object, object]:
        """A valid frame of ``model`` (as a plain map)."""
        rng, pools = self.rng, self.pools
        frame: dict[object, object] = {"type": type_of(model)}
        for name, required in frame_fields(model):
            if required or rng.random() < 0.7:
                frame[name] = FIELDS[name](rng, pools)
        if type_of(model) == "send":  # exactly one address
            if rng.random() < 0.8:
                frame.pop("group", None)
                frame["to"] = FIELDS["to"](rng, pools)
            else:
                frame.pop("to", None)
                frame["group"] = FIELDS["group"](rng, pools)
        if type_of(model) == "request":
            frame.setdefault("id", rng.randrange(1 << 31))
            frame["args"] = self.op_args(str(frame["op"]))
        if type_of(model) == "tick":
            frame["tick"] = pools.next_tick()
        return frame

    def op_args(self, op: str) -> dict[object, object]:
        spec = OPS.get(op)
        names = [arg for arg, _ in spec.args] if spec is not None else []
        return {arg: ARGS.get(arg, _any_value)(self.rng, self.pools) for arg in names}

    def mutated(self, model: type[BaseModel], rate: float) -> tuple[dict[object, object], str]:
        """A valid frame, mutated with probability ``rate`` (once or twice)."""
        frame = self.valid(model)
        labels = [str(frame["type"])]
        if self.rng.random() < rate:
            for _ in range(1 if self.rng.random() < 0.8 else 2):
                labels.append(self._mutate(frame))
        return frame, " ".join(labels)

    def _mutate(self, frame: dict[object, object]) -> str:
        rng = self.rng
        roll = rng.random()
        keys = [k for k in frame if isinstance(k, str)] or ["type"]
        if roll < 0.4:
            key = rng.choice(keys)
            frame[key], note = nasty(rng)
            return f"{key}={note}"
        if roll < 0.5:
            key = rng.choice(keys)
            frame.pop(key, None)
            return f"-{key}"
        if roll < 0.6:
            value, note = nasty(rng)
            frame[rng.choice(("from", "sender", "extra", "x" * 300))] = value
            return f"+extra={note}"
        if roll < 0.65:
            raw = rng.choice((Raw(b"\x01", "int key"), Raw(b"\x91\x01", "array key")))
            frame[raw] = "x"
            return f"top-level {raw.note}"
        if roll < 0.85 and isinstance(frame.get("args"), dict):
            return self._mutate_args(frame)
        if roll < 0.85 and "content" in frame:
            raw = rng.choice(RAW_VALUES)
            frame["content"] = {"k": raw} if rng.random() < 0.5 else raw
            return f"content={raw.note}"
        return self._huge_geometry(frame)

    def _mutate_args(self, frame: dict[object, object]) -> str:
        args = frame["args"]
        assert isinstance(args, dict)
        rng = self.rng
        if args and rng.random() < 0.7:
            key = rng.choice(list(args))
            args[key], note = nasty(rng)
            return f"args.{key}={note}"
        if args and rng.random() < 0.5:
            del args[rng.choice(list(args))]
            return "args missing one"
        value, note = nasty(rng)
        args[rng.choice(("bogus", "x" * 300))] = value
        return f"args extra={note}"

    def _huge_geometry(self, frame: dict[object, object]) -> str:
        rng = self.rng
        huge = rng.choice((1.7976931348623157e308, -1e308, 1e12, 1e13, 2**64 - 1))
        if self.endpoint == "environment":
            frame["positions"] = {self.pools.robot_name(rng): [huge, 0.0]}
            frame["distances"] = [[self.pools.names[0], self.pools.names[1], abs(huge)]]
            return f"huge geometry {huge!r}"
        if self.endpoint == "control":
            frame["op"] = rng.choice(("set_range", "set_robot_range"))
            frame["args"] = self.op_args(str(frame["op"]))
            frame["args"]["range"] = huge  # type: ignore[index]
            return f"huge range {huge!r}"
        frame["content"] = [huge, huge]
        return f"huge content {huge!r}"

    # --- raw bytes --------------------------------------------------------------
    def raw(self) -> FuzzInput:
        """Bytes on a fresh connection: noise, truncated, oversize or pipelined frames."""
        rng = self.rng
        hello = encode_frame(encode(self.valid(self.hello_model)))
        choices: list[tuple[str, Callable[[], bytes]]] = [
            ("random bytes", lambda: rng.randbytes(rng.randrange(1, 300))),
            ("header + noise", lambda: _noise_frame(rng)),
            ("truncated hello", lambda: hello[: rng.randrange(1, len(hello))]),
            ("oversize header", lambda: HEADER.pack(self.max_frame_bytes + 1) + b"\x80"),
            ("max header", lambda: HEADER.pack(0xFFFFFFFF) + rng.randbytes(10)),
            ("zero-length frame", lambda: hello + HEADER.pack(0)),
            ("hello + noise", lambda: hello + rng.randbytes(rng.randrange(1, 100))),
            ("hello + truncated frame", lambda: hello + HEADER.pack(100) + b"\x81"),
            ("pipelined frames", lambda: hello + b"".join(self._pipelined())),
            ("not msgpack payload", lambda: hello + encode_frame(b"\xc1\xc1")),
            ("trailing garbage", lambda: hello + encode_frame(encode({"type": "ping"}) + b"\x00")),
        ]
        label, make = rng.choice(choices)
        return FuzzInput(self.endpoint, "raw", make(), label)

    def _pipelined(self) -> list[bytes]:
        frames = []
        for _ in range(self.rng.randrange(2, 30)):
            frame, _label = self.mutated(self.rng.choice(self.models), rate=0.5)
            frames.append(encode_frame(encode(frame)))
        return frames


def _noise_frame(rng: random.Random) -> bytes:
    payload = rng.randbytes(rng.randrange(1, 200))
    return encode_frame(payload)


def type_of(model: Any) -> str:
    """The ``type`` a frame model stands for."""
    if isinstance(model, type) and issubclass(model, msgspec.Struct):
        tag = model.__struct_config__.tag
        assert isinstance(tag, str)
        return tag
    default = model.model_fields["type"].default
    assert isinstance(default, str)
    return default
