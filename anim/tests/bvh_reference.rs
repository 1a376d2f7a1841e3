//! BVH against outside references: world positions from pybvh (`reference/*.pybvh.json`), an
//! independent matrix FK on every frame of every asset, and the hand-made edge files.
//!
//! Assets: `$KINETRACE_ASSETS`, else `<CARGO_MANIFEST_DIR>/../../shared/assets`. Without them
//! the tests print where they looked and pass, unless `$CI` is set, where they fail.
//!
//! Tolerances: `|a - b| <= slack + 1e-9 * max(1, |b|)` per coordinate, `b` the reference.
//! `slack` is half a unit of the last decimal the reference JSON keeps (the shipped pybvh files
//! are rounded to 6 decimals, so 5e-7); it is 0 for full-precision references.

use std::path::{Path, PathBuf};

use kinetrace_anim as anim;

use anim::Pose;
use anim::joint::JointKind;
use anim::mocap::{BvhFile, BvhOptions, RootPosition, load_bvh};
use glam::{DAffine3, DMat3, DVec3};

fn assets() -> Option<PathBuf> {
    test_support::require_asset(&["bvh", "reference"])
}

fn load(path: &Path, options: &BvhOptions) -> BvhFile {
    load_bvh(path, options).unwrap_or_else(|e| panic!("{e}"))
}

/// World positions of every joint (End Sites included) at `frame`, via the crate's FK.
fn world_positions(bvh: &BvhFile, frame: usize) -> Vec<DVec3> {
    let mut pose = Pose::rest(&bvh.skeleton);
    bvh.clip.sample_frame(frame, &mut pose);
    let mut world = Vec::new();
    anim::fk::forward_kinematics(&bvh.skeleton, &pose.local, DAffine3::IDENTITY, &mut world);
    world.iter().map(|m| m.translation).collect()
}

fn files_in(dir: &Path, ext: &str) -> Vec<PathBuf> {
    let mut files: Vec<PathBuf> = std::fs::read_dir(dir)
        .unwrap_or_else(|e| panic!("{}: {e}", dir.display()))
        .map(|e| e.unwrap().path())
        .filter(|p| p.is_file() && p.to_string_lossy().ends_with(ext))
        .collect();
    files.sort();
    files
}

/// Largest number of digits after a decimal point anywhere in `text`.
fn max_decimals(text: &str) -> usize {
    let (mut best, mut run, mut in_frac) = (0, 0, false);
    for c in text.chars() {
        if in_frac && c.is_ascii_digit() {
            run += 1;
            best = best.max(run);
        } else {
            in_frac = c == '.';
            run = 0;
        }
    }
    best
}

#[test]
fn world_positions_match_pybvh() {
    let Some(assets) = assets() else { return };
    let refs = files_in(&assets.join("reference"), ".pybvh.json");
    assert!(!refs.is_empty(), "no reference/*.pybvh.json in {}", assets.display());
    for ref_path in refs {
        let text = std::fs::read_to_string(&ref_path).unwrap();
        let json: serde_json::Value = serde_json::from_str(&text).unwrap();
        let source = json["source"].as_str().expect("source");
        let bvh_path = assets.join(source.strip_prefix("data/").unwrap_or(source));
        let convention = json["convention"].as_str().unwrap_or("");
        let root_position = if convention.contains("REPLACE") {
            RootPosition::Replace
        } else if convention.contains("ADD") {
            RootPosition::AddToOffset
        } else {
            panic!("{}: unknown convention '{convention}'", ref_path.display())
        };
        let decimals = max_decimals(&text);
        let slack = if decimals <= 8 { 0.5 * 10f64.powi(-(decimals as i32)) } else { 0.0 };
        let bvh = load(&bvh_path, &BvhOptions { root_position, ..Default::default() });

        // pybvh lists the same depth-first nodes; its End Sites are "EndSite<parent>", ours
        // "<parent>_End". Match by position and check the names agree.
        let nodes: Vec<&str> = json["nodes"].as_array().unwrap().iter().map(|n| n.as_str().unwrap()).collect();
        assert_eq!(nodes.len(), bvh.skeleton.len(), "{}: node count", ref_path.display());
        for (i, (theirs, ours)) in nodes.iter().zip(bvh.skeleton.joints()).enumerate() {
            let expected = match theirs.strip_prefix("EndSite") {
                Some(parent) => format!("{parent}_End"),
                None => theirs.to_string(),
            };
            assert_eq!(ours.name, expected, "{}: node {i}", ref_path.display());
        }

        let (mut max_abs, mut max_rel, mut extent) = (0.0f64, 0.0f64, 0.0f64);
        let frames = json["frames"].as_object().unwrap();
        for (key, positions) in frames {
            let f: usize = key.parse().unwrap();
            assert!(f < bvh.clip.frame_count());
            let ours = world_positions(&bvh, f);
            for (j, p) in positions.as_array().unwrap().iter().enumerate() {
                let p: Vec<f64> = p.as_array().unwrap().iter().map(|v| v.as_f64().unwrap()).collect();
                for axis in 0..3 {
                    let (a, b) = (ours[j][axis], p[axis]);
                    let err = (a - b).abs();
                    max_abs = max_abs.max(err);
                    max_rel = max_rel.max(err / b.abs().max(1.0));
                    extent = extent.max(b.abs());
                    assert!(
                        err <= slack + 1e-9 * b.abs().max(1.0),
                        "{}: frame {f} node {} ({}) axis {axis}: ours {a}, pybvh {b}, error {err:e}",
                        ref_path.display(),
                        j,
                        nodes[j]
                    );
                }
            }
        }
        println!(
            "{}: {} frames x {} nodes, max abs error {max_abs:.3e}, max rel error {max_rel:.3e} (reference has {decimals} decimals, slack {slack:e}; extent {extent:.3})",
            ref_path.file_name().unwrap().to_string_lossy(),
            frames.len(),
            nodes.len()
        );
    }
}

/// Motion values of a BVH file, read naively: the non-blank lines after `Frame Time`.
fn motion_values(text: &str) -> Vec<Vec<f64>> {
    let mut lines = text.lines().skip_while(|l| !l.trim_start().to_ascii_lowercase().starts_with("frame time"));
    lines.next();
    lines.filter(|l| !l.trim().is_empty()).map(|l| l.split_whitespace().map(|v| v.parse().unwrap()).collect()).collect()
}

/// FK written independently of the crate's transforms: rotation matrices from Euler angles,
/// position channels replacing the OFFSET, world = parent * [R | t].
fn matrix_fk(bvh: &BvhFile, values: &[f64]) -> Vec<DVec3> {
    let joints = bvh.skeleton.joints();
    let mut world: Vec<(DMat3, DVec3)> = Vec::with_capacity(joints.len());
    let mut k = 0;
    for (i, joint) in joints.iter().enumerate() {
        let mut t = joint.rest.translation;
        let mut r = DMat3::IDENTITY;
        for ch in &bvh.channels[i] {
            let v = values[k];
            k += 1;
            let a = ch.axis_index();
            if ch.is_position() {
                t[a] = v;
            } else {
                let rad = v.to_radians();
                r *= [DMat3::from_rotation_x, DMat3::from_rotation_y, DMat3::from_rotation_z][a](rad);
            }
        }
        world.push(match joint.parent {
            Some(p) => (world[p].0 * r, world[p].0 * t + world[p].1),
            None => (r, t),
        });
    }
    assert_eq!(k, values.len());
    world.into_iter().map(|(_, t)| t).collect()
}

#[test]
fn every_bvh_asset_loads_and_matches_matrix_fk() {
    let Some(assets) = assets() else { return };
    let expected_frames = [
        ("bvh_anim_test_simple.bvh", 2),
        ("bvhio_example.bvh", 2),
        ("cmu_12_01_walk.bvh", 524),
        ("cmu_131_01.bvh", 994),
        ("cmu_131_03.bvh", 1102),
        ("cmu_scaled_131_01.bvh", 995), // the last frame is written twice
        ("edge_full_precision_frame_time.bvh", 3),
        ("edge_rotation_first_root.bvh", 4),
        ("pybvh_bvh_example.bvh", 75),
    ];
    let files = files_in(&assets.join("bvh"), ".bvh");
    assert!(files.len() >= expected_frames.len(), "{} BVH files found", files.len());
    for path in files {
        let name = path.file_name().unwrap().to_string_lossy().to_string();
        let bvh = load(&path, &BvhOptions::default());
        let frames = bvh.clip.frame_count();
        if let Some((_, n)) = expected_frames.iter().find(|(f, _)| *f == name) {
            assert_eq!(frames, *n, "{name}: frame count");
        }
        assert!(bvh.frame_time > 0.0 && bvh.frame_time < 1.0, "{name}: frame time {}", bvh.frame_time);
        assert_eq!(bvh.channels.len(), bvh.skeleton.len());
        assert_eq!(bvh.skeleton.joint(0).kind, JointKind::Free, "{name}: root kind");

        let text = std::fs::read_to_string(&path).unwrap();
        let values = motion_values(&text);
        assert_eq!(values.len(), frames, "{name}");
        let mut max_rel = 0.0f64;
        for (f, v) in values.iter().enumerate() {
            let ours = world_positions(&bvh, f);
            let theirs = matrix_fk(&bvh, v);
            for (a, b) in ours.iter().zip(&theirs) {
                for axis in 0..3 {
                    let err = (a[axis] - b[axis]).abs() / b[axis].abs().max(1.0);
                    max_rel = max_rel.max(err);
                    assert!(err <= 1e-9, "{name}: frame {f}: ours {a}, matrix FK {b}");
                }
            }
        }
        println!(
            "{name}: {} joints, {frames} frames, max rel difference to matrix FK {max_rel:.3e}",
            bvh.skeleton.len()
        );
    }
    // The rescaled CMU clip is the same motion in metres.
    let a = load(&assets.join("bvh/cmu_131_01.bvh"), &BvhOptions::default());
    let b = load(&assets.join("bvh/cmu_scaled_131_01.bvh"), &BvhOptions::default());
    assert_eq!(a.skeleton.len(), b.skeleton.len());
    let scaled = load(&assets.join("bvh/cmu_131_01.bvh"), &BvhOptions { scale: 0.0564440, ..Default::default() });
    for f in [0, 500, 993] {
        for (p, q) in world_positions(&scaled, f).iter().zip(world_positions(&b, f)) {
            assert!((*p - q).length() < 1e-3, "frame {f}: scaled {p} vs file {q}");
        }
    }
}

fn names(bvh: &BvhFile) -> Vec<&str> {
    bvh.skeleton.joints().iter().map(|j| j.name.as_str()).collect()
}

fn close(a: DVec3, b: DVec3) -> bool {
    (a - b).length() < 1e-12
}

#[test]
fn edge_files() {
    let Some(assets) = assets() else { return };
    let edge = assets.join("bvh/edge");
    let default = BvhOptions::default();
    let add = BvhOptions { root_position: RootPosition::AddToOffset, ..Default::default() };

    // CRLF line endings: same content as bvh_anim_test_simple.bvh.
    let crlf = load(&edge.join("crlf.bvh"), &default);
    assert_eq!(names(&crlf), ["Base", "End", "End_End"]);
    assert_eq!(crlf.skeleton.joint(0).kind, JointKind::Free);
    assert_eq!(
        crlf.skeleton.joint(1).kind,
        JointKind::Ball { twist_axis: DVec3::Z, swing_limit: None, twist_limits: None }
    );
    assert_eq!(crlf.skeleton.joint(2).kind, JointKind::Fixed);
    assert_eq!(crlf.clip.frame_count(), 2);
    assert_eq!(crlf.frame_time, 0.033333333);
    let lf = load(&assets.join("bvh/bvh_anim_test_simple.bvh"), &default);
    assert_eq!(crlf.clip, lf.clip);
    assert_eq!(crlf.clip.frame(1)[0].translation, DVec3::ONE);

    // Six channels on a non-root joint: a free joint whose position channels replace its
    // OFFSET (0, 0, 15) in the default mode, or are added to it.
    let six = load(&edge.join("six_channel_joint.bvh"), &default);
    assert_eq!(six.skeleton.joint(1).name, "End");
    assert_eq!(six.skeleton.joint(1).kind, JointKind::Free);
    assert_eq!(six.channels[1].len(), 6);
    assert_eq!(six.clip.frame(0)[1].translation, DVec3::ZERO);
    assert_eq!(six.clip.frame(1)[1].translation, DVec3::ONE);
    let six_add = load(&edge.join("six_channel_joint.bvh"), &add);
    assert_eq!(six_add.clip.frame(1)[1].translation, DVec3::new(1.0, 1.0, 16.0));

    // Two roots: two trees in one skeleton.
    let two = load(&edge.join("two_roots.bvh"), &default);
    assert_eq!(names(&two), ["Base", "End", "End_End", "Other", "Other_End"]);
    let parents: Vec<_> = two.skeleton.joints().iter().map(|j| j.parent).collect();
    assert_eq!(parents, [None, Some(0), Some(1), None, Some(3)]);
    assert_eq!(
        two.skeleton.joint(3).kind,
        JointKind::Ball { twist_axis: DVec3::Y, swing_limit: None, twist_limits: None }
    );
    let w = world_positions(&two, 0);
    assert!(close(w[2], DVec3::new(0.0, 0.0, 45.0)));
    assert!(close(w[3], DVec3::new(1.0, 0.0, 0.0)));
    assert!(close(w[4], DVec3::new(1.0, 1.0, 0.0)));
    // Frame 1: Other rotates by Rz(1°) Rx(1°) Ry(1°) about its own origin.
    let w = world_positions(&two, 1);
    let r = DMat3::from_rotation_z(1f64.to_radians())
        * DMat3::from_rotation_x(1f64.to_radians())
        * DMat3::from_rotation_y(1f64.to_radians());
    assert!(close(w[4], DVec3::new(1.0, 0.0, 0.0) + r * DVec3::Y));

    // Frames: 3 with two motion lines: refused, naming the file and the Frames line.
    let path = edge.join("frames_mismatch.bvh");
    let err = load_bvh(&path, &default).unwrap_err();
    let msg = err.to_string();
    assert_eq!(err.line, Some(17), "{msg}");
    assert!(msg.starts_with(&format!("{}:17: ", path.display())), "{msg}");
    assert!(msg.contains("Frames: 3") && msg.contains("only 2 motion line"), "{msg}");

    // Root OFFSET (1, 2, 3), root channels (10, 20, 30) and Zrotation 90; Spine OFFSET
    // (0, 10, 0), its End Site (0, 5, 0). Rz(90) maps +Y to -X.
    let path = edge.join("root_offset_nonzero.bvh");
    let replace = world_positions(&load(&path, &default), 0);
    assert!(close(replace[0], DVec3::new(10.0, 20.0, 30.0)), "{:?}", replace[0]);
    assert!(close(replace[1], DVec3::new(0.0, 20.0, 30.0)), "{:?}", replace[1]);
    assert!(close(replace[2], DVec3::new(-5.0, 20.0, 30.0)), "{:?}", replace[2]);
    let added = world_positions(&load(&path, &add), 0);
    assert!(close(added[0], DVec3::new(11.0, 22.0, 33.0)), "{:?}", added[0]);
    assert!(close(added[1], DVec3::new(1.0, 22.0, 33.0)), "{:?}", added[1]);
    assert!(close(added[2], DVec3::new(-4.0, 22.0, 33.0)), "{:?}", added[2]);
}

#[test]
fn load_errors_name_the_file() {
    let missing = Path::new("/nonexistent/kinetrace/none.bvh");
    let msg = load_bvh(missing, &BvhOptions::default()).unwrap_err().to_string();
    assert!(msg.starts_with("/nonexistent/kinetrace/none.bvh: cannot read"), "{msg}");
    let dir = std::env::temp_dir();
    let msg = load_bvh(&dir, &BvhOptions::default()).unwrap_err().to_string();
    assert!(msg.contains("not a regular file"), "{msg}");
}
