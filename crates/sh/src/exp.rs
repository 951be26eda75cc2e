//! SH exponentiation and logarithm (Ren et al. 2006, section 4).
//!
//! `exp*(f) = Σ_k f^{*k}/k! = exp(M_f) u` is the SH projection of `e^{f(ω)}` computed
//! with truncated products only, so that `exp*(Σ_b log*(g_b))` approximates the
//! product `g_1 * g_2 * …` of many visibility functions with one exponentiation.
//!
//! Every fast method here isolates the DC term exactly:
//! `exp*(f) = e^{f_0/√(4π)} · exp*(f̂)` with `f̂ = f − f_0 y_0`, because a constant
//! commutes with everything. (Both public GLSL implementations write `√(4/π)`, which
//! darkens a single 30° blocker by 20%; see `shexp.md` pitfall 1.)
//!
//! | method | function | cost beyond DC isolation |
//! |---|---|---|
//! | exact (eigen, f64) | [`exp_exact`] | one n²×n² eigen decomposition: reference only |
//! | PS, `K` terms | [`exp_ps`] | `K − 1` products (Horner) |
//! | PS*-2 (the dissertation's, fig. 3.11), threshold `T` | [`exp_ps2`] | no products; `k = ⌈log₂(‖f̂‖/T)⌉` squarings |
//! | PS*, `K` terms, `s` squarings (ours; `K = 4, s = 2` is `ps4-fixed2`) | [`exp_ps_star`] | `K − 1` products + `s` squarings |
//! | OL | [`exp_ol`] | one norm, one table lookup, `n²` multiplies |
//! | HYB, threshold `T` | [`exp_hyb`] | OL on `f̂/2^k` + `k = ⌈log₂(‖f̂‖/T)⌉` squarings |
//!
//! The logarithm [`log_exact`] uses `M_g = R Λ Rᵀ`, clamps `λ ← max(λ, ε λ_max)` with
//! `ε = 0.02` (ringing makes some eigenvalues ≤ 0), and returns
//! `R · q(Λ) · Rᵀ (g − u)` with `q(x) = ln x / (x − 1)`, which equals `R ln(Λ) Rᵀ u`
//! but is better conditioned.

use crate::{
    LogCapTable, MAX_COEFFS, OlTable, SQRT_4PI, TripleProduct, linalg::symmetric_eigen, n_coeffs,
};

/// The eigenvalue clamp of the SH logarithm: `λ ← max(λ, LOG_EPSILON · λ_max)`.
pub const LOG_EPSILON: f64 = 0.02;

/// `q(x) = ln x / (x − 1)`, continuous at `x = 1` (where it is 1).
#[inline]
pub fn log_ratio(x: f64) -> f64 {
    let d = x - 1.0;
    if d.abs() < 1e-6 {
        // Taylor series: 1 − d/2 + d²/3.
        1.0 - d / 2.0 + d * d / 3.0
    } else {
        x.ln() / d
    }
}

/// Splits off the DC term: returns `e^{f_0/√(4π)}` and writes `f̂` (f with `f_0 = 0`)
/// into `f_hat`.
#[inline]
pub fn split_dc(f: &[f32], f_hat: &mut [f32]) -> f32 {
    f_hat[..f.len()].copy_from_slice(f);
    f_hat[0] = 0.0;
    (f[0] / SQRT_4PI as f32).exp()
}

/// The L2 norm of the non-DC coefficients `‖f̂‖`.
#[inline]
pub fn norm_without_dc(f: &[f32]) -> f32 {
    f[1..].iter().map(|x| x * x).sum::<f32>().sqrt()
}

/// Exact `exp*(f)` by eigen decomposition of the product matrix, in f64.
pub fn exp_exact_f64(tp: &TripleProduct, f: &[f64]) -> Vec<f64> {
    let nc = n_coeffs(tp.n_bands());
    let m = tp.product_matrix(f);
    let e = symmetric_eigen(&m, nc);
    let mut u = vec![0.0; nc];
    u[0] = SQRT_4PI;
    e.apply_function(f64::exp, &u)
}

/// Exact `exp*(f)` (f32 in and out, f64 inside). The reference for every fast method.
pub fn exp_exact(tp: &TripleProduct, f: &[f32]) -> Vec<f32> {
    let f: Vec<f64> = f.iter().map(|&x| x as f64).collect();
    exp_exact_f64(tp, &f)
        .into_iter()
        .map(|x| x as f32)
        .collect()
}

/// `log*(g)` with the eigenvalue clamp `ε` ([`LOG_EPSILON`] is the published value), in f64.
pub fn log_exact_f64(tp: &TripleProduct, g: &[f64], epsilon: f64) -> Vec<f64> {
    let nc = n_coeffs(tp.n_bands());
    let m = tp.product_matrix(g);
    let e = symmetric_eigen(&m, nc);
    let floor = epsilon * e.max_value();
    let mut g_minus_u = g.to_vec();
    g_minus_u[0] -= SQRT_4PI;
    e.apply_function(|l| log_ratio(l.max(floor)), &g_minus_u)
}

/// `log*(g)` (f32 in and out, f64 inside).
pub fn log_exact(tp: &TripleProduct, g: &[f32], epsilon: f64) -> Vec<f32> {
    let g: Vec<f64> = g.iter().map(|&x| x as f64).collect();
    log_exact_f64(tp, &g, epsilon)
        .into_iter()
        .map(|x| x as f32)
        .collect()
}

/// The default threshold of [`exp_ps2`]: half of HYB's published 0.25.
///
/// Why half: the two-term series `u + x` is a worse linear approximation of `exp*(x)`
/// than OL's optimal `a u + b x` at the same `‖x‖` (its error is the whole
/// `x*x/2 + …` tail, ≈ `‖x‖²/2`), so it needs one more halving to reach HYB's accuracy.
/// One more halving per receiver is also what the dissertation's fig. 3.11 counts
/// (bunny, 63 spheres, 16,384 receivers): 45,518 PS*-2 squarings (2.78 per receiver)
/// against 30,784 for HYB at `T = 0.25` (1.88 per receiver): +0.90 per receiver.
pub const PS2_THRESHOLD: f32 = 0.125;

/// PS*-2 as the dissertation defines it (fig. 3.11; the number after "PS" counts series
/// terms: PS-21 has `#prod = 327,680 = 20 × 16,384`, one product per term beyond the
/// first on 16,384 receivers): the **two-term** series `u + f̂/2^k` (the scaled `f̂` with
/// the constant added to its DC only; no SH product at all) followed by `k` squarings,
/// with `k` chosen per receiver from `‖f̂‖` by the same rule as HYB,
/// `k = max(0, ⌈log₂(‖f̂‖/T)⌉)` ([`hyb_squarings`]), so that the series sees
/// `‖f̂‖/2^k ≤ T`; then the exact DC factor `e^{f_0/√4π}`. This is
/// `e^{f_0/√4π} (1 + f̂/2^k)^{*2^k}`, the compound-interest limit of `exp`.
///
/// The seed text of the dissertation (fig. 3.11, badly extracted) reads:
/// "(b) PS-21(CPU) … (d) HYB(GPU) (e) PS*-2(CPU) / #prod=494,790; #prod=327,680; #prod=0;
/// #prod=0; #prod=0; / #squares=0; #squares=0; #squares=0; #squares=30,784;
/// #squares=45,518; / 2.47Hz 3.27Hz 90.4Hz 82.6Hz 7.53Hz" and "Bunny 63"; its
/// scaling-and-squaring rule is not legible there beyond these counts, so the threshold
/// rule is HYB's and its value [`PS2_THRESHOLD`] is chosen as stated there.
pub fn exp_ps2(tp: &TripleProduct, f: &[f32], threshold: f32, out: &mut [f32]) {
    let nc = n_coeffs(tp.n_bands());
    let k = hyb_squarings(norm_without_dc(&f[..nc]), threshold);
    let dc = (f[0] / SQRT_4PI as f32).exp();
    let scale = 0.5f32.powi(k as i32);
    out[0] = SQRT_4PI as f32;
    for i in 1..nc {
        out[i] = f[i] * scale;
    }
    tp.square_n_times(&mut out[..nc], k);
    for c in &mut out[..nc] {
        *c *= dc;
    }
}

/// Product series with DC isolation: `e^{f_0/√4π} · Σ_{k<K} f̂^{*k}/k!`, evaluated by
/// Horner's rule with `K − 1` products. Diverges quickly for large `‖f̂‖`; see
/// [`exp_ps_star`]. `n_terms ≥ 1`.
pub fn exp_ps(tp: &TripleProduct, f: &[f32], n_terms: u32, out: &mut [f32]) {
    exp_ps_star(tp, f, n_terms, 0, out);
}

/// PS* with a fixed squaring count (ours, not the dissertation's PS*-2, which is
/// [`exp_ps2`]): DC isolation, scaling `f̂ / 2^s`, a `K`-term product series (`K − 1`
/// products), then `s` squarings: `exp*(f) = e^{f_0/√4π} (exp*(f̂/2^s))^{*2^s}`.
/// With `s` fixed the series sees `‖f̂‖/2^s` unbounded and diverges on heavily occluded
/// receivers; [`ExpMethod::PsAdaptive`] picks `s` per receiver instead.
pub fn exp_ps_star(tp: &TripleProduct, f: &[f32], n_terms: u32, n_squarings: u32, out: &mut [f32]) {
    let nc = n_coeffs(tp.n_bands());
    let mut x = [0.0f32; MAX_COEFFS];
    let dc = split_dc(&f[..nc], &mut x);
    let scale = 0.5f32.powi(n_squarings.min(MAX_SQUARINGS) as i32);
    for c in &mut x[..nc] {
        *c *= scale;
    }
    product_series(tp, &x[..nc], n_terms.max(1), &mut out[..nc]);
    tp.square_n_times(&mut out[..nc], n_squarings.min(MAX_SQUARINGS));
    for c in &mut out[..nc] {
        *c *= dc;
    }
}

/// `Σ_{k<K} x^{*k}/k!` by Horner: `p ← u + (x * p)/k` for `k = K−1 … 1`.
fn product_series(tp: &TripleProduct, x: &[f32], n_terms: u32, out: &mut [f32]) {
    let nc = x.len();
    let mut p = [0.0f32; MAX_COEFFS];
    p[0] = SQRT_4PI as f32;
    let mut t = [0.0f32; MAX_COEFFS];
    for k in (1..n_terms).rev() {
        tp.product(x, &p[..nc], &mut t[..nc]);
        let inv = 1.0 / k as f32;
        for i in 0..nc {
            p[i] = t[i] * inv;
        }
        p[0] += SQRT_4PI as f32;
    }
    out.copy_from_slice(&p[..nc]);
}

/// OL, the optimal linear approximation: `exp*(f̂) ≈ a(‖f̂‖) u + b(‖f̂‖) f̂`, times the
/// exact DC factor. No SH products. Beyond the table's range (`‖f̂‖ >`
/// [`OlTable::norm_max`]) the lookup clamps, and the error grows: use [`exp_hyb`].
#[inline]
pub fn exp_ol(table: &OlTable, f: &[f32], out: &mut [f32]) {
    let nc = f.len();
    let dc = (f[0] / SQRT_4PI as f32).exp();
    let norm = norm_without_dc(f);
    let (a, b) = table.lookup(norm);
    let bd = b * dc;
    out[0] = a * dc * SQRT_4PI as f32;
    for i in 1..nc {
        out[i] = bd * f[i];
    }
}

/// The most squarings any method performs: `2^30` is far beyond any real `‖f̂‖/T`, and
/// the bound keeps a zero or tiny threshold from asking for billions of squarings.
pub const MAX_SQUARINGS: u32 = 30;

/// The number of squarings HYB uses: `k = max(0, ⌈log₂(‖f̂‖/T)⌉)`, at most
/// [`MAX_SQUARINGS`]. A non-positive or non-finite threshold, or a non-finite norm,
/// gives 0.
#[inline]
pub fn hyb_squarings(norm: f32, threshold: f32) -> u32 {
    if !(threshold > 0.0 && threshold.is_finite()) || norm <= threshold || !norm.is_finite() {
        0
    } else {
        ((norm / threshold).log2().ceil().max(0.0) as u32).min(MAX_SQUARINGS)
    }
}

/// HYB: OL applied to `f̂ / 2^k`, followed by `k` squarings, with `k` chosen so that
/// `‖f̂‖/2^k ≤ threshold` ([`hyb_squarings`]). The published threshold is 0.25 on
/// the GPU; larger thresholds trade accuracy for fewer squarings.
pub fn exp_hyb(table: &OlTable, tp: &TripleProduct, f: &[f32], threshold: f32, out: &mut [f32]) {
    let nc = f.len();
    let k = hyb_squarings(norm_without_dc(f), threshold);
    let mut x = [0.0f32; MAX_COEFFS];
    x[..nc].copy_from_slice(f);
    // DC stays outside: scale only f̂, then multiply the exact DC factor at the end.
    let dc = (f[0] / SQRT_4PI as f32).exp();
    x[0] = 0.0;
    let scale = 0.5f32.powi(k as i32);
    for c in &mut x[1..nc] {
        *c *= scale;
    }
    exp_ol(table, &x[..nc], out);
    tp.square_n_times(&mut out[..nc], k);
    for c in &mut out[..nc] {
        *c *= dc;
    }
}

/// The exponentiation methods, as a closed set for reports and benchmarks.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum ExpMethod {
    /// Eigen decomposition in f64 (reference; slow).
    Exact,
    /// Optimal linear.
    Ol,
    /// OL with scaling and squaring above `threshold`.
    Hyb {
        /// `T` in `k = ⌈log₂(‖f̂‖/T)⌉`.
        threshold: f32,
    },
    /// Product series with `terms` terms.
    Ps {
        /// Series terms `K` (`K − 1` products).
        terms: u32,
    },
    /// PS*-2 of the dissertation (fig. 3.11, [`exp_ps2`]): the two-term series
    /// `u + f̂/2^k`, no products, `k = ⌈log₂(‖f̂‖/T)⌉` squarings per receiver.
    Ps2 {
        /// `T` bounding the norm the series sees ([`PS2_THRESHOLD`] by default).
        threshold: f32,
    },
    /// Product series with a fixed number of squarings (ours: `K = 4, s = 2` is
    /// `ps4-fixed2`, not the dissertation's PS*-2, which is [`ExpMethod::Ps2`]).
    PsStar {
        /// Series terms `K`.
        terms: u32,
        /// Squarings `s`.
        squarings: u32,
    },
    /// PS* (ours) with a `K`-term series and the squarings chosen per input like HYB's:
    /// `s = max(1, ⌈log₂(‖f̂‖/T)⌉)`, so that the series always sees `‖f̂‖/2^s ≤ T`.
    /// Our fixed-`s` [`ExpMethod::PsStar`] diverges on heavily occluded receivers; this
    /// does not.
    PsAdaptive {
        /// Series terms `K`.
        terms: u32,
        /// `T` bounding the norm the series sees.
        threshold: f32,
    },
}

impl ExpMethod {
    /// A short label such as `HYB(T=0.25)`, `PS*-2(T=0.125)` or `PS4-fixed2` (no commas:
    /// labels go into CSV files).
    pub fn label(&self) -> String {
        match *self {
            ExpMethod::Exact => "exact".into(),
            ExpMethod::Ol => "OL".into(),
            ExpMethod::Hyb { threshold } => format!("HYB(T={threshold})"),
            ExpMethod::Ps { terms } => format!("PS({terms})"),
            ExpMethod::Ps2 { threshold } => format!("PS*-2(T={threshold})"),
            ExpMethod::PsStar { terms, squarings } => format!("PS{terms}-fixed{squarings}"),
            ExpMethod::PsAdaptive { terms, threshold } => format!("PS{terms}+auto(T={threshold})"),
        }
    }

    /// The squarings this method performs on the log vector `f` (per receiver).
    pub fn squarings(&self, f: &[f32]) -> u32 {
        match *self {
            ExpMethod::Exact | ExpMethod::Ol | ExpMethod::Ps { .. } => 0,
            ExpMethod::Hyb { threshold } | ExpMethod::Ps2 { threshold } => {
                hyb_squarings(norm_without_dc(f), threshold)
            }
            ExpMethod::PsStar { squarings, .. } => squarings.min(MAX_SQUARINGS),
            ExpMethod::PsAdaptive { threshold, .. } => {
                hyb_squarings(norm_without_dc(f), threshold).max(1)
            }
        }
    }

    /// The SH products (not counting squarings) this method performs per receiver:
    /// `K − 1` for the `K`-term series (fig. 3.11's `#prod` per receiver), 0 otherwise.
    pub fn products(&self) -> u32 {
        match *self {
            ExpMethod::Ps { terms }
            | ExpMethod::PsStar { terms, .. }
            | ExpMethod::PsAdaptive { terms, .. } => terms.max(1) - 1,
            _ => 0,
        }
    }
}

/// Everything SHEXP needs for one band count: the triple-product tensor, the log-cap
/// table (and its polynomial form) and the OL table.
#[derive(Clone, Debug)]
pub struct Shexp {
    /// Γ for products and squarings.
    pub tensor: TripleProduct,
    /// ZH log of one sphere's visibility by cap half-angle.
    pub log_table: LogCapTable,
    /// OL's `a`, `b` by `‖f̂‖`.
    pub ol_table: OlTable,
    /// The same log as `log_table`, as piecewise polynomials in `1 − cos α` for SIMD
    /// kernels with register permutes ([`crate::LogCapPoly`]); `None` if it could not be
    /// built for this band count.
    pub log_poly: Option<crate::LogCapPoly>,
}

impl Shexp {
    /// Builds the tensor and tables with the published defaults: 1024 samples of
    /// α ∈ [0, π/2], `ε = 0.02`, and a 1024-entry OL table.
    pub fn new(n_bands: usize) -> Self {
        Self::with_samples(n_bands, 1024)
    }

    /// As [`new`](Self::new) with `n_samples` table entries.
    pub fn with_samples(n_bands: usize, n_samples: usize) -> Self {
        let tensor = TripleProduct::new(n_bands);
        let log_table = LogCapTable::build(&tensor, n_samples, LOG_EPSILON);
        let ol_table = OlTable::build(&tensor, &log_table, n_samples);
        let log_poly = crate::LogCapPoly::build(&tensor, LOG_EPSILON);
        Shexp {
            tensor,
            log_table,
            ol_table,
            log_poly,
        }
    }

    /// Band count.
    pub fn n_bands(&self) -> usize {
        self.tensor.n_bands()
    }

    /// `out = exp*(f)` by `method`.
    pub fn exp(&self, method: ExpMethod, f: &[f32], out: &mut [f32]) {
        match method {
            ExpMethod::Exact => out[..f.len()].copy_from_slice(&exp_exact(&self.tensor, f)),
            ExpMethod::Ol => exp_ol(&self.ol_table, f, out),
            ExpMethod::Hyb { threshold } => {
                exp_hyb(&self.ol_table, &self.tensor, f, threshold, out)
            }
            ExpMethod::Ps { terms } => exp_ps(&self.tensor, f, terms, out),
            ExpMethod::Ps2 { threshold } => exp_ps2(&self.tensor, f, threshold, out),
            ExpMethod::PsStar { terms, squarings } => {
                exp_ps_star(&self.tensor, f, terms, squarings, out)
            }
            ExpMethod::PsAdaptive { terms, threshold } => {
                let s = hyb_squarings(norm_without_dc(f), threshold).max(1);
                exp_ps_star(&self.tensor, f, terms, s, out)
            }
        }
    }
}
