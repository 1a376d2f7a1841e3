// The kinetrace web page: jobs with live progress, and one job's frames and checks.
// Plain DOM code, no framework and nothing loaded from elsewhere.
"use strict";

const params = new URLSearchParams(location.search);
const token = params.get("access_token") || localStorage.getItem("kinetrace_token") || "";
if (params.get("access_token")) localStorage.setItem("kinetrace_token", token);

const jobs = new Map();          // id -> job view
const framePages = new Map();    // id -> the selected job's first frames (GET /v1/jobs/{id}/frames)
const PAGE = 60;                 // frames shown per "more" step
let shownFrames = PAGE;
let selected = (location.hash.match(/job=([^&]+)/) || [])[1] || null;

function withToken(url) {
  if (!token) return url;
  return url + (url.includes("?") ? "&" : "?") + "access_token=" + encodeURIComponent(token);
}

async function api(path, options = {}) {
  const headers = Object.assign({}, options.headers || {});
  if (token) headers["Authorization"] = "Bearer " + token;
  const r = await fetch(path, Object.assign({}, options, { headers }));
  if (!r.ok) {
    let msg = r.status + " " + r.statusText;
    try { const body = await r.json(); msg = body.error || msg; } catch (e) { /* not JSON */ }
    throw new Error(msg);
  }
  return r.json();
}

function el(tag, attrs = {}, ...children) {
  const e = document.createElement(tag);
  for (const [k, v] of Object.entries(attrs)) {
    if (k === "class") e.className = v; else if (k.startsWith("on")) e.addEventListener(k.slice(2), v);
    else e.setAttribute(k, v);
  }
  for (const c of children) e.append(c instanceof Node ? c : document.createTextNode(String(c)));
  return e;
}

function stateBadge(state) { return el("span", { class: "state " + state, "data-state": state }, state); }

function bar(fraction) {
  const b = el("span", { class: "bar" }, el("div"));
  b.firstChild.style.width = Math.round(fraction * 100) + "%";
  return b;
}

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

async function refreshJob(id) {
  try { jobs.set(id, await api("/v1/jobs/" + id)); } catch (e) { return; }
  renderList();
  if (id !== selected) return;
  // The job view carries counts and state runs; the frames come in pages.
  try { framePages.set(id, await api("/v1/jobs/" + id + "/frames?limit=" + shownFrames)); } catch (e) { /* keep the last */ }
  renderDetail(jobs.get(id), framePages.get(id) || { frames: [], total: 0 });
}

async function refreshAll() {
  try {
    const page = await api("/v1/jobs?limit=100");
    for (const j of page.jobs) jobs.set(j.id, Object.assign(jobs.get(j.id) || {}, j));
    renderList();
    if (selected) refreshJob(selected);
  } catch (e) {
    document.getElementById("conn").textContent = "cannot list jobs: " + e.message;
  }
}

function select(id) {
  if (id !== selected) shownFrames = PAGE;
  selected = id;
  location.hash = "job=" + id;
  renderList();
  refreshJob(id);
}

// The frames' states as one strip of runs (the job view's frame_states).
function stateStrip(j) {
  const strip = el("div", { class: "strip", title: "frame states" });
  for (const s of j.frame_states || []) {
    const part = el("span", { class: "state " + s.state, title: "frames " + s.first + "-" + s.last + ": " + s.state });
    part.style.flexGrow = s.count;
    strip.append(part);
  }
  return strip;
}

function renderDetail(j, page) {
  const d = document.getElementById("detail");
  d.replaceChildren();
  const head = el("div", {}, el("h2", {}, j.name, " ", stateBadge(j.state)),
    el("div", { class: "muted" }, j.id + " \u00b7 priority " + j.priority + " \u00b7 " + j.frames.done + " of " + j.frames.total +
      " frames" + (j.elapsed_seconds != null ? " \u00b7 " + j.elapsed_seconds.toFixed(1) + " s" : "")));
  d.append(head);
  if (j.error) d.append(el("p", { class: "error" }, j.error));
  const actions = el("p", {});
  if (j.state === "queued" || j.state === "running")
    actions.append(el("button", { onclick: () => api("/v1/jobs/" + j.id + "/cancel", { method: "POST" }).then(() => refreshJob(j.id)) }, "Cancel"));
  if (j.state === "failed" || j.state === "canceled")
    actions.append(el("button", { onclick: () => api("/v1/jobs/" + j.id + "/retry", { method: "POST" }).then(() => refreshJob(j.id)) }, "Retry"));
  if (j.frames.done) actions.append(" ", el("a", { href: withToken("/v1/jobs/" + j.id + "/report") }, "report.json"));
  d.append(actions);
  d.append(stateStrip(j));
  const grid = el("div", { class: "frames" });
  for (const f of page.frames) {
    const failed = (Array.isArray(f.checks) ? f.checks : []).filter(c => !c.passed);
    const card = el("div", { class: "frame" + (failed.length ? " failed-checks" : ""), "data-frame": f.frame, "data-frame-state": f.state });
    card.append(el("div", { class: "title" }, el("span", {}, "frame " + f.frame),
      el("span", { class: "muted" }, f.state + (f.timings_ms && f.timings_ms.total ? " \u00b7 " + Math.round(f.timings_ms.total) + " ms" : ""))));
    if (f.state === "done" && f.png_sha256) {
      card.append(el("a", { href: withToken("/v1/jobs/" + j.id + "/frames/" + f.frame) , title: "download the EXR" },
        el("img", { src: withToken("/v1/jobs/" + j.id + "/frames/" + f.frame + "?format=png"), alt: "frame " + f.frame })));
    }
    if (f.error) card.append(el("div", { class: "error" }, f.error));
    const list = el("ul", { class: "checks" });
    for (const c of Array.isArray(f.checks) ? f.checks : [])
      list.append(el("li", { class: c.passed ? "pass" : "fail", title: c.message }, c.check + (c.passed ? "" : ": " + c.message)));
    card.append(list);
    grid.append(card);
  }
  d.append(grid);
  if (page.total > page.frames.length) {
    d.append(el("p", {}, el("span", { class: "muted" }, "showing " + page.frames.length + " of " + page.total + " frames "),
      el("button", { onclick: () => { shownFrames += PAGE; refreshJob(j.id); } }, "Show more")));
  }
}

// Live updates: one stream for every job; each event refreshes its job (batched per frame).
const pending = new Set();
let flush = null;
function follow() {
  const es = new EventSource(withToken("/v1/events"));
  const conn = document.getElementById("conn");
  es.onopen = () => { conn.textContent = "live"; refreshAll(); };
  es.onerror = () => { conn.textContent = "reconnecting\u2026"; };
  const onEvent = (ev) => {
    try { pending.add(JSON.parse(ev.data).job_id); } catch (e) { return; }
    if (!flush) flush = setTimeout(() => {
      flush = null;
      for (const id of pending) { if (!jobs.has(id)) { refreshAll(); break; } refreshJob(id); }
      pending.clear();
    }, 150);
  };
  for (const kind of ["state", "frame_started", "frame_done", "frame_skipped", "check_failed", "cancel_requested", "priority"])
    es.addEventListener(kind, onEvent);
}

refreshAll();
follow();
setInterval(refreshAll, 10000);
