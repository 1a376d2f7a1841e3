//! From an evaluated rig to the renderer's scene: meshes, materials, camera, lights, ground.

use anim::Rig;
use glam::Vec3;
use raytracer::{Camera, Environment, FaceChannel, GroundPlane, Light, Material, Scene, TriangleMesh};

use crate::checks::FaceMasks;
use crate::evaluate::Evaluator;
use crate::spec::{CameraSpec, LightSpec, MaterialSpec, RenderSpec};

/// Bounds of the rig over a set of frames, for camera framing and the ground height.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ClipBounds {
    pub min: Vec3,
    pub max: Vec3,
}

impl ClipBounds {
    pub fn center(&self) -> Vec3 {
        (self.min + self.max) * 0.5
    }

    /// Radius of the bounding sphere of the box (never zero).
    pub fn radius(&self) -> f32 {
        ((self.max - self.min).length() * 0.5).max(1e-3)
    }
}

/// The camera for a frame. Automatic framing puts the bounding sphere of the clip's box
/// inside the narrower of the two fields of view: distance `r / sin(half angle)`.
pub fn plan_camera(spec: &CameraSpec, bounds: &ClipBounds, aspect: f32) -> Camera {
    match spec {
        CameraSpec::LookAt { from, to, up, fov_y_deg } => {
            Camera { from: Vec3::from(*from), to: Vec3::from(*to), up: Vec3::from(*up), fov_y_deg: *fov_y_deg }
        }
        CameraSpec::Auto { direction, fov_y_deg, margin } => {
            // Camera basis: `d` points from the subject toward the camera.
            let d = Vec3::from(*direction).normalize();
            let up = if d.cross(Vec3::Y).length() < 1e-4 { Vec3::Z } else { Vec3::Y };
            let right = up.cross(d).normalize();
            let true_up = d.cross(right);
            let tan_y = (fov_y_deg.to_radians() * 0.5).min(1.5).tan();
            let tan_x = tan_y * aspect;
            // Every corner of the box (scaled by the margin about its centre) must project
            // inside the frustum: a corner at lateral offsets (x, y) and depth z toward the
            // camera needs a distance of at least z + |x| / tan_x and z + |y| / tan_y.
            let c = bounds.center();
            let half = (bounds.max - bounds.min) * 0.5 * *margin;
            let mut dist: f32 = 1e-3;
            for i in 0..8 {
                let corner = Vec3::new(
                    if i & 1 == 0 { -half.x } else { half.x },
                    if i & 2 == 0 { -half.y } else { half.y },
                    if i & 4 == 0 { -half.z } else { half.z },
                );
                let (x, y, z) = (corner.dot(right), corner.dot(true_up), corner.dot(d));
                dist = dist.max(z + x.abs() / tan_x).max(z + y.abs() / tan_y);
            }
            Camera { from: c + d * dist, to: c, up, fov_y_deg: *fov_y_deg }
        }
    }
}

/// The job's lights; a default sun from the upper front left when none are given.
pub fn plan_lights(spec: &RenderSpec) -> Vec<Light> {
    if spec.lights.is_empty() {
        return vec![Light::Sun {
            direction: Vec3::new(0.45, -1.0, -0.55).normalize(),
            irradiance: Vec3::splat(2.6),
            angular_diameter_deg: 2.0,
        }];
    }
    spec.lights
        .iter()
        .map(|l| match l {
            LightSpec::Rect { center, u, v, radiance } => Light::Rect {
                center: Vec3::from(*center),
                u: Vec3::from(*u),
                v: Vec3::from(*v),
                radiance: Vec3::from(*radiance),
            },
            LightSpec::Point { position, intensity } => {
                Light::Point { position: Vec3::from(*position), intensity: Vec3::from(*intensity) }
            }
            LightSpec::Sun { direction, irradiance, angular_diameter_deg } => Light::Sun {
                direction: Vec3::from(*direction).normalize(),
                irradiance: Vec3::from(*irradiance),
                angular_diameter_deg: *angular_diameter_deg,
            },
        })
        .collect()
}

/// The checks' per-face masks of one mesh as renderer channels (`check.intersection`: 1 on
/// flagged faces; `check.volume`: the signed local volume change of the face's region).
fn face_channels(masks: Option<&FaceMasks>, faces: usize) -> Vec<FaceChannel> {
    let Some(m) = masks else { return Vec::new() };
    [("check.intersection", &m.intersection), ("check.volume", &m.volume)]
        .into_iter()
        .filter(|(_, v)| v.len() == faces)
        .map(|(name, v)| FaceChannel { name: name.into(), values: v.clone() })
        .collect()
}

/// The material of mesh `name`: the last override that applies to it, else `own`.
pub fn material_for(name: &str, own: Material, overrides: &[MaterialSpec]) -> Material {
    let applies = |o: &&MaterialSpec| o.mesh().is_none_or(|n| n == name);
    match overrides.iter().rev().find(applies) {
        None => own,
        Some(MaterialSpec::Diffuse { albedo, .. }) => Material::Diffuse { albedo: Vec3::from(*albedo) },
        Some(MaterialSpec::MetallicRoughness { base_color, metallic, roughness, .. }) => Material::MetallicRoughness {
            base_color: Vec3::from(*base_color),
            metallic: *metallic,
            roughness: *roughness,
        },
    }
}

/// Checks that every material override naming a mesh names one of the rig's meshes.
pub fn check_material_overrides(rig: &Rig, spec: &RenderSpec) -> Result<(), String> {
    for (i, o) in spec.materials.iter().enumerate() {
        if let Some(name) = o.mesh()
            && !rig.meshes.iter().any(|m| m.name == name)
        {
            let mut names: Vec<&str> = rig.meshes.iter().map(|m| m.name.as_str()).collect();
            names.dedup();
            return Err(format!("render.materials[{i}].mesh: the rig has no mesh '{name}' (it has {names:?})"));
        }
    }
    Ok(())
}

/// The scene of the evaluator's current frame. Each rig mesh is one scene mesh with its own
/// diffuse material, so mesh ids in the AOVs match the rig's mesh order.
pub fn build_scene(
    rig: &Rig,
    eval: &Evaluator,
    spec: &RenderSpec,
    ground_height: Option<f32>,
    lights: &[Light],
    masks: &[FaceMasks],
) -> Scene {
    let mut meshes = Vec::with_capacity(rig.meshes.len());
    let mut materials = Vec::with_capacity(rig.meshes.len());
    for (i, m) in rig.meshes.iter().enumerate() {
        let sk = &eval.skinned[i];
        let own = Material::Diffuse { albedo: Vec3::from(m.base_color).clamp(Vec3::ZERO, Vec3::ONE) };
        materials.push(material_for(&m.name, own, &spec.materials));
        meshes.push(TriangleMesh {
            name: format!("{}#{}", m.name, m.primitive),
            positions: sk.positions.clone(),
            normals: (!sk.normals.is_empty()).then(|| sk.normals.clone()),
            indices: m.indices.clone(),
            material: i as u32,
            face_channels: face_channels(masks.get(i), m.indices.len()),
            ..Default::default()
        });
    }
    let ground = match (&spec.ground, ground_height) {
        (Some(g), Some(h)) => Some(GroundPlane { height: g.height.unwrap_or(h), albedo: Vec3::from(g.albedo) }),
        (Some(g), None) => g.height.map(|h| GroundPlane { height: h, albedo: Vec3::from(g.albedo) }),
        (None, _) => None,
    };
    Scene {
        meshes,
        materials,
        lights: lights.to_vec(),
        ground,
        environment: Environment::Constant(Vec3::from(spec.environment)),
        ..Default::default()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn material_overrides_apply_in_order_by_name() {
        let own = Material::Diffuse { albedo: Vec3::splat(0.3) };
        assert_eq!(material_for("a", own, &[]), own);
        let all = MaterialSpec::Diffuse { mesh: None, albedo: [0.9, 0.1, 0.1] };
        let b_only = MaterialSpec::MetallicRoughness {
            mesh: Some("b".into()),
            base_color: [1.0; 3],
            metallic: 1.0,
            roughness: 0.2,
        };
        let list = [all, b_only];
        assert_eq!(material_for("a", own, &list), Material::Diffuse { albedo: Vec3::new(0.9, 0.1, 0.1) });
        assert_eq!(
            material_for("b", own, &list),
            Material::MetallicRoughness { base_color: Vec3::ONE, metallic: 1.0, roughness: 0.2 }
        );
    }

    #[test]
    fn auto_camera_fits_the_box_in_the_frustum() {
        let b = ClipBounds { min: Vec3::new(-1.0, 0.0, -1.0), max: Vec3::new(1.0, 2.0, 1.0) };
        let spec = CameraSpec::Auto { direction: [0.0, 0.0, 1.0], fov_y_deg: 60.0, margin: 1.0 };
        let cam = plan_camera(&spec, &b, 2.0);
        assert_eq!(cam.to, Vec3::new(0.0, 1.0, 0.0));
        // The box's front face (z = 1, half height 1) fills the 60-degree view exactly:
        // distance 1 + 1 / tan(30 degrees); the width (aspect 2) is not the limit.
        let expected = 1.0 + 1.0 / 30f32.to_radians().tan();
        assert!((cam.from.z - expected).abs() < 1e-4, "{}", cam.from.z);
        // Every corner projects inside the frame.
        let view = (cam.to - cam.from).normalize();
        for i in 0..8 {
            let p = Vec3::new(
                if i & 1 == 0 { -1.0 } else { 1.0 },
                if i & 2 == 0 { 0.0 } else { 2.0 },
                if i & 4 == 0 { -1.0 } else { 1.0 },
            );
            let rel = p - cam.from;
            let depth = rel.dot(view);
            assert!((rel.y / depth).abs() <= 30f32.to_radians().tan() + 1e-5);
            assert!((rel.x / depth).abs() <= 2.0 * 30f32.to_radians().tan() + 1e-5);
        }
        // Straight down: up falls back to +Z.
        let cam = plan_camera(&CameraSpec::Auto { direction: [0.0, 1.0, 0.0], fov_y_deg: 40.0, margin: 1.0 }, &b, 1.0);
        assert_eq!(cam.up, Vec3::Z);
    }
}
