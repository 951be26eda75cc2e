//! An environment map as a light: bilinear radiance lookup and importance sampling.

use glam::{Vec2, Vec3};
use prt_scene::{EnvironmentMap, latlong_direction, latlong_uv};

/// A distant environment light over a lat-long map.
///
/// Radiance is the bilinear lookup of `prt_envmap::sample_bilinear` (the same function the
/// SH projection and the Mitsuba validation assume, up to texel placement).
///
/// Sampling (pbrt-v4 §12.5 "Image Infinite Lights", with the exact solid angle in place of
/// the `sin θ` of the pixel centre): a piecewise-constant distribution over texels with
/// weight `w_ij` is chosen with probability `w_ij Ω_j / Σ w Ω` (marginal over rows, then
/// conditional over columns), and the direction is uniform in solid angle inside the texel
/// (uniform `φ` and uniform `cos θ` between the texel's edges). So the density per steradian
/// is exactly `pdf(ω) = w_ij / Σ w Ω` for the texel containing `ω` (no Jacobian singularity
/// at the poles). Weights are the luminance averaged with the 3×3 neighbourhood (the support
/// of the bilinear lookup, so the density is positive wherever the radiance is), plus a floor
/// of `10⁻⁴` of the mean so that every direction can be sampled.
#[derive(Clone, Debug)]
pub struct EnvLight {
    map: EnvironmentMap,
    /// Per-texel weight `w_ij`, row-major.
    weights: Vec<f32>,
    /// Per-row cumulative distribution over columns (`W + 1` entries per row, last is 1).
    col_cdf: Vec<f64>,
    /// Cumulative distribution over rows (`H + 1` entries).
    row_cdf: Vec<f64>,
    /// `Σ_ij w_ij Ω_j`.
    total: f64,
    /// `cos θ` at row edges (`H + 1` entries).
    cos_edges: Vec<f64>,
}

/// A sampled direction of an [`EnvLight`].
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct EnvSample {
    /// Unit direction towards the environment.
    pub dir: Vec3,
    /// Radiance arriving from `dir`.
    pub radiance: Vec3,
    /// Density per steradian.
    pub pdf: f32,
}

pub use prt_scene::luminance;

impl EnvLight {
    /// Builds the sampling tables (`O(W·H)`). Precondition: a valid map (non-empty,
    /// `width × height` texels, non-negative).
    pub fn new(map: &EnvironmentMap) -> Self {
        let (w, h) = (map.width as usize, map.height as usize);
        assert!(
            w > 0 && h > 0 && map.texels.len() == w * h,
            "invalid environment map"
        );
        let lum: Vec<f32> = map.texels.iter().map(|&t| luminance(t).max(0.0)).collect();
        let mut weights = vec![0.0f32; w * h];
        for j in 0..h {
            for i in 0..w {
                let mut s = 0.0f32;
                for dj in -1i64..=1 {
                    let jj = (j as i64 + dj).clamp(0, h as i64 - 1) as usize;
                    for di in -1i64..=1 {
                        let ii = (i as i64 + di).rem_euclid(w as i64) as usize;
                        s += lum[jj * w + ii];
                    }
                }
                weights[j * w + i] = 0.5 * lum[j * w + i] + 0.5 * s / 9.0;
            }
        }
        let mean = weights.iter().map(|&x| f64::from(x)).sum::<f64>() / (w * h) as f64;
        let floor = if mean > 0.0 {
            (1e-4 * mean) as f32
        } else {
            1.0
        };
        for x in &mut weights {
            *x += floor;
        }
        let cos_edges: Vec<f64> = (0..=h)
            .map(|j| (std::f64::consts::PI * j as f64 / h as f64).cos())
            .collect();
        let mut col_cdf = vec![0.0f64; (w + 1) * h];
        let mut row_mass = vec![0.0f64; h];
        for j in 0..h {
            let cdf = &mut col_cdf[j * (w + 1)..(j + 1) * (w + 1)];
            let mut acc = 0.0;
            for i in 0..w {
                acc += f64::from(weights[j * w + i]);
                cdf[i + 1] = acc;
            }
            for c in cdf.iter_mut() {
                *c /= acc;
            }
            let omega = 2.0 * std::f64::consts::PI / w as f64 * (cos_edges[j] - cos_edges[j + 1]);
            row_mass[j] = acc * omega;
        }
        let total: f64 = row_mass.iter().sum();
        let mut row_cdf = vec![0.0f64; h + 1];
        for j in 0..h {
            row_cdf[j + 1] = row_cdf[j] + row_mass[j] / total;
        }
        row_cdf[h] = 1.0;
        EnvLight {
            map: map.clone(),
            weights,
            col_cdf,
            row_cdf,
            total,
            cos_edges,
        }
    }

    /// The map this light was built from.
    pub fn map(&self) -> &EnvironmentMap {
        &self.map
    }

    /// Radiance arriving from direction `d` (non-zero).
    #[inline]
    pub fn eval(&self, d: Vec3) -> Vec3 {
        Vec3::from(prt_envmap::sample_bilinear(&self.map, d))
    }

    /// Density per steradian of [`EnvLight::sample`] at the unit direction `d`.
    #[inline]
    pub fn pdf(&self, d: Vec3) -> f32 {
        let (u, v) = latlong_uv(d);
        let (w, h) = (self.map.width as usize, self.map.height as usize);
        let i = ((u * w as f32) as usize).min(w - 1);
        let j = ((v * h as f32) as usize).min(h - 1);
        (f64::from(self.weights[j * w + i]) / self.total) as f32
    }

    /// Samples a direction from two uniform numbers in `[0, 1)`.
    pub fn sample(&self, u: Vec2) -> EnvSample {
        let w = self.map.width as usize;
        let (j, fy) = sample_cdf(&self.row_cdf, f64::from(u.y));
        let (i, fx) = sample_cdf(
            &self.col_cdf[j * (w + 1)..(j + 1) * (w + 1)],
            f64::from(u.x),
        );
        let uu = (i as f64 + fx) / w as f64;
        let cos_t = self.cos_edges[j] + (self.cos_edges[j + 1] - self.cos_edges[j]) * fy;
        let v = cos_t.clamp(-1.0, 1.0).acos() / std::f64::consts::PI;
        let dir = latlong_direction(uu as f32, v as f32).normalize();
        let pdf = (f64::from(self.weights[j * w + i]) / self.total) as f32;
        EnvSample {
            dir,
            radiance: self.eval(dir),
            pdf,
        }
    }
}

/// Index `k` with `cdf[k] ≤ u < cdf[k+1]` (skipping empty bins) and the remapped offset
/// `(u − cdf[k]) / (cdf[k+1] − cdf[k]) ∈ [0, 1)`.
fn sample_cdf(cdf: &[f64], u: f64) -> (usize, f64) {
    let n = cdf.len() - 1;
    // First index whose cdf exceeds u, minus one.
    let k = cdf
        .partition_point(|&c| c <= u)
        .saturating_sub(1)
        .min(n - 1);
    let width = cdf[k + 1] - cdf[k];
    let f = if width > 0.0 {
        ((u - cdf[k]) / width).clamp(0.0, 1.0 - 1e-12)
    } else {
        0.5
    };
    (k, f)
}
