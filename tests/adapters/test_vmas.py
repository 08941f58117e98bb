"""commserver.adapters.vmas without torch: numpy positions, a live ``commserver serve``.
One world per batch index, isolated, each with its own seed."""

from __future__ import annotations

import re
import subprocess
import sys
from collections.abc import Iterator
from pathlib import Path

import numpy as np
import pytest

from commserver.adapters.server import LocalServer
from commserver.adapters.vmas import VectorRadio
from commserver.adapters.wire import Control

AGENTS = ["agent_0", "agent_1"]


@pytest.fixture(scope="module")
def server() -> Iterator[LocalServer]:
    with LocalServer() as running:
        yield running


def positions(batch: int, step: int) -> np.ndarray:
    """Agent i of copy b at (b + step, i): two agents one unit apart in every copy."""
    where = np.zeros((batch, len(AGENTS), 2))
    where[:, :, 0] = np.arange(batch)[:, None] + step
    where[:, :, 1] = np.arange(len(AGENTS))[None, :]
    return where


def test_each_batch_index_is_its_own_world(server: LocalServer) -> None:
    radio = VectorRadio(3, AGENTS, ports=server.ports, prefix="iso")
    try:
        radio.step(positions(3, 0))
        said: dict[str, list[str | None]] = {
            "agent_0": [f"copy {b}" for b in range(3)],
            "agent_1": [None, None, None],
        }
        inboxes = radio.step(positions(3, 1), said)
    finally:
        radio.close()
    heard = [
        {a: [(d["from"], d["content"]) for d in ds] for a, ds in box.items()} for box in inboxes
    ]
    assert heard == [{"agent_0": [], "agent_1": [("agent_0", f"copy {b}")]} for b in range(3)]


def test_the_seed_of_copy_b_is_seed_plus_b(server: LocalServer) -> None:
    def pattern(seed: int, prefix: str) -> list[list[int]]:
        ops = [("set_delivery_prob", {"prob": 50.0})]
        radio = VectorRadio(2, AGENTS, ports=server.ports, seed=seed, prefix=prefix, ops=ops)
        try:
            got = []
            for step in range(40):
                said = {a: [step, step] for a in AGENTS}
                boxes = radio.step(positions(2, step), said)
                got.append([len(box["agent_1"]) for box in boxes])
            return [list(column) for column in zip(*got, strict=True)]
        finally:
            radio.close()

    first, again, shifted = pattern(5, "s1"), pattern(5, "s2"), pattern(6, "s3")
    assert first == again  # the same seed, the same draws, whatever the world's name
    assert first[0] != first[1]  # copies 0 and 1 have different seeds (5 and 6) ...
    assert shifted[0] == first[1]  # ... and copy 0 at seed 6 is copy 1 at seed 5


def test_a_bad_shape_is_refused_by_name(server: LocalServer) -> None:
    radio = VectorRadio(2, AGENTS, ports=server.ports, prefix="shape")
    try:
        with pytest.raises(ValueError, match=r"shape \[2, 2, dims\], not \[2, 3, 2\]"):
            radio.step(np.zeros((2, 3, 2)))
        with pytest.raises(ValueError, match=r"messages\['agent_0'\] needs 2 entries, not 1"):
            radio.step(positions(2, 0), {"agent_0": ["only one"]})
    finally:
        radio.close()
    with pytest.raises(ValueError, match="batch must be at least 1"):
        VectorRadio(0, AGENTS, ports=server.ports)


def test_close_removes_the_worlds(server: LocalServer) -> None:
    radio = VectorRadio(2, AGENTS, ports=server.ports, prefix="gone")
    radio.close()
    panel = Control("127.0.0.1", server.ports["control"], timeout=30.0)
    try:
        names = {w["name"] for w in panel.request("list_worlds")["worlds"]}
    finally:
        panel.close()
    assert "default" in names
    assert names.isdisjoint({"gone-0", "gone-1"})


def test_the_docs_code_block_runs_as_written() -> None:
    doc = Path(__file__).resolve().parents[2] / "docs" / "vmas.md"
    blocks = re.findall(r"^```python\n(.*?)^```", doc.read_text(), re.MULTILINE | re.DOTALL)
    assert len(blocks) == 1
    done = subprocess.run(
        [sys.executable, "-c", blocks[0]], capture_output=True, text=True, timeout=120, check=False
    )
    assert done.returncode == 0, done.stderr
    share = float(done.stdout.split("delivered share")[1])
    assert 0.0 < share < 0.8  # range-limited, then 80 % of what is in range
