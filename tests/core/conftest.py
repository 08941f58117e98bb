from __future__ import annotations

import pytest

from commserver.core import CommSystem


@pytest.fixture
def system() -> CommSystem:
    return CommSystem(seed=1234)
