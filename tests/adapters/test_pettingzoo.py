"""commserver.adapters.pettingzoo on MPE (mpe2) with a random policy, over a live
``commserver serve`` process: the delivered share is the model's, one seed gives the
same observations, and docs/pettingzoo.md's code runs as written."""

from __future__ import annotations

import math
import re
import subprocess
import sys
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import numpy as np
import pytest

pytest.importorskip("pettingzoo", reason="needs the adapters extra: pip install -e '.[adapters]'")
mpe2 = pytest.importorskip("mpe2", reason="needs mpe2 (the examples extra)")

from commserver.adapters.pettingzoo import CommsWrapper, mpe_positions  # noqa: E402
from commserver.adapters.server import LocalServer  # noqa: E402
from commserver.exceptions import ServerReplyError  # noqa: E402

DOC = Path(__file__).resolve().parents[2] / "docs" / "pettingzoo.md"
WAIT = 120.0  # seconds for the doc's interpreter to start, serve and finish on a loaded machine


@pytest.fixture(scope="module")
def server() -> Iterator[LocalServer]:
    with LocalServer() as running:
        yield running


def spread(server: LocalServer, steps: int, **kwargs: Any) -> CommsWrapper:
    from mpe2 import simple_spread_v4  # type: ignore[import-untyped,unused-ignore]

    base = simple_spread_v4.parallel_env(N=3, max_cycles=steps)
    return CommsWrapper(base, mpe_positions, ports=server.ports, **kwargs)


def episode(env: CommsWrapper, seed: int, message: bool = True) -> list[dict[str, Any]]:
    """A random policy's episode, each agent broadcasting its position each step; every
    observation, in order."""
    observations, _ = env.reset(seed=seed)
    for index, agent in enumerate(env.possible_agents):
        env.action_space(agent).seed(seed + index)
    seen = [observations]
    while env.agents:
        actions = {
            a: {"action": env.action_space(a).sample(), "message": seen[-1][a]["observation"][2:4]}
            if message
            else env.action_space(a).sample()
            for a in env.agents
        }
        observations, *_ = env.step(actions)
        seen.append(observations)
    return seen


def delivered(seen: list[dict[str, Any]]) -> int:
    return sum(len(o["messages"]) for step in seen for o in step.values())


def test_the_delivered_share_under_a_configured_loss_is_the_models(server: LocalServer) -> None:
    steps, prob = 200, 60.0
    env = spread(server, steps, seed=5, ops=[("set_delivery_prob", {"prob": prob})])
    try:
        seen = episode(env, seed=11)
        stats = env.control("stats")
    finally:
        env.close()
    copies = steps * 3 * 2  # every agent broadcasts to the other two each step
    assert stats["copies"]["created"] == copies
    assert stats["copies"]["delivered"] == delivered(seen)
    assert stats["copies"]["dropped"] == {"lost": copies - delivered(seen)}
    # Each copy is one Bernoulli(0.6) draw: 4 sigma of the binomial share, 0.057 here.
    # The world's seed is fixed, so the test never flakes; 4 sigma holds for any seed.
    sigma = math.sqrt(prob / 100 * (1 - prob / 100) / copies)
    assert abs(delivered(seen) / copies - prob / 100) <= 4 * sigma


def test_one_seed_gives_identical_observations(server: LocalServer) -> None:
    runs = []
    for seed in (7, 7, 8):
        env = spread(server, 30, ops=[("set_delivery_prob", {"prob": 50.0})], radio_metadata=True)
        try:
            runs.append(episode(env, seed=seed))
        finally:
            env.close()

    def flat(seen: list[dict[str, Any]]) -> list[Any]:
        return [
            (a, o["observation"].tolist(), o["messages"]) for step in seen for a, o in step.items()
        ]

    assert flat(runs[0]) == flat(runs[1])
    assert delivered(runs[0]) > 0  # messages were there to compare
    assert flat(runs[0]) != flat(runs[2])  # the comparison can fail: another seed differs


def test_a_message_reaches_only_its_addressee_and_a_bare_action_sends_none(
    server: LocalServer,
) -> None:
    env = spread(server, 5)
    try:
        env.reset(seed=1)
        noop = 0
        observations, *_ = env.step(
            {
                "agent_0": {"action": noop, "message": "to one", "to": "agent_2"},
                "agent_1": noop,
                "agent_2": {"action": noop},
            }
        )
    finally:
        env.close()
    got = {
        a: [(m["from"], m["content"], m["kind"]) for m in o["messages"]]
        for a, o in observations.items()
    }
    assert got == {"agent_0": [], "agent_1": [], "agent_2": [("agent_0", "to one", "p2p")]}
    assert isinstance(observations["agent_1"]["observation"], np.ndarray)


def test_a_message_too_large_for_a_deliver_is_refused_by_name(server: LocalServer) -> None:
    env = spread(server, 5)
    try:
        env.reset(seed=1)
        with pytest.raises(ServerReplyError) as info:
            # over the content cap (1,048,203 bytes: protocol/robot.md) but inside the frame
            # limit, so the refusal is non-fatal and names the content
            env.step({"agent_0": {"action": 0, "message": b"x" * 1_048_300}})
        assert info.value.code == "invalid_message"
        assert "content" in str(info.value)
    finally:
        env.close()


def test_close_removes_the_world(server: LocalServer) -> None:
    env = spread(server, 5)
    env.reset(seed=1)
    world = env.world
    names = [w["name"] for w in env.control("list_worlds")["worlds"]]
    env.close()
    assert world in names
    again = spread(server, 5)
    again.reset(seed=1)
    try:
        assert world not in [w["name"] for w in again.control("list_worlds")["worlds"]]
    finally:
        again.close()


def test_the_docs_code_block_runs_as_written() -> None:
    blocks = re.findall(r"^```python\n(.*?)^```", DOC.read_text(), re.MULTILINE | re.DOTALL)
    assert blocks
    for code in blocks:
        done = subprocess.run(
            [sys.executable, "-c", code], capture_output=True, text=True, timeout=WAIT, check=False
        )
        assert done.returncode == 0, done.stderr
        assert "delivered share" in done.stdout
