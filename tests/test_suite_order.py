"""tests/conftest.py's scheduling table names tests that exist: a renamed module or test
would silently lose its place at the front and could come last again."""

from __future__ import annotations

import re
from pathlib import Path

import pytest

from tests.conftest import LONG_GROUPS, SPLIT_MODULES, group_of

ROOT = Path(__file__).resolve().parents[1]


@pytest.mark.parametrize("group", LONG_GROUPS)
def test_each_long_group_names_a_module_or_a_test(group: str) -> None:
    if group == "ray":
        assert list((ROOT / "tests" / "ray_worlds").glob("test_*.py"))
        return
    module, _, test = group.partition("::")
    source = (ROOT / module).read_text()
    if test:
        assert module in SPLIT_MODULES, group  # a test is its own group only there
        assert re.search(rf"^(async )?def {test}\(", source, re.MULTILINE), group
    else:
        assert module not in SPLIT_MODULES, group


def test_groups_are_modules_ray_and_the_split_modules_tests() -> None:
    assert group_of("tests/core/test_x.py::test_a[1]") == "tests/core/test_x.py"
    assert group_of("tests/ray_worlds/test_cluster.py::test_a") == "ray"
    assert group_of("tests/cli/test_bench.py::test_a") == "tests/cli/test_bench.py::test_a"
