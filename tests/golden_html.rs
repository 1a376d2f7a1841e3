//! End to end: the HTML report of a failing `kinetrace check` is one self-contained page
//! that opens and renders in a real browser (headless Chromium; Debian `chromium`, which
//! `tests/run` installs). Under CI a missing Chromium fails the test; elsewhere it is skipped
//! with a message. The screenshot is kept in `target/golden_html/screenshot.png`.

use crate::common;

use crate::common::golden;

use std::path::PathBuf;
use std::process::Command;

use common::*;
use golden::*;

fn chromium() -> Option<PathBuf> {
    test_support::require_tool(
        &["chromium", "chromium-browser", "google-chrome"],
        "--version",
        "headless Chromium (Debian: apt-get install chromium chromium-driver)",
    )
}

#[test]
fn the_html_report_is_self_contained_and_renders_in_chromium() {
    let tmp = tempfile::tempdir().unwrap();
    let case = case_copy(tmp.path(), "torso_arm");
    bless(&case);
    // A failing frame with everything on the page: a changed render, a new intersection.
    edit_json(&case.join("reach.rig.json"), |v| v["joints"][1]["axis"] = serde_json::json!([0, 0, -1]));
    let report = tmp.path().join("report");
    let (c, err, _) = check(&case, &report, &[]);
    assert_eq!(c, 3, "{err}");
    let page = std::fs::read_to_string(report.join("index.html")).unwrap();
    for needle in ["<table", "torso_arm", "FAIL", "new intersection", "data:image/png;base64,", "kinetrace bless"] {
        assert!(page.contains(needle), "index.html lacks {needle}");
    }
    // Nothing fetched from elsewhere: every src is a data URI, no links to other hosts.
    assert!(!page.contains("http://") && !page.contains("https://"), "external reference in index.html");
    assert_eq!(page.matches("src=\"").count(), page.matches("src=\"data:image/png;base64,").count());
    assert!(page.matches("<img").count() >= 10, "pictures of two failing frames");

    let Some(chromium) = chromium() else { return };
    let shot = tmp.path().join("shot.png");
    let o = Command::new(chromium)
        .args(["--headless", "--no-sandbox", "--disable-gpu", "--disable-dev-shm-usage", "--hide-scrollbars"])
        .arg(format!("--user-data-dir={}", tmp.path().join("profile").display()))
        .arg(format!("--screenshot={}", shot.display()))
        .arg("--window-size=1200,1500")
        .arg(format!("file://{}", report.join("index.html").display()))
        .output()
        .expect("chromium runs");
    assert!(o.status.success() && shot.is_file(), "chromium failed: {}", String::from_utf8_lossy(&o.stderr));
    let img = image::open(&shot).unwrap().to_rgb8();
    assert_eq!(img.dimensions(), (1200, 1500));
    // The page rendered: the red FAIL rows and verdicts, and many colours from the pictures.
    let red = img.pixels().filter(|p| p[0] > 150 && p[1] < 80 && p[2] < 80).count();
    let fail_row = img.pixels().filter(|p| (p[0], p[1], p[2]) == (0xfd, 0xe8, 0xe8)).count();
    let colours: std::collections::HashSet<[u8; 3]> = img.pixels().map(|p| p.0).collect();
    assert!(
        red > 20 && fail_row > 1000 && colours.len() > 500,
        "red {red}, fail rows {fail_row}, colours {}",
        colours.len()
    );
    let keep = repo().join("target/golden_html");
    if std::fs::create_dir_all(&keep).is_ok() {
        let _ = std::fs::copy(&shot, keep.join("screenshot.png"));
        let _ = std::fs::copy(report.join("index.html"), keep.join("index.html"));
    }
}
