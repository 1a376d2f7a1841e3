// The kinetrace web page, part 3 of 3: the jobs with live progress, and for one job
// everything a rig TD judges a clip by: settings and warnings, frame states, the charts
// (checks.js), the frames (filtered, check results worst first) and the viewer (viewer.js).
// Plain DOM and SVG code, no framework and nothing loaded from elsewhere. The page never
// holds the access token: it logs in once (POST /v1/session sets an HttpOnly cookie) and
// every request, EventSource and image after that carries the cookie.

const jobs = new Map();        // id -> job view
const allFrames = new Map();   // id -> every frame row of the job (for charts, filters, the viewer)
const specs = new Map();       // id -> the job document with its defaults (GET /v1/jobs/{id}/spec)
const reports = new Map();     // id -> report.json (settings as run, warnings), once written
const PAGE = 60;               // frame cards per "show more" step
const MAX_CHART_FRAMES = 20000; // frames read for charts; beyond this the charts show the first ones
let shownFrames = PAGE;
let selected = (location.hash.match(/job=([^&]+)/) || [])[1] || null;
const filter = { failedOnly: false, check: "" };
// How far one slab of a joint region may move, in multiples of the local volume limit: the
// server writes jobs::checks::SLAB_ALLOWANCE here when it serves the script.
const SLAB_ALLOWANCE = Number("__SLAB_ALLOWANCE__");

class Unauthorized extends Error {}

async function api(path, options = {}) {
  const r = await fetch(path, Object.assign({ credentials: "same-origin" }, options));
  if (r.status === 401) { showLogin(); throw new Unauthorized("log in first"); }
  if (!r.ok) {
    let msg = r.status + " " + r.statusText;
    try { const body = await r.json(); msg = body.error || msg; } catch (e) { /* not JSON */ }
    throw new Error(msg);
  }
  return r.status === 204 ? null : r.json();
}

function el(tag, attrs = {}, ...children) {
  const e = document.createElement(tag);
  for (const [k, v] of Object.entries(attrs)) {
    if (v === undefined || v === null || v === false) continue;
    if (k === "class") e.className = v; else if (k.startsWith("on")) e.addEventListener(k.slice(2), v);
    else e.setAttribute(k, v);
  }
  for (const c of children) if (c !== null && c !== undefined) e.append(c instanceof Node ? c : document.createTextNode(String(c)));
  return e;
}

function stateBadge(state) { return el("span", { class: "state " + state, "data-state": state }, state); }

function bar(fraction) {
  const b = el("span", { class: "bar" }, el("div"));
  b.firstChild.style.width = Math.round(Math.max(0, Math.min(1, fraction)) * 100) + "%";
  return b;
}

function fmt(v, digits = 3) {
  if (v === null || v === undefined || Number.isNaN(v)) return "\u2013";
  if (Math.abs(v) >= 1000) return Math.round(v).toString();
  return Number(v.toPrecision(digits)).toString();
}

function duration(s) {
  if (!Number.isFinite(s)) return "\u2013";
  if (s < 60) return s.toFixed(s < 10 ? 1 : 0) + " s";
  if (s < 3600) return Math.floor(s / 60) + " min " + Math.round(s % 60) + " s";
  return Math.floor(s / 3600) + " h " + Math.round((s % 3600) / 60) + " min";
}

// ---------------------------------------------------------------- login

function showLogin() {
  document.getElementById("app").hidden = true;
  document.getElementById("viewer").hidden = true;
  document.getElementById("login").hidden = false;
  document.getElementById("logout").hidden = true;
  document.getElementById("conn").textContent = "not logged in";
  document.getElementById("token").focus();
}

document.getElementById("login-form").addEventListener("submit", async (ev) => {
  ev.preventDefault();
  const input = document.getElementById("token");
  const error = document.getElementById("login-error");
  error.textContent = "";
  try {
    await api("/v1/session", { method: "POST", headers: { "Content-Type": "application/json" },
                               body: JSON.stringify({ token: input.value }) });
    input.value = "";
    startApp(true);
  } catch (e) {
    error.textContent = e instanceof Unauthorized ? "the access token is wrong" : e.message;
    document.getElementById("login").hidden = false;
  }
});

document.getElementById("logout").addEventListener("click", async () => {
  await fetch("/v1/session", { method: "DELETE", credentials: "same-origin" });
  if (events) { events.close(); events = null; }
  showLogin();
});

// ---------------------------------------------------------------- the job list

function renderList() {
  const body = document.getElementById("jobs");
  body.replaceChildren();
  const list = [...jobs.values()].sort((a, b) => b.created_at - a.created_at);
  if (list.length === 0) {
    body.append(el("tr", {}, el("td", { colspan: 4, class: "empty" }, "No jobs yet. Submit one with `kinetrace submit JOB.json --server URL`.")));
    return;
  }
  for (const j of list) {
    const f = j.frames;
    const row = el("tr", { class: "job" + (j.id === selected ? " selected" : ""), "data-job": j.id, onclick: () => select(j.id) },
      el("td", {}, el("div", {}, j.name), el("div", { class: "muted" }, j.id.slice(0, 8))),
      el("td", {}, stateBadge(j.state)),
      el("td", {}, bar(j.progress), " ", el("span", { class: "muted" }, f.done + "/" + f.total)),
      el("td", {}, f.checks_failed ? el("span", { class: "error" }, f.checks_failed + " frame(s) failed") : (f.done ? "passed" : "")));
    body.append(row);
  }
}

// Every frame row of a job, page by page (the API's pages are at most 1000).
async function fetchFrames(id, total) {
  const out = [];
  const want = Math.min(total, MAX_CHART_FRAMES);
  while (out.length < want) {
    const page = await api("/v1/jobs/" + id + "/frames?limit=1000&offset=" + out.length);
    if (page.frames.length === 0) break;
    out.push(...page.frames);
  }
  return out;
}

async function refreshJob(id) {
  try { jobs.set(id, await api("/v1/jobs/" + id)); } catch (e) { return; }
  renderList();
  if (id !== selected) return;
  const j = jobs.get(id);
  try {
    if (!specs.has(id)) specs.set(id, await api("/v1/jobs/" + id + "/spec"));
  } catch (e) { /* drawn without thresholds */ }
  if (!reports.has(id) && j.state !== "queued") {
    try { reports.set(id, await api("/v1/jobs/" + id + "/report")); } catch (e) { /* not written yet */ }
  }
  // The frame rows: again when the job changed, but while it runs at most every
  // framesInterval (one page of 1000 rows a second of it), with one trailing read, so a long
  // job's page does not read all its rows at every finished frame.
  const last = framesFetchedAt.get(id);
  const wait = last ? last.at + framesInterval(j.frames.total) - Date.now() : 0;
  if (!last || (last.version !== j.version && (j.state !== "running" || wait <= 0))) {
    try {
      allFrames.set(id, await fetchFrames(id, j.frames.total));
      framesFetchedAt.set(id, { at: Date.now(), version: j.version });
    } catch (e) { /* keep the last */ }
  } else if (last.version !== j.version && !trailing.has(id)) {
    trailing.set(id, setTimeout(() => { trailing.delete(id); refreshJob(id); }, wait));
  }
  if (id === selected) renderDetail(j, allFrames.get(id) || []);
}

const framesFetchedAt = new Map(); // id -> { at, version } of the last read of its frame rows
const trailing = new Map();        // id -> the timer of a read put off by framesInterval
function framesInterval(total) { return Math.max(1000, total); } // ms: 1 s per 1000 frames, at least 1 s

async function refreshAll() {
  try {
    const page = await api("/v1/jobs?limit=100");
    for (const j of page.jobs) jobs.set(j.id, Object.assign(jobs.get(j.id) || {}, j));
    renderList();
    if (selected) refreshJob(selected);
  } catch (e) {
    if (!(e instanceof Unauthorized)) document.getElementById("conn").textContent = "cannot list jobs: " + e.message;
  }
}

function select(id) {
  if (id !== selected) { shownFrames = PAGE; filter.failedOnly = false; filter.check = ""; }
  selected = id;
  location.hash = "job=" + id;
  renderList();
  refreshJob(id);
}

// ---------------------------------------------------------------- one job

// Frame states as one strip of runs, and a legend of its colours.
function stateStrip(j) {
  const strip = el("div", { class: "strip", title: "frame states" });
  for (const s of j.frame_states || []) {
    const part = el("span", { class: "state " + s.state, title: "frames " + s.first + "-" + s.last + ": " + s.state });
    part.style.flexGrow = s.count;
    strip.append(part);
  }
  return strip;
}

function legend() {
  const item = (cls, text, title) => el("span", { title }, el("span", { class: "swatch state " + cls }), text);
  return el("div", { class: "legend" },
    item("queued", "queued", "waiting for a worker"), item("running", "running", "being rendered now"),
    item("done", "done", "rendered; see its checks"), item("failed", "failed", "the render stopped with an error"),
    item("canceled", "canceled", "canceled before it was rendered"),
    el("span", { title: "a done frame one of whose checks failed" }, el("span", { class: "swatch state checks-failed" }),
      "check failed (points in the charts, card borders)"));
}

function settingsBlock(j, spec, report) {
  const dl = el("dl", { class: "settings" });
  const add = (k, v) => { if (v !== undefined && v !== null && v !== "") dl.append(el("div", {}, el("dt", {}, k), el("dd", {}, v))); };
  const s = report && report.settings;
  const r = spec && spec.render;
  if (spec) add("frames", spec.frames + " at " + spec.fps + " fps");
  if (r) add("image", r.width + " \u00d7 " + r.height + ", " + r.spp + " spp");
  add("rig", spec && spec.rig && spec.rig.path);
  add("clip", report ? report.clip : spec && spec.clip && (spec.clip.kind || spec.clip.path));
  add("skinning", s ? s.skinning : spec && spec.skinning);
  if (s && s.motion_blur) add("motion blur", JSON.stringify(s.motion_blur));
  if (spec && spec.checks) {
    const c = spec.checks, pct = v => v == null ? "off" : (v * 100).toFixed(1) + "%";
    add("volume change", pct(c.max_volume_change));
    add("local volume change", pct(c.max_local_volume_change));
    add("min cross-section", c.min_cross_section_ratio == null ? "off" : fmt(c.min_cross_section_ratio));
    add("intersections", c.intersections ? "on, collisions beyond " + pct(c.max_intersection_length) : "off");
    add("joint limits", c.joint_limits ? "on, " + c.joint_limit_tolerance_deg + "\u00b0 tolerance" : "off");
  }
  if (report && report.camera) add("camera", report.camera.kind || report.camera.mode);
  return dl;
}

// The running frame: how long it has run (since the job's last change, the event that
// started it) against the mean of the frames done so far, and the ETA of the rest.
function runningBlock(j, frames) {
  if (j.state !== "running") return null;
  const running = frames.filter(f => f.state === "running");
  const times = frames.filter(f => f.state === "done" && !f.skipped && f.timings_ms && f.timings_ms.total).map(f => f.timings_ms.total / 1000);
  const mean = times.length ? times.reduce((a, b) => a + b, 0) / times.length : null;
  const left = j.frames.queued + j.frames.running;
  const box = el("div", { class: "run-progress", "data-running": running.map(f => f.frame).join(",") });
  for (const f of running) {
    const since = Math.max(0, Date.now() / 1000 - j.updated_at);
    const frac = mean ? Math.min(0.99, since / mean) : 0;
    box.append(el("div", {}, "frame " + f.frame + " rendering ", bar(frac), " ",
      el("span", { class: "muted" }, duration(since) + (mean ? " of about " + duration(mean) : ""))));
  }
  box.append(el("div", { class: "muted", "data-eta": mean ? Math.round(mean * left) : "" },
    left + " frame(s) to go" + (mean ? " \u00b7 ETA " + duration(mean * left) + " (" + duration(mean) + " a frame so far)" : " \u00b7 ETA after the first frame")));
  return box;
}

// A place for the motion report (`<name>.motion.html`), linked when the job view names it.
function motionLink(j) {
  const href = j.motion_report || (j.links && j.links.motion);
  return href ? el("a", { href, "data-link": "motion" }, "motion report") : null;
}

// The detail is redrawn as frames finish; not while a button is being pressed or the check
// filter is open (a redraw would swallow the click or close the list): then once after.
let pointerDown = false, redrawLater = null;
document.addEventListener("pointerdown", () => { pointerDown = true; });
document.addEventListener("pointerup", () => { pointerDown = false; setTimeout(flushRedraw, 0); });
document.addEventListener("focusout", () => setTimeout(flushRedraw, 0));
function flushRedraw() { if (redrawLater && !busy()) { const [j, f] = redrawLater; redrawLater = null; renderDetail(j, f); } }
function busy() {
  const a = document.activeElement;
  return pointerDown || (a && a.tagName === "SELECT" && document.getElementById("detail").contains(a));
}

function renderDetail(j, frames, now = false) {
  if (!now && busy()) { redrawLater = [j, frames]; return; }
  redrawLater = null;
  const d = document.getElementById("detail");
  const scroll = window.scrollY;
  d.replaceChildren();
  const spec = specs.get(j.id), report = reports.get(j.id);
  d.append(el("div", {}, el("h2", {}, j.name, " ", stateBadge(j.state)),
    el("div", { class: "muted" }, j.id + " \u00b7 priority " + j.priority + " \u00b7 " + j.frames.done + " of " + j.frames.total +
      " frames" + (j.elapsed_seconds != null ? " \u00b7 " + duration(j.elapsed_seconds) : "") + (j.attempts > 1 ? " \u00b7 attempt " + j.attempts : ""))));
  if (j.error) d.append(el("p", { class: "error" }, j.error));
  const actions = el("p", {});
  if (j.state === "queued" || j.state === "running")
    actions.append(el("button", { onclick: () => api("/v1/jobs/" + j.id + "/cancel", { method: "POST" }).then(() => refreshJob(j.id)) }, "Cancel"), " ");
  if (j.state === "failed" || j.state === "canceled")
    actions.append(el("button", { onclick: () => api("/v1/jobs/" + j.id + "/retry", { method: "POST" }).then(() => refreshJob(j.id)) }, "Retry"), " ");
  if (j.state !== "queued" && j.state !== "running")
    actions.append(el("button", { class: "delete", onclick: () => {
      if (!confirm("Delete job " + j.name + " and its frames from the server?")) return;
      api("/v1/jobs/" + j.id, { method: "DELETE" }).then(() => { location.hash = ""; location.reload(); });
    } }, "Delete"), " ");
  if (report) actions.append(el("a", { href: "/v1/jobs/" + j.id + "/report" }, "report.json"), " ");
  actions.append(el("a", { href: "/v1/jobs/" + j.id + "/spec" }, "job settings"), " ");
  const motion = motionLink(j);
  if (motion) actions.append(motion);
  d.append(actions);

  d.append(settingsBlock(j, spec, report));
  const warnings = (report && report.warnings) || [];
  if (warnings.length) d.append(el("h3", {}, "Warnings"), el("ul", { class: "warnings", "data-warnings": warnings.length }, ...warnings.map(w => el("li", {}, w))));

  d.append(el("h3", {}, "Frames"), stateStrip(j), legend());
  const run = runningBlock(j, frames);
  if (run) d.append(run);

  const done = frames.filter(f => f.state === "done");
  if (done.length) {
    const charts = el("div", { class: "charts" });
    for (const m of metrics(spec)) { const c = chart(m, done, openViewer, frames); if (c) charts.append(c); }
    d.append(el("h3", {}, "Checks over the clip"), charts);
  }

  // Filters: failed only, by check.
  const names = [...new Set(frames.flatMap(f => (Array.isArray(f.checks) ? f.checks : []).map(c => c.check)))];
  const failedBox = el("input", { type: "checkbox", id: "filter-failed", checked: filter.failedOnly ? "" : null,
    onchange: (e) => { filter.failedOnly = e.target.checked; shownFrames = PAGE; renderDetail(j, frames, true); } });
  const checkSel = el("select", { id: "filter-check", onchange: (e) => { filter.check = e.target.value; shownFrames = PAGE; renderDetail(j, frames, true); } },
    el("option", { value: "" }, "every check"), ...names.map(n => el("option", { value: n, selected: filter.check === n ? "" : null }, n)));
  const shown = visibleFrames(frames);
  d.append(el("h3", {}, "Frames and their checks"),
    el("div", { class: "filters" }, el("label", {}, failedBox, " failed only"), el("label", {}, "check ", checkSel),
      el("span", { class: "muted", id: "filter-count" }, shown.length + " of " + frames.length + " frames")));

  const grid = el("div", { class: "frames" });
  for (const f of shown.slice(0, shownFrames)) {
    const failed = frameFailed(f, filter.check);
    const card = el("div", { class: "frame" + (failed ? " failed-checks" : ""), "data-frame": f.frame, "data-frame-state": f.state,
      onclick: () => f.state === "done" && openViewer(f.frame) });
    card.append(el("div", { class: "title" }, el("span", {}, "frame " + f.frame),
      el("span", { class: "muted" }, f.state + (f.timings_ms && f.timings_ms.total ? " \u00b7 " + Math.round(f.timings_ms.total) + " ms" : ""))));
    if (f.state === "done" && f.png_sha256)
      card.append(el("img", { src: frameUrl(j.id, f.frame, "png"), alt: "frame " + f.frame, loading: "lazy" }));
    if (f.error) card.append(el("div", { class: "error" }, f.error));
    card.append(checkList(f, filter.check, spec));
    grid.append(card);
  }
  d.append(grid);
  if (shown.length > shownFrames) {
    d.append(el("p", {}, el("span", { class: "muted" }, "showing " + shownFrames + " of " + shown.length + " frames "),
      el("button", { onclick: () => { shownFrames += PAGE; renderDetail(j, frames, true); } }, "Show more")));
  }
  window.scrollTo(0, scroll);
  if (viewer.open && viewer.job === j.id) renderViewer();
}

function visibleFrames(frames) {
  return frames.filter(f => !filter.failedOnly || frameFailed(f, filter.check));
}

function frameUrl(id, frame, format) {
  return "/v1/jobs/" + id + "/frames/" + frame + (format === "exr" ? "" : "?format=" + format);
}

// ---------------------------------------------------------------- live updates

// One stream for every job; each event refreshes its job (batched).
const pending = new Set();
let flush = null;
let events = null;
function follow() {
  if (events) events.close();
  events = new EventSource("/v1/events");
  const conn = document.getElementById("conn");
  events.onopen = () => { conn.textContent = "live"; refreshAll(); };
  events.onerror = () => {
    conn.textContent = "reconnecting\u2026";
    // A stream refused for want of a session: find out, and ask for the token.
    fetch("/v1/session", { credentials: "same-origin" }).then(r => r.json()).then(s => { if (!s.authenticated) { events.close(); showLogin(); } }).catch(() => {});
  };
  const onEvent = (ev) => {
    try { pending.add(JSON.parse(ev.data).job_id); } catch (e) { return; }
    if (!flush) flush = setTimeout(() => {
      flush = null;
      for (const id of pending) { if (!jobs.has(id)) { refreshAll(); break; } refreshJob(id); }
      pending.clear();
    }, 250);
  };
  for (const kind of ["state", "frame_started", "frame_done", "frame_skipped", "check_failed", "cancel_requested", "priority"])
    events.addEventListener(kind, onEvent);
}

let started = false;
function startApp(loggedIn) {
  document.getElementById("login").hidden = true;
  document.getElementById("app").hidden = false;
  document.getElementById("logout").hidden = !loggedIn;
  refreshAll();
  follow();
  if (!started) {
    started = true;
    setInterval(refreshAll, 10000);
    // The running frame's progress moves between events.
    setInterval(() => {
      const j = selected && jobs.get(selected), old = document.querySelector("#detail .run-progress");
      if (j && j.state === "running" && old) { const now = runningBlock(j, allFrames.get(selected) || []); if (now) old.replaceWith(now); }
    }, 1000);
  }
}

fetch("/v1/session", { credentials: "same-origin" }).then(r => r.json()).then(s => {
  if (s.authenticated) startApp(s.token_required); else showLogin();
}).catch(() => { document.getElementById("conn").textContent = "cannot reach the server"; });
