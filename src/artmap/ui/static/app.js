// artmap web UI: the map, the artifacts, Go To / Delete / Relabel / Restore. No build step.
"use strict";

const $ = (id) => document.getElementById(id);
const params = new URLSearchParams(location.search);
if (params.get("token")) {
  sessionStorage.setItem("artmap-token", params.get("token"));
  params.delete("token");
  history.replaceState(null, "", location.pathname + (params.toString() ? "?" + params : ""));
}
const TOKEN = sessionStorage.getItem("artmap-token") || "";

const ui = {
  state: null, etag: null, selected: null, filter: "", img: null,
  view: { scale: 40, tx: 0, ty: 0, fitted: false }, ready: false,
};
window.artmap = ui;

// ------------------------------------------------------------------ API
async function api(method, path, body) {
  const headers = {};
  if (TOKEN) headers["X-Artmap-Token"] = TOKEN;
  const init = { method, headers };
  if (body !== undefined) {
    headers["Content-Type"] = "application/json";
    init.body = JSON.stringify(body);
  }
  let res;
  try {
    res = await fetch(path, init);
  } catch (e) {
    throw new Error("cannot reach the artmap server: " + e.message);
  }
  if (res.status === 304) return null;
  let data = null;
  try { data = await res.json(); } catch (e) { /* not JSON */ }
  if (!res.ok) {
    const err = new Error((data && data.error) || res.status + " " + res.statusText);
    err.status = res.status;
    err.kind = data && data.kind;
    throw err;
  }
  ui.etag = res.headers.get("ETag") || ui.etag;
  return data;
}

function banner(text, kind) {
  const b = $("banner");
  if (!text) { b.hidden = true; return; }
  b.textContent = text;
  b.className = kind || "";
  b.hidden = false;
}

function activity(text, cls) {
  const li = document.createElement("li");
  const t = new Date().toLocaleTimeString();
  li.innerHTML = `<span class="muted">${t}</span> <span class="${cls || ""}"></span>`;
  li.lastChild.textContent = text;
  $("activity").prepend(li);
  while ($("activity").children.length > 40) $("activity").lastChild.remove();
}

function fail(e, what) {
  const msg = `${what} failed: ${e.message}`;
  banner(msg, "");
  activity(msg, "fail");
  if (e.kind === "conflict") refresh(true);
}

async function refresh(force) {
  try {
    const headers = {};
    if (TOKEN) headers["X-Artmap-Token"] = TOKEN;
    if (!force && ui.etag) headers["If-None-Match"] = ui.etag;
    const res = await fetch("/api/state", { headers });
    if (res.status === 304) return;
    const data = await res.json();
    if (!res.ok) throw new Error(data.error || res.statusText);
    ui.etag = res.headers.get("ETag");
    setState(data);
  } catch (e) {
    banner("cannot load the map state: " + e.message);
  }
}

function setState(s) {
  const first = ui.state === null;
  ui.state = s;
  if (first) {
    $("operator").value = localStorage.getItem("artmap-operator") || s.user || "";
    $("standoff").value = s.standoff;
    const problems = [];
    if (s.occupancy_error) {
      problems.push("Occupancy map not shown: " + s.occupancy_error + " (showing a metric grid)");
      activity(s.occupancy_error, "fail");
    }
    if (s.load_error) {
      problems.unshift("Cannot edit: " + s.load_error);
      activity(s.load_error, "fail");
    }
    if (problems.length) banner(problems.join("\n"), s.load_error ? "" : "warn");
    if (s.occupancy) loadImage(); else ui.ready = true;
  }
  if (ui.selected !== null && !s.artifacts.some((a) => a.id === ui.selected)) ui.selected = null;
  render();
}

function loadImage() {
  const img = new Image();
  img.onload = () => { ui.img = img; ui.view.fitted = false; ui.ready = true; draw(); };
  img.onerror = () => { ui.ready = true; banner("the occupancy image could not be loaded"); };
  fetch("/api/occupancy.png", { headers: TOKEN ? { "X-Artmap-Token": TOKEN } : {} })
    .then((r) => r.blob()).then((b) => { img.src = URL.createObjectURL(b); })
    .catch(() => { ui.ready = true; });
}

// ------------------------------------------------------------------ actions
const by = () => $("operator").value.trim();
const rev = () => ui.state && ui.state.revision;

async function edit(path, body, what) {
  try {
    const s = await api("POST", path, Object.assign({ rev: rev(), by: by() }, body));
    setState(s);
    banner(s.warning ? s.warning : "", s.warning ? "warn" : "");
    activity(s.message + (s.warning ? " — " + s.warning : ""), "ok");
  } catch (e) {
    fail(e, what);
  }
}

async function gotoArtifact(id) {
  const standoff = parseFloat($("standoff").value);
  try {
    const r = await api("POST", `/api/artifacts/${id}/goto`, { standoff, by: by() });
    const g = r.goal;
    const bad = g.deliveries.filter((d) => d.delivered === false);
    const sent = `goal for #${id} sent: x=${g.x.toFixed(2)} y=${g.y.toFixed(2)} ` +
      `yaw=${(g.yaw * 180 / Math.PI).toFixed(0)}°`;
    banner(bad.length ? sent + " — not delivered: " + bad.map((d) => d.detail).join("; ") : sent,
      bad.length ? "warn" : "info");
    activity(sent, bad.length ? "unk" : "ok");
    ui.state.goals.push(g);
    render();
  } catch (e) {
    fail(e, `Go To #${id}`);
  }
}

const del = async (id) => {
  await edit(`/api/artifacts/${id}/delete`, { reason: $("reason").value }, `Delete #${id}`);
  $("reason").value = "";
};
const restore = (id) => edit(`/api/artifacts/${id}/restore`, {}, `Restore #${id}`);
const relabel = (id, cls) => edit(`/api/artifacts/${id}/relabel`, { class: cls }, `Relabel #${id}`);

async function save() {
  try {
    const s = await api("POST", "/api/save", {});
    setState(s);
    activity(s.message, "ok");
    banner(s.message === "saved" ? "saved " + s.source : "", "info");
  } catch (e) { fail(e, "Save"); }
}

// ------------------------------------------------------------------ side panel
function visible() {
  const s = ui.state;
  return s ? s.artifacts.filter((a) => !ui.filter || a.class === ui.filter) : [];
}

function fmtTime(ns) {
  if (!ns) return "—";
  const d = new Date(Number(BigInt(ns) / 1000000n));
  return d.toISOString().replace("T", " ").replace(/\.\d+Z$/, "Z");
}

function render() {
  const s = ui.state;
  if (!s) return;
  $("source").textContent = s.source + (s.frame_id ? ` (frame ${s.frame_id})` : "");
  $("rev").textContent = "rev " + s.revision.split("-").pop();
  const st = $("save-state");
  if (s.load_error) { st.textContent = "not loaded"; st.className = "pill bad"; }
  else if (s.dirty) { st.textContent = "unsaved changes"; st.className = "pill dirty"; }
  else { st.textContent = s.saved_at ? "saved " + s.saved_at.slice(11, 19) : "saved"; st.className = "pill"; }
  $("save").disabled = !!s.load_error || !s.dirty;

  const sel = $("class-filter");
  const counts = {};
  s.artifacts.forEach((a) => { counts[a.class] = (counts[a.class] || 0) + 1; });
  const opts = ['<option value="">all classes</option>'].concat(
    Object.keys(counts).sort().map((c) => `<option value="${esc(c)}">${esc(c)} (${counts[c]})</option>`));
  if (sel.innerHTML !== opts.join("")) { sel.innerHTML = opts.join(""); }
  if (ui.filter && !counts[ui.filter]) ui.filter = "";
  sel.value = ui.filter;

  const list = $("list");
  list.innerHTML = "";
  const vis = visible();
  $("count").textContent = `${vis.length} of ${s.artifacts.length}`;
  vis.forEach((a) => {
    const li = document.createElement("li");
    li.dataset.id = a.id;
    li.className = a.id === ui.selected ? "sel" : "";
    li.innerHTML = `<span class="dot" style="background:${a.color}"></span>` +
      `<b>#${a.id}</b> <span>${esc(a.class)}</span>` +
      `<span class="spacer"></span><span class="muted">${a.position[0].toFixed(2)}, ${a.position[1].toFixed(2)}</span>`;
    li.onclick = () => select(a.id);
    list.appendChild(li);
  });

  const d = $("details");
  const a = s.artifacts.find((x) => x.id === ui.selected);
  d.hidden = !a;
  if (a) {
    $("d-title").innerHTML = `<span class="dot" style="background:${a.color}"></span> #${a.id} ${esc(a.class)}`;
    const rows = [
      ["class", esc(a.class)],
      ["position", a.position.map((v) => v.toFixed(3)).join(", ") + " m"],
      ["radius", a.radius.toFixed(3) + " m"],
      ["view angle φ", (a.view_angle * 180 / Math.PI).toFixed(1) + "°"],
      ["observations", a.observations],
      ["sensors", Object.entries(a.sensors).map(([k, v]) => `${k} ${v}`).join(", ") || "—"],
      ["variance", a.variance.toExponential(2) + " m²"],
      ["first seen", fmtTime(a.first_seen)],
      ["last seen", fmtTime(a.last_seen)],
    ];
    $("d-table").innerHTML = rows.map(([k, v]) => `<tr><td>${k}</td><td>${v}</td></tr>`).join("");
    const rc = $("relabel-class");
    rc.innerHTML = s.classes.map((c) => `<option${c === a.class ? " selected" : ""}>${esc(c)}</option>`).join("");
  }
  const editable = !s.load_error;
  ["goto", "delete", "relabel"].forEach((id) => { $(id).disabled = !editable; });

  const tl = $("tombstones");
  tl.innerHTML = "";
  $("tomb-count").textContent = s.tombstones.length ? `(${s.tombstones.length})` : "";
  s.tombstones.forEach((t) => {
    const li = document.createElement("li");
    li.dataset.id = t.id;
    li.innerHTML = `<b>#${t.id}</b> ${esc(t.class)} <span class="muted">by ${esc(t.deleted_by || "?")} ` +
      `${esc(t.deleted_at.replace("T", " "))}${t.reason ? " — " + esc(t.reason) : ""}</span>` +
      `<span class="spacer"></span>`;
    const b = document.createElement("button");
    b.textContent = "Restore";
    b.className = "restore";
    b.disabled = !editable;
    b.onclick = () => restore(t.id);
    li.appendChild(b);
    tl.appendChild(li);
  });

  const gl = $("goals");
  gl.innerHTML = "";
  s.goals.slice().reverse().slice(0, 12).forEach((g) => {
    const li = document.createElement("li");
    const st = g.deliveries.map((dv) => {
      const c = dv.delivered === true ? "ok" : dv.delivered === false ? "fail" : "unk";
      const mark = dv.delivered === true ? "✔" : dv.delivered === false ? "✘" : "?";
      return `<span class="${c}" title="${esc(dv.detail)}">${mark} ${esc(dv.sink)}</span>`;
    }).join(" ");
    li.innerHTML = `<span class="muted">${esc(g.time.slice(11, 19))}</span> #${g.artifact_id} ` +
      `→ (${g.x.toFixed(2)}, ${g.y.toFixed(2)}, ${(g.yaw * 180 / Math.PI).toFixed(0)}°) ${st || '<span class="muted">log only</span>'}`;
    gl.appendChild(li);
  });
  draw();
}

function esc(s) {
  return String(s).replace(/[&<>"']/g, (c) => ({ "&": "&amp;", "<": "&lt;", ">": "&gt;", '"': "&quot;", "'": "&#39;" }[c]));
}

function select(id) {
  ui.selected = id;
  hideMenu();
  render();
}

// ------------------------------------------------------------------ map drawing
const canvas = $("map");
const ctx = canvas.getContext("2d");

function worldToScreen(x, y) {
  const v = ui.view;
  return [v.tx + v.scale * x, v.ty - v.scale * y];
}
function screenToWorld(px, py) {
  const v = ui.view;
  return [(px - v.tx) / v.scale, (v.ty - py) / v.scale];
}
ui.worldToScreen = (x, y) => {  // page coordinates, for tests and tools
  const r = canvas.getBoundingClientRect();
  const [px, py] = worldToScreen(x, y);
  return [r.left + px, r.top + py];
};

function bounds() {
  const s = ui.state;
  const occ = s && s.occupancy;
  let xs = [], ys = [];
  if (occ && ui.img) {
    const [ox, oy] = occ.origin;
    xs.push(ox, ox + occ.width * occ.resolution);
    ys.push(oy, oy + occ.height * occ.resolution);
  }
  (s ? s.artifacts.concat(s.tombstones) : []).forEach((a) => {
    xs.push(a.position[0] - a.radius - 1, a.position[0] + a.radius + 1);
    ys.push(a.position[1] - a.radius - 1, a.position[1] + a.radius + 1);
  });
  if (!xs.length) { xs = [-5, 5]; ys = [-5, 5]; }
  return [Math.min(...xs), Math.min(...ys), Math.max(...xs), Math.max(...ys)];
}

function fit() {
  const [x0, y0, x1, y1] = bounds();
  const w = canvas.clientWidth, h = canvas.clientHeight;
  const scale = Math.min(w / Math.max(x1 - x0, 1), h / Math.max(y1 - y0, 1)) * 0.92;
  ui.view.scale = scale;
  ui.view.tx = w / 2 - scale * (x0 + x1) / 2;
  ui.view.ty = h / 2 + scale * (y0 + y1) / 2;
  ui.view.fitted = true;
}

function draw() {
  const dpr = window.devicePixelRatio || 1;
  const w = canvas.clientWidth, h = canvas.clientHeight;
  if (canvas.width !== Math.round(w * dpr) || canvas.height !== Math.round(h * dpr)) {
    canvas.width = Math.round(w * dpr);
    canvas.height = Math.round(h * dpr);
  }
  ctx.setTransform(dpr, 0, 0, dpr, 0, 0);
  ctx.clearRect(0, 0, w, h);
  const s = ui.state;
  if (!s) return;
  if (!ui.view.fitted && ui.ready) fit();
  const v = ui.view;
  if (ui.img && s.occupancy) {
    const o = s.occupancy;
    ctx.save();
    ctx.setTransform(dpr * v.scale, 0, 0, -dpr * v.scale, dpr * v.tx, dpr * v.ty);
    ctx.translate(o.origin[0], o.origin[1]);
    ctx.rotate(o.origin[2]);
    ctx.scale(1, -1);
    ctx.imageSmoothingEnabled = false;
    ctx.drawImage(ui.img, 0, -o.height * o.resolution, o.width * o.resolution, o.height * o.resolution);
    ctx.restore();
  } else {
    drawGrid(w, h);
  }
  // tombstones: dashed grey
  s.tombstones.forEach((t) => {
    const [px, py] = worldToScreen(t.position[0], t.position[1]);
    const r = Math.max(t.radius * v.scale, 4);
    ctx.setLineDash([4, 3]);
    ctx.strokeStyle = "#6b778a";
    ctx.lineWidth = 1.2;
    ctx.beginPath(); ctx.arc(px, py, r, 0, 2 * Math.PI); ctx.stroke();
    ctx.setLineDash([]);
    ctx.beginPath();
    ctx.moveTo(px - 4, py - 4); ctx.lineTo(px + 4, py + 4);
    ctx.moveTo(px + 4, py - 4); ctx.lineTo(px - 4, py + 4); ctx.stroke();
    ctx.font = "11px system-ui, DejaVu Sans, sans-serif";
    ctx.fillStyle = "#6b778a";
    ctx.textAlign = "center";
    ctx.fillText(`${t.class} #${t.id} (deleted)`, px, py - r - 5);
  });
  const vis = visible();
  vis.forEach((a) => {
    const [px, py] = worldToScreen(a.position[0], a.position[1]);
    const r = Math.max(a.radius * v.scale, 5);
    const selected = a.id === ui.selected;
    ctx.fillStyle = a.color + (selected ? "cc" : "88");
    ctx.strokeStyle = selected ? "#1f6feb" : "#1d2430";
    ctx.lineWidth = selected ? 3 : 1.2;
    ctx.beginPath(); ctx.arc(px, py, r, 0, 2 * Math.PI); ctx.fill(); ctx.stroke();
    // the side it was seen from: a short tick toward the observer
    const phi = a.view_angle;
    ctx.strokeStyle = "#1d2430"; ctx.lineWidth = 1.5;
    ctx.beginPath();
    ctx.moveTo(px - Math.cos(phi) * r, py + Math.sin(phi) * r);
    ctx.lineTo(px - Math.cos(phi) * (r + 8), py + Math.sin(phi) * (r + 8));
    ctx.stroke();
    ctx.font = (selected ? "bold " : "") + "12px system-ui, DejaVu Sans, sans-serif";
    const label = `${a.class} #${a.id}`;
    const tw = ctx.measureText(label).width;
    ctx.fillStyle = "#ffffffd0";
    ctx.fillRect(px - tw / 2 - 3, py - r - 18, tw + 6, 15);
    ctx.fillStyle = "#1d2430";
    ctx.textAlign = "center";
    ctx.fillText(label, px, py - r - 6);
  });
  // goals sent: arrows at the goal pose
  s.goals.slice(-5).forEach((g) => drawArrow(g.x, g.y, g.yaw, "#1f6feb"));
  const [x0, y0] = screenToWorld(0, h), [x1, y1] = screenToWorld(w, 0);
  $("map-info").textContent = `x ${x0.toFixed(1)} … ${x1.toFixed(1)} m, y ${y0.toFixed(1)} … ${y1.toFixed(1)} m` +
    (s.occupancy && ui.img ? `, occupancy ${s.occupancy.resolution} m/px` : ", metric grid");
}

function drawArrow(x, y, yaw, color) {
  const [px, py] = worldToScreen(x, y);
  const L = 18;
  const ex = px + Math.cos(yaw) * L, ey = py - Math.sin(yaw) * L;
  ctx.strokeStyle = color; ctx.fillStyle = color; ctx.lineWidth = 2.5;
  ctx.beginPath(); ctx.moveTo(px, py); ctx.lineTo(ex, ey); ctx.stroke();
  const a = Math.atan2(ey - py, ex - px);
  ctx.beginPath();
  ctx.moveTo(ex, ey);
  ctx.lineTo(ex - 7 * Math.cos(a - 0.5), ey - 7 * Math.sin(a - 0.5));
  ctx.lineTo(ex - 7 * Math.cos(a + 0.5), ey - 7 * Math.sin(a + 0.5));
  ctx.closePath(); ctx.fill();
  ctx.beginPath(); ctx.arc(px, py, 3.5, 0, 2 * Math.PI); ctx.fill();
}

function drawGrid(w, h) {
  ctx.fillStyle = "#f8f9fb";
  ctx.fillRect(0, 0, w, h);
  const v = ui.view;
  const steps = [0.1, 0.2, 0.5, 1, 2, 5, 10, 20, 50, 100];
  const step = steps.find((st) => st * v.scale >= 40) || 100;
  const [x0, y0] = screenToWorld(0, h), [x1, y1] = screenToWorld(w, 0);
  ctx.font = "11px system-ui, DejaVu Sans, sans-serif";
  ctx.fillStyle = "#6b778a";
  for (let x = Math.ceil(x0 / step) * step; x <= x1; x += step) {
    const [px] = worldToScreen(x, 0);
    ctx.strokeStyle = Math.abs(x) < 1e-9 ? "#8a94a6" : "#e1e5ec";
    ctx.lineWidth = 1;
    ctx.beginPath(); ctx.moveTo(px, 0); ctx.lineTo(px, h); ctx.stroke();
    ctx.fillText(`${+x.toFixed(2)} m`, px + 3, h - 22);
  }
  for (let y = Math.ceil(y0 / step) * step; y <= y1; y += step) {
    const [, py] = worldToScreen(0, y);
    ctx.strokeStyle = Math.abs(y) < 1e-9 ? "#8a94a6" : "#e1e5ec";
    ctx.beginPath(); ctx.moveTo(0, py); ctx.lineTo(w, py); ctx.stroke();
    ctx.fillText(`${+y.toFixed(2)} m`, 3, py - 3);
  }
}

// ------------------------------------------------------------------ map interaction
function hit(px, py) {
  let best = null, bestD = Infinity;
  visible().forEach((a) => {
    const [ax, ay] = worldToScreen(a.position[0], a.position[1]);
    const d = Math.hypot(ax - px, ay - py);
    const r = Math.max(a.radius * ui.view.scale, 5) + 4;
    if (d <= r && d < bestD) { best = a; bestD = d; }
  });
  return best;
}
function hitTomb(px, py) {
  return (ui.state ? ui.state.tombstones : []).find((t) => {
    const [ax, ay] = worldToScreen(t.position[0], t.position[1]);
    return Math.hypot(ax - px, ay - py) <= Math.max(t.radius * ui.view.scale, 5) + 4;
  });
}

let drag = null;
canvas.addEventListener("mousedown", (e) => {
  if (e.button !== 0) return;
  drag = { x: e.offsetX, y: e.offsetY, tx: ui.view.tx, ty: ui.view.ty, moved: false };
});
window.addEventListener("mousemove", (e) => {
  if (!drag) return;
  const r = canvas.getBoundingClientRect();
  const dx = e.clientX - r.left - drag.x, dy = e.clientY - r.top - drag.y;
  if (Math.abs(dx) + Math.abs(dy) > 3) drag.moved = true;
  if (drag.moved) { ui.view.tx = drag.tx + dx; ui.view.ty = drag.ty + dy; draw(); }
});
window.addEventListener("mouseup", (e) => {
  if (!drag) return;
  const d = drag; drag = null;
  if (d.moved || e.target !== canvas) return;
  const a = hit(e.offsetX, e.offsetY);
  hideMenu();
  if (a) select(a.id); else if (ui.selected !== null) select(null);
});
canvas.addEventListener("wheel", (e) => {
  e.preventDefault();
  const f = Math.exp(-e.deltaY * 0.0015);
  const v = ui.view;
  v.tx = e.offsetX - (e.offsetX - v.tx) * f;
  v.ty = e.offsetY - (e.offsetY - v.ty) * f;
  v.scale *= f;
  draw();
}, { passive: false });
canvas.addEventListener("dblclick", () => { ui.view.fitted = false; draw(); });
window.addEventListener("resize", draw);

// right-click menu, as in the paper's Rviz plugin
canvas.addEventListener("contextmenu", (e) => {
  e.preventDefault();
  const a = hit(e.offsetX, e.offsetY);
  const t = a ? null : hitTomb(e.offsetX, e.offsetY);
  if (!a && !t) { hideMenu(); return; }
  const m = $("menu");
  m.innerHTML = "";
  const item = (text, fn, cls) => {
    const d = document.createElement("div");
    d.textContent = text;
    if (cls) d.className = cls;
    if (fn) d.onclick = () => { hideMenu(); fn(); };
    m.appendChild(d);
  };
  if (a) {
    select(a.id);
    item(`#${a.id} ${a.class}`, null, "head");
    item("Go To", () => gotoArtifact(a.id));
    item("Delete", () => del(a.id));
    item("Relabel ▸", null, "head");
    ui.state.classes.filter((c) => c !== a.class).forEach((c) => item(c, () => relabel(a.id, c), "sub"));
  } else {
    item(`#${t.id} ${t.class} (deleted)`, null, "head");
    item("Restore", () => restore(t.id));
  }
  m.style.left = e.offsetX + 4 + "px";
  m.style.top = e.offsetY + 4 + "px";
  m.hidden = false;
});
function hideMenu() { $("menu").hidden = true; }
document.addEventListener("keydown", (e) => { if (e.key === "Escape") hideMenu(); });

// ------------------------------------------------------------------ controls
$("class-filter").onchange = (e) => { ui.filter = e.target.value; render(); };
$("goto").onclick = () => ui.selected !== null && gotoArtifact(ui.selected);
$("delete").onclick = () => ui.selected !== null && del(ui.selected);
$("relabel").onclick = () => {
  if (ui.selected === null) return;
  const cls = $("relabel-new").value.trim() || $("relabel-class").value;
  $("relabel-new").value = "";
  relabel(ui.selected, cls);
};
$("save").onclick = save;
$("reload").onclick = async () => {
  if (ui.state && ui.state.dirty && !confirm("Discard unsaved changes and reload from disk?")) return;
  try { setState(await api("POST", "/api/reload", {})); activity("reloaded from disk", "ok"); banner(""); }
  catch (e) { fail(e, "Reload"); }
};
$("operator").onchange = (e) => localStorage.setItem("artmap-operator", e.target.value.trim());

// save on close (fetch keepalive survives the page going away)
window.addEventListener("pagehide", () => {
  if (!ui.state || !ui.state.dirty) return;
  const headers = { "Content-Type": "application/json" };
  if (TOKEN) headers["X-Artmap-Token"] = TOKEN;
  fetch("/api/save", { method: "POST", headers, body: "{}", keepalive: true });
});

refresh(true);
setInterval(() => refresh(false), 2000);  // other tabs' and Rviz's edits show up here
