//! The joint tree, stored flat.
//!
//! Invariant (checked by [`Skeleton::new`]): joints are in topological order, every parent
//! index is smaller than its child's, so forward kinematics is one pass from first to last
//! (the ozz-animation layout). Names are unique.

use std::collections::HashMap;

use crate::joint::JointKind;
use crate::transform::Transform;

/// One joint of a [`Skeleton`].
#[derive(Debug, Clone, PartialEq)]
pub struct Joint {
    /// The joint's name, unique in the skeleton; clips, goals and retargeting find it by name.
    pub name: String,
    /// Index of the parent joint (always smaller than this joint's); None for a root.
    pub parent: Option<usize>,
    /// Local transform relative to the parent in the rest (bind) pose.
    pub rest: Transform,
    /// Degrees of freedom and limits that clips drive on top of `rest`.
    pub kind: JointKind,
}

/// A flat, topologically ordered joint tree.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct Skeleton {
    joints: Vec<Joint>,
    by_name: HashMap<String, usize>,
}

impl Skeleton {
    /// Builds a skeleton, checking the ordering and naming invariants.
    pub fn new(joints: Vec<Joint>) -> Result<Skeleton, crate::Error> {
        let mut by_name = HashMap::with_capacity(joints.len());
        for (i, joint) in joints.iter().enumerate() {
            if let Some(p) = joint.parent
                && p >= i
            {
                return Err(crate::Error::new(format!(
                    "joint '{}' (index {i}) has parent index {p}: parents must come before their children",
                    joint.name
                )));
            }
            if !joint.rest.is_finite() {
                return Err(crate::Error::new(format!("joint '{}' has a non-finite rest transform", joint.name)));
            }
            if by_name.insert(joint.name.clone(), i).is_some() {
                return Err(crate::Error::new(format!("joint name '{}' is used twice", joint.name)));
            }
        }
        Ok(Skeleton { joints, by_name })
    }

    /// All joints, parents before children.
    pub fn joints(&self) -> &[Joint] {
        &self.joints
    }

    /// Number of joints.
    pub fn len(&self) -> usize {
        self.joints.len()
    }

    /// Whether the skeleton has no joints.
    pub fn is_empty(&self) -> bool {
        self.joints.is_empty()
    }

    /// The joint at `index`; panics when it is out of range.
    pub fn joint(&self, index: usize) -> &Joint {
        &self.joints[index]
    }

    /// Index of the joint named `name` (exact match), if there is one.
    pub fn find(&self, name: &str) -> Option<usize> {
        self.by_name.get(name).copied()
    }

    /// The rest pose: every joint's local rest transform.
    pub fn rest_pose(&self) -> Vec<Transform> {
        self.joints.iter().map(|j| j.rest).collect()
    }

    /// Indices of the children of `index`, in order.
    pub fn children(&self, index: usize) -> impl Iterator<Item = usize> + '_ {
        self.joints.iter().enumerate().filter(move |(_, j)| j.parent == Some(index)).map(|(i, _)| i)
    }
}

/// Makes names unique by appending `.1`, `.2`, ... to repeats, the way DCC tools do, so
/// files with duplicated node names still load (glTF does not require unique names).
pub fn uniquify_names(names: &mut [String]) {
    let mut seen: HashMap<String, usize> = HashMap::new();
    for name in names.iter_mut() {
        let mut count = seen.get(name.as_str()).copied().unwrap_or(0);
        if count == 0 {
            seen.insert(name.clone(), 1);
            continue;
        }
        let mut candidate = format!("{name}.{count}");
        while seen.contains_key(&candidate) {
            count += 1;
            candidate = format!("{name}.{count}");
        }
        seen.insert(name.clone(), count + 1);
        seen.insert(candidate.clone(), 1);
        *name = candidate;
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn joint(name: &str, parent: Option<usize>) -> Joint {
        Joint { name: name.into(), parent, rest: Transform::IDENTITY, kind: JointKind::Fixed }
    }

    #[test]
    fn rejects_child_before_parent_and_duplicate_names() {
        assert!(Skeleton::new(vec![joint("a", Some(1)), joint("b", None)]).is_err());
        assert!(Skeleton::new(vec![joint("a", None), joint("a", Some(0))]).is_err());
        let s = Skeleton::new(vec![joint("a", None), joint("b", Some(0)), joint("c", Some(0))]).unwrap();
        assert_eq!(s.children(0).collect::<Vec<_>>(), vec![1, 2]);
        assert_eq!(s.find("c"), Some(2));
    }

    #[test]
    fn uniquify_appends_suffixes() {
        let mut names = vec!["a".to_string(), "a".into(), "b".into(), "a".into()];
        uniquify_names(&mut names);
        assert_eq!(names, vec!["a", "a.1", "b", "a.2"]);
    }
}
