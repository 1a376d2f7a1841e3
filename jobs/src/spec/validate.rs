//! Value checks of a parsed job spec, each naming the field's path.

use super::*;
use crate::frames::FrameSet;

/// A value that is wrong, with the path of its field.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct FieldError {
    pub field: String,
    pub message: String,
}

impl std::fmt::Display for FieldError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "{}: {}", self.field, self.message)
    }
}

fn fail<T>(field: impl Into<String>, message: impl Into<String>) -> Result<T, FieldError> {
    Err(FieldError { field: field.into(), message: message.into() })
}

fn finite3(v: &[f32; 3], field: &str) -> Result<(), FieldError> {
    if v.iter().all(|x| x.is_finite()) { Ok(()) } else { fail(field, "must be finite numbers") }
}

fn nonzero3(v: &[f32; 3], field: &str) -> Result<(), FieldError> {
    finite3(v, field)?;
    if v.iter().map(|x| x * x).sum::<f32>() > 1e-20 { Ok(()) } else { fail(field, "must not be the zero vector") }
}

fn non_negative3(v: &[f32; 3], field: &str) -> Result<(), FieldError> {
    finite3(v, field)?;
    if v.iter().all(|x| *x >= 0.0) { Ok(()) } else { fail(field, "must be >= 0 in every channel") }
}

fn in_range<T: PartialOrd + std::fmt::Display + Copy>(v: T, lo: T, hi: T, field: &str) -> Result<(), FieldError> {
    if v >= lo && v <= hi { Ok(()) } else { fail(field, format!("must be between {lo} and {hi}, got {v}")) }
}

impl JobSpec {
    /// Checks every value that serde cannot; the first problem is returned.
    pub fn validate(&self) -> Result<FrameSet, FieldError> {
        if self.version != 1 {
            return fail("version", format!("must be 1, got {}", self.version));
        }
        if self.name.is_empty()
            || self.name.len() > 128
            || !self.name.chars().all(|c| c.is_ascii_alphanumeric() || "_-.".contains(c))
            || self.name.starts_with('.')
        {
            return fail(
                "name",
                format!(
                    "must be 1 to 128 letters, digits, '_', '-' or '.' (not starting with '.'), got '{}'",
                    self.name
                ),
            );
        }
        if self.rig.path.trim().is_empty() {
            return fail("rig.path", "must name a rig file");
        }
        let frames = FrameSet::parse(&self.frames).or_else(|e| fail("frames", e.0))?;
        if !(self.fps.is_finite() && self.fps > 0.0 && self.fps <= 10_000.0) {
            return fail("fps", format!("must be > 0 and at most 10000, got {}", self.fps));
        }
        let (clip, clip_field) = match &self.clip {
            ClipSpec::Ik(ik) => match ik.base.as_deref() {
                Some(ClipSpec::Ik(_)) => return fail("clip.base", "an ik clip cannot be the base of another ik clip"),
                Some(base) => (base, "clip.base"),
                None => (&self.clip, "clip"),
            },
            c => (c, "clip"),
        };
        if let ClipSpec::Keyframes(k) = clip {
            match (&k.path, &k.channels) {
                (Some(_), Some(_)) => return fail(clip_field, "give either `path` or inline `channels`, not both"),
                (None, None) => return fail(clip_field, "a keyframes clip needs a `path` or inline `channels`"),
                _ => {}
            }
        }
        let r = &self.render;
        in_range(r.width, 1, 16384, "render.width")?;
        in_range(r.height, 1, 16384, "render.height")?;
        in_range(r.spp, 1, 65536, "render.spp")?;
        in_range(r.max_depth, 1, 1024, "render.max_depth")?;
        match &r.camera {
            CameraSpec::LookAt { from, to, up, fov_y_deg, .. } => {
                finite3(from, "render.camera.from")?;
                finite3(to, "render.camera.to")?;
                nonzero3(up, "render.camera.up")?;
                if from == to {
                    return fail("render.camera.to", "must differ from render.camera.from");
                }
                let d = [to[0] - from[0], to[1] - from[1], to[2] - from[2]];
                let c = [d[1] * up[2] - d[2] * up[1], d[2] * up[0] - d[0] * up[2], d[0] * up[1] - d[1] * up[0]];
                if c.iter().map(|x| x * x).sum::<f32>() < 1e-12 * d.iter().map(|x| x * x).sum::<f32>() {
                    return fail("render.camera.up", "must not be parallel to the viewing direction");
                }
                in_range(*fov_y_deg, 1.0, 170.0, "render.camera.fov_y_deg")?;
            }
            CameraSpec::Auto { direction, fov_y_deg, margin, .. } => {
                nonzero3(direction, "render.camera.direction")?;
                in_range(*fov_y_deg, 1.0, 170.0, "render.camera.fov_y_deg")?;
                in_range(*margin, 0.1, 100.0, "render.camera.margin")?;
            }
            CameraSpec::Gltf { name, .. } => {
                if name.trim().is_empty() {
                    return fail("render.camera.name", "must name a camera of the glTF rig");
                }
            }
        }
        if let Some(dof) = r.camera.depth_of_field() {
            let a = dof.aperture_radius;
            if !(a.is_finite() && a >= 0.0) {
                return fail(
                    "render.camera.depth_of_field.aperture_radius",
                    format!("must be finite and >= 0, got {a}"),
                );
            }
            if let Some(f) = dof.focus_distance
                && !(f.is_finite() && f > 0.0)
            {
                return fail("render.camera.depth_of_field.focus_distance", format!("must be finite and > 0, got {f}"));
            }
        }
        if let Some(mb) = &r.motion_blur {
            if !(mb.shutter.is_finite() && (0.0..=1.0).contains(&mb.shutter)) {
                return fail("render.motion_blur.shutter", format!("must be between 0 and 1, got {}", mb.shutter));
            }
            in_range(mb.steps, 1, 64, "render.motion_blur.steps")?;
        }
        for (i, l) in r.lights.iter().enumerate() {
            let at = |f: &str| format!("render.lights[{i}].{f}");
            match l {
                LightSpec::Rect { center, u, v, radiance } => {
                    finite3(center, &at("center"))?;
                    nonzero3(u, &at("u"))?;
                    nonzero3(v, &at("v"))?;
                    non_negative3(radiance, &at("radiance"))?;
                    let n = [u[1] * v[2] - u[2] * v[1], u[2] * v[0] - u[0] * v[2], u[0] * v[1] - u[1] * v[0]];
                    if n.iter().map(|x| x * x).sum::<f32>() < 1e-20 {
                        return fail(at("v"), "must not be parallel to u (the rectangle has no area)");
                    }
                }
                LightSpec::Point { position, intensity } => {
                    finite3(position, &at("position"))?;
                    non_negative3(intensity, &at("intensity"))?;
                }
                LightSpec::Sun { direction, irradiance, angular_diameter_deg } => {
                    nonzero3(direction, &at("direction"))?;
                    non_negative3(irradiance, &at("irradiance"))?;
                    in_range(*angular_diameter_deg, 0.0, 30.0, &at("angular_diameter_deg"))?;
                }
                LightSpec::Sphere { center, radius, radiance } => {
                    finite3(center, &at("center"))?;
                    if !(radius.is_finite() && *radius > 0.0 && *radius <= 1e6) {
                        return fail(at("radius"), format!("must be > 0 and at most 1e6, got {radius}"));
                    }
                    non_negative3(radiance, &at("radiance"))?;
                }
            }
        }
        if let Some(g) = &r.ground {
            if let Some(h) = g.height
                && !h.is_finite()
            {
                return fail("render.ground.height", "must be finite");
            }
            finite3(&g.albedo, "render.ground.albedo")?;
            if g.albedo.iter().any(|a| !(0.0..=1.0).contains(a)) {
                return fail("render.ground.albedo", "must be between 0 and 1 in every channel");
            }
        }
        match &r.environment {
            EnvironmentSpec::Constant(c) => non_negative3(c, "render.environment")?,
            EnvironmentSpec::Map(m) => {
                if m.path.trim().is_empty() {
                    return fail("render.environment.path", "must name an .exr file");
                }
                if !(m.intensity.is_finite() && m.intensity >= 0.0) {
                    return fail("render.environment.intensity", format!("must be >= 0, got {}", m.intensity));
                }
                if !m.rotation_deg.is_finite() {
                    return fail("render.environment.rotation_deg", "must be a finite number of degrees");
                }
            }
        }
        for (i, m) in r.materials.iter().enumerate() {
            let at = |f: &str| format!("render.materials[{i}].{f}");
            let unit3 = |v: &[f32; 3], field: &str| {
                if v.iter().all(|c| (0.0..=1.0).contains(c)) {
                    Ok(())
                } else {
                    fail(at(field), format!("must be between 0 and 1 in every channel, got {v:?}"))
                }
            };
            match m {
                MaterialSpec::Diffuse { albedo, .. } => unit3(albedo, "albedo")?,
                MaterialSpec::MetallicRoughness { base_color, metallic, roughness, .. } => {
                    unit3(base_color, "base_color")?;
                    in_range(*metallic, 0.0, 1.0, &at("metallic"))?;
                    in_range(*roughness, 0.0, 1.0, &at("roughness"))?;
                }
            }
        }
        let c = &self.checks;
        if !(c.joint_limit_tolerance_deg.is_finite() && c.joint_limit_tolerance_deg >= 0.0) {
            return fail(
                "checks.joint_limit_tolerance_deg",
                format!("must be >= 0, got {}", c.joint_limit_tolerance_deg),
            );
        }
        if let Some(v) = c.max_volume_change
            && !(v.is_finite() && v >= 0.0)
        {
            return fail("checks.max_volume_change", format!("must be >= 0, got {v}"));
        }
        if let Some(v) = c.max_local_volume_change
            && !(v.is_finite() && v >= 0.0)
        {
            return fail("checks.max_local_volume_change", format!("must be >= 0, got {v}"));
        }
        if let Some(v) = c.max_intersection_length
            && !(v.is_finite() && v >= 0.0)
        {
            return fail("checks.max_intersection_length", format!("must be >= 0, got {v}"));
        }
        if let Some(v) = c.min_cross_section_ratio
            && !(v.is_finite() && (0.0..=1.0).contains(&v))
        {
            return fail("checks.min_cross_section_ratio", format!("must be between 0 and 1, got {v}"));
        }
        if let Some(h) = c.ground_height
            && !h.is_finite()
        {
            return fail("checks.ground_height", format!("must be finite, got {h}"));
        }
        let o = &self.output;
        if o.dir.trim().is_empty() {
            return fail("output.dir", "must name a folder");
        }
        if !(o.exposure.is_finite() && o.exposure > 0.0) {
            return fail("output.exposure", format!("must be > 0, got {}", o.exposure));
        }
        Ok(frames)
    }
}
