"""The checked-in JSON Schemas in protocol/schemas/ match the pydantic models."""

from __future__ import annotations

import importlib.util
from pathlib import Path
from types import ModuleType

SCRIPT = Path(__file__).resolve().parents[2] / "scripts" / "gen_schemas.py"


def load_generator() -> ModuleType:
    spec = importlib.util.spec_from_file_location("gen_schemas", SCRIPT)
    assert spec is not None
    assert spec.loader is not None
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def test_checked_in_schemas_are_current() -> None:
    gen = load_generator()
    stale = [
        name
        for name, schema in gen.schemas().items()
        if not (gen.SCHEMA_DIR / name).exists()
        or (gen.SCHEMA_DIR / name).read_text() != gen.render(schema)
    ]
    assert stale == [], "run scripts/gen_schemas.py"


def test_every_endpoint_has_both_directions() -> None:
    assert sorted(load_generator().schemas()) == [
        "control.client.json",
        "control.server.json",
        "environment.client.json",
        "environment.server.json",
        "robot.client.json",
        "robot.server.json",
    ]
