//! The crate graph ARCHITECTURE.md draws, enforced: `server -> jobs -> {anim, raytracer}`,
//! nothing else between the workspace's own crates (dev-dependencies included, so a test
//! cannot reach around `jobs` either; a test-support crate may be used by any crate's tests).

use std::collections::BTreeSet;
use std::process::Command;

/// Allowed edges between workspace packages (from, to), any dependency kind.
const ALLOWED: &[(&str, &str)] = &[
    ("kinetrace-server", "kinetrace-jobs"),
    ("kinetrace-jobs", "kinetrace-anim"),
    ("kinetrace-jobs", "kinetrace-raytracer"),
];

/// Packages every crate may take as a dev-dependency.
const TEST_SUPPORT: &[&str] = &["kinetrace-test-support"];

#[test]
fn crates_depend_only_the_way_architecture_md_says() {
    let cargo = std::env::var("CARGO").unwrap_or_else(|_| "cargo".into());
    let manifest = concat!(env!("CARGO_MANIFEST_DIR"), "/../Cargo.toml");
    let out = Command::new(cargo)
        .args(["metadata", "--format-version", "1", "--no-deps", "--offline", "--manifest-path", manifest])
        .output()
        .expect("cargo metadata runs");
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let meta: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    let members: BTreeSet<String> =
        meta["packages"].as_array().unwrap().iter().map(|p| p["name"].as_str().unwrap().to_string()).collect();
    assert!(members.contains("kinetrace-jobs") && members.contains("kinetrace-server"), "{members:?}");
    let mut bad = Vec::new();
    for p in meta["packages"].as_array().unwrap() {
        let from = p["name"].as_str().unwrap();
        for d in p["dependencies"].as_array().unwrap() {
            let to = d["name"].as_str().unwrap();
            if !members.contains(to) {
                continue;
            }
            let dev = d["kind"].as_str() == Some("dev");
            let allowed = ALLOWED.contains(&(from, to)) || (dev && TEST_SUPPORT.contains(&to));
            if !allowed {
                bad.push(format!("{from} -> {to} ({})", d["kind"].as_str().unwrap_or("normal")));
            }
        }
    }
    assert!(bad.is_empty(), "dependencies ARCHITECTURE.md does not allow: {bad:?}");
}
