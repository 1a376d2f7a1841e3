// The kinetrace web page, part 1 of 3 (web.rs joins checks.js, viewer.js and app.js into
// one script): what the checks measured. Each check's value per frame for its chart, the
// thresholds from the job's resolved checks, a check's failure in words worst first, and
// the SVG charts (drawn here: no chart library).
"use strict";

const SVG = "http://www.w3.org/2000/svg";
function svg(tag, attrs = {}, ...children) {
  const e = document.createElementNS(SVG, tag);
  for (const [k, v] of Object.entries(attrs)) {
    if (k.startsWith("on")) e.addEventListener(k.slice(2), v); else e.setAttribute(k, v);
  }
  for (const c of children) e.append(c instanceof Node ? c : document.createTextNode(String(c)));
  return e;
}

// ---------------------------------------------------------------- what the checks measured

// Each chart: a name, how to read a frame's value from its check result, the thresholds
// (from the job's resolved checks), and which check's failure marks a frame.
function checkOf(f, name) { return (Array.isArray(f.checks) ? f.checks : []).find(c => c.check === name); }
function values(c) { return c && Array.isArray(c.values) ? c.values.filter(v => v !== null && Number.isFinite(v)) : []; }
function furthestFromOne(vs) { return vs.length ? vs.reduce((w, v) => Math.abs(v - 1) > Math.abs(w - 1) ? v : w) : null; }
function regionRatios(c) {
  return c && Array.isArray(c.details) ? c.details.map(d => d.region_ratio).filter(v => v !== null && Number.isFinite(v)) : [];
}
function isFold(d) { return /folds?$/.test(d.subject || ""); }

function metrics(spec) {
  const c = (spec && spec.checks) || {};
  const ikMax = spec && spec.clip && (spec.clip.max_residual ?? (spec.clip.ik && spec.clip.ik.max_residual));
  const band = (m) => (m === null || m === undefined) ? [] : [1 - m, 1 + m];
  return [
    { id: "volume", title: "worst volume ratio (mesh / rest)", check: "volume",
      value: f => furthestFromOne(values(checkOf(f, "volume"))), thresholds: band(c.max_volume_change) },
    { id: "local_volume", title: "worst joint region volume (region / rest)", check: "local_volume",
      value: f => furthestFromOne(regionRatios(checkOf(f, "local_volume"))), thresholds: band(c.max_local_volume_change) },
    { id: "local_slab", title: "worst slab volume (slab of a region / rest)", check: "local_volume",
      value: f => furthestFromOne(values(checkOf(f, "local_volume"))),
      thresholds: band(c.max_local_volume_change == null ? null : c.max_local_volume_change * SLAB_ALLOWANCE) },
    { id: "cross_section", title: "smallest cross-section (radius / rest)", check: "cross_section",
      value: f => { const v = values(checkOf(f, "cross_section")); return v.length ? Math.min(...v) : null; },
      thresholds: c.min_cross_section_ratio != null ? [c.min_cross_section_ratio] : [] },
    { id: "intersection", title: "interpenetration severity (crossing / model size)", check: "intersection",
      value: f => {
        const i = checkOf(f, "intersection");
        if (!i) return null;
        const d = Array.isArray(i.details) ? i.details.filter(x => !isFold(x)) : [];
        const s = d.length ? d.map(x => x.severity).filter(Number.isFinite) : [];
        return s.length ? Math.max(...s) : 0;
      },
      thresholds: c.max_intersection_length != null ? [c.max_intersection_length] : [] },
    { id: "folds", title: "folding (crossing within a region / model size)", check: "intersection",
      value: f => {
        const i = checkOf(f, "intersection");
        const d = i && Array.isArray(i.details) ? i.details.filter(isFold).map(x => x.severity).filter(Number.isFinite) : [];
        return i ? (d.length ? Math.max(...d) : 0) : null;
      },
      thresholds: c.max_fold_length != null ? [c.max_fold_length] : [], onlyIfNonZero: true },
    { id: "joint_limits", title: "joint limits: worst excess (degrees or units)", check: "joint_limits",
      value: f => { const j = checkOf(f, "joint_limits"); if (!j) return null; const v = values(j); return v.length ? Math.max(...v) : 0; },
      thresholds: c.joint_limit_tolerance_deg != null ? [c.joint_limit_tolerance_deg] : [] },
    { id: "ik", title: "IK residual (largest goal distance)", check: "ik",
      value: f => { const v = values(checkOf(f, "ik")); return v.length ? Math.max(...v) : null; },
      thresholds: Number.isFinite(ikMax) ? [ikMax] : [] },
    { id: "frame_time", title: "frame time (ms)", check: null,
      value: f => f.timings_ms && Number.isFinite(f.timings_ms.total) && !f.skipped ? f.timings_ms.total : null, thresholds: [] },
  ];
}

// A check's result in a sentence that reads worst first: the subjects beyond the job's limit,
// worst first, with their values (the first three, then how many more); the check's own
// full message stays in the tooltip. Without a known limit, the worst subjects.
function worstFirst(c, spec) {
  const subj = Array.isArray(c.subjects) ? c.subjects : [];
  const vals = Array.isArray(c.values) ? c.values : [];
  const k = (spec && spec.checks) || {};
  let items = subj.map((s, i) => ({ s, v: vals[i] }));
  let key, beyond = null, limit = "";
  switch (c.check) {
    case "volume":
      key = x => -Math.abs((x.v ?? 1) - 1);
      if (k.max_volume_change != null) {
        beyond = x => x.v == null || Math.abs(x.v - 1) > k.max_volume_change;
        limit = " (limit 1 \u00b1 " + fmt(k.max_volume_change) + ")";
      }
      break;
    case "local_volume": {
      // A region fails beyond the limit, one slab of it only beyond SLAB_ALLOWANCE times it
      // (jobs::checks::local); `ratio` is the worst slab's when it is worse than the region's.
      const max = k.max_local_volume_change;
      if (max == null || !Array.isArray(c.details)) { key = x => -Math.abs((x.v ?? 1) - 1); break; }
      items = [];
      for (const d of c.details) {
        const r = d.region_ratio, sl = d.along_bone != null ? d.ratio : null;
        if (r == null || !Number.isFinite(r) || Math.abs(r - 1) > max)
          items.push({ s: d.joint + " region", v: r, sev: r == null ? Infinity : Math.abs(r - 1) / max });
        if (sl != null && (!Number.isFinite(sl) || Math.abs(sl - 1) > max * SLAB_ALLOWANCE))
          items.push({ s: d.joint + " slab " + Math.round(d.along_bone * 100) + "% along", v: sl, sev: Math.abs(sl - 1) / (max * SLAB_ALLOWANCE) });
      }
      key = x => -(Number.isFinite(x.sev) ? x.sev : 1e300);
      limit = " (limit 1 \u00b1 " + fmt(max) + ", a slab \u00b1 " + fmt(max * SLAB_ALLOWANCE) + ")";
      break;
    }
    case "cross_section":
      key = x => (x.v ?? -Infinity);
      if (k.min_cross_section_ratio != null) { beyond = x => x.v == null || x.v < k.min_cross_section_ratio; limit = " (limit " + fmt(k.min_cross_section_ratio) + ")"; }
      break;
    case "intersection": {
      const det = Array.isArray(c.details) ? c.details : [];
      items = det.map(d => ({ s: d.subject, v: d.severity, failed: d.failed }));
      key = x => (x.failed ? -2e9 : 0) - (x.v ?? 0);
      beyond = x => x.failed;
      break;
    }
    case "joint_limits":
      key = x => -(x.v ?? 0);
      if (k.joint_limit_tolerance_deg != null) { beyond = x => (x.v ?? 0) > k.joint_limit_tolerance_deg; limit = " (tolerance " + fmt(k.joint_limit_tolerance_deg) + ")"; }
      break;
    default: key = x => -(x.v ?? 0);
  }
  if (c.passed) return "";
  items.sort((a, b) => key(a) - key(b));
  const failing = beyond ? items.filter(beyond) : items;
  const list = failing.length ? failing : items;
  if (list.length === 0) return c.message;
  const shown = list.slice(0, 3).map(x => x.s + " " + fmt(x.v));
  return shown.join(", ") + (list.length > 3 ? ", and " + (list.length - 3) + " more" : "") + limit;
}

// The check rows of a frame: failed checks first, then passed ones.
function checkList(f, only, spec) {
  const list = el("ul", { class: "checks" });
  const checks = (Array.isArray(f.checks) ? f.checks : []).filter(c => !only || c.check === only);
  checks.sort((a, b) => (a.passed === b.passed ? 0 : a.passed ? 1 : -1));
  for (const c of checks) {
    list.append(el("li", { class: c.passed ? "pass" : "fail", title: c.message, "data-check": c.check },
      c.check, c.passed ? "" : el("span", { class: "worst" }, ": " + worstFirst(c, spec))));
  }
  return list;
}

function frameFailed(f, check) {
  if (check) { const c = checkOf(f, check); return !!c && !c.passed; }
  return f.state === "failed" || f.passed === false;
}

// ---------------------------------------------------------------- charts

// `frames`: the done frames, drawn; `range`: every frame of the job, for the x axis (so the
// axis stays put while the job runs).
function chart(m, frames, onPick, range = frames) {
  const pts = frames.map(f => ({ frame: f.frame, v: m.value(f), fail: m.check ? frameFailed(f, m.check) : f.state === "failed" }))
    .filter(p => p.v !== null && p.v !== undefined && Number.isFinite(p.v));
  if (pts.length === 0) return null;
  if (m.onlyIfNonZero && pts.every(p => p.v === 0) && m.thresholds.length === 0) return null;
  const W = 360, H = 130, L = 44, R = 8, T = 8, B = 18;
  const xs = range.map(f => f.frame);
  let x0 = Math.min(...xs), x1 = Math.max(...xs);
  if (x0 === x1) { x0 -= 1; x1 += 1; }
  const vs = pts.map(p => p.v).concat(m.thresholds);
  let y0 = Math.min(...vs), y1 = Math.max(...vs);
  if (m.id === "frame_time" || m.id === "intersection" || m.id === "folds" || m.id === "joint_limits" || m.id === "ik") y0 = Math.min(0, y0);
  if (y0 === y1) { y0 -= Math.abs(y0) * 0.1 || 1; y1 += Math.abs(y1) * 0.1 || 1; }
  const pad = (y1 - y0) * 0.08; y0 -= pad; y1 += pad;
  const X = x => L + (x - x0) / (x1 - x0) * (W - L - R);
  const Y = y => T + (1 - (y - y0) / (y1 - y0)) * (H - T - B);
  const g = svg("svg", { viewBox: `0 0 ${W} ${H}`, preserveAspectRatio: "none", "data-chart": m.id, role: "img", "aria-label": m.title });
  g.append(svg("line", { class: "axis", x1: L, y1: H - B, x2: W - R, y2: H - B }), svg("line", { class: "axis", x1: L, y1: T, x2: L, y2: H - B }));
  g.append(svg("text", { x: L - 4, y: T + 8, "text-anchor": "end" }, fmt(y1 - pad)), svg("text", { x: L - 4, y: H - B, "text-anchor": "end" }, fmt(y0 + pad)));
  g.append(svg("text", { x: L, y: H - 4 }, "frame " + Math.round(x0)), svg("text", { x: W - R, y: H - 4, "text-anchor": "end" }, Math.round(x1)));
  for (const t of m.thresholds) {
    g.append(svg("line", { class: "threshold", x1: L, x2: W - R, y1: Y(t), y2: Y(t), "data-threshold": t },
      svg("title", {}, "threshold " + fmt(t))));
    g.append(svg("text", { x: W - R - 2, y: Y(t) - 2, "text-anchor": "end" }, "limit " + fmt(t)));
  }
  g.append(svg("polyline", { class: "line", points: pts.map(p => X(p.frame).toFixed(1) + "," + Y(p.v).toFixed(1)).join(" ") }));
  const r = pts.length > 200 ? 1.6 : 2.6;
  for (const p of pts) {
    g.append(svg("circle", { class: "point" + (p.fail ? " fail" : ""), cx: X(p.frame).toFixed(1), cy: Y(p.v).toFixed(1),
      r: p.fail ? r + 1 : r, "data-frame": p.frame, onclick: () => onPick(p.frame) },
      svg("title", {}, "frame " + p.frame + ": " + fmt(p.v, 4) + (p.fail ? " (failed)" : ""))));
  }
  const failing = pts.filter(p => p.fail).length;
  return el("div", { class: "chart", "data-metric": m.id },
    el("div", { class: "title" }, el("span", {}, m.title),
      el("span", { class: failing ? "error" : "muted" }, m.check === null ? pts.length + " frames" : failing ? failing + " failing" : "all pass")), g);
}
