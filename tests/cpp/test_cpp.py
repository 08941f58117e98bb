"""The C++ client (clients/cpp/): built once per session with cmake, its ctest unit tests
(the golden frames), its integration cases against a live ``commserver serve`` process,
the step-loop example, and ``find_package(commserver)`` from an install.

Skipped, with the apt line, where cmake, a C++ compiler or msgpack-cxx is missing.
"""

from __future__ import annotations

import math
import os
import re
import shutil
import subprocess
import sys
import threading
from collections.abc import Iterator
from contextlib import contextmanager
from dataclasses import dataclass
from pathlib import Path

import pytest

from tests.flags import EPHEMERAL_NO_HTTP

ROOT = Path(__file__).resolve().parents[2]
SOURCE = ROOT / "clients" / "cpp"
GOLDEN = ROOT / "protocol" / "golden"
APT = "apt-get install -y cmake g++ libmsgpack-cxx-dev"
WAIT = 120  # seconds a C++ program may take on a loaded machine
BUILD_WAIT = 900  # seconds the one build may take on a loaded 2-core machine

# The session's one build runs inside the first test that asks for it: its time counts.
pytestmark = pytest.mark.timeout(BUILD_WAIT + 2 * WAIT)

# clients/cpp/tests/integration.cpp, one process each (`integration --list`).
CASES = [
    "bad_request_is_not_fatal",
    "broadcast_reaches_the_others",
    "large_content_arrives_byte_for_byte",
    "metadata_delay_and_typed_ops",
    "multicast_join_and_leave",
    "non_blocking_loop",
    "refusals_carry_the_servers_code",
    "resume_gets_pending_copies",
    "step_marker_follows_the_ticks_deliveries",
    "the_environment_blocks_a_link",
    "tick_not_increasing_is_not_fatal",
]


def missing_toolchain() -> str | None:
    """Why the C++ client cannot be built here, or None."""
    for tool in ("cmake", "g++"):
        if shutil.which(tool) is None:
            return f"{tool} is not installed ({APT})"
    headers = ("/usr/include/msgpack.hpp", "/usr/local/include/msgpack.hpp")
    if not any(Path(h).exists() for h in headers):
        return f"msgpack-cxx is not installed ({APT})"
    return None


def run(
    *command: str | Path,
    cwd: Path | None = None,
    env: dict[str, str] | None = None,
    timeout: float = WAIT,
) -> subprocess.CompletedProcess[str]:
    """Run a command; fail the test with its output if it exits non-zero."""
    done = subprocess.run(
        [str(c) for c in command],
        capture_output=True,
        text=True,
        timeout=timeout,
        check=False,
        cwd=cwd,
        env=env,
    )
    assert done.returncode == 0, f"{command}: exit {done.returncode}\n{done.stdout}\n{done.stderr}"
    return done


@pytest.fixture(scope="session")
def build(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """clients/cpp configured and built once: -O1 (its warnings find dangling references
    that -O0 does not) with warnings as errors, asserts on, and no debug information
    (-g made each file take a fifth longer to compile; rebuild with
    -DCMAKE_BUILD_TYPE=Debug to debug a failure).  (-DCOMMSERVER_SANITIZE=ON adds ASan
    and UBSan; the suite leaves them off: they double a build on a loaded 2-core machine.)"""
    reason = missing_toolchain()
    if reason is not None:
        pytest.skip(reason)
    out = tmp_path_factory.mktemp("cpp-build")
    flags = ["-DCMAKE_BUILD_TYPE=", "-DCMAKE_CXX_FLAGS=-O1", "-DCOMMSERVER_STRICT=ON"]
    run("cmake", "-S", SOURCE, "-B", out, *flags)
    run("cmake", "--build", out, "--parallel", "2", timeout=BUILD_WAIT)
    return out


@dataclass
class Served:
    ports: dict[str, int]
    process: subprocess.Popen[str]

    def env(self) -> dict[str, str]:
        """The variables the C++ clients read their ports from."""
        ports = {f"COMMSERVER_{k.upper()}_PORT": str(v) for k, v in self.ports.items()}
        return {**os.environ, **ports}


@contextmanager
def serving() -> Iterator[Served]:
    """``commserver serve`` on ephemeral ports; stopped (and reaped) however the test ends."""
    process = subprocess.Popen(
        [sys.executable, "-m", "commserver", "serve", *EPHEMERAL_NO_HTTP, "--log-format", "json"],
        stderr=subprocess.PIPE,
        text=True,
    )
    ports: dict[str, int] = {}
    up = threading.Event()

    def drain() -> None:  # read every log line, so the server never blocks on its stderr
        assert process.stderr is not None
        for line in process.stderr:
            if '"listening"' in line:
                match = re.search(r'"endpoint": "(\w+)".*"port": (\d+)', line)
                assert match is not None
                ports[match[1]] = int(match[2])
                if len(ports) == 3:
                    up.set()
        up.set()  # the server exited: wake the waiter, which then sees too few ports

    reader = threading.Thread(target=drain, daemon=True)
    reader.start()
    try:
        up.wait(WAIT)
        assert len(ports) == 3, "serve exited before listening on its three endpoints"
        yield Served(dict(ports), process)
    finally:
        process.kill()
        process.wait(WAIT)
        reader.join(WAIT)
        assert process.stderr is not None
        process.stderr.close()


@pytest.fixture(scope="module")
def served() -> Iterator[Served]:
    with serving() as server:
        yield server


def test_ctest_runs_the_golden_frame_unit_tests(build: Path) -> None:
    done = run("ctest", "--output-on-failure", cwd=build)
    assert "100% tests passed" in done.stdout
    checked = run(build / "test_wire", GOLDEN).stdout
    assert f"{len(list(GOLDEN.glob('*.bin')))} golden files checked, 0 failures" in checked


def test_the_case_list_is_the_programs(build: Path) -> None:
    assert run(build / "integration", "--list").stdout.split() == CASES


@pytest.mark.parametrize("case", CASES)
def test_integration_against_a_live_server(build: Path, served: Served, case: str) -> None:
    ports = [str(served.ports[e]) for e in ("robot", "environment", "control")]
    assert run(build / "integration", *ports, case).stdout.strip() == f"{case}: ok"


def test_the_step_loop_example_delivers_the_models_share(build: Path) -> None:
    prob = 80.0
    with serving() as server:
        out = run(build / "step_loop", "6", "60", "12", str(prob), env=server.env()).stdout
    match = re.search(r"copies (\d+)\s+delivered share ([\d.]+)\s+model ([\d.]+)", out)
    assert match is not None, out
    copies, share, model = int(match[1]), float(match[2]), float(match[3])
    assert copies == 6 * 5 * 60
    assert 0.2 < model < prob / 100  # the range limit matters, and not everything is cut
    # In-range copies are Bernoulli(p) draws: their count is binomial.  The server's seed is
    # fixed (0), so this never flakes; 4 sigma would also hold for any other seed.
    in_range = model * copies / (prob / 100)
    sigma = math.sqrt(in_range * (prob / 100) * (1 - prob / 100)) / copies
    assert abs(share - model) <= 4 * sigma, (share, model, sigma)


@pytest.fixture(scope="session")
def installed(build: Path, tmp_path_factory: pytest.TempPathFactory) -> Path:
    """The build installed to a fresh prefix (cmake --install)."""
    prefix = tmp_path_factory.mktemp("cpp-prefix")
    run("cmake", "--install", build, "--prefix", prefix)
    return prefix


def test_find_package_works_from_an_install(installed: Path, tmp_path: Path) -> None:
    assert (installed / "lib" / "cmake" / "commserver" / "commserverConfig.cmake").exists()
    consumer = tmp_path / "consumer"
    here = Path(__file__).parent / "consumer"
    run("cmake", "-S", here, "-B", consumer, f"-DCMAKE_PREFIX_PATH={installed}")
    run("cmake", "--build", consumer, timeout=BUILD_WAIT)
    printed = run(consumer / "consumer").stdout.strip()
    assert printed == (GOLDEN / "bye.bin").read_bytes().hex()


DOC = ROOT / "docs" / "cpp.md"
BUILT = "// built and run by tests/cpp/test_cpp.py"
SKETCH = "// a sketch, not built here"


def doc_blocks(language: str) -> list[str]:
    text = DOC.read_text()
    return re.findall(rf"^```{language}\n(.*?)^```", text, re.MULTILINE | re.DOTALL)


def test_every_cpp_block_of_the_docs_is_built_here_or_says_it_is_not() -> None:
    blocks = doc_blocks("cpp")
    assert [b.startswith(BUILT) for b in blocks].count(True) == 1
    assert all(b.startswith((BUILT, SKETCH)) for b in blocks)


def test_the_docs_program_builds_with_the_docs_cmake_and_runs_twice(
    installed: Path, served: Served, tmp_path: Path
) -> None:
    (cmake,) = doc_blocks("cmake")
    (program,) = [b for b in doc_blocks("cpp") if b.startswith(BUILT)]
    (tmp_path / "CMakeLists.txt").write_text(cmake)
    (tmp_path / "main.cpp").write_text(program)
    out = tmp_path / "build"
    run("cmake", "-S", tmp_path, "-B", out, f"-DCMAKE_PREFIX_PATH={installed}")
    run("cmake", "--build", out, timeout=BUILD_WAIT)
    for _run in range(2):  # twice: a program that only works on a fresh server fails
        printed = run(out / "my_simulator", env=served.env()).stdout
        assert re.fullmatch(r"r1 -> r2: x = 1\.5 \(sent at tick \d+\)\n", printed), printed
