// namo-bt view: plain JavaScript, no libraries. Fetches the snapshot log from /api/log (long polling
// while live), rebuilds the state at the scrubber's position and draws the tree, map, blackboard and
// timeline. Records are diffs; keyframes every KEY_EVERY records make scrubbing cheap.
"use strict";

const KEY_EVERY = 256;
const NODE_W = 150, NODE_H = 58, GAP_X = 10, GAP_Y = 30;
const SVG_NS = "http://www.w3.org/2000/svg";

const S = {
  gen: 0, header: null, base: null, offset: 0, records: [], events: [], keyframes: [],
  cursor: -1, follow: true, playing: false, live: false, ended: false, layout: null,
};

function el(tag, attrs, text) {
  const e = document.createElementNS(SVG_NS, tag);
  for (const [k, v] of Object.entries(attrs || {})) e.setAttribute(k, v);
  if (text !== undefined) e.textContent = text;
  return e;
}
function esc(s) { return String(s).replace(/[&<>"]/g, c => ({"&": "&amp;", "<": "&lt;", ">": "&gt;", '"': "&quot;"}[c])); }
function short(path) { return path.slice(path.lastIndexOf("/") + 1); }
function clip(s, n) { s = String(s || ""); return s.length > n ? s.slice(0, n - 1) + "…" : s; }

// ---------- state reconstruction ----------
function emptyState() { return {status: {}, bb: {}, msg: {}, world: null, root: "INVALID", tick: 0, t: 0}; }
function applyRecord(st, rec) {
  Object.assign(st.status, rec.status || {});
  Object.assign(st.bb, rec.bb || {});
  Object.assign(st.msg, rec.msg || {});
  if (rec.world) st.world = rec.world;
  if (rec.root !== undefined) st.root = rec.root;
  if (rec.tick !== undefined) st.tick = rec.tick;
  if (rec.t !== undefined) st.t = rec.t;
}
function copyState(st) {
  return {status: {...st.status}, bb: {...st.bb}, msg: {...st.msg}, world: st.world, root: st.root, tick: st.tick, t: st.t};
}
function baseState() {
  const st = emptyState();
  for (const n of (S.header ? S.header.nodes : [])) st.status[n.path] = "INVALID";
  if (S.base) applyRecord(st, S.base);
  return st;
}
function stateAt(index) {                      // global index
  const k = index - S.offset;
  const slot = Math.floor(k / KEY_EVERY);
  let st, from;
  if (slot > 0 && S.keyframes[slot - 1]) { st = copyState(S.keyframes[slot - 1]); from = slot * KEY_EVERY; }
  else { st = baseState(); from = 0; }
  for (let j = from; j <= k && j < S.records.length; j++) applyRecord(st, S.records[j]);
  return st;
}
function extendKeyframes() {
  const want = Math.floor(S.records.length / KEY_EVERY);
  while (S.keyframes.length < want) {
    const slot = S.keyframes.length;
    const st = slot ? copyState(S.keyframes[slot - 1]) : baseState();
    for (let j = slot * KEY_EVERY; j < (slot + 1) * KEY_EVERY; j++) applyRecord(st, S.records[j]);
    S.keyframes.push(st);
  }
}
function trailUpTo(index) {
  const pts = [], k = index - S.offset;
  const stride = Math.max(1, Math.floor(k / 3000));
  for (let j = 0; j <= k && j < S.records.length; j += stride) {
    const w = S.records[j].world;
    if (w && w.robot) pts.push(w.robot);
  }
  return pts;
}

// ---------- tree ----------
function layoutTree(nodes, rootName) {
  const byPath = new Map(nodes.map(n => [n.path, {...n, children: []}]));
  const top = {path: "", name: rootName, id: "BehaviorTree", kind: "Root", children: []};
  for (const n of byPath.values()) (byPath.get(n.parent) || top).children.push(n);
  let slot = 0, depthMax = 0;
  (function place(n, depth) {
    n.depth = depth; depthMax = Math.max(depthMax, depth);
    if (!n.children.length) { n.x = slot++; return; }
    n.children.forEach(c => place(c, depth + 1));
    n.x = (n.children[0].x + n.children[n.children.length - 1].x) / 2;
  })(top, 0);
  return {top, width: slot * (NODE_W + GAP_X) + GAP_X, height: (depthMax + 1) * (NODE_H + GAP_Y) + GAP_Y};
}
function buildTree() {
  const L = layoutTree(S.header.nodes, S.header.main_tree || "MainTree");
  const svg = el("svg", {width: L.width, height: L.height, viewBox: `0 0 ${L.width} ${L.height}`, id: "tree-svg"});
  const pos = n => [GAP_X + n.x * (NODE_W + GAP_X), GAP_Y / 2 + n.depth * (NODE_H + GAP_Y)];
  const nodes = [];
  (function walk(n) {
    const [x, y] = pos(n);
    for (const c of n.children) {
      const [cx, cy] = pos(c);
      svg.appendChild(el("path", {class: "edge", d: `M${x + NODE_W / 2},${y + NODE_H} C${x + NODE_W / 2},${y + NODE_H + GAP_Y / 2} ${cx + NODE_W / 2},${cy - GAP_Y / 2} ${cx + NODE_W / 2},${cy}`}));
      walk(c);
    }
    nodes.push([n, x, y]);
  })(L.top);
  for (const [n, x, y] of nodes) {
    const g = el("g", {class: "node INVALID", "data-path": n.path, "data-name": n.name, "data-status": "INVALID", transform: `translate(${x},${y})`});
    g.appendChild(el("title", {}, `${n.name} <${n.id}> ${n.kind}${n.line ? " (line " + n.line + ")" : ""}`));
    g.appendChild(el("rect", {width: NODE_W, height: NODE_H}));
    g.appendChild(el("text", {class: "kind", x: 6, y: 12}, clip(`${n.kind} · ${n.id}`, 30)));
    g.appendChild(el("text", {class: "name", x: 6, y: 27}, clip(n.name, 23)));
    g.appendChild(el("text", {class: "status", x: 6, y: 40}, "INVALID"));
    g.appendChild(el("text", {class: "msg", x: 6, y: 52}, ""));
    svg.appendChild(g);
  }
  const box = document.getElementById("tree");
  box.replaceChildren(svg);
}
function renderTree(st) {
  const running = new Set();
  for (const [p, s] of Object.entries(st.status)) if (s === "RUNNING") running.add(p);
  for (const g of document.querySelectorAll("#tree g.node")) {
    const path = g.dataset.path;
    const status = path === "" ? st.root : (st.status[path] || "INVALID");
    // the running node: RUNNING with no RUNNING child (the deepest active node of its branch)
    const active = status === "RUNNING" && path !== "" && ![...running].some(p => p.startsWith(path + "/"));
    g.setAttribute("class", `node ${status}${active ? " active" : ""}`);
    g.dataset.status = status;
    g.querySelector("text.status").textContent = status;
    const msg = path === "" ? "" : (st.msg[path] || "");
    const t = g.querySelector("text.msg");
    t.textContent = clip(msg, 27);
    g.querySelector("title").textContent = g.querySelector("title").textContent.split("\n")[0] + (msg ? "\n" + msg : "");
    if (active && path !== S.shownActive) { S.shownActive = path; scrollToNode(g); }
  }
}
function scrollToNode(g) {                    // keep the running node in view while following
  const box = document.getElementById("tree"), r = g.getBoundingClientRect(), b = box.getBoundingClientRect();
  if (r.left < b.left || r.right > b.right || r.top < b.top || r.bottom > b.bottom) {
    box.scrollLeft += (r.left + r.right) / 2 - (b.left + b.right) / 2;
    box.scrollTop += (r.top + r.bottom) / 2 - (b.top + b.bottom) / 2;
  }
}

// ---------- blackboard ----------
function isPose(v) { return Array.isArray(v) && v.length === 3 && v.every(x => typeof x === "number"); }
function fmtPose(p) { return `(${p[0].toFixed(2)}, ${p[1].toFixed(2)}, ${p[2].toFixed(0)}°)`; }
function planText(p) {
  const h = p.hypotheses || [], sel = p.selected;
  const label = Number.isInteger(sel) && h[sel] ? h[sel].label : "none feasible";
  return `${label} (${h.filter(x => x.feasible).length}/${h.length} feasible)`;
}
function fmtValue(key, v) {
  if (v === null || v === undefined) return "—";
  if (isPose(v)) return fmtPose(v);
  if (key === "scene" && typeof v === "object") return `${v.name} (${(v.fixed || []).length} fixed, ${(v.movable || []).length} boxes)`;
  if (key === "plan" && typeof v === "object") return planText(v);
  if (key === "hypothesis" && typeof v === "object") return `${v.label}: J=${v.J_total}, blockers ${(v.blockers || []).join(", ") || "none"}`;
  if (key === "relocation" && typeof v === "object") return `${v.obstacle} ${isPose(v.from) ? fmtPose(v.from) : ""} → ${isPose(v.target) ? fmtPose(v.target) : "?"}`;
  if (key === "relocations" && Array.isArray(v)) return v.map(r => `${r.obstacle} → ${isPose(r.target) ? fmtPose(r.target) : "?"}`).join("; ") || "none";
  if (key === "route" && Array.isArray(v)) return v.length ? `${v.length} poses ${fmtPose(v[0])} → ${fmtPose(v[v.length - 1])}` : "empty";
  if (key === "world" && typeof v === "object") return `robot ${isPose(v.robot) ? fmtPose(v.robot) : "?"}; ` + Object.entries(v.objects || {}).map(([k, p]) => `${k} ${fmtPose(p)}`).join(", ");
  if (key === "contact_mode" && Array.isArray(v) && v.length === 2) return `${v[0]} face, anchor ${v[1]}`;
  if (key === "contact_mode" && typeof v === "object") return `${v.face} face, anchor ${v.anchor}`;
  return clip(typeof v === "string" ? v : JSON.stringify(v), 180);
}
function renderBlackboard(st, rec) {
  const changed = new Set(Object.keys((rec && rec.bb) || {}));
  const rows = Object.keys(st.bb).sort().map(k =>
    `<tr class="${changed.has(k) ? "changed" : ""}" data-key="${esc(k)}"><td class="key">${esc(k)}</td><td>${esc(fmtValue(k, st.bb[k]))}</td></tr>`);
  document.getElementById("blackboard").innerHTML = rows.join("");
}

// ---------- map ----------
function wktPoints(s) {
  const m = /POLYGON \(\(([^)]*)\)/.exec(String(s || ""));
  return m ? m[1].split(",").map(p => p.trim().split(/\s+/).map(Number)) : null;
}
function rectPoints(cx, cy, l, w, yawRad) {
  const c = Math.cos(yawRad), s = Math.sin(yawRad);
  return [[l, w], [-l, w], [-l, -w], [l, -w]].map(([a, b]) => [cx + (a / 2) * c - (b / 2) * s, cy + (a / 2) * s + (b / 2) * c]);
}
function contactPoint(pose, size, mode) {
  const n = {front: [-1, 0], back: [1, 0], left: [0, -1], right: [0, 1]}[mode.face];
  if (!n) return null;
  const side = {L: 1, C: 0, R: -1}[mode.anchor] || 0;
  const faceLen = (mode.face === "front" || mode.face === "back") ? size[1] : size[0];
  const off = side * 0.6 * faceLen / 2;
  const lx = -n[0] * size[0] / 2 + off * -n[1], ly = -n[1] * size[1] / 2 + off * n[0];
  const a = pose[2] * Math.PI / 180;
  return [pose[0] + lx * Math.cos(a) - ly * Math.sin(a), pose[1] + lx * Math.sin(a) + ly * Math.cos(a)];
}
function renderMap(st, index) {
  const scene = st.bb.scene, box = document.getElementById("map");
  if (!scene || !scene.bounds) { box.textContent = "no scene on the blackboard yet"; return; }
  const [x0, y0, x1, y1] = scene.bounds;
  const X = x => (x - x0), Y = y => (y1 - y);
  const pts = ps => ps.map(p => `${X(p[0]).toFixed(3)},${Y(p[1]).toFixed(3)}`).join(" ");
  const svg = el("svg", {viewBox: `-0.2 -0.2 ${x1 - x0 + 0.4} ${y1 - y0 + 0.4}`, id: "map-svg"});
  svg.appendChild(el("rect", {class: "bounds", x: 0, y: 0, width: x1 - x0, height: y1 - y0}));
  for (const f of scene.fixed || []) {
    const p = wktPoints(f.polygon) || rectPoints(f.center[0], f.center[1], f.size[0], f.size[1], f.yaw || 0);
    svg.appendChild(el("polygon", {class: "wall", points: pts(p), "data-id": f.id}));
  }
  const world = st.world || (st.bb.world ? {robot: st.bb.world.robot, boxes: st.bb.world.objects} : null);
  const rels = Array.isArray(st.bb.relocations) ? st.bb.relocations : [];
  const route = Array.isArray(st.bb.route) ? st.bb.route : [];
  if (route.length > 1) svg.appendChild(el("polyline", {class: "route", points: pts(route)}));
  for (const r of rels) {
    if (Array.isArray(r.push_path) && r.push_path.length > 1) svg.appendChild(el("polyline", {class: "push-path", points: pts(r.push_path), "data-box": r.obstacle}));
  }
  const sizes = {};
  for (const m of scene.movable || []) {
    sizes[m.id] = m.size;
    svg.appendChild(el("polygon", {class: "box-initial", points: pts(rectPoints(m.pose[0], m.pose[1], m.size[0], m.size[1], m.pose[2] * Math.PI / 180))}));
    const target = (rels.find(r => r.obstacle === m.id) || {}).target;
    if (isPose(target)) svg.appendChild(el("polygon", {class: "box-target", "data-box": m.id, points: pts(rectPoints(target[0], target[1], m.size[0], m.size[1], target[2] * Math.PI / 180))}));
    const p = (world && world.boxes && world.boxes[m.id]) || m.pose;
    const g = el("g", {class: "box-live", "data-box": m.id, "data-x": p[0].toFixed(3), "data-y": p[1].toFixed(3), "data-yaw": p[2].toFixed(1)});
    g.appendChild(el("polygon", {class: "box", points: pts(rectPoints(p[0], p[1], m.size[0], m.size[1], p[2] * Math.PI / 180))}));
    g.appendChild(el("text", {class: "map-label", x: X(p[0]) - 0.15, y: Y(p[1]) + 0.1}, m.id));
    svg.appendChild(g);
  }
  const goal = st.bb.goal || (scene.robot || {}).goal;
  if (isPose(goal)) svg.appendChild(el("circle", {class: "goal", cx: X(goal[0]), cy: Y(goal[1]), r: 0.25}));
  const trail = trailUpTo(index);
  if (trail.length > 1) svg.appendChild(el("polyline", {class: "trail", points: pts(trail)}));
  const robot = world && world.robot;
  if (isPose(robot)) {
    const fp = (scene.robot || {}).footprint || [0.9, 0.6], a = robot[2] * Math.PI / 180;
    const g = el("g", {class: "robot-live", "data-x": robot[0].toFixed(3), "data-y": robot[1].toFixed(3)});
    g.appendChild(el("polygon", {class: "robot", points: pts(rectPoints(robot[0], robot[1], fp[0], fp[1], a))}));
    g.appendChild(el("line", {class: "heading", x1: X(robot[0]), y1: Y(robot[1]), x2: X(robot[0] + fp[0] / 2 * Math.cos(a)), y2: Y(robot[1] + fp[0] / 2 * Math.sin(a))}));
    svg.appendChild(g);
  }
  let mode = st.bb.contact_mode;
  if (Array.isArray(mode)) mode = {face: mode[0], anchor: mode[1]};
  const rel = st.bb.relocation;
  if (mode && rel && sizes[rel.obstacle] && world && world.boxes && world.boxes[rel.obstacle]) {
    const c = contactPoint(world.boxes[rel.obstacle], sizes[rel.obstacle], mode);
    if (c) svg.appendChild(el("circle", {class: "contact", cx: X(c[0]), cy: Y(c[1]), r: 0.08, "data-face": mode.face, "data-anchor": mode.anchor}));
  }
  box.replaceChildren(svg);
}

// ---------- timeline, header, scrubber ----------
function renderTimeline(index) {
  const ol = document.getElementById("timeline");
  if (ol.childElementCount !== S.events.length) {
    ol.innerHTML = S.events.map((e, k) =>
      `<li class="${e.kind}" data-i="${e.i}" data-k="${k}">tick ${e.tick} · t=${Number(e.t).toFixed(1)} s · <b>${e.kind}</b> ${esc(e.text)}</li>`).join("");
  }
  let current = -1;
  S.events.forEach((e, k) => { if (e.i <= index) current = k; });
  for (const li of ol.children) {
    const k = Number(li.dataset.k), i = Number(li.dataset.i);
    li.className = `${S.events[k].kind} ${i <= index ? "past" : "future"}${k === current ? " current" : ""}`;
  }
}
function render() {
  if (!S.header || !S.records.length) return;
  const last = S.offset + S.records.length - 1;
  if (S.follow || S.cursor < S.offset || S.cursor > last) S.cursor = S.follow ? last : Math.min(Math.max(S.cursor, S.offset), last);
  const st = stateAt(S.cursor), rec = S.records[S.cursor - S.offset];
  renderTree(st);
  renderMap(st, S.cursor);
  renderBlackboard(st, rec);
  renderTimeline(S.cursor);
  const sc = document.getElementById("scrubber");
  sc.min = S.offset; sc.max = last; sc.value = S.cursor;
  const pos = document.getElementById("position");
  pos.textContent = `tick ${st.tick} (${S.cursor - S.offset + 1}/${S.records.length})`;
  pos.dataset.tick = st.tick;
  const badge = document.getElementById("root-status");
  badge.textContent = st.root; badge.className = `badge ${st.root}`; badge.dataset.status = st.root;
  document.getElementById("clock").textContent = `t = ${Number(st.t).toFixed(2)} s`;
  document.body.dataset.records = S.records.length;
  document.body.dataset.loaded = "1";
  document.body.dataset.tick = st.tick;
}
// Redraw at most every RENDER_GAP_MS and ask the server at most every POLL_GAP_MS: a fast mission
// then costs the page (and the server) a bounded amount of work per second, however fast it ticks.
const RENDER_GAP_MS = 100, POLL_GAP_MS = 100;
let renderQueued = false, lastRender = 0;
function queueRender() {
  if (renderQueued) return;
  renderQueued = true;
  const wait = Math.max(10, RENDER_GAP_MS - (performance.now() - lastRender));
  setTimeout(() => { renderQueued = false; lastRender = performance.now(); render(); }, wait);
}

function apply(res) {
  if (res.reset) {
    S.gen = res.gen; S.header = res.header; S.base = res.base; S.offset = res.offset;
    S.records = []; S.keyframes = []; S.events = [];
    if (S.header) buildTree();
  }
  S.records.push(...res.records);
  S.events.push(...res.events);
  S.ended = res.ended;
  extendKeyframes();
  return res.records.length;
}
async function poll() {
  for (;;) {
    const wait = S.live ? 1.5 : 0;
    const since = S.offset + S.records.length;
    let got = 0;
    try {
      const r = await fetch(`/api/log?gen=${S.gen}&since=${since}&events=${S.events.length}&wait=${wait}`);
      got = apply(await r.json());
    } catch (err) {
      document.getElementById("source").textContent = `connection lost: ${err}`;
      await new Promise(ok => setTimeout(ok, 1000));
      continue;
    }
    if (got) queueRender();
    if (S.live) await new Promise(ok => setTimeout(ok, POLL_GAP_MS));
    if (!S.live && !got) {                      // a recorded log: everything is here
      if (S.initialAt !== undefined) { seek(S.initialAt); S.initialAt = undefined; }
      render();
      document.body.dataset.complete = "1";
      return;
    }
  }
}
function seek(tick) {
  let idx = S.offset + S.records.length - 1;
  for (let j = 0; j < S.records.length; j++) if (S.records[j].tick >= tick) { idx = S.offset + j; break; }
  S.follow = false; document.getElementById("follow").checked = false; S.cursor = idx;
}
function setFollow(on) { S.follow = on; document.getElementById("follow").checked = on; queueRender(); }
function play() {
  S.playing = !S.playing;
  document.getElementById("play").textContent = S.playing ? "❚❚" : "▶";
  if (!S.playing) return;
  if (S.cursor >= S.offset + S.records.length - 1) S.cursor = S.offset;
  S.follow = false; document.getElementById("follow").checked = false;
  const step = () => {
    if (!S.playing) return;
    const last = S.offset + S.records.length - 1;
    S.cursor = Math.min(last, S.cursor + Math.max(1, Math.round(S.records.length / 600)));
    render();
    if (S.cursor >= last && !S.live) { S.playing = false; document.getElementById("play").textContent = "▶"; return; }
    setTimeout(step, 50);
  };
  step();
}

async function main() {
  const meta = await (await fetch("/api/meta")).json();
  S.live = !!meta.live;
  document.getElementById("source").textContent = `${meta.live ? "live" : "recorded"}: ${meta.source || ""}`;
  if (meta.report) document.getElementById("summary").textContent =
    `report: ${meta.report.status}${meta.report.reason ? " — " + meta.report.reason : ""}`;
  const at = new URLSearchParams(location.search).get("at");
  if (at !== null) { S.initialAt = Number(at); S.follow = false; document.getElementById("follow").checked = false; }
  document.getElementById("scrubber").addEventListener("input", e => { setFollow(false); S.cursor = Number(e.target.value); render(); });
  document.getElementById("follow").addEventListener("change", e => setFollow(e.target.checked));
  document.getElementById("play").addEventListener("click", play);
  document.getElementById("timeline").addEventListener("click", e => {
    const li = e.target.closest("li");
    if (li) { setFollow(false); S.cursor = Number(li.dataset.i); render(); }
  });
  poll();
}
main();
