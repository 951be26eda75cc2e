//! Projection of functions onto the SH basis: `f_i = ∫ f(ω) y_i(ω) dω`, estimated as
//! `Σ_s w_s f(ω_s) y_i(ω_s)` from weighted samples.
//!
//! - Lat-long images: weights are the pixels' exact solid angles
//!   ([`latlong_solid_angle`]) and directions their centres ([`latlong_direction`]),
//!   in the OpenEXR / Mitsuba 3 layout used by the whole toolkit.
//! - Monte Carlo: weights are `1 / (pdf · n_samples)` (e.g. `4π / n` for uniform
//!   sphere samples).
//!
//! Accumulation is in f64 so that millions of samples do not lose precision.

use crate::{MAX_COEFFS, eval_basis, n_coeffs};
use std::f64::consts::PI;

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

/// The unit direction at lat-long texture coordinates `(u, v) ∈ [0,1]²` in the
/// OpenEXR / Mitsuba 3 layout: top row (`v = 0`) is +Y, `v = θ/π` with
/// `θ = acos(y)`, and `u = 0.5 − atan2(x, z)/(2π)`, so +Z is at the image centre and
/// +X at `u = 0.25`.
#[inline]
pub fn latlong_direction(u: f64, v: f64) -> [f32; 3] {
    let theta = v * PI;
    let phi = (0.5 - u) * 2.0 * PI; // atan2(x, z)
    let s = theta.sin();
    [
        (s * phi.sin()) as f32,
        theta.cos() as f32,
        (s * phi.cos()) as f32,
    ]
}

/// The lat-long texture coordinates `(u, v)` of a unit direction (inverse of
/// [`latlong_direction`]), `u` wrapped into `[0, 1)`.
#[inline]
pub fn latlong_uv(dir: [f32; 3]) -> (f64, f64) {
    let [x, y, z] = dir.map(|c| c as f64);
    let v = y.clamp(-1.0, 1.0).acos() / PI;
    let u = (0.5 - x.atan2(z) / (2.0 * PI)).rem_euclid(1.0);
    (u, v)
}

/// The exact solid angle of any pixel in row `row` of a `width × height` lat-long
/// image: `(2π/W)(cos θ_row − cos θ_row+1)`. The rows sum to 4π.
#[inline]
pub fn latlong_solid_angle(row: usize, width: usize, height: usize) -> f64 {
    let t0 = PI * row as f64 / height as f64;
    let t1 = PI * (row + 1) as f64 / height as f64;
    2.0 * PI / width as f64 * (t0.cos() - t1.cos())
}

/// Projects a lat-long image of `C`-channel texels (row-major, top row first) with
/// exact per-pixel solid angles, sampling each pixel at its centre.
pub fn project_latlong<const C: usize>(
    n_bands: usize,
    width: usize,
    height: usize,
    texels: &[[f32; C]],
) -> Projector<C> {
    assert_eq!(
        texels.len(),
        width * height,
        "texel count must be width × height"
    );
    let mut p = Projector::new(n_bands);
    for row in 0..height {
        let w = latlong_solid_angle(row, width, height);
        let v = (row as f64 + 0.5) / height as f64;
        for col in 0..width {
            let u = (col as f64 + 0.5) / width as f64;
            p.add(latlong_direction(u, v), w, texels[row * width + col]);
        }
    }
    p
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn latlong_solid_angles_sum_to_four_pi() {
        let (w, h) = (64, 32);
        let s: f64 = (0..h)
            .map(|r| w as f64 * latlong_solid_angle(r, w, h))
            .sum();
        assert!((s - 4.0 * PI).abs() < 1e-12);
    }

    #[test]
    fn latlong_orientation_follows_mitsuba() {
        let d = latlong_direction(0.5, 0.5);
        assert!((d[2] - 1.0).abs() < 1e-6, "+Z at the centre: {d:?}");
        let d = latlong_direction(0.25, 0.5);
        assert!((d[0] - 1.0).abs() < 1e-6, "+X at u = 0.25: {d:?}");
        let d = latlong_direction(0.3, 0.0);
        assert!((d[1] - 1.0).abs() < 1e-6, "+Y on the top row: {d:?}");
        for (u, v) in [(0.1, 0.2), (0.7, 0.9), (0.5, 0.5), (0.95, 0.4)] {
            let (u2, v2) = latlong_uv(latlong_direction(u, v));
            assert!((u - u2).abs() < 1e-6 && (v - v2).abs() < 1e-6);
        }
    }
}
