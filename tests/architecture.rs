//! The crate graph ARCHITECTURE.md draws, enforced: `server -> {golden, farm} -> jobs ->
//! {anim, raytracer}` (and `server -> jobs`), nothing else between the workspace's own crates (dev-dependencies included, so a test
//! cannot reach around `jobs` either; a test-support crate may be used by any crate's tests).
//! Test fixtures inside a library (`kinetrace-anim`'s `test-fixtures` feature) are switched on
//! by dev-dependencies only, so they are never part of what a front end builds.

use std::collections::BTreeSet;
use std::process::Command;

/// Allowed edges between workspace packages (from, to), any dependency kind.
const ALLOWED: &[(&str, &str)] = &[
    ("kinetrace-server", "kinetrace-jobs"),
    ("kinetrace-server", "kinetrace-golden"),
    ("kinetrace-server", "kinetrace-farm"),
    ("kinetrace-golden", "kinetrace-jobs"),
    ("kinetrace-farm", "kinetrace-jobs"),
    ("kinetrace-jobs", "kinetrace-anim"),
    ("kinetrace-jobs", "kinetrace-raytracer"),
];

/// The workspace's library and binary crates: (package, folder).
const CRATES: &[(&str, &str)] = &[
    ("kinetrace-anim", "anim"),
    ("kinetrace-raytracer", "raytracer"),
    ("kinetrace-jobs", "jobs"),
    ("kinetrace-farm", "jobs/farm"),
    ("kinetrace-golden", "golden"),
    ("kinetrace-server", "server"),
];

/// Packages every crate may take as a dev-dependency.
const TEST_SUPPORT: &[&str] = &["kinetrace-test-support"];

/// `cargo metadata` of the workspace (its own packages only).
fn workspace_metadata() -> serde_json::Value {
    let cargo = std::env::var("CARGO").unwrap_or_else(|_| "cargo".into());
    let manifest = concat!(env!("CARGO_MANIFEST_DIR"), "/../Cargo.toml");
    let out = Command::new(cargo)
        .args(["metadata", "--format-version", "1", "--no-deps", "--offline", "--manifest-path", manifest])
        .output()
        .expect("cargo metadata runs");
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    serde_json::from_slice(&out.stdout).unwrap()
}

#[test]
fn crates_depend_only_the_way_architecture_md_says() {
    let meta = workspace_metadata();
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
            // A crate's dev-dependency on itself only switches on its own test features
            // (`kinetrace-anim`'s `test-fixtures` for its benches): no edge between crates.
            let allowed = ALLOWED.contains(&(from, to)) || (dev && (TEST_SUPPORT.contains(&to) || from == to));
            if !allowed {
                bad.push(format!("{from} -> {to} ({})", d["kind"].as_str().unwrap_or("normal")));
            }
        }
    }
    assert!(bad.is_empty(), "dependencies ARCHITECTURE.md does not allow: {bad:?}");
}

#[test]
fn test_fixtures_are_switched_on_by_dev_dependencies_only() {
    let meta = workspace_metadata();
    let packages = meta["packages"].as_array().unwrap();
    let anim = packages.iter().find(|p| p["name"] == "kinetrace-anim").unwrap();
    assert!(anim["features"]["test-fixtures"].is_array(), "anim has a test-fixtures feature");
    let default = anim["features"]["default"].as_array().cloned().unwrap_or_default();
    assert!(!default.iter().any(|f| f == "test-fixtures"), "test-fixtures is not a default feature");
    let mut dev_users = Vec::new();
    for p in packages {
        for d in p["dependencies"].as_array().unwrap().iter().filter(|d| d["name"] == "kinetrace-anim") {
            if d["features"].as_array().unwrap().iter().any(|f| f == "test-fixtures") {
                let dev = d["kind"].as_str() == Some("dev");
                assert!(dev, "{} switches on test-fixtures outside its dev-dependencies", p["name"]);
                dev_users.push(p["name"].as_str().unwrap().to_string());
            }
        }
    }
    dev_users.sort();
    assert_eq!(dev_users, ["kinetrace-anim", "kinetrace-jobs"]);
}

/// Every `.rs` file below `dir`.
fn rust_files(dir: &std::path::Path) -> Vec<std::path::PathBuf> {
    let mut out = Vec::new();
    for e in std::fs::read_dir(dir).unwrap().flatten() {
        let p = e.path();
        if p.is_dir() {
            out.extend(rust_files(&p));
        } else if p.extension().is_some_and(|x| x == "rs") {
            out.push(p);
        }
    }
    out
}

/// The top-level modules of a crate and which others each one names (`crate::x` in a
/// non-comment line of any of its files; unit-test files and `mod tests` blocks left out,
/// since tests may reach anywhere).
fn module_graph(src: &std::path::Path) -> std::collections::BTreeMap<String, BTreeSet<String>> {
    let files = rust_files(src);
    let mut graph: std::collections::BTreeMap<String, BTreeSet<String>> = Default::default();
    for f in files {
        let name = f.file_name().unwrap().to_string_lossy().to_string();
        if name == "tests.rs" || name.ends_with("_tests.rs") {
            continue;
        }
        let rel = f.strip_prefix(src).unwrap();
        let top = rel.components().next().unwrap().as_os_str().to_string_lossy().trim_end_matches(".rs").to_string();
        if top == "lib" || top == "main" {
            continue;
        }
        let text = std::fs::read_to_string(&f).unwrap();
        let code = text.split("#[cfg(test)]\nmod tests {").next().unwrap();
        for line in code.lines().filter(|l| !l.trim_start().starts_with("//")) {
            for (i, _) in line.match_indices("crate::") {
                let name: String =
                    line[i + 7..].chars().take_while(|c| c.is_ascii_alphanumeric() || *c == '_').collect();
                if !name.is_empty() && name != top && name.chars().next().unwrap().is_ascii_lowercase() {
                    graph.entry(top.clone()).or_default().insert(name);
                }
            }
        }
        graph.entry(top).or_default();
    }
    graph
}

/// A cycle in `graph`, if there is one (depth-first search).
fn find_cycle(graph: &std::collections::BTreeMap<String, BTreeSet<String>>) -> Option<Vec<String>> {
    fn dfs<'a>(
        v: &'a str,
        graph: &'a std::collections::BTreeMap<String, BTreeSet<String>>,
        state: &mut std::collections::HashMap<&'a str, u8>,
        stack: &mut Vec<&'a str>,
    ) -> Option<Vec<String>> {
        state.insert(v, 1);
        stack.push(v);
        for w in graph.get(v).into_iter().flatten() {
            match state.get(w.as_str()) {
                Some(1) => {
                    let at = stack.iter().position(|s| s == w).unwrap();
                    let mut c: Vec<String> = stack[at..].iter().map(|s| s.to_string()).collect();
                    c.push(w.clone());
                    return Some(c);
                }
                None => {
                    if let Some(c) = dfs(w, graph, state, stack) {
                        return Some(c);
                    }
                }
                _ => {}
            }
        }
        stack.pop();
        state.insert(v, 2);
        None
    }
    let mut state = std::collections::HashMap::new();
    for v in graph.keys() {
        if !state.contains_key(v.as_str())
            && let Some(c) = dfs(v, graph, &mut state, &mut Vec::new())
        {
            return Some(c);
        }
    }
    None
}

/// No crate's top-level modules form a cycle (ARCHITECTURE.md's layers inside each crate):
/// `anim`'s core knows no importer or clip kind, `jobs`' `load` and `scene` do not use each
/// other both ways, and so on.
#[test]
fn no_module_cycle_in_any_crate() {
    let root = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("..");
    for &(_, krate) in CRATES {
        let graph = module_graph(&root.join(krate).join("src"));
        assert!(graph.len() > 3, "{krate}: read {} modules", graph.len());
        if let Some(cycle) = find_cycle(&graph) {
            panic!("module cycle in {krate}: {}", cycle.join(" -> "));
        }
    }
    // The check sees cycles: two modules naming each other are one.
    let mut g = std::collections::BTreeMap::new();
    g.insert("a".to_string(), BTreeSet::from(["b".to_string()]));
    g.insert("b".to_string(), BTreeSet::from(["a".to_string()]));
    assert_eq!(find_cycle(&g), Some(vec!["a".into(), "b".into(), "a".into()]));
}

/// Every source file of a crate as a module path (`accel/wide_bvh.rs` is `accel::wide_bvh`,
/// `accel/mod.rs` is `accel`), and the other modules each one names: `crate::a::b::Item` and
/// `super::b::Item` resolved to the longest module path they start with. A module naming one
/// of its ancestors (a child using its parent's types, which `mod.rs` declares) is not an
/// edge: that is the module tree itself. Tests are left out as in [`module_graph`].
fn file_graph(src: &std::path::Path) -> std::collections::BTreeMap<String, BTreeSet<String>> {
    let files = rust_files(src);
    let module_of = |f: &std::path::Path| -> Vec<String> {
        let rel = f.strip_prefix(src).unwrap();
        let mut parts: Vec<String> =
            rel.iter().map(|c| c.to_string_lossy().trim_end_matches(".rs").to_string()).collect();
        if matches!(parts.last().map(String::as_str), Some("mod" | "lib" | "main")) {
            parts.pop();
        }
        parts
    };
    let modules: BTreeSet<Vec<String>> = files.iter().map(|f| module_of(f)).collect();
    let mut graph: std::collections::BTreeMap<String, BTreeSet<String>> = Default::default();
    for f in &files {
        let name = f.file_name().unwrap().to_string_lossy().to_string();
        if name == "tests.rs" || name.ends_with("_tests.rs") {
            continue;
        }
        let me = module_of(f);
        // `super` of this file's module.
        let parent: Vec<String> = if me.is_empty() { Vec::new() } else { me[..me.len() - 1].to_vec() };
        let text = std::fs::read_to_string(f).unwrap();
        let code = text.split("#[cfg(test)]\nmod tests {").next().unwrap();
        let node = me.join("::");
        graph.entry(node.clone()).or_default();
        for line in code.lines().filter(|l| !l.trim_start().starts_with("//")) {
            for start in ["crate::", "super::"] {
                for (i, _) in line.match_indices(start) {
                    // Not the tail of a longer path (`super::super::`, `x::crate::`).
                    if i >= 2 && &line[i - 2..i] == "::" {
                        continue;
                    }
                    let rest = &line[i..];
                    let segments: Vec<&str> = rest.split("::").collect();
                    let mut base = if start == "crate::" { Vec::new() } else { parent.clone() };
                    let mut idents = segments[1..]
                        .iter()
                        .map(|s| s.chars().take_while(|c| c.is_ascii_alphanumeric() || *c == '_').collect::<String>());
                    let mut target = base.clone();
                    for ident in idents.by_ref() {
                        if ident == "super" {
                            base.pop();
                            target = base.clone();
                            continue;
                        }
                        let mut next = target.clone();
                        next.push(ident.clone());
                        if ident.is_empty() || !modules.contains(&next) {
                            break;
                        }
                        target = next;
                    }
                    let is_ancestor = target.len() <= me.len() && me[..target.len()] == target[..];
                    if !is_ancestor {
                        graph.get_mut(&node).unwrap().insert(target.join("::"));
                    }
                }
            }
        }
    }
    graph
}

/// No two files of a crate use each other, directly or around a loop (a file-level cycle
/// is two ideas that cannot be read apart): `wide_bvh` and `wide_collapse`, `api` and
/// `upload` once did.
#[test]
fn no_file_cycle_in_any_crate() {
    let root = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("..");
    for &(_, krate) in CRATES {
        let graph = file_graph(&root.join(krate).join("src"));
        assert!(graph.len() > 3, "{krate}: read {} files", graph.len());
        if let Some(cycle) = find_cycle(&graph) {
            panic!("file cycle in {krate}: {}", cycle.join(" -> "));
        }
    }
}

/// ARCHITECTURE.md's module list names every top-level module of every crate (`* \`name\`:`
/// under the crate's heading), so the map a newcomer reads is complete.
#[test]
fn architecture_md_names_every_top_level_module() {
    let root = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("..");
    let doc = std::fs::read_to_string(root.join("ARCHITECTURE.md")).unwrap();
    let mut missing = Vec::new();
    for &(krate, dir) in CRATES {
        let heading = format!("#### `{krate}`");
        let section = doc.split(&heading).nth(1).unwrap_or_else(|| panic!("ARCHITECTURE.md has no `{heading}`"));
        let section = section.split("\n#").next().unwrap();
        let src = root.join(dir).join("src");
        let lib = if src.join("lib.rs").is_file() { src.join("lib.rs") } else { src.join("main.rs") };
        for line in std::fs::read_to_string(lib).unwrap().lines() {
            let decl = line.trim_start_matches("pub(crate) ").trim_start_matches("pub ");
            if let Some(name) = decl.strip_prefix("mod ").and_then(|r| r.strip_suffix(';'))
                && !section.contains(&format!("* `{name}`:"))
            {
                missing.push(format!("{krate}::{name}"));
            }
        }
    }
    assert!(missing.is_empty(), "ARCHITECTURE.md does not list: {missing:?}");
}

/// The jobs core is a facade: its modules are private and `lib.rs` re-exports what the
/// channels use, except the job file's types (`spec`) and the output folder's names
/// (`layout`), which are the formats themselves. A new `pub mod` is a decision, made here.
#[test]
fn the_jobs_core_exposes_only_its_facade() {
    let lib = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../jobs/src/lib.rs");
    let public: Vec<String> = std::fs::read_to_string(lib)
        .unwrap()
        .lines()
        .filter_map(|l| l.strip_prefix("pub mod ").and_then(|r| r.strip_suffix(';')).map(str::to_string))
        .collect();
    assert_eq!(public, ["layout", "spec"], "public modules of kinetrace-jobs");
}
