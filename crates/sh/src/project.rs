//! Projection of functions onto the SH basis: `f_i = ∫ f(ω) y_i(ω) dω`, estimated as
//! `Σ_s w_s f(ω_s) y_i(ω_s)` from weighted samples.
//!
//! - Quadratures: weights are the nodes' solid angles (lat-long environment maps are
//!   projected by `prt_envmap::project_sh`, which integrates each pixel's footprint).
//! - Monte Carlo: weights are `1 / (pdf · n_samples)` (e.g. `4π / n` for uniform
//!   sphere samples).
//!
//! Accumulation is in f64 so that millions of samples do not lose precision.

use crate::{MAX_COEFFS, eval_basis, n_coeffs};

/// Accumulates weighted samples of a function with `C` channels (1 for scalar,
/// 3 for RGB) into SH coefficients.
#[derive(Clone, Debug)]
pub struct Projector<const C: usize> {
    n_bands: usize,
    /// `sums[i][c]`: accumulated `Σ w f_c y_i`.
    sums: Vec<[f64; C]>,
    total_weight: f64,
}

impl<const C: usize> Projector<C> {
    /// An empty accumulator for `n_bands ≤ 8` bands.
    pub fn new(n_bands: usize) -> Self {
        assert!(
            n_bands <= crate::MAX_BANDS,
            "at most {} bands",
            crate::MAX_BANDS
        );
        Projector {
            n_bands,
            sums: vec![[0.0; C]; n_coeffs(n_bands)],
            total_weight: 0.0,
        }
    }

    /// Adds one sample: unit direction, quadrature weight (solid angle or `1/(pdf n)`)
    /// and the function's value.
    #[inline]
    pub fn add(&mut self, dir: [f32; 3], weight: f64, value: [f32; C]) {
        let mut y = [0.0f32; MAX_COEFFS];
        eval_basis(self.n_bands, dir, &mut y);
        for (s, &yi) in self.sums.iter_mut().zip(&y) {
            let wy = weight * yi as f64;
            for c in 0..C {
                s[c] += wy * value[c] as f64;
            }
        }
        self.total_weight += weight;
    }

    /// Merges another accumulator (for parallel projection).
    pub fn merge(&mut self, other: &Self) {
        assert_eq!(self.n_bands, other.n_bands);
        for (a, b) in self.sums.iter_mut().zip(&other.sums) {
            for c in 0..C {
                a[c] += b[c];
            }
        }
        self.total_weight += other.total_weight;
    }

    /// The sum of the weights so far (4π for a complete sphere quadrature).
    pub fn total_weight(&self) -> f64 {
        self.total_weight
    }

    /// The coefficients, one `[f32; C]` per SH index.
    pub fn coefficients(&self) -> Vec<[f32; C]> {
        self.sums.iter().map(|s| s.map(|x| x as f32)).collect()
    }

    /// Channel `c` of the coefficients as one vector.
    pub fn channel(&self, c: usize) -> Vec<f32> {
        self.sums.iter().map(|s| s[c] as f32).collect()
    }
}
