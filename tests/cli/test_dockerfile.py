"""The Dockerfile and its constraints checked as text against the project.

These run everywhere; scripts/docker-test builds and runs the image for real where a
Docker engine is available (.ci/run runs it).
"""

from __future__ import annotations

import json
import re
import tomllib
from pathlib import Path

from commserver.cli import _parser
from commserver.config import FIELDS, ServerConfig

ROOT = Path(__file__).resolve().parents[2]
# One instruction per line: backslash continuations joined.
DOCKERFILE = re.sub(r"\\\n\s*", " ", (ROOT / "Dockerfile").read_text())


def instruction(name: str) -> list[str]:
    return [
        line.split(None, 1)[1] for line in DOCKERFILE.splitlines() if line.startswith(name + " ")
    ]


def test_entrypoint_runs_a_fleet_of_the_real_console_script_on_all_interfaces() -> None:
    entrypoint = json.loads(instruction("ENTRYPOINT")[0])
    scripts = tomllib.loads((ROOT / "pyproject.toml").read_text())["project"]["scripts"]
    assert (entrypoint[0] in scripts, entrypoint[1:]) == (True, ["fleet", "--host", "0.0.0.0"])
    args = _parser().parse_args(entrypoint[1:])
    assert (args.command, args.host, args.procs) == ("fleet", "0.0.0.0", None)  # CPUs decide


def test_exposed_ports_are_the_defaults() -> None:
    # Every *_port setting that is on by default (the config field table is the source).
    defaults = ServerConfig()
    ports = [getattr(defaults, name) for name in FIELDS if name.endswith("_port")]
    exposed = sorted(int(p) for p in re.findall(r"\d+", instruction("EXPOSE")[0]))
    assert exposed == sorted(port for port in ports if port is not None)


def test_runs_as_a_non_root_user() -> None:
    assert instruction("USER") == ["commserver"]


def _name(requirement: str) -> str:
    # PEP 503 normalised project name: the part before any extra, specifier or marker.
    return re.sub(r"[-_.]+", "-", re.split(r"[\s\[<>=!~;]", requirement, maxsplit=1)[0]).lower()


def pins() -> dict[str, str]:
    lines = (ROOT / "constraints.txt").read_text().splitlines()
    requirements = [line.split("#")[0].strip() for line in lines]
    pairs = [req.split("==") for req in requirements if req]
    assert all(len(pair) == 2 for pair in pairs), "every constraint is name==version"
    return {_name(name): version for name, version in pairs}


def test_constraints_pin_every_runtime_dependency_and_the_build_backend() -> None:
    # A dependency added to pyproject.toml without a pin would fail the image build
    # (it installs offline against constraints.txt): run scripts/update-constraints.
    project = tomllib.loads((ROOT / "pyproject.toml").read_text())
    wanted = project["project"]["dependencies"] + project["build-system"]["requires"]
    unpinned = sorted({_name(req) for req in wanted} - set(pins()))
    assert unpinned == [], f"not in constraints.txt: {unpinned}; run scripts/update-constraints"


def test_image_has_a_health_check_on_the_control_endpoint() -> None:
    [check] = instruction("HEALTHCHECK")
    assert "CMD commserver ctl get_system" in check


def test_build_context_is_an_allowlist_of_what_the_dockerfile_copies() -> None:
    lines = (ROOT / ".dockerignore").read_text().splitlines()
    patterns = [line.strip() for line in lines if line.strip() and not line.startswith("#")]
    allowed = {p[1:] for p in patterns if p.startswith("!")}
    copied = {
        source
        for args in instruction("COPY")
        if not args.startswith("--from")
        for source in args.split()[:-1]
    }
    assert (patterns[0], allowed) == ("*", {Path(c).name for c in copied})


def test_the_build_stage_builds_the_draws_extension() -> None:
    """setup.py declares the C draws; the wheel is built with it and a compiler there."""
    copies = " ".join(instruction("COPY"))
    assert "setup.py" in copies
    assert any("gcc" in run for run in instruction("RUN"))
    assert "commserver.core._draws" in (ROOT / "setup.py").read_text()
