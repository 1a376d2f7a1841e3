//! `index.html`: one self-contained page (styles inline, pictures embedded as `data:` URIs,
//! nothing fetched from anywhere) with a summary table (failed cases first) and, per
//! failing frame, golden, new, the amplified difference, the FLIP map and the deformation
//! masks side by side, the AOV comparisons and the check metrics (golden and new values
//! side by side). What differs from the job the case was blessed with comes first.

use std::fmt::Write;
use std::path::Path;

use super::junit::escape;
use super::report::{CaseResult, CheckReport, FrameResult};

const STYLE: &str = "body{font:14px/1.4 system-ui,sans-serif;margin:24px;color:#1d1f24;background:#fafafa}\
h1{font-size:22px}h2{font-size:18px;margin-top:28px}h3{font-size:15px;margin:18px 0 6px}\
table{border-collapse:collapse;margin:6px 0 12px}td,th{border:1px solid #c9ccd3;padding:3px 8px;text-align:left;vertical-align:top}\
th{background:#eceef2}tr.fail td{background:#fde8e8}tr.pass td{background:#eaf7ea}\
.verdict-fail{color:#b3261e;font-weight:600}.verdict-pass{color:#1e7d32;font-weight:600}\
.pics{display:flex;flex-wrap:wrap;gap:10px}figure{margin:0}figure img{width:240px;image-rendering:pixelated;border:1px solid #888;background:#000}\
figcaption{font-size:12px;color:#555}code{background:#eceef2;padding:1px 4px}ul{margin:4px 0}.frame{border-left:4px solid #b3261e;padding-left:12px;margin:14px 0}";

fn data_uri(report_dir: &Path, rel: &str) -> Option<String> {
    let bytes = std::fs::read(report_dir.join(rel)).ok()?;
    Some(format!("data:image/png;base64,{}", base64::encode(bytes)))
}

/// `(expected: intersection)` for a case whose checks fail as it expects.
fn expected_note(c: &CaseResult) -> String {
    let mut names: Vec<&str> = c.frames.iter().flat_map(|f| f.expected_failures.iter().map(String::as_str)).collect();
    names.sort_unstable();
    names.dedup();
    if names.is_empty() { String::new() } else { format!(" (expected failures: {})", escape(&names.join(", "))) }
}

fn verdict(passed: bool) -> &'static str {
    if passed { "<span class=\"verdict-pass\">pass</span>" } else { "<span class=\"verdict-fail\">FAIL</span>" }
}

fn frame_section(x: &mut String, report_dir: &Path, case: &CaseResult, f: &FrameResult) {
    let _ = writeln!(
        x,
        "<div class=\"frame\" id=\"{}-{}\"><h3>{} &mdash; frame {}</h3>",
        escape(&case.name),
        f.frame,
        escape(&case.name),
        f.frame
    );
    if !case.job_changes.is_empty() {
        x.push_str("<p><b>The job differs from the blessed job:</b></p><ul class=\"job\">");
        for line in &case.job_changes {
            let _ = write!(x, "<li><code>{}</code></li>", escape(line));
        }
        x.push_str("</ul><p><b>What differs from golden:</b></p>");
    }
    x.push_str("<ul>");
    for line in f.failures() {
        let _ = write!(x, "<li>{}</li>", escape(&line));
    }
    x.push_str("</ul><div class=\"pics\">");
    let pics = [
        (&f.images.golden, "golden"),
        (&f.images.new, "new"),
        (&f.images.diff, "difference x16"),
        (&f.images.flip, "FLIP (magma)"),
        (&f.images.masks, "masks: red intersections, blue volume loss, yellow gain"),
    ];
    for (rel, caption) in pics {
        if let Some(uri) = rel.as_deref().and_then(|r| data_uri(report_dir, r)) {
            let _ =
                write!(x, "<figure><img alt=\"{caption}\" src=\"{uri}\"><figcaption>{caption}</figcaption></figure>");
        }
    }
    x.push_str("</div>");
    if let Some(i) = &f.image {
        let flip =
            i.flip_mean.map_or(String::new(), |m| format!(", mean FLIP {m:.4} (max {:.3})", i.flip_max.unwrap_or(0.0)));
        let _ = write!(
            x,
            "<p>{}x{}, {:?} mode{flip}</p><table><tr><th>AOV</th><th>rule</th><th>largest error</th><th>pixels over</th><th>result</th></tr>",
            i.width, i.height, i.mode
        );
        for a in &i.aovs {
            let at = a.max_at.map_or(String::new(), |[px, py]| format!(" at ({px}, {py})"));
            let _ = write!(
                x,
                "<tr class=\"{}\"><td>{}</td><td>{}</td><td>{:.4}{at}</td><td>{} ({:.2}%)</td><td>{}</td></tr>",
                if a.passed { "pass" } else { "fail" },
                escape(&a.aov),
                escape(&a.rule),
                a.max_error,
                a.pixels_over,
                a.percent_over,
                verdict(a.passed)
            );
        }
        x.push_str("</table>");
    }
    if !f.checks.is_empty() {
        check_table(x, f);
    }
    x.push_str("</div>\n");
}

/// Values of a check's subjects, `subject=value`, at most 12.
fn values_text<'a>(values: impl Iterator<Item = (&'a String, Option<f64>)>) -> String {
    let shown: Vec<String> = values
        .take(12)
        .map(|(s, v)| format!("{}={}", escape(s), v.map_or("not finite".into(), |v| format!("{v:.4}"))))
        .collect();
    shown.join(", ")
}

/// The frame's checks: golden verdict and values beside the new ones.
fn check_table(x: &mut String, f: &FrameResult) {
    x.push_str("<table><tr><th>check</th><th>golden</th><th>golden values</th><th>now</th><th>new values</th></tr>");
    for c in &f.checks {
        let name = c.check.as_str();
        let golden = f.golden.as_ref().and_then(|g| g.checks.get(name));
        let (golden_verdict, golden_values) = match golden {
            Some(g) => (verdict(g.passed).to_string(), values_text(g.values.iter().map(|(s, v)| (s, *v)))),
            None => ("-".to_string(), "not in golden".to_string()),
        };
        let new_values = values_text(c.subjects.iter().zip(c.values.iter().map(|v| v.is_finite().then_some(*v))));
        let expected = if f.expected_failures.iter().any(|e| e == name) { " (expected failure)" } else { "" };
        let differs = golden.is_none_or(|g| g.passed != c.passed) || f.metrics.iter().any(|m| m.check == name);
        let _ = write!(
            x,
            "<tr class=\"{}\"><td>{}</td><td>{golden_verdict}</td><td>{golden_values}</td><td>{}{expected}: {}</td><td>{new_values}</td></tr>",
            if differs { "fail" } else { "pass" },
            escape(name),
            verdict(c.passed),
            escape(&c.message),
        );
    }
    x.push_str("</table>");
}

/// The page for a check report whose pictures are in `report_dir`.
pub fn index_html(report: &CheckReport, report_dir: &Path) -> String {
    let s = &report.summary;
    let mut x = String::new();
    let _ = write!(
        x,
        "<!DOCTYPE html>\n<html lang=\"en\"><head><meta charset=\"utf-8\"><title>kinetrace check: {}</title><style>{STYLE}</style></head><body>\n",
        if s.passed { "passed" } else { "FAILED" }
    );
    let _ = writeln!(
        x,
        "<h1>kinetrace check {} &mdash; {}</h1><p>{} case(s), {} frame(s), {} failed frame(s), {:.1} s (kinetrace {})</p>",
        verdict(s.passed),
        if s.passed { "all golden cases match" } else { "golden cases differ" },
        s.cases,
        s.frames,
        s.frames_failed,
        s.seconds,
        escape(&report.kinetrace_version)
    );
    if !s.passed {
        let dirs: Vec<String> =
            report.cases.iter().filter(|c| !c.passed).map(|c| escape(&c.dir.display().to_string())).collect();
        let _ = writeln!(
            x,
            "<p>If the change is intended, approve it with <code>kinetrace bless {} --yes</code> (add <code>--accept-failing</code> when checks now fail on purpose) and commit the golden files.</p>",
            dirs.join(" ")
        );
    }
    x.push_str("<h2>Summary</h2><table><tr><th>case</th><th>description</th><th>compare</th><th>frames</th><th>failed</th><th>worst FLIP</th><th>result</th></tr>\n");
    let mut order: Vec<&CaseResult> = report.cases.iter().collect();
    order.sort_by_key(|c| c.passed);
    for c in &order {
        let failed: Vec<String> = c
            .frames
            .iter()
            .filter(|f| !f.passed)
            .map(|f| format!("<a href=\"#{}-{}\">{}</a>", escape(&c.name), f.frame, f.frame))
            .collect();
        let flip = c
            .frames
            .iter()
            .filter_map(|f| f.image.as_ref().and_then(|i| i.flip_mean))
            .fold(None, |a: Option<f64>, b| Some(a.map_or(b, |a| a.max(b))));
        let _ = writeln!(
            x,
            "<tr class=\"{}\"><td>{}</td><td>{}</td><td>{}</td><td>{}</td><td>{}</td><td>{}</td><td>{}</td></tr>",
            if c.passed { "pass" } else { "fail" },
            escape(&c.name),
            escape(c.error.as_deref().unwrap_or(&c.description)),
            if c.images { format!("{:?}", c.mode).to_lowercase() } else { "metrics only".into() },
            c.frames.len(),
            failed.join(", "),
            flip.map_or("-".into(), |v| format!("{v:.4}")),
            verdict(c.passed).to_string() + &expected_note(c)
        );
    }
    x.push_str("</table>\n");
    if order.iter().any(|c| c.frames.iter().any(|f| !f.passed)) {
        x.push_str("<h2>Failing frames</h2>\n");
        for c in &order {
            for f in c.frames.iter().filter(|f| !f.passed) {
                frame_section(&mut x, report_dir, c, f);
            }
        }
    }
    x.push_str("</body></html>\n");
    x
}
