//! Piecewise-constant 1D and 2D distributions over `[0, 1)` and `[0, 1)^2`, sampled by
//! inverting their CDFs (pbrt-v4 §A.4.2 `PiecewiseConstant1D` and §A.5.2
//! `PiecewiseConstant2D`; pbrt-v3 §13.6.7 `Distribution2D`).
//!
//! A 1D function of `n` non-negative bin values `f_i` over `[0, 1)` has the density
//! `p(x) = f_i / F` on bin `i = floor(n x)`, where `F = (1/n) sum f_i` is its integral. The 2D
//! version is a marginal distribution over rows (`v`) whose bin values are the rows'
//! integrals, and one conditional distribution per row over columns (`u`): `p(u, v) =
//! p(v) p(u | v) = f(u, v) / F`.
//!
//! A function that is zero everywhere samples uniformly (pbrt does the same), so the density
//! never divides by zero. Sums run in f64 so the CDF of a large image keeps its precision;
//! the tables are stored in f32.

use glam::Vec2;

/// A piecewise-constant density over `[0, 1)`.
#[derive(Debug, Clone, PartialEq)]
pub(crate) struct Distribution1D {
    /// Bin values (non-negative).
    func: Vec<f32>,
    /// `cdf[i]` = probability of the bins before `i`; `cdf[0] = 0`, `cdf[n] = 1`.
    cdf: Vec<f32>,
    /// Integral of `func` over `[0, 1)`: the mean bin value.
    integral: f64,
    /// The guide table of [`Distribution1D::sample`]: `guide[k]` is the search's answer
    /// for `u = k / n` (`n + 1` entries).
    guide: Vec<u32>,
}

impl Distribution1D {
    /// The distribution of `func` (at least one bin, every value finite and >= 0).
    pub(crate) fn new(func: Vec<f32>) -> Self {
        debug_assert!(!func.is_empty() && func.iter().all(|f| f.is_finite() && *f >= 0.0));
        let n = func.len();
        let mut running = vec![0.0f64; n + 1];
        for (i, f) in func.iter().enumerate() {
            running[i + 1] = running[i] + f64::from(*f);
        }
        let total = running[n];
        let cdf: Vec<f32> = if total > 0.0 {
            running.iter().map(|c| (c / total) as f32).collect()
        } else {
            (0..=n).map(|i| i as f32 / n as f32).collect()
        };
        let guide = (0..=n).map(|k| cdf.partition_point(|&c| c <= k as f32 / n as f32) as u32).collect();
        Self { func, cdf, integral: total / n as f64, guide }
    }

    /// The first index of `cdf` whose value exceeds `u` (`cdf.len()` when none does).
    ///
    /// A guide table (Chen & Asau 1974, "On Generating Random Variates from an Empirical
    /// Distribution"; the "cutpoint method" of Devroye 1986, §III.2.4) narrows the binary
    /// search to the indices between its entries around `u`, usually one or two, instead of
    /// `log2 n` dependent loads over the whole table. On the scene of
    /// `tests/peers/mitsuba_envmap` (160x120, 256 spp, one thread) `sample` went from 7.2 %
    /// to 5.0 % of the frame (its two divisions are most of what is left), the whole render
    /// 646-663 -> 616-620 ms. The answer is the same index: the one whose neighbours are on
    /// either side of `u`, checked below, with the full search when rounding put `u` in the
    /// wrong guide interval.
    fn first_above(&self, u: f32) -> usize {
        let n = self.func.len();
        let k = ((u * n as f32) as usize).min(n - 1);
        let (a, b) = (self.guide[k] as usize, self.guide[k + 1] as usize);
        let p = a + self.cdf[a..b].partition_point(|&c| c <= u);
        let below = p == 0 || self.cdf[p - 1] <= u;
        let above = self.cdf.get(p).is_none_or(|&c| c > u);
        if below && above { p } else { self.cdf.partition_point(|&c| c <= u) }
    }

    /// Integral over `[0, 1)` (mean bin value); 0 for an all-zero function.
    pub(crate) fn integral(&self) -> f64 {
        self.integral
    }

    /// Density at a point of bin `i`.
    pub(crate) fn pdf_bin(&self, i: usize) -> f32 {
        if self.integral > 0.0 { (f64::from(self.func[i]) / self.integral) as f32 } else { 1.0 }
    }

    /// Maps `u` in `[0, 1)` to `(x, bin)` with `x` distributed by the density.
    ///
    /// The bin is the last `i` with `cdf[i] <= u` (a binary search); inside it, `x` is
    /// placed linearly by where `u` falls between `cdf[i]` and `cdf[i + 1]`, which keeps
    /// stratified `u` stratified in `x`.
    pub(crate) fn sample(&self, u: f32) -> (f32, usize) {
        let n = self.func.len();
        // First index with cdf > u, minus one; bins of zero width are never selected
        // because their cdf equals the next one's.
        let i = self.first_above(u).saturating_sub(1).min(n - 1);
        let (c0, c1) = (self.cdf[i], self.cdf[i + 1]);
        let du = if c1 > c0 { ((u - c0) / (c1 - c0)).clamp(0.0, 1.0) } else { 0.0 };
        // Stay inside [0, 1): the bin's end would belong to the next bin.
        let x = ((i as f32 + du) / n as f32).min(1.0 - f32::EPSILON / 2.0);
        (x, i)
    }
}

/// A piecewise-constant density over `[0, 1)^2` from a `width x height` grid of values,
/// row-major (`values[y * width + x]`, `x` along `u`, `y` along `v`).
#[derive(Debug, Clone, PartialEq)]
pub(crate) struct Distribution2D {
    /// One distribution over `u` per row.
    conditional: Vec<Distribution1D>,
    /// Distribution over rows (`v`), bin values = the rows' integrals.
    marginal: Distribution1D,
}

impl Distribution2D {
    pub(crate) fn new(values: &[f32], width: usize, height: usize) -> Self {
        debug_assert_eq!(values.len(), width * height);
        let conditional: Vec<Distribution1D> =
            values.chunks_exact(width).map(|row| Distribution1D::new(row.to_vec())).collect();
        let marginal = Distribution1D::new(conditional.iter().map(|c| c.integral() as f32).collect());
        Self { conditional, marginal }
    }

    /// Maps `u` in `[0, 1)^2` to `((u, v), (column, row), pdf(u, v))`.
    pub(crate) fn sample(&self, u: Vec2) -> (Vec2, (usize, usize), f32) {
        let (v, row) = self.marginal.sample(u.y);
        let c = &self.conditional[row];
        let (x, col) = c.sample(u.x);
        (Vec2::new(x, v), (col, row), self.marginal.pdf_bin(row) * c.pdf_bin(col))
    }

    /// Density of the cell `(column, row)`.
    pub(crate) fn pdf_cell(&self, col: usize, row: usize) -> f32 {
        self.marginal.pdf_bin(row) * self.conditional[row].pdf_bin(col)
    }
}

#[cfg(test)]
mod tests;
