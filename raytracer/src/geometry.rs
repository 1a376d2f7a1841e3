//! Small geometric helpers: orthonormal frames and self-intersection-free ray origins.

use glam::{Vec3, Vec3A};
use obvhs::ray::Ray;

/// An orthonormal basis `(t, b, n)` around a unit vector `n`.
#[derive(Debug, Clone, Copy)]
pub(crate) struct Frame {
    pub(crate) t: Vec3,
    pub(crate) b: Vec3,
    pub(crate) n: Vec3,
}

impl Frame {
    /// Branchless orthonormal basis of Duff et al. 2017, "Building an Orthonormal Basis,
    /// Revisited" (JCGT 6(1)), as used by pbrt-v4 `CoordinateSystem` (§3.3.3). `n` must be
    /// unit length.
    pub(crate) fn from_normal(n: Vec3) -> Self {
        let sign = 1.0f32.copysign(n.z);
        let a = -1.0 / (sign + n.z);
        let b = n.x * n.y * a;
        let t = Vec3::new(1.0 + sign * n.x * n.x * a, sign * b, -sign * n.x);
        let bb = Vec3::new(b, sign + n.y * n.y * a, -n.y);
        Self { t, b: bb, n }
    }

    /// Local coordinates (z along `n`) to world.
    pub(crate) fn to_world(self, v: Vec3) -> Vec3 {
        v.x * self.t + v.y * self.b + v.z * self.n
    }
}

/// Moves `p`, a point on a surface with unit geometric normal `n` (pointing to the side the
/// new ray leaves from), off the surface so a ray starting there cannot hit the surface it
/// starts on.
///
/// This is Wächter & Binder 2019, "A Fast and Robust Method for Avoiding Self-Intersection"
/// (Ray Tracing Gems, ch. 6): the offset is applied in integer ULPs of each coordinate,
/// `int_scale * n` ULPs, so it scales with the floating-point spacing at `p` (which is what
/// bounds the intersection-point error), with a small fixed `float_scale * n` offset near the
/// origin where ULPs become denormal-small. The constants are the chapter's.
pub(crate) fn offset_ray_origin(p: Vec3, n: Vec3) -> Vec3 {
    const ORIGIN: f32 = 1.0 / 32.0;
    const FLOAT_SCALE: f32 = 1.0 / 65536.0;
    const INT_SCALE: f32 = 256.0;
    let offset_axis = |p: f32, n: f32| -> f32 {
        if p.abs() < ORIGIN {
            return p + FLOAT_SCALE * n;
        }
        let of_i = (INT_SCALE * n) as i32;
        // Moving the bit pattern away from zero grows |p|; toward zero shrinks it. The sign of
        // p decides which direction in bit space is "along n".
        let bits = p.to_bits() as i32;
        let moved = if p < 0.0 { bits.wrapping_sub(of_i) } else { bits.wrapping_add(of_i) };
        f32::from_bits(moved as u32)
    };
    Vec3::new(offset_axis(p.x, n.x), offset_axis(p.y, n.y), offset_axis(p.z, n.z))
}

/// An obvhs ray from `origin` along unit `dir`, over `(0, tmax]`.
///
/// Built field by field, not with `Ray::new`: that computes `inv_direction` (three
/// divisions), which only obvhs' own box tests read. Ours (`accel::wide_traverse`) invert the
/// direction themselves, with their own clamping, so the field stays NaN, and anything that
/// read it would fail loudly. `perf` put `Ray::new` at 6 % of the path loop.
pub(crate) fn make_ray(origin: Vec3, dir: Vec3, tmax: f32) -> Ray {
    Ray { origin: Vec3A::from(origin), direction: Vec3A::from(dir), inv_direction: Vec3A::NAN, tmin: 0.0, tmax }
}

#[cfg(test)]
mod tests;
