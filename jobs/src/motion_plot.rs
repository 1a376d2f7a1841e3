//! `<name>.motion.html`: the motion checks' plots, one self-contained page (inline SVG, no
//! script, no CDN) that `validate` and `render` write beside their reports and the service
//! serves as it is. Per clip: each contact's sole height above the floor with its contact
//! phases (slides in red) and the contact thresholds; each phase's horizontal travel against
//! the slide threshold; the lowest point's clearance with the floor and the depth
//! threshold (below-floor and hovering stretches shaded); the plotted joints' angular speed
//! and acceleration (log scale) with their pop thresholds and the flagged frames; and their
//! jitter energy with its threshold.
//!
//! Hand-written SVG: a line chart is a polyline and a few rectangles; a plotting crate
//! would bring fonts and a raster backend for what is a few hundred lines of text.

use std::fmt::Write as _;
use std::path::Path;

use anim::motion::{MotionAnalysis, contacts, floor};

use crate::checks::MotionChecks;
use crate::error::JobError;
use crate::spec::ChecksSpec;

/// Writes the plot page of `motion` to `dir` (atomically).
pub(crate) fn write_motion_html(
    dir: &Path,
    job_name: &str,
    motion: &MotionChecks,
    spec: &ChecksSpec,
) -> Result<(), JobError> {
    let page = motion_html(job_name, motion, spec);
    crate::files::write_atomic(&dir.join(crate::layout::motion_html(job_name)), page.as_bytes())
}

/// Most points a line is drawn with; longer series keep each bucket's min and max.
const MAX_POINTS: usize = 1600;
const WIDTH: f64 = 960.0;
const HEIGHT: f64 = 180.0;
const LEFT: f64 = 64.0;
const RIGHT: f64 = 12.0;
const TOP: f64 = 22.0;
const BOTTOM: f64 = 24.0;

struct Line<'a> {
    values: &'a [f64],
    colour: &'static str,
    label: String,
}

#[derive(Default)]
struct Chart<'a> {
    title: String,
    y_label: String,
    first_frame: i64,
    frames: usize,
    lines: Vec<Line<'a>>,
    /// (y, colour, label)
    thresholds: Vec<(f64, &'static str, String)>,
    /// (first, last, colour) sample ranges shaded.
    spans: Vec<(usize, usize, &'static str)>,
    /// (sample, y) points marked.
    marks: Vec<(usize, f64)>,
    /// Bars: (sample, height).
    bars: Vec<(usize, f64, &'static str)>,
    log: bool,
}

fn esc(s: &str) -> String {
    s.replace('&', "&amp;").replace('<', "&lt;").replace('>', "&gt;").replace('"', "&quot;").replace('\'', "&#39;")
}

impl Chart<'_> {
    fn y_of(&self, v: f64) -> f64 {
        if self.log { (1.0 + v.max(0.0)).log10() } else { v }
    }

    fn svg(&self) -> String {
        let n = self.frames.max(2);
        let mut lo = f64::INFINITY;
        let mut hi = f64::NEG_INFINITY;
        let mut see = |v: f64| {
            if v.is_finite() {
                lo = lo.min(v);
                hi = hi.max(v);
            }
        };
        for l in &self.lines {
            l.values.iter().for_each(|v| see(self.y_of(*v)));
        }
        self.thresholds.iter().for_each(|t| see(self.y_of(t.0)));
        self.bars.iter().for_each(|b| see(self.y_of(b.1)));
        see(self.y_of(0.0));
        if hi.partial_cmp(&lo) != Some(std::cmp::Ordering::Greater) {
            hi = lo + 1.0;
        }
        let pad = 0.05 * (hi - lo);
        let (lo, hi) = (lo - pad, hi + pad);
        let pw = WIDTH - LEFT - RIGHT;
        let ph = HEIGHT - TOP - BOTTOM;
        let x = |i: f64| LEFT + pw * i / (n - 1) as f64;
        let y = |v: f64| TOP + ph * (1.0 - (v - lo) / (hi - lo));
        let mut s = String::new();
        let _ = write!(
            s,
            r##"<svg xmlns="http://www.w3.org/2000/svg" width="{WIDTH}" height="{HEIGHT}" viewBox="0 0 {WIDTH} {HEIGHT}" font-family="sans-serif" font-size="11"><rect x="{LEFT}" y="{TOP}" width="{pw}" height="{ph}" fill="#fcfcfd" stroke="#bbb"/><text x="{LEFT}" y="14" font-weight="bold">{}</text>"##,
            esc(&self.title)
        );
        for &(a, b, colour) in &self.spans {
            let (xa, xb) = (x(a as f64 - 0.5).max(LEFT), x(b as f64 + 0.5).min(LEFT + pw));
            let _ = write!(
                s,
                r#"<rect x="{xa:.1}" y="{TOP}" width="{:.1}" height="{ph}" fill="{colour}" opacity="0.25"/>"#,
                (xb - xa).max(1.0)
            );
        }
        for &(i, v, colour) in &self.bars {
            let (y0, y1) = (y(self.y_of(0.0)), y(self.y_of(v)));
            let _ = write!(
                s,
                r#"<rect x="{:.1}" y="{:.1}" width="3" height="{:.1}" fill="{colour}"/>"#,
                x(i as f64) - 1.5,
                y0.min(y1),
                (y0 - y1).abs().max(0.5)
            );
        }
        for l in &self.lines {
            let _ = write!(s, r#"<polyline fill="none" stroke="{}" stroke-width="1.2" points=""#, l.colour);
            for (i, v) in decimate(l.values) {
                if v.is_finite() {
                    let _ = write!(s, "{:.1},{:.1} ", x(i as f64), y(self.y_of(v)));
                }
            }
            s.push_str(r#""/>"#);
        }
        for (v, colour, label) in &self.thresholds {
            let yy = y(self.y_of(*v));
            let _ = write!(
                s,
                r#"<line x1="{LEFT}" x2="{:.1}" y1="{yy:.1}" y2="{yy:.1}" stroke="{colour}" stroke-dasharray="5 3"/><text x="{:.1}" y="{:.1}" text-anchor="end" fill="{colour}">{}</text>"#,
                LEFT + pw,
                LEFT + pw - 4.0,
                yy - 3.0,
                esc(label)
            );
        }
        for &(i, v) in &self.marks {
            let _ = write!(
                s,
                r##"<circle cx="{:.1}" cy="{:.1}" r="4" fill="none" stroke="#d00" stroke-width="2"/>"##,
                x(i as f64),
                y(self.y_of(v))
            );
        }
        // Axes: the y range at the left, frame numbers below.
        let show = |v: f64| if self.log { format!("{:.3e}", 10f64.powf(v) - 1.0) } else { format!("{v:.3}") };
        let _ = write!(
            s,
            r#"<text x="{:.1}" y="{:.1}" text-anchor="end">{}</text><text x="{:.1}" y="{:.1}" text-anchor="end">{}</text>"#,
            LEFT - 4.0,
            TOP + 10.0,
            show(hi),
            LEFT - 4.0,
            TOP + ph,
            show(lo)
        );
        for k in 0..=8 {
            let i = (n - 1) as f64 * k as f64 / 8.0;
            let _ = write!(
                s,
                r#"<text x="{:.1}" y="{:.1}" text-anchor="middle">{}</text>"#,
                x(i),
                HEIGHT - 8.0,
                self.first_frame + i.round() as i64
            );
        }
        let _ = write!(
            s,
            r#"<text x="12" y="{:.1}" transform="rotate(-90 12 {:.1})" text-anchor="middle">{}</text>"#,
            TOP + ph / 2.0,
            TOP + ph / 2.0,
            esc(&self.y_label)
        );
        let mut lx = LEFT + 600.0;
        for l in &self.lines {
            let _ = write!(s, r#"<text x="{lx:.1}" y="14" fill="{}">{}</text>"#, l.colour, esc(&l.label));
            lx += 12.0 + 6.5 * l.label.chars().count() as f64;
        }
        s.push_str("</svg>");
        s
    }
}

/// The points of a line: every sample, or each bucket's min and max beyond [`MAX_POINTS`].
fn decimate(values: &[f64]) -> Vec<(usize, f64)> {
    if values.len() <= MAX_POINTS {
        return values.iter().copied().enumerate().collect();
    }
    let per = values.len().div_ceil(MAX_POINTS / 2);
    let mut out = Vec::with_capacity(MAX_POINTS + 2);
    for (b, chunk) in values.chunks(per).enumerate() {
        let base = b * per;
        let (mut imin, mut imax) = (0, 0);
        for (k, v) in chunk.iter().enumerate() {
            if v.total_cmp(&chunk[imin]).is_lt() {
                imin = k;
            }
            if v.total_cmp(&chunk[imax]).is_gt() {
                imax = k;
            }
        }
        let (a, c) = (imin.min(imax), imin.max(imax));
        out.push((base + a, chunk[a]));
        if c != a {
            out.push((base + c, chunk[c]));
        }
    }
    out
}

fn f64s(v: &[f32]) -> Vec<f64> {
    v.iter().map(|&x| x as f64).collect()
}

/// The page (see the module docs).
pub fn motion_html(job_name: &str, motion: &MotionChecks, spec: &ChecksSpec) -> String {
    let mut body = String::new();
    let subject = &motion.subject;
    let _ = write!(
        body,
        "<h1>Motion checks: {}</h1><p>Character size {:.4} rig units ({}); every height, distance and energy below is a fraction of it. Contacts: {}.</p>",
        esc(job_name),
        subject.size,
        esc(&subject.size_source),
        if subject.contacts.is_empty() {
            "none found".to_string()
        } else {
            esc(&subject.contacts.iter().filter_map(|&c| subject.names.get(c).cloned()).collect::<Vec<_>>().join(", "))
        }
    );
    for w in &motion.warnings {
        let _ = write!(body, "<p class=\"warn\">{}</p>", esc(w));
    }
    match &motion.analysis {
        None => body.push_str("<p>No motion analysis (the motion checks are off, or see the warnings).</p>"),
        Some(a) => sections(&mut body, a, motion.first_frame, spec),
    }
    format!(
        "<!DOCTYPE html><html lang=\"en\"><head><meta charset=\"utf-8\"><title>{} motion checks</title><style>body{{font-family:sans-serif;margin:16px;color:#222}}h2{{margin:18px 0 4px;font-size:16px}}p{{margin:4px 0}}.warn{{color:#a40}}.fail{{color:#c00}}table{{border-collapse:collapse}}td,th{{padding:2px 8px;border-bottom:1px solid #ddd;text-align:left}}</style></head><body>{body}</body></html>\n",
        esc(job_name)
    )
}

fn summary(body: &mut String, rows: &[String]) {
    if rows.is_empty() {
        body.push_str("<p>Nothing flagged.</p>");
    } else {
        let _ = write!(body, "<p class=\"fail\">{} flagged:</p><ul>", rows.len());
        for r in rows.iter().take(40) {
            let _ = write!(body, "<li>{}</li>", esc(r));
        }
        if rows.len() > 40 {
            let _ = write!(body, "<li>and {} more</li>", rows.len() - 40);
        }
        body.push_str("</ul>");
    }
}

fn sections(body: &mut String, a: &MotionAnalysis, first: i64, spec: &ChecksSpec) {
    let fr = |i: usize| first + i as i64;
    if spec.foot_slide.is_some() && !a.contacts.is_empty() {
        body.push_str("<h2>foot_slide: contact heights and phases</h2>");
        let rows: Vec<String> = a
            .slides
            .iter()
            .map(|s| {
                format!("{}: {:.3} at {:.2}/s over frames {}-{}", s.name, s.distance, s.speed, fr(s.start), fr(s.end))
            })
            .collect();
        let [bx, bz] = a.treadmill;
        if bx.hypot(bz) > 0.05 * a.size {
            let _ = write!(
                body,
                "<p>Planted contacts share a horizontal velocity of ({bx:.3}, {bz:.3}) rig units/s (x, z): an in-place cycle's treadmill; contacts are judged moving with it.</p>"
            );
        }
        summary(body, &rows);
        for t in &a.contacts {
            let h = f64s(&t.height);
            let mut spans: Vec<(usize, usize, &str)> = t.phases.iter().map(|p| (p.start, p.end, "#2a2")).collect();
            spans.extend(a.slides.iter().filter(|s| s.joint == t.joint).map(|s| (s.start, s.end, "#e00")));
            let chart = Chart {
                title: format!("{}: sole height above the floor (green: in contact, red: slid)", t.name),
                y_label: "height / size".into(),
                first_frame: first,
                frames: a.frames,
                lines: vec![Line { values: &h, colour: "#246", label: "height".into() }],
                thresholds: vec![
                    (0.0, "#555", "floor".into()),
                    (contacts::ENTER_HEIGHT, "#2a2", "enter contact".into()),
                    (contacts::EXIT_HEIGHT, "#a82", "leave contact".into()),
                ],
                spans,
                ..Default::default()
            };
            body.push_str(&chart.svg());
        }
        let bars: Vec<(usize, f64, &str)> = a
            .contacts
            .iter()
            .flat_map(|t| t.phases.iter())
            .map(|p| ((p.start + p.end) / 2, p.travel, if Some(p.travel) > spec.foot_slide { "#e00" } else { "#468" }))
            .collect();
        let chart = Chart {
            title: "horizontal travel of each contact phase (all contacts)".into(),
            y_label: "travel / size".into(),
            first_frame: first,
            frames: a.frames,
            bars,
            thresholds: spec.foot_slide.map(|m| (m, "#e00", format!("limit {m}"))).into_iter().collect(),
            ..Default::default()
        };
        body.push_str(&chart.svg());
    }
    if let Some(fl) = &a.floor {
        body.push_str("<h2>floor: lowest point above the floor</h2>");
        let _ = write!(
            body,
            "<p>Floor height {:.5} rig units ({:?}); lowest point: {}.</p>",
            fl.height,
            fl.source,
            if fl.from_skin { "the skin" } else { "the contact soles" }
        );
        let mut rows: Vec<String> = fl
            .penetrations
            .iter()
            .map(|p| {
                format!(
                    "{} {:.3} below the floor on frame {} (frames {}-{})",
                    p.subject,
                    p.depth,
                    fr(p.frame),
                    fr(p.start),
                    fr(p.end)
                )
            })
            .collect();
        rows.extend(fl.hovers.iter().map(|h| {
            format!(
                "hovering {:.3} above the floor over frames {}-{} (falls at {:.2} g)",
                h.height,
                fr(h.start),
                fr(h.end),
                h.fall
            )
        }));
        summary(body, &rows);
        let c = f64s(&fl.clearance);
        let mut spans: Vec<(usize, usize, &str)> = fl.penetrations.iter().map(|p| (p.start, p.end, "#e00")).collect();
        spans.extend(fl.hovers.iter().map(|h| (h.start, h.end, "#e80")));
        let chart = Chart {
            title: "lowest point's height above the floor (red: below, orange: hovering)".into(),
            y_label: "clearance / size".into(),
            first_frame: first,
            frames: a.frames,
            lines: vec![Line { values: &c, colour: "#246", label: "clearance".into() }],
            thresholds: vec![
                (0.0, "#555", "floor".into()),
                (-fl.threshold, "#e00", format!("depth limit {}", fl.threshold)),
                (floor::AIRBORNE_HEIGHT, "#e80", "airborne".into()),
            ],
            spans,
            ..Default::default()
        };
        body.push_str(&chart.svg());
    }
    if spec.pop.is_some() {
        body.push_str("<h2>pop: angular speed and acceleration (log scale)</h2>");
        let rows: Vec<String> = a
            .pops
            .iter()
            .map(|p| {
                let unit = if p.linear { "sizes/s^2 (position)" } else { "deg/s^2" };
                format!("{} on frame {}: {:.0} {unit}, limit {:.0}", p.name, fr(p.frame), p.acceleration, p.threshold)
            })
            .collect();
        summary(body, &rows);
        for t in &a.pop_tracks {
            let (sp, ac) = (f64s(&t.speed), f64s(&t.acceleration));
            let marks = a
                .pops
                .iter()
                .filter(|p| p.joint == t.joint && p.linear == t.linear)
                .map(|p| (p.frame, p.acceleration))
                .collect();
            let unit = if t.linear { "sizes" } else { "deg" };
            let chart = Chart {
                title: format!("{}{}", t.name, if t.linear { " (position)" } else { "" }),
                y_label: format!("{unit}/s, {unit}/s^2"),
                first_frame: first,
                frames: a.frames,
                lines: vec![
                    Line { values: &sp, colour: "#8ab", label: "speed".into() },
                    Line { values: &ac, colour: "#235", label: "acceleration".into() },
                ],
                thresholds: vec![(t.threshold, "#e00", format!("pop limit {:.0}", t.threshold))],
                marks,
                log: true,
                ..Default::default()
            };
            body.push_str(&chart.svg());
        }
    }
    if let Some(max) = spec.jitter {
        body.push_str("<h2>jitter: smoothing residual energy</h2>");
        let rows: Vec<String> = a
            .jitter
            .iter()
            .map(|j| format!("{}: {:.4} over frames {}-{}", j.name, j.energy, fr(j.start), fr(j.end)))
            .collect();
        summary(body, &rows);
        for t in &a.jitter_tracks {
            let e = f64s(&t.energy);
            let spans = a.jitter.iter().filter(|j| j.joint == t.joint).map(|j| (j.start, j.end, "#e00")).collect();
            let chart = Chart {
                title: t.name.clone(),
                y_label: "energy / size".into(),
                first_frame: first,
                frames: a.frames,
                lines: vec![Line { values: &e, colour: "#235", label: "energy".into() }],
                thresholds: vec![(max, "#e00", format!("limit {max}"))],
                spans,
                ..Default::default()
            };
            body.push_str(&chart.svg());
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn long_lines_keep_their_extremes_and_names_are_escaped() {
        let mut v = vec![0.0; 10_000];
        v[4321] = 9.0;
        let d = decimate(&v);
        assert!(d.len() <= MAX_POINTS + 2);
        assert!(d.contains(&(4321, 9.0)));
        assert_eq!(esc("<a&'\">"), "&lt;a&amp;&#39;&quot;&gt;");
    }
}
