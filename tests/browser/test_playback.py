"""Trace playback in the panel: a recorded run, played in Chromium, shows at tick T what
the trace report's per-tick table says about T."""

from __future__ import annotations

from collections.abc import AsyncIterator
from pathlib import Path
from typing import Any

import pytest
import pytest_asyncio
from aiohttp import web

from commserver.server.playback import make_app
from commserver.trace.analysis import tables
from tests.browser import chromium
from tests.trace.runs import load, traced_run

CHROMIUM = chromium.executable()
playwright = pytest.importorskip("playwright.async_api", reason="pip install playwright")

pytestmark = pytest.mark.asyncio(loop_scope="module")
PAGE_WAIT_MS = 20_000
CLOSE_WAIT = 30.0


@pytest_asyncio.fixture(loop_scope="module", scope="module")
async def played(tmp_path_factory: pytest.TempPathFactory) -> AsyncIterator[tuple[str, Path]]:
    path = tmp_path_factory.mktemp("playback") / "run.trace"
    await traced_run(path, medium=False, ticks=10)
    runner = web.AppRunner(make_app(path), access_log=None)
    await runner.setup()
    site = web.TCPSite(runner, "127.0.0.1", 0)
    await site.start()
    yield f"http://127.0.0.1:{runner.addresses[0][1]}/", path
    await runner.cleanup()


@pytest_asyncio.fixture(loop_scope="module", scope="module")
async def page(played: tuple[str, Path]) -> AsyncIterator[Any]:
    errors: list[str] = []
    async with chromium.launched(CHROMIUM) as browser:
        page = await browser.new_page(viewport={"width": 1280, "height": 900})
        page.on("pageerror", lambda error: errors.append(str(error)))
        await page.goto(played[0])
        await page.wait_for_function(
            "window.commserverPanel.playback !== null", timeout=PAGE_WAIT_MS
        )
        yield page
    assert errors == []


async def shown_counters(page: Any) -> dict[str, int]:
    return {
        key: int(text.split()[-1])
        for key, text in await page.eval_on_selector_all(
            "#playback-counters span", "ss => ss.map(s => [s.dataset.counter, s.textContent])"
        )
    }


async def test_a_seek_shows_the_reports_counters_and_positions_of_that_tick(
    page: Any, played: tuple[str, Path]
) -> None:
    records = load(played[1])
    report = {row["tick"]: row for row in tables(records).ticks}
    ticks = await page.evaluate("window.commserverPanel.playback.ticks")
    frame_ticks = [r["tick"] for r in records if r["type"] == "tick"]
    assert ticks >= len(frame_ticks)
    for target in (frame_ticks[3], frame_ticks[7], frame_ticks[2]):  # back and forth
        index = (await page.evaluate("window.commserverPanel.playback.frameTicks")).index(target)
        await page.locator("#seek").fill(str(index))  # the seek bar, as a user drags it
        assert await page.evaluate("window.commserverPanel.tick") == target
        want = {
            k: report[target][k] for k in ("messages", "rejected", "copies", "delivered", "dropped")
        }
        assert await shown_counters(page) == want
        where = next(r for r in records if r["type"] == "tick" and r["tick"] == target)
        positions = await page.evaluate("window.commserverPanel.positions")
        assert {n: positions[n] for n in where["positions"]} == {
            n: list(p[:2]) for n, p in where["positions"].items()
        }


async def test_step_and_play_move_tick_by_tick(page: Any) -> None:
    await page.evaluate("window.commserverPanel.showFrame(0)")
    first = await page.evaluate("window.commserverPanel.tick")
    await page.click("#step")
    second = await page.evaluate("window.commserverPanel.tick")
    assert second > first
    await page.click("#step-back")
    assert await page.evaluate("window.commserverPanel.tick") == first
    await page.click("#play")
    await page.wait_for_function(f"window.commserverPanel.tick > {second}", timeout=PAGE_WAIT_MS)
    await page.click("#play")  # pause
    assert await page.text_content("#play") == "play"
