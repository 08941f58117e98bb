#!/usr/bin/env python3
"""Write protocol/schemas/*.json from the frame models (pydantic; msgspec for robots).

Run after changing src/commserver/protocol/; tests/protocol/test_schemas.py fails
while the checked-in schemas are stale.  ``--check`` only compares.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path
from typing import Any

from commserver.protocol import control_frames as control
from commserver.protocol import environment, robot
from commserver.protocol.codec import StructDecoder

SCHEMA_DIR = Path(__file__).resolve().parent.parent / "protocol" / "schemas"
ENDPOINTS = {"robot": robot, "environment": environment, "control": control}


def schemas() -> dict[str, dict[str, Any]]:
    """File name to JSON Schema, one per endpoint and direction."""
    out: dict[str, dict[str, Any]] = {}
    for name, module in ENDPOINTS.items():
        for direction, adapter in (
            ("client", module.CLIENT_FRAMES),
            ("server", module.SERVER_FRAMES),
        ):
            schema = _require_type(
                adapter.json_schema()  # the robot endpoint's msgspec structs
                if isinstance(adapter, StructDecoder)
                else adapter.json_schema(by_alias=True, mode="validation")
            )
            peer = "server" if direction == "client" else "client"
            schema["title"] = f"{name} endpoint: {direction} -> {peer} frames"
            out[f"{name}.{direction}.json"] = schema
    return out


def _require_type(schema: dict[str, Any]) -> dict[str, Any]:
    # The models default "type" for convenience in Python; on the wire it is required.
    for model in schema.get("$defs", {}).values():
        prop = model.get("properties", {}).get("type")
        if prop is not None and "const" in prop:
            prop.pop("default", None)
            model["required"] = sorted({*model.get("required", []), "type"})
    return schema


def render(schema: dict[str, Any]) -> str:
    """Stable text of a schema."""
    return json.dumps(schema, indent=2, sort_keys=True) + "\n"


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--check", action="store_true", help="fail if a file is stale")
    check = parser.parse_args().check
    stale = []
    for filename, schema in schemas().items():
        path = SCHEMA_DIR / filename
        text = render(schema)
        if check:
            if not path.exists() or path.read_text() != text:
                stale.append(filename)
        else:
            SCHEMA_DIR.mkdir(parents=True, exist_ok=True)
            path.write_text(text)
    if stale:
        print("stale schemas (run scripts/gen_schemas.py):", ", ".join(stale), file=sys.stderr)
        return 1
    return 0


if __name__ == "__main__":
    sys.exit(main())
