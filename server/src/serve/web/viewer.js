// The kinetrace web page, part 2 of 3: the frame viewer. A large view of one frame, its
// preview or check overlay, stepped with the arrow keys and played at the job's fps.

// ---------------------------------------------------------------- the frame viewer

const viewer = { open: false, job: null, frame: null, overlay: true, timer: null };

// The frames the viewer steps through: the done ones the filters show (all done ones when
// the filters show none of them).
function viewerFrames() {
  const frames = (allFrames.get(viewer.job) || []).filter(f => f.state === "done");
  const shown = visibleFrames(frames);
  return shown.length ? shown : frames;
}

function openViewer(frame) {
  viewer.open = true; viewer.job = selected; viewer.frame = frame;
  document.getElementById("viewer").hidden = false;
  renderViewer();
}

function closeViewer() {
  stopPlaying();
  viewer.open = false;
  document.getElementById("viewer").hidden = true;
}

function step(delta) {
  const frames = viewerFrames();
  if (!frames.length) return;
  let i = frames.findIndex(f => f.frame === viewer.frame);
  i = i < 0 ? 0 : (i + delta + frames.length) % frames.length;
  viewer.frame = frames[i].frame;
  renderViewer();
}

function stopPlaying() {
  if (viewer.timer) { clearInterval(viewer.timer); viewer.timer = null; }
  document.getElementById("viewer-play").textContent = "Play";
}

function togglePlay() {
  if (viewer.timer) { stopPlaying(); return; }
  const spec = specs.get(viewer.job);
  const fps = spec && spec.fps > 0 ? spec.fps : 24;
  viewer.timer = setInterval(() => step(1), 1000 / fps);
  document.getElementById("viewer-play").textContent = "Pause";
  document.getElementById("viewer-play").dataset.fps = fps;
}

// The frame's files: the EXR, the preview, the overlay, and each mask of the EXR as a matte.
function outputLinks(id, f) {
  const links = [["EXR", "exr"]];
  if (f.png_sha256) links.push(["preview", "png"]);
  if (f.checks_png_sha256) links.push(["check overlay", "checks"]);
  for (const m of f.masks || []) links.push([m + " matte", m]);
  const box = el("div", { class: "outputs" });
  links.forEach(([label, format], i) => box.append(i ? " \u00b7 " : "", el("a", { href: frameUrl(id, f.frame, format), "data-format": format }, label)));
  return box;
}

function renderViewer() {
  const frames = allFrames.get(viewer.job) || [];
  const f = frames.find(x => x.frame === viewer.frame);
  if (!f) return;
  const hasOverlay = !!f.checks_png_sha256;
  const overlay = document.getElementById("viewer-overlay");
  overlay.disabled = !hasOverlay;
  overlay.checked = hasOverlay && viewer.overlay;
  const format = hasOverlay && viewer.overlay ? "checks" : "png";
  const img = document.getElementById("viewer-img");
  const src = frameUrl(viewer.job, f.frame, format);
  if (img.getAttribute("src") !== src) img.setAttribute("src", src);
  img.dataset.frame = f.frame; img.dataset.format = format;
  img.alt = "frame " + f.frame + (format === "checks" ? " with the check overlay" : "");
  const list = viewerFrames(), i = list.findIndex(x => x.frame === f.frame);
  document.getElementById("viewer-label").textContent = "frame " + f.frame + (i >= 0 ? " (" + (i + 1) + " of " + list.length + ")" : "");
  document.getElementById("viewer-note").textContent = hasOverlay ? "" : "no overlay: " + (f.passed ? "every check passed" : "the job draws none");
  document.getElementById("viewer-exr").setAttribute("href", frameUrl(viewer.job, f.frame, "exr"));
  const info = document.getElementById("viewer-info");
  const t = f.timings_ms || {};
  info.replaceChildren(el("h3", {}, "Checks"), checkList(f, "", specs.get(viewer.job)),
    el("h3", {}, "Outputs"), outputLinks(viewer.job, f),
    el("h3", {}, "Time"), el("div", { class: "muted" }, Object.entries(t).map(([k, v]) => k + " " + Math.round(v) + " ms").join(" \u00b7 ")));
  // Preload the next frame so playing does not wait on the network.
  if (i >= 0 && list.length > 1) {
    const n = list[(i + 1) % list.length];
    new Image().src = frameUrl(viewer.job, n.frame, n.checks_png_sha256 && viewer.overlay ? "checks" : "png");
  }
}

document.getElementById("viewer-prev").addEventListener("click", () => step(-1));
document.getElementById("viewer-next").addEventListener("click", () => step(1));
document.getElementById("viewer-play").addEventListener("click", togglePlay);
document.getElementById("viewer-close").addEventListener("click", closeViewer);
document.getElementById("viewer-overlay").addEventListener("change", (e) => { viewer.overlay = e.target.checked; renderViewer(); });
document.addEventListener("keydown", (e) => {
  if (!viewer.open) return;
  if (e.key === "ArrowRight") { step(1); e.preventDefault(); }
  else if (e.key === "ArrowLeft") { step(-1); e.preventDefault(); }
  else if (e.key === " ") { togglePlay(); e.preventDefault(); }
  else if (e.key === "o") { viewer.overlay = !viewer.overlay; renderViewer(); }
  else if (e.key === "Escape") closeViewer();
});
