//! `junit.xml`: one test case per frame's image and per frame and check, in the JUnit
//! schema GitLab (`artifacts:reports:junit`) and GitHub's test-report actions read:
//! `testsuites > testsuite (one per golden case) > testcase (classname, name, time)` with
//! a `failure` (message attribute and text) or an `error` (the case could not run).
//!
//! Written by hand: a few elements with escaped text, not worth a dependency.

use std::collections::BTreeSet;
use std::fmt::Write;

use super::report::{CaseResult, CheckReport};

/// XML-escapes text and attribute values; drops characters XML 1.0 cannot hold.
pub fn escape(s: &str) -> String {
    let mut out = String::with_capacity(s.len());
    for c in s.chars() {
        match c {
            '&' => out.push_str("&amp;"),
            '<' => out.push_str("&lt;"),
            '>' => out.push_str("&gt;"),
            '"' => out.push_str("&quot;"),
            '\'' => out.push_str("&apos;"),
            '\t' | '\n' | '\r' => out.push(c),
            c if (c as u32) < 0x20 => {}
            c => out.push(c),
        }
    }
    out
}

struct TestCase {
    name: String,
    failure: Option<(String, String)>,
    error: Option<String>,
    out: Option<String>,
}

/// A failure's message and text with what differs from the blessed job first: the cause
/// before the pixel lines it explains.
fn failure(changes: &[String], lines: &[String]) -> Option<(String, String)> {
    let first = lines.first()?;
    if changes.is_empty() {
        return Some((first.clone(), lines.join("\n")));
    }
    let message = format!("the job differs from the blessed job: {}; {first}", changes.join("; "));
    let text = changes.iter().map(|c| format!("job: {c}")).chain(lines.iter().cloned()).collect::<Vec<_>>();
    Some((message, text.join("\n")))
}

fn cases_of(case: &CaseResult) -> Vec<TestCase> {
    let mut out = Vec::new();
    let changes = &case.job_changes;
    if let Some(e) = &case.error {
        out.push(TestCase { name: "case".into(), failure: None, error: Some(e.clone()), out: None });
        return out;
    }
    for f in &case.frames {
        let frame = format!("frame {:04}", f.frame);
        if case.images {
            let mut lines: Vec<String> = f.image_error.iter().cloned().collect();
            if let Some(i) = &f.image {
                lines.extend(i.failures());
            }
            let where_ = f.images.diff.as_ref().map(|d| format!("[[ATTACHMENT|{d}]]"));
            out.push(TestCase {
                name: format!("{frame} image"),
                failure: failure(changes, &lines),
                error: None,
                out: where_,
            });
        }
        let mut checks: BTreeSet<String> = f.checks.iter().map(|c| c.check.to_string()).collect();
        checks.extend(f.metrics.iter().map(|m| m.check.clone()));
        for check in checks {
            let lines: Vec<String> = f.metrics.iter().filter(|m| m.check == check).map(|m| m.message.clone()).collect();
            let mut now = f.checks.iter().find(|c| c.check == check).map(|c| c.message.clone());
            if f.expected_failures.contains(&check) {
                now = now.map(|n| format!("expected failure (case.json expect_failing): {n}"));
            }
            out.push(TestCase {
                name: format!("{frame} check {check}"),
                failure: failure(changes, &lines).map(|(m, mut text)| {
                    if let Some(n) = &now {
                        text.push_str(&format!("\nnow: {n}"));
                    }
                    (m, text)
                }),
                error: None,
                out: now,
            });
        }
        if let Some(e) = &f.metrics_error {
            out.push(TestCase {
                name: format!("{frame} metrics"),
                failure: failure(changes, std::slice::from_ref(e)),
                error: None,
                out: None,
            });
        }
    }
    out
}

/// The JUnit XML document of a check report.
pub fn junit_xml(report: &CheckReport) -> String {
    let suites: Vec<(&CaseResult, Vec<TestCase>)> = report.cases.iter().map(|c| (c, cases_of(c))).collect();
    let count = |f: fn(&TestCase) -> bool| suites.iter().flat_map(|(_, t)| t).filter(|t| f(t)).count();
    let (tests, failures, errors) = (count(|_| true), count(|t| t.failure.is_some()), count(|t| t.error.is_some()));
    let mut x = String::from("<?xml version=\"1.0\" encoding=\"UTF-8\"?>\n");
    let _ = writeln!(
        x,
        "<testsuites name=\"kinetrace check\" tests=\"{tests}\" failures=\"{failures}\" errors=\"{errors}\" time=\"{:.3}\">",
        report.summary.seconds
    );
    for (case, tests) in &suites {
        let per = |f: fn(&TestCase) -> bool| tests.iter().filter(|t| f(t)).count();
        let _ = writeln!(
            x,
            "  <testsuite name=\"golden/{}\" tests=\"{}\" failures=\"{}\" errors=\"{}\" skipped=\"0\" time=\"{:.3}\">",
            escape(&case.name),
            tests.len(),
            per(|t| t.failure.is_some()),
            per(|t| t.error.is_some()),
            case.seconds
        );
        let time = if tests.is_empty() { 0.0 } else { case.seconds / tests.len() as f64 };
        for t in tests {
            let _ = write!(
                x,
                "    <testcase classname=\"golden.{}\" name=\"{}\" time=\"{time:.3}\"",
                escape(&case.name),
                escape(&t.name)
            );
            if t.failure.is_none() && t.error.is_none() && t.out.is_none() {
                x.push_str("/>\n");
                continue;
            }
            x.push_str(">\n");
            if let Some((msg, text)) = &t.failure {
                let _ = writeln!(
                    x,
                    "      <failure type=\"golden\" message=\"{}\">{}</failure>",
                    escape(msg),
                    escape(text)
                );
            }
            if let Some(e) = &t.error {
                let _ = writeln!(x, "      <error type=\"case\" message=\"{}\">{}</error>", escape(e), escape(e));
            }
            if let Some(o) = &t.out {
                let _ = writeln!(x, "      <system-out>{}</system-out>", escape(o));
            }
            x.push_str("    </testcase>\n");
        }
        x.push_str("  </testsuite>\n");
    }
    x.push_str("</testsuites>\n");
    x
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn escapes_markup_and_control_characters() {
        assert_eq!(escape("a<b & \"c\" 'd'>\u{1}"), "a&lt;b &amp; &quot;c&quot; &apos;d&apos;&gt;");
    }
}
