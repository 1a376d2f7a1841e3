//! Local joint transforms: translation, rotation, scale, composed as `T * R * S`
//! (the glTF convention, Specification §5.25 "Transformations").
//!
//! The skeleton side of kinetrace computes in `f64`: mocap files carry many digits and the
//! accuracy goal against reference implementations is 1e-9 relative. Skinning, which touches
//! every vertex, converts the final joint matrices to `f32` once per frame.

use glam::{DAffine3, DMat3, DQuat, DVec3};

/// A translation-rotation-scale transform. Applied to a point `p` it gives `t + r * (s * p)`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Transform {
    /// Translation, in the parent's frame (rig units).
    pub translation: DVec3,
    /// Rotation, a unit quaternion.
    pub rotation: DQuat,
    /// Scale per axis, applied first.
    pub scale: DVec3,
}

impl Default for Transform {
    fn default() -> Self {
        Self::IDENTITY
    }
}

impl Transform {
    /// No translation, no rotation, unit scale.
    pub const IDENTITY: Transform =
        Transform { translation: DVec3::ZERO, rotation: DQuat::IDENTITY, scale: DVec3::ONE };

    /// A pure translation.
    pub fn from_translation(translation: DVec3) -> Self {
        Transform { translation, ..Self::IDENTITY }
    }

    /// A pure rotation.
    pub fn from_rotation(rotation: DQuat) -> Self {
        Transform { rotation, ..Self::IDENTITY }
    }

    /// The affine matrix `T * R * S`.
    pub fn to_affine(&self) -> DAffine3 {
        DAffine3::from_scale_rotation_translation(self.scale, self.rotation, self.translation)
    }

    /// Decomposes an affine matrix (from a glTF `matrix` node, say) into TRS. Shear cannot be
    /// represented and is lost; glTF requires node matrices to be decomposable.
    pub fn from_affine(m: &DAffine3) -> Self {
        let (scale, rotation, translation) = m.to_scale_rotation_translation();
        Transform { translation, rotation: rotation.normalize(), scale }
    }

    /// Whether every component is finite (no NaN or infinity).
    pub fn is_finite(&self) -> bool {
        self.translation.is_finite() && self.rotation.is_finite() && self.scale.is_finite()
    }
}

/// Rotation part of a world matrix that may carry scale: the matrix's columns are normalised
/// before conversion, so a uniformly or axis-aligned scaled joint still reports its rotation.
pub fn rotation_of(m: &DAffine3) -> DQuat {
    let x = m.matrix3.x_axis.normalize_or_zero();
    let y = m.matrix3.y_axis.normalize_or_zero();
    let z = m.matrix3.z_axis.normalize_or_zero();
    let mut r = DMat3::from_cols(x, y, z);
    if r.determinant() < 0.0 {
        // A mirrored joint: report the proper rotation of the un-mirrored frame.
        r = DMat3::from_cols(-x, y, z);
    }
    DQuat::from_mat3(&r).normalize()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn trs_applies_scale_then_rotation_then_translation() {
        let t = Transform {
            translation: DVec3::new(1.0, 2.0, 3.0),
            rotation: DQuat::from_rotation_z(std::f64::consts::FRAC_PI_2),
            scale: DVec3::splat(2.0),
        };
        let p = t.to_affine().transform_point3(DVec3::X);
        assert!((p - DVec3::new(1.0, 4.0, 3.0)).length() < 1e-12);
    }

    #[test]
    fn affine_round_trip() {
        let t = Transform {
            translation: DVec3::new(-1.0, 0.5, 3.0),
            rotation: DQuat::from_euler(glam::EulerRot::XYZ, 0.3, -1.1, 2.0),
            scale: DVec3::new(1.0, 2.0, 0.5),
        };
        let back = Transform::from_affine(&t.to_affine());
        assert!((back.translation - t.translation).length() < 1e-12);
        assert!(back.rotation.dot(t.rotation).abs() > 1.0 - 1e-12);
        assert!((back.scale - t.scale).length() < 1e-12);
    }

    #[test]
    fn rotation_of_scaled_matrix() {
        let q = DQuat::from_rotation_y(0.7);
        let m = DAffine3::from_scale_rotation_translation(DVec3::splat(3.0), q, DVec3::ONE);
        assert!(rotation_of(&m).dot(q).abs() > 1.0 - 1e-12);
    }
}
