from __future__ import annotations

import json
import logging
import os
import resource
import time
from collections import Counter
from collections.abc import AsyncIterator, Generator, Iterator

import pytest
import structlog
from hypothesis import HealthCheck, settings

from tests.server.harness import Sim, running

# In-process servers log through one stdlib logger: pytest captures its records per test
# and shows them only for a failing test ("Captured log"). Structlog's default printer
# bound each connection's logger to the sys.stdout of its moment, so a server thread that
# logged between tests (a disconnect) wrote onto the terminal. The NullHandler keeps
# logging's last-resort handler from printing a warning that falls between two tests.
# Property tests run beside the rest of a busy suite (two xdist workers, mypy, other
# jobs): a slow draw is the machine's, not the test's, so neither the deadline nor the
# too-slow health check fails a test (a test's own @settings still wins).
settings.register_profile("suite", deadline=None, suppress_health_check=[HealthCheck.too_slow])
settings.load_profile("suite")

SERVER_LOG = logging.getLogger("commserver.in-process")
SERVER_LOG.setLevel(logging.INFO)
SERVER_LOG.addHandler(logging.NullHandler())


def capture_server_logs() -> None:
    """Every structlog line of this process to SERVER_LOG, rendered as the console's."""
    structlog.configure(
        processors=[
            structlog.stdlib.filter_by_level,  # SERVER_LOG's level: info and up
            structlog.contextvars.merge_contextvars,
            structlog.processors.add_log_level,
            structlog.processors.TimeStamper(fmt="iso", utc=True),
            structlog.processors.format_exc_info,
            structlog.dev.ConsoleRenderer(colors=False),
        ],
        # No filter in the wrapper: structlog.testing.capture_logs (tests of the debug
        # lines) swaps the processors and must see every level.
        wrapper_class=structlog.make_filtering_bound_logger(logging.DEBUG),
        logger_factory=lambda *_args: SERVER_LOG,
        cache_logger_on_first_use=False,
    )


capture_server_logs()


@pytest.fixture(autouse=True)
def _server_logs_captured() -> Iterator[None]:
    # A test that runs a command in process (serve, demo) configures structlog to the
    # stderr of its moment; the next test's servers log through SERVER_LOG again.
    yield
    capture_server_logs()


def pytest_configure(config: pytest.Config) -> None:
    """xdist hands the groups out in collection order (its own reordering, by test count,
    is turned off): pytest_collection_modifyitems puts the long groups first."""
    if config.pluginmanager.hasplugin("xdist"):
        config.option.loadscopereorder = False


def pytest_collection_modifyitems(config: pytest.Config, items: list[pytest.Item]) -> None:
    """Under xdist (scripts/test: ``-n 3 --dist loadgroup``) a module's tests stay on one
    worker, so its module-scoped servers start once; every Ray test shares one worker, so
    one local Ray starts (tests/ray_worlds/conftest.py). The benchmark's tests, each its
    own subprocess, go one by one.

    The groups then run longest first (LONG_GROUPS, then the rest by test count, as
    xdist would order them): a worker takes the next group when it runs short, so the
    short groups fill in around the long ones and the workers finish together. In
    collection order a minute-long valgrind test came last, on one worker, while the
    others idled."""
    if not config.pluginmanager.hasplugin("xdist"):
        return
    groups = {item.nodeid: group_of(item.nodeid) for item in items}
    sizes = Counter(groups.values())
    first: dict[str, int] = {}
    for index, item in enumerate(items):
        first.setdefault(groups[item.nodeid], index)
    rank = {group: index for index, group in enumerate(LONG_GROUPS)}

    def order(item: pytest.Item) -> tuple[int, int, int]:
        group = groups[item.nodeid]
        return rank.get(group, len(rank)), -sizes[group], first[group]

    items.sort(key=order)  # stable: a group's tests keep their order
    for item in items:
        item.add_marker(pytest.mark.xdist_group(groups[item.nodeid]))


def group_of(nodeid: str) -> str:
    """The xdist group of a test: its module, "ray", or itself in a SPLIT_MODULES module."""
    module = nodeid.split("::", 1)[0]
    if module in SPLIT_MODULES:
        return nodeid
    return "ray" if module.startswith("tests/ray_worlds/") else module


SPLIT_MODULES = {"tests/cli/test_bench.py"}  # no module-scoped fixtures: tests go alone

# The longest groups, longest first (idle 2-core machine, seconds of wall time): run
# the suite with --cpu-log=FILE to see each test's wall and CPU time and find them.
# tests/test_suite_order.py checks that each still names a test module or test.
LONG_GROUPS = [
    "tests/cli/test_bench.py::test_quick_instruction_count_is_a_plausible_per_delivery_figure",
    "tests/cpp/test_cpp.py",  # one C++ build, then its programs: ~45 s
    "ray",  # one local Ray's start, then its tests: ~40 s
    "tests/cli/test_bench.py::test_against_builds_another_commit_and_runs_it_side_by_side",
    "tests/core/test_realism_doc.py",  # validate-ns3 --quick builds two ns-3 programs
    "tests/browser/test_panel.py",
    "tests/test_recipes.py",
    "tests/cli/test_bench_swarm.py",
    "tests/test_readme.py",
    "tests/tools/test_memtrace.py",
    "tests/cli/test_bench_worlds.py",
    "tests/cli/test_bench_panel.py",
    "tests/reliability/test_fuzz_volume.py",
    "tests/server/test_fleet.py",
    "tests/cli/test_cli.py",
    "tests/cli/test_swarm_doc.py",
    "tests/cli/test_plot_swarm.py",
    "tests/bridge/test_docs.py",
]


@pytest.fixture
async def sim() -> AsyncIterator[Sim]:
    async with running() as s:
        yield s


def cpu_seconds() -> float:
    """CPU time of this process and of its children it has waited for."""
    own = resource.getrusage(resource.RUSAGE_SELF)
    children = resource.getrusage(resource.RUSAGE_CHILDREN)
    return own.ru_utime + own.ru_stime + children.ru_utime + children.ru_stime


def pytest_addoption(parser: pytest.Parser) -> None:
    parser.addoption(
        "--cpu-log",
        metavar="FILE",
        help="append one JSON line per test to FILE: its wall time and CPU time",
    )


@pytest.hookimpl(hookwrapper=True)
def pytest_runtest_protocol(item: pytest.Item) -> Generator[None, None, None]:
    """With --cpu-log FILE, one JSON line per test (setup, call and teardown): its wall
    time and the CPU it and its reaped children used. CPU does not grow with the
    machine's load as wall time does, so this is how the suite's cost is compared
    across runs on a shared machine (and how LONG_GROUPS are found)."""
    cpu_log = item.config.getoption("cpu_log")
    if cpu_log is None:
        yield
        return
    start, cpu = time.perf_counter(), cpu_seconds()
    yield
    line = {
        "test": item.nodeid,
        "worker": os.environ.get("PYTEST_XDIST_WORKER", "master"),
        "end": round(time.time(), 3),
        "wall": round(time.perf_counter() - start, 3),
        "cpu": round(cpu_seconds() - cpu, 3),
    }
    with open(cpu_log, "a") as log:
        log.write(json.dumps(line) + "\n")
