//! The stage's `upAxis` and `metersPerUnit`, converted once into kinetrace's convention
//! (Y up, metres, right-handed) by the transform of the rig's root joint.
//!
//! * `upAxis = "Z"`: a rotation of -90 degrees about X, taking +Z to +Y and +Y to -Z (the
//!   rotation Blender and Maya apply when they bring a Z-up stage into a Y-up scene);
//!   `"Y"` (and, as UsdGeom's fallback, an unauthored one): none.
//! * `metersPerUnit`: a uniform scale by its value; unauthored, UsdGeom's fallback of 0.01
//!   (centimetres, `UsdGeomGetStageMetersPerUnit`).
//!
//! So a point `p` of the stage's world space is `S * R * p` in kinetrace's.

use glam::{DMat4, DVec3};

use super::values::{number, stage_metadata};
use crate::error::{Error, Result};

/// UsdGeom's fallback `metersPerUnit` for stages that do not author one.
pub(crate) const FALLBACK_METERS_PER_UNIT: f64 = 0.01;

/// The stage's axes and units, and the conversion into kinetrace's.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct StageUnits {
    /// Whether the stage is Z up (else Y up).
    pub(crate) z_up: bool,
    /// Metres per stage unit.
    pub(crate) meters_per_unit: f64,
    /// Whether `metersPerUnit` was authored (else the fallback is used).
    pub(crate) meters_authored: bool,
}

impl StageUnits {
    /// Reads `upAxis` and `metersPerUnit` of the composed stage.
    pub(crate) fn of(stage: &openusd::usd::Stage) -> Result<StageUnits> {
        let z_up = match stage_metadata(stage, "upAxis")? {
            None => false,
            Some(v) => match v.as_str() {
                Some("Y") => false,
                Some("Z") => true,
                other => {
                    return Err(Error::new(format!(
                        "the stage's upAxis is {other:?}; UsdGeom allows only \"Y\" and \"Z\""
                    )));
                }
            },
        };
        let (meters_per_unit, meters_authored) = match stage_metadata(stage, "metersPerUnit")? {
            None => (FALLBACK_METERS_PER_UNIT, false),
            Some(v) => match number(&v) {
                Some(m) if m.is_finite() && m > 0.0 => (m, true),
                _ => return Err(Error::new(format!("the stage's metersPerUnit {v:?} is not a positive number"))),
            },
        };
        Ok(StageUnits { z_up, meters_per_unit, meters_authored })
    }

    /// Stage world space to kinetrace's (see the module docs).
    pub(crate) fn to_kinetrace(self) -> DMat4 {
        let r = if self.z_up { DMat4::from_rotation_x(-std::f64::consts::FRAC_PI_2) } else { DMat4::IDENTITY };
        DMat4::from_scale(DVec3::splat(self.meters_per_unit)) * r
    }

    /// The conversion in words, for `inspect` and the rig's notes.
    pub(crate) fn describe(&self) -> String {
        let axis = if self.z_up { "Z up, turned to Y up by -90 degrees about X" } else { "Y up" };
        let units = if self.meters_authored {
            format!("metersPerUnit {}", self.meters_per_unit)
        } else {
            format!("metersPerUnit unauthored, UsdGeom's fallback {FALLBACK_METERS_PER_UNIT}")
        };
        format!("{axis}; {units}, scaled by {} into metres", self.meters_per_unit)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn z_up_centimetres_become_y_up_metres() {
        let u = StageUnits { z_up: true, meters_per_unit: 0.01, meters_authored: true };
        let p = u.to_kinetrace().transform_point3(DVec3::new(1.0, 2.0, 300.0));
        assert!((p - DVec3::new(0.01, 3.0, -0.02)).length() < 1e-12, "{p}");
        let y = StageUnits { z_up: false, meters_per_unit: 1.0, meters_authored: true };
        assert_eq!(y.to_kinetrace(), DMat4::IDENTITY);
    }
}
