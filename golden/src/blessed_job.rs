//! The job a golden case was blessed with, as `metrics.json` records it: the canonical job
//! spec (as parsed and written back, so formatting and defaults do not matter) and the
//! sha256 of every file the job reads. When a case fails, what differs from it comes first
//! in the report ("skinning: lbs -> dqs", "rig Fox.glb changed"): the cause, before the
//! pixels it moved.

use std::collections::BTreeMap;

use serde::{Deserialize, Serialize};
use serde_json::Value;

use jobs::JobError;
use jobs::LoadedJob;
use jobs::{referenced_files, sha256_hex};

/// Most differences listed; the rest are counted.
const MAX_LINES: usize = 24;

/// One file the job reads.
#[derive(Debug, Clone, Serialize, Deserialize, PartialEq, Eq)]
pub struct BlessedInput {
    /// The field that names it (`rig.path`, `clip.path`, `rig.path -> buffers[0].uri`).
    pub field: String,
    /// The file as the job names it.
    pub name: String,
    /// sha256 of its bytes, lower-case hex.
    pub sha256: String,
}

/// The job as it was blessed.
#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
pub struct BlessedJob {
    /// The job spec, canonical (every field written out, defaults included).
    pub spec: Value,
    /// Every file the job reads, in the job's order (rig, its resources, clip, environment).
    pub inputs: Vec<BlessedInput>,
}

impl BlessedJob {
    /// The record of `job` as loaded now.
    pub fn of(job: &LoadedJob) -> Result<BlessedJob, JobError> {
        let spec = serde_json::to_value(job.spec()).expect("job specs always serialise");
        let mut inputs = Vec::new();
        // Golden cases run from the command line: the CLI's input policy.
        let sandbox = jobs::InputPolicy::default().sandbox(job.base_dir())?;
        for f in referenced_files(job.spec(), &sandbox)? {
            let bytes = std::fs::read(&f.path).map_err(|e| JobError::unreadable(&f.path, "a file of the job", e))?;
            inputs.push(BlessedInput { field: f.field, name: f.name, sha256: sha256_hex(&bytes) });
        }
        Ok(BlessedJob { spec, inputs })
    }

    /// What differs from this record in `now`, one line each, spec fields first
    /// (`skinning: lbs -> dqs`), then files (`rig Fox.glb changed`); empty when nothing does.
    pub fn differences(&self, now: &BlessedJob) -> Vec<String> {
        let mut out = Vec::new();
        diff_values("", &today(&self.spec), &now.spec, &mut out);
        for old in &self.inputs {
            match now.inputs.iter().find(|n| n.field == old.field) {
                Some(n) if n.name == old.name && n.sha256 != old.sha256 => {
                    out.push(format!("{} {} changed", label(&old.field), file_name(&old.name)));
                }
                Some(_) => {} // same bytes, or renamed (the spec's line says so)
                None => out.push(format!("{} {} is no longer read", label(&old.field), file_name(&old.name))),
            }
        }
        for n in now.inputs.iter().filter(|n| !self.inputs.iter().any(|o| o.field == n.field)) {
            out.push(format!("{} {} is new", label(&n.field), file_name(&n.name)));
        }
        if out.len() > MAX_LINES {
            let more = out.len() - MAX_LINES;
            out.truncate(MAX_LINES);
            out.push(format!("... and {more} more difference(s) from the blessed job"));
        }
        out
    }
}

/// The blessed spec as today's kinetrace reads it: parsed and written back, so fields added
/// since it was blessed (a check that did not exist then) stand at their defaults, as they do
/// in the job now, and are not reported as changes the user made. A spec today's parser
/// refuses is compared as it was recorded.
fn today(blessed: &Value) -> Value {
    match jobs::parse_spec(&blessed.to_string(), "metrics.json") {
        Ok((spec, _)) => serde_json::to_value(spec).expect("job specs always serialise"),
        Err(_) => blessed.clone(),
    }
}

/// `rig.path` -> `rig`, `rig.path -> buffers[0].uri` -> `rig buffers[0]`.
fn label(field: &str) -> String {
    match field.split_once(" -> ") {
        Some((owner, inner)) => {
            format!("{} {}", owner.trim_end_matches(".path"), inner.trim_end_matches(".uri"))
        }
        None => field.trim_end_matches(".path").to_string(),
    }
}

fn file_name(name: &str) -> &str {
    name.rsplit(['/', '\\']).next().unwrap_or(name)
}

/// A value in a difference line: strings bare, the rest as JSON.
fn shown(v: &Value) -> String {
    match v {
        Value::String(s) => s.clone(),
        other => other.to_string(),
    }
}

fn diff_values(path: &str, old: &Value, new: &Value, out: &mut Vec<String>) {
    let at = |key: &str| if path.is_empty() { key.to_string() } else { format!("{path}.{key}") };
    match (old, new) {
        (Value::Object(a), Value::Object(b)) => {
            let keys: BTreeMap<&String, ()> = a.keys().chain(b.keys()).map(|k| (k, ())).collect();
            for k in keys.keys() {
                match (a.get(*k), b.get(*k)) {
                    (Some(x), Some(y)) => diff_values(&at(k), x, y, out),
                    (Some(x), None) => out.push(format!("{}: {} -> absent", at(k), shown(x))),
                    (None, Some(y)) => out.push(format!("{}: absent -> {}", at(k), shown(y))),
                    (None, None) => {}
                }
            }
        }
        (Value::Array(a), Value::Array(b)) if a.len() == b.len() => {
            for (i, (x, y)) in a.iter().zip(b).enumerate() {
                diff_values(&format!("{path}[{i}]"), x, y, out);
            }
        }
        (a, b) if a != b => out.push(format!("{path}: {} -> {}", shown(a), shown(b))),
        _ => {}
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use serde_json::json;

    fn input(field: &str, name: &str, sha: &str) -> BlessedInput {
        BlessedInput { field: field.into(), name: name.into(), sha256: sha.into() }
    }

    #[test]
    fn differences_name_the_field_and_the_file() {
        let old = BlessedJob {
            spec: json!({"skinning": "lbs", "render": {"spp": 4, "lights": [1, 2]}, "rig": {"path": "models/Fox.glb"}}),
            inputs: vec![
                input("rig.path", "models/Fox.glb", "aa"),
                input("rig.path -> buffers[0].uri", "models/Fox.bin", "bb"),
            ],
        };
        let new = BlessedJob {
            spec: json!({"skinning": "dqs", "render": {"spp": 4, "lights": [1, 2, 3]}, "rig": {"path": "models/Fox.glb"}, "fps": 30}),
            inputs: vec![input("rig.path", "models/Fox.glb", "cc"), input("clip.path", "walk.bvh", "dd")],
        };
        assert_eq!(
            old.differences(&new),
            [
                "fps: absent -> 30",
                "render.lights: [1,2] -> [1,2,3]",
                "skinning: lbs -> dqs",
                "rig Fox.glb changed",
                "rig buffers[0] Fox.bin is no longer read",
                "clip walk.bvh is new",
            ]
        );
        assert!(old.differences(&old).is_empty());
    }

    /// A spec blessed before a field existed (here: every motion check and `fps`) differs from
    /// the same job today only where the user changed it.
    #[test]
    fn fields_added_since_the_blessing_are_not_changes() {
        let text = r#"{"version": 1, "name": "arm", "rig": {"path": "arm.rig.json"}, "clip": {"kind": "rest"}, "frames": "0", "skinning": "lbs"}"#;
        let (spec, _) = jobs::parse_spec(text, "job.json").unwrap();
        let mut blessed = serde_json::to_value(&spec).unwrap();
        assert!(blessed.as_object_mut().unwrap().remove("fps").is_some());
        for key in ["foot_slide", "floor", "pop", "jitter", "floor_height", "hover_seconds"] {
            assert!(blessed["checks"].as_object_mut().unwrap().remove(key).is_some(), "{key}");
        }
        let old = BlessedJob { spec: blessed, inputs: Vec::new() };
        let mut changed = serde_json::to_value(&spec).unwrap();
        changed["skinning"] = json!("dqs");
        assert_eq!(old.differences(&BlessedJob { spec: changed, inputs: Vec::new() }), ["skinning: lbs -> dqs"]);
    }
}
