"""The web panel in a real headless Chromium (Debian's), driven by Playwright.

Each check reads the page's own state (``window.commserverPanel``) and the server's,
and waits on a condition, never on a fixed sleep.
"""

from __future__ import annotations

import asyncio
import contextlib
from collections.abc import AsyncIterator
from typing import Any

import pytest
import pytest_asyncio

from commserver.client.control_client import ControlClient
from tests.browser import chromium
from tests.browser.scene import ROBOTS, Scene
from tests.server.harness import WAIT, running

CHROMIUM = chromium.executable()
playwright = pytest.importorskip("playwright.async_api", reason="pip install playwright")

pytestmark = pytest.mark.asyncio(loop_scope="module")
PAGE_WAIT_MS = 20_000  # a loaded 2-core machine starts Chromium and draws slowly
CLOSE_WAIT = 30.0  # seconds for Chromium and its driver to exit at the end


@pytest_asyncio.fixture(loop_scope="module", scope="module")
async def browser() -> AsyncIterator[Any]:
    async with chromium.launched(CHROMIUM) as launched:
        yield launched


@pytest_asyncio.fixture(loop_scope="module", scope="module")
async def scene(browser: Any) -> AsyncIterator[Scene]:
    # Depends on the browser so that it is torn down first: the ticking stops, then
    # the browser closes.
    async with running(http_port=0) as sim:
        scene = Scene(sim)
        await scene.start()
        yield scene
        await scene.stop()


@pytest_asyncio.fixture(loop_scope="module")
async def page(scene: Scene, browser: Any) -> AsyncIterator[Any]:
    scene.resume()
    page = await browser.new_page(viewport={"width": 1280, "height": 900})
    errors: list[str] = []
    page.on("pageerror", lambda error: errors.append(str(error)))
    await page.goto(f"http://127.0.0.1:{scene.sim.server.ports['http']}/")
    await page.wait_for_function(
        "window.commserverPanel.connected && window.commserverPanel.ticksSeen > 0",
        timeout=PAGE_WAIT_MS,
    )
    yield page
    with contextlib.suppress(TimeoutError):
        await asyncio.wait_for(page.close(), CLOSE_WAIT)
    assert errors == []  # no JavaScript error on the page


async def state(page: Any, expression: str) -> Any:
    return await page.evaluate(
        f"(() => {{ const s = window.commserverPanel; return {expression}; }})()"
    )


async def test_robots_are_drawn_where_the_environment_put_them(page: Any, scene: Scene) -> None:
    last = await scene.pause()
    await page.wait_for_function(f"window.commserverPanel.tick === {last}", timeout=PAGE_WAIT_MS)
    await page.evaluate(
        "new Promise((done) => requestAnimationFrame(() => requestAnimationFrame(done)))"
    )
    seen = await state(
        page,
        """{positions: s.positions, drawn: s.drawn(), view: s.view,
            size: [document.getElementById('map').width, document.getElementById('map').height],
            ink: Object.fromEntries(Object.entries(s.drawn()).map(([n, [x, y]]) =>
              [n, document.getElementById('map').getContext('2d')
                    .getImageData(Math.round(x), Math.round(y), 1, 1).data[3]]))}""",
    )
    assert {n: seen["positions"][n] for n in ROBOTS} == scene.history[last]
    width, height = seen["size"]
    view = seen["view"]
    for name, (x, y) in scene.history[last].items():
        sx, sy = seen["drawn"][name]
        assert (round(sx, 6), round(sy, 6)) == (
            round(x * view["scale"] + view["x"], 6),
            round(height - (y * view["scale"] + view["y"]), 6),
        )
        assert (0 <= sx <= width, 0 <= sy <= height) == (True, True)
        assert seen["ink"][name] > 0  # something was painted at that pixel
    assert "beacon" not in seen["drawn"]  # no position: listed, not drawn
    assert "beacon" in await page.text_content("#unplaced")


async def test_the_tick_counter_moves(page: Any, scene: Scene) -> None:
    first = int(await page.text_content("#tick"))
    await page.wait_for_function(
        f"Number(document.getElementById('tick').textContent) >= {first + 3}",
        timeout=PAGE_WAIT_MS,
    )
    rate = float(await page.text_content("#tick-rate"))
    assert rate > 0


async def until(check: Any) -> None:
    """Until ``check()`` is true; each try is an acknowledged control round trip."""

    async def loop() -> None:
        while not await check():
            pass

    await asyncio.wait_for(loop(), WAIT * 4)


async def test_toggling_a_receive_link_changes_get_robot(page: Any, scene: Scene) -> None:
    panel = await scene.sim.control()
    box = page.locator('[data-testid="recv-r3"]')
    await box.wait_for(timeout=PAGE_WAIT_MS)
    assert await box.is_checked()
    await box.click()

    async def off() -> bool:
        return not (await panel.get_robot("r3"))["receive_link"]

    await until(off)
    await page.locator('[data-testid="recv-r3"]').click()  # and back on

    async def on() -> bool:
        return bool((await panel.get_robot("r3"))["receive_link"])

    await until(on)


async def test_a_generated_form_sets_the_delay(page: Any, scene: Scene) -> None:
    form = page.locator('form[data-op="set_delay"]')
    await form.locator('input[name="delay"]').fill("3")
    await form.locator("button").click()
    panel = await scene.sim.control()

    async def set_() -> bool:
        return bool((await panel.get_system())["delay"] == 3)

    await until(set_)
    await page.wait_for_function(
        "document.querySelector('form[data-op=set_delay] output')"
        ".textContent.includes('\"delay\": 3')",
        timeout=PAGE_WAIT_MS,
    )
    await panel.set_delay(0)
    ops = await state(page, "s.ops.map((op) => op.name)")
    assert set(ops) == set(await panel.request("list_ops")) - {"subscribe", "unsubscribe"}


async def test_a_broadcast_shows_up_in_the_event_strip(page: Any, scene: Scene) -> None:
    await scene.sim.robots["beacon"].broadcast("hello, all")
    await page.wait_for_function(
        "[...document.querySelectorAll('#events li')].some((li) => "
        "li.textContent.includes('broadcast beacon'))",
        timeout=PAGE_WAIT_MS,
    )


async def test_the_page_asks_for_the_token_once(browser: Any) -> None:
    async with running(http_port=0, control_token="tok") as sim:
        await sim.robot("a")
        page = await browser.new_page()
        asked: list[str] = []

        async def answer(dialog: Any) -> None:
            asked.append(dialog.message)
            await dialog.accept("tok")

        page.on("dialog", answer)
        await page.goto(f"http://127.0.0.1:{sim.server.ports['http']}/")
        await page.wait_for_function("window.commserverPanel.connected", timeout=PAGE_WAIT_MS)
        await page.locator('[data-testid="recv-a"]').wait_for(timeout=PAGE_WAIT_MS)
        await page.close()
    assert len(asked) == 1


async def test_the_page_decodes_msgpack_like_msgpack_does(page: Any) -> None:
    import msgpack

    value = {
        "ints": [
            0,
            127,
            128,
            255,
            256,
            65535,
            65536,
            2**32 - 1,
            2**32,
            2**53,
            -1,
            -32,
            -33,
            -128,
            -129,
            -32768,
            -32769,
            -(2**31),
            -(2**31) - 1,
        ],
        "floats": [0.5, -1.25, 1e300, 3.141592653589793],
        "text": ["", "a" * 31, "b" * 32, "é" * 200, "c" * 70000],
        "nested": {"none": None, "yes": True, "no": False, "list": list(range(20))},
        "wide": {str(i): i for i in range(20)},
    }
    packed = list(msgpack.packb(value))
    decoded = await page.evaluate(
        "(bytes) => window.decodeMsgpack(new Uint8Array(bytes).buffer)", packed
    )
    assert decoded == value


# --- round 2 (issue 26) ---------------------------------------------------------------
FRESHEST_LOST_MARK = """() => new Promise((done) => {
  // The next frame after the panel's own draw: the marks it drew and their pixels.
  const look = () => {
    const s = window.commserverPanel;
    const marks = s.drawnMarks.filter(([reason, , , alpha]) => reason === 'lost' && alpha > 0.6);
    if (!marks.length) { requestAnimationFrame(look); return; }
    const [, x, y, alpha] = marks[0];
    const pixel = [...document.getElementById('map').getContext('2d')
      .getImageData(Math.round(x), Math.round(y), 1, 1).data];
    done({x, y, alpha, pixel, link: s.drawnMarks.length});
  };
  requestAnimationFrame(look);
})"""


async def test_lost_copies_are_marked_on_their_link(page: Any, scene: Scene) -> None:
    panel = await scene.sim.control()
    await page.evaluate("window.commserverPanel.marks = []; window.commserverPanel.marksSeen = {}")
    # r0 -> r1 is lossy from the start; every other link loses copies only from here.
    await page.evaluate(
        "() => { window.lostElsewhere = null; window.onPanelTick = (e) => {"
        " if (window.lostElsewhere === null && (e.copies || []).some((c) =>"
        " c.outcome === 'lost' && c.sender !== 'r0')) window.lostElsewhere = e.tick; }; }"
    )
    await panel.set_delivery_prob(50)
    since = scene.sim.server.core.tick
    try:
        await page.wait_for_function("window.lostElsewhere !== null", timeout=PAGE_WAIT_MS)
        first = await page.evaluate("window.lostElsewhere")
        # Two of eight robots send each tick at p=0.5: no lost copy for 12 ticks in a row
        # has probability 0.25**12 < 1e-7.
        assert first - since <= 12
        seen = await page.evaluate(FRESHEST_LOST_MARK)
        red, _green, blue, alpha = seen["pixel"]
        assert alpha > 0  # painted where the mark is said to be
        assert (red > 150, blue < 100) == (True, True)  # Okabe-Ito vermillion, #D55E00
    finally:
        await page.evaluate("window.onPanelTick = null")
        await panel.set_delivery_prob(None)


async def test_every_reason_has_its_own_style_in_one_legend(page: Any) -> None:
    from commserver.core.types import Reason

    copy_side = list(Reason)[list(Reason).index(Reason.RECEIVE_LINK_DOWN) :]
    styles = await page.evaluate("window.REASONS")
    wanted = {str(r) for r in copy_side} | {"system_link_down", "delivered"}
    assert wanted <= set(styles)
    pairs = [tuple(styles[r]) for r in wanted]
    assert len(set(pairs)) == len(pairs)  # colour and glyph: no two reasons alike
    legend = await page.eval_on_selector_all("#legend label", "ls => ls.map(l => l.dataset.reason)")
    assert set(legend) == set(styles)
    # Unticking a reason hides its marks on the map (and its bars in the chart).
    await page.locator('#legend label[data-reason="lost"] input').uncheck()
    assert await state(page, "s.hidden.has('lost')")
    await page.evaluate(
        "new Promise((done) => requestAnimationFrame(() => requestAnimationFrame(done)))"
    )
    assert not await state(page, "s.drawnMarks.some(([r]) => r === 'lost')")
    await page.locator('#legend label[data-reason="lost"] input').check()


async def test_the_event_strip_lists_every_robot_and_filters(page: Any, scene: Scene) -> None:
    await scene.pause()
    for name in ROBOTS:  # eight broadcasts in one tick: the old strip showed three
        await scene.sim.robots[name].broadcast("all at once")
    scene.resume()
    every = " && ".join(
        f"[...s.events].some((e) => e.kind === 'broadcast' && e.robots[0] === '{n}')"
        for n in ROBOTS
    )
    await page.wait_for_function(
        f"(() => {{ const s = window.commserverPanel; return {every}; }})()", timeout=PAGE_WAIT_MS
    )
    await page.fill("#event-robot", "r5")
    await page.select_option("#event-kind", "broadcast")
    lines = await page.eval_on_selector_all("#events li", "ls => ls.map(l => l.textContent)")
    assert lines
    assert all("broadcast r5" in line for line in lines)
    await page.fill("#event-robot", "")
    await page.select_option("#event-kind", "")


async def test_fit_uses_the_whole_canvas(page: Any, scene: Scene) -> None:
    last = await scene.pause()  # robots that stand still, so the fit is exact
    await page.wait_for_function(f"window.commserverPanel.tick === {last}", timeout=PAGE_WAIT_MS)
    await page.click("#fit")
    box = await state(
        page,
        """(() => { const d = Object.values(s.drawn()), m = document.getElementById('map');
          const xs = d.map((p) => p[0]), ys = d.map((p) => p[1]);
          return {x0: Math.min(...xs), x1: Math.max(...xs), y0: Math.min(...ys),
                  y1: Math.max(...ys), w: m.width, h: m.height}; })()""",
    )
    margin = 28
    assert (box["x0"] >= margin - 1, box["x1"] <= box["w"] - margin + 1) == (True, True)
    assert (box["y0"] >= margin - 1, box["y1"] <= box["h"] - margin + 1) == (True, True)
    # The tighter dimension is filled ...
    filled = max(
        (box["x1"] - box["x0"]) / (box["w"] - 2 * margin),
        (box["y1"] - box["y0"]) / (box["h"] - 2 * margin),
    )
    assert filled > 0.999
    # ... and the other is centred.
    assert abs((box["x0"] + box["x1"]) / 2 - box["w"] / 2) < box["w"] * 0.05


async def test_a_world_in_the_address_shows_that_world_only(browser: Any, scene: Scene) -> None:
    panel = await scene.sim.control()
    await panel.request("create_world", name="alpha")
    alpha = ["alpha-1", "alpha-2"]
    stack = contextlib.AsyncExitStack()
    for name in alpha:  # not the harness's robots: its step waits for its robots' ticks
        await stack.enter_async_context(scene.sim.server_robot(name, world="alpha"))
    page = await browser.new_page(viewport={"width": 1280, "height": 900})
    try:
        await page.goto(f"http://127.0.0.1:{scene.sim.server.ports['http']}/?world=alpha")
        await page.wait_for_function(
            "window.commserverPanel.connected && window.commserverPanel.robots.size > 0",
            timeout=PAGE_WAIT_MS,
        )
        assert sorted(await state(page, "[...s.robots.keys()]")) == alpha
        rows = await page.eval_on_selector_all(
            "#robots tbody tr", "rs => rs.map(r => r.dataset.robot)"
        )
        assert sorted(rows) == alpha
        assert await page.input_value("#world") == "alpha"
        assert "world=alpha" in page.url
        # An op run from this page changes alpha, not the default world.
        form = page.locator('form[data-op="set_delay"]')
        await form.locator('input[name="delay"]').fill("4")
        await form.locator("button").click()
        await page.wait_for_function(
            "document.querySelector('form[data-op=set_delay] output').textContent.includes('4')",
            timeout=PAGE_WAIT_MS,
        )
        in_alpha = ControlClient(port=scene.sim.server.ports["control"], world="alpha")
        async with in_alpha:
            assert (await in_alpha.get_system())["delay"] == 4
        assert (await panel.get_system())["delay"] == 0
    finally:
        with contextlib.suppress(TimeoutError):
            await asyncio.wait_for(page.close(), CLOSE_WAIT)
        await stack.aclose()


async def test_a_typed_radio_form_is_found_by_search_and_sets_one_parameter(
    page: Any, scene: Scene
) -> None:
    panel = await scene.sim.control()
    await page.fill("#op-search", "set_path_loss")
    form = page.locator('form[data-op="set_path_loss"]')
    assert await form.is_visible()
    assert not await page.locator('form[data-op="set_delay"]').is_visible()
    field = form.locator('input[name="param.exponent"]')
    assert await field.get_attribute("placeholder") == "2.5"  # the table's default
    # Its bounds as the parameter table words them (the same text its errors use).
    assert "accepts a number 0 to 20" in (await field.get_attribute("title") or "")
    await field.fill("3.5")
    await form.locator("button").click()
    try:

        async def set_() -> bool:
            return bool((await panel.request("get_path_loss")).get("exponent") == 3.5)

        await until(set_)
        # The System box lists it as a row of its radio table.
        await page.wait_for_function(
            "document.querySelector('#radio tr[data-param=\"path_loss.exponent\"]')"
            "?.cells[2].textContent === '3.5'",
            timeout=PAGE_WAIT_MS,
        )
    finally:
        await panel.request("set_path_loss", params={"exponent": None})
        await page.fill("#op-search", "")


async def test_the_inspector_shows_the_scope_a_link_op_set_and_edits_a_link(
    page: Any, scene: Scene
) -> None:
    panel = await scene.sim.control()
    last = await scene.pause()  # robots that stand still, to click on one
    try:
        await page.wait_for_function(
            f"window.commserverPanel.tick === {last}", timeout=PAGE_WAIT_MS
        )
        await panel.request(
            "set_link_path_loss", sender="r2", receiver="r3", params={"exponent": 3.0}
        )
        x, y = await state(page, "s.drawn().r2")
        box = await page.locator("#map").bounding_box()
        await page.mouse.click(box["x"] + x, box["y"] + y)
        await page.wait_for_function(
            "document.querySelector('#inspector h3')?.textContent === 'robot r2'",
            timeout=PAGE_WAIT_MS,
        )
        await page.click('#inspector a[data-link="r2>r3"]')
        row = "document.querySelector('#link-radio tr[data-param=\"path_loss.exponent\"]')"
        await page.wait_for_function(
            f"{row}?.cells[3].textContent === 'link' && {row}.cells[2].textContent === '3'",
            timeout=PAGE_WAIT_MS,
        )
        other = "document.querySelector('#link-radio tr[data-param=\"path_loss.ref_loss_db\"]')"
        assert await page.evaluate(f"{other}.cells[3].textContent") == "default"
        # Edit one parameter there: it is set at link scope, on this link only.
        await page.select_option("#link-edit select[name=op]", "set_link_reception")
        await page.select_option("#link-edit select[name=param]", "sensitivity_dbm")
        await page.fill("#link-edit input[name=value]", "-80")
        # The inspector re-renders once a second: what was chosen and typed must survive
        # it (a rebuilt editor reset to its first model and sent set_link_ramp instead).
        await page.evaluate("document.querySelector('#inspector p').dataset.old = '1'")
        await page.wait_for_function(
            "!document.querySelector('#inspector p[data-old]')", timeout=PAGE_WAIT_MS
        )
        await page.click("#link-edit button")
        sensitivity = (
            "document.querySelector('#link-radio tr[data-param=\"reception.sensitivity_dbm\"]')"
        )
        await page.wait_for_function(
            f"{sensitivity}?.cells[3].textContent === 'link'", timeout=PAGE_WAIT_MS
        )
        radio = await panel.request("get_link_radio", sender="r2", receiver="r3")
        assert radio["models"]["reception"]["sensitivity_dbm"] == {"value": -80.0, "source": "link"}
        back = await panel.request("get_link_radio", sender="r3", receiver="r2")
        assert back["models"]["reception"]["sensitivity_dbm"]["source"] == "default"
    finally:
        for model, name in (("path_loss", "exponent"), ("reception", "sensitivity_dbm")):
            await panel.request(
                f"set_link_{model}", sender="r2", receiver="r3", params={name: None}
            )
        scene.resume()


async def test_the_world_selector_puts_the_world_in_the_address(browser: Any, scene: Scene) -> None:
    panel = await scene.sim.control()
    if "beta" not in {w["name"] for w in (await panel.request("list_worlds"))["worlds"]}:
        await panel.request("create_world", name="beta")
    page = await browser.new_page()
    try:
        await page.goto(f"http://127.0.0.1:{scene.sim.server.ports['http']}/")
        await page.wait_for_function("window.commserverPanel.connected", timeout=PAGE_WAIT_MS)
        async with page.expect_navigation():
            await page.select_option("#world", "beta")
        await page.wait_for_function("window.commserverPanel.connected", timeout=PAGE_WAIT_MS)
        assert (await page.evaluate("location.search"), await state(page, "s.world")) == (
            "?world=beta",
            "beta",
        )
        assert await page.input_value("#world") == "beta"
    finally:
        with contextlib.suppress(TimeoutError):
            await asyncio.wait_for(page.close(), CLOSE_WAIT)


CORNER_PIXEL = """() => new Promise((done) =>
  requestAnimationFrame(() => requestAnimationFrame(() => done([...document
    .getElementById('map').getContext('2d').getImageData(3, 3, 1, 1).data]))))"""


async def test_the_coverage_overlay_is_the_closed_form_drawn_as_a_heat_map(
    page: Any, scene: Scene
) -> None:
    import math

    panel = await scene.sim.control()
    assert (await page.evaluate(CORNER_PIXEL))[3] == 0  # nothing drawn in the corner yet
    await panel.request(
        "set_path_loss", params={"kind": "log_distance", "exponent": 3.0, "ref_loss_db": 40.0}
    )
    try:
        await page.check("#show-coverage")
        await page.wait_for_function(
            "window.commserverPanel.coverage !== null", timeout=PAGE_WAIT_MS
        )
        grid = await state(page, "s.coverage")
        x0, y0, x1, y1 = grid["area"]
        ox, oy = grid["origin"]
        rows, cols = grid["rows"], grid["cols"]
        for col, row in ((0, 0), (cols // 2, rows // 3), (cols - 1, rows - 1)):
            x = x0 + (col + 0.5) * (x1 - x0) / cols
            y = y0 + (row + 0.5) * (y1 - y0) / rows
            d = max(math.hypot(x - ox, y - oy), 1.0)
            power = 20.0 - (40.0 + 30.0 * math.log10(d))  # default tx power 20 dBm
            assert abs(grid["rx_power_dbm"][row][col] - power) < 1e-3
        assert (await page.evaluate(CORNER_PIXEL))[3] > 0  # the heat map covers the view
        assert "log_distance" in await page.text_content("#coverage-note")
    finally:
        await page.uncheck("#show-coverage")
        await panel.request("set_path_loss", params={"kind": "off"})


async def test_a_link_losing_everything_is_coloured_from_link_stats(
    page: Any, scene: Scene
) -> None:
    panel = await scene.sim.control()
    await panel.request("set_robot_delivery_prob", robot1="r4", robot2="r5", prob=0)
    await panel.request("set_link_stats", enabled=True)
    try:
        # Two polls (2 s apart) see r4 -> r5's attempts grow with none delivered.
        # r2 -> r3 loses nothing: its ratio over the same polls is 1.
        await page.wait_for_function(
            "window.commserverPanel.linkRatio['r4\\u0000r5'] === 0 && "
            "window.commserverPanel.linkRatio['r2\\u0000r3'] === 1",
            timeout=PAGE_WAIT_MS,
        )
    finally:
        await panel.request("set_link_stats", enabled=False)
        await panel.request("set_robot_delivery_prob", robot1="r4", robot2="r5", prob=None)


async def test_the_drops_column_comes_from_the_server_and_survives_a_reload(
    page: Any, scene: Scene
) -> None:
    panel = await scene.sim.control()
    cell = "document.querySelector('#robots tr[data-robot=\"r0\"]')?.cells[9].textContent"
    assert await page.evaluate(cell) == "-"  # link_stats off: no count to show
    await panel.request("set_link_stats", enabled=True)
    try:
        await page.wait_for_function(f"Number({cell}) >= 3", timeout=PAGE_WAIT_MS)  # r0->r1
        before = int(await page.evaluate(cell))
        await page.reload()
        await page.wait_for_function(f"Number({cell}) > 0", timeout=PAGE_WAIT_MS)
        shown = int(await page.evaluate(cell))
        rows = (await panel.request("link_stats", query={"robot": "r0"}))["links"]
        now = sum(sum(r["dropped"].values()) for r in rows if r["sender"] == "r0")
        # The server's count, which only grows: not one started from zero at the reload.
        assert before <= shown <= now
    finally:
        await panel.request("set_link_stats", enabled=False)
