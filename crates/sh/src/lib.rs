//! Real spherical harmonics (SH) for precomputed radiance transfer.
//!
//! This crate is the arithmetic under every method of the toolkit: it evaluates and
//! projects SH, rotates them, multiplies them through the triple-product tensor, and
//! takes SH logarithms and exponentials (SHEXP, Ren et al. 2006).
//! It does no IO, spawns no threads and returns no `Result`: preconditions are
//! documented and checked with `debug_assert!`.
//!
//! # Convention (used by every function, table and test of this crate)
//!
//! - `n_bands` is the dissertation's "order n": bands `l = 0..n_bands`, `n_bands²`
//!   coefficients, at most [`MAX_BANDS`] = 8 for the fast paths (the reference
//!   evaluator takes any band count).
//! - Flat index `i = l(l+1) + m` for `m ∈ [-l, l]` ([`sh_index`]).
//! - Real, orthonormal over the unit sphere (∫ y_i y_j dω = δ_ij), **without** the
//!   Condon–Shortley phase, polar axis **+z** of the caller's frame, φ measured from +x
//!   towards +y:
//!   - `y_l0 = K_l^0 P_l^0(cos θ)`
//!   - `y_lm = √2 K_l^m P_l^m(cos θ) cos(mφ)` for m > 0
//!   - `y_l,-m = √2 K_l^m P_l^m(cos θ) sin(mφ)` for m > 0
//!   - `K_l^m = √((2l+1)/(4π) · (l−m)!/(l+m)!)`, `P_l^m` without the (−1)^m factor.
//!
//!   So band 1 is `√(3/4π)·(y, z, x)` with positive signs, and the constant function 1
//!   projects to `(√(4π), 0, …)` ([`unit`](fn@unit)).
//!   The world frame of the toolkit is +Y up; the SH polar axis is still +z of that
//!   frame. Nothing depends on the polar axis being "up": it only fixes which
//!   coefficients are zonal.
//! - Projection: `f_i = ∫ f(ω) y_i(ω) dω`; evaluation: `f(ω) ≈ Σ f_i y_i(ω)`.
//! - Products are projections of pointwise products: `(f*g)_k = Σ_ij Γ_ijk f_i g_j`
//!   with `Γ_ijk = ∫ y_i y_j y_k dω` ([`TripleProduct`]).
//!
//! # Where each operation lives
//!
//! | need | module | entry points |
//! |---|---|---|
//! | basis evaluation | [`basis`], [`lanes`] | [`eval_basis`] (hard-coded, f32), [`eval_basis_lanes`] (the same code on SIMD lanes, [`lanes::ShLane`]), [`eval_basis_reference`] (recurrence, f64, any band count) |
//! | projection | [`project`] | [`Projector`] (weighted samples; lat-long maps are projected by `prt_envmap::project_sh`) |
//! | RGB lighting | [`light`] | [`ShLight`]: bands, RGB coefficients, the window applied; `eval`, `windowed`, `rotated` |
//! | rotation | [`rotate`] | [`ShRotation`] (Ivanic–Ruedenberg), [`rotate_zonal`] |
//! | zonal harmonics, windows | [`zonal`] | [`cap_visibility_zh`], [`clamped_cosine_zh`], [`phong_lobe_zh`], [`Window`] |
//! | triple products | [`product`] | [`TripleProduct`]: `product`, `square`, `product_matrix` |
//! | log and exp | [`exp`] | [`exp_exact`], [`log_exact`], [`exp_ps`], [`exp_ps2`], [`exp_ps_star`], [`exp_ol`], [`exp_hyb`], [`ExpMethod`], [`Shexp`] |
//! | SHEXP tables | [`tables`], [`logcap_poly`] | [`LogCapTable`], [`OlTable`], [`LogCapPoly`] (the log-cap table as piecewise polynomials for register-permute lookups) |
//! | linear algebra | [`linalg`] | [`linalg::symmetric_eigen`] (Jacobi, f64) |
//!
//! # What this crate does not do
//!
//! No file formats, environment-map layouts or sphere sets (see `prt-io`, `prt-envmap`,
//! `prt-shexp`); no SIMD across receivers (callers batch); no complex SH.
//!
//! # Papers
//!
//! - Sloan, Kautz, Snyder 2002, "Precomputed radiance transfer…" (projection, products).
//! - Ivanic, Ruedenberg 1996/1998 (rotation recurrences, with the 1998 corrections).
//! - Sloan, Luna, Snyder 2005, "Local, deformable precomputed radiance transfer" (ZH rotation).
//! - Ren et al. 2006, "Real-time soft shadows in dynamic scenes using spherical harmonic
//!   exponentiation" (log, exp, OL, HYB, PS, the log-cap table).
//! - Sloan 2013, "Efficient spherical harmonic evaluation" (the hard-coded evaluator).

pub mod basis;
pub mod exp;
pub mod experiment;
mod generated;
pub mod lanes;
pub mod light;
pub mod linalg;
pub mod logcap_poly;
pub mod product;
pub mod project;
pub mod rotate;
pub mod tables;
pub mod zonal;

pub use basis::{eval_basis, eval_basis_lanes, eval_basis_reference};
pub use exp::{
    ExpMethod, PS2_THRESHOLD, Shexp, exp_exact, exp_hyb, exp_ol, exp_ps, exp_ps_star, exp_ps2,
    hyb_squarings, log_exact, split_dc,
};
pub use light::ShLight;
pub use logcap_poly::LogCapPoly;
pub use product::TripleProduct;
pub use project::Projector;
pub use rotate::{ShRotation, rotate_zonal};
pub use tables::{LogCapTable, OlTable};
pub use zonal::{Window, cap_visibility_zh, clamped_cosine_zh, phong_lobe_zh};

/// The largest band count of the fast (hard-coded, fixed-size buffer) paths.
pub const MAX_BANDS: usize = 8;

/// The largest coefficient count of the fast paths: `MAX_BANDS²`.
pub const MAX_COEFFS: usize = MAX_BANDS * MAX_BANDS;

/// `√(4π)`: the projection of the constant 1 onto `y_0`, and the DC scale of SHEXP.
pub const SQRT_4PI: f64 = 3.544_907_701_811_032;

/// Number of coefficients of an `n_bands` expansion: `n_bands²`.
#[inline]
pub const fn n_coeffs(n_bands: usize) -> usize {
    n_bands * n_bands
}

/// Flat index of coefficient `(l, m)`: `l(l+1) + m`.
///
/// Precondition: `|m| ≤ l`.
#[inline]
pub const fn sh_index(l: usize, m: isize) -> usize {
    ((l * (l + 1)) as isize + m) as usize
}

/// The band `l` of flat index `i` (inverse of [`sh_index`] in `l`).
#[inline]
pub fn band_of(i: usize) -> usize {
    let mut l = (i as f64).sqrt() as usize;
    while (l + 1) * (l + 1) <= i {
        l += 1;
    }
    while l * l > i {
        l -= 1;
    }
    l
}

/// The coefficients of the constant function 1: `u = (√(4π), 0, …, 0)`.
pub fn unit(n_bands: usize) -> Vec<f32> {
    let mut u = vec![0.0; n_coeffs(n_bands)];
    if !u.is_empty() {
        u[0] = SQRT_4PI as f32;
    }
    u
}

/// Dot product of two coefficient vectors: `∫ f g dω` for band-limited f and g.
#[inline]
pub fn dot(f: &[f32], g: &[f32]) -> f32 {
    debug_assert_eq!(f.len(), g.len());
    f.iter().zip(g).map(|(a, b)| a * b).sum()
}

/// Evaluates the expansion `f` at the unit direction `dir`: `Σ f_i y_i(dir)`.
pub fn eval(f: &[f32], dir: [f32; 3]) -> f32 {
    let n_bands = (f.len() as f64).sqrt() as usize;
    debug_assert_eq!(n_coeffs(n_bands), f.len(), "length must be a square");
    let mut y = [0.0f32; MAX_COEFFS];
    eval_basis(n_bands, dir, &mut y);
    dot(f, &y[..f.len()])
}

/// Relative L2 distance `‖a − b‖ / ‖b‖` (0 when both are zero).
pub fn relative_error(a: &[f32], b: &[f32]) -> f64 {
    debug_assert_eq!(a.len(), b.len());
    let num: f64 = a
        .iter()
        .zip(b)
        .map(|(x, y)| (*x as f64 - *y as f64).powi(2))
        .sum();
    let den: f64 = b.iter().map(|y| (*y as f64).powi(2)).sum();
    if den == 0.0 {
        num.sqrt()
    } else {
        (num / den).sqrt()
    }
}
