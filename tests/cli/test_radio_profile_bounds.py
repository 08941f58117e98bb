"""Issue 23 items 3, 14 and 17: a [radio] profile is held to the parameter table's
bounds and rules at start-up (``serve --radio`` exits 2 naming the place), and an
unknown model table lists every model a profile may hold, the medium's included."""

from __future__ import annotations

from pathlib import Path

import pytest

from commserver.cli import main
from commserver.config import ConfigError, load_radio_profile
from commserver.core import medium
from commserver.core.radio import MODELS


def write(tmp_path: Path, text: str) -> Path:
    path = tmp_path / "radio.toml"
    path.write_text(text)
    return path


@pytest.mark.parametrize(
    ("text", "named", "bound"),
    [
        ("[radio.propagation]\nspeed = 5e-324\n", "radio.propagation.speed", "1e-06"),
        ("[radio.jitter]\namount = 1.7976931348623157e308\n", "radio.jitter.amount", "1e+12"),
        (
            '[radio.path_loss]\nkind = "three_log"\nbreakpoints = [500.0, 200.0]\n',
            "radio.path_loss.breakpoints",
            "ref_distance < breakpoints[0] < breakpoints[1]",
        ),
        (
            "[radio.ramp]\nfull_range = 30.0\nzero_range = 10.0\n",
            "radio.ramp.full_range",
            "at most ramp.zero_range",
        ),
        (
            '[[radio.link]]\nsender = "a"\nreceiver = "b"\n'
            "[radio.link.ramp]\nfull_range = 30.0\n"
            "[radio.ramp]\nzero_range = 10.0\n",
            "radio.ramp.full_range",
            "on a->b",
        ),
    ],
)
def test_a_profile_value_past_its_bounds_or_rules_is_refused_at_start_up(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], text: str, named: str, bound: str
) -> None:
    path = write(tmp_path, text)
    with pytest.raises(ConfigError) as refused:
        load_radio_profile(path)
    assert named in str(refused.value), refused.value
    assert bound in str(refused.value), refused.value
    assert main(["serve", "--radio", str(path), "--robot-port", "0"]) == 2
    assert named in capsys.readouterr().err


def test_an_unknown_model_table_lists_every_model_the_medium_s_too(tmp_path: Path) -> None:
    with pytest.raises(ConfigError) as refused:
        load_radio_profile(write(tmp_path, "[radio.pathloss]\nexponent = 2.0\n"))
    message = str(refused.value)
    assert "radio.pathloss" in message
    for model in (*MODELS, *medium.MODELS):
        assert model in message, (model, message)
