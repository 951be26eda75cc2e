//! The zonal SH log of single-sphere visibility as a piecewise polynomial, for SIMD
//! kernels that look coefficients up with register permutes instead of memory gathers.
//!
//! [`crate::LogCapTable`] samples `f_l(α)` at 1,024 uniform angles and interpolates
//! linearly; a 16-lane kernel then needs two gathers per band and lane block, which cost
//! about half of a SHEXP frame on AVX-512. This is the same function (the `log*` of the
//! cap's projected visibility, with the eigenvalue clamp of [`crate::exp::LOG_EPSILON`]),
//! stored as [`SEGMENTS`] polynomials of degree [`DEGREE`] in `x = 1 − cos α ∈ [0, 1]`,
//! small enough that every coefficient of a band sits in two 16-float registers.
//!
//! Why `x = 1 − cos α`: the cap's visibility ZH is a polynomial in `cos α`, so `f` is
//! analytic in `x` except where the clamp switches an eigenvalue on or off (a kink: the
//! slope jumps). Polynomials cannot follow a kink, so the build finds every kink (where
//! the set of clamped eigenvalues, or the block holding `λ_max`, changes) by bisection
//! and puts a segment boundary there; between kinks segments are uniform in `x`. For
//! small caps `f ≈ −k·x`, which a polynomial in `x` follows exactly, and SIMD callers get
//! `x` without `asin`: `x = sin²α / (1 + cos α)` (no cancellation for small α).
//!
//! Built in f64 from [`crate::tables::log_zonal`] by least squares on Chebyshev nodes per
//! segment; [`LogCapPoly::max_error`] is the largest deviation from it, measured at build
//! time on points between the nodes. This is our implementation choice, not the
//! dissertation's (which tabulates in α, as `LogCapTable` does).

use crate::{
    TripleProduct, cap_visibility_zh,
    rotate::zonal_rotation_scale,
    tables::{log_zonal, zonal_blocks},
};

/// Polynomial segments over `x ∈ [0, 1]` (two 16-float registers per coefficient).
pub const SEGMENTS: usize = 32;
/// Polynomial degree per segment.
pub const DEGREE: usize = 4;

/// `f_l` as piecewise polynomials in `x = 1 − cos α`, premultiplied like
/// [`crate::LogCapTable::rotated_rows`] by the ZH rotation factor `√(4π/(2l+1))`.
///
/// Segment `s` covers `[starts[s], starts[s+1])`; its polynomial is in the offset
/// `d = x − starts[s]`. Segments are placed adaptively: first at the kinks, then by
/// halving the segment with the largest error until there are [`SEGMENTS`].
#[derive(Clone, Debug)]
pub struct LogCapPoly {
    n_bands: usize,
    /// Segment starts in `x`, increasing, `starts[0] = 0`.
    starts: Vec<f32>,
    /// `coeffs[(l·(DEGREE+1) + k)·SEGMENTS + s]`: coefficient of `d^k` of band `l` on
    /// segment `s`.
    coeffs: Vec<f32>,
    /// Largest |polynomial − exact| over all bands, in the rotated (premultiplied) scale.
    max_error: f64,
    /// The kinks found, in `x`.
    kinks: Vec<f64>,
}

/// Which eigenvalues the log clamps at `α`, and which block holds `λ_max`: the log is
/// analytic in `x` wherever this does not change.
fn clamp_signature(tp: &TripleProduct, alpha: f64, epsilon: f64) -> (usize, Vec<bool>) {
    let blocks = zonal_blocks(tp, &cap_visibility_zh(tp.n_bands(), alpha));
    let (argmax, lambda_max) = blocks.iter().map(|b| b.max_value()).enumerate().fold(
        (0, f64::NEG_INFINITY),
        |best, (m, v)| {
            if v > best.1 { (m, v) } else { best }
        },
    );
    let floor = epsilon * lambda_max;
    let mut block0 = blocks[0].values.clone();
    block0.sort_by(f64::total_cmp);
    (argmax, block0.iter().map(|&l| l < floor).collect())
}

/// `f(x)`, unscaled, exactly (f64).
fn exact(tp: &TripleProduct, x: f64, epsilon: f64) -> Vec<f64> {
    let c = (1.0 - x).clamp(-1.0, 1.0);
    let alpha = c.acos();
    if alpha == 0.0 {
        return vec![0.0; tp.n_bands()];
    }
    log_zonal(tp, &cap_visibility_zh(tp.n_bands(), alpha), epsilon)
}

/// Solves the small dense system `a·c = b` (row-major `n×n`) by Gaussian elimination
/// with partial pivoting.
fn solve(mut a: Vec<f64>, mut b: Vec<f64>, n: usize) -> Vec<f64> {
    for i in 0..n {
        let p = (i..n)
            .max_by(|&r, &s| a[r * n + i].abs().total_cmp(&a[s * n + i].abs()))
            .unwrap_or(i);
        if p != i {
            for k in 0..n {
                a.swap(i * n + k, p * n + k);
            }
            b.swap(i, p);
        }
        let d = a[i * n + i];
        for r in i + 1..n {
            let f = a[r * n + i] / d;
            for k in i..n {
                a[r * n + k] -= f * a[i * n + k];
            }
            b[r] -= f * b[i];
        }
    }
    for i in (0..n).rev() {
        let mut s = b[i];
        for k in i + 1..n {
            s -= a[i * n + k] * b[k];
        }
        b[i] = s / a[i * n + i];
    }
    b
}

/// Check points per segment for the fit's error (between its nodes).
const CHECKS: usize = 12;

/// One segment's least-squares fit.
struct Segment {
    lo: f64,
    hi: f64,
    /// `coeffs[l][k]`: of `(x − lo)^k`, rotated scale.
    coeffs: Vec<[f64; DEGREE + 1]>,
    /// Largest |fit − exact| over the check points (f64 evaluation).
    error: f64,
}

impl Segment {
    /// Least squares on Chebyshev nodes of `[lo, hi]`, in the local `t = (x − lo)/(hi − lo)`
    /// (well conditioned), then re-expressed in `d = x − lo`.
    fn fit(tp: &TripleProduct, epsilon: f64, lo: f64, hi: f64) -> Segment {
        const NODES: usize = 16;
        let n = tp.n_bands();
        let nk = DEGREE + 1;
        let w = hi - lo;
        let mut ata = vec![0.0; nk * nk];
        let mut atb = vec![vec![0.0; nk]; n];
        for q in 0..NODES {
            let t =
                0.5 - 0.5 * ((2 * q + 1) as f64 * std::f64::consts::PI / (2 * NODES) as f64).cos();
            let f = exact(tp, lo + w * t, epsilon);
            let pw: Vec<f64> = (0..nk).map(|k| t.powi(k as i32)).collect();
            for a in 0..nk {
                for b in 0..nk {
                    ata[a * nk + b] += pw[a] * pw[b];
                }
                for l in 0..n {
                    atb[l][a] += pw[a] * f[l];
                }
            }
        }
        let coeffs: Vec<[f64; DEGREE + 1]> = atb
            .into_iter()
            .enumerate()
            .map(|(l, rhs)| {
                let c = solve(ata.clone(), rhs, nk);
                let scale = zonal_rotation_scale(l) as f64;
                std::array::from_fn(|k| c[k] * scale / w.powi(k as i32))
            })
            .collect();
        let mut error = 0.0f64;
        for q in 0..=CHECKS {
            let d = w * (q as f64 + 0.5) / (CHECKS + 1) as f64;
            let f = exact(tp, lo + d, epsilon);
            for l in 0..n {
                let v = coeffs[l].iter().rev().fold(0.0, |v, &c| v * d + c);
                error = error.max((v - f[l] * zonal_rotation_scale(l) as f64).abs());
            }
        }
        Segment {
            lo,
            hi,
            coeffs,
            error,
        }
    }
}

impl LogCapPoly {
    /// Builds the polynomials for `tp`'s band count with eigenvalue clamp `epsilon`.
    /// Returns `None` when the log has more than `SEGMENTS − 1` kinks (callers then
    /// use [`crate::LogCapTable`]).
    pub fn build(tp: &TripleProduct, epsilon: f64) -> Option<Self> {
        let n = tp.n_bands();
        // Kinks: scan x on a grid, bisect every change of the clamp signature.
        const SCAN: usize = 512;
        let sig = |x: f64| clamp_signature(tp, (1.0 - x).clamp(-1.0, 1.0).acos(), epsilon);
        let mut kinks = Vec::new();
        let mut prev = sig(1.0 / (4 * SCAN) as f64);
        let mut prev_x = 1.0 / (4 * SCAN) as f64;
        for j in 1..=SCAN {
            let x = j as f64 / SCAN as f64;
            let s = sig(x);
            if s != prev {
                let (mut lo, mut hi) = (prev_x, x);
                for _ in 0..48 {
                    let mid = 0.5 * (lo + hi);
                    if sig(mid) == prev {
                        lo = mid;
                    } else {
                        hi = mid;
                    }
                }
                kinks.push(0.5 * (lo + hi));
            }
            prev = s;
            prev_x = x;
        }
        if kinks.len() + 1 > SEGMENTS {
            return None;
        }
        let mut bounds = vec![0.0];
        bounds.extend(&kinks);
        bounds.push(1.0);
        let mut segs: Vec<Segment> = bounds
            .windows(2)
            .map(|w| Segment::fit(tp, epsilon, w[0], w[1]))
            .collect();
        while segs.len() < SEGMENTS {
            let worst = (0..segs.len())
                .max_by(|&a, &b| segs[a].error.total_cmp(&segs[b].error))
                .unwrap_or(0);
            let Segment { lo, hi, .. } = segs[worst];
            let mid = 0.5 * (lo + hi);
            segs[worst] = Segment::fit(tp, epsilon, lo, mid);
            segs.insert(worst + 1, Segment::fit(tp, epsilon, mid, hi));
        }
        let mut poly = LogCapPoly {
            n_bands: n,
            starts: segs.iter().map(|s| s.lo as f32).collect(),
            coeffs: vec![0.0; n * (DEGREE + 1) * SEGMENTS],
            max_error: 0.0,
            kinks,
        };
        poly.starts[0] = 0.0;
        for (si, seg) in segs.iter().enumerate() {
            for l in 0..n {
                for k in 0..=DEGREE {
                    poly.coeffs[(l * (DEGREE + 1) + k) * SEGMENTS + si] = seg.coeffs[l][k] as f32;
                }
            }
        }
        // The error through the f32 evaluation the kernels do, between the fit's nodes.
        let mut worst = 0.0f64;
        let mut out = vec![0.0f32; n];
        for seg in &segs {
            for q in 0..=CHECKS {
                let x = seg.lo + (seg.hi - seg.lo) * q as f64 / CHECKS as f64;
                let f = exact(tp, x, epsilon);
                poly.eval(x as f32, &mut out);
                for l in 0..n {
                    let want = f[l] * zonal_rotation_scale(l) as f64;
                    worst = worst.max((out[l] as f64 - want).abs());
                }
            }
        }
        poly.max_error = worst;
        Some(poly)
    }

    /// Band count.
    #[inline]
    pub fn n_bands(&self) -> usize {
        self.n_bands
    }

    /// Largest |polynomial − exact f64 log| found at build time, over all bands, in the
    /// rotated scale of [`crate::LogCapTable::rotated_rows`].
    pub fn max_error(&self) -> f64 {
        self.max_error
    }

    /// The kinks of the log in `x = 1 − cos α` (segment boundaries).
    pub fn kinks(&self) -> &[f64] {
        &self.kinks
    }

    /// The start of every segment in `x` (increasing, the first is 0): what SIMD kernels
    /// search.
    #[inline]
    pub fn starts(&self) -> &[f32] {
        &self.starts
    }

    /// The [`SEGMENTS`] coefficients of `t^k` of band `l` (one per segment).
    #[inline]
    pub fn coefficients(&self, l: usize, k: usize) -> &[f32] {
        let at = (l * (DEGREE + 1) + k) * SEGMENTS;
        &self.coeffs[at..at + SEGMENTS]
    }

    /// The segment of `x` (`x` clamped to [0, 1]) and the offset `d = x − start`, with the
    /// arithmetic of the SIMD kernels: a branch-free binary search over the starts (the
    /// number of starts after the first that are `≤ x`).
    #[inline]
    pub fn locate(&self, x: f32) -> (usize, f32) {
        let x = x.clamp(0.0, 1.0);
        let mut s = 0;
        let mut step = SEGMENTS / 2;
        while step > 0 {
            if x >= self.starts[s + step] {
                s += step;
            }
            step /= 2;
        }
        (s, x - self.starts[s])
    }

    /// `f_l(x)` for every band (rotated scale), by Horner's rule with fused multiply-adds,
    /// the SIMD kernels' arithmetic.
    pub fn eval(&self, x: f32, out: &mut [f32]) {
        let (s, d) = self.locate(x);
        for (l, o) in out.iter_mut().enumerate().take(self.n_bands) {
            let mut v = self.coefficients(l, DEGREE)[s];
            for k in (0..DEGREE).rev() {
                v = v.mul_add(d, self.coefficients(l, k)[s]);
            }
            *o = v;
        }
    }
}

/// `x = 1 − cos α` from `sin α ∈ [0, 1]`, as the SIMD kernels compute it:
/// `1 − √(1 − sin²α)`. For small caps this cancels, but the absolute error of `x` stays
/// below 1.2e-7, and `f ≈ −k·x` there with `k < 10`: ≤ 1.2e-6 in the log.
#[inline]
pub fn x_of_sin(sin_a: f32) -> f32 {
    1.0 - (1.0 - sin_a * sin_a).max(0.0).sqrt()
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::{LogCapTable, exp::LOG_EPSILON};

    /// Largest deviation from the exact f64 log the polynomials may have, in the rotated
    /// scale: measured 1.8e-6 (2 bands) to 4.1e-5 (8 bands) at the build's check points and
    /// 8e-5 on random angles through f32 `sin α` (4 and 6 bands), where the α table's
    /// linear interpolation is 4.4e-4 (it is 2.6e-3 right at the kink).
    const TOL_POLY: f64 = 2e-4;

    #[test]
    fn polynomials_follow_the_exact_log_at_every_band_count() {
        for n in 2..=8 {
            let tp = TripleProduct::new(n);
            let poly = LogCapPoly::build(&tp, LOG_EPSILON).expect("few kinks");
            println!(
                "{n} bands: {} kinks at x = {:?}, max error {:.2e}",
                poly.kinks().len(),
                poly.kinks(),
                poly.max_error()
            );
            assert!(
                poly.max_error() <= TOL_POLY,
                "{n} bands: {:.2e}",
                poly.max_error()
            );
        }
    }

    #[test]
    fn polynomials_are_at_least_as_close_as_the_alpha_table() {
        // On random angles, independent of the build's check points.
        for n in [4usize, 6] {
            let tp = TripleProduct::new(n);
            let poly = LogCapPoly::build(&tp, LOG_EPSILON).expect("few kinks");
            let table = LogCapTable::build(&tp, 1024, LOG_EPSILON);
            let mut rng = 0x9e37_79b9_7f4a_7c15u64;
            let (mut e_poly, mut e_table) = (0.0f64, 0.0f64);
            let (mut a, mut b) = (vec![0.0f32; n], vec![0.0f32; n]);
            for _ in 0..400 {
                rng ^= rng << 13;
                rng ^= rng >> 7;
                rng ^= rng << 17;
                let alpha = (rng >> 11) as f64 / (1u64 << 53) as f64 * std::f64::consts::FRAC_PI_2;
                let f = log_zonal(&tp, &cap_visibility_zh(n, alpha), LOG_EPSILON);
                poly.eval(x_of_sin(alpha.sin() as f32), &mut a);
                table.lookup(alpha as f32, &mut b);
                for l in 0..n {
                    let s = zonal_rotation_scale(l) as f64;
                    e_poly = e_poly.max((a[l] as f64 - f[l] * s).abs());
                    e_table = e_table.max((b[l] as f64 * s - f[l] * s).abs());
                }
            }
            println!("{n} bands: max error polynomial {e_poly:.2e}, α table {e_table:.2e}");
            assert!(e_poly <= TOL_POLY);
            assert!(
                e_poly <= e_table * 1.5 + 1e-5,
                "{e_poly:.2e} vs {e_table:.2e}"
            );
        }
    }

    #[test]
    fn x_of_sin_is_one_minus_cos() {
        for s in [0.0f32, 1e-4, 0.01, 0.3, 0.7, 0.99, 1.0] {
            let want = 1.0 - (1.0 - (s as f64).powi(2)).sqrt();
            assert!((x_of_sin(s) as f64 - want).abs() <= 1.2e-7, "{s}");
        }
    }
}
