//! The bundled example against its golden metrics (`golden/leg_walk.metrics.json`): per
//! frame the mean colour, the coverage and the silhouette's bounding box. The tolerances
//! admit Monte Carlo noise from sampler or integrator changes, not a moved camera, a lost
//! light, a broken skin or a different pose.
//!
//! After an intended change, regenerate with
//! `KINETRACE_UPDATE_GOLDEN=1 cargo test --test golden_example` and review the diff.

mod common;

use common::*;
use serde_json::{Value, json};

fn metrics(path: &std::path::Path) -> Value {
    let (w, h, ch) = read_exr(path);
    let n = (w * h) as f64;
    let mean = |c: &str| ch[c].iter().map(|&v| v as f64).sum::<f64>() / n;
    let (mut x0, mut y0, mut x1, mut y1) = (w, h, 0, 0);
    for (i, &id) in ch["id.mesh"].iter().enumerate() {
        if id == 0.0 {
            let (x, y) = (i % w, i / w);
            x0 = x0.min(x);
            y0 = y0.min(y);
            x1 = x1.max(x);
            y1 = y1.max(y);
        }
    }
    json!({ "mean_rgb": [mean("R"), mean("G"), mean("B")], "coverage": mean("A"), "leg_bbox": [x0, y0, x1, y1] })
}

#[test]
fn the_example_matches_its_golden_metrics() {
    let dir = tempfile::tempdir().unwrap();
    let o =
        run(&["render", example_job().to_str().unwrap(), "--frames", "1-24:4", "--out", dir.path().to_str().unwrap()]);
    assert!(o.status.success(), "{}", stderr(&o));
    let frames: Vec<Value> = (1..=24)
        .step_by(4)
        .map(|f| {
            let mut m = metrics(&dir.path().join(format!("leg_walk.{f:04}.exr")));
            m["frame"] = f.into();
            m
        })
        .collect();
    let golden_path = repo().join("golden/leg_walk.metrics.json");
    if std::env::var_os("KINETRACE_UPDATE_GOLDEN").is_some() {
        let doc = json!({ "job": "examples/leg_walk/leg_walk.job.json", "frames": frames });
        std::fs::write(&golden_path, serde_json::to_string_pretty(&doc).unwrap() + "\n").unwrap();
        eprintln!("wrote {}", golden_path.display());
        return;
    }
    let golden: Value = serde_json::from_slice(&std::fs::read(&golden_path).expect("golden metrics exist")).unwrap();
    let golden = golden["frames"].as_array().unwrap();
    assert_eq!(golden.len(), frames.len());
    for (g, m) in golden.iter().zip(&frames) {
        let f = &m["frame"];
        assert_eq!(&g["frame"], f);
        for c in 0..3 {
            let (a, b) = (g["mean_rgb"][c].as_f64().unwrap(), m["mean_rgb"][c].as_f64().unwrap());
            assert!((a - b).abs() <= 0.03 * a, "frame {f}: mean channel {c} is {b}, golden {a}");
        }
        let (a, b) = (g["coverage"].as_f64().unwrap(), m["coverage"].as_f64().unwrap());
        assert!((a - b).abs() <= 0.01, "frame {f}: coverage {b}, golden {a}");
        for k in 0..4 {
            let (a, b) = (g["leg_bbox"][k].as_i64().unwrap(), m["leg_bbox"][k].as_i64().unwrap());
            assert!((a - b).abs() <= 2, "frame {f}: leg bounding box {} vs golden {}", m["leg_bbox"], g["leg_bbox"]);
        }
    }
}
