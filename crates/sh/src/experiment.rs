//! The blocker experiment of `shexp.md` test 10: random sets of spherical blockers
//! around one receiver, the exact (binary) product of their visibilities as ground
//! truth, and the two ways of approximating it that SHEXP compares:
//! per-blocker sequential SH products (the shadow-fields baseline, Zhou et al. 2005)
//! and log-space accumulation followed by one exponentiation.
//!
//! Used by the `prt sh-report` command, the benchmarks and the tests.

use crate::{MAX_COEFFS, SQRT_4PI, Shexp, eval_basis_reference, n_coeffs, rotate_zonal};
use std::f64::consts::PI;

/// One blocking sphere as the receiver sees it: the unit direction to its centre and
/// the half-angle of the cap it subtends.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct CapBlocker {
    /// Unit direction from the receiver to the sphere's centre.
    pub axis: [f32; 3],
    /// Cap half-angle `asin(r/d)` in radians.
    pub alpha: f32,
}

/// SplitMix64, so that experiments are reproducible from a seed without a dependency.
#[derive(Clone, Debug)]
pub struct SplitMix64(pub u64);

impl SplitMix64 {
    /// The next 64 random bits.
    pub fn next_u64(&mut self) -> u64 {
        self.0 = self.0.wrapping_add(0x9E37_79B9_7F4A_7C15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        z ^ (z >> 31)
    }

    /// Uniform in `[0, 1)`.
    pub fn uniform(&mut self) -> f64 {
        (self.next_u64() >> 11) as f64 / (1u64 << 53) as f64
    }
}

/// `k` blockers with directions uniform over the upper hemisphere (z > 0, what a
/// receiver with normal +z sees) and half-angles uniform in `alpha_range_deg`.
pub fn random_blockers(
    rng: &mut SplitMix64,
    k: usize,
    alpha_range_deg: (f64, f64),
) -> Vec<CapBlocker> {
    (0..k)
        .map(|_| {
            let z = rng.uniform();
            let r = (1.0 - z * z).sqrt();
            let phi = 2.0 * PI * rng.uniform();
            let alpha = alpha_range_deg.0 + (alpha_range_deg.1 - alpha_range_deg.0) * rng.uniform();
            CapBlocker {
                axis: [(r * phi.cos()) as f32, (r * phi.sin()) as f32, z as f32],
                alpha: alpha.to_radians() as f32,
            }
        })
        .collect()
}

/// Ground truth: the SH projection of the exact product of the blockers' binary
/// visibilities, on an equal-area `n_z × n_phi` midpoint grid (400 × 800 in the
/// design notes), in f64.
pub fn project_exact_visibility(
    n_bands: usize,
    blockers: &[CapBlocker],
    n_z: usize,
    n_phi: usize,
) -> Vec<f64> {
    let axes: Vec<([f64; 3], f64)> = blockers
        .iter()
        .map(|b| (b.axis.map(|c| c as f64), (b.alpha as f64).cos()))
        .collect();
    let w = 4.0 * PI / (n_z * n_phi) as f64;
    let mut out = vec![0.0; n_coeffs(n_bands)];
    for iz in 0..n_z {
        let z = 1.0 - 2.0 * (iz as f64 + 0.5) / n_z as f64;
        let r = (1.0 - z * z).sqrt();
        for ip in 0..n_phi {
            let phi = 2.0 * PI * (ip as f64 + 0.5) / n_phi as f64;
            let d = [r * phi.cos(), r * phi.sin(), z];
            let blocked = axes
                .iter()
                .any(|(a, c)| a[0] * d[0] + a[1] * d[1] + a[2] * d[2] > *c);
            if !blocked {
                // The f32 basis is accurate to ~1e-7: far below the errors measured here.
                let mut y = [0.0f32; MAX_COEFFS];
                crate::eval_basis(n_bands, d.map(|c| c as f32), &mut y);
                for (o, y) in out.iter_mut().zip(&y) {
                    *o += w * *y as f64;
                }
            }
        }
    }
    out
}

/// The per-band ZH coefficients of one cap's visibility from `cos α` in f32
/// (the closed form of [`crate::cap_visibility_zh`] with the Legendre recurrence).
#[inline]
pub fn cap_visibility_zh_f32(n_bands: usize, cos_alpha: f32, out: &mut [f32]) {
    let c = cos_alpha;
    let sqrt_pi = std::f32::consts::PI.sqrt();
    // P_{l-1}, P_l, P_{l+1} by Bonnet's recurrence.
    let (mut p_prev, mut p) = (1.0f32, c);
    out[0] = sqrt_pi * (1.0 + c);
    for l in 1..n_bands {
        let p_next = ((2 * l + 1) as f32 * c * p - l as f32 * p_prev) / (l + 1) as f32;
        out[l] = -(std::f32::consts::PI / (2 * l + 1) as f32).sqrt() * (p_prev - p_next);
        p_prev = p;
        p = p_next;
    }
}

/// Multiplies the running visibility `acc` (`n²` coefficients) by the visibility of one
/// cap of half-angle `acos(cos_alpha)` about the unit `axis`: closed-form ZH, zonal
/// rotation, one SH product. The step of every per-blocker product baseline.
#[inline]
pub fn multiply_by_cap(shexp: &Shexp, acc: &mut [f32], axis: [f32; 3], cos_alpha: f32) {
    let n = shexp.n_bands();
    let nc = n_coeffs(n);
    let mut zh = [0.0f32; crate::MAX_BANDS];
    let mut g = [0.0f32; MAX_COEFFS];
    let mut tmp = [0.0f32; MAX_COEFFS];
    cap_visibility_zh_f32(n, cos_alpha, &mut zh);
    rotate_zonal(&zh[..n], axis, &mut g[..nc]);
    shexp.tensor.product(&acc[..nc], &g[..nc], &mut tmp[..nc]);
    acc[..nc].copy_from_slice(&tmp[..nc]);
}

/// Baseline: multiplies the blockers' visibility vectors one after the other,
/// `g = g_1 * g_2 * … * g_K` (one SH product per blocker), writing `n²` coefficients.
pub fn sequential_products(shexp: &Shexp, blockers: &[CapBlocker], out: &mut [f32]) {
    let nc = n_coeffs(shexp.n_bands());
    out[..nc].fill(0.0);
    out[0] = SQRT_4PI as f32;
    for b in blockers {
        multiply_by_cap(shexp, out, b.axis, b.alpha.cos());
    }
}

/// SHEXP's accumulation: the sum of the blockers' log visibilities `F = Σ f_b`
/// (table lookup and ZH rotation per blocker, 8 blockers per SIMD step; no products).
pub fn accumulate_log(shexp: &Shexp, blockers: &[CapBlocker], out: &mut [f32]) {
    let nc = n_coeffs(shexp.n_bands());
    out[..nc].fill(0.0);
    let mut caps = [([0.0f32; 3], 0.0f32); 64];
    for chunk in blockers.chunks(64) {
        for (c, b) in caps.iter_mut().zip(chunk) {
            *c = (b.axis, b.alpha);
        }
        shexp
            .log_table
            .accumulate_batch(&caps[..chunk.len()], &mut out[..nc]);
    }
}

/// A sky-like test light: radiance 1 above the horizon (z > 0) and 0.2 below,
/// projected exactly enough (Gauss–Legendre 64 × 129) for any band count ≤ 8.
pub fn sky_light(n_bands: usize) -> Vec<f64> {
    let (zs, ws) = crate::linalg::gauss_legendre(64);
    let n_phi = 129;
    let mut out = vec![0.0; n_coeffs(n_bands)];
    // Split at the horizon: integrate each hemisphere with its own rule.
    for (lo, hi, radiance) in [(0.0, 1.0, 1.0), (-1.0, 0.0, 0.2)] {
        for (&t, &wt) in zs.iter().zip(&ws) {
            let z = lo + (hi - lo) * 0.5 * (t + 1.0);
            let wz = (hi - lo) * 0.5 * wt;
            let r = (1.0 - z * z).sqrt();
            for ip in 0..n_phi {
                let phi = 2.0 * PI * (ip as f64 + 0.5) / n_phi as f64;
                let w = radiance * wz * 2.0 * PI / n_phi as f64;
                for (o, y) in out.iter_mut().zip(eval_basis_reference(
                    n_bands,
                    [r * phi.cos(), r * phi.sin(), z],
                )) {
                    *o += w * y;
                }
            }
        }
    }
    out
}

/// The shading vector `LH(N) = H(N) * L` for normal +z (H the clamped cosine divided
/// by π, L windowed), so that exit radiance for albedo 1 is `LH · g`.
pub fn shading_vector(shexp: &Shexp, light: &[f64], window: crate::Window) -> Vec<f64> {
    let n = shexp.n_bands();
    let mut l = light.to_vec();
    for band in 0..n {
        for i in band * band..(band + 1) * (band + 1) {
            l[i] *= window.weight(band);
        }
    }
    let h_zh = crate::clamped_cosine_zh(n);
    let mut h = vec![0.0; n_coeffs(n)];
    for band in 0..n {
        h[crate::sh_index(band, 0)] = h_zh[band] / PI;
    }
    shexp.tensor.product_f64(&h, &l)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn f32_cap_visibility_matches_f64_closed_form() {
        for alpha in [0.0f64, 0.1, 0.5, 1.0, 1.5] {
            let g = crate::cap_visibility_zh(8, alpha);
            let mut o = [0.0f32; 8];
            cap_visibility_zh_f32(8, alpha.cos() as f32, &mut o);
            for l in 0..8 {
                assert!((o[l] as f64 - g[l]).abs() < 1e-5);
            }
        }
    }

    #[test]
    fn unoccluded_ground_truth_is_the_unit_function() {
        // The midpoint rule in z is exact for the constant (up to the f32 basis) and
        // O(1/n_z²) for the rest.
        let g = project_exact_visibility(4, &[], 100, 200);
        assert!((g[0] - SQRT_4PI).abs() < 1e-5, "f32 basis values: {}", g[0]);
        assert!(g[1..].iter().all(|x| x.abs() < 1e-3), "{g:?}");
    }

    #[test]
    fn sky_light_irradiance_matches_closed_form() {
        // Upward normal under L = 1 (z > 0), 0.2 (z < 0): ∫ L max(z,0)/π dω = 1 exactly,
        // and the band-limited (unwindowed) estimate is close to it.
        let shexp = Shexp::with_samples(8, 16);
        let lh = shading_vector(&shexp, &sky_light(8), crate::Window::None);
        let unit = {
            let mut u = vec![0.0; 64];
            u[0] = SQRT_4PI;
            u
        };
        let e: f64 = lh.iter().zip(&unit).map(|(a, b)| a * b).sum();
        assert!((e - 1.0).abs() < 0.03, "{e}");
    }
}

/// What [`compare_methods`] measures.
#[derive(Clone, Debug)]
pub struct CompareConfig {
    /// Band count (≤ 8).
    pub n_bands: usize,
    /// Blocker counts `K` to test, one table row group each.
    pub blocker_counts: Vec<usize>,
    /// Random configurations per `K`.
    pub trials: usize,
    /// Cap half-angle range in degrees.
    pub alpha_range_deg: (f64, f64),
    /// Ground-truth grid `(n_z, n_phi)`.
    pub grid: (usize, usize),
    /// Seed of the blocker configurations.
    pub seed: u64,
    /// The exponentiation methods to compare with the sequential products.
    pub methods: Vec<crate::ExpMethod>,
}

impl Default for CompareConfig {
    fn default() -> Self {
        use crate::ExpMethod::*;
        CompareConfig {
            n_bands: 4,
            blocker_counts: vec![8, 20, 40],
            trials: 30,
            alpha_range_deg: (3.0, 30.0),
            grid: (400, 800),
            seed: 1,
            methods: vec![
                Exact,
                Ol,
                Hyb { threshold: 0.25 },
                Ps2 {
                    threshold: crate::PS2_THRESHOLD,
                },
                PsStar {
                    terms: 4,
                    squarings: 2,
                },
            ],
        }
    }
}

/// One method's results for one blocker count.
#[derive(Clone, Debug)]
pub struct MethodResult {
    /// `"products"` or [`crate::ExpMethod::label`].
    pub label: String,
    /// Mean relative L2 error of the coefficients against the ground truth.
    pub coeff_error: f64,
    /// Mean relative error of the shaded value (sky light, normal +z).
    pub shading_error: f64,
    /// Median cost per receiver in microseconds (accumulation + exponentiation, or all
    /// the products), on the calling thread.
    pub micros_per_receiver: f64,
}

/// All methods for one blocker count.
#[derive(Clone, Debug)]
pub struct CompareRow {
    /// Blocker count `K`.
    pub n_blockers: usize,
    /// Mean `‖f̂‖` of the accumulated logs.
    pub mean_norm: f64,
    /// The sequential-product baseline first, then each exponentiation method.
    pub methods: Vec<MethodResult>,
}

/// Median seconds per call of `f`, over `reps` batches that each run for ≥ 0.2 ms.
fn time_per_call(mut f: impl FnMut(), reps: usize) -> f64 {
    let mut batch = 1usize;
    loop {
        let t = std::time::Instant::now();
        for _ in 0..batch {
            f();
        }
        if t.elapsed().as_secs_f64() > 2e-4 || batch > 1 << 20 {
            break;
        }
        batch *= 2;
    }
    let mut samples: Vec<f64> = (0..reps)
        .map(|_| {
            let t = std::time::Instant::now();
            for _ in 0..batch {
                f();
            }
            t.elapsed().as_secs_f64() / batch as f64
        })
        .collect();
    samples.sort_by(f64::total_cmp);
    samples[samples.len() / 2]
}

/// Runs `shexp.md` test 10: for each blocker count, random configurations, ground
/// truth by exact projection of the binary product, and each method's error and cost.
/// `progress` is called after each trial with `(done, total)`.
pub fn compare_methods(
    config: &CompareConfig,
    mut progress: impl FnMut(usize, usize),
) -> Vec<CompareRow> {
    let n = config.n_bands;
    let nc = n_coeffs(n);
    let shexp = Shexp::new(n);
    let lh = shading_vector(&shexp, &sky_light(n), crate::Window::None);
    let shade = |g: &[f64]| -> f64 { lh.iter().zip(g).map(|(a, b)| a * b).sum() };
    let mut rng = SplitMix64(config.seed);
    let total = config.blocker_counts.len() * config.trials;
    let mut done = 0;
    let mut rows = Vec::new();
    for &k in &config.blocker_counts {
        let n_methods = config.methods.len() + 1;
        let mut coeff = vec![0.0; n_methods];
        let mut shading = vec![0.0; n_methods];
        let mut times: Vec<Vec<f64>> = vec![Vec::new(); n_methods];
        let mut norm_sum = 0.0;
        for _ in 0..config.trials {
            let blockers = random_blockers(&mut rng, k, config.alpha_range_deg);
            let truth = project_exact_visibility(n, &blockers, config.grid.0, config.grid.1);
            let truth_shade = shade(&truth);
            let mut g = vec![0.0f32; nc];
            let mut record = |idx: usize, g: &[f32]| {
                let g: Vec<f64> = g.iter().map(|&x| x as f64).collect();
                let num: f64 = g.iter().zip(&truth).map(|(a, b)| (a - b).powi(2)).sum();
                let den: f64 = truth.iter().map(|b| b * b).sum();
                coeff[idx] += (num / den).sqrt();
                shading[idx] += (shade(&g) - truth_shade).abs() / truth_shade.abs().max(1e-12);
            };
            sequential_products(&shexp, &blockers, &mut g);
            record(0, &g);
            times[0].push(time_per_call(
                || sequential_products(&shexp, std::hint::black_box(&blockers), &mut g),
                5,
            ));
            let mut f = vec![0.0f32; nc];
            accumulate_log(&shexp, &blockers, &mut f);
            norm_sum += crate::exp::norm_without_dc(&f) as f64;
            for (mi, &method) in config.methods.iter().enumerate() {
                shexp.exp(method, &f, &mut g);
                record(mi + 1, &g);
                let reps = if method == crate::ExpMethod::Exact {
                    1
                } else {
                    5
                };
                times[mi + 1].push(time_per_call(
                    || {
                        accumulate_log(&shexp, std::hint::black_box(&blockers), &mut f);
                        shexp.exp(method, &f, &mut g);
                    },
                    reps,
                ));
            }
            done += 1;
            progress(done, total);
        }
        let t = config.trials as f64;
        let labels =
            std::iter::once("products".to_string()).chain(config.methods.iter().map(|m| m.label()));
        let methods = labels
            .enumerate()
            .map(|(i, label)| {
                times[i].sort_by(f64::total_cmp);
                MethodResult {
                    label,
                    coeff_error: coeff[i] / t,
                    shading_error: shading[i] / t,
                    micros_per_receiver: times[i][times[i].len() / 2] * 1e6,
                }
            })
            .collect();
        rows.push(CompareRow {
            n_blockers: k,
            mean_norm: norm_sum / t,
            methods,
        });
    }
    rows
}
