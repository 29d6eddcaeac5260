// pbrl labelling page: long-polls the run for the pending query, animates its episodes in step,
// and posts the person's answer. A query is a pair (buttons; with grades, one button per strength)
// or a ranking of K episodes (click in order or drag, ties allowed). No external assets.
"use strict";
const token = new URLSearchParams(location.search).get("token") || "";
const $ = (id) => document.getElementById(id);
const KEYS = { ArrowLeft: "first", ArrowRight: "second", e: "tie", E: "tie", c: "skip", C: "skip" };
const STEP_MS = { pendulum_xy: 25, copy_memory: 450 };  // Pendulum-xy at twice real time (dt 0.05 s)
const WAITING = "Waiting for the next pair…", OTHER = "That pair was answered in another tab (or timed out).";
let version = -1, query = null, busy = false, playing = true, frame = 0, t0 = 0, lastTick = 0;
let placed = [];  // a ranking in progress: [{pos, tied}] best first; tied: equal to the entry before it
const isRanking = (q) => !!q && q.kind === "ranking";
const episodesOf = (q) => (isRanking(q) ? q.items : [q.a, q.b]);
const stepsOf = (q) => Math.max(...episodesOf(q).map((e) => e.steps));
const LETTERS = "ABCDEFGHIJKLMNOPQRSTUVWXYZ";
window.pbrl = { shown: {}, answered: {} };  // for tests and latency measurements: performance.now() per query id

const nameBox = $("labeler");
nameBox.value = localStorage.getItem("pbrl-labeler") || "";
nameBox.addEventListener("change", () => localStorage.setItem("pbrl-labeler", nameBox.value.trim()));

function api(path) { return path + (path.includes("?") ? "&" : "?") + "token=" + encodeURIComponent(token); }

async function poll() {
  for (;;) {
    try {
      const r = await fetch(api("/api/state?since=" + version), { cache: "no-store" });
      if (!r.ok) { notice(r.status === 403 ? "This page needs the full URL the run printed (with its token)." : "Server error " + r.status); await sleep(2000); continue; }
      const s = await r.json();
      if ($("notice").textContent.startsWith("Lost the connection")) notice("");
      version = s.version;
      render(s);
      if (s.done) return;
    } catch (e) {
      notice("Lost the connection to the run; retrying…");
      await sleep(1000);
    }
  }
}

function render(s) {
  $("question").textContent = (s.query && s.query.question) || s.question || "Which episode is better?";
  if (!nameBox.value && s.labeler) nameBox.placeholder = s.labeler;
  const p = s.progress || {}, parts = [];
  if (p.generation !== undefined) parts.push("generation " + p.generation);
  if (p.pair !== undefined && p.pairs !== undefined) parts.push("pair " + (p.pair + 1) + " of " + p.pairs);
  parts.push(p.answered + " answered");
  if (p.mean_response_s !== null && p.mean_response_s !== undefined) parts.push(p.mean_response_s.toFixed(1) + " s per answer on average");
  $("progress").textContent = parts.join(" · ");
  const q = s.query;
  if (s.done) { setQuery(null); notice(s.message || "The run has finished. Thank you!"); return; }
  if (!q) {
    if (query) { const mine = busy; setQuery(null); notice(mine ? WAITING : OTHER); }
    else if (!busy && !$("notice").textContent) notice(WAITING);
    return;
  }
  if (!query || q.id !== query.id) {
    if (query && !busy) notice(OTHER);  // it went away without this tab's answer
    else if ($("notice").textContent === WAITING) notice("");
    setQuery(q);
  }
}

function setQuery(q) {
  query = q; busy = false;
  const ranking = isRanking(q), pairQ = q && !ranking, graded = pairQ && (q.grades || []).length > 0;
  $("pair").hidden = ranking; $("ranking").hidden = !ranking;
  $("answers").hidden = graded || ranking; $("graded").hidden = !graded;
  const pair = $("pair"), box = $("ranking");
  pair.dataset.queryId = pairQ ? q.id : "";
  pair.dataset.generation = pairQ ? q.generation : "";
  pair.dataset.preference = pairQ ? q.preference : "";
  pair.dataset.episodeA = pairQ ? q.a.episode : "";
  pair.dataset.episodeB = pairQ ? q.b.episode : "";
  box.dataset.queryId = ranking ? q.id : "";
  box.dataset.generation = ranking ? q.generation : "";
  box.dataset.preference = ranking ? q.preference : "";
  box.dataset.episodes = ranking ? q.items.map((e) => e.episode).join(",") : "";
  $("left-episode").textContent = pairQ ? "(episode " + q.a.episode + ")" : "";
  $("right-episode").textContent = pairQ ? "(episode " + q.b.episode + ")" : "";
  for (const b of document.querySelectorAll("button.answer")) b.disabled = !pairQ;
  buildGraded(graded ? q.grades : []);
  buildItems(ranking ? q.items : []);
  placed = []; renderOrder();
  $("scrub").max = Math.max(0, (q ? stepsOf(q) : 0) - 1);
  restart();
  if (q) window.pbrl.shown[q.id] = performance.now();
  else { clear($("left")); clear($("right")); }
}

// --- graded pairs: one button per strength and side, strongest outermost -----------------------
function gradedButtons(names) {
  const g = names.length, out = [];
  for (let k = g; k >= 1; k--) out.push({ label: "first", grade: k, text: "Left " + names[k - 1] });
  out.push({ label: "tie", grade: 0, text: "Equal" });
  for (let k = 1; k <= g; k++) out.push({ label: "second", grade: k, text: "Right " + names[k - 1] });
  return out;
}
function buildGraded(names) {
  const box = $("graded");
  box.replaceChildren();
  if (!names.length) return;
  gradedButtons(names).forEach((b, i) => {
    const el = document.createElement("button");
    el.type = "button"; el.className = "graded"; el.dataset.label = b.label; el.dataset.grade = b.grade;
    el.setAttribute("aria-label", b.text);
    el.append(b.text + " ");
    const kbd = document.createElement("kbd"); kbd.setAttribute("aria-hidden", "true"); kbd.textContent = String(i + 1);
    el.append(kbd);
    el.addEventListener("click", () => answer(b.label, { grade: b.grade }));
    box.append(el);
  });
  const skip = document.createElement("button");
  skip.type = "button"; skip.className = "graded"; skip.setAttribute("aria-label", "Can't tell");
  skip.append("Can't tell ");
  const kbd = document.createElement("kbd"); kbd.setAttribute("aria-hidden", "true"); kbd.textContent = "C";
  skip.append(kbd);
  skip.addEventListener("click", () => answer("skip", { grade: 0 }));
  box.append(skip);
}
function gradedKey(e) {  // digits: the buttons left to right; E equal; arrows: "better" on that side
  const names = query.grades, n = 2 * names.length + 1, list = gradedButtons(names);
  const d = digit(e);
  if (d >= 1 && d <= n) return list[d - 1];
  if (e.key === "e" || e.key === "E") return { label: "tie", grade: 0 };
  if (e.key === "c" || e.key === "C") return { label: "skip", grade: 0 };
  const better = names.indexOf("better") + 1;
  if (e.key === "ArrowLeft") return { label: "first", grade: better };
  if (e.key === "ArrowRight") return { label: "second", grade: better };
  return null;
}
function digit(e) { const m = /^Digit([0-9])$/.exec(e.code || ""); return m ? Number(m[1]) : (/^[0-9]$/.test(e.key) ? Number(e.key) : -1); }

// --- rankings: click in order (Shift: tied with the one before), drag to reorder ----------------
function buildItems(items) {
  const box = $("items");
  box.replaceChildren();
  items.forEach((ep, pos) => {
    const sec = document.createElement("section");
    sec.className = "item"; sec.dataset.position = pos; sec.setAttribute("role", "button");
    sec.setAttribute("aria-label", "episode " + LETTERS[pos]);
    const h = document.createElement("h2");
    h.textContent = LETTERS[pos] + " ";
    const sub = document.createElement("span"); sub.className = "episode"; sub.textContent = "(episode " + ep.episode + ") ";
    const kbd = document.createElement("kbd"); kbd.setAttribute("aria-hidden", "true"); kbd.textContent = String(pos + 1);
    const badge = document.createElement("span"); badge.className = "rank";
    h.append(sub, kbd, badge);
    const c = document.createElement("canvas"); c.width = 500; c.height = 500; c.setAttribute("aria-label", "episode " + LETTERS[pos]);
    sec.append(h, c);
    sec.addEventListener("click", (e) => place(pos, e.shiftKey));
    box.append(sec);
  });
}
function place(pos, tied) {
  if (!isRanking(query) || busy || placed.some((p) => p.pos === pos)) return;
  if (query.top && placed.length >= query.top && !tied) return;  // a top-m query ranks m (more only tied with the m-th)
  placed.push({ pos: pos, tied: tied && placed.length > 0 });
  renderOrder();
}
function rankingAnswer() {  // {order, groups}; a full ranking's last episode follows by itself
  const order = placed.map((p) => p.pos), groups = [];
  placed.forEach((p, i) => groups.push(i === 0 ? 0 : groups[i - 1] + (p.tied ? 0 : 1)));
  if (!query.top && order.length === query.items.length - 1) {
    order.push(query.items.findIndex((_, i) => !order.includes(i)));
    groups.push(groups.length ? groups[groups.length - 1] + 1 : 0);
  }
  return { order: order, groups: groups };
}
function complete() {
  const k = query.items.length, m = query.top;
  if (!m) return placed.length >= k - 1;
  const { groups } = rankingAnswer();
  return placed.length >= m && groups[groups.length - 1] === groups[m - 1];  // the server's rule (session.shape_of)
}
function renderOrder() {
  const list = $("order");
  list.replaceChildren();
  if (!isRanking(query)) return;
  if (placed.length) placed[0].tied = false;
  const { groups } = rankingAnswer();
  placed.forEach((p, i) => {
    const li = document.createElement("li");
    li.draggable = true; li.dataset.position = p.pos; li.dataset.index = i;
    li.className = p.tied ? "tied" : "";
    li.textContent = (p.tied ? "= " : "") + LETTERS[p.pos] + " (episode " + query.items[p.pos].episode + ")";
    if (i > 0) {
      const t = document.createElement("button");
      t.type = "button"; t.textContent = p.tied ? "untie" : "tie";
      t.setAttribute("aria-label", (p.tied ? "untie " : "tie ") + LETTERS[p.pos] + " with the one before");
      t.addEventListener("click", (e) => { e.stopPropagation(); p.tied = !p.tied; renderOrder(); });
      li.append(t);
    }
    li.addEventListener("dragstart", (e) => { e.dataTransfer.setData("text/plain", String(i)); });
    li.addEventListener("dragover", (e) => e.preventDefault());
    li.addEventListener("drop", (e) => {
      e.preventDefault();
      const from = Number(e.dataTransfer.getData("text/plain"));
      if (Number.isInteger(from) && from !== i) { const [m] = placed.splice(from, 1); placed.splice(i, 0, m); renderOrder(); }
    });
    list.append(li);
  });
  for (const sec of document.querySelectorAll(".item")) {
    const i = placed.findIndex((p) => p.pos === Number(sec.dataset.position));
    sec.classList.toggle("placed", i >= 0);
    sec.querySelector(".rank").textContent = i >= 0 ? "#" + (groups[i] + 1) : "";
  }
  $("submit-ranking").disabled = busy || !complete();
  $("undo").disabled = $("clear").disabled = busy || !placed.length;
  $("skip-ranking").disabled = busy;
  $("ranking").dataset.order = placed.map((p) => p.pos).join(",");
}
function submitRanking() { if (isRanking(query) && complete()) answer("ranked", rankingAnswer()); }

async function answer(label, extra) {
  if (!query || busy) return;
  busy = true;
  const id = query.id;
  for (const b of document.querySelectorAll("button.answer, button.graded, #rank-buttons button")) b.disabled = true;
  window.pbrl.answered[id] = performance.now();
  try {
    const r = await fetch(api("/api/answer"), {
      method: "POST", headers: { "Content-Type": "application/json" },
      body: JSON.stringify({ query_id: id, label: label, labeler: nameBox.value.trim(), ...(extra || {}) }),
    });
    if (r.status === 409) notice("That pair was already answered (another tab?); showing the next one.");
    else if (r.status === 503) { notice("Not recorded: " + ((await r.json().catch(() => ({}))).error || "the run is stopping")); return; }
    else if (!r.ok) { notice("The run refused the answer: " + (await r.text())); busy = false; setQuery(query); return; }
    else notice("");
  } catch (e) { notice("Could not send the answer; try again."); busy = false; setQuery(query); return; }
  if (query && query.id === id) { /* the next pair arrives through the poll */ }
}

// --- animation --------------------------------------------------------------------------
function restart() { frame = 0; t0 = performance.now(); playing = true; updatePlay(); draw(); }
function updatePlay() { const b = $("play"); b.firstChild.textContent = playing ? "Pause " : "Play "; b.setAttribute("aria-label", playing ? "Pause" : "Play"); }
function tick(now) {
  if (query && playing) {
    const steps = stepsOf(query);
    const f = Math.min(steps - 1, Math.floor((now - t0) / (STEP_MS[query.task] || 100)));
    if (f !== frame) { frame = f; draw(); }
    if (frame >= steps - 1) { playing = false; updatePlay(); }
  }
  requestAnimationFrame(tick);
}
function draw() {
  $("scrub").value = frame;
  if (!query) { $("step").textContent = ""; return; }
  $("step").textContent = "step " + frame + " / " + (stepsOf(query) - 1);
  const lim = limits(query), canvases = isRanking(query) ? [...document.querySelectorAll(".item canvas")] : [$("left"), $("right")];
  episodesOf(query).forEach((ep, i) => drawEpisode(canvases[i], query.task, ep, frame, lim));  // all in step
}
function clear(c) { const g = c.getContext("2d"); g.fillStyle = "#fff"; g.fillRect(0, 0, c.width, c.height); }

function row(values, dim, t) { return values.slice(t * dim, (t + 1) * dim); }

function drawEpisode(c, task, ep, t, lim) {
  clear(c);
  t = Math.min(t, ep.steps - 1);
  if (task === "pendulum_xy") drawPendulum(c, row(ep.observations, ep.obs_dim, t), row(ep.actions, ep.act_dim, t)[0]);
  else drawTraces(c, ep, t, lim);
}

// As gymnasium renders Pendulum-v1: 500 px for [-2.2, 2.2], a rod of length 1 and width 0.2 in
// (204, 77, 77), round ends, the torque as a curved arrow of size |u|/2 (counter-clockwise for
// u > 0), the black axle. theta = 0 is upright; the bob is at (-sin, cos) with y up.
function drawPendulum(c, obs, u) {
  const g = c.getContext("2d"), scale = c.width / 4.4, o = c.width / 2;
  const cos = obs[0], sin = obs[1], x = o - sin * scale, y = o - cos * scale, w = 0.2 * scale;
  g.strokeStyle = g.fillStyle = "rgb(204,77,77)";
  g.lineWidth = w; g.lineCap = "round";
  g.beginPath(); g.moveTo(o, o); g.lineTo(x, y); g.stroke();
  if (u !== undefined && Math.abs(u) > 1e-3) {
    const r = scale * Math.abs(u) / 4, ccw = u > 0;  // canvas angles run clockwise (y down)
    const a0 = ccw ? 0.35 * Math.PI : 0.65 * Math.PI, a1 = ccw ? -1.1 * Math.PI : 2.1 * Math.PI;
    g.strokeStyle = g.fillStyle = "#000"; g.lineWidth = Math.max(2, r * 0.18); g.lineCap = "butt";
    g.beginPath(); g.arc(o, o, r, a0, a1, ccw); g.stroke();
    const ex = o + r * Math.cos(a1), ey = o + r * Math.sin(a1), dir = a1 + (ccw ? -Math.PI / 2 : Math.PI / 2);
    const h = Math.max(6, r * 0.45);
    g.beginPath();
    g.moveTo(ex + h * Math.cos(dir), ey + h * Math.sin(dir));
    g.lineTo(ex + 0.5 * h * Math.cos(dir + 2.2), ey + 0.5 * h * Math.sin(dir + 2.2));
    g.lineTo(ex + 0.5 * h * Math.cos(dir - 2.2), ey + 0.5 * h * Math.sin(dir - 2.2));
    g.closePath(); g.fill();
  }
  g.fillStyle = "#000"; g.beginPath(); g.arc(o, o, 0.05 * scale, 0, 2 * Math.PI); g.fill();
  g.fillStyle = "#333"; g.font = "14px system-ui, sans-serif";
  g.fillText("torque " + (u === undefined ? "" : u.toFixed(2)), 10, c.height - 12);
}

function limits(q) {
  let lo = 0, hi = 1;
  for (const ep of episodesOf(q)) for (const v of ep.observations.concat(ep.actions)) { if (isFinite(v)) { lo = Math.min(lo, v); hi = Math.max(hi, v); } }
  const pad = 0.08 * (hi - lo);
  return [lo - pad, hi + pad];
}

// Observation and action traces up to step t (Copy Memory, and any task without its own drawing).
function drawTraces(c, ep, t, lim) {
  const g = c.getContext("2d"), W = c.width, H = c.height, L = 50, R = 15, T = 20, B = 60;
  const sx = (i) => L + (ep.steps > 1 ? i / (ep.steps - 1) : 0.5) * (W - L - R);
  const sy = (v) => T + (lim[1] - v) / (lim[1] - lim[0]) * (H - T - B);
  g.strokeStyle = "#ddd"; g.lineWidth = 1; g.fillStyle = "#555"; g.font = "13px system-ui, sans-serif";
  for (let i = 0; i < ep.steps; i++) { g.beginPath(); g.moveTo(sx(i), T); g.lineTo(sx(i), H - B); g.stroke(); g.fillText(String(i), sx(i) - 4, H - B + 16); }
  for (const v of [0, 0.5, 1]) { g.beginPath(); g.moveTo(L, sy(v)); g.lineTo(W - R, sy(v)); g.stroke(); g.fillText(v.toFixed(1), 10, sy(v) + 4); }
  g.fillText("step", W / 2 - 12, H - B + 34);
  const series = [];
  for (let d = 0; d < ep.obs_dim; d++) series.push([ep.observations, ep.obs_dim, d, "rgb(90,140,220)", ep.obs_dim > 1 ? "observation " + d : "observation"]);
  for (let d = 0; d < ep.act_dim; d++) series.push([ep.actions, ep.act_dim, d, "rgb(230,120,20)", ep.act_dim > 1 ? "action " + d : "action"]);
  series.forEach(([values, dim, d, colour, name], k) => {
    g.strokeStyle = g.fillStyle = colour; g.lineWidth = 3;
    g.beginPath();
    for (let i = 0; i <= t; i++) { const v = values[i * dim + d]; if (i === 0) g.moveTo(sx(i), sy(v)); else g.lineTo(sx(i), sy(v)); }
    g.stroke();
    for (let i = 0; i <= t; i++) { g.beginPath(); g.arc(sx(i), sy(values[i * dim + d]), 5, 0, 2 * Math.PI); g.fill(); }
    g.fillRect(L + k * 150, H - 18, 14, 10); g.fillStyle = "#333"; g.fillText(name, L + k * 150 + 20, H - 9);
  });
}

function notice(text) { $("notice").textContent = text; }
function sleep(ms) { return new Promise((r) => setTimeout(r, ms)); }

for (const b of document.querySelectorAll("button.answer")) { b.disabled = true; b.addEventListener("click", () => answer(b.dataset.label)); }
$("play").addEventListener("click", () => { if (!query) return; if (!playing && frame >= stepsOf(query) - 1) { restart(); return; } playing = !playing; t0 = performance.now() - frame * (STEP_MS[query.task] || 100); updatePlay(); });
$("undo").addEventListener("click", () => { if (!busy) { placed.pop(); renderOrder(); } });
$("clear").addEventListener("click", () => { if (!busy) { placed = []; renderOrder(); } });
$("submit-ranking").addEventListener("click", submitRanking);
$("skip-ranking").addEventListener("click", () => { if (isRanking(query)) answer("skip"); });
$("replay").addEventListener("click", () => { if (query) restart(); });
$("scrub").addEventListener("input", (e) => { playing = false; updatePlay(); frame = Number(e.target.value); draw(); });
document.addEventListener("keydown", (e) => {
  if (e.target === nameBox || e.ctrlKey || e.metaKey || e.altKey) return;
  if (isRanking(query)) {
    const d = digit(e);
    if (d >= 1 && d <= query.items.length) { e.preventDefault(); place(d - 1, e.shiftKey); return; }
    if (e.key === "Backspace") { e.preventDefault(); $("undo").click(); return; }
    if (e.key === "Enter") { e.preventDefault(); submitRanking(); return; }
    if (e.key === "c" || e.key === "C") { e.preventDefault(); answer("skip"); return; }
  } else if (query && (query.grades || []).length) {
    const b = gradedKey(e);
    if (b) { e.preventDefault(); answer(b.label, { grade: b.grade }); return; }
  } else if (KEYS[e.key]) { e.preventDefault(); answer(KEYS[e.key]); return; }
  if (e.key === " ") { e.preventDefault(); $("play").click(); }
  else if (e.key === "r" || e.key === "R") { e.preventDefault(); $("replay").click(); }
});
requestAnimationFrame(tick);
poll();
