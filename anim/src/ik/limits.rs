//! Projection of joint values onto their joints' limits, and reading a joint's value back
//! from a local transform.
//!
//! Every IK solver passes each value it writes through [`project`], so no iteration's output
//! ever leaves a joint's range: pins turn only about their axis within their angle range,
//! prismatic joints slide only along their axis within their range, ball joints stay inside
//! their swing cone and twist range. This is the "clamp after every update" strategy of CCD
//! implementations and of the `k` crate (notes §4.3); for FABRIK it is applied when the
//! positions are turned back into joint values (Aristidou, Chrysanthou & Lasenby, CAVW 2016,
//! reproject after each reach).
//!
//! Ball limits use the swing-twist decomposition `q = swing * twist` (Dobrowolski 2015):
//! the swing is scaled back to the cone's half angle along its own axis, the twist angle is
//! clamped to its range, and the two are recomposed. For a swing perpendicular to the twist
//! axis the decomposition is unique, so [`JointKind::limit_excess`] of the result is zero.

use glam::{DQuat, DVec3};

use crate::joint::{JointKind, JointValue, swing_twist};
use crate::transform::Transform;

/// The signed angle (radians, in `(-pi, pi]`) of the twist of `q` about the unit `axis`.
pub fn twist_angle(q: DQuat, axis: DVec3) -> f64 {
    let s = DVec3::new(q.x, q.y, q.z).dot(axis);
    let (s, w) = if q.w < 0.0 { (-s, -q.w) } else { (s, q.w) };
    if s.abs() < 1e-300 && w.abs() < 1e-300 {
        return 0.0;
    }
    2.0 * s.atan2(w)
}

/// `value` moved to the nearest point inside `kind`'s limits (unchanged when inside).
pub fn project(kind: &JointKind, value: JointValue) -> JointValue {
    let clamp = |x: f64, l: Option<(f64, f64)>| l.map_or(x, |(lo, hi)| x.clamp(lo, hi));
    match (kind, value) {
        (JointKind::Pin { limits, .. }, JointValue::Angle(a)) => JointValue::Angle(clamp(a, *limits)),
        (JointKind::Prismatic { limits, .. }, JointValue::Offset(d)) => JointValue::Offset(clamp(d, *limits)),
        (JointKind::Ball { twist_axis, swing_limit, twist_limits }, JointValue::Rotation(q)) => {
            if swing_limit.is_none() && twist_limits.is_none() {
                return JointValue::Rotation(q.normalize());
            }
            let (swing, twist) = swing_twist(q.normalize(), *twist_axis);
            let swing = match swing_limit {
                Some(lim) => limit_swing(swing, *lim),
                None => swing,
            };
            let twist = match twist_limits {
                Some((lo, hi)) => {
                    let a = twist_angle(twist, *twist_axis);
                    let c = a.clamp(*lo, *hi);
                    if c == a { twist } else { DQuat::from_axis_angle(*twist_axis, c) }
                }
                None => twist,
            };
            JointValue::Rotation((swing * twist).normalize())
        }
        (_, v) => v,
    }
}

/// A swing rotation scaled back along its own axis to at most `limit` radians.
fn limit_swing(swing: DQuat, limit: f64) -> DQuat {
    let swing = if swing.w < 0.0 { -swing } else { swing };
    let angle = 2.0 * swing.w.clamp(-1.0, 1.0).acos();
    if angle <= limit {
        return swing;
    }
    let v = DVec3::new(swing.x, swing.y, swing.z);
    let len = v.length();
    if len < 1e-300 {
        return DQuat::IDENTITY;
    }
    // Slightly inside the cone, so rounding in a later decomposition cannot report excess.
    DQuat::from_axis_angle(v / len, (limit - 1e-12).max(0.0))
}

/// The value `kind` has in the local transform `local` (what a clip set, read back in the
/// joint's own terms): a pin's angle is the twist of `rest.r^-1 * local.r` about its axis, a
/// ball's or free joint's rotation is `rest.r^-1 * local.r`, a prismatic joint's offset is
/// the displacement from the rest translation along its axis. `None` for fixed joints.
pub fn read_value(kind: &JointKind, rest: &Transform, local: &Transform) -> Option<JointValue> {
    let rel = (rest.rotation.inverse() * local.rotation).normalize();
    match kind {
        JointKind::Fixed => None,
        JointKind::Pin { axis, .. } => Some(JointValue::Angle(twist_angle(rel, *axis))),
        JointKind::Ball { .. } | JointKind::Free => Some(JointValue::Rotation(rel)),
        JointKind::Prismatic { axis, .. } => {
            Some(JointValue::Offset((rest.rotation.inverse() * (local.translation - rest.translation)).dot(*axis)))
        }
    }
}

/// Interpolates between two values of one joint: linearly for angles and offsets, by
/// shortest-path slerp for rotations. `t = 0` gives `a`, `t = 1` gives `b`.
pub fn blend(a: JointValue, b: JointValue, t: f64) -> JointValue {
    use crate::track::Animatable;
    match (a, b) {
        (JointValue::Angle(x), JointValue::Angle(y)) => JointValue::Angle(x + (y - x) * t),
        (JointValue::Offset(x), JointValue::Offset(y)) => JointValue::Offset(x + (y - x) * t),
        (JointValue::Rotation(x), JointValue::Rotation(y)) => JointValue::Rotation(DQuat::interpolate(x, y, t)),
        (_, b) => b,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn pin_and_prismatic_clamp() {
        let pin = JointKind::Pin { axis: DVec3::Z, limits: Some((-1.0, 0.5)) };
        assert_eq!(project(&pin, JointValue::Angle(2.0)), JointValue::Angle(0.5));
        assert_eq!(project(&pin, JointValue::Angle(0.1)), JointValue::Angle(0.1));
        let slide = JointKind::Prismatic { axis: DVec3::X, limits: Some((0.0, 1.0)) };
        assert_eq!(project(&slide, JointValue::Offset(-3.0)), JointValue::Offset(0.0));
    }

    #[test]
    fn ball_projection_lands_on_the_limits() {
        let kind = JointKind::Ball { twist_axis: DVec3::Y, swing_limit: Some(0.5), twist_limits: Some((-0.2, 0.3)) };
        for (sx, tw) in [(1.2, 0.9), (0.3, -1.0), (-2.5, 0.1), (0.1, 0.0)] {
            let q = DQuat::from_rotation_x(sx) * DQuat::from_rotation_y(tw);
            let p = project(&kind, JointValue::Rotation(q));
            assert!(kind.limit_excess(&p) < 1e-9, "{sx} {tw}: {}", kind.limit_excess(&p));
            let JointValue::Rotation(r) = p else { panic!() };
            let (swing, twist) = swing_twist(r, DVec3::Y);
            let want_swing = sx.abs().min(0.5);
            assert!((2.0 * swing.w.abs().acos() - want_swing).abs() < 1e-9);
            assert!((twist_angle(twist, DVec3::Y) - tw.clamp(-0.2, 0.3)).abs() < 1e-9);
        }
    }

    #[test]
    fn read_value_inverts_local_transform() {
        let rest = Transform { rotation: DQuat::from_rotation_x(0.4), ..Transform::from_translation(DVec3::Y) };
        let pin = JointKind::Pin { axis: DVec3::Z, limits: None };
        let local = pin.local_transform(&rest, &[JointValue::Angle(-0.7)]).unwrap();
        match read_value(&pin, &rest, &local) {
            Some(JointValue::Angle(a)) => assert!((a + 0.7).abs() < 1e-12),
            v => panic!("{v:?}"),
        }
        let slide = JointKind::Prismatic { axis: DVec3::X, limits: None };
        let local = slide.local_transform(&rest, &[JointValue::Offset(0.25)]).unwrap();
        match read_value(&slide, &rest, &local) {
            Some(JointValue::Offset(d)) => assert!((d - 0.25).abs() < 1e-12),
            v => panic!("{v:?}"),
        }
    }
}
