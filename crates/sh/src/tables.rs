//! The two 1D tables of SHEXP, built offline in f64 and read at run time in f32.
//!
//! - [`LogCapTable`]: the zonal SH log `f_l(α)` of the visibility of one sphere that
//!   subtends a cap of half-angle `α ∈ [0, π/2]` (`shexp.md` step 3).
//! - [`OlTable`]: OL's `a` and `b`, fitted on those single-sphere logs and re-indexed
//!   uniformly in `‖f̂‖` (`shexp.md` step 5).
//!
//! Both exploit that a zonal function's product matrix is block diagonal by `m`
//! (products with `y_l0` preserve the azimuthal frequency), so the log and exp of a
//! zonal function need only `n` small eigen problems of sizes `n, n−1, …, 1` instead
//! of one `n²×n²` problem. Tests compare this with the full [`crate::log_exact`].

use crate::{
    MAX_COEFFS, SQRT_4PI, TripleProduct, cap_visibility_zh, eval_basis,
    exp::log_ratio,
    linalg::{SymmetricEigen, symmetric_eigen},
    n_coeffs,
    rotate::zonal_rotation_scale,
    sh_index,
};
use std::f64::consts::FRAC_PI_2;

/// The product-matrix blocks of a zonal function `z` (one coefficient per band):
/// block `m` couples the indices `(l, m)` for `l = m..n`.
pub(crate) fn zonal_blocks(tp: &TripleProduct, z: &[f64]) -> Vec<SymmetricEigen> {
    let n = tp.n_bands();
    let nc = n_coeffs(n);
    let mut full = vec![0.0; nc];
    for (l, &zl) in z.iter().enumerate() {
        full[sh_index(l, 0)] = zl;
    }
    let m_full = tp.product_matrix(&full);
    (0..n)
        .map(|m| {
            let idx: Vec<usize> = (m..n).map(|l| sh_index(l, m as isize)).collect();
            let s = idx.len();
            let mut block = vec![0.0; s * s];
            for (a, &ia) in idx.iter().enumerate() {
                for (b, &ib) in idx.iter().enumerate() {
                    block[a * s + b] = m_full[ia * nc + ib];
                }
            }
            symmetric_eigen(&block, s)
        })
        .collect()
}

/// `log*(g)` of a zonal `g` (per-band coefficients), with the eigenvalue clamp
/// `ε · λ_max` where `λ_max` is taken over the whole product matrix.
pub fn log_zonal(tp: &TripleProduct, g: &[f64], epsilon: f64) -> Vec<f64> {
    let blocks = zonal_blocks(tp, g);
    let lambda_max = blocks
        .iter()
        .map(|b| b.max_value())
        .fold(f64::NEG_INFINITY, f64::max);
    let floor = epsilon * lambda_max;
    let mut g_minus_u = g.to_vec();
    g_minus_u[0] -= SQRT_4PI;
    blocks[0].apply_function(|l| log_ratio(l.max(floor)), &g_minus_u)
}

/// `exp*(f)` of a zonal `f` (per-band coefficients), exactly.
pub fn exp_zonal(tp: &TripleProduct, f: &[f64]) -> Vec<f64> {
    let blocks = zonal_blocks(tp, f);
    let mut u = vec![0.0; f.len()];
    u[0] = SQRT_4PI;
    blocks[0].apply_function(f64::exp, &u)
}

/// The zonal SH log of single-sphere visibility, sampled uniformly in the cap
/// half-angle `α ∈ [0, π/2]`.
#[derive(Clone, Debug)]
pub struct LogCapTable {
    n_bands: usize,
    n_samples: usize,
    epsilon: f64,
    /// `n_samples × n_bands`, row `j` at `α_j = j/(n_samples−1) · π/2`.
    values_f64: Vec<f64>,
    /// The same rows, premultiplied by the ZH rotation factor `√(4π/(2l+1))`, in f32.
    rotated_f32: Vec<f32>,
}

impl LogCapTable {
    /// Builds the table in f64 (`n_samples ≥ 2`; 1024 is the published size).
    /// `epsilon` is the eigenvalue clamp ([`crate::exp::LOG_EPSILON`]).
    pub fn build(tp: &TripleProduct, n_samples: usize, epsilon: f64) -> Self {
        assert!(n_samples >= 2, "a table needs at least two samples");
        let n = tp.n_bands();
        let mut values_f64 = Vec::with_capacity(n_samples * n);
        for j in 0..n_samples {
            let alpha = FRAC_PI_2 * j as f64 / (n_samples - 1) as f64;
            if j == 0 {
                values_f64.extend(std::iter::repeat_n(0.0, n)); // f(0) = 0 exactly.
            } else {
                values_f64.extend(log_zonal(tp, &cap_visibility_zh(n, alpha), epsilon));
            }
        }
        let rotated_f32 = values_f64
            .chunks(n)
            .flat_map(|row| {
                row.iter()
                    .enumerate()
                    .map(|(l, &v)| v as f32 * zonal_rotation_scale(l))
            })
            .collect();
        LogCapTable {
            n_bands: n,
            n_samples,
            epsilon,
            values_f64,
            rotated_f32,
        }
    }

    /// Band count.
    pub fn n_bands(&self) -> usize {
        self.n_bands
    }

    /// Number of α samples.
    #[inline]
    pub fn n_samples(&self) -> usize {
        self.n_samples
    }

    /// The eigenvalue clamp used to build the table.
    pub fn epsilon(&self) -> f64 {
        self.epsilon
    }

    /// All rows in f32, premultiplied by the ZH rotation factor `√(4π/(2l+1))`
    /// (`n_samples × n_bands`): what SIMD callers gather from.
    #[inline]
    pub fn rotated_rows(&self) -> &[f32] {
        &self.rotated_f32
    }

    /// The f64 row at sample `j` (α = j/(n−1)·π/2).
    pub fn row(&self, j: usize) -> &[f64] {
        &self.values_f64[j * self.n_bands..(j + 1) * self.n_bands]
    }

    /// The zonal log at `alpha` by linear interpolation (clamped to [0, π/2]).
    pub fn lookup(&self, alpha: f32, out: &mut [f32]) {
        let (j, t) = self.locate(alpha);
        let n = self.n_bands;
        for l in 0..n {
            let a = self.values_f64[j * n + l];
            let b = self.values_f64[(j + 1) * n + l];
            out[l] = (a + (b - a) * t as f64) as f32;
        }
    }

    #[inline]
    fn locate(&self, alpha: f32) -> (usize, f32) {
        let x = (alpha / std::f32::consts::FRAC_PI_2).clamp(0.0, 1.0) * (self.n_samples - 1) as f32;
        let j = (x as usize).min(self.n_samples - 2);
        (j, x - j as f32)
    }

    /// Adds the log visibility of one sphere seen in unit direction `dir` under cap
    /// half-angle `alpha` to the accumulator `acc` (`n_bands²` coefficients):
    /// table lookup, ZH rotation to `dir`, and sum. `weights`, if given, scales band
    /// `l` (the per-band ratio vectors of hierarchical culling).
    #[inline]
    pub fn accumulate(&self, dir: [f32; 3], alpha: f32, weights: Option<&[f32]>, acc: &mut [f32]) {
        match self.n_bands {
            4 => self.accumulate_fixed::<4, 16>(dir, alpha, weights, acc),
            6 => self.accumulate_fixed::<6, 36>(dir, alpha, weights, acc),
            _ => self.accumulate_any(dir, alpha, weights, acc),
        }
    }

    /// [`accumulate`](Self::accumulate) with the band count known at compile time, so
    /// that the loops unroll and the bounds checks vanish (`NC = N²`).
    #[inline]
    fn accumulate_fixed<const N: usize, const NC: usize>(
        &self,
        dir: [f32; 3],
        alpha: f32,
        weights: Option<&[f32]>,
        acc: &mut [f32],
    ) {
        let (j, t) = self.locate(alpha);
        let r0: &[f32; N] = self.rotated_f32[j * N..(j + 1) * N].try_into().unwrap();
        let r1: &[f32; N] = self.rotated_f32[(j + 1) * N..(j + 2) * N]
            .try_into()
            .unwrap();
        let acc: &mut [f32; NC] = (&mut acc[..NC]).try_into().unwrap();
        let mut y = [0.0f32; NC];
        eval_basis(N, dir, &mut y);
        let mut s = [0.0f32; N];
        for l in 0..N {
            s[l] = r0[l] + (r1[l] - r0[l]) * t;
        }
        if let Some(w) = weights {
            for l in 0..N {
                s[l] *= w[l];
            }
        }
        for l in 0..N {
            for i in l * l..(l + 1) * (l + 1) {
                acc[i] += s[l] * y[i];
            }
        }
    }

    /// Adds the log visibilities of many spheres, each `(unit direction, cap half-angle)`,
    /// to `acc`: the same sum as calling [`accumulate`](Self::accumulate) per sphere, with
    /// 8 spheres at a time on SIMD lanes (`wide::f32x8`) and one horizontal sum at the end.
    pub fn accumulate_batch(&self, caps: &[([f32; 3], f32)], acc: &mut [f32]) {
        use crate::eval_basis_lanes;
        use wide::f32x8;
        let n = self.n_bands;
        let nc = n * n;
        let mut sum = [f32x8::splat(0.0); MAX_COEFFS];
        let mut y = [f32x8::splat(0.0); MAX_COEFFS];
        let to_index = (self.n_samples - 1) as f32 / std::f32::consts::FRAC_PI_2;
        for chunk in caps.chunks(8) {
            let k = chunk.len();
            // Padding lanes get zero weight.
            let lane = |c: usize| {
                f32x8::from(std::array::from_fn::<f32, 8, _>(|i| {
                    if i < k {
                        chunk[i].0[c]
                    } else {
                        [0.0, 0.0, 1.0][c]
                    }
                }))
            };
            eval_basis_lanes(n, lane(0), lane(1), lane(2), &mut y[..nc]);
            let mut zl = [[0.0f32; 8]; crate::MAX_BANDS];
            for (i, &(_, alpha)) in chunk.iter().enumerate() {
                let x = (alpha * to_index).clamp(0.0, (self.n_samples - 1) as f32);
                let j = (x as usize).min(self.n_samples - 2);
                let t = x - j as f32;
                let r0 = &self.rotated_f32[j * n..(j + 1) * n];
                let r1 = &self.rotated_f32[(j + 1) * n..(j + 2) * n];
                for l in 0..n {
                    zl[l][i] = r0[l] + (r1[l] - r0[l]) * t;
                }
            }
            for l in 0..n {
                let w = f32x8::from(zl[l]);
                for i in l * l..(l + 1) * (l + 1) {
                    sum[i] += w * y[i];
                }
            }
        }
        for i in 0..nc {
            acc[i] += sum[i].reduce_add();
        }
    }

    fn accumulate_any(&self, dir: [f32; 3], alpha: f32, weights: Option<&[f32]>, acc: &mut [f32]) {
        let n = self.n_bands;
        let (j, t) = self.locate(alpha);
        let r0 = &self.rotated_f32[j * n..(j + 1) * n];
        let r1 = &self.rotated_f32[(j + 1) * n..(j + 2) * n];
        let mut y = [0.0f32; MAX_COEFFS];
        eval_basis(n, dir, &mut y);
        for l in 0..n {
            let mut s = r0[l] + (r1[l] - r0[l]) * t;
            if let Some(w) = weights {
                s *= w[l];
            }
            for i in l * l..(l + 1) * (l + 1) {
                acc[i] += s * y[i];
            }
        }
    }
}

/// The OL fit of one zonal log `f` (per-band coefficients): returns `(‖f̂‖, a, b)` with
/// `a = t_0/√(4π)` and `b = ⟨t, f̂⟩/⟨f̂, f̂⟩` for the exact target `t = exp*(f̂)`.
/// `(0, 1, 1)` (the limit) when `f̂ = 0`.
pub fn ol_fit(tp: &TripleProduct, f: &[f64]) -> (f64, f64, f64) {
    let mut f_hat = f.to_vec();
    f_hat[0] = 0.0;
    let nn: f64 = f_hat.iter().map(|x| x * x).sum();
    if nn == 0.0 {
        return (0.0, 1.0, 1.0);
    }
    let t = exp_zonal(tp, &f_hat);
    let a = t[0] / SQRT_4PI;
    let b = t.iter().zip(&f_hat).map(|(t, f)| t * f).sum::<f64>() / nn;
    (nn.sqrt(), a, b)
}

/// OL's coefficients `a(‖f̂‖)`, `b(‖f̂‖)`, sampled uniformly in `‖f̂‖ ∈ [0, norm_max]`.
///
/// Fitted on single-sphere logs: for each α, with `f̂ = f(α) − f_0 y_0` and the exact
/// target `t = exp*(f̂)`, the least-squares fit `t ≈ a u + b f̂` separates because
/// `f̂ ⟂ u`: `a = t_0/√(4π)`, `b = ⟨t, f̂⟩/⟨f̂, f̂⟩`. The table is then re-indexed by
/// `‖f̂(α)‖` along its monotone branch: at 6+ bands `‖f̂(α)‖` rises and then falls
/// above α ≈ 60°, so `norm_max` is the first maximum and lookups clamp there.
#[derive(Clone, Debug)]
pub struct OlTable {
    norm_max: f32,
    a: Vec<f32>,
    b: Vec<f32>,
    /// The fit by α before re-indexing: `(α, ‖f̂‖, a, b)`.
    by_alpha: Vec<(f64, f64, f64, f64)>,
}

impl OlTable {
    /// Fits `a`, `b` on every row of `log_table` and resamples to `n_samples` entries.
    pub fn build(tp: &TripleProduct, log_table: &LogCapTable, n_samples: usize) -> Self {
        let mut by_alpha = Vec::with_capacity(log_table.n_samples());
        for j in 0..log_table.n_samples() {
            let alpha = FRAC_PI_2 * j as f64 / (log_table.n_samples() - 1) as f64;
            let mut f_hat = log_table.row(j).to_vec();
            f_hat[0] = 0.0;
            let norm = f_hat.iter().map(|x| x * x).sum::<f64>().sqrt();
            if j == 0 || norm == 0.0 {
                by_alpha.push((alpha, 0.0, 1.0, 1.0)); // exp*(0) = u: a = b = 1 in the limit.
                continue;
            }
            let (_, a, b) = ol_fit(tp, &f_hat);
            by_alpha.push((alpha, norm, a, b));
        }
        // Monotone branch: up to the first sample where ‖f̂‖ stops increasing.
        let mut end = 1;
        while end < by_alpha.len() && by_alpha[end].1 > by_alpha[end - 1].1 {
            end += 1;
        }
        let branch = &by_alpha[..end];
        let norm_max = branch[end - 1].1;
        let mut a = Vec::with_capacity(n_samples);
        let mut b = Vec::with_capacity(n_samples);
        let mut seg = 0;
        for s in 0..n_samples {
            let x = norm_max * s as f64 / (n_samples - 1) as f64;
            while seg + 2 < branch.len() && branch[seg + 1].1 < x {
                seg += 1;
            }
            let (p, q) = (branch[seg], branch[(seg + 1).min(branch.len() - 1)]);
            let t = if q.1 > p.1 {
                ((x - p.1) / (q.1 - p.1)).clamp(0.0, 1.0)
            } else {
                0.0
            };
            a.push((p.2 + (q.2 - p.2) * t) as f32);
            b.push((p.3 + (q.3 - p.3) * t) as f32);
        }
        OlTable {
            norm_max: norm_max as f32,
            a,
            b,
            by_alpha,
        }
    }

    /// The largest `‖f̂‖` the table covers; larger norms clamp to it.
    #[inline]
    pub fn norm_max(&self) -> f32 {
        self.norm_max
    }

    /// Whether `norm` lies inside the fitted range.
    pub fn in_range(&self, norm: f32) -> bool {
        norm <= self.norm_max
    }

    /// The fit before re-indexing, one `(α, ‖f̂‖, a, b)` per log-table row.
    pub fn by_alpha(&self) -> &[(f64, f64, f64, f64)] {
        &self.by_alpha
    }

    /// The tabulated `a` and `b`, one row per uniform step of `‖f̂‖` in `[0, norm_max]`
    /// (what [`Self::lookup`] interpolates).
    #[inline]
    pub fn rows(&self) -> (&[f32], &[f32]) {
        (&self.a, &self.b)
    }

    /// `(a, b)` at `norm = ‖f̂‖` by linear interpolation, clamped to `[0, norm_max]`.
    #[inline]
    pub fn lookup(&self, norm: f32) -> (f32, f32) {
        if self.norm_max.is_nan() || self.norm_max <= 0.0 {
            // One band: f̂ is always zero and exp*(0) = u.
            return (1.0, 1.0);
        }
        let n = self.a.len();
        let x = (norm / self.norm_max).clamp(0.0, 1.0) * (n - 1) as f32;
        let j = (x as usize).min(n - 2);
        let t = x - j as f32;
        (
            self.a[j] + (self.a[j + 1] - self.a[j]) * t,
            self.b[j] + (self.b[j + 1] - self.b[j]) * t,
        )
    }
}
