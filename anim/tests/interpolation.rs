//! InterpolationTest.glb against the glTF 2.0 interpolation formulas (Specification,
//! Appendix C), computed here independently from the raw accessor data read with the `gltf`
//! crate: every channel of every animation at each key time (the stored value exactly),
//! between keys (a quarter, half and 0.9 of each interval) and outside the key range
//! (clamped to the first or last value).
//!
//! Assets: `$KINETRACE_ASSETS`, else `<CARGO_MANIFEST_DIR>/../../shared/assets`. Without them
//! the tests print where they looked and pass, unless `$CI` is set, where they fail.

use std::path::PathBuf;

use kinetrace_anim as anim;

use anim::Pose;
use gltf::animation::util::ReadOutputs;
use gltf::animation::{Interpolation, Property};

fn assets() -> Option<PathBuf> {
    test_support::require_asset(&["gltf/InterpolationTest.glb"])
}

/// One channel's raw sampler data, as f64 vectors of 3 (T, S) or 4 (R, xyzw) components.
struct Raw {
    times: Vec<f64>,
    /// For CUBICSPLINE: `[a_k, v_k, b_k]` per key, as stored.
    outputs: Vec<Vec<f64>>,
    interpolation: Interpolation,
    rotation: bool,
}

fn lerp(a: &[f64], b: &[f64], t: f64) -> Vec<f64> {
    a.iter().zip(b).map(|(x, y)| x + t * (y - x)).collect()
}

fn dot(a: &[f64], b: &[f64]) -> f64 {
    a.iter().zip(b).map(|(x, y)| x * y).sum()
}

/// Appendix C, "Spherical linear interpolation": a = acos|q_k . q_k+1|, s = sign(dot),
/// q = sin(a (1 - t)) / sin(a) q_k + s sin(a t) / sin(a) q_k+1 (linear when a is ~0).
fn slerp(a: &[f64], b: &[f64], t: f64) -> Vec<f64> {
    let d = dot(a, b);
    let s = if d < 0.0 { -1.0 } else { 1.0 };
    let angle = d.abs().min(1.0).acos();
    if angle.sin().abs() < 1e-9 {
        let b: Vec<f64> = b.iter().map(|x| s * x).collect();
        return lerp(a, &b, t);
    }
    let (wa, wb) = ((angle * (1.0 - t)).sin() / angle.sin(), s * (angle * t).sin() / angle.sin());
    a.iter().zip(b).map(|(x, y)| wa * x + wb * y).collect()
}

impl Raw {
    fn value(&self, k: usize) -> &[f64] {
        match self.interpolation {
            Interpolation::CubicSpline => &self.outputs[3 * k + 1],
            _ => &self.outputs[k],
        }
    }

    /// The spec's value at time `t`.
    fn expected(&self, t: f64) -> Vec<f64> {
        let n = self.times.len();
        if t <= self.times[0] {
            return self.value(0).to_vec();
        }
        if t >= self.times[n - 1] {
            return self.value(n - 1).to_vec();
        }
        let k = (0..n - 1).rev().find(|&k| self.times[k] <= t).unwrap();
        let td = self.times[k + 1] - self.times[k];
        let u = (t - self.times[k]) / td;
        match self.interpolation {
            Interpolation::Step => self.value(k).to_vec(),
            Interpolation::Linear if self.rotation => slerp(self.value(k), self.value(k + 1), u),
            Interpolation::Linear => lerp(self.value(k), self.value(k + 1), u),
            Interpolation::CubicSpline => {
                // v = (2u^3 - 3u^2 + 1) v_k + td (u^3 - 2u^2 + u) b_k + (-2u^3 + 3u^2) v_k+1
                //   + td (u^3 - u^2) a_k+1
                let (vk, bk) = (&self.outputs[3 * k + 1], &self.outputs[3 * k + 2]);
                let (ak1, vk1) = (&self.outputs[3 * (k + 1)], &self.outputs[3 * (k + 1) + 1]);
                let (u2, u3) = (u * u, u * u * u);
                let v: Vec<f64> = (0..vk.len())
                    .map(|i| {
                        (2.0 * u3 - 3.0 * u2 + 1.0) * vk[i]
                            + td * (u3 - 2.0 * u2 + u) * bk[i]
                            + (-2.0 * u3 + 3.0 * u2) * vk1[i]
                            + td * (u3 - u2) * ak1[i]
                    })
                    .collect();
                if self.rotation {
                    // "a cubic-spline rotation MUST be normalized" (Appendix C).
                    let len = dot(&v, &v).sqrt();
                    v.iter().map(|x| x / len).collect()
                } else {
                    v
                }
            }
        }
    }
}

#[test]
fn every_channel_follows_the_spec_formulas() {
    let Some(assets) = assets() else { return };
    let path = assets.join("gltf/InterpolationTest.glb");
    let (doc, buffers, _) = gltf::import(&path).unwrap();
    let rig = kinetrace_anim::load_rig(&path).unwrap();
    let mut checked = 0;
    let mut kinds = std::collections::BTreeSet::new();
    for animation in doc.animations() {
        let name = animation.name().unwrap().to_string();
        let clip = &rig.animation(&name).unwrap().clip;
        for channel in animation.channels() {
            let node = channel.target().node();
            let joint = rig.skeleton.find(node.name().unwrap()).unwrap();
            let reader = channel.reader(|b| Some(&buffers[b.index()]));
            let times: Vec<f64> = reader.read_inputs().unwrap().map(f64::from).collect();
            let outputs: Vec<Vec<f64>> = match reader.read_outputs().unwrap() {
                ReadOutputs::Translations(it) => it.map(|v| v.map(f64::from).to_vec()).collect(),
                ReadOutputs::Scales(it) => it.map(|v| v.map(f64::from).to_vec()).collect(),
                ReadOutputs::Rotations(it) => it.into_f32().map(|v| v.map(f64::from).to_vec()).collect(),
                ReadOutputs::MorphTargetWeights(_) => panic!("{name}: no morph targets expected"),
            };
            let property = channel.target().property();
            let raw = Raw {
                times,
                outputs,
                interpolation: channel.sampler().interpolation(),
                rotation: property == Property::Rotation,
            };
            kinds.insert(format!("{:?} {:?}", raw.interpolation, property));
            let n = raw.times.len();
            let mut probes =
                vec![raw.times[0] - 1.0, raw.times[0] - 1e-3, raw.times[n - 1] + 1e-3, raw.times[n - 1] + 5.0];
            for k in 0..n {
                probes.push(raw.times[k]);
                if k + 1 < n {
                    let td = raw.times[k + 1] - raw.times[k];
                    probes.extend([0.25, 0.5, 0.9].map(|f| raw.times[k] + f * td));
                }
            }
            let mut pose = Pose::rest(&rig.skeleton);
            for t in probes {
                clip.sample(&rig.skeleton, t, &mut pose);
                let local = &pose.local[joint];
                let got: Vec<f64> = match property {
                    Property::Translation => local.translation.to_array().to_vec(),
                    Property::Scale => local.scale.to_array().to_vec(),
                    Property::Rotation => local.rotation.to_array().to_vec(),
                    Property::MorphTargetWeights => unreachable!(),
                };
                let want = raw.expected(t);
                let at_key = raw.times.contains(&t) || t < raw.times[0] || t > raw.times[n - 1];
                // Keys and clamped values are the stored numbers (up to the f64 round-off of
                // an interpolation weight of exactly 0 or 1); between keys the formulas agree
                // to round-off.
                let tol = if at_key { 1e-12 } else { 1e-9 };
                let err = got.iter().zip(&want).map(|(a, b)| (a - b).abs()).fold(0.0, f64::max);
                assert!(err <= tol, "{name} {property:?} at t={t}: got {got:?}, spec {want:?}");
                checked += 1;
            }
        }
    }
    assert_eq!(kinds.len(), 9, "every interpolation x path pair: {kinds:?}");
    eprintln!("{checked} samples checked over {} channels", kinds.len());
}

/// InterpolationTest's rotation keys all lie in one hemisphere; this pair does not, so the
/// spec's `s = sign(q_k . q_k+1)` matters: the slerp takes the short way round.
#[test]
fn slerp_takes_the_short_path_across_hemispheres() {
    use anim::track::{Interpolation as I, Track};
    use glam::DQuat;
    let a = DQuat::from_rotation_y(0.2);
    let b = -DQuat::from_rotation_y(0.6);
    let track = Track::new(vec![0.0, 1.0], vec![a, b], vec![], I::Linear).unwrap();
    let mid = track.sample(0.5);
    let want = slerp(&a.to_array(), &b.to_array(), 0.5);
    for (g, w) in mid.to_array().iter().zip(&want) {
        assert!((g - w).abs() < 1e-12);
    }
    assert!(mid.angle_between(DQuat::from_rotation_y(0.4)) < 1e-9);
}
