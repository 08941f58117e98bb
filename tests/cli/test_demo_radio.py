"""The demo's radio part shows path loss with shadowing, a burst and jitter at work."""

from __future__ import annotations

import re

import pytest

from commserver.demo_radio import run_radio_demo


async def test_radio_demo_shows_shadowing_a_burst_and_jitter(
    capsys: pytest.CaptureFixture[str],
) -> None:
    assert await run_radio_demo() == 0
    out = capsys.readouterr().out
    ticks = out.split("radio tick")[1:]
    assert len(ticks) == 10
    burst = [i + 1 for i, text in enumerate(ticks) if "burst_loss=" in text]
    assert burst
    assert min(burst) >= 4  # the burst is on from tick 4 ...
    assert max(burst) < 8  # ... and off from tick 8
    assert "below_sensitivity=" in out  # the far robot at the threshold comes and goes
    powers = {float(p) for p in re.findall(r"(-\d+\.\d) dBm", out)}
    assert len(powers) > 3  # shadowing: each link's power changes between windows
    jitters = set(re.findall(r"delay 2([+-]\d)", out))
    assert len(jitters) > 1  # jitter spreads the delays
