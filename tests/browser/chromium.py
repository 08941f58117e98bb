"""Debian's Chromium for the browser tests, or a module-level skip saying how to get it."""

from __future__ import annotations

import os
import shutil

import pytest


def executable() -> str:
    """The Chromium to drive: ``COMMSERVER_CHROMIUM``, else ``chromium`` on PATH; when
    neither exists the importing test module is skipped with the way to install one."""
    path = os.environ.get("COMMSERVER_CHROMIUM") or shutil.which("chromium")
    if path is None:
        pytest.skip(
            "browser tests skipped: no Chromium found (apt-get install chromium, "
            "or set COMMSERVER_CHROMIUM to a Chromium executable)",
            allow_module_level=True,
        )
    return path
