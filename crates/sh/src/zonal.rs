//! Zonal harmonics (ZH): functions symmetric about +z, stored as one coefficient per
//! band `z_l` (the `m = 0` coefficient). Rotate them to any axis with
//! [`crate::rotate_zonal`].
//!
//! Closed forms here: the visibility of a spherical cap (the shadow of one sphere),
//! the clamped cosine (Lambertian irradiance kernel), the normalised Phong lobe, and
//! the ringing windows applied to lighting before it is used.

use crate::basis::legendre;
use std::f64::consts::PI;

/// ZH coefficients of the visibility of one blocking sphere that subtends a cap of
/// half-angle `alpha` (radians) about +z: 1 outside the cap, 0 inside.
///
/// Ren et al. 2006 / `shexp.md` step 2:
/// `g_0 = √π (1 + cos α)`, `g_l = −√(π/(2l+1)) (P_{l−1}(cos α) − P_{l+1}(cos α))`.
/// `alpha` is clamped to `[0, π]`.
pub fn cap_visibility_zh(n_bands: usize, alpha: f64) -> Vec<f64> {
    let c = alpha.clamp(0.0, PI).cos();
    (0..n_bands)
        .map(|l| {
            if l == 0 {
                PI.sqrt() * (1.0 + c)
            } else {
                -(PI / (2 * l + 1) as f64).sqrt() * (legendre(l - 1, c) - legendre(l + 1, c))
            }
        })
        .collect()
}

/// The cap half-angle of a sphere of radius `r` whose centre is at distance `d`:
/// `asin(min(r/d, 1))`, so a receiver inside the sphere sees a hemisphere-sized cap.
/// Returns 0 for `r ≤ 0` or non-finite input.
#[inline]
pub fn sphere_cap_angle(r: f32, d: f32) -> f32 {
    if !(r > 0.0 && d.is_finite()) {
        return 0.0;
    }
    if d <= r {
        std::f32::consts::FRAC_PI_2
    } else {
        (r / d).min(1.0).asin()
    }
}

/// ZH coefficients of the clamped cosine `max(cos θ, 0)` about +z (not divided by π).
///
/// `h_0 = √π/2, h_1 = √(π/3), h_2 = √(5π)/8, h_3 = 0, h_4 = −√π/16`; in general
/// `h_l = 2π ∫_0^1 Y_l0(z) z dz`, evaluated here exactly by Gauss–Legendre quadrature.
pub fn clamped_cosine_zh(n_bands: usize) -> Vec<f64> {
    hemisphere_zh(n_bands, |z| z)
}

/// ZH coefficients of the normalised Phong lobe `(s+1)/(2π) · max(cos θ, 0)^s` about
/// +z, which integrates to 1 over the sphere. `exponent ≥ 0`.
///
/// For integer exponents the quadrature is exact; otherwise it uses 128 points on
/// `[0, 1]`, accurate to ~1e-8 for `s ≥ 1`.
pub fn phong_lobe_zh(n_bands: usize, exponent: f64) -> Vec<f64> {
    let s = exponent.max(0.0);
    hemisphere_zh(n_bands, |z| (s + 1.0) / (2.0 * PI) * z.powf(s))
}

/// `2π ∫_0^1 Y_l0(z) f(z) dz` for each band, with 128-point Gauss–Legendre on [0, 1].
fn hemisphere_zh(n_bands: usize, f: impl Fn(f64) -> f64) -> Vec<f64> {
    let (x, w) = crate::linalg::gauss_legendre(128);
    (0..n_bands)
        .map(|l| {
            let k = ((2 * l + 1) as f64 / (4.0 * PI)).sqrt();
            let s: f64 = x
                .iter()
                .zip(&w)
                .map(|(&t, &wt)| {
                    let z = 0.5 * (t + 1.0);
                    0.5 * wt * k * legendre(l, z) * f(z)
                })
                .sum();
            2.0 * PI * s
        })
        .collect()
}

/// A low-pass window that damps the ringing of band-limited lighting.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Window {
    /// No windowing: every band weight is 1.
    None,
    /// SHEXP's cosine window `w_l = cos(π l / (2h))`; `h = 2·n_bands` is the default
    /// (Ren et al. 2006; harsh HDR lighting may want a smaller `h`).
    Cosine {
        /// Window width `h`; weights reach 0 at `l = h`.
        h: f64,
    },
    /// Hanning window `w_l = (1 + cos(π l / w)) / 2` for `l < w`, 0 beyond
    /// (Sloan, "Stupid SH tricks").
    Hanning {
        /// Window width `w`.
        width: f64,
    },
}

impl Window {
    /// The SHEXP default: cosine window with `h = 2·n_bands`.
    pub fn shexp_default(n_bands: usize) -> Self {
        Window::Cosine {
            h: 2.0 * n_bands as f64,
        }
    }

    /// The weight of band `l`.
    pub fn weight(&self, l: usize) -> f64 {
        let l = l as f64;
        match *self {
            Window::None => 1.0,
            Window::Cosine { h } => {
                if l >= h {
                    0.0
                } else {
                    (PI * l / (2.0 * h)).cos()
                }
            }
            Window::Hanning { width } => {
                if l >= width {
                    0.0
                } else {
                    0.5 * (1.0 + (PI * l / width).cos())
                }
            }
        }
    }

    /// Multiplies every coefficient of `f` (length `n²`) by its band's weight.
    pub fn apply(&self, f: &mut [f32]) {
        let n_bands = (f.len() as f64).sqrt() as usize;
        for l in 0..n_bands {
            let w = self.weight(l) as f32;
            for c in &mut f[l * l..(l + 1) * (l + 1)] {
                *c *= w;
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn clamped_cosine_matches_closed_forms() {
        let h = clamped_cosine_zh(6);
        let expect = [
            PI.sqrt() / 2.0,
            (PI / 3.0).sqrt(),
            (5.0 * PI).sqrt() / 8.0,
            0.0,
            -PI.sqrt() / 16.0,
        ];
        for (l, e) in expect.iter().enumerate() {
            assert!((h[l] - e).abs() < 1e-13, "l={l}: {} vs {e}", h[l]);
        }
    }

    #[test]
    fn phong_with_exponent_one_is_the_normalised_clamped_cosine() {
        let p = phong_lobe_zh(6, 1.0);
        let h = clamped_cosine_zh(6);
        for l in 0..6 {
            assert!((p[l] - h[l] / PI).abs() < 1e-13);
        }
        // Integrates to one: the DC coefficient is 1/√(4π).
        let p = phong_lobe_zh(4, 37.5);
        assert!((p[0] - 1.0 / crate::SQRT_4PI).abs() < 1e-9);
    }

    #[test]
    fn cap_visibility_reference_values_at_30_degrees() {
        // shexp.md step 2: n = 4, α = 30°.
        let g = cap_visibility_zh(4, 30f64.to_radians());
        let expect = [3.3074, -0.3837, -0.4290, -0.4030];
        for l in 0..4 {
            assert!((g[l] - expect[l]).abs() < 5e-5, "l={l}: {}", g[l]);
        }
    }

    #[test]
    fn cap_visibility_matches_brute_force_quadrature() {
        // Integrate 1 − [z > cos α] against Y_l0 with a fine midpoint rule in z.
        for alpha_deg in [1.0f64, 10.0, 30.0, 60.0, 89.0] {
            let alpha = alpha_deg.to_radians();
            let g = cap_visibility_zh(8, alpha);
            let n = 400_000;
            for l in 0..8 {
                let k = ((2 * l + 1) as f64 / (4.0 * PI)).sqrt();
                let h = (alpha.cos() + 1.0) / n as f64;
                let s: f64 = (0..n)
                    .map(|i| k * legendre(l, -1.0 + (i as f64 + 0.5) * h))
                    .sum();
                let q = 2.0 * PI * s * h;
                assert!(
                    (q - g[l]).abs() < 1e-9,
                    "α={alpha_deg} l={l}: {q} vs {}",
                    g[l]
                );
            }
        }
    }

    #[test]
    fn cosine_window_matches_the_published_weights() {
        let w = Window::shexp_default(4);
        let expect = [1.0, 0.981, 0.924, 0.831];
        for l in 0..4 {
            assert!((w.weight(l) - expect[l]).abs() < 5e-4);
        }
        assert_eq!(Window::Hanning { width: 4.0 }.weight(4), 0.0);
        assert_eq!(Window::None.weight(7), 1.0);
    }

    #[test]
    fn sphere_cap_angle_edge_cases() {
        assert_eq!(sphere_cap_angle(0.0, 1.0), 0.0);
        assert_eq!(sphere_cap_angle(-1.0, 1.0), 0.0);
        assert_eq!(sphere_cap_angle(1.0, 0.5), std::f32::consts::FRAC_PI_2);
        assert_eq!(sphere_cap_angle(1.0, 1.0), std::f32::consts::FRAC_PI_2);
        assert!((sphere_cap_angle(0.5, 1.0) - std::f32::consts::FRAC_PI_6).abs() < 1e-6);
        assert_eq!(sphere_cap_angle(1.0, f32::NAN), 0.0);
    }
}
