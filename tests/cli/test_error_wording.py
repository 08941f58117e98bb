"""An unknown name in a scenario, a sweep, a radio profile, a config file or an op's
arguments is answered in the project's words with the nearest valid name, never with
pydantic's "Extra inputs are not permitted"."""

from __future__ import annotations

from pathlib import Path

import pytest

from commserver.cli import main
from tests.reliability.live import ServerThread

SWARM = Path(__file__).resolve().parents[2] / "examples" / "scenarios" / "swarm.toml"

CASES = [  # what is run, the file it reads, what stderr must say
    (["run", "s.toml"], "[sytem]\nrange = 3\n", "no such table (did you mean 'system'?)"),
    (["run", "s.toml"], "[system]\nrang = 3\n", "no such key (did you mean 'range'?)"),
    (
        ["run", "s.toml"],
        '[[at]]\ntick = 1\nop = "set_delay"\nargs = { delay = 1 }\nevry = 2\n',
        "no such key (did you mean 'every'?); [[at]] entry 1 takes tick, op, args, every",
    ),
    (["run", str(SWARM), "--sweep", "rang=10,20"], "", "no such setting (did you mean 'range'?)"),
    (
        ["run", str(SWARM), "--sweep", "system.rang=10,20"],
        "",
        "system.rang: no such key (did you mean 'range'?)",
    ),
    (
        ["serve", "--radio", "s.toml"],
        "[radio.path_los]\nkind = 'off'\n",
        "radio.path_los: is not a model or scope (did you mean 'path_loss'?)",
    ),
    (
        ["serve", "--radio", "s.toml"],
        "[radio.bandwdth]\ntx_bits_per_tick = 8\n",
        "(did you mean 'bandwidth'?)",
    ),
    (
        ["serve", "--radio", "s.toml"],
        "[radio.path_loss]\nkid = 'off'\n",
        "path_loss has no parameter 'kid' (did you mean 'kind'?)",
    ),
    (
        ["serve", "--config", "s.toml"],
        "seeed = 3\n",
        "unknown setting 'seeed' (did you mean 'seed'?)",
    ),
]


@pytest.mark.parametrize(("args", "text", "says"), CASES)
def test_an_unknown_name_gets_the_nearest_valid_one(
    args: list[str],
    text: str,
    says: str,
    tmp_path: Path,
    monkeypatch: pytest.MonkeyPatch,
    capsys: pytest.CaptureFixture[str],
) -> None:
    monkeypatch.chdir(tmp_path)
    (tmp_path / "s.toml").write_text(text)
    assert main(args) == 2
    err = capsys.readouterr().err
    assert says in err
    assert "Extra inputs" not in err
    assert "Traceback" not in err


def test_a_model_parameter_at_the_top_level_is_told_it_goes_in_params(
    capsys: pytest.CaptureFixture[str],
) -> None:
    with ServerThread() as live:
        port = str(live.port("control"))
        assert main(["ctl", "set_path_loss", "kind=log_distance", "--port", port]) == 1
        err = capsys.readouterr().err
        assert 'a model\'s parameters go in params, as params={"kind": ...}' in err
        assert main(["ctl", "set_path_loss", "parms={}", "--port", port]) == 1
        assert "(did you mean 'params'?)" in capsys.readouterr().err
