"""The real-simulator examples run headless for a few dozen steps with sane metrics.

Both are deterministic (fixed simulator seeds, fixed commserver seeds), so the
comparisons below are exact reruns of the same episodes, not statistical claims.
"""

from __future__ import annotations

from examples import irsim_crossing, mpe_speaker_listener  # the 'examples' extra


async def test_irsim_robots_avoid_each_other_only_when_the_radio_carries_positions() -> None:
    # 60 steps of 0.1 s at 1 m/s: every robot has crossed the centre of the 4 m circle.
    heard = await irsim_crossing.episode(None, 100.0, steps=60)
    deaf = await irsim_crossing.episode(0.3, 100.0, steps=60)  # range below the bodies' reach
    assert heard["collisions"] == 0
    assert 1 <= deaf["collisions"] <= 28  # at most every pair of the 8 robots, once
    assert heard["arrived_at"] is None or heard["arrived_at"] <= 60


async def test_mpe_listener_does_better_when_the_speaker_is_heard() -> None:
    perfect = [await mpe_speaker_listener.episode(100.0, 0, seed) for seed in (0, 1)]
    silent = [await mpe_speaker_listener.episode(0.0, 0, seed) for seed in (0, 1)]
    # a return is minus the summed squared distance over 25 steps in a 2 x 2 box
    assert all(-25 * 8 <= r < 0 for r in perfect + silent)
    assert sum(perfect) > sum(silent)
