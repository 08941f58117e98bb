// The commserver web panel: plain JavaScript, no build step, no CDN.
// The server aggregates per tick (/api/events); this page only keeps the latest
// state and redraws the canvas at most once per animation frame.
"use strict";

// One legend for the map and the strip chart: every copy's outcome, a colour from the
// Okabe-Ito palette (colour-blind safe) and a glyph, so that reasons sharing a colour
// still differ in shape.  Reasons the server adds later get grey circles until listed.
const OI = { orange: "#E69F00", sky: "#56B4E9", green: "#009E73", yellow: "#F0E442",
  blue: "#0072B2", vermillion: "#D55E00", purple: "#CC79A7", black: "#000000" };
const REASONS = {
  delivered: [OI.green, "line"],
  lost: [OI.vermillion, "cross"], out_of_range: [OI.sky, "ring"],
  below_sensitivity: [OI.blue, "square"], radio_loss: [OI.orange, "triangle"],
  burst_loss: [OI.purple, "cross"], ramp_loss: [OI.yellow, "triangle"],
  blocked: [OI.black, "square"], receive_link_down: [OI.purple, "ring"],
  system_link_down: [OI.black, "cross"], half_duplex: [OI.orange, "ring"],
  collision: [OI.vermillion, "square"], rx_overload: [OI.blue, "triangle"],
  queue_full: [OI.yellow, "square"], removed: [OI.sky, "cross"],
  slow_consumer: [OI.green, "triangle"], expired: [OI.green, "square"],
};
const reasonStyle = (reason) => REASONS[reason] || ["#999999", "ring"];
const HISTORY = 120;       // ticks in the strip chart
const MAX_TABLE_ROWS = 200; // robots listed at once (filter to find others)
const MAX_EVENTS = 5000;    // events kept in the page (paged, filtered)
const EVENTS_PAGE = 80;     // lines in the event strip at once
const FLASH_MS = 700;
const MARK_MS = 1500;       // a drop mark fades over this long
const DETAIL_SAMPLE = 500;  // per-copy records a tick brings (a uniform sample beyond)
const DETAIL_ROBOTS = 200;
const LINK_STATS_TOP = 2000; // links link_stats is polled for (the most dropping first)  // drop marks start on up to this many robots (detail costs)

const WORLD = new URL(location.href).searchParams.get("world") || "default";

const state = {
  world: WORLD, tick: null, tickRate: 0, robots: new Map(), positions: {}, links: new Map(),
  // out_of_range is hidden at first: every distant pair has it, every tick.
  flashes: [], marks: [], marksSeen: {}, drawnMarks: [], hidden: new Set(["out_of_range"]), history: [],
  events: [], eventsTotal: 0, eventPage: 0, system: {}, ops: [], worlds: [], linkRatio: {},
  view: { scale: 1, x: 0, y: 0, fitted: false }, connected: false, ticksSeen: 0, robotDrops: null,
};
window.commserverPanel = state;
window.REASONS = REASONS;

// --- HTTP with the control token (asked once, kept for the session) -------------
function token() { return sessionStorage.getItem("commserver-token"); }

// The URL `commserver serve` prints when it made a token up carries it as ?token=:
// kept for the session like a typed one, and taken out of the address bar and history.
(function tokenFromAddress() {
  const url = new URL(location.href);
  const given = url.searchParams.get("token");
  if (given === null) return;
  sessionStorage.setItem("commserver-token", given);
  url.searchParams.delete("token");
  history.replaceState(null, "", url.pathname + url.search + url.hash);
})();

// Every request names the chosen world (the server's default when none is given).
const inWorld = (path) => path + (path.includes("?") ? "&" : "?") + "world=" + encodeURIComponent(WORLD);

async function api(path, body) {
  for (let attempt = 0; attempt < 2; attempt++) {
    const headers = { "Content-Type": "application/json" };
    if (token()) headers.Authorization = "Bearer " + token();
    const response = await fetch(inWorld(path), body === undefined
      ? { headers } : { method: "POST", headers, body: JSON.stringify(body) });
    const data = await response.json();
    if (response.status === 401 && attempt === 0) {
      const given = window.prompt("Control token for this commserver:");
      if (given === null) throw new Error("a control token is required");
      sessionStorage.setItem("commserver-token", given);
      continue;
    }
    if (!response.ok) throw Object.assign(new Error(data.error.message), { code: data.error.code });
    return data;
  }
}

const runOp = async (op, args) => (await api("/api/ops/" + op, args || {})).result;

// --- msgpack: the events come as binary msgpack (the server packs it ~20x faster) ----
function decodeMsgpack(buffer) {
  const view = new DataView(buffer), bytes = new Uint8Array(buffer), text = new TextDecoder();
  let at = 0;
  const str = (n) => { const s = text.decode(bytes.subarray(at, at + n)); at += n; return s; };
  const array = (n) => { const out = new Array(n); for (let i = 0; i < n; i++) out[i] = read(); return out; };
  const map = (n) => { const out = {}; for (let i = 0; i < n; i++) { const k = read(); out[k] = read(); } return out; };
  const bin = (n) => { const b = bytes.slice(at, at + n); at += n; return b; };
  const u8 = () => view.getUint8(at++);
  const u16 = () => { const v = view.getUint16(at); at += 2; return v; };
  const u32 = () => { const v = view.getUint32(at); at += 4; return v; };
  function read() {
    const b = u8();
    if (b <= 0x7f) return b;
    if (b >= 0xe0) return b - 0x100;
    if ((b & 0xf0) === 0x80) return map(b & 0x0f);
    if ((b & 0xf0) === 0x90) return array(b & 0x0f);
    if ((b & 0xe0) === 0xa0) return str(b & 0x1f);
    let v;
    switch (b) {
      case 0xc0: return null;
      case 0xc2: return false;
      case 0xc3: return true;
      case 0xc4: return bin(u8());
      case 0xc5: return bin(u16());
      case 0xc6: return bin(u32());
      case 0xca: v = view.getFloat32(at); at += 4; return v;
      case 0xcb: v = view.getFloat64(at); at += 8; return v;
      case 0xcc: return u8();
      case 0xcd: return u16();
      case 0xce: return u32();
      case 0xcf: v = Number(view.getBigUint64(at)); at += 8; return v;
      case 0xd0: v = view.getInt8(at); at += 1; return v;
      case 0xd1: v = view.getInt16(at); at += 2; return v;
      case 0xd2: v = view.getInt32(at); at += 4; return v;
      case 0xd3: v = Number(view.getBigInt64(at)); at += 8; return v;
      case 0xd9: return str(u8());
      case 0xda: return str(u16());
      case 0xdb: return str(u32());
      case 0xdc: return array(u16());
      case 0xdd: return array(u32());
      case 0xde: return map(u16());
      case 0xdf: return map(u32());
      default: throw new Error("msgpack: unsupported byte 0x" + b.toString(16));
    }
  }
  return read();
}
window.decodeMsgpack = decodeMsgpack;

// --- the live stream -------------------------------------------------------------
let socket = null;
function connect() {
  const scheme = location.protocol === "https:" ? "wss://" : "ws://";
  const ws = new WebSocket(scheme + location.host + inWorld("/api/events"));
  socket = ws;
  ws.binaryType = "arraybuffer";
  // detail: every copy's fate (a uniform sample of DETAIL_SAMPLE a tick), for the
  // drop marks and the inspector; links: per-link counts of every copy.
  ws.onopen = () => ws.send(JSON.stringify({ type: "subscribe", token: token(), links: true,
    detail: document.getElementById("show-detail").checked, sample: DETAIL_SAMPLE,
    format: "msgpack" }));
  ws.onmessage = (message) => {
    const frame = typeof message.data === "string" ? JSON.parse(message.data) : decodeMsgpack(message.data);
    if (frame.type === "subscribed") setStatus(true);
    else if (frame.type === "event") onEvent(frame.event);
    else if (frame.type === "error") addEvent("error", [], frame.code + ": " + frame.message);
  };
  ws.onclose = () => {
    setStatus(false);
    if (socket === ws) setTimeout(connect, 1000);
  };
}

function resubscribe() {
  // Options are fixed at subscribe: a new socket with the new ones.
  const old = socket;
  socket = null;
  if (old) old.close();
  connect();
}

function setStatus(live) {
  state.connected = live;
  const status = document.getElementById("status");
  status.textContent = live ? "live" : "reconnecting";
  status.className = "status " + (live ? "live" : "down");
}

function onEvent(event) {
  if (event.kind === "tick") onTick(event);
  else if (event.kind === "control") {
    const names = Object.entries(event.args || {}).filter(([k]) => /^(name|robot\d?|sender|receiver)$/.test(k))
      .map(([, v]) => String(v));
    addEvent("control", names, `t${event.tick} ${event.op} ${JSON.stringify(event.args)} (${event.via})`);
    scheduleRefresh();
  } else if (event.kind === "robot") {
    addEvent("robot", [event.name], `t${event.tick} ${event.name} ${event.event}`);
    scheduleRefresh();
  } else if (event.kind === "unsubscribed") addEvent("error", [], "dropped: " + event.reason);
}

function onTick(event) {
  state.tick = event.tick;
  state.tickRate = event.tick_rate;
  state.ticksSeen += 1;
  if (event.positions) state.positions = event.positions;
  for (const link of state.links.values()) { link.d *= 0.8; link.x *= 0.8; }
  for (const [sender, receiver, delivered, dropped] of event.links || []) {
    const key = sender + "\u0000" + receiver;
    const link = state.links.get(key) || { sender, receiver, d: 0, x: 0 };
    link.d += delivered; link.x += dropped;
    state.links.set(key, link);
  }
  for (const [key, link] of state.links) if (link.d + link.x < 0.05) state.links.delete(key);
  const now = performance.now();
  for (const [sender, kind, to, accepted] of event.messages || []) {
    if (accepted) state.flashes.push({ sender, kind, to, until: now + FLASH_MS });
  }
  onCopies(event, now);
  // Every message the tick lists (the server keeps a uniform sample of its messages
  // when there are more), so no robot is favoured; the strip filters and pages them.
  for (const [sender, kind, to, accepted] of event.messages || []) {
    const text = `t${event.tick} ${kind} ${sender}${kind === "broadcast" ? "" : " -> " + to}` +
      (accepted ? "" : " (rejected)");
    addEvent(kind, kind === "p2p" ? [sender, to] : [sender], text, false);
  }
  if ((event.messages_total || 0) > (event.messages || []).length) {
    addEvent("sampled", [], `t${event.tick} ${event.messages.length} of ${event.messages_total} messages listed (a uniform sample)`, false);
  }
  renderEventsSoon();
  state.history.push({ tick: event.tick, delivered: event.delivered, dropped: event.dropped });
  if (state.history.length > HISTORY) state.history.shift();
  document.getElementById("tick").textContent = event.tick;
  document.getElementById("tick-rate").textContent = event.tick_rate.toFixed(1);
  if (window.onPanelTick) window.onPanelTick(event);
  dirty = true;
}

function onCopies(event, now) {
  // Each dropped copy of the sample becomes a mark on its link, in its reason's style.
  for (const copy of event.copies || []) {
    const key = copy.sender + "\u0000" + copy.receiver;
    const recent = state.recent.get(key) || [];
    recent.push({ tick: event.tick, ...copy });
    if (recent.length > 20) recent.shift();
    state.recent.set(key, recent);
    // A link is drawn while copies on it are delivered or lost for a reason other than
    // distance: with every copy followed, each out-of-range pair has "links" too.
    if (copy.outcome !== "out_of_range") {
      const link = state.links.get(key);
      if (link) link.seen = event.tick;
    }
    if (copy.outcome === "delivered") continue;
    state.marksSeen[copy.outcome] = (state.marksSeen[copy.outcome] || 0) + 1;
    if (state.marks.length < 4000) {
      state.marks.push({ sender: copy.sender, receiver: copy.receiver, reason: copy.outcome,
        along: 0.45 + 0.4 * ((copy.seq * 0.618034) % 1), until: now + MARK_MS });
    }
  }
}
state.recent = new Map();

// --- the event strip: everything kept, filtered by robot and kind, paged ------------
function addEvent(kind, robots, text, render = true) {
  state.events.unshift({ kind, robots, text });
  state.eventsTotal += 1;
  if (state.events.length > MAX_EVENTS) state.events.length = MAX_EVENTS;
  if (render) renderEventsSoon();
}

let eventsTimer = null;
function renderEventsSoon() {
  if (!eventsTimer) eventsTimer = setTimeout(() => { eventsTimer = null; renderEvents(); }, 200);
}

function eventFilter() {
  const robot = document.getElementById("event-robot").value.trim();
  const kind = document.getElementById("event-kind").value;
  return (e) => (!kind || e.kind === kind) && (!robot || e.robots.includes(robot));
}

function renderEvents() {
  const shown = state.events.filter(eventFilter());
  const pages = Math.max(1, Math.ceil(shown.length / EVENTS_PAGE));
  state.eventPage = Math.min(state.eventPage, pages - 1);
  const page = shown.slice(state.eventPage * EVENTS_PAGE, (state.eventPage + 1) * EVENTS_PAGE);
  document.getElementById("events").replaceChildren(...page.map((e) => {
    const item = document.createElement("li");
    item.className = e.kind;
    item.dataset.kind = e.kind;
    item.textContent = e.text;
    return item;
  }));
  document.getElementById("events-shown").textContent =
    `${shown.length} of ${state.events.length} · page ${state.eventPage + 1}/${pages}`;
}

// --- the map -----------------------------------------------------------------------
const map = document.getElementById("map");
const ctx = map.getContext("2d");
let dirty = true;
const MARGIN = 28; // canvas pixels kept free around the fitted robots (and their rings)

function toScreen(x, y) {
  const v = state.view;
  return [x * v.scale + v.x, map.height - (y * v.scale + v.y)];
}

function fit() {
  // The robots' bounding box (with their range rings when shown), scaled to the whole
  // canvas less MARGIN on every side, and centred.
  const rings = document.getElementById("show-ranges").checked;
  const boxes = Object.entries(state.positions).map(([name, [x, y]]) => {
    const robot = state.robots.get(name);
    const r = rings && robot && robot.effective_range != null ? robot.effective_range : 0;
    return [x - r, x + r, y - r, y + r];
  });
  if (!boxes.length) return;
  const x0 = Math.min(...boxes.map((b) => b[0])), x1 = Math.max(...boxes.map((b) => b[1]));
  const y0 = Math.min(...boxes.map((b) => b[2])), y1 = Math.max(...boxes.map((b) => b[3]));
  const w = Math.max(map.width - 2 * MARGIN, 1), h = Math.max(map.height - 2 * MARGIN, 1);
  const scale = Math.min(w / Math.max(x1 - x0, 1e-9), h / Math.max(y1 - y0, 1e-9));
  const sane = Number.isFinite(scale) && scale > 0 ? Math.min(scale, 1e6) : 1;
  state.view = {
    scale: sane, fitted: true, auto: true,
    x: MARGIN + (w - (x1 - x0) * sane) / 2 - x0 * sane,
    y: MARGIN + (h - (y1 - y0) * sane) / 2 - y0 * sane,
  };
  dirty = true;
}

function drawn() {
  // Where each robot with a position is drawn, in canvas pixels (read back by tests).
  const out = {};
  for (const [name, [x, y]] of Object.entries(state.positions)) out[name] = toScreen(x, y);
  return out;
}
state.drawn = drawn;

function draw() {
  requestAnimationFrame(draw);
  const now = performance.now();
  state.flashes = state.flashes.filter((f) => f.until > now);
  state.marks = state.marks.filter((m) => m.until > now);
  if (!dirty && !state.flashes.length && !state.marks.length) return;
  dirty = false;
  if (map.width !== map.clientWidth || map.height !== map.clientHeight) {
    map.width = map.clientWidth; map.height = map.clientHeight;
    if (state.view.auto) state.view.fitted = false;
  }
  if (!state.view.fitted) fit();
  ctx.clearRect(0, 0, map.width, map.height);
  if (window.drawOverlay) window.drawOverlay(ctx, toScreen);
  const at = drawn();
  if (document.getElementById("show-links").checked) drawLinks(at);
  if (document.getElementById("show-ranges").checked) drawRanges(at);
  drawFlashes(at, now);
  drawMarks(at, now);
  const names = document.getElementById("show-names").checked;
  for (const [name, [x, y]] of Object.entries(at)) {
    const robot = state.robots.get(name);
    ctx.fillStyle = robot && !robot.connected ? "#aaa" : "#1f2a36";
    ctx.fillRect(x - 2.5, y - 2.5, 5, 5);
    if (name === state.selected) { ctx.strokeStyle = "#000"; ctx.lineWidth = 1.5; ctx.strokeRect(x - 5, y - 5, 10, 10); }
    if (names) { ctx.fillStyle = "#1f2a36"; ctx.fillText(name, x + 4, y - 4); }
  }
  document.getElementById("robot-count").textContent = state.robots.size;
}

function ratioColour(ratio, alpha) {
  // Okabe-Ito vermillion (nothing delivered) to blue (everything): no red/green pair.
  const mix = (a, b) => Math.round(a + (b - a) * ratio);
  return `rgba(${mix(0xd5, 0x00)}, ${mix(0x5e, 0x72)}, ${mix(0x00, 0xb2)}, ${alpha})`;
}

function linkRatio(link) {
  // link_stats (when on) over the last poll, else the decaying per-tick counts.
  const polled = state.linkRatio[link.sender + "\u0000" + link.receiver];
  return polled !== undefined ? polled : link.d / (link.d + link.x);
}

function drawLinks(at) {
  ctx.lineWidth = 1.5;
  for (const link of state.links.values()) {
    const a = at[link.sender], b = at[link.receiver];
    if (!a || !b) continue;
    const inRange = link.d >= 0.05 || (link.seen !== undefined && state.tick - link.seen < 20);
    if (!inRange) continue;
    ctx.strokeStyle = ratioColour(linkRatio(link), 0.45);
    ctx.beginPath(); ctx.moveTo(a[0], a[1]); ctx.lineTo(b[0], b[1]); ctx.stroke();
  }
}

function drawRanges(at) {
  ctx.strokeStyle = "rgba(0, 114, 178, 0.25)";
  ctx.lineWidth = 1;
  for (const [name, [x, y]] of Object.entries(at)) {
    const robot = state.robots.get(name);
    if (!robot || robot.effective_range == null) continue;
    ctx.beginPath(); ctx.arc(x, y, robot.effective_range * state.view.scale, 0, 2 * Math.PI); ctx.stroke();
  }
}

function groupColour(group) {
  let hash = 0;
  for (const c of group) hash = (hash * 31 + c.charCodeAt(0)) % 360;
  return `hsl(${hash}, 70%, 50%)`;
}

function drawFlashes(at, now) {
  ctx.lineWidth = 2;
  for (const flash of state.flashes) {
    const a = at[flash.sender];
    if (!a) continue;
    const age = 1 - (flash.until - now) / FLASH_MS;
    if (flash.kind === "p2p" && at[flash.to]) {
      ctx.strokeStyle = `rgba(86, 180, 233, ${0.8 * (1 - age)})`;
      ctx.beginPath(); ctx.moveTo(a[0], a[1]); ctx.lineTo(at[flash.to][0], at[flash.to][1]); ctx.stroke();
    } else if (flash.kind !== "p2p") {
      ctx.strokeStyle = flash.kind === "broadcast" ? `rgba(230, 159, 0, ${1 - age})` : groupColour(flash.to);
      ctx.beginPath(); ctx.arc(a[0], a[1], 6 + 24 * age, 0, 2 * Math.PI); ctx.stroke();
    }
  }
}

function glyph(c, shape, x, y, r) {
  c.beginPath();
  if (shape === "cross") {
    c.moveTo(x - r, y - r); c.lineTo(x + r, y + r); c.moveTo(x + r, y - r); c.lineTo(x - r, y + r); c.stroke();
  } else if (shape === "ring") {
    c.arc(x, y, r, 0, 2 * Math.PI); c.stroke();
  } else if (shape === "square") {
    c.fillRect(x - r, y - r, 2 * r, 2 * r);
  } else if (shape === "triangle") {
    c.moveTo(x, y - r); c.lineTo(x + r, y + r); c.lineTo(x - r, y + r); c.closePath(); c.fill();
  } else {
    c.fillRect(x - r, y - 1, 2 * r, 2);
  }
}

function drawMarks(at, now) {
  // A dropped copy: its reason's glyph on its link, fading like a delivery flash.
  state.drawnMarks = [];
  ctx.lineWidth = 2;
  for (const mark of state.marks) {
    if (state.hidden.has(mark.reason)) continue;
    const a = at[mark.sender], b = at[mark.receiver];
    if (!a || !b) continue;
    const [colour, shape] = reasonStyle(mark.reason);
    const x = a[0] + (b[0] - a[0]) * mark.along, y = a[1] + (b[1] - a[1]) * mark.along;
    ctx.globalAlpha = Math.max(0.15, (mark.until - now) / MARK_MS);
    ctx.strokeStyle = colour; ctx.fillStyle = colour;
    glyph(ctx, shape, x, y, 4);
    state.drawnMarks.push([mark.reason, x, y, ctx.globalAlpha]);
  }
  ctx.globalAlpha = 1;
}

let drag = null;
map.addEventListener("mousedown", (e) => { drag = [e.offsetX, e.offsetY, e.offsetX, e.offsetY]; });
window.addEventListener("mouseup", (e) => {
  if (drag && Math.abs(e.offsetX - drag[2]) + Math.abs(e.offsetY - drag[3]) < 4 && e.target === map) {
    if (window.onMapClick) window.onMapClick(e.offsetX, e.offsetY);
  }
  drag = null;
});
map.addEventListener("mousemove", (e) => {
  if (drag) {
    state.view.x += e.offsetX - drag[0]; state.view.y -= e.offsetY - drag[1];
    if (e.offsetX !== drag[0] || e.offsetY !== drag[1]) state.view.auto = false;
    drag[0] = e.offsetX; drag[1] = e.offsetY; dirty = true;
  }
  hover(e.offsetX, e.offsetY);
});
map.addEventListener("wheel", (e) => {
  e.preventDefault();
  const factor = e.deltaY < 0 ? 1.2 : 1 / 1.2, v = state.view, py = map.height - e.offsetY;
  v.x = e.offsetX - (e.offsetX - v.x) * factor; v.y = py - (py - v.y) * factor; v.scale *= factor;
  v.auto = false;
  dirty = true;
}, { passive: false });
document.getElementById("fit").onclick = fit;
for (const id of ["show-ranges", "show-links", "show-names"]) {
  document.getElementById(id).onchange = () => { dirty = true; };
}
document.getElementById("show-detail").onchange = resubscribe;

function nearestRobot(x, y, within = 8) {
  let best = null, bestDistance = within * within;
  for (const [name, [sx, sy]] of Object.entries(drawn())) {
    const d = (sx - x) ** 2 + (sy - y) ** 2;
    if (d < bestDistance) { best = name; bestDistance = d; }
  }
  return best;
}
state.nearestRobot = nearestRobot;

function hover(x, y) {
  const box = document.getElementById("hover");
  const best = nearestRobot(x, y);
  box.hidden = best === null;
  if (best !== null) {
    box.textContent = best;
    box.style.left = x + 12 + "px"; box.style.top = y + 30 + "px";
  }
}

// --- the legend (map and strip chart) and the strip chart ----------------------------
function legendSwatch(reason) {
  const [colour, shape] = reasonStyle(reason);
  const swatch = document.createElement("canvas");
  swatch.width = 12; swatch.height = 12;
  const c = swatch.getContext("2d");
  c.strokeStyle = colour; c.fillStyle = colour; c.lineWidth = 2;
  glyph(c, shape, 6, 6, 4);
  return swatch;
}

function renderLegend() {
  const legend = document.getElementById("legend");
  legend.replaceChildren(...Object.keys(REASONS).map((reason) => {
    const label = document.createElement("label");
    label.dataset.reason = reason;
    const box = document.createElement("input");
    box.type = "checkbox"; box.checked = !state.hidden.has(reason);
    box.onchange = () => {
      if (box.checked) state.hidden.delete(reason); else state.hidden.add(reason);
      dirty = true; drawChart();
    };
    const count = document.createElement("b");
    label.append(box, legendSwatch(reason), reason, count);
    return label;
  }));
}

function updateLegendCounts() {
  // Which reasons this page has seen, in the legend (the others are dimmed).
  const seen = new Set(["delivered"]);
  for (const row of state.history) for (const reason of Object.keys(row.dropped)) seen.add(reason);
  for (const label of document.querySelectorAll("#legend label")) {
    label.classList.toggle("unseen", !seen.has(label.dataset.reason));
  }
}

function drawChart() {
  const chart = document.getElementById("chart"), c = chart.getContext("2d");
  chart.width = chart.clientWidth;
  c.clearRect(0, 0, chart.width, chart.height);
  const rows = state.history;
  const parts = (r) => [["delivered", r.delivered], ...Object.entries(r.dropped)]
    .filter(([reason]) => !state.hidden.has(reason));
  const total = (r) => parts(r).reduce((a, [, n]) => a + n, 0);
  const top = Math.max(1, ...rows.map(total)), w = chart.width / HISTORY;
  rows.forEach((row, i) => {
    let y = chart.height;
    for (const [reason, n] of parts(row)) {
      const h = (n / top) * (chart.height - 10);
      c.fillStyle = reasonStyle(reason)[0];
      c.fillRect(i * w, y - h, Math.max(w - 1, 1), h);
      y -= h;
    }
  });
  c.fillStyle = "#333"; c.fillText(String(top), 2, 10);
  updateLegendCounts();
}
setInterval(drawChart, 250);

// --- robots, system, worlds, op forms ------------------------------------------------
let refreshTimer = null;
function scheduleRefresh() {
  if (!refreshTimer) refreshTimer = setTimeout(() => { refreshTimer = null; refresh(); }, 150);
}

async function refresh() {
  if (state.playback) return; // a recording: the frames carry the robots
  try {
    const [robots, system] = await Promise.all([api("/api/robots"), api("/api/system")]);
    state.robots = new Map(robots.robots.map((r) => [r.name, r]));
    for (const r of robots.robots) if (r.position) state.positions[r.name] = r.position;
    state.system = system.result;
    await pollLinkStats().catch((error) => addEvent("error", [], "link_stats: " + error.message));
    renderSystem();
    renderRobots();
    dirty = true;
  } catch (error) { addEvent("error", [], String(error.message)); }
}
setInterval(refresh, 2000);

let lastLinkStats = new Map();
async function pollLinkStats() {
  // With link_stats on, each link's delivery ratio over the last poll colours it.
  const answer = await runOp("link_stats", { query: { top: LINK_STATS_TOP } });
  if (!answer.enabled) { state.linkRatio = {}; state.robotDrops = null; return; }
  // Each robot's dropped sends, summed over its links (the top links by drops: every
  // link that dropped anything, up to LINK_STATS_TOP of them).
  state.robotDrops = {};
  for (const link of answer.links) {
    const n = Object.values(link.dropped).reduce((a, b) => a + b, 0);
    state.robotDrops[link.sender] = (state.robotDrops[link.sender] || 0) + n;
  }
  const now = new Map(answer.links.map((l) => [l.sender + "\u0000" + l.receiver, l]));
  const ratio = {};
  for (const [key, link] of now) {
    const before = lastLinkStats.get(key) || { attempts: 0, delivered: 0 };
    const attempts = link.attempts - before.attempts;
    if (attempts > 0) ratio[key] = (link.delivered - before.delivered) / attempts;
  }
  state.linkRatio = ratio;
  lastLinkStats = now;
}

function cell(row, text) {
  const td = row.insertCell();
  td.textContent = text;
  return td;
}

function renderSystem() {
  // Scalars one a row; the radio settings as a table of model, parameter, value.
  const table = document.getElementById("system");
  const rows = [];
  for (const [key, value] of Object.entries(state.system)) {
    if (key === "radio") continue;
    const row = document.createElement("tr");
    cell(row, key);
    cell(row, value !== null && typeof value === "object" ? JSON.stringify(value) : String(value));
    rows.push(row);
  }
  table.replaceChildren(...rows);
  const radio = document.getElementById("radio");
  const radioRows = [];
  for (const [model, params] of Object.entries(state.system.radio || {})) {
    for (const [name, value] of Object.entries(params)) {
      const row = document.createElement("tr");
      row.dataset.param = model + "." + name;
      cell(row, model); cell(row, name);
      cell(row, Array.isArray(value) ? value.join(", ") : String(value));
      radioRows.push(row);
    }
  }
  radio.tBodies[0].replaceChildren(...radioRows);
  radio.hidden = radioRows.length === 0;
}

async function loadWorlds() {
  const select = document.getElementById("world");
  try {
    state.worlds = (await runOp("list_worlds")).worlds.map((w) => w.name);
  } catch (error) { state.worlds = [WORLD]; }
  if (!state.worlds.includes(WORLD)) state.worlds.push(WORLD);
  select.replaceChildren(...state.worlds.map((name) => new Option(name, name, false, name === WORLD)));
}

document.getElementById("world").onchange = (e) => {
  // A world is a page: its own socket, robots and ops; the address says which.
  // The default world is the address without ?world= (as `commserver serve` prints it).
  const url = new URL(location.href);
  if (e.target.value === "default") url.searchParams.delete("world");
  else url.searchParams.set("world", e.target.value);
  location.assign(url.pathname + url.search);
};

const CAPS = [["B", 1, "broadcast"], ["P", 2, "p2p"], ["M", 4, "multicast"]];

function toggle(name, label, on, startOp, stopOp) {
  const box = document.createElement("input");
  box.type = "checkbox"; box.checked = on; box.dataset.testid = label + "-" + name;
  box.title = (on ? stopOp : startOp) + "(" + name + ")";
  box.onchange = async () => {
    try { await runOp(box.checked ? startOp : stopOp, { name }); } catch (error) {
      addEvent("error", [name], error.message);
    }
    scheduleRefresh();
  };
  return box;
}

function renderRobots() {
  const filter = document.getElementById("filter").value;
  const all = [...state.robots.values()].filter((r) => r.name.includes(filter));
  const body = document.querySelector("#robots tbody");
  body.replaceChildren(...all.slice(0, MAX_TABLE_ROWS).map((r) => {
    const row = document.createElement("tr");
    row.dataset.robot = r.name;
    for (let i = 0; i < 11; i++) row.insertCell();
    row.cells[0].textContent = r.name;
    row.cells[1].className = "caps";
    for (const [letter, bit, kind] of CAPS) {
      const label = document.createElement("label");
      label.append(toggle(r.name, kind, (r.comm_type & bit) !== 0, "enable_" + kind, "disable_" + kind), letter);
      row.cells[1].append(label);
    }
    row.cells[2].textContent = r.connected ? "yes" : "no";
    row.cells[3].append(toggle(r.name, "send", r.send_link, "startup_send_link", "shutdown_send_link"));
    row.cells[4].append(toggle(r.name, "recv", r.receive_link, "startup_receive_link", "shutdown_receive_link"));
    row.cells[5].textContent = r.range == null ? "-" : r.range;
    row.cells[6].textContent = r.groups.join(" ");
    row.cells[7].textContent = r.sent;
    row.cells[8].textContent = r.received;
    row.cells[9].textContent = state.robotDrops ? state.robotDrops[r.name] || 0 : "-";
    row.cells[10].textContent = r.queued;
    return row;
  }));
  document.getElementById("shown").textContent = `showing ${Math.min(all.length, MAX_TABLE_ROWS)} of ${all.length}`;
  const unplaced = all.filter((r) => !state.positions[r.name]).map((r) => r.name);
  document.getElementById("unplaced").textContent = unplaced.length
    ? "no position yet: " + unplaced.slice(0, 50).join(", ") + (unplaced.length > 50 ? " ..." : "") : "";
}
document.getElementById("filter").oninput = renderRobots;
document.getElementById("event-robot").oninput = () => { state.eventPage = 0; renderEvents(); };
document.getElementById("event-kind").onchange = () => { state.eventPage = 0; renderEvents(); };
document.getElementById("events-newer").onclick = () => { state.eventPage = Math.max(0, state.eventPage - 1); renderEvents(); };
document.getElementById("events-older").onclick = () => { state.eventPage += 1; renderEvents(); };

function parseValue(raw) {
  try { return JSON.parse(raw); } catch { return raw; } // like `commserver ctl` key=value
}

const OPEN_TOPICS = new Set(["system", "robots"]); // open at first; the others on a click

function fieldInput(field) {
  // One typed input per argument, from the op table (/api/ops "fields").
  let input;
  if (field.type === "boolean") {
    input = document.createElement("select");
    input.append(new Option("true", "true"), new Option("false", "false"));
  } else {
    input = document.createElement("input");
    input.type = field.type === "number" ? "number" : "text";
    if (field.type === "number") input.step = "any";
    input.placeholder = field.name + (field.optional ? " = " + JSON.stringify(field.default) : "");
  }
  input.name = field.name;
  input.dataset.type = field.type;
  input.title = field.name + ": " + field.type + (field.optional ? " (optional)" : "");
  return input;
}

function paramInput(param) {
  // One input per radio or medium parameter: empty is "leave as is", null unsets.
  const label = document.createElement("label");
  label.className = "param";
  const input = document.createElement("input");
  input.name = "param." + param.name;
  input.dataset.type = param.type;
  input.type = "text"; // a number, "null" to unset, or a list "a, b"
  input.placeholder = Array.isArray(param.default) ? param.default.join(", ") : String(param.default);
  // The unit and bounds come from the server's parameter table (/api/ops), as in its errors.
  const unit = param.unit ? ` [${param.unit}]` : "";
  input.title = `${param.name}${unit} (${param.type}${param.role ? ", the " + param.role + "'s" : ""}), default ` +
    input.placeholder + (param.accepts ? "; accepts " + param.accepts : "") + (param.doc ? ": " + param.doc : "");
  label.append(param.name + unit, input);
  const about = [param.accepts, param.doc].filter(Boolean).join(" — ");
  if (about) { const small = document.createElement("small"); small.textContent = about; label.append(small); }
  return label;
}

function readParam(input) {
  const raw = input.value.trim();
  if (raw === "null") return null;
  if (input.dataset.type === "numbers") return raw.split(/[ ,]+/).filter(Boolean).map(Number);
  if (input.dataset.type === "integer" || input.dataset.type === "number") {
    const n = Number(raw);
    return Number.isNaN(n) ? raw : n; // the server names a wrong value
  }
  return raw;
}

function formArgs(form, op) {
  const args = {};
  for (const field of op.fields) {
    if (field.name === "params" && op.params.length) continue;
    const raw = form.elements[field.name].value;
    if (raw === "" && field.optional) continue;
    if (field.type === "string") args[field.name] = raw;
    else if (field.type === "boolean") args[field.name] = raw === "true";
    else if (field.type === "number") args[field.name] = raw === "" ? null : Number(raw);
    else args[field.name] = parseValue(raw);
  }
  if (op.params.length && op.fields.some((f) => f.name === "params")) {
    args.params = {};
    for (const input of form.querySelectorAll("input[name^='param.']")) {
      if (input.value.trim() !== "") args.params[input.name.slice(6)] = readParam(input);
    }
  }
  return args;
}

function opForm(op) {
  const form = document.createElement("form");
  form.dataset.op = op.name;
  form.dataset.search = (op.name + " " + op.doc + " " + op.params.map((p) => p.name).join(" ")).toLowerCase();
  form.innerHTML = "<b></b><small></small>";
  form.querySelector("b").textContent = op.name;
  form.querySelector("small").textContent = op.doc;
  for (const field of op.fields) {
    if (field.name === "params" && op.params.length) continue;
    form.append(fieldInput(field));
  }
  if (op.params.length && op.fields.some((f) => f.name === "params")) {
    const box = document.createElement("div");
    box.className = "params";
    box.append(...op.params.map(paramInput));
    form.append(box);
  }
  const button = document.createElement("button");
  button.textContent = op.read_only ? "get" : "run";
  const output = document.createElement("output");
  form.append(button, output);
  form.onsubmit = async (e) => {
    e.preventDefault();
    try {
      output.className = "";
      output.textContent = JSON.stringify(await runOp(op.name, formArgs(form, op)), null, 1);
    } catch (error) {
      output.className = "error";
      output.textContent = (error.code || "error") + ": " + error.message;
    }
    scheduleRefresh();
  };
  return form;
}

function renderForms() {
  // Grouped by topic (from the op table), each group a <details>; the search box
  // shows the forms whose name, doc or parameters match, opening their groups.
  const topics = new Map();
  for (const op of state.ops) {
    if (!topics.has(op.topic)) topics.set(op.topic, []);
    topics.get(op.topic).push(op);
  }
  const order = [...topics.keys()].sort((a, b) =>
    (OPEN_TOPICS.has(b) - OPEN_TOPICS.has(a)) || a.localeCompare(b));
  document.getElementById("forms").replaceChildren(...order.map((name) => {
    const group = document.createElement("details");
    group.dataset.topic = name;
    group.open = OPEN_TOPICS.has(name);
    const summary = document.createElement("summary");
    summary.textContent = `${name} (${topics.get(name).length})`;
    const grid = document.createElement("div");
    grid.className = "grid";
    grid.append(...topics.get(name).map(opForm));
    group.append(summary, grid);
    return group;
  }));
}

function searchOps() {
  const words = document.getElementById("op-search").value.toLowerCase().split(/\s+/).filter(Boolean);
  for (const group of document.querySelectorAll("#forms details")) {
    let shown = 0;
    for (const form of group.querySelectorAll("form")) {
      const hit = words.every((w) => form.dataset.search.includes(w));
      form.hidden = !hit; shown += hit;
    }
    group.hidden = shown === 0;
    group.open = words.length ? shown > 0 : OPEN_TOPICS.has(group.dataset.topic);
  }
}
document.getElementById("op-search").oninput = searchOps;

// --- the inspector: a robot or a link, clicked on the map ----------------------------
state.selected = null;     // a robot's name
state.selectedLink = null; // [sender, receiver]
state.linkRadio = null;    // get_link_radio of the selected link

function segmentDistance(px, py, a, b) {
  const dx = b[0] - a[0], dy = b[1] - a[1], length = dx * dx + dy * dy;
  const t = length ? Math.max(0, Math.min(1, ((px - a[0]) * dx + (py - a[1]) * dy) / length)) : 0;
  return Math.hypot(px - (a[0] + t * dx), py - (a[1] + t * dy));
}

function nearestLink(x, y, within = 6) {
  const at = drawn();
  let best = null, bestDistance = within;
  for (const link of state.links.values()) {
    const a = at[link.sender], b = at[link.receiver];
    if (!a || !b) continue;
    const d = segmentDistance(x, y, a, b);
    if (d < bestDistance) { best = [link.sender, link.receiver]; bestDistance = d; }
  }
  return best;
}

window.onMapClick = (x, y) => {
  const robot = nearestRobot(x, y);
  if (robot !== null) inspectRobot(robot);
  else {
    const link = nearestLink(x, y);
    if (link !== null) inspectLink(link[0], link[1]);
  }
};

function inspectRobot(name) {
  state.selected = name; state.selectedLink = null; state.linkRadio = null;
  dirty = true;
  renderInspector();
}

async function inspectLink(sender, receiver) {
  state.selected = null; state.selectedLink = [sender, receiver];
  dirty = true;
  await loadLinkRadio();
}

async function loadLinkRadio() {
  const link = state.selectedLink;
  if (!link) return;
  if (state.playback) { renderInspector(); return; } // a trace holds outcomes, not the radio
  try {
    const [radio, stats] = await Promise.all([
      runOp("get_link_radio", { sender: link[0], receiver: link[1] }),
      runOp("link_stats", { query: { sender: link[0], receiver: link[1] } }),
    ]);
    if (state.selectedLink !== link) return; // another was clicked meanwhile
    state.linkRadio = radio; state.linkStats = stats;
  } catch (error) {
    state.linkRadio = null; state.linkStats = null;
    addEvent("error", link, error.message);
  }
  renderInspector();
}

function table(head, rows, cls) {
  const t = document.createElement("table");
  t.className = cls || "radio";
  t.createTHead().insertRow().append(...head.map((h) => { const th = document.createElement("th"); th.textContent = h; return th; }));
  const body = t.createTBody();
  for (const cells of rows) {
    const row = body.insertRow();
    for (const c of cells) cell(row, c);
  }
  return t;
}

function heading(text) { const h = document.createElement("h3"); h.textContent = text; return h; }

function renderInspector() {
  const box = document.getElementById("inspector");
  if (state.selected) return renderRobotInspector(box, state.selected);
  if (!state.selectedLink) { box.textContent = "click a robot or a link on the map"; return; }
  const [sender, receiver] = state.selectedLink;
  const key = sender + "\u0000" + receiver, link = state.links.get(key);
  const parts = [heading(`link ${sender} → ${receiver}`)];
  const ratio = link && link.d + link.x > 0 ? link.d / (link.d + link.x) : null;
  const live = document.createElement("p");
  live.dataset.testid = "live-ratio";
  live.textContent = "live delivery ratio: " + (ratio === null ? "no copies lately" : ratio.toFixed(2)) +
    (state.linkRatio[key] !== undefined ? ` · link_stats last poll ${state.linkRatio[key].toFixed(2)}` : "");
  parts.push(live);
  const stats = state.linkStats;
  if (stats) {
    parts.push(stats.enabled && stats.links.length
      ? table(["attempts", "delivered", "dropped"], stats.links.map((l) => [l.attempts, l.delivered, JSON.stringify(l.dropped)]))
      : Object.assign(document.createElement("p"), { textContent: "link_stats off (set_link_stats true to count per link)" }));
  }
  const floor = state.linkRadio?.models?.reception?.noise_floor_dbm?.value;
  const recent = (state.recent.get(key) || []).slice(-10).reverse();
  parts.push(heading("recent copies"), table(["tick", "outcome", "rx dBm", "SNR dB", "distance"], recent.map((c) => [
    c.tick, c.outcome, c.rx_power_dbm == null ? "-" : c.rx_power_dbm.toFixed(1),
    c.rx_power_dbm == null || floor == null ? "-" : (c.rx_power_dbm - floor).toFixed(1),
    c.distance == null ? "-" : c.distance.toFixed(1)])));
  if (state.linkRadio) {
    const rows = [];
    for (const [model, params] of Object.entries(state.linkRadio.models)) {
      for (const [name, { value, source }] of Object.entries(params)) {
        rows.push([model, name, Array.isArray(value) ? value.join(", ") : String(value), source]);
      }
    }
    const radio = table(["model", "parameter", "value", "source"], rows);
    radio.id = "link-radio";
    for (const row of radio.tBodies[0].rows) {
      row.dataset.param = row.cells[0].textContent + "." + row.cells[1].textContent;
      if (row.cells[3].textContent !== "default") row.classList.add("set");
    }
    // The editor is kept across the once-a-second re-render of the same link: a new one
    // each time reset what the user had chosen or was typing.
    const editing = sender + ">" + receiver;
    if (!state.editor || state.editor.link !== editing) {
      state.editor = { link: editing, form: linkEditor(sender, receiver) };
    }
    parts.push(heading("effective radio (active: " + (state.linkRadio.active.join(", ") || "none") + ")"),
      radio, state.editor.form);
  }
  box.replaceChildren(...parts);
}

function linkEditor(sender, receiver) {
  // One parameter of this link, at link scope (set_link_MODEL); null unsets it.
  const form = document.createElement("form");
  form.id = "link-edit";
  const models = state.ops.filter((op) => op.name.startsWith("set_link_") && op.params.length);
  const model = document.createElement("select"); model.name = "op";
  model.append(...models.map((op) => new Option(op.name.slice(9), op.name)));
  const param = document.createElement("select"); param.name = "param";
  const fill = () => {
    const op = models.find((o) => o.name === model.value);
    param.replaceChildren(...(op ? op.params : []).map((p) => new Option(p.name, p.name)));
  };
  model.onchange = fill; fill();
  const value = document.createElement("input"); value.name = "value"; value.placeholder = "value (null unsets)";
  const button = document.createElement("button"); button.textContent = "set on this link";
  const output = document.createElement("output");
  form.append(model, param, value, button, output);
  form.onsubmit = async (e) => {
    e.preventDefault();
    const op = models.find((o) => o.name === model.value);
    const spec = op.params.find((p) => p.name === param.value);
    const input = Object.assign(document.createElement("input"), { value: value.value });
    input.dataset.type = spec.type;
    try {
      await runOp(op.name, { sender, receiver, params: { [spec.name]: readParam(input) } });
      output.className = ""; output.textContent = "set";
      await loadLinkRadio();
    } catch (error) {
      output.className = "error"; output.textContent = (error.code || "error") + ": " + error.message;
    }
  };
  return form;
}

function renderRobotInspector(box, name) {
  const robot = state.robots.get(name);
  const parts = [heading("robot " + name)];
  if (robot) {
    parts.push(table(["", ""], [["connected", robot.connected ? "yes" : "no"], ["sent", robot.sent],
      ["received", robot.received], ["queued", robot.queued], ["range", robot.range ?? "-"],
      ["effective range", robot.effective_range ?? "-"]], "kv"));
  }
  // Its outgoing links to every other robot (those with copies lately first), then
  // the incoming ones that carried copies.
  const out = [...state.robots.keys()].filter((other) => other !== name)
    .map((other) => state.links.get(name + "\u0000" + other) || { sender: name, receiver: other, d: 0, x: 0 });
  const incoming = [...state.links.values()].filter((l) => l.receiver === name);
  const busy = (l) => -(l.d + l.x);
  const list = document.createElement("ul");
  list.className = "links";
  for (const link of [...out.sort((a, b) => busy(a) - busy(b)), ...incoming].slice(0, 60)) {
    const item = document.createElement("li");
    const open = document.createElement("a");
    open.href = "#"; open.dataset.link = link.sender + ">" + link.receiver;
    open.textContent = `${link.sender} → ${link.receiver}`;
    open.onclick = (e) => { e.preventDefault(); inspectLink(link.sender, link.receiver); };
    const seen = link.d + link.x > 0.05 || state.linkRatio[link.sender + "\u0000" + link.receiver] !== undefined;
    item.append(open, seen ? ` ratio ${linkRatio(link).toFixed(2)}` : " (no copies lately)");
    list.append(item);
  }
  parts.push(heading("its links (click one to inspect)"), list);
  box.replaceChildren(...parts);
}
setInterval(() => { if (state.selected || state.selectedLink) renderInspector(); }, 1000);
setInterval(() => { if (state.selectedLink) loadLinkRadio(); }, 3000);
state.inspectLink = inspectLink;

// --- the coverage overlay: one transmitter's mean rx power or delivery probability ---
state.coverage = null;

function toWorld(sx, sy) {
  const v = state.view;
  return [(sx - v.x) / v.scale, (map.height - sy - v.y) / v.scale];
}

function coverageTransmitter() {
  if (state.selected && state.positions[state.selected]) return state.selected;
  if (state.selectedLink && state.positions[state.selectedLink[0]]) return state.selectedLink[0];
  return Object.keys(state.positions).sort()[0] || null;
}

async function loadCoverage() {
  const note = document.getElementById("coverage-note");
  if (state.playback) return;
  if (state.playback) return; // a trace has no coverage route
  if (!document.getElementById("show-coverage").checked) { state.coverage = null; note.textContent = ""; return; }
  const robot = coverageTransmitter();
  if (robot === null) { note.textContent = "no placed robot"; return; }
  // The visible area, a cell per ~12 canvas pixels (the server allows 200 a side).
  const [x0, y0] = toWorld(0, map.height), [x1, y1] = toWorld(map.width, 0);
  const cols = Math.min(200, Math.max(1, Math.round(map.width / 12)));
  const rows = Math.min(200, Math.max(1, Math.round(map.height / 12)));
  const query = new URLSearchParams({ robot, x0, y0, x1, y1, cols, rows });
  try {
    state.coverage = await api("/api/coverage?" + query);
    const mode = document.getElementById("coverage-mode").value;
    const values = state.coverage[mode].flat();
    note.textContent = `${robot}: ${state.coverage.path_loss} / ${state.coverage.reception}, ` +
      (mode === "rx_power_dbm" ? `${Math.min(...values).toFixed(0)} to ${Math.max(...values).toFixed(0)} dBm`
        : "probability 0 to 1") + " (shadowing excluded)";
  } catch (error) {
    state.coverage = null;
    note.textContent = (error.code || "error") + ": " + error.message;
  }
  dirty = true;
}
setInterval(loadCoverage, 1500);
document.getElementById("show-coverage").onchange = loadCoverage;
document.getElementById("coverage-mode").onchange = loadCoverage;
state.loadCoverage = loadCoverage;

function heatColour(t) {
  // Okabe-Ito blue (low) to yellow (high) through green: no red/green pair, monotone in
  // lightness, so it reads in grey too.
  const stops = [[0x00, 0x72, 0xb2], [0x00, 0x9e, 0x73], [0xf0, 0xe4, 0x42]];
  const x = Math.max(0, Math.min(1, t)) * (stops.length - 1), i = Math.min(Math.floor(x), stops.length - 2);
  const f = x - i, [a, b] = [stops[i], stops[i + 1]];
  return `rgba(${a.map((v, k) => Math.round(v + (b[k] - v) * f)).join(", ")}, 0.55)`;
}

window.drawOverlay = (c, screen) => {
  const grid = state.coverage;
  if (!grid) return;
  const mode = document.getElementById("coverage-mode").value, cells = grid[mode];
  const flat = cells.flat(), low = Math.min(...flat), high = Math.max(...flat);
  const [x0, y0, x1, y1] = grid.area, dx = (x1 - x0) / grid.cols, dy = (y1 - y0) / grid.rows;
  for (let row = 0; row < grid.rows; row++) {
    for (let col = 0; col < grid.cols; col++) {
      const v = cells[row][col];
      const t = mode === "delivery_prob" ? v : (high > low ? (v - low) / (high - low) : 1);
      const [sx, sy] = screen(x0 + col * dx, y0 + (row + 1) * dy);
      const [ex, ey] = screen(x0 + (col + 1) * dx, y0 + row * dy);
      c.fillStyle = heatColour(t);
      c.fillRect(sx, sy, ex - sx + 0.5, ey - sy + 0.5);
    }
  }
  // The environment's obstructions on this transmitter's links: dashed, with their loss.
  const origin = screen(grid.origin[0], grid.origin[1]);
  c.save(); c.setLineDash([5, 4]); c.strokeStyle = "#000"; c.fillStyle = "#000"; c.lineWidth = 1.5;
  for (const o of grid.obstructions) {
    if (!o.position) continue;
    const to = screen(o.position[0], o.position[1]);
    c.beginPath(); c.moveTo(origin[0], origin[1]); c.lineTo(to[0], to[1]); c.stroke();
    c.fillText(o.blocked ? "blocked" : `-${o.extra_loss_db} dB`, (origin[0] + to[0]) / 2 + 4, (origin[1] + to[1]) / 2);
  }
  c.restore();
};

// --- trace playback (python -m commserver.server.playback FILE) --------------------
// The same page over a recorded trace: frames shaped like live tick events, played,
// paused, stepped and sought; a seek rebuilds the strip chart and links from the
// frames before it, so the view at tick T is the same however T was reached.
const player = { frames: [], at: -1, timer: null };
state.playback = null;

async function startPlayback() {
  const response = await fetch("/api/playback");
  if (!response.ok) return false;
  const data = await response.json();
  state.playback = { file: data.file, world: data.world, ticks: data.frames.length,
    frameTicks: data.frames.map((f) => f.tick) };
  player.frames = data.frames;
  document.body.classList.add("playback");
  document.getElementById("playback").hidden = false;
  document.getElementById("status").textContent = "playback: " + data.file;
  document.getElementById("status").className = "status live";
  const seek = document.getElementById("seek");
  seek.max = String(Math.max(0, player.frames.length - 1));
  seek.oninput = () => showFrame(Number(seek.value));
  document.getElementById("play").onclick = togglePlay;
  document.getElementById("step-back").onclick = () => { pause(); showFrame(player.at - 1); };
  document.getElementById("step").onclick = () => { pause(); showFrame(player.at + 1); };
  state.connected = true;
  showFrame(0);
  requestAnimationFrame(draw);
  return true;
}

function togglePlay() {
  if (player.timer) { pause(); return; }
  if (player.at >= player.frames.length - 1) showFrame(0);
  const every = 1000 / Number(document.getElementById("speed").value);
  player.timer = setInterval(() => {
    if (player.at >= player.frames.length - 1) pause(); else showFrame(player.at + 1, true);
  }, every);
  document.getElementById("play").textContent = "pause";
}

function pause() {
  clearInterval(player.timer); player.timer = null;
  document.getElementById("play").textContent = "play";
}

function showFrame(index, next = false) {
  if (!player.frames.length) return;
  index = Math.max(0, Math.min(player.frames.length - 1, index));
  if (!(next && index === player.at + 1)) {
    // A seek: the frames before it, without their flashes, marks and event lines.
    state.links = new Map(); state.history = []; state.events = []; state.recent = new Map();
    for (let i = Math.max(0, index - HISTORY); i < index; i++) onTick(player.frames[i]);
    state.flashes = []; state.marks = [];
  }
  const frame = player.frames[index];
  player.at = index;
  onTick(frame);
  state.robots = new Map(Object.entries(frame.robots).map(([name, [sent, received]]) => [name,
    { name, sent, received, connected: true, comm_type: 7, send_link: true, receive_link: true,
      range: null, effective_range: null, groups: [], queued: 0 }]));
  document.getElementById("seek").value = String(index);
  document.getElementById("playback-tick").textContent = `tick ${frame.tick} (${index + 1} of ${player.frames.length})`;
  const counters = document.getElementById("playback-counters");
  counters.replaceChildren(...Object.entries(frame.counters).map(([key, value]) => {
    const item = document.createElement("span");
    item.dataset.counter = key;
    item.textContent = `${key} ${value}`;
    return item;
  }));
  renderRobots();
  if (state.selected || state.selectedLink) renderInspector();
  dirty = true;
}
state.showFrame = showFrame;

async function start() {
  renderLegend();
  if (await startPlayback()) return;
  state.ops = (await api("/api/ops")).ops;
  renderForms();
  await loadWorlds();
  await refresh();
  // Detail makes the server follow every copy: on by default for a small world only.
  document.getElementById("show-detail").checked = state.robots.size <= DETAIL_ROBOTS;
  connect();
  requestAnimationFrame(draw);
}
start().catch((error) => addEvent("error", [], String(error.message)));
