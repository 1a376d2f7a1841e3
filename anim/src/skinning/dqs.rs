//! Dual quaternion skinning (DQS).
//!
//! Kavan, Collins, Žára & O'Sullivan, "Geometric Skinning with Approximate Dual Quaternion
//! Blending", ACM TOG 27(4):105, 2008 (and the I3D 2007 paper "Skinning with Dual
//! Quaternions"). A rigid transform `x -> R x + t` is the unit dual quaternion
//! `q = q_r + eps q_d` with `q_d = 1/2 (0, t) q_r`. Dual quaternion linear blending (DLB,
//! §3 of the 2008 paper) is `b = sum_i w_i q_i`, normalised by the norm of its real part:
//! `c_0 = b_0 / |b_0|`, `c_e = b_e / |b_0|`. The blended transform is applied as in the
//! paper's Algorithm 1: `x' = c_0 x c_0* + 2 (w_0 v_e - w_e v_0 + v_0 x v_e)` with
//! `c_0 = (w_0, v_0)` and `c_e = (w_e, v_e)`; that formula also projects the
//! not-quite-unit result back onto rigid transforms.
//!
//! * **Antipodality** (§3.4 of the 2008 paper): `q` and `-q` are the same rotation, but
//!   blending them cancels. Every influence's quaternion is sign-aligned to a pivot, the
//!   vertex's heaviest influence: `w_i` is negated when `q_i . q_pivot < 0`.
//! * **Scale and shear** (the 2008 paper's §4, "two-phase skinning"): a dual quaternion holds
//!   only rotation and translation. Each skinning matrix `M_j = [A_j | t_j]` is split by the
//!   polar decomposition `A_j = Q_j P_j` (Shoemake & Duff, "Matrix Animation and Polar
//!   Decomposition", GI 1992) into a rotation `Q_j` and a symmetric stretch `P_j` acting in
//!   bind space first. The stretches are blended linearly, `P = sum_i w_i P_i`, applied to the
//!   bind-space vertex, and the rigid parts `(Q_j, t_j)` are blended with DLB:
//!   `x' = DLB(w; q)(P x)`. For one influence this reproduces `M_j` exactly.
//! * **Normals**: `n' = c_0 (P^-1 n) c_0*` (the inverse transpose of `Q P` is `Q P^-1`, `P`
//!   symmetric), renormalised. Without scale `P = I` and normals are just rotated.

use glam::{BVec3A, DAffine3, DMat3, DQuat, Mat3A, Vec3A, Vec3Swizzles, Vec4};

/// One joint's skinning transform as a dual quaternion (`x, y, z, w` order) plus the stretch
/// applied before it (identity for rigid joints).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct JointDq {
    /// Real part: the rotation as a unit quaternion.
    pub real: Vec4,
    /// Dual part `0.5 * (t, 0) * real`, which carries the translation `t`.
    pub dual: Vec4,
    /// Scale and shear applied before the rigid transform (two-phase skinning); identity for rigid
    /// joints.
    pub stretch: Mat3A,
}

/// Polar decomposition `A = Q P` by Higham's scaled Newton iteration
/// `Q <- (g Q + Q^-T / g) / 2`, `g = (|Q^-1|_F / |Q|_F)^(1/2)` (Higham, "Computing the polar
/// decomposition with applications", SIAM J. Sci. Stat. Comput. 7(4), 1986). A reflection
/// (`det A < 0`) cannot be a quaternion: then `-Q` (a rotation) and `-P` are returned.
/// `None` for a singular matrix.
pub fn polar_decomposition(a: DMat3) -> Option<(DMat3, DMat3)> {
    let det = a.determinant();
    if !det.is_finite() || det.abs() < 1e-300 {
        return None;
    }
    let mut q = a;
    for _ in 0..32 {
        let inv_t = q.inverse().transpose();
        let g = (frob(&inv_t) / frob(&q)).sqrt();
        let next = (q * g + inv_t * (1.0 / g)) * 0.5;
        let delta = frob(&(next - q));
        q = next;
        if delta < 1e-14 {
            break;
        }
    }
    let mut p = q.transpose() * a;
    // Symmetrise away rounding.
    p = (p + p.transpose()) * 0.5;
    if q.determinant() < 0.0 {
        q = -q;
        p = -p;
    }
    Some((q, p))
}

fn frob(m: &DMat3) -> f64 {
    (m.x_axis.length_squared() + m.y_axis.length_squared() + m.z_axis.length_squared()).sqrt()
}

impl JointDq {
    /// The dual quaternion and stretch of a skinning matrix; `None` if it is singular.
    pub fn from_affine(m: &DAffine3) -> Option<JointDq> {
        let (q, p) = polar_decomposition(m.matrix3)?;
        let rot = DQuat::from_mat3(&q).normalize();
        let t = DQuat::from_xyzw(m.translation.x, m.translation.y, m.translation.z, 0.0);
        let dual = (t * rot) * 0.5;
        let stretch = Mat3A::from_cols_array(&p.to_cols_array().map(|x| x as f32));
        Some(JointDq { real: Vec4::from(rot.as_quat()), dual: Vec4::from(dual.as_quat()), stretch })
    }

    /// Whether the stretch is the identity to within `tol` per entry.
    pub fn is_rigid(&self, tol: f32) -> bool {
        (self.stretch - Mat3A::IDENTITY).to_cols_array().iter().all(|x| x.abs() <= tol)
    }
}

/// The DLB-blended transform of one vertex, ready to apply. The blend is kept unnormalised
/// (`b = sum_i w_i q_i`): both parts of the normalised `c = b / |b_0|` enter the transform
/// bilinearly, so the division by `|b_0|^2` is folded into the rotation matrix and the
/// translation (see [`Blended::rigid`]) and no square root is taken.
#[derive(Debug, Clone, Copy)]
pub struct Blended {
    real: Vec4,
    dual: Vec4,
    stretch: Option<Mat3A>,
}

/// Which pairs of joints have quaternions in opposite hemispheres (`q_j . q_p < 0`): the
/// antipodal alignment of [`blend_aligned`] for every pivot `p`, computed once per frame
/// (`J^2` dot products for `J` joints) instead of once per influence of every vertex. Bit
/// `j` of row `p` is set when influence `j` is negated against pivot `p`.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Antipodes {
    words: usize,
    bits: Vec<u64>,
}

impl Antipodes {
    /// The table of a palette.
    pub fn new(palette: &[JointDq]) -> Antipodes {
        let words = palette.len().div_ceil(64);
        let mut bits = vec![0u64; words * palette.len()];
        for (p, pivot) in palette.iter().enumerate() {
            for (j, joint) in palette.iter().enumerate() {
                // The same expression as the per-vertex test, so the same answer.
                if joint.real.dot(pivot.real) < 0.0 {
                    bits[p * words + j / 64] |= 1 << (j % 64);
                }
            }
        }
        Antipodes { words, bits }
    }

    #[inline]
    fn flipped(&self, pivot: usize, j: usize) -> bool {
        (self.bits[pivot * self.words + j / 64] >> (j % 64)) & 1 != 0
    }
}

/// Blends the influences `(slot, weight)` of one vertex; the pivot is the heaviest one.
/// `with_stretch` blends the stretches too (only needed when some joint is not rigid).
#[inline]
pub fn blend(palette: &[JointDq], slots: &[u16], weights: &[f32], with_stretch: bool) -> Blended {
    blend_aligned(palette, None, slots, weights, with_stretch)
}

/// [`blend`], with the antipodal alignment looked up in `antipodes` (the palette's table)
/// when given, computed per influence otherwise: the same result either way.
#[inline]
pub fn blend_aligned(
    palette: &[JointDq],
    antipodes: Option<&Antipodes>,
    slots: &[u16],
    weights: &[f32],
    with_stretch: bool,
) -> Blended {
    let mut pivot = 0;
    for i in 1..weights.len() {
        if weights[i] > weights[pivot] {
            pivot = i;
        }
    }
    let Some(&pivot_slot) = slots.get(pivot) else {
        return Blended { real: Vec4::new(0.0, 0.0, 0.0, 1.0), dual: Vec4::ZERO, stretch: None };
    };
    let q_pivot = palette[pivot_slot as usize].real;
    let mut real = Vec4::ZERO;
    let mut dual = Vec4::ZERO;
    let mut stretch = Mat3A::ZERO;
    for (&s, &w) in slots.iter().zip(weights) {
        let j = &palette[s as usize];
        let flip = match antipodes {
            Some(a) => a.flipped(pivot_slot as usize, s as usize),
            None => j.real.dot(q_pivot) < 0.0,
        };
        let ws = if flip { -w } else { w };
        real += j.real * ws;
        dual += j.dual * ws;
        if with_stretch {
            stretch += j.stretch * w;
        }
    }
    Blended { real, dual, stretch: with_stretch.then_some(stretch) }
}

/// `n.normalize_or_zero()` without a branch: `n / |n|`, or zero when `1 / |n|` is not a
/// finite positive number.
#[inline]
fn unit(n: Vec3A) -> Vec3A {
    let inv = n.length_recip();
    Vec3A::select(BVec3A::splat(inv.is_finite() && inv > 0.0), n * inv, Vec3A::ZERO)
}

impl Blended {
    /// The blended rigid transform `x -> R x + t` as `R = M / N`, `t = u / N`: returns
    /// `(M, u, 1 / N)`.
    ///
    /// With `b_0 = (v_0, w_0)`, `b_e = (v_e, w_e)` and `N = |b_0|^2`, the normalised
    /// `c = b / sqrt(N)` gives `c_0 x c_0* = (b_0 x b_0*) / N`: `M` is the rotation matrix of
    /// the unnormalised quaternion (`w^2 + x^2 - y^2 - z^2`, `2 (x y + w z)`, ...), and
    /// `u = 2 (w_0 v_e - w_e v_0 + v_0 x v_e)`, the paper's Algorithm 1 translation times `N`.
    /// Dividing last lets the one division run alongside building `M`. With every
    /// quaternion aligned to the pivot, `b_0 . q_pivot >= w_pivot > 0`, so `N > 0` for
    /// positive weights; a vertex without weight (`N = 0`) stays where it is.
    #[inline]
    fn rigid(&self) -> (Mat3A, Vec3A, f32) {
        let q = self.real;
        let n = q.length_squared();
        if n <= 0.0 {
            return (Mat3A::IDENTITY, Vec3A::ZERO, 1.0);
        }
        let inv = 1.0 / n;
        // M = (w^2 - |v|^2) I + 2 v v^T + 2 w [v]x, column k = c e_k + 2 v_k v + 2 w (v x e_k).
        let (v, w) = (Vec3A::from_vec4(q), q.w);
        let (v2, w2) = (v + v, w + w);
        let c = w * w - v.length_squared();
        let m = Mat3A::from_cols(
            v * v2.x + Vec3A::new(0.0, 1.0, -1.0) * v.xzy() * w2 + Vec3A::new(c, 0.0, 0.0),
            v * v2.y + Vec3A::new(-1.0, 0.0, 1.0) * v.zyx() * w2 + Vec3A::new(0.0, c, 0.0),
            v * v2.z + Vec3A::new(1.0, -1.0, 0.0) * v.yxz() * w2 + Vec3A::new(0.0, 0.0, c),
        );
        let ve = Vec3A::from_vec4(self.dual);
        let u = (ve * w - v * self.dual.w + v.cross(ve)) * 2.0;
        (m, u, inv)
    }

    /// The transformed point and normal (unit length, zero if degenerate): the stretch (when
    /// blended), then the blended rigid transform; normals by `R P^-1`.
    ///
    /// Without a stretch the normal is only rotated, which keeps its length: the input normal
    /// is normalised before the rotation, not the rotated one after it, so the square root and
    /// division do not wait for the blend (they overlap it). `R` is a rotation to `f32`
    /// rounding, so the result is unit length to about `1e-7`.
    #[inline]
    pub fn transform(&self, p: Vec3A, n: Vec3A, with_normal: bool) -> (Vec3A, Vec3A) {
        let (m, u, inv) = self.rigid();
        match &self.stretch {
            Some(s) => {
                let n = if with_normal { m.mul_vec3a(s.inverse().mul_vec3a(n)).normalize_or_zero() } else { n };
                ((m.mul_vec3a(s.mul_vec3a(p)) + u) * inv, n)
            }
            None => {
                let n = if with_normal { m.mul_vec3a(unit(n)) * inv } else { Vec3A::ZERO };
                ((m.mul_vec3a(p) + u) * inv, n)
            }
        }
    }

    /// The transformed point: stretch (when blended), then the blended rigid transform.
    #[inline]
    pub fn point(&self, p: Vec3A) -> Vec3A {
        self.transform(p, Vec3A::ZERO, false).0
    }

    /// The transformed normal, unit length (zero if degenerate).
    #[inline]
    pub fn normal(&self, n: Vec3A) -> Vec3A {
        self.transform(Vec3A::ZERO, n, true).1
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use glam::{DVec3, Vec3};

    fn dq(m: DAffine3) -> JointDq {
        JointDq::from_affine(&m).unwrap()
    }

    #[test]
    fn single_influence_reproduces_the_matrix_with_scale() {
        let m = DAffine3::from_scale_rotation_translation(
            DVec3::new(1.5, 0.5, 2.0),
            DQuat::from_euler(glam::EulerRot::XYZ, 0.3, -1.1, 2.0),
            DVec3::new(1.0, -2.0, 0.5),
        );
        let j = dq(m);
        assert!(!j.is_rigid(1e-5));
        let b = blend(&[j], &[0], &[1.0], true);
        let p = Vec3::new(0.3, -0.7, 1.2);
        let want = m.transform_point3(p.as_dvec3()).as_vec3();
        assert!((Vec3::from(b.point(p.into())) - want).length() < 1e-5);
        let n = Vec3A::new(0.0, 0.6, 0.8);
        let want_n = (m.matrix3.inverse().transpose() * n.as_dvec3()).normalize().as_vec3();
        assert!((Vec3::from(b.normal(n)) - want_n).length() < 1e-5);
    }

    #[test]
    fn polar_decomposition_of_a_reflection() {
        let a = DMat3::from_diagonal(DVec3::new(-2.0, 1.0, 1.0));
        let (q, p) = polar_decomposition(a).unwrap();
        assert!((q.determinant() - 1.0).abs() < 1e-12);
        assert!((q * p - a).to_cols_array().iter().all(|x| x.abs() < 1e-12));
        assert!(polar_decomposition(DMat3::ZERO).is_none());
    }

    #[test]
    fn antipodal_quaternions_blend_as_the_same_rotation() {
        let m = DAffine3::from_rotation_translation(DQuat::from_rotation_z(1.0), DVec3::new(0.0, 1.0, 0.0));
        let a = dq(m);
        let b = JointDq { real: -a.real, dual: -a.dual, ..a };
        let blended = blend(&[a, b], &[0, 1], &[0.5, 0.5], false);
        let p = Vec3A::new(1.0, 2.0, 3.0);
        let want = m.transform_point3(DVec3::new(1.0, 2.0, 3.0)).as_vec3();
        assert!((Vec3::from(blended.point(p)) - want).length() < 1e-5);
        // Without the alignment the real parts would cancel to zero.
        assert!((a.real + b.real).length() < 1e-7);
    }

    #[test]
    fn table_alignment_and_deferred_division_match_the_f64_blend() {
        // Joints with rotations all around (some beyond 180 degrees from others, and some
        // stored negated), blended with four influences: the table's alignment gives the
        // per-influence test's result bit for bit, and the transform matches a normalised
        // dual quaternion blend evaluated in f64.
        let mut seed = 99u64;
        let mut r = move || {
            seed = seed.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
            (seed >> 40) as f64 / (1u64 << 24) as f64
        };
        let palette: Vec<JointDq> = (0..70)
            .map(|k| {
                let axis = DVec3::new(r() - 0.5, r() - 0.5, r() - 0.5).normalize();
                let m = DAffine3::from_rotation_translation(
                    DQuat::from_axis_angle(axis, r() * 6.0),
                    DVec3::new(r(), r(), r()) * 2.0,
                );
                let j = dq(m);
                if k % 3 == 0 { JointDq { real: -j.real, dual: -j.dual, ..j } } else { j }
            })
            .collect();
        let table = Antipodes::new(&palette);
        for _ in 0..500 {
            let slots: Vec<u16> = (0..4).map(|_| (r() * 70.0) as u16 % 70).collect();
            let raw: Vec<f32> = (0..4).map(|_| r() as f32 + 0.01).collect();
            let sum: f32 = raw.iter().sum();
            let weights: Vec<f32> = raw.iter().map(|w| w / sum).collect();
            let (p, n) = (Vec3A::new(0.3, -1.2, 0.8), Vec3A::new(0.0, 0.6, 0.8));
            let with = blend_aligned(&palette, Some(&table), &slots, &weights, false).transform(p, n, true);
            let without = blend(&palette, &slots, &weights, false).transform(p, n, true);
            assert_eq!(with, without);
            // The reference: align to the heaviest, blend in f64, normalise, apply.
            let pivot = (0..4).fold(0, |b, i| if weights[i] > weights[b] { i } else { b });
            let q = |v: Vec4| DQuat::from_xyzw(v.x as f64, v.y as f64, v.z as f64, v.w as f64);
            let (mut real, mut dual) = (DQuat::from_xyzw(0.0, 0.0, 0.0, 0.0), DQuat::from_xyzw(0.0, 0.0, 0.0, 0.0));
            for (&s, &w) in slots.iter().zip(&weights) {
                let j = &palette[s as usize];
                let sign = if j.real.dot(palette[slots[pivot] as usize].real) < 0.0 { -1.0 } else { 1.0 };
                real += q(j.real) * (w as f64 * sign);
                dual += q(j.dual) * (w as f64 * sign);
            }
            let len = real.length();
            let (real, dual) = (real * (1.0 / len), dual * (1.0 / len));
            let t = (dual * 2.0) * real.conjugate();
            let want_p = real * p.as_dvec3() + DVec3::new(t.x, t.y, t.z);
            let want_n = real * n.as_dvec3();
            assert!((with.0.as_dvec3() - want_p).length() < 1e-5, "{} vs {want_p}", with.0);
            assert!((with.1.as_dvec3() - want_n).length() < 1e-5, "{} vs {want_n}", with.1);
            assert!((with.1.length() - 1.0).abs() < 1e-6);
        }
    }

    #[test]
    fn half_blend_of_two_rotations_is_the_halfway_rotation() {
        // Joints rotating 0 and 90 degrees about z through the origin: DLB gives 45 degrees
        // and keeps the radius (LBS would shrink it to cos 45).
        let a = dq(DAffine3::IDENTITY);
        let b = dq(DAffine3::from_quat(DQuat::from_rotation_z(std::f64::consts::FRAC_PI_2)));
        let p = blend(&[a, b], &[0, 1], &[0.5, 0.5], false).point(Vec3A::X);
        let h = std::f32::consts::FRAC_1_SQRT_2;
        assert!((Vec3::from(p) - Vec3::new(h, h, 0.0)).length() < 1e-6);
    }
}
