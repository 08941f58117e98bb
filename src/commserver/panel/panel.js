// The commserver web panel: plain JavaScript, no build step, no CDN.
// The server aggregates per tick (/api/events); this page only keeps the latest
// state and redraws the canvas at most once per animation frame.
"use strict";

const REASON_COLOURS = {
  delivered: "#2a9d4b", out_of_range: "#9aa5b1", lost: "#d33", queue_full: "#8b4513",
  receive_link_down: "#e377c2", no_capability: "#bcbd22", system_link_down: "#555",
  removed: "#17becf", slow_consumer: "#ff7f0e",
};
const HISTORY = 120;       // ticks in the strip chart
const MAX_TABLE_ROWS = 200; // robots listed at once (filter to find others)
const MAX_EVENTS = 80;      // lines in the event strip
const FLASH_MS = 700;

const state = {
  tick: null, tickRate: 0, robots: new Map(), positions: {}, links: new Map(),
  flashes: [], history: [], events: [], drops: {}, system: {}, ops: [],
  view: { scale: 1, x: 0, y: 0, fitted: false }, connected: false, ticksSeen: 0,
};
window.commserverPanel = state;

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

async function api(path, body) {
  for (let attempt = 0; attempt < 2; attempt++) {
    const headers = { "Content-Type": "application/json" };
    if (token()) headers.Authorization = "Bearer " + token();
    const response = await fetch(path, body === undefined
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
function connect() {
  const scheme = location.protocol === "https:" ? "wss://" : "ws://";
  const ws = new WebSocket(scheme + location.host + "/api/events");
  ws.binaryType = "arraybuffer";
  ws.onopen = () => ws.send(JSON.stringify(
    { type: "subscribe", token: token(), links: true, format: "msgpack" }));
  ws.onmessage = (message) => {
    const frame = typeof message.data === "string" ? JSON.parse(message.data) : decodeMsgpack(message.data);
    if (frame.type === "subscribed") setStatus(true);
    else if (frame.type === "event") onEvent(frame.event);
    else if (frame.type === "error") addEvent("error", frame.code + ": " + frame.message);
  };
  ws.onclose = () => { setStatus(false); setTimeout(connect, 1000); };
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
    addEvent("control", `t${event.tick} ${event.op} ${JSON.stringify(event.args)} (${event.via})`);
    scheduleRefresh();
  } else if (event.kind === "robot") {
    addEvent("robot", `t${event.tick} ${event.name} ${event.event}`);
    scheduleRefresh();
  } else if (event.kind === "unsubscribed") addEvent("error", "dropped: " + event.reason);
}

function onTick(event) {
  state.tick = event.tick;
  state.tickRate = event.tick_rate;
  state.ticksSeen += 1;
  if (event.positions) state.positions = event.positions;
  for (const [name, [, , drops]] of Object.entries(event.robots || {})) {
    state.drops[name] = (state.drops[name] || 0) + drops;
  }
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
  // Three messages per tick at most, broadcasts and multicasts first (p2p are many).
  const listed = (event.messages || []).slice().sort((a, b) => (a[1] === "p2p") - (b[1] === "p2p"));
  listed.slice(0, 3).forEach(([sender, kind, to]) =>
    addEvent("message", `t${event.tick} ${kind} ${sender}${kind === "broadcast" ? "" : " -> " + to}`));
  state.history.push({ tick: event.tick, delivered: event.delivered, dropped: event.dropped });
  if (state.history.length > HISTORY) state.history.shift();
  document.getElementById("tick").textContent = event.tick;
  document.getElementById("tick-rate").textContent = event.tick_rate.toFixed(1);
  dirty = true;
}

function addEvent(kind, text) {
  state.events.unshift({ kind, text });
  state.events.length = Math.min(state.events.length, MAX_EVENTS);
  const list = document.getElementById("events");
  const item = document.createElement("li");
  item.className = kind;
  item.textContent = text;
  list.prepend(item);
  while (list.children.length > MAX_EVENTS) list.lastChild.remove();
}

// --- the map -----------------------------------------------------------------------
const map = document.getElementById("map");
const ctx = map.getContext("2d");
let dirty = true;

function toScreen(x, y) {
  const v = state.view;
  return [x * v.scale + v.x, map.height - (y * v.scale + v.y)];
}

function fit() {
  const points = Object.values(state.positions);
  if (!points.length) return;
  const xs = points.map((p) => p[0]), ys = points.map((p) => p[1]);
  const [x0, x1, y0, y1] = [Math.min(...xs), Math.max(...xs), Math.min(...ys), Math.max(...ys)];
  const scale = Math.min((map.width - 40) / Math.max(x1 - x0, 1), (map.height - 40) / Math.max(y1 - y0, 1));
  state.view = { scale, x: 20 - x0 * scale, y: 20 - y0 * scale, fitted: true };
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
  if (!dirty && !state.flashes.length) return;
  dirty = false;
  if (map.width !== map.clientWidth) { map.width = map.clientWidth; map.height = map.clientHeight; }
  if (!state.view.fitted) fit();
  ctx.clearRect(0, 0, map.width, map.height);
  const at = drawn();
  if (document.getElementById("show-links").checked) drawLinks(at);
  if (document.getElementById("show-ranges").checked) drawRanges(at);
  drawFlashes(at, now);
  ctx.fillStyle = "#1f2a36";
  const names = document.getElementById("show-names").checked;
  for (const [name, [x, y]] of Object.entries(at)) {
    const robot = state.robots.get(name);
    ctx.fillStyle = robot && !robot.connected ? "#aaa" : "#1f2a36";
    ctx.fillRect(x - 2.5, y - 2.5, 5, 5);
    if (names) ctx.fillText(name, x + 4, y - 4);
  }
  document.getElementById("robot-count").textContent = state.robots.size;
}

function drawLinks(at) {
  ctx.lineWidth = 1;
  for (const link of state.links.values()) {
    const a = at[link.sender], b = at[link.receiver];
    if (!a || !b) continue;
    const ratio = link.d / (link.d + link.x);
    ctx.strokeStyle = `rgba(${Math.round(220 * (1 - ratio))}, ${Math.round(160 * ratio)}, 60, 0.35)`;
    ctx.beginPath(); ctx.moveTo(a[0], a[1]); ctx.lineTo(b[0], b[1]); ctx.stroke();
  }
}

function drawRanges(at) {
  ctx.strokeStyle = "rgba(58, 123, 213, 0.25)";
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
      ctx.strokeStyle = `rgba(58, 123, 213, ${1 - age})`;
      ctx.beginPath(); ctx.moveTo(a[0], a[1]); ctx.lineTo(at[flash.to][0], at[flash.to][1]); ctx.stroke();
    } else if (flash.kind !== "p2p") {
      ctx.strokeStyle = flash.kind === "broadcast" ? `rgba(232, 163, 61, ${1 - age})` : groupColour(flash.to);
      ctx.beginPath(); ctx.arc(a[0], a[1], 6 + 24 * age, 0, 2 * Math.PI); ctx.stroke();
    }
  }
}

let drag = null;
map.addEventListener("mousedown", (e) => { drag = [e.offsetX, e.offsetY]; });
window.addEventListener("mouseup", () => { drag = null; });
map.addEventListener("mousemove", (e) => {
  if (drag) {
    state.view.x += e.offsetX - drag[0]; state.view.y -= e.offsetY - drag[1];
    drag = [e.offsetX, e.offsetY]; dirty = true;
  }
  hover(e.offsetX, e.offsetY);
});
map.addEventListener("wheel", (e) => {
  e.preventDefault();
  const factor = e.deltaY < 0 ? 1.2 : 1 / 1.2, v = state.view, py = map.height - e.offsetY;
  v.x = e.offsetX - (e.offsetX - v.x) * factor; v.y = py - (py - v.y) * factor; v.scale *= factor;
  dirty = true;
}, { passive: false });
document.getElementById("fit").onclick = fit;
for (const id of ["show-ranges", "show-links", "show-names"]) {
  document.getElementById(id).onchange = () => { dirty = true; };
}

function hover(x, y) {
  const box = document.getElementById("hover");
  let best = null, bestDistance = 64;
  for (const [name, [sx, sy]] of Object.entries(drawn())) {
    const d = (sx - x) ** 2 + (sy - y) ** 2;
    if (d < bestDistance) { best = name; bestDistance = d; }
  }
  box.hidden = best === null;
  if (best !== null) {
    box.textContent = best;
    box.style.left = x + 12 + "px"; box.style.top = y + 30 + "px";
  }
}

// --- the strip chart ----------------------------------------------------------------
function drawChart() {
  const chart = document.getElementById("chart"), c = chart.getContext("2d");
  chart.width = chart.clientWidth;
  c.clearRect(0, 0, chart.width, chart.height);
  const rows = state.history, seen = new Set(["delivered"]);
  const total = (r) => r.delivered + Object.values(r.dropped).reduce((a, b) => a + b, 0);
  const top = Math.max(1, ...rows.map(total)), w = chart.width / HISTORY;
  rows.forEach((row, i) => {
    let y = chart.height;
    for (const [reason, n] of [["delivered", row.delivered], ...Object.entries(row.dropped)]) {
      const h = (n / top) * (chart.height - 10);
      c.fillStyle = REASON_COLOURS[reason] || "#999";
      c.fillRect(i * w, y - h, Math.max(w - 1, 1), h);
      y -= h; seen.add(reason);
    }
  });
  c.fillStyle = "#333"; c.fillText(String(top), 2, 10);
  document.getElementById("chart-legend").innerHTML = [...seen].map((r) =>
    `<span><i style="background:${REASON_COLOURS[r] || "#999"}"></i>${r}</span>`).join("");
}
setInterval(drawChart, 250);

// --- robots, system, op forms ------------------------------------------------------
let refreshTimer = null;
function scheduleRefresh() {
  if (!refreshTimer) refreshTimer = setTimeout(() => { refreshTimer = null; refresh(); }, 150);
}

async function refresh() {
  try {
    const [robots, system] = await Promise.all([api("/api/robots"), api("/api/system")]);
    state.robots = new Map(robots.robots.map((r) => [r.name, r]));
    for (const r of robots.robots) if (r.position) state.positions[r.name] = r.position;
    state.system = system.result;
    renderSystem();
    renderRobots();
    dirty = true;
  } catch (error) { addEvent("error", String(error.message)); }
}
setInterval(refresh, 2000);

function renderSystem() {
  const table = document.getElementById("system");
  table.replaceChildren(...Object.entries(state.system).map(([key, value]) => {
    const row = document.createElement("tr");
    row.innerHTML = "<td></td><td></td>";
    row.cells[0].textContent = key;
    row.cells[1].textContent = typeof value === "object" ? JSON.stringify(value) : String(value);
    return row;
  }));
}

const CAPS = [["B", 1, "broadcast"], ["P", 2, "p2p"], ["M", 4, "multicast"]];

function toggle(name, label, on, startOp, stopOp) {
  const box = document.createElement("input");
  box.type = "checkbox"; box.checked = on; box.dataset.testid = label + "-" + name;
  box.title = (on ? stopOp : startOp) + "(" + name + ")";
  box.onchange = async () => {
    try { await runOp(box.checked ? startOp : stopOp, { name }); } catch (error) {
      addEvent("error", error.message);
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
    for (let i = 0; i < 10; i++) row.insertCell();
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
    row.cells[9].textContent = state.drops[r.name] || 0;
    return row;
  }));
  document.getElementById("shown").textContent = `showing ${Math.min(all.length, MAX_TABLE_ROWS)} of ${all.length}`;
  const unplaced = all.filter((r) => !state.positions[r.name]).map((r) => r.name);
  document.getElementById("unplaced").textContent = unplaced.length
    ? "no position yet: " + unplaced.slice(0, 50).join(", ") + (unplaced.length > 50 ? " ..." : "") : "";
}
document.getElementById("filter").oninput = renderRobots;

function parseValue(raw) {
  try { return JSON.parse(raw); } catch { return raw; } // like `commserver ctl` key=value
}

function renderForms() {
  const forms = document.getElementById("forms");
  forms.replaceChildren(...state.ops.map((op) => {
    const form = document.createElement("form");
    form.dataset.op = op.name;
    form.innerHTML = "<b></b><small></small>";
    form.querySelector("b").textContent = op.name;
    form.querySelector("small").textContent = op.doc;
    for (const arg of op.args) {
      const input = document.createElement("input");
      input.name = arg; input.placeholder = arg;
      form.append(input);
    }
    const button = document.createElement("button");
    button.textContent = op.read_only ? "get" : "run";
    const output = document.createElement("output");
    form.append(button, output);
    form.onsubmit = async (e) => {
      e.preventDefault();
      const args = {};
      for (const arg of op.args) args[arg] = parseValue(form.elements[arg].value);
      try {
        output.className = "";
        output.textContent = JSON.stringify(await runOp(op.name, args), null, 1);
      } catch (error) {
        output.className = "error";
        output.textContent = (error.code || "error") + ": " + error.message;
      }
      scheduleRefresh();
    };
    return form;
  }));
}

async function start() {
  state.ops = (await api("/api/ops")).ops;
  renderForms();
  await refresh();
  connect();
  requestAnimationFrame(draw);
}
start().catch((error) => addEvent("error", String(error.message)));
