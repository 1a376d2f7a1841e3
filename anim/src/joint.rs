//! Joint types and the values that drive them.
//!
//! A joint's *kind* says which degrees of freedom it has (the lecture's revolute "pin",
//! ball-and-socket, prismatic slider, or a free 6-DOF joint) and their limits. A clip produces
//! a [`JointValue`] per driven joint; [`JointKind::local_transform`] turns it into the joint's
//! local transform on top of its rest transform:
//!
//! ```text
//! pin:        T(rest.t) * R(rest.r) * R(axis, angle)                * S(rest.s)
//! ball:       T(rest.t) * R(rest.r) * q                             * S(rest.s)
//! prismatic:  T(rest.t + rest.r * (axis * offset)) * R(rest.r)      * S(rest.s)
//! free:       T(rest.t + translation) * R(rest.r) * q               * S(rest.s)
//! ```
//! Axes are in the joint's rest frame. Limits are not enforced here: a keyframed value past
//! its limit is kept, and the joint-limit check reports it (validation is the product's job).

use glam::{DQuat, DVec3};

use crate::transform::Transform;

/// Degrees of freedom of one joint, with limits.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum JointKind {
    /// No degrees of freedom of its own (a glTF node, a BVH End Site): clips set its whole
    /// local transform directly or it stays at rest.
    Fixed,
    /// 1-DOF revolute joint about `axis` (unit, rest frame); angle limits in radians.
    Pin {
        /// Rotation axis, unit, in the joint's rest frame.
        axis: DVec3,
        /// `(min, max)` angle in radians; None: unlimited.
        limits: Option<(f64, f64)>,
    },
    /// 3-DOF rotation. `swing_limit`: largest angle (radians) between the rest and the posed
    /// `twist_axis`; `twist_limits`: range of rotation about `twist_axis`.
    Ball {
        /// Unit axis in the rest frame that twist is measured about (usually the bone).
        twist_axis: DVec3,
        /// Largest swing of `twist_axis` away from rest, radians; None: unlimited.
        swing_limit: Option<f64>,
        /// `(min, max)` twist about `twist_axis`, radians; None: unlimited.
        twist_limits: Option<(f64, f64)>,
    },
    /// 1-DOF translation along `axis` (unit, rest frame), limits in rig units.
    Prismatic {
        /// Slide direction, unit, in the joint's rest frame.
        axis: DVec3,
        /// `(min, max)` offset in rig units; None: unlimited.
        limits: Option<(f64, f64)>,
    },
    /// 6-DOF: translation and rotation (a root).
    Free,
}

/// The value a clip gives a joint at one time.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum JointValue {
    /// Radians, for pin joints.
    Angle(f64),
    /// A rotation, for ball and free joints.
    Rotation(DQuat),
    /// Displacement along the axis, for prismatic joints.
    Offset(f64),
    /// Translation (parent frame, added to the rest offset), for free joints.
    Translation(DVec3),
}

impl JointKind {
    /// The kind's name in rig files and messages (`fixed`, `pin`, `ball`, `prismatic`, `free`).
    pub fn name(&self) -> &'static str {
        match self {
            JointKind::Fixed => "fixed",
            JointKind::Pin { .. } => "pin",
            JointKind::Ball { .. } => "ball",
            JointKind::Prismatic { .. } => "prismatic",
            JointKind::Free => "free",
        }
    }

    /// Applies the given values (any subset that fits this kind) to `rest`.
    /// Returns `Err` with a reason when a value does not fit the kind.
    pub fn local_transform(&self, rest: &Transform, values: &[JointValue]) -> Result<Transform, crate::Error> {
        let mut local = *rest;
        for value in values {
            match (self, value) {
                (JointKind::Pin { axis, .. }, JointValue::Angle(a)) => {
                    local.rotation = (local.rotation * DQuat::from_axis_angle(*axis, *a)).normalize();
                }
                (JointKind::Ball { .. } | JointKind::Free, JointValue::Rotation(q)) => {
                    local.rotation = (local.rotation * *q).normalize();
                }
                (JointKind::Prismatic { axis, .. }, JointValue::Offset(d)) => {
                    local.translation += rest.rotation * (*axis * *d);
                }
                (JointKind::Free, JointValue::Translation(t)) => {
                    local.translation += *t;
                }
                (kind, value) => {
                    return Err(crate::Error::new(format!(
                        "a {} joint cannot take a {} value",
                        kind.name(),
                        value.name()
                    ))
                    .kind(crate::ErrorKind::Mismatch));
                }
            }
        }
        Ok(local)
    }

    /// How far `value` lies outside this joint's limits (0 when inside or unlimited), in the
    /// value's own unit (radians or rig units).
    pub fn limit_excess(&self, value: &JointValue) -> f64 {
        let outside = |x: f64, (lo, hi): (f64, f64)| (lo - x).max(x - hi).max(0.0);
        match (self, value) {
            (JointKind::Pin { limits: Some(l), .. }, JointValue::Angle(a)) => outside(*a, *l),
            (JointKind::Prismatic { limits: Some(l), .. }, JointValue::Offset(d)) => outside(*d, *l),
            (JointKind::Ball { twist_axis, swing_limit, twist_limits }, JointValue::Rotation(q)) => {
                let (swing, twist) = swing_twist(*q, *twist_axis);
                let swing_excess = swing_limit.map_or(0.0, |lim| (swing_angle(swing) - lim).max(0.0));
                let twist_excess = twist_limits.map_or(0.0, |l| outside(signed_angle(twist, *twist_axis), l));
                swing_excess.max(twist_excess)
            }
            _ => 0.0,
        }
    }
}

impl JointValue {
    /// The value's name in clip files and messages (`angle`, `rotation`, `offset`, `translation`).
    pub fn name(&self) -> &'static str {
        match self {
            JointValue::Angle(_) => "angle",
            JointValue::Rotation(_) => "rotation",
            JointValue::Offset(_) => "offset",
            JointValue::Translation(_) => "translation",
        }
    }
}

/// Swing-twist decomposition `q = swing * twist`, with `twist` a rotation about `axis`
/// (see e.g. Dobrowolski, "Swing-twist decomposition in Clifford algebra", 2015).
pub fn swing_twist(q: DQuat, axis: DVec3) -> (DQuat, DQuat) {
    let r = DVec3::new(q.x, q.y, q.z);
    let p = axis * r.dot(axis);
    let twist = DQuat::from_xyzw(p.x, p.y, p.z, q.w);
    let twist = if twist.length_squared() < 1e-24 { DQuat::IDENTITY } else { twist.normalize() };
    let swing = q * twist.conjugate();
    (swing, twist)
}

fn swing_angle(swing: DQuat) -> f64 {
    2.0 * swing.w.abs().clamp(0.0, 1.0).acos()
}

fn signed_angle(twist: DQuat, axis: DVec3) -> f64 {
    let s = DVec3::new(twist.x, twist.y, twist.z).dot(axis);
    let a = 2.0 * s.atan2(twist.w);
    // Wrap into (-pi, pi].
    if a > std::f64::consts::PI {
        a - std::f64::consts::TAU
    } else if a <= -std::f64::consts::PI {
        a + std::f64::consts::TAU
    } else {
        a
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn pin_rotates_about_its_axis_only() {
        let kind = JointKind::Pin { axis: DVec3::Z, limits: Some((-1.0, 1.0)) };
        let t = kind.local_transform(&Transform::from_translation(DVec3::Y), &[JointValue::Angle(0.5)]).unwrap();
        assert!((t.rotation.to_axis_angle().1 - 0.5).abs() < 1e-12);
        assert_eq!(t.translation, DVec3::Y);
        assert!(kind.local_transform(&Transform::IDENTITY, &[JointValue::Offset(1.0)]).is_err());
    }

    #[test]
    fn limit_excess_measures_distance_outside_range() {
        let kind = JointKind::Pin { axis: DVec3::Z, limits: Some((0.0, 2.0)) };
        assert_eq!(kind.limit_excess(&JointValue::Angle(1.0)), 0.0);
        assert!((kind.limit_excess(&JointValue::Angle(2.5)) - 0.5).abs() < 1e-12);
        assert!((kind.limit_excess(&JointValue::Angle(-0.25)) - 0.25).abs() < 1e-12);
    }

    #[test]
    fn prismatic_slides_in_rest_frame() {
        let rest = Transform::from_rotation(DQuat::from_rotation_z(std::f64::consts::FRAC_PI_2));
        let kind = JointKind::Prismatic { axis: DVec3::X, limits: None };
        let t = kind.local_transform(&rest, &[JointValue::Offset(2.0)]).unwrap();
        assert!((t.translation - DVec3::new(0.0, 2.0, 0.0)).length() < 1e-12);
    }

    #[test]
    fn ball_swing_and_twist_limits() {
        let kind = JointKind::Ball { twist_axis: DVec3::Y, swing_limit: Some(0.5), twist_limits: Some((-0.2, 0.2)) };
        let twist = DQuat::from_rotation_y(0.3);
        assert!((kind.limit_excess(&JointValue::Rotation(twist)) - 0.1).abs() < 1e-9);
        let swing = DQuat::from_rotation_x(0.7);
        assert!((kind.limit_excess(&JointValue::Rotation(swing)) - 0.2).abs() < 1e-9);
    }
}
