//! Exact triangle-triangle intersection for `f32` triangles, with the adjacency rules of a
//! self-intersection check.
//!
//! Every decision is the sign of an orientation determinant. Point-against-plane signs use a
//! filtered `f64` evaluation with a proven error bound ([`Plane`]): outside the bound the
//! sign is exact, inside it the point counts as on the plane. Everything else (which side of
//! an edge a line passes, 2D orientations in the coplanar case) is evaluated exactly with
//! Shewchuk's adaptive predicates ("Adaptive Precision Floating-Point Arithmetic and Fast
//! Robust Geometric Predicates", Discrete Comput. Geom. 18, 1997; the `robust` crate); an
//! `f32` coordinate converts to `f64` exactly. So there is no tuned epsilon, and coplanar and
//! touching configurations are classified consistently.
//!
//! The test follows the orientation-predicate formulation of Guigue & Devillers, "Fast and
//! Robust Triangle-Triangle Overlap Test Using Orientation Predicates" (JGT 8(1), 2003):
//!
//! 1. If the three vertices of one triangle lie strictly on one side of the other's plane,
//!    the triangles are disjoint (the same first step as Möller 1997).
//! 2. If both triangles lie in one plane, the test is two-dimensional (projected on the
//!    coordinate plane where the triangle's normal is largest; dropping a coordinate is
//!    exact): they meet iff two edges cross or a vertex of one lies in the other.
//! 3. Otherwise `T1 ∩ T2` is a segment (or point) on the line where the planes meet, and its
//!    end points lie on the boundary of `T1` or of `T2`. So the triangles meet iff an edge of
//!    one meets the other triangle. An edge `ab` meets triangle `pqr` iff `a` and `b` are not
//!    strictly on one side of its plane and the line `ab` passes through it, which is
//!    `orient(a,b,p,q)`, `orient(a,b,q,r)`, `orient(a,b,r,p)` not having opposite signs
//!    (Guigue & Devillers' §3 uses the same three determinants).
//!
//! Triangles are closed sets: touching counts. Adjacent triangles of one mesh always touch,
//! so [`adjacent_pair_intersects`] asks whether they meet *anywhere else*.

use glam::{DVec3, Vec3};
use robust::{Coord, Coord3D, orient2d, orient3d};

type Tri = [Vec3; 3];

#[inline]
fn c3(p: Vec3) -> Coord3D<f64> {
    Coord3D { x: p.x as f64, y: p.y as f64, z: p.z as f64 }
}

/// Sign of the orientation of `d` against the plane of `a, b, c` (-1, 0, 1), exactly.
///
/// The determinant `det[a - d; b - d; c - d]` is first evaluated inline in `f64` and its sign
/// accepted outside Shewchuk's first error bound `(7 + 56 u) u * permanent` (his
/// `o3derrboundA`, written with `u = 2^-53`; we use `f64::EPSILON = 2u` in its place, a
/// bound twice as wide). Only inside the bound does the call go to `robust::orient3d`, which
/// repeats that filter and then runs the adaptive exact stages. Same answer, without the call
/// and conversion for the common, clearly signed case.
#[inline]
pub fn orient(a: Vec3, b: Vec3, c: Vec3, d: Vec3) -> i8 {
    let dd = d.as_dvec3();
    let (ad, bd, cd) = (a.as_dvec3() - dd, b.as_dvec3() - dd, c.as_dvec3() - dd);
    let (m1, m2) = (bd.y * cd.z, bd.z * cd.y);
    let (m3, m4) = (cd.y * ad.z, cd.z * ad.y);
    let (m5, m6) = (ad.y * bd.z, ad.z * bd.y);
    let det = ad.x * (m1 - m2) + bd.x * (m3 - m4) + cd.x * (m5 - m6);
    let perm =
        ad.x.abs() * (m1.abs() + m2.abs()) + bd.x.abs() * (m3.abs() + m4.abs()) + cd.x.abs() * (m5.abs() + m6.abs());
    let bound = (7.0 + 56.0 * f64::EPSILON) * f64::EPSILON * perm;
    if det > bound {
        return 1;
    }
    if det < -bound {
        return -1;
    }
    if let Some(sign) = orient_fixed([a, b, c, d]) {
        return sign;
    }
    let v = orient3d(c3(a), c3(b), c3(c), c3(d));
    (v > 0.0) as i8 - (v < 0.0) as i8
}

/// Bits of the fixed-point grid of [`orient_fixed`]: coordinates below `2^40` grid steps.
const FIXED_BITS: u32 = 40;

/// The exact sign of [`orient`]'s determinant in integer arithmetic, when the twelve `f32`
/// coordinates fit one fixed-point grid: the case the `f64` filter cannot decide is mostly an
/// exactly degenerate one (points of a flat, unmoved part of a mesh exactly coplanar or
/// collinear), where Shewchuk's adaptive stages run to the end, while this takes a few
/// integer products.
///
/// Every normal `f32` is `m 2^k` with an integer `|m| < 2^24`. On the grid `2^kmin` of the
/// smallest `k` each coordinate is the integer `m 2^(k - kmin)`, exactly; when all of them
/// are below `2^40` (at most 40 binades from the lowest set bit of any coordinate to the top
/// bit of the largest), the differences are below `2^41`, each of the three products of three
/// below `2^124`, and the determinant, below `2^126`, is exact in `i128`. Its sign is the
/// sign of the real determinant (the grid scale `2^(3 kmin)` is positive). `None` when the
/// coordinates do not fit, or one is subnormal or not finite: then the adaptive predicate
/// decides.
fn orient_fixed(p: [Vec3; 4]) -> Option<i8> {
    // Per coordinate: odd m and its k (trailing zero bits moved into k), and the grid range:
    // `kmin` the smallest k, `top` the largest `k + bit length of m` (exponent + 1).
    let (mut m, mut k) = ([0i64; 12], [0i32; 12]);
    let (mut kmin, mut top) = (i32::MAX, i32::MIN);
    for (i, x) in p.iter().flat_map(|v| v.to_array()).enumerate() {
        let bits = x.to_bits();
        let mag = bits & 0x7fff_ffff;
        if mag == 0 {
            continue;
        }
        let exp = (mag >> 23) as i32;
        if exp == 0 || exp == 0xff {
            // Subnormal or not finite: left to the adaptive predicate.
            return None;
        }
        let full = ((mag & 0x7f_ffff) | 0x80_0000) as i64;
        let tz = full.trailing_zeros();
        let odd = full >> tz;
        m[i] = if bits >> 31 == 1 { -odd } else { odd };
        k[i] = exp - 150 + tz as i32;
        kmin = kmin.min(k[i]);
        top = top.max(exp - 126);
    }
    if top.saturating_sub(kmin) > FIXED_BITS as i32 {
        return None;
    }
    // Integers m 2^(k - kmin), below 2^FIXED_BITS.
    let mut q = [0i64; 12];
    for i in 0..12 {
        if m[i] != 0 {
            q[i] = m[i] << (k[i] - kmin);
        }
    }
    let d = |i: usize, j: usize| (q[3 * i + j] - q[9 + j]) as i128;
    let (ad, bd, cd) = ([d(0, 0), d(0, 1), d(0, 2)], [d(1, 0), d(1, 1), d(1, 2)], [d(2, 0), d(2, 1), d(2, 2)]);
    let det = ad[0] * (bd[1] * cd[2] - bd[2] * cd[1])
        + bd[0] * (cd[1] * ad[2] - cd[2] * ad[1])
        + cd[0] * (ad[1] * bd[2] - ad[2] * bd[1]);
    Some(det.signum() as i8)
}

/// The plane of a triangle, for fast exact side tests of many points against it.
///
/// `side(x)` is the sign of `n . (x - p)`, `n = (q - p) x (r - p)`, evaluated in `f64` and
/// accepted when it exceeds a forward error bound, `32 u * sum_i P_i |x - p|_i` with `u` the
/// unit roundoff and `P_i` the permanent of the minor that gives `n_i` (the bound covers the
/// rounding of the differences, of the cross product and of the dot product: about `9 u`, so
/// it has a wide margin). The cross product is shared by every point tested against the same
/// triangle, which is most of the work of a self-intersection test.
///
/// Inside the bound (a point within about `1e-15` relative of the plane) the point is taken
/// to be *on* the plane, and the coplanar rules apply. That is the one place the test is not
/// exact, and it is deliberate: flat regions of a mesh put thousands of neighbours exactly or
/// almost in one plane, and Shewchuk's adaptive stages for each of them cost ~50x the filter
/// (measured: 0.9 s against 0.15 s for a 100k-triangle tube). Treating "within rounding of
/// coplanar" as coplanar can only report a fold-over that is flat to rounding as touching.
/// [`orient`] stays available, exact, for callers that need the strict answer.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Plane {
    p: DVec3,
    n: DVec3,
    perm: DVec3,
}

impl Plane {
    /// The plane of triangle `t`, with the permanents that bound the rounding error of
    /// [`Plane::side`].
    pub fn new(t: &Tri) -> Plane {
        let p = t[0].as_dvec3();
        let (e1, e2) = (t[1].as_dvec3() - p, t[2].as_dvec3() - p);
        let (a1, a2) = (e1.abs(), e2.abs());
        let perm = DVec3::new(a1.y * a2.z + a1.z * a2.y, a1.z * a2.x + a1.x * a2.z, a1.x * a2.y + a1.y * a2.x);
        Plane { p, n: e1.cross(e2), perm }
    }

    /// Sign of `x` against the plane: -1, 0 (on it, to rounding) or 1.
    #[inline]
    pub fn side(&self, x: Vec3) -> i8 {
        let w = x.as_dvec3() - self.p;
        let s = self.n.dot(w);
        let bound = 16.0 * f64::EPSILON * self.perm.dot(w.abs());
        (s > bound) as i8 - (s < -bound) as i8
    }
}

/// Whether the triangle has zero area (its vertices are collinear, exactly).
pub fn is_degenerate(t: &Tri) -> bool {
    let a = t[0].as_dvec3();
    // Differences of f32 values are exact in f64 (within the exponent range rigs use), and
    // the products of two such differences are exact as well.
    (t[1].as_dvec3() - a).cross(t[2].as_dvec3() - a) == DVec3::ZERO
}

/// Index of the coordinate to drop when projecting the plane of `t` to 2D.
fn drop_axis(t: &Tri) -> usize {
    let a = t[0].as_dvec3();
    let n = (t[1].as_dvec3() - a).cross(t[2].as_dvec3() - a).abs();
    if n.x >= n.y && n.x >= n.z {
        0
    } else if n.y >= n.z {
        1
    } else {
        2
    }
}

#[inline]
fn proj(p: Vec3, axis: usize) -> Coord<f64> {
    match axis {
        0 => Coord { x: p.y as f64, y: p.z as f64 },
        1 => Coord { x: p.z as f64, y: p.x as f64 },
        _ => Coord { x: p.x as f64, y: p.y as f64 },
    }
}

#[inline]
fn o2(a: Coord<f64>, b: Coord<f64>, c: Coord<f64>) -> i8 {
    let v = orient2d(a, b, c);
    (v > 0.0) as i8 - (v < 0.0) as i8
}

/// Closed 2D segments `ab` and `cd` meet (collinear overlaps included).
fn segments_meet_2d(a: Coord<f64>, b: Coord<f64>, c: Coord<f64>, d: Coord<f64>) -> bool {
    let (d1, d2) = (o2(a, b, c), o2(a, b, d));
    let (d3, d4) = (o2(c, d, a), o2(c, d, b));
    if d1 * d2 < 0 && d3 * d4 < 0 {
        return true;
    }
    let on = |p: Coord<f64>, q: Coord<f64>, r: Coord<f64>| {
        // r on segment pq, given collinear.
        r.x >= p.x.min(q.x) && r.x <= p.x.max(q.x) && r.y >= p.y.min(q.y) && r.y <= p.y.max(q.y)
    };
    (d1 == 0 && on(a, b, c)) || (d2 == 0 && on(a, b, d)) || (d3 == 0 && on(c, d, a)) || (d4 == 0 && on(c, d, b))
}

/// Point `p` in the closed 2D triangle `t` (any winding).
fn point_in_triangle_2d(p: Coord<f64>, t: [Coord<f64>; 3]) -> bool {
    let s = [o2(t[0], t[1], p), o2(t[1], t[2], p), o2(t[2], t[0], p)];
    !(s.contains(&1) && s.contains(&-1))
}

/// Coplanar closed segment against closed triangle, in the triangle's plane.
fn segment_triangle_2d(a: Vec3, b: Vec3, t: &Tri) -> bool {
    let ax = drop_axis(t);
    let tp = t.map(|p| proj(p, ax));
    let (pa, pb) = (proj(a, ax), proj(b, ax));
    point_in_triangle_2d(pa, tp) || (0..3).any(|i| segments_meet_2d(pa, pb, tp[i], tp[(i + 1) % 3]))
}

/// Closed segment `ab` meets closed triangle `t`; `sa`, `sb` are `orient(t, a)`, `orient(t, b)`.
#[inline]
fn segment_triangle_with(a: Vec3, b: Vec3, sa: i8, sb: i8, t: &Tri) -> bool {
    segment_triangle_by(a, b, sa, sb, t, |m| orient(a, b, t[m], t[(m + 1) % 3]))
}

/// [`segment_triangle_with`] with the orientations `orient(a, b, t[m], t[m + 1])` given by
/// `orient_edge(m)` (so that a caller can share them between edge tests).
#[inline]
fn segment_triangle_by(a: Vec3, b: Vec3, sa: i8, sb: i8, t: &Tri, mut orient_edge: impl FnMut(usize) -> i8) -> bool {
    if sa == 0 && sb == 0 {
        return segment_triangle_2d(a, b, t);
    }
    if sa * sb > 0 {
        return false;
    }
    // The line misses the triangle as soon as two of the three signs are opposite.
    let s0 = orient_edge(0);
    let s1 = orient_edge(1);
    if s0 * s1 < 0 {
        return false;
    }
    let s2 = orient_edge(2);
    !(s0 * s2 < 0 || s1 * s2 < 0)
}

/// Coplanar triangles `(v, a, b)` and `(w, c, d)` with `v = w` (up to the weld): whether
/// their closed wedges at `v` share more than the apex. Two convex wedges under 180 degrees
/// do iff a boundary ray of one lies in the other (closed). `ax` is the axis to drop.
fn wedges_overlap(v: Vec3, a: Vec3, b: Vec3, w: Vec3, c: Vec3, d: Vec3, ax: usize) -> bool {
    let (pv, pa, pb) = (proj(v, ax), proj(a, ax), proj(b, ax));
    let (pw, pc, pd) = (proj(w, ax), proj(c, ax), proj(d, ax));
    // Ray from `o` through `r` in the closed wedge (o; p, q).
    let in_wedge = |o: Coord<f64>, p: Coord<f64>, q: Coord<f64>, r: Coord<f64>| {
        let sigma = o2(o, p, q);
        if sigma == 0 {
            return false;
        }
        let same_dir = |u: Coord<f64>| (u.x - o.x) * (r.x - o.x) + (u.y - o.y) * (r.y - o.y) > 0.0;
        let (s1, s2) = (sigma * o2(o, p, r), sigma * o2(o, r, q));
        s1 >= 0 && s2 >= 0 && (s1 != 0 || same_dir(p)) && (s2 != 0 || same_dir(q))
    };
    in_wedge(pv, pa, pb, pc) || in_wedge(pv, pa, pb, pd) || in_wedge(pw, pc, pd, pa) || in_wedge(pw, pc, pd, pb)
}

/// Closed segment `ab` meets closed triangle `t` (with its plane `pl`).
pub fn segment_triangle(a: Vec3, b: Vec3, t: &Tri, pl: &Plane) -> bool {
    segment_triangle_with(a, b, pl.side(a), pl.side(b), t)
}

/// Closed triangles `t1` and `t2` meet. Both must be non-degenerate.
pub fn triangles_intersect(t1: &Tri, t2: &Tri) -> bool {
    triangles_intersect_with(t1, &Plane::new(t1), t2, &Plane::new(t2))
}

/// [`triangles_intersect`] with the triangles' planes given.
///
/// In the general case the edge tests need `orient(e, f)` for an edge `e` of `t1` against an
/// edge `f` of `t2` (edge `ab` of `t1` against triangle `t2`) and `orient(f, e)` (edge of
/// `t2` against `t1`): the same determinant up to an even permutation of its four points, so
/// the same sign. The nine signs are computed at most once each, when first needed.
pub fn triangles_intersect_with(t1: &Tri, pl1: &Plane, t2: &Tri, pl2: &Plane) -> bool {
    let d1 = [pl2.side(t1[0]), pl2.side(t1[1]), pl2.side(t1[2])];
    if d1[0] == d1[1] && d1[1] == d1[2] && d1[0] != 0 {
        return false;
    }
    let d2 = [pl1.side(t2[0]), pl1.side(t2[1]), pl1.side(t2[2])];
    if d2[0] == d2[1] && d2[1] == d2[2] && d2[0] != 0 {
        return false;
    }
    if d1 == [0, 0, 0] {
        let ax = drop_axis(t1);
        let (p1, p2) = (t1.map(|p| proj(p, ax)), t2.map(|p| proj(p, ax)));
        return (0..3).any(|i| (0..3).any(|j| segments_meet_2d(p1[i], p1[(i + 1) % 3], p2[j], p2[(j + 1) % 3])))
            || point_in_triangle_2d(p1[0], p2)
            || point_in_triangle_2d(p2[0], p1);
    }
    // memo[e][f]: orient(t1[e], t1[e + 1], t2[f], t2[f + 1]); 2 = not yet computed.
    let mut memo = [[2i8; 3]; 3];
    let mut edge_pair = |e: usize, f: usize| -> i8 {
        if memo[e][f] == 2 {
            memo[e][f] = orient(t1[e], t1[(e + 1) % 3], t2[f], t2[(f + 1) % 3]);
        }
        memo[e][f]
    };
    (0..3).any(|i| {
        let k = (i + 1) % 3;
        segment_triangle_by(t1[i], t1[k], d1[i], d1[k], t2, |f| edge_pair(i, f))
            || segment_triangle_by(t2[i], t2[k], d2[i], d2[k], t1, |e| edge_pair(e, i))
    })
}

/// For two triangles of one mesh that share `shared` vertices (by welded index), whether
/// they meet anywhere other than the shared vertex or edge. `s1[i]` / `s2[i]` say whether
/// vertex `i` of each is a shared one.
///
/// * One shared vertex `v`, `t1 = (v, a, b)`, `t2 = (v, c, d)`: the intersection is convex
///   and contains `v`; it has another point iff it contains a segment from `v`, whose far end
///   lies on the edge opposite `v` of one of the triangles. So they meet elsewhere iff `ab`
///   meets `t2` or `cd` meets `t1` (these edges do not contain `v`). This counts a pair that
///   touches at a corner but crosses further out, which skipping all adjacent pairs would miss.
/// * A shared edge `uw`, `t1 = (u, w, a)`, `t2 = (u, w, b)`: if the planes differ they meet in
///   the line `uw`, and each triangle meets that line only in the edge, so nothing else. If
///   the triangles are coplanar, they overlap beyond the edge iff `a` and `b` are on the same
///   side of `uw`: the mesh is folded flat onto itself there.
/// * Three shared vertices: the same triangle twice, coincident everywhere: counted.
pub fn adjacent_pair_intersects(t1: &Tri, s1: [bool; 3], t2: &Tri, s2: [bool; 3]) -> bool {
    adjacent_pair_intersects_with(t1, &Plane::new(t1), s1, t2, &Plane::new(t2), s2)
}

/// [`adjacent_pair_intersects`] with the triangles' planes given.
pub fn adjacent_pair_intersects_with(
    t1: &Tri,
    pl1: &Plane,
    s1: [bool; 3],
    t2: &Tri,
    pl2: &Plane,
    s2: [bool; 3],
) -> bool {
    let shared = s1.iter().filter(|s| **s).count();
    match shared {
        0 => triangles_intersect_with(t1, pl1, t2, pl2),
        1 => {
            let i = s1.iter().position(|s| *s).unwrap_or(0);
            let j = s2.iter().position(|s| *s).unwrap_or(0);
            let (a, b) = (t1[(i + 1) % 3], t1[(i + 2) % 3]);
            let (c, d) = (t2[(j + 1) % 3], t2[(j + 2) % 3]);
            let (sa, sb) = (pl2.side(a), pl2.side(b));
            if sa == 0 && sb == 0 {
                // Coplanar: each triangle coincides with its wedge near `v`, so they meet
                // beyond `v` iff the wedges do.
                return wedges_overlap(t1[i], a, b, t2[j], c, d, drop_axis(t1));
            }
            segment_triangle_with(a, b, sa, sb, t2) || segment_triangle(c, d, t1, pl1)
        }
        2 => {
            let i = s1.iter().position(|s| !*s).unwrap_or(0);
            let j = s2.iter().position(|s| !*s).unwrap_or(0);
            let (u, w, a) = (t1[(i + 1) % 3], t1[(i + 2) % 3], t1[i]);
            let b = t2[j];
            if pl1.side(b) != 0 {
                return false;
            }
            let ax = drop_axis(t1);
            let (pu, pw) = (proj(u, ax), proj(w, ax));
            let (sa, sb) = (o2(pu, pw, proj(a, ax)), o2(pu, pw, proj(b, ax)));
            sa != 0 && sa == sb
        }
        _ => true,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn t(a: [f32; 3], b: [f32; 3], c: [f32; 3]) -> Tri {
        [Vec3::from(a), Vec3::from(b), Vec3::from(c)]
    }

    #[test]
    fn crossing_separate_and_touching() {
        let a = t([0.0, 0.0, 0.0], [2.0, 0.0, 0.0], [0.0, 2.0, 0.0]);
        // Pierces a through its interior.
        let b = t([0.5, 0.5, -1.0], [0.5, 0.5, 1.0], [3.0, 3.0, 0.0]);
        assert!(triangles_intersect(&a, &b) && triangles_intersect(&b, &a));
        // Above the plane: disjoint.
        let c = t([0.5, 0.5, 0.1], [0.5, 0.6, 1.0], [0.7, 0.5, 1.0]);
        assert!(!triangles_intersect(&a, &c));
        // Crosses the plane outside the triangle.
        let d = t([3.0, 3.0, -1.0], [3.0, 3.0, 1.0], [4.0, 3.0, 0.0]);
        assert!(!triangles_intersect(&a, &d));
        // Touches a's edge with a vertex exactly: closed sets meet.
        let e = t([1.0, 0.0, 0.0], [1.0, -1.0, 1.0], [1.0, -1.0, -1.0]);
        assert!(triangles_intersect(&a, &e));
    }

    #[test]
    fn plane_filter_never_contradicts_the_exact_predicate() {
        let tri = t([0.1, 0.2, 0.3], [1.7, -0.4, 0.9], [0.3, 1.1, -0.6]);
        let pl = Plane::new(&tri);
        let mut seed = 12345u64;
        for k in 0..2000 {
            seed = seed.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
            let u = ((seed >> 40) as f32 / (1u64 << 24) as f32) * 2.0 - 0.5;
            let v = ((seed >> 16 & 0xffffff) as f32 / (1u64 << 24) as f32) * 2.0 - 0.5;
            // Points on, near and off the plane.
            let on = tri[0] + (tri[1] - tri[0]) * u + (tri[2] - tri[0]) * v;
            let x = on + Vec3::new(0.0, 0.0, [0.0, 1e-7, -1e-7, 0.3][k % 4]);
            // orient3d(p, q, r, x) = -n . (x - p); inside the rounding band the filter says 0.
            let (fast, exact) = (pl.side(x), -orient(tri[0], tri[1], tri[2], x));
            assert!(fast == exact || fast == 0, "{x}: {fast} vs {exact}");
        }
        for p in tri {
            assert_eq!(pl.side(p), 0);
        }
    }

    #[test]
    fn inline_orient_filter_agrees_with_robust() {
        let mut seed = 777u64;
        let mut r = move || {
            seed = seed.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
            (seed >> 40) as f32 / (1u64 << 24) as f32 - 0.5
        };
        for k in 0..3000 {
            let (a, b, c) = (Vec3::new(r(), r(), r()), Vec3::new(r(), r(), r()), Vec3::new(r(), r(), r()));
            // Clearly off the plane, near it, and exactly on it (a vertex or a midpoint-ish
            // combination that f32 may or may not represent exactly).
            let d = match k % 3 {
                0 => Vec3::new(r(), r(), r()),
                1 => a + (b - a) * 0.5 + (c - a) * 0.25,
                _ => [a, b, c][k % 9 / 3],
            };
            let v = orient3d(c3(a), c3(b), c3(c), c3(d));
            let exact = (v > 0.0) as i8 - (v < 0.0) as i8;
            assert_eq!(orient(a, b, c, d), exact, "{a} {b} {c} {d}");
            // The four points in an even order have the same orientation (the edge tests rely on it).
            assert_eq!(orient(c, d, a, b), exact, "swapped pairs: {a} {b} {c} {d}");
        }
    }

    #[test]
    fn fixed_point_orientation_is_exact_on_degenerate_grids() {
        // Points of a coarse grid (exactly coplanar and collinear sets abound) and of a
        // sheared grid, against the adaptive predicate; and coordinates too far apart for the
        // grid fall back (None).
        let mut seed = 4242u64;
        let mut r = move |n: u64| {
            seed = seed.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
            (seed >> 33) % n
        };
        let mut degenerate = 0;
        for k in 0..20000 {
            let scale = [1.0f32, 0.37, 1e-3, 250.0][k % 4];
            let mut g = || {
                let v = Vec3::new(r(5) as f32, r(5) as f32, (r(3) as f32) * 0.5) * scale;
                if k % 8 < 4 { v } else { v + Vec3::new(0.0, 0.0, v.x * 0.25) }
            };
            let (a, b, c, d) = (g(), g(), g(), g());
            let v = orient3d(c3(a), c3(b), c3(c), c3(d));
            let exact = (v > 0.0) as i8 - (v < 0.0) as i8;
            assert_eq!(orient_fixed([a, b, c, d]), Some(exact), "{a} {b} {c} {d}");
            assert_eq!(orient(a, b, c, d), exact);
            degenerate += (exact == 0) as usize;
        }
        assert!(degenerate > 1000, "only {degenerate} degenerate cases");
        let tiny = Vec3::new(1e-30, 0.0, 0.0);
        assert_eq!(orient_fixed([tiny, Vec3::X, Vec3::Y, Vec3::Z]), None);
        assert_eq!(orient_fixed([Vec3::splat(f32::NAN), Vec3::X, Vec3::Y, Vec3::Z]), None);
        // Subnormal coordinates are left to the adaptive predicate; negative ones and zeros
        // share the grid.
        let s = f32::from_bits(3);
        let (a, b, c, d) = (Vec3::new(-s, 0.0, 0.0), Vec3::new(0.0, s, 0.0), Vec3::new(0.0, 0.0, -s), Vec3::ZERO);
        assert_eq!(orient_fixed([a, b, c, d]), None);
        let v = orient3d(c3(a), c3(b), c3(c), c3(d));
        assert_eq!(orient(a, b, c, d), (v > 0.0) as i8 - (v < 0.0) as i8);
        let (a, b, c) = (Vec3::new(-3.0, 0.0, 0.0), Vec3::new(0.0, 0.5, 0.0), Vec3::new(0.0, 0.0, -0.25));
        let v = orient3d(c3(a), c3(b), c3(c), c3(d));
        assert_eq!(orient_fixed([a, b, c, d]), Some((v > 0.0) as i8 - (v < 0.0) as i8));
        assert_ne!(orient_fixed([a, b, c, d]), Some(0));
    }

    #[test]
    fn coplanar_cases() {
        let a = t([0.0, 0.0, 0.0], [2.0, 0.0, 0.0], [0.0, 2.0, 0.0]);
        let overlapping = t([0.5, 0.5, 0.0], [3.0, 0.5, 0.0], [0.5, 3.0, 0.0]);
        let inside = t([0.1, 0.1, 0.0], [0.3, 0.1, 0.0], [0.1, 0.3, 0.0]);
        let apart = t([3.0, 3.0, 0.0], [4.0, 3.0, 0.0], [3.0, 4.0, 0.0]);
        assert!(triangles_intersect(&a, &overlapping));
        assert!(triangles_intersect(&a, &inside) && triangles_intersect(&inside, &a));
        assert!(!triangles_intersect(&a, &apart));
    }

    #[test]
    fn adjacency_rules() {
        let v = [0.0, 0.0, 0.0];
        let t1 = t(v, [1.0, 0.0, 0.0], [0.0, 1.0, 0.0]);
        // Shares v, bends away: only the corner touches.
        let t2 = t(v, [0.0, 0.0, 1.0], [-1.0, 0.0, 1.0]);
        assert!(!adjacent_pair_intersects(&t1, [true, false, false], &t2, [true, false, false]));
        // Shares v and passes through t1 further out.
        let t3 = t(v, [0.5, 0.5, -1.0], [0.5, 0.5, 1.0]);
        assert!(adjacent_pair_intersects(&t1, [true, false, false], &t3, [true, false, false]));
        // Shares an edge: a hinge is fine, a flat fold-over is not.
        let hinge = t([1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [1.0, 1.0, 0.5]);
        let s = [false, true, true];
        assert!(!adjacent_pair_intersects(&t1, s, &hinge, [true, true, false]));
        let folded = t([1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.2, 0.2, 0.0]);
        assert!(adjacent_pair_intersects(&t1, s, &folded, [true, true, false]));
        // Coplanar neighbours around a shared corner: side by side, or overlapping.
        let beside = t(v, [-1.0, 0.5, 0.0], [-1.0, -0.5, 0.0]);
        assert!(!adjacent_pair_intersects(&t1, [true, false, false], &beside, [true, false, false]));
        let over = t(v, [1.0, 1.0, 0.0], [-1.0, 1.0, 0.0]);
        assert!(adjacent_pair_intersects(&t1, [true, false, false], &over, [true, false, false]));
        let unfolded = t([1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [1.0, 1.0, 0.0]);
        assert!(!adjacent_pair_intersects(&t1, s, &unfolded, [true, true, false]));
        assert!(is_degenerate(&t([0.0; 3], [1.0, 1.0, 1.0], [2.0, 2.0, 2.0])));
    }
}
