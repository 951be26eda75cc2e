//! The number types the generated kernels run on: [`ShLane`], implemented for `f32`
//! (one lane) and `wide::f32x8` (eight lanes; SSE2 on the x86-64 baseline, AVX where the
//! caller's function enables it), so that callers can evaluate or multiply 8 expansions
//! at once (structure of arrays): [`crate::eval_basis_lanes`],
//! [`crate::TripleProduct::product_lanes`].
//!
//! [`TripleProduct::product_lanes_n`] and [`TripleProduct::square_lanes_n`] multiply and square on lanes (the generated squaring kernels), for
//! callers that exponentiate many receivers at once. Lane types for wider ISAs (AVX2,
//! AVX-512) live with their callers (`prt-shexp`'s `simd` module) and implement
//! [`ShLane`]; the generated code is `#[inline]` generic so that it compiles for the ISA
//! of the `#[target_feature]` function it is inlined into.

use crate::{TripleProduct, generated::product as generated};
use std::ops::{Add, Mul, Sub};

/// A number type the generated basis and product code can run on.
pub trait ShLane: Copy + Add<Output = Self> + Sub<Output = Self> + Mul<Output = Self> {
    /// Every lane set to `v`.
    fn splat(v: f32) -> Self;
}

impl ShLane for f32 {
    #[inline(always)]
    fn splat(v: f32) -> Self {
        v
    }
}

impl ShLane for wide::f32x8 {
    #[inline(always)]
    fn splat(v: f32) -> Self {
        wide::f32x8::splat(v)
    }
}

impl TripleProduct {
    /// `out = f * g` on SIMD lanes for a band count `N` known at compile time (the match
    /// folds, so only one generated kernel is inlined): generated code for 2 to 6 bands,
    /// [`product_lanes`](Self::product_lanes) otherwise. `N` must equal
    /// [`n_bands`](Self::n_bands). Meant for kernels compiled inside `#[target_feature]`
    /// functions, where every lane operation must inline.
    #[inline(always)]
    pub fn product_lanes_n<T: ShLane, const N: usize>(&self, f: &[T], g: &[T], out: &mut [T]) {
        debug_assert_eq!(N, self.n_bands());
        match N {
            2 => generated::product_2(f, g, out),
            3 => generated::product_3(f, g, out),
            4 => generated::product_4(f, g, out),
            5 => generated::product_5(f, g, out),
            6 => generated::product_6(f, g, out),
            _ => self.product_lanes(f, g, out),
        }
    }

    /// `out = f * f` on SIMD lanes for a compile-time band count `N` (as
    /// [`product_lanes_n`](Self::product_lanes_n)): the generated squaring for 2 to 6 bands
    /// (per lane the same arithmetic as [`square`](Self::square)), the product otherwise.
    /// `out` must not alias `f`.
    #[inline(always)]
    pub fn square_lanes_n<T: ShLane, const N: usize>(&self, f: &[T], out: &mut [T]) {
        debug_assert_eq!(N, self.n_bands());
        match N {
            2 => generated::square_2(f, out),
            3 => generated::square_3(f, out),
            4 => generated::square_4(f, out),
            5 => generated::square_5(f, out),
            6 => generated::square_6(f, out),
            _ => self.product_lanes(f, f, out),
        }
    }
}
