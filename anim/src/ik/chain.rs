//! A joint chain from a root joint down to an end effector, with its own forward kinematics,
//! which is what every IK solver works on.
//!
//! The chain keeps, per joint, the local transform the clip sampled (for the parts IK does
//! not touch: a free joint's translation, scales) and the joint's value (angle, rotation or
//! offset, see [`crate::joint`]). The local transform of chain joint `i` is
//!
//! ```text
//! pin:        T(sampled.t) * R(rest.r * R(axis, angle)) * S(sampled.s)
//! ball, free: T(sampled.t) * R(rest.r * q)              * S(sampled.s)
//! prismatic:  T(rest.t + rest.r * axis * d) * R(sampled.r) * S(sampled.s)
//! fixed:      sampled
//! ```
//! and `world[i] = world[i - 1] * local[i]`, starting from the world matrix of the root's
//! parent (the lecture's chain of transforms). A rotational degree of freedom acts in the
//! joint's *frame* `F_i = world[i - 1] * T(t_i) * R(rest.r_i)`; a world-space rotation `W`
//! about the joint's origin therefore changes its value `q` to `F^-1 W F q`.
//! Free joints take part with their rotation only: IK never moves a root through space.
//! The effector point is the origin of the last joint.

use glam::{DAffine3, DQuat, DVec3};

use super::limits::{project, read_value};
use crate::joint::{JointKind, JointValue};
use crate::skeleton::Skeleton;
use crate::transform::{Transform, rotation_of};

/// A chain of joints, root first, each the parent of the next.
#[derive(Debug, Clone)]
pub struct Chain {
    joints: Vec<usize>,
    kinds: Vec<JointKind>,
    rest: Vec<Transform>,
    sampled: Vec<Transform>,
    values: Vec<Option<JointValue>>,
    base: DAffine3,
    world: Vec<DAffine3>,
}

/// The joints from `root` down to `effector` (both included), or why there is no such path.
pub fn chain_path(skeleton: &Skeleton, root: usize, effector: usize) -> Result<Vec<usize>, crate::Error> {
    let mut path = vec![effector];
    let mut j = effector;
    while j != root {
        match skeleton.joint(j).parent {
            Some(p) => {
                path.push(p);
                j = p;
            }
            None => {
                return Err(crate::Error::new(format!(
                    "joint '{}' is not an ancestor of '{}'",
                    skeleton.joint(root).name,
                    skeleton.joint(effector).name
                )));
            }
        }
    }
    path.reverse();
    Ok(path)
}

impl Chain {
    /// A chain over `joints` (from [`chain_path`]) in the pose `local`, whose world matrices
    /// `world` were computed by forward kinematics. Values are read back from `local` and
    /// projected onto the joints' limits.
    pub fn new(skeleton: &Skeleton, joints: &[usize], local: &[Transform], world: &[DAffine3]) -> Chain {
        let base = skeleton.joint(joints[0]).parent.map_or(DAffine3::IDENTITY, |p| world[p]);
        let kinds: Vec<JointKind> = joints.iter().map(|&j| skeleton.joint(j).kind).collect();
        let rest: Vec<Transform> = joints.iter().map(|&j| skeleton.joint(j).rest).collect();
        let sampled: Vec<Transform> = joints.iter().map(|&j| local[j]).collect();
        let values = (0..joints.len()).map(|i| read_value(&kinds[i], &rest[i], &sampled[i])).collect();
        let mut chain = Chain {
            joints: joints.to_vec(),
            kinds,
            rest,
            sampled,
            values,
            base,
            world: Vec::with_capacity(joints.len()),
        };
        for i in 0..chain.len() {
            if let Some(v) = chain.values[i] {
                chain.values[i] = Some(project(&chain.kinds[i], v));
            }
        }
        chain.update_from(0);
        chain
    }

    /// Number of joints in the chain.
    pub fn len(&self) -> usize {
        self.joints.len()
    }

    /// Whether the chain has no joints (never, for a bound goal).
    pub fn is_empty(&self) -> bool {
        self.joints.is_empty()
    }

    /// Skeleton indices of the chain's joints, root first.
    pub fn joints(&self) -> &[usize] {
        &self.joints
    }

    /// Kind (and limits) of chain joint `i`.
    pub fn kind(&self, i: usize) -> &JointKind {
        &self.kinds[i]
    }

    /// Current joint values, root first, projected onto the limits; None for a joint with no value
    /// (fixed).
    pub fn values(&self) -> &[Option<JointValue>] {
        &self.values
    }

    /// Sets every value (from a warm start), projecting each onto its limits.
    pub fn set_values(&mut self, values: &[Option<JointValue>]) {
        for (i, v) in values.iter().enumerate().take(self.len()) {
            if let (Some(v), Some(_)) = (v, self.values[i]) {
                self.values[i] = Some(project(&self.kinds[i], *v));
            }
        }
        self.update_from(0);
    }

    /// The local transform of chain joint `i` from its current value.
    pub fn local(&self, i: usize) -> Transform {
        let (rest, s) = (&self.rest[i], &self.sampled[i]);
        match (&self.kinds[i], self.values[i]) {
            (JointKind::Pin { axis, .. }, Some(JointValue::Angle(a))) => {
                Transform { rotation: (rest.rotation * DQuat::from_axis_angle(*axis, a)).normalize(), ..*s }
            }
            (JointKind::Ball { .. } | JointKind::Free, Some(JointValue::Rotation(q))) => {
                Transform { rotation: (rest.rotation * q).normalize(), ..*s }
            }
            (JointKind::Prismatic { axis, .. }, Some(JointValue::Offset(d))) => {
                Transform { translation: rest.translation + rest.rotation * (*axis * d), ..*s }
            }
            _ => *s,
        }
    }

    /// Recomputes the world matrices of joints `from..`.
    pub fn update_from(&mut self, from: usize) {
        self.world.truncate(from);
        for i in from..self.len() {
            let parent = if i == 0 { self.base } else { self.world[i - 1] };
            self.world.push(parent * self.local(i).to_affine());
        }
    }

    /// World matrix of the parent of chain joint `i`.
    pub fn parent_world(&self, i: usize) -> DAffine3 {
        if i == 0 { self.base } else { self.world[i - 1] }
    }

    /// World matrix of chain joint `i` for the current values.
    pub fn world(&self, i: usize) -> &DAffine3 {
        &self.world[i]
    }

    /// World position of chain joint `i`.
    pub fn origin(&self, i: usize) -> DVec3 {
        self.world[i].translation
    }

    /// World position of the end effector.
    pub fn effector(&self) -> DVec3 {
        self.world[self.len() - 1].translation
    }

    /// World rotation of the end effector.
    pub fn effector_rotation(&self) -> DQuat {
        rotation_of(&self.world[self.len() - 1])
    }

    /// Rotation of the frame in which joint `i`'s rotational value acts.
    pub fn frame_rotation(&self, i: usize) -> DQuat {
        (rotation_of(&self.parent_world(i)) * self.rest[i].rotation).normalize()
    }

    /// World direction of a pin joint's axis (unit).
    pub fn pin_axis(&self, i: usize) -> Option<DVec3> {
        match &self.kinds[i] {
            JointKind::Pin { axis, .. } => Some((self.frame_rotation(i) * *axis).normalize()),
            _ => None,
        }
    }

    /// World displacement of a prismatic joint's origin per unit of offset.
    pub fn slide_direction(&self, i: usize) -> Option<DVec3> {
        match &self.kinds[i] {
            JointKind::Prismatic { axis, .. } => Some(self.parent_world(i).matrix3 * (self.rest[i].rotation * *axis)),
            _ => None,
        }
    }

    /// Sets joint `i`'s value (projected onto its limits) and updates the joints below it.
    pub fn set(&mut self, i: usize, value: JointValue) {
        if self.values[i].is_some() {
            self.values[i] = Some(project(&self.kinds[i], value));
            self.update_from(i);
        }
    }

    /// Applies the world-space rotation `w` about joint `i`'s origin, as far as the joint's
    /// kind and limits allow: ball and free joints take it whole, pins take its twist about
    /// their axis; other kinds ignore it.
    pub fn rotate_world(&mut self, i: usize, w: DQuat) {
        let f = self.frame_rotation(i);
        let local_delta = (f.inverse() * w * f).normalize();
        match (self.kinds[i], self.values[i]) {
            (JointKind::Ball { .. } | JointKind::Free, Some(JointValue::Rotation(q))) => {
                self.set(i, JointValue::Rotation((local_delta * q).normalize()));
            }
            (JointKind::Pin { axis, .. }, Some(JointValue::Angle(a))) => {
                self.set(i, JointValue::Angle(a + super::limits::twist_angle(local_delta, axis)));
            }
            _ => {}
        }
    }

    /// Whether joint `i` can move the effector (rotations of the effector itself cannot).
    pub fn moves_effector(&self, i: usize) -> bool {
        match self.kinds[i] {
            JointKind::Fixed => false,
            JointKind::Prismatic { .. } => true,
            _ => i + 1 < self.len(),
        }
    }

    /// Total length of the chain's segments (joint origin to joint origin) in this pose.
    pub fn length(&self) -> f64 {
        (1..self.len()).map(|i| (self.origin(i) - self.origin(i - 1)).length()).sum()
    }

    /// Turns the effector joint toward the world rotation `target`, as far as its kind and
    /// limits allow (this does not move the effector point). Returns the remaining angle.
    pub fn orient_effector(&mut self, target: DQuat) -> f64 {
        let i = self.len() - 1;
        let f = self.frame_rotation(i);
        // world = F * q (times scale) => q = F^-1 * target.
        let q = (f.inverse() * target).normalize();
        match (self.kinds[i], self.values[i]) {
            (JointKind::Ball { .. } | JointKind::Free, Some(JointValue::Rotation(_))) => {
                self.set(i, JointValue::Rotation(q))
            }
            (JointKind::Pin { axis, .. }, Some(JointValue::Angle(_))) => {
                self.set(i, JointValue::Angle(super::limits::twist_angle(q, axis)))
            }
            _ => {}
        }
        self.effector_rotation().angle_between(target)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::skeleton::Joint;

    fn arm() -> Skeleton {
        let pin = JointKind::Pin { axis: DVec3::Z, limits: None };
        Skeleton::new(vec![
            Joint {
                name: "base".into(),
                parent: None,
                rest: Transform::from_translation(DVec3::Y),
                kind: JointKind::Fixed,
            },
            Joint { name: "shoulder".into(), parent: Some(0), rest: Transform::IDENTITY, kind: pin },
            Joint { name: "elbow".into(), parent: Some(1), rest: Transform::from_translation(DVec3::X), kind: pin },
            Joint {
                name: "hand".into(),
                parent: Some(2),
                rest: Transform::from_translation(DVec3::X * 0.5),
                kind: JointKind::Ball { twist_axis: DVec3::X, swing_limit: None, twist_limits: None },
            },
        ])
        .unwrap()
    }

    #[test]
    fn chain_fk_matches_skeleton_fk() {
        let s = arm();
        let path = chain_path(&s, 1, 3).unwrap();
        assert_eq!(path, vec![1, 2, 3]);
        assert!(chain_path(&s, 2, 1).is_err());
        let mut local = s.rest_pose();
        local[1].rotation = DQuat::from_rotation_z(0.3);
        local[2].rotation = DQuat::from_rotation_z(0.8);
        let mut world = Vec::new();
        crate::fk::forward_kinematics(&s, &local, DAffine3::IDENTITY, &mut world);
        let mut chain = Chain::new(&s, &path, &local, &world);
        assert!((chain.effector() - world[3].translation).length() < 1e-12);
        assert!(matches!(chain.values()[0], Some(JointValue::Angle(a)) if (a - 0.3).abs() < 1e-12));
        chain.rotate_world(0, DQuat::from_rotation_z(0.2));
        let (t1, t2): (f64, f64) = (0.5, 0.8);
        let want = DVec3::new(t1.cos() + 0.5 * (t1 + t2).cos(), 1.0 + t1.sin() + 0.5 * (t1 + t2).sin(), 0.0);
        assert!((chain.effector() - want).length() < 1e-12);
        assert!(chain.moves_effector(1) && !chain.moves_effector(2));
        let r = chain.orient_effector(DQuat::from_rotation_y(0.4));
        assert!(r < 1e-9);
    }
}
