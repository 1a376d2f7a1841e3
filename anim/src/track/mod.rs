//! Keyed tracks and their interpolation, exactly as glTF 2.0 defines it (Specification,
//! Appendix C "Interpolation"): STEP, LINEAR (rotations by shortest-path slerp) and
//! CUBICSPLINE (Hermite with in/out tangents scaled by the key interval). Outside the key
//! range the first or last value is held.
//!
//! The JSON keyframe clips reuse these tracks: their `smooth` interpolation is a cubic
//! Hermite spline whose tangents are computed Catmull-Rom style at load time.

use glam::{DQuat, DVec3};

pub mod keys;

/// How values between keys are computed.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Interpolation {
    /// Hold the earlier key's value until the next key (glTF STEP).
    Step,
    /// Linear interpolation; rotations by shortest-path slerp (glTF LINEAR).
    Linear,
    /// Cubic Hermite; the track carries an in- and an out-tangent per key.
    CubicSpline,
}

/// A value type that can be interpolated.
pub trait Animatable: Copy {
    /// The value a fraction `t` in [0, 1] of the way from `a` to `b`.
    fn interpolate(a: Self, b: Self, t: f64) -> Self;
    /// Whether every component is finite (no NaN or infinity).
    fn is_finite(&self) -> bool;
    /// Hermite basis combination `h00*a + h10*m0 + h01*b + h11*m1` (tangents pre-scaled).
    fn hermite(a: Self, m0: Self, b: Self, m1: Self, h: [f64; 4]) -> Self;
}

impl Animatable for f64 {
    fn interpolate(a: f64, b: f64, t: f64) -> f64 {
        a + (b - a) * t
    }
    fn is_finite(&self) -> bool {
        f64::is_finite(*self)
    }
    fn hermite(a: f64, m0: f64, b: f64, m1: f64, h: [f64; 4]) -> f64 {
        h[0] * a + h[1] * m0 + h[2] * b + h[3] * m1
    }
}

impl Animatable for DVec3 {
    fn interpolate(a: DVec3, b: DVec3, t: f64) -> DVec3 {
        a + (b - a) * t
    }
    fn is_finite(&self) -> bool {
        DVec3::is_finite(*self)
    }
    fn hermite(a: DVec3, m0: DVec3, b: DVec3, m1: DVec3, h: [f64; 4]) -> DVec3 {
        a * h[0] + m0 * h[1] + b * h[2] + m1 * h[3]
    }
}

impl Animatable for DQuat {
    /// Shortest-path slerp, exactly the glTF formula (Appendix C, "Spherical linear
    /// interpolation"): `a = acos(|v_k . v_k+1|)`, `s = sign(v_k . v_k+1)`,
    /// `v = sin(a (1 - t)) / sin(a) v_k + s sin(a t) / sin(a) v_k+1`; when the two rotations
    /// are nearly equal (sin(a) ~ 0) it falls back to linear interpolation, as the spec allows.
    /// The result is not renormalised: for unit keys it is unit already, and keys that are
    /// only nearly unit (SimpleSkin's `0.707, 0.707`) are used as stored, as three.js does.
    fn interpolate(a: DQuat, b: DQuat, t: f64) -> DQuat {
        let d = a.dot(b);
        let (b, d) = if d < 0.0 { (-b, -d) } else { (b, d) };
        if d > 1.0 - 1e-12 {
            return a * (1.0 - t) + b * t;
        }
        let angle = d.clamp(-1.0, 1.0).acos();
        let s = angle.sin();
        let wa = ((1.0 - t) * angle).sin() / s;
        let wb = (t * angle).sin() / s;
        a * wa + b * wb
    }
    fn is_finite(&self) -> bool {
        DQuat::is_finite(*self)
    }
    /// Component-wise Hermite, then normalised, as the glTF spec requires for rotations.
    fn hermite(a: DQuat, m0: DQuat, b: DQuat, m1: DQuat, h: [f64; 4]) -> DQuat {
        let v = glam::DVec4::from(a) * h[0]
            + glam::DVec4::from(m0) * h[1]
            + glam::DVec4::from(b) * h[2]
            + glam::DVec4::from(m1) * h[3];
        DQuat::from_vec4(v).normalize()
    }
}

/// Keys of one animated value. Built only by [`Track::new`], which checks the invariants
/// sampling relies on, so a track that exists can be sampled without a check.
#[derive(Debug, Clone, PartialEq)]
pub struct Track<T> {
    /// Strictly increasing key times, seconds.
    times: Vec<f64>,
    values: Vec<T>,
    /// For `CubicSpline`: per key (in-tangent a_k, out-tangent b_k), in value units per second.
    tangents: Vec<(T, T)>,
    interpolation: Interpolation,
}

impl<T: Animatable> Track<T> {
    /// A track from its keys: at least one, finite, times strictly increasing, and one
    /// tangent pair per key for `CubicSpline` (`tangents` is ignored otherwise). Returns the
    /// reason when they are not.
    pub fn new(
        times: Vec<f64>,
        values: Vec<T>,
        tangents: Vec<(T, T)>,
        interpolation: Interpolation,
    ) -> Result<Track<T>, crate::Error> {
        let track = Track { times, values, tangents, interpolation };
        track.validate()?;
        Ok(track)
    }

    /// The key times, seconds.
    pub fn times(&self) -> &[f64] {
        &self.times
    }

    /// The key values.
    pub fn values(&self) -> &[T] {
        &self.values
    }

    /// The same keys with each value replaced by `f(key index, value)`, checked again.
    pub fn map_values<E: From<crate::Error>>(self, mut f: impl FnMut(usize, T) -> Result<T, E>) -> Result<Track<T>, E> {
        let values = self.values.into_iter().enumerate().map(|(k, v)| f(k, v)).collect::<Result<Vec<T>, E>>()?;
        Ok(Track::new(self.times, values, self.tangents, self.interpolation)?)
    }

    /// Checks the invariants; returns a reason on failure.
    fn validate(&self) -> Result<(), crate::Error> {
        if self.times.is_empty() {
            return Err(crate::Error::new("has no keys"));
        }
        if self.values.len() != self.times.len() {
            return Err(crate::Error::new(format!("has {} times but {} values", self.times.len(), self.values.len())));
        }
        if self.interpolation == Interpolation::CubicSpline && self.tangents.len() != self.times.len() {
            return Err(crate::Error::new(format!(
                "is CUBICSPLINE with {} keys but {} tangent pairs",
                self.times.len(),
                self.tangents.len()
            )));
        }
        for (i, w) in self.times.windows(2).enumerate() {
            // Written so that a NaN time fails too.
            if w[1].partial_cmp(&w[0]) != Some(std::cmp::Ordering::Greater) {
                return Err(crate::Error::new(format!(
                    "key times must increase strictly, but key {} ({}) is not after key {} ({})",
                    i + 1,
                    w[1],
                    i,
                    w[0]
                )));
            }
        }
        if let Some(t) = self.times.iter().find(|t| !t.is_finite()) {
            return Err(crate::Error::new(format!("has a non-finite key time {t}")));
        }
        if let Some(k) = self.values.iter().position(|v| !v.is_finite()) {
            return Err(crate::Error::new(format!("key {k} has a non-finite value")));
        }
        if let Some(k) = self.tangents.iter().position(|(a, b)| !a.is_finite() || !b.is_finite()) {
            return Err(crate::Error::new(format!("key {k} has a non-finite tangent")));
        }
        Ok(())
    }

    /// How values between keys are computed.
    pub fn interpolation(&self) -> Interpolation {
        self.interpolation
    }

    /// Time of the first key, in seconds.
    pub fn start(&self) -> f64 {
        self.times[0]
    }

    /// Time of the last key, in seconds.
    pub fn end(&self) -> f64 {
        self.times[self.times.len() - 1]
    }

    /// The value at `time`, held constant outside the key range.
    pub fn sample(&self, time: f64) -> T {
        let n = self.times.len();
        if n == 1 || time <= self.times[0] {
            return self.values[0];
        }
        if time >= self.times[n - 1] {
            return self.values[n - 1];
        }
        // Index k with times[k] <= time < times[k+1].
        let k = self.times.partition_point(|&t| t <= time) - 1;
        let (t0, t1) = (self.times[k], self.times[k + 1]);
        let td = t1 - t0;
        let u = (time - t0) / td;
        match self.interpolation {
            Interpolation::Step => self.values[k],
            Interpolation::Linear => T::interpolate(self.values[k], self.values[k + 1], u),
            Interpolation::CubicSpline => {
                let (u2, u3) = (u * u, u * u * u);
                // v(u) = (2u^3-3u^2+1) v_k + td (u^3-2u^2+u) b_k + (-2u^3+3u^2) v_k+1 + td (u^3-u^2) a_k+1
                let h = [2.0 * u3 - 3.0 * u2 + 1.0, td * (u3 - 2.0 * u2 + u), -2.0 * u3 + 3.0 * u2, td * (u3 - u2)];
                T::hermite(self.values[k], self.tangents[k].1, self.values[k + 1], self.tangents[k + 1].0, h)
            }
        }
    }
}

/// Catmull-Rom tangents (finite differences over the neighbouring keys, one-sided at the
/// ends) for a smooth curve through scalar keys. Used by JSON keyframe clips.
pub fn catmull_rom_tangents(times: &[f64], values: &[f64]) -> Vec<(f64, f64)> {
    let n = times.len();
    (0..n)
        .map(|i| {
            let m = if n < 2 {
                0.0
            } else if i == 0 {
                (values[1] - values[0]) / (times[1] - times[0])
            } else if i == n - 1 {
                (values[n - 1] - values[n - 2]) / (times[n - 1] - times[n - 2])
            } else {
                (values[i + 1] - values[i - 1]) / (times[i + 1] - times[i - 1])
            };
            (m, m)
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    fn scalar(interpolation: Interpolation) -> Track<f64> {
        Track {
            times: vec![1.0, 2.0, 4.0],
            values: vec![0.0, 10.0, 0.0],
            tangents: vec![(0.0, 0.0), (5.0, -5.0), (0.0, 0.0)],
            interpolation,
        }
    }

    #[test]
    fn holds_values_outside_the_range_and_hits_keys_exactly() {
        for interp in [Interpolation::Step, Interpolation::Linear, Interpolation::CubicSpline] {
            let t = scalar(interp);
            assert_eq!(t.sample(0.0), 0.0);
            assert_eq!(t.sample(9.0), 0.0);
            assert_eq!(t.sample(2.0), 10.0);
        }
    }

    #[test]
    fn step_and_linear() {
        assert_eq!(scalar(Interpolation::Step).sample(1.9), 0.0);
        assert!((scalar(Interpolation::Linear).sample(3.0) - 5.0).abs() < 1e-12);
    }

    #[test]
    fn cubic_uses_tangents_scaled_by_interval() {
        // Between keys 1 (t=2, v=10, out=-5) and 2 (t=4, v=0, in=0), td = 2, u = 0.5:
        // 0.5*10 + 2*(0.125-0.5+0.5)*(-5) + 0.5*0 + 2*(0.125-0.25)*0 = 5 - 1.25
        assert!((scalar(Interpolation::CubicSpline).sample(3.0) - 3.75).abs() < 1e-12);
    }

    #[test]
    fn slerp_takes_the_short_way() {
        let a = DQuat::from_rotation_z(0.1);
        let b = -DQuat::from_rotation_z(0.3); // same rotation as +, opposite hemisphere
        let m = DQuat::interpolate(a, b, 0.5);
        assert!(m.angle_between(DQuat::from_rotation_z(0.2)) < 1e-9);
    }

    #[test]
    fn validate_rejects_unsorted_times() {
        let t = Track {
            times: vec![0.0, 0.0],
            values: vec![1.0, 2.0],
            tangents: vec![],
            interpolation: Interpolation::Linear,
        };
        assert!(t.validate().unwrap_err().message.contains("increase strictly"));
    }
}
