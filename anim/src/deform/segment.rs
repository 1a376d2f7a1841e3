//! The segment where two triangles cross, and its length: the measure of how much of a
//! surface passes through another.
//!
//! Whether two triangles intersect is decided exactly by [`tritri`](super::tritri); this
//! module only *measures* pairs already found, in `f64`. Two triangles in general position
//! meet along a segment of the line `L` where their planes meet (Möller, "A Fast Triangle-
//! Triangle Intersection Test", JGT 2(2), 1997): each triangle crosses the other's plane in a
//! segment on `L` (where its edges change sides), and the intersection is the overlap of the
//! two segments' intervals along `L`.
//!
//! Summed over the intersecting pairs, the lengths give the length of the intersection
//! curves. Unlike the pair count, that converges as the mesh is refined: a fold that crosses
//! itself along 3 cm crosses along 3 cm whether 40 or 4000 triangle pairs tile the crossing,
//! so a threshold on it (relative to the model's size) means the same at any resolution.

use glam::{DVec3, Vec3};

/// The interval along `dir` of the points where triangle `t` crosses the plane `(n, d)`.
fn crossing_interval(t: &[DVec3; 3], n: DVec3, d: f64, dir: DVec3) -> Option<(f64, f64)> {
    let s = t.map(|p| n.dot(p) - d);
    let (mut lo, mut hi) = (f64::INFINITY, f64::NEG_INFINITY);
    let mut add = |p: DVec3| {
        let x = p.dot(dir);
        lo = lo.min(x);
        hi = hi.max(x);
    };
    for i in 0..3 {
        let j = (i + 1) % 3;
        if s[i] == 0.0 {
            add(t[i]);
        }
        if (s[i] < 0.0 && s[j] > 0.0) || (s[i] > 0.0 && s[j] < 0.0) {
            add(t[i] + (t[j] - t[i]) * (s[i] / (s[i] - s[j])));
        }
    }
    (lo <= hi).then_some((lo, hi))
}

/// Length of the segment where triangles `a` and `b` cross; 0 when they are disjoint, touch
/// at a point, or are coplanar (a coplanar overlap has no crossing curve).
pub fn intersection_length(a: &[Vec3; 3], b: &[Vec3; 3]) -> f64 {
    let (a, b) = (a.map(|p| p.as_dvec3()), b.map(|p| p.as_dvec3()));
    let na = (a[1] - a[0]).cross(a[2] - a[0]);
    let nb = (b[1] - b[0]).cross(b[2] - b[0]);
    let dir = na.cross(nb);
    let len = dir.length();
    // Parallel planes (or a degenerate triangle): no crossing line. (NaN lengths land here too.)
    if len.partial_cmp(&(1e-12 * na.length() * nb.length())) != Some(std::cmp::Ordering::Greater) {
        return 0.0;
    }
    let dir = dir / len;
    let (Some(ia), Some(ib)) =
        (crossing_interval(&a, nb, nb.dot(b[0]), dir), crossing_interval(&b, na, na.dot(a[0]), dir))
    else {
        return 0.0;
    };
    (ia.1.min(ib.1) - ia.0.max(ib.0)).max(0.0)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn crossing_segments_have_their_length() {
        // A unit right triangle in z = 0 and a big vertical one through x = 0.25.
        let a = [Vec3::ZERO, Vec3::X, Vec3::Y];
        let b = [Vec3::new(0.25, -1.0, -1.0), Vec3::new(0.25, 3.0, -1.0), Vec3::new(0.25, -1.0, 3.0)];
        // a crosses x = 0.25 from y = 0 to y = 0.75; b covers all of it.
        assert!((intersection_length(&a, &b) - 0.75).abs() < 1e-7);
        assert!((intersection_length(&b, &a) - 0.75).abs() < 1e-7);
        // Moved off: disjoint; coplanar: no curve.
        let far = b.map(|p| p + Vec3::new(2.0, 0.0, 0.0));
        assert_eq!(intersection_length(&a, &far), 0.0);
        assert_eq!(intersection_length(&a, &a.map(|p| p * 0.5)), 0.0);
        // A small vertical triangle piercing a's interior: the overlap is b's own chord.
        let small = [Vec3::new(0.2, 0.1, -0.1), Vec3::new(0.2, 0.3, -0.1), Vec3::new(0.2, 0.2, 0.1)];
        assert!((intersection_length(&a, &small) - 0.1).abs() < 1e-6);
    }
}
