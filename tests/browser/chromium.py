"""Debian's Chromium for the browser tests, or a module-level skip saying how to get it."""

from __future__ import annotations

import asyncio
import contextlib
import os
import shutil
from collections.abc import AsyncIterator
from typing import Any

import pytest

CLOSE_WAIT = 30.0  # seconds for Chromium and its driver to exit at the end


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


@contextlib.asynccontextmanager
async def launched(path: str) -> AsyncIterator[Any]:
    """Playwright driving the Chromium at ``path``, closed at the end within CLOSE_WAIT
    each: a loaded machine must not turn a slow browser exit into a hung suite."""
    from playwright.async_api import async_playwright  # the modules importorskip it

    driver = await async_playwright().start()
    browser = await driver.chromium.launch(executable_path=path, args=["--no-sandbox"])
    try:
        yield browser
    finally:
        with contextlib.suppress(TimeoutError):
            await asyncio.wait_for(browser.close(), CLOSE_WAIT)
        with contextlib.suppress(TimeoutError):
            await asyncio.wait_for(driver.stop(), CLOSE_WAIT)
