from __future__ import annotations

import logging
from collections.abc import AsyncIterator, Iterator

import pytest
import structlog

from tests.server.harness import Sim, running

# In-process servers log through one stdlib logger: pytest captures its records per test
# and shows them only for a failing test ("Captured log"). Structlog's default printer
# bound each connection's logger to the sys.stdout of its moment, so a server thread that
# logged between tests (a disconnect) wrote onto the terminal. The NullHandler keeps
# logging's last-resort handler from printing a warning that falls between two tests.
SERVER_LOG = logging.getLogger("commserver.in-process")
SERVER_LOG.setLevel(logging.INFO)
SERVER_LOG.addHandler(logging.NullHandler())


def capture_server_logs() -> None:
    """Every structlog line of this process to SERVER_LOG, rendered as the console's."""
    structlog.configure(
        processors=[
            structlog.contextvars.merge_contextvars,
            structlog.processors.add_log_level,
            structlog.processors.TimeStamper(fmt="iso", utc=True),
            structlog.processors.format_exc_info,
            structlog.dev.ConsoleRenderer(colors=False),
        ],
        wrapper_class=structlog.make_filtering_bound_logger(logging.INFO),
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


@pytest.fixture
async def sim() -> AsyncIterator[Sim]:
    async with running() as s:
        yield s
