from __future__ import annotations

import logging
from collections.abc import AsyncIterator, Iterator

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


def pytest_collection_modifyitems(config: pytest.Config, items: list[pytest.Item]) -> None:
    """Under xdist (scripts/test: ``-n 2 --dist loadgroup``) a module's tests stay on one
    worker, so its module-scoped servers start once; every Ray test shares one worker, so
    one local Ray starts (tests/ray_worlds/conftest.py). The benchmark's tests, each its
    own subprocess and minutes long under valgrind on a loaded machine, go one by one."""
    if not config.pluginmanager.hasplugin("xdist"):
        return
    for item in items:
        module = item.nodeid.split("::", 1)[0]
        group = "ray" if module.startswith("tests/ray_worlds/") else module
        if module in SPLIT_MODULES:
            group = item.nodeid
        item.add_marker(pytest.mark.xdist_group(group))


SPLIT_MODULES = {"tests/cli/test_bench.py"}  # no module-scoped fixtures: tests go alone


@pytest.fixture
async def sim() -> AsyncIterator[Sim]:
    async with running() as s:
        yield s
