"""Issue 22 in a real Chromium (Debian's, driven by Playwright): the panel works from
its own origin with and without a control token, and a page served by a second local
HTTP server (another port: another origin) can neither change the radio nor read events.

Before the fix the foreign page's ``no-cors`` text/plain POST cut every link and its
WebSocket subscribed to the live stream.
"""

from __future__ import annotations

import asyncio
import contextlib
from collections.abc import AsyncIterator
from typing import Any

import pytest
import pytest_asyncio
from aiohttp import web

from tests.browser import chromium
from tests.server.harness import Sim, running

CHROMIUM = chromium.executable()
playwright = pytest.importorskip("playwright.async_api", reason="pip install playwright")

pytestmark = pytest.mark.asyncio(loop_scope="module")
PAGE_WAIT_MS = 20_000  # a loaded 2-core machine starts Chromium slowly
CLOSE_WAIT = 30.0
TOKEN = "browser-token"

# What a hostile page does: the CORS "simple" request of the issue (no preflight, the
# response unreadable but the op run), then the event stream.  It reports in window.seen.
EVIL_PAGE = """<!doctype html><title>evil</title><script>
window.seen = {post: null, opened: false, messages: [], closed: false};
const target = "127.0.0.1:%(port)d";
fetch("http://" + target + "/api/ops/shutdown_all_links", {
  method: "POST", mode: "no-cors", headers: {"Content-Type": "text/plain"}, body: "{}",
}).then(() => { window.seen.post = "sent"; }, (e) => { window.seen.post = String(e); });
const ws = new WebSocket("ws://" + target + "/api/events");
ws.onopen = () => { window.seen.opened = true; ws.send(JSON.stringify({type: "subscribe"})); };
ws.onmessage = (m) => window.seen.messages.push(String(m.data));
ws.onclose = () => { window.seen.closed = true; };
</script>"""


@pytest_asyncio.fixture(loop_scope="module", scope="module")
async def browser() -> AsyncIterator[Any]:
    async with chromium.launched(CHROMIUM) as launched:
        yield launched


@contextlib.asynccontextmanager
async def page_of(browser: Any) -> AsyncIterator[Any]:
    page = await browser.new_page()
    errors: list[str] = []
    page.on("pageerror", lambda error: errors.append(str(error)))
    try:
        yield page
    finally:
        with contextlib.suppress(TimeoutError):
            await asyncio.wait_for(page.close(), CLOSE_WAIT)
    assert errors == []


async def panel_runs_an_op(page: Any, sim: Sim) -> None:
    """The panel is live (its WebSocket subscribed) and an op it runs reaches the server."""
    await page.wait_for_function("window.commserverPanel.connected", timeout=PAGE_WAIT_MS)
    await page.evaluate("runOp('set_delay', {delay: 7})")
    panel = await sim.control(token=sim.server.config.control_token)
    assert (await panel.get_system())["delay"] == 7


async def test_the_panel_works_from_its_own_origin_without_a_token(browser: Any) -> None:
    async with running(http_port=0) as sim, page_of(browser) as page:
        await page.goto(f"http://127.0.0.1:{sim.server.ports['http']}/")
        await panel_runs_an_op(page, sim)


async def test_the_panel_takes_the_token_from_the_printed_url(browser: Any) -> None:
    async with running(http_port=0, control_token=TOKEN) as sim, page_of(browser) as page:
        await page.goto(f"http://127.0.0.1:{sim.server.ports['http']}/?token={TOKEN}")
        await panel_runs_an_op(page, sim)
        assert await page.evaluate("location.search") == ""  # out of the address bar


async def test_the_panel_asks_for_the_token(browser: Any) -> None:
    async with running(http_port=0, control_token=TOKEN) as sim, page_of(browser) as page:
        asked: list[str] = []

        async def answer(dialog: Any) -> None:
            asked.append(dialog.message)
            await dialog.accept(TOKEN)

        page.on("dialog", answer)
        await page.goto(f"http://localhost:{sim.server.ports['http']}/")
        await panel_runs_an_op(page, sim)
        assert asked == ["Control token for this commserver:"]


@pytest_asyncio.fixture(loop_scope="module")
async def evil_site() -> AsyncIterator[tuple[Sim, str]]:
    async with running(http_port=0) as sim:
        page = EVIL_PAGE % {"port": sim.server.ports["http"]}

        async def evil(_request: web.Request) -> web.Response:
            return web.Response(text=page, content_type="text/html")

        app = web.Application()
        app.router.add_get("/", evil)
        runner = web.AppRunner(app, access_log=None)
        await runner.setup()
        site = web.TCPSite(runner, "127.0.0.1", 0)
        await site.start()
        try:
            yield sim, f"http://127.0.0.1:{runner.addresses[0][1]}/"
        finally:
            await runner.cleanup()


async def test_a_foreign_page_can_neither_cut_the_links_nor_read_events(
    browser: Any, evil_site: tuple[Sim, str]
) -> None:
    sim, url = evil_site
    await sim.robot("a")
    async with page_of(browser) as page:
        await page.goto(url)
        await page.wait_for_function(
            "window.seen.post !== null && (window.seen.closed || window.seen.messages.length)",
            timeout=PAGE_WAIT_MS,
        )
        seen = await page.evaluate("window.seen")
    panel = await sim.control()
    assert (await panel.get_system())["link_enabled"] is True  # the POST changed nothing
    assert (seen["opened"], seen["messages"], seen["closed"]) == (False, [], True)
    assert not sim.server.events.subscribers
