//! The per-receiver work of SHEXP, one receiver at a time (the scalar reference for
//! the SIMD frame kernel in [`crate::frame`]): cull and shrink each blocker, sum the
//! log visibilities, exponentiate; and the baselines that use the same culling.

use crate::cull::seen_cap;
use glam::Vec3;
use prt_geom::Sphere;
use prt_sh::{ExpMethod, MAX_COEFFS, SQRT_4PI, Shexp, experiment::multiply_by_cap, n_coeffs};

/// How a receiver's visibility is computed: the SHEXP methods and the baselines.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum VisibilityMethod {
    /// Log-space accumulation and one exponentiation (SHEXP).
    Shexp(ExpMethod),
    /// One SH product per blocker (shadow fields, Zhou et al. 2005).
    Products,
    /// No blockers: `g = u`.
    Unshadowed,
}

impl VisibilityMethod {
    /// A short label, e.g. `shexp-hyb` or `products`.
    pub fn label(&self) -> String {
        match self {
            VisibilityMethod::Shexp(m) => format!("shexp-{}", m.label().to_lowercase()),
            VisibilityMethod::Products => "products".into(),
            VisibilityMethod::Unshadowed => "unshadowed".into(),
        }
    }
}

/// Sums the log visibility of every sphere the receiver `(p, n)` sees into `f`
/// (`n²` coefficients, overwritten). Returns the number of spheres that survived culling.
pub fn accumulate_log(shexp: &Shexp, p: Vec3, n: Vec3, spheres: &[Sphere], f: &mut [f32]) -> usize {
    let nc = n_coeffs(shexp.n_bands());
    f[..nc].fill(0.0);
    let mut seen = 0;
    for s in spheres {
        if let Some(cap) = seen_cap(p, n, s.center, s.radius) {
            shexp
                .log_table
                .accumulate(cap.dir.to_array(), cap.alpha, None, &mut f[..nc]);
            seen += 1;
        }
    }
    seen
}

/// The product of the seen spheres' visibilities, one SH product per sphere.
pub fn product_visibility(shexp: &Shexp, p: Vec3, n: Vec3, spheres: &[Sphere], g: &mut [f32]) {
    let nc = n_coeffs(shexp.n_bands());
    g[..nc].fill(0.0);
    g[0] = SQRT_4PI as f32;
    for s in spheres {
        if let Some(cap) = seen_cap(p, n, s.center, s.radius) {
            multiply_by_cap(shexp, g, cap.dir.to_array(), cap.alpha.cos());
        }
    }
}

/// The receiver's SH visibility `g` by `method`.
pub fn receiver_visibility(
    shexp: &Shexp,
    method: VisibilityMethod,
    p: Vec3,
    n: Vec3,
    spheres: &[Sphere],
    g: &mut [f32],
) {
    let nc = n_coeffs(shexp.n_bands());
    match method {
        VisibilityMethod::Shexp(m) => {
            let mut f = [0.0f32; MAX_COEFFS];
            accumulate_log(shexp, p, n, spheres, &mut f);
            shexp.exp(m, &f[..nc], g);
        }
        VisibilityMethod::Products => product_visibility(shexp, p, n, spheres, g),
        VisibilityMethod::Unshadowed => {
            g[..nc].fill(0.0);
            g[0] = SQRT_4PI as f32;
        }
    }
}

/// Ambient occlusion from the spheres (the baseline of the dissertation's figures
/// 3.8–3.9): each seen cap removes the cosine-weighted fraction `sin²α · cos β` of the
/// hemisphere (exact for a cap wholly above the horizon at angle β from the normal),
/// combined multiplicatively. Shading is then the unshadowed irradiance times this.
pub fn ambient_occlusion(p: Vec3, n: Vec3, spheres: &[Sphere]) -> f32 {
    let mut open = 1.0f32;
    for s in spheres {
        if let Some(cap) = seen_cap(p, n, s.center, s.radius) {
            let sin_a = cap.alpha.sin();
            let occluded = (sin_a * sin_a * cap.dir.dot(n).max(0.0)).min(1.0);
            open *= 1.0 - occluded;
        }
    }
    open
}
