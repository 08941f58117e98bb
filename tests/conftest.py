from __future__ import annotations

from collections.abc import AsyncIterator

import pytest

from tests.server.harness import Sim, running


@pytest.fixture
async def sim() -> AsyncIterator[Sim]:
    async with running() as s:
        yield s
