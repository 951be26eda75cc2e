//! Spherical-harmonic projection of lat-long maps with exact per-pixel solid angles.

use prt_scene::EnvironmentMap;
use prt_sh::{MAX_BANDS, ShLight};
use rayon::prelude::*;

/// The unit direction at lat-long coordinates `u` (column) and `z = cos θ` (row), in f64:
/// the convention of `prt_scene::latlong_direction` (top row +Y, +Z at `u = 0.5`, +X at
/// `u = 0.25`) parametrised by `cos θ` instead of `v = θ/π`, where the projection's
/// quadrature nodes lie. A test checks the two agree.
#[inline]
pub(crate) fn latlong_direction_f64(u: f64, z: f64) -> [f32; 3] {
    let sin_t = (1.0 - z * z).max(0.0).sqrt();
    // φ = atan2(x, z) = 2π(0.5 − u).
    let phi = 2.0 * std::f64::consts::PI * (0.5 - u);
    [
        (sin_t * phi.sin()) as f32,
        z as f32,
        (sin_t * phi.cos()) as f32,
    ]
}

/// The SH light of a lat-long map: RGB coefficients `L_i = ∫ L(ω) y_i(ω) dω`,
/// `n_bands²` of them (Sloan, Kautz, Snyder 2002, eq. 2), unwindowed (apply a window
/// with [`ShLight::windowed`]). This is the toolkit's one projection of an environment
/// map; check [`ShLight::is_finite`] before using the result of an untrusted map.
///
/// Each texel is taken as constant radiance over its footprint, so
/// `L_i = Σ_p L_p ∫_pixel y_i dω`. The footprint integral uses a 2×2 Gauss–Legendre
/// rule in `(cos θ, φ)`, the coordinates in which `dω = d(cos θ) dφ` is uniform: its
/// weights sum to the pixel's exact solid angle `(2π/W)(cos θ_j − cos θ_{j+1})` (so they
/// sum to exactly 4π over the map, and a constant map `c` projects to `(√(4π) c, 0, …)`),
/// zonal harmonics up to band 3 are integrated exactly, and the rest with error
/// `O(Δ⁴)` in the pixel size. (A one-point rule at pixel centres leaves `O(Δ²)` errors,
/// about 4e-4·c in `y_20` for a constant 128×64 map.)
///
/// Accumulates in f64, one partial sum per row summed in row order, so the result does
/// not depend on the thread count. Uses the basis of `prt-sh` (real, orthonormal, no
/// Condon–Shortley phase, polar axis +Z).
///
/// # Panics
/// If `n_bands > 8` or the map's texel count is not `width × height`.
pub fn project_sh(map: &EnvironmentMap, n_bands: usize) -> ShLight {
    assert!(
        n_bands <= MAX_BANDS,
        "project_sh supports at most {MAX_BANDS} bands, got {n_bands}"
    );
    assert_eq!(
        map.texels.len(),
        map.width as usize * map.height as usize,
        "texel count"
    );
    let nc = n_bands * n_bands;
    let (w, h) = (map.width, map.height);
    // Two-point Gauss–Legendre nodes on [0, 1]: 1/2 ∓ 1/(2√3), weights 1/2 each.
    let g = [0.5 - 0.5 / 3f64.sqrt(), 0.5 + 0.5 / 3f64.sqrt()];
    let dphi = 2.0 * std::f64::consts::PI / f64::from(w);
    let rows: Vec<Vec<[f64; 3]>> = (0..h)
        .into_par_iter()
        .map(|j| {
            let pi = std::f64::consts::PI;
            let z0 = (pi * f64::from(j) / f64::from(h)).cos();
            let z1 = (pi * f64::from(j + 1) / f64::from(h)).cos();
            // Each of the four nodes carries a quarter of the pixel's solid angle.
            let quarter = 0.25 * (z0 - z1) * dphi;
            let mut acc = vec![[0.0f64; 3]; nc];
            let mut basis_sum = vec![0.0f64; nc];
            let mut y = [0.0f32; MAX_BANDS * MAX_BANDS];
            for i in 0..w {
                basis_sum.iter_mut().for_each(|b| *b = 0.0);
                for gz in g {
                    let z = z0 + (z1 - z0) * gz;
                    for gp in g {
                        let u = (f64::from(i) + gp) / f64::from(w);
                        let d = latlong_direction_f64(u, z);
                        prt_sh::eval_basis(n_bands, d, &mut y);
                        for (b, &yk) in basis_sum.iter_mut().zip(&y[..nc]) {
                            *b += f64::from(yk);
                        }
                    }
                }
                let l = map.texels[(j * w + i) as usize];
                for (a, &b) in acc.iter_mut().zip(&basis_sum) {
                    for c in 0..3 {
                        a[c] += b * f64::from(l[c]);
                    }
                }
            }
            acc.iter().map(|a| a.map(|x| x * quarter)).collect()
        })
        .collect();
    let mut total = vec![[0.0f64; 3]; nc];
    for row in &rows {
        for (t, r) in total.iter_mut().zip(row) {
            for c in 0..3 {
                t[c] += r[c];
            }
        }
    }
    ShLight::from_channels(std::array::from_fn(|c| {
        total.iter().map(|t| t[c] as f32).collect()
    }))
}

/// A `width × height` lat-long map of the light's reconstruction `Σ_i L_i y_i(ω)`
/// ([`ShLight::eval`]) at pixel centres (negative lobes are kept: the result may fail
/// [`EnvironmentMap::validate`]).
pub fn eval_sh_map(light: &ShLight, width: u32, height: u32) -> EnvironmentMap {
    EnvironmentMap::from_fn(width, height, |d| light.eval(d.to_array()))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn f64_and_f32_lat_long_mappings_agree() {
        // The projection's f64 mapping (by cos θ) and prt-scene's f32 mapping (by v) must
        // be the same convention: compare at pixel centres and at the rows' edges.
        let (w, h) = (64u32, 32u32);
        for j in 0..=2 * h {
            let v = f64::from(j) / f64::from(2 * h);
            let z = (std::f64::consts::PI * v).cos();
            for i in 0..=2 * w {
                let u = f64::from(i) / f64::from(2 * w);
                let a = prt_scene::latlong_direction(u as f32, v as f32);
                let b = glam::Vec3::from(latlong_direction_f64(u, z));
                // f32 trigonometry of prt-scene: a few ulps.
                assert!((a - b).length() < 1e-6, "({u}, {v}): {a} vs {b}");
                if j > 0 && j < 2 * h {
                    let (su, sv) = prt_scene::latlong_uv(b);
                    let du = (f64::from(su) - u).rem_euclid(1.0);
                    assert!(du.min(1.0 - du) < 1e-6 && (f64::from(sv) - v).abs() < 1e-6);
                }
            }
        }
        // The quadrature's weights are the pixels' exact solid angles (prt-scene's).
        for j in 0..h {
            let pi = std::f64::consts::PI;
            let z0 = (pi * f64::from(j) / f64::from(h)).cos();
            let z1 = (pi * f64::from(j + 1) / f64::from(h)).cos();
            let dw = (z0 - z1) * 2.0 * pi / f64::from(w);
            assert!((dw - prt_scene::latlong_pixel_solid_angle(j, w, h)).abs() < 1e-15);
        }
    }
}
