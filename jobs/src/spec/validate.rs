//! Value checks of a parsed job spec, each naming the field's path, and the parser that
//! runs serde and then these checks.

use std::path::Path;

use super::inner_path;
use super::*;
use crate::error::{ErrorKind, FieldPath, InputError, Problem};
use crate::frames::FrameSet;

fn fail<T>(field: impl Into<FieldPath>, message: impl Into<String>) -> Result<T, Problem> {
    Err(Problem::field(field, message))
}

fn finite3(v: &[f32; 3], field: &str) -> Result<(), Problem> {
    if v.iter().all(|x| x.is_finite()) { Ok(()) } else { fail(field, "must be finite numbers") }
}

fn nonzero3(v: &[f32; 3], field: &str) -> Result<(), Problem> {
    finite3(v, field)?;
    if v.iter().map(|x| x * x).sum::<f32>() > 1e-20 { Ok(()) } else { fail(field, "must not be the zero vector") }
}

fn non_negative3(v: &[f32; 3], field: &str) -> Result<(), Problem> {
    finite3(v, field)?;
    if v.iter().all(|x| *x >= 0.0) { Ok(()) } else { fail(field, "must be >= 0 in every channel") }
}

fn in_range<T: PartialOrd + std::fmt::Display + Copy>(v: T, lo: T, hi: T, field: &str) -> Result<(), Problem> {
    if v >= lo && v <= hi { Ok(()) } else { fail(field, format!("must be between {lo} and {hi}, got {v}")) }
}

/// Gathers every problem of a spec, so that one answer lists them all (the CLI prints each
/// on its line, the REST API's 422 sends each as a JSON object).
#[derive(Default)]
struct Problems(Vec<Problem>);

impl Problems {
    fn fail(&mut self, field: impl Into<FieldPath>, message: impl Into<String>) {
        self.0.push(Problem::field(field, message));
    }

    fn check(&mut self, r: Result<(), Problem>) {
        if let Err(e) = r {
            self.0.push(e);
        }
    }
}

impl JobSpec {
    /// Checks every value that serde cannot and returns every problem, in field order.
    pub fn validate(&self) -> Result<FrameSet, InputError> {
        let mut p = Problems::default();
        if self.version != 1 {
            p.fail("version", format!("must be 1, got {}", self.version));
        }
        if self.name.is_empty()
            || self.name.len() > 128
            || !self.name.chars().all(|c| c.is_ascii_alphanumeric() || "_-.".contains(c))
            || self.name.starts_with('.')
        {
            p.fail(
                "name",
                format!(
                    "must be 1 to 128 letters, digits, '_', '-' or '.' (not starting with '.'), got '{}'",
                    self.name
                ),
            );
        }
        if self.rig.path.trim().is_empty() {
            p.fail("rig.path", "must name a rig file");
        }
        let frames = FrameSet::parse(&self.frames).map_err(|e| p.fail("frames", e.0)).ok();
        if !(self.fps.is_finite() && self.fps > 0.0 && self.fps <= 10_000.0) {
            p.fail("fps", format!("must be > 0 and at most 10000, got {}", self.fps));
        }
        let (clip, clip_field) = match &self.clip {
            ClipSpec::Ik(ik) => match ik.base.as_deref() {
                Some(ClipSpec::Ik(_)) => {
                    p.fail("clip.base", "an ik clip cannot be the base of another ik clip");
                    (&self.clip, "clip")
                }
                Some(base) => (base, "clip.base"),
                None => (&self.clip, "clip"),
            },
            c => (c, "clip"),
        };
        if let ClipSpec::Keyframes(k) = clip {
            match (&k.path, &k.channels) {
                (Some(_), Some(_)) => p.fail(clip_field, "give either `path` or inline `channels`, not both"),
                (None, None) => p.fail(clip_field, "a keyframes clip needs a `path` or inline `channels`"),
                _ => {}
            }
        }
        let r = &self.render;
        p.check(in_range(r.width, 1, MAX_IMAGE_SIDE, "render.width"));
        p.check(in_range(r.height, 1, MAX_IMAGE_SIDE, "render.height"));
        p.check(in_range(r.spp, 1, MAX_SPP, "render.spp"));
        p.check(in_range(r.max_depth, 1, MAX_DEPTH, "render.max_depth"));
        match &r.camera {
            CameraSpec::LookAt { from, to, up, fov_y_deg, .. } => {
                p.check(finite3(from, "render.camera.from"));
                p.check(finite3(to, "render.camera.to"));
                p.check(nonzero3(up, "render.camera.up"));
                if from == to {
                    p.fail("render.camera.to", "must differ from render.camera.from");
                } else {
                    let d = [to[0] - from[0], to[1] - from[1], to[2] - from[2]];
                    let c = [d[1] * up[2] - d[2] * up[1], d[2] * up[0] - d[0] * up[2], d[0] * up[1] - d[1] * up[0]];
                    if c.iter().map(|x| x * x).sum::<f32>() < 1e-12 * d.iter().map(|x| x * x).sum::<f32>() {
                        p.fail("render.camera.up", "must not be parallel to the viewing direction");
                    }
                }
                p.check(in_range(*fov_y_deg, FOV_Y_DEG.0, FOV_Y_DEG.1, "render.camera.fov_y_deg"));
            }
            CameraSpec::Auto { direction, fov_y_deg, margin, .. } => {
                p.check(nonzero3(direction, "render.camera.direction"));
                p.check(in_range(*fov_y_deg, FOV_Y_DEG.0, FOV_Y_DEG.1, "render.camera.fov_y_deg"));
                p.check(in_range(*margin, AUTO_MARGIN.0, AUTO_MARGIN.1, "render.camera.margin"));
            }
            CameraSpec::Gltf { name, .. } => {
                if name.trim().is_empty() {
                    p.fail("render.camera.name", "must name a camera of the glTF rig");
                }
            }
        }
        if let Some(dof) = r.camera.depth_of_field() {
            let a = dof.aperture_radius;
            if !(a.is_finite() && a >= 0.0) {
                p.fail("render.camera.depth_of_field.aperture_radius", format!("must be finite and >= 0, got {a}"));
            }
            if let Some(f) = dof.focus_distance
                && !(f.is_finite() && f > 0.0)
            {
                p.fail("render.camera.depth_of_field.focus_distance", format!("must be finite and > 0, got {f}"));
            }
        }
        if let Some(mb) = &r.motion_blur {
            if !(mb.shutter.is_finite() && (0.0..=1.0).contains(&mb.shutter)) {
                p.fail("render.motion_blur.shutter", format!("must be between 0 and 1, got {}", mb.shutter));
            }
            p.check(in_range(mb.steps, 1, 64, "render.motion_blur.steps"));
        }
        for (i, l) in r.lights.iter().enumerate() {
            let at = |f: &str| format!("render.lights[{i}].{f}");
            match l {
                LightSpec::Rect { center, u, v, radiance } => {
                    p.check(finite3(center, &at("center")));
                    p.check(nonzero3(u, &at("u")));
                    p.check(nonzero3(v, &at("v")));
                    p.check(non_negative3(radiance, &at("radiance")));
                    let n = [u[1] * v[2] - u[2] * v[1], u[2] * v[0] - u[0] * v[2], u[0] * v[1] - u[1] * v[0]];
                    if n.iter().map(|x| x * x).sum::<f32>() < 1e-20 {
                        p.fail(at("v"), "must not be parallel to u (the rectangle has no area)");
                    }
                }
                LightSpec::Point { position, intensity } => {
                    p.check(finite3(position, &at("position")));
                    p.check(non_negative3(intensity, &at("intensity")));
                }
                LightSpec::Sun { direction, irradiance, angular_diameter_deg } => {
                    p.check(nonzero3(direction, &at("direction")));
                    p.check(non_negative3(irradiance, &at("irradiance")));
                    p.check(in_range(*angular_diameter_deg, 0.0, 30.0, &at("angular_diameter_deg")));
                }
                LightSpec::Sphere { center, radius, radiance } => {
                    p.check(finite3(center, &at("center")));
                    if !(radius.is_finite() && *radius > 0.0 && *radius <= 1e6) {
                        p.fail(at("radius"), format!("must be > 0 and at most 1e6, got {radius}"));
                    }
                    p.check(non_negative3(radiance, &at("radiance")));
                }
            }
        }
        if let Some(g) = &r.ground {
            if let Some(h) = g.height
                && !h.is_finite()
            {
                p.fail("render.ground.height", "must be finite");
            }
            p.check(finite3(&g.albedo, "render.ground.albedo"));
            if g.albedo.iter().any(|a| !(0.0..=1.0).contains(a)) {
                p.fail("render.ground.albedo", "must be between 0 and 1 in every channel");
            }
        }
        match &r.environment {
            EnvironmentSpec::Constant(rgb) => p.check(non_negative3(rgb, "render.environment")),
            EnvironmentSpec::Map(m) => {
                if m.path.trim().is_empty() {
                    p.fail("render.environment.path", "must name an .exr file");
                }
                if !(m.intensity.is_finite() && m.intensity >= 0.0) {
                    p.fail("render.environment.intensity", format!("must be >= 0, got {}", m.intensity));
                }
                if !m.rotation_deg.is_finite() {
                    p.fail("render.environment.rotation_deg", "must be a finite number of degrees");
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
                MaterialSpec::Diffuse { albedo, .. } => p.check(unit3(albedo, "albedo")),
                MaterialSpec::MetallicRoughness { base_color, metallic, roughness, .. } => {
                    p.check(unit3(base_color, "base_color"));
                    p.check(in_range(*metallic, 0.0, 1.0, &at("metallic")));
                    p.check(in_range(*roughness, 0.0, 1.0, &at("roughness")));
                }
            }
        }
        let c = &self.checks;
        if !(c.joint_limit_tolerance_deg.is_finite() && c.joint_limit_tolerance_deg >= 0.0) {
            p.fail("checks.joint_limit_tolerance_deg", format!("must be >= 0, got {}", c.joint_limit_tolerance_deg));
        }
        if let Some(v) = c.max_volume_change
            && !(v.is_finite() && v >= 0.0)
        {
            p.fail("checks.max_volume_change", format!("must be >= 0, got {v}"));
        }
        if let Some(v) = c.max_local_volume_change
            && !(v.is_finite() && v >= 0.0)
        {
            p.fail("checks.max_local_volume_change", format!("must be >= 0, got {v}"));
        }
        if let Some(v) = c.max_intersection_length
            && !(v.is_finite() && v >= 0.0)
        {
            p.fail("checks.max_intersection_length", format!("must be >= 0, got {v}"));
        }
        if let Some(v) = c.max_fold_length
            && !(v.is_finite() && v >= 0.0)
        {
            p.fail("checks.max_fold_length", format!("must be >= 0, got {v}"));
        }
        if let Some(v) = c.min_cross_section_ratio
            && !(v.is_finite() && (0.0..=1.0).contains(&v))
        {
            p.fail("checks.min_cross_section_ratio", format!("must be between 0 and 1, got {v}"));
        }
        if let Some(h) = c.ground_height
            && !h.is_finite()
        {
            p.fail("checks.ground_height", format!("must be finite, got {h}"));
        }
        for (field, v) in [("checks.foot_slide", c.foot_slide), ("checks.floor", c.floor), ("checks.jitter", c.jitter)]
        {
            if let Some(v) = v
                && !(v.is_finite() && v >= 0.0)
            {
                p.fail(field, format!("must be >= 0, got {v}"));
            }
        }
        if let Some(v) = c.pop
            && !(v.is_finite() && v > 0.0)
        {
            p.fail("checks.pop", format!("must be > 0, got {v}"));
        }
        if let Some(h) = c.floor_height
            && !h.is_finite()
        {
            p.fail("checks.floor_height", format!("must be finite, got {h}"));
        }
        if !(c.hover_seconds.is_finite() && (0.0..=3600.0).contains(&c.hover_seconds)) {
            p.fail("checks.hover_seconds", format!("must be between 0 and 3600, got {}", c.hover_seconds));
        }
        for (i, name) in c.contacts.iter().enumerate() {
            if name.trim().is_empty() {
                p.fail(format!("checks.contacts[{i}]"), "must name a joint");
            }
        }
        let o = &self.output;
        if o.dir.trim().is_empty() {
            p.fail("output.dir", "must name a folder");
        }
        if !(o.exposure.is_finite() && o.exposure > 0.0) {
            p.fail("output.exposure", format!("must be > 0, got {}", o.exposure));
        }
        match (frames, InputError::new(p.0)) {
            (Some(frames), None) => Ok(frames),
            (_, Some(problems)) => Err(problems),
            (None, None) => unreachable!("a frame range that does not parse is a problem"),
        }
    }
}

/// Parses a job document and checks its values. Every problem names `origin` (the job file,
/// or `job` for a document sent to the service) and the field
/// (`job.json: render.spp: must be between 1 and 65536, got 0`). The document's shape is
/// checked against the job schema first ([`super::shape`]), so every shape problem (an unknown
/// field, a missing one, a wrong type) comes in one answer; then serde reads it (its first
/// problem is added when the schema did not see it, as inside a clip variant), then every
/// value check runs. Bad JSON is one problem with its line.
pub fn parse_spec(text: &str, origin: &str) -> Result<(JobSpec, FrameSet), InputError> {
    let origin = Path::new(origin);
    let located = |problems: Vec<Problem>| {
        InputError::new(problems.into_iter().map(|p| p.in_file(origin)).collect()).expect("at least one problem")
    };
    // Bad JSON: serde's error below names its line.
    let mut problems = serde_json::from_str::<serde_json::Value>(text)
        .map(|doc| super::shape::shape_problems(&doc))
        .unwrap_or_default();
    let de = &mut serde_json::Deserializer::from_str(text);
    let parsed: Result<JobSpec, _> = serde_path_to_error::deserialize(de);
    let spec = match parsed {
        Ok(spec) if problems.is_empty() => spec,
        // The schema is stricter than serde somewhere: its problems stand.
        Ok(_) => return Err(located(problems)),
        Err(e) => {
            let outer = FieldPath::from(e.path());
            let inner = e.into_inner();
            let text = anim::error::clean_serde_message(&inner.to_string());
            // A variant deserialized by hand (see `spec::ClipSpec`) carries its inner path.
            let (inner_field, msg) = inner_path::split(&text);
            if inner.is_syntax() || inner.is_eof() {
                let problem =
                    Problem::new(format!("not valid JSON: {msg}")).kind(ErrorKind::Syntax).at_line(inner.line());
                return Err(InputError::from(problem.in_file(origin).with_source(inner)));
            }
            let field = inner_field.under(&outer);
            // serde's first problem, in its words (with its line) where the schema saw the same
            // field; unless a schema problem under its field says more.
            let problem = Problem::field(field.clone(), msg).kind(ErrorKind::Shape).with_source(inner);
            match problems.iter().position(|p| p.field == field) {
                Some(i) => problems[i] = problem,
                None if problems.iter().any(|p| p.field.starts_with(&field)) => {}
                None => problems.push(problem),
            }
            return Err(located(problems));
        }
    };
    let frames = spec.validate().map_err(|e| e.map(|p| p.in_file(origin)))?;
    Ok((spec, frames))
}

#[cfg(test)]
mod tests {
    use super::*;

    const GOOD: &str = r#"{"version": 1, "name": "t", "rig": {"path": "r.json"}, "frames": "1-3"}"#;

    #[test]
    fn the_schema_bounds_are_the_validated_ranges() {
        let schema: serde_json::Value = serde_json::from_str(&crate::spec::json_schema()).unwrap();
        let defs = &schema["$defs"];
        let render = &defs["RenderSpec"]["properties"];
        let cameras = defs["CameraSpec"]["oneOf"].as_array().unwrap();
        let camera = |ty: &str| cameras.iter().find(|v| v["properties"]["type"]["const"] == ty).unwrap().clone();
        let (look_at, auto) = (camera("look_at"), camera("auto"));
        // (schema node, JSON path in a job, the range validation enforces)
        let bounded: [(&serde_json::Value, &str, f64, f64); 6] = [
            (&render["width"], "render.width", 1.0, f64::from(MAX_IMAGE_SIDE)),
            (&render["height"], "render.height", 1.0, f64::from(MAX_IMAGE_SIDE)),
            (&render["spp"], "render.spp", 1.0, f64::from(MAX_SPP)),
            (&render["max_depth"], "render.max_depth", 1.0, f64::from(MAX_DEPTH)),
            (&look_at["properties"]["fov_y_deg"], "render.camera.fov_y_deg", 1.0, 170.0),
            (&auto["properties"]["margin"], "render.camera.margin", 0.1, 100.0),
        ];
        for (node, field, lo, hi) in bounded {
            let (min, max) = (node["minimum"].as_f64(), node["maximum"].as_f64());
            assert_eq!(min.map(|m| m as f32), Some(lo as f32), "{field}: schema {node}");
            assert_eq!(max.map(|m| m as f32), Some(hi as f32), "{field}: schema {node}");
            // Validation agrees at and just past each bound.
            let job = |v: f64| {
                let mut j: serde_json::Value = serde_json::from_str(GOOD).unwrap();
                let camera = if field == "render.camera.margin" {
                    serde_json::json!({"type": "auto"})
                } else {
                    serde_json::json!({"type": "look_at", "from": [0, 0, 1], "to": [0, 0, 0]})
                };
                j["render"] = serde_json::json!({ "camera": camera });
                let key = field.rsplit('.').next().unwrap();
                let at = if field.starts_with("render.camera") { &mut j["render"]["camera"] } else { &mut j["render"] };
                at[key] = if node["type"] == "integer" { serde_json::json!(v as i64) } else { serde_json::json!(v) };
                parse_spec(&j.to_string(), "job.json")
            };
            let step = if node["type"] == "integer" { 1.0 } else { 0.01 };
            assert!(job(lo).is_ok() && job(hi).is_ok(), "{field}: the bounds are valid");
            for v in [lo - step, hi + step] {
                let e = job(v).unwrap_err();
                assert_eq!(e.problems()[0].field.to_string(), field, "{field} = {v}: {e}");
            }
        }
    }

    #[test]
    fn a_good_spec_has_no_problems() {
        let (spec, frames) = parse_spec(GOOD, "job.json").unwrap();
        assert_eq!(spec.name, "t");
        assert_eq!(frames.len(), 3);
    }

    #[test]
    fn every_wrong_value_is_listed_in_field_order_with_its_path() {
        let text = r#"{"version": 2, "name": "t", "rig": {"path": "r.json"}, "frames": "5-1",
            "render": {"width": 0, "spp": 0, "lights": [{"type": "point", "position": [0, 1, 0],
            "intensity": [1, -1, 1]}]}, "output": {"exposure": -1}}"#;
        let errors = parse_spec(text, "job.json").unwrap_err();
        let fields: Vec<String> = errors.problems().iter().map(|p| p.field.to_string()).collect();
        assert_eq!(
            fields,
            ["version", "frames", "render.width", "render.spp", "render.lights[0].intensity", "output.exposure"],
            "{errors}"
        );
        let light = &errors.problems()[4];
        assert_eq!(light.field.segments()[2], anim::error::Segment::Index(0));
        assert_eq!((light.kind, light.file.as_deref()), (ErrorKind::InvalidValue, Some(Path::new("job.json"))));
        assert_eq!(light.message, "must be >= 0 in every channel");
        assert_eq!(errors.problems()[2].to_string(), "job.json: render.width: must be between 1 and 16384, got 0");
        assert_eq!(errors.to_string().lines().count(), 6, "one line per problem: {errors}");
    }

    #[test]
    fn a_shape_error_is_reported_alone_with_its_field_and_source() {
        let text = r#"{"version": 1, "name": "t", "rig": {"path": "r.json"}, "frames": "1", "render": {"spp": "x"}}"#;
        let errors = parse_spec(text, "job.json").unwrap_err();
        assert_eq!(errors.problems().len(), 1);
        let p = &errors.problems()[0];
        assert_eq!((p.kind, p.field.to_string()), (ErrorKind::Shape, "render.spp".to_string()));
        assert!(p.to_string().starts_with("job.json: render.spp: invalid type"), "{p}");
        let source = std::error::Error::source(p).expect("serde's error is the source");
        assert!(source.to_string().contains("line 1"), "{source}");
    }

    #[test]
    fn a_wrong_field_inside_a_nested_clip_keeps_its_whole_path() {
        let text = r#"{"version": 1, "name": "t", "rig": {"path": "r.json"}, "frames": "1",
            "clip": {"kind": "ik", "goals": [], "base": {"kind": "keyframes",
            "channels": [{"joint": "knee", "keys": [{"time": "zero", "value": 1}]}]}}}"#;
        let errors = parse_spec(text, "job.json").unwrap_err();
        let p = &errors.problems()[0];
        assert_eq!(p.field.to_string(), "clip.base.channels[0].keys[0].time", "{p}");
        assert!(!p.message.contains('\u{1f}'), "no mark reaches the user: {p:?}");
        let errors = parse_spec(&text.replace(r#""kind": "keyframes""#, r#""kind": 3"#), "job.json").unwrap_err();
        assert_eq!(errors.problems()[0].to_string(), "job.json: clip.base.kind: must be a string, got 3");
    }
}
