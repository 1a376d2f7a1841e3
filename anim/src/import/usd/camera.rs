//! `UsdGeom.Camera` prims as rig cameras.
//!
//! A USD camera looks along its local -Z with +Y up, as a glTF camera does, so each becomes a
//! root joint of the rig whose rest transform is the camera's local-to-world (conversion
//! included; a camera's own animation is not read). `projection = "perspective"` gives a
//! vertical field of view `2 * atan(verticalAperture / (2 * focalLength))` and an aspect ratio
//! `horizontalAperture / verticalAperture` (apertures and focal length in the same tenths of
//! a scene unit, so units cancel); UsdGeom's fallbacks are focalLength 50,
//! horizontalAperture 20.955, verticalAperture 15.2908.

use openusd::sdf::Value;
use openusd::usd::Stage;

use super::values::{number, token};
use crate::camera::Projection;
use crate::error::{Error, Result};

/// The projection of the Camera at `path`.
pub(crate) fn read_projection(stage: &Stage, path: &str) -> Result<Projection> {
    let prim = stage.prim(path);
    let num = |name: &str, fallback: f64| -> Result<f64> {
        let v = prim.attribute(name).get::<Value>().map_err(|e| Error::new(format!("Camera {path}.{name}: {e}")))?;
        Ok(v.as_ref().and_then(number).unwrap_or(fallback))
    };
    if token(&prim.attribute("projection"))?.as_deref() == Some("orthographic") {
        return Ok(Projection::Orthographic);
    }
    let focal = num("focalLength", 50.0)?;
    let h = num("horizontalAperture", 20.955)?;
    let v = num("verticalAperture", 15.2908)?;
    if !(focal > 0.0 && h > 0.0 && v > 0.0 && focal.is_finite() && h.is_finite() && v.is_finite()) {
        return Err(Error::new(format!(
            "Camera {path}: focalLength {focal}, horizontalAperture {h} and verticalAperture {v} must be positive"
        )));
    }
    Ok(Projection::Perspective { yfov: 2.0 * (v / (2.0 * focal)).atan(), aspect_ratio: Some(h / v) })
}
