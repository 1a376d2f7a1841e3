//! Writes bent and twisted two-bone tubes as OBJ files, with what kinetrace measures on
//! them (signed volume, self-intersecting faces) in `results.json`, for the peer comparison
//! in `tests/peers/deform` (trimesh volumes, pymeshlab self-intersection selection).
//!
//!     cargo run -p kinetrace-anim --example export_deformed -- OUT_DIR

use std::fmt::Write as _;
use std::path::PathBuf;

use glam::DQuat;
use kinetrace_anim::deform::intersect::faces_of_self;
use kinetrace_anim::deform::testmesh::{Tube, two_bone_pose, two_bone_tube};
use kinetrace_anim::deform::{Welding, self_intersections, signed_volume};
use kinetrace_anim::skinning::{SkinnedVertices, Skinning, skin};

fn main() {
    let Some(out) = std::env::args().nth(1).map(PathBuf::from) else {
        eprintln!("usage: export_deformed OUT_DIR");
        std::process::exit(2);
    };
    if let Err(e) = std::fs::create_dir_all(&out) {
        eprintln!("{}: cannot create the folder: {e}", out.display());
        std::process::exit(1);
    }
    let t = Tube { rings: 33, segments: 24, ..Default::default() };
    let (_, mesh) = two_bone_tube(&t, 0.5);
    let welded = Welding::new(&mesh.positions).triangles(&mesh.indices);
    let deg = |d: f64| d.to_radians();
    let poses: Vec<(String, DQuat)> = [0.0, 60.0, 120.0, 150.0, 170.0]
        .iter()
        .map(|&a| (format!("bend{a:.0}"), DQuat::from_rotation_z(deg(a))))
        .chain([90.0, 180.0].iter().map(|&a| (format!("twist{a:.0}"), DQuat::from_rotation_x(deg(a)))))
        .chain(std::iter::once((
            "bend140_twist90".to_string(),
            DQuat::from_rotation_z(deg(140.0)) * DQuat::from_rotation_x(deg(90.0)),
        )))
        .collect();
    let mut cases = Vec::new();
    let mut out_v = SkinnedVertices::default();
    for (pose, q) in &poses {
        for method in [Skinning::Lbs, Skinning::Dqs] {
            let name = format!("{pose}_{}", method.name());
            skin(&mesh, &two_bone_pose(&t, *q), method, &[], &mut out_v);
            let mut obj = String::new();
            for p in &out_v.positions {
                // An f32 printed as the f64 it converts to reads back exactly.
                writeln!(obj, "v {} {} {}", p.x as f64, p.y as f64, p.z as f64).unwrap();
            }
            for f in &mesh.indices {
                writeln!(obj, "f {} {} {}", f[0] + 1, f[1] + 1, f[2] + 1).unwrap();
            }
            let file = format!("{name}.obj");
            if let Err(e) = std::fs::write(out.join(&file), obj) {
                eprintln!("{}: {e}", out.join(&file).display());
                std::process::exit(1);
            }
            let pairs = self_intersections(&out_v.positions, &mesh.indices, &welded);
            cases.push(serde_json::json!({
                "name": name,
                "obj": file,
                "volume": signed_volume(&out_v.positions, &mesh.indices),
                "pairs": pairs.len(),
                "faces": faces_of_self(&pairs),
            }));
        }
    }
    let text = serde_json::to_string_pretty(&serde_json::json!({ "cases": cases })).unwrap();
    if let Err(e) = std::fs::write(out.join("results.json"), text) {
        eprintln!("{}: {e}", out.join("results.json").display());
        std::process::exit(1);
    }
    println!("wrote {} meshes to {}", cases.len(), out.display());
}
