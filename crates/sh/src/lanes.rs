//! The number types the generated kernels run on: [`ShLane`], implemented for `f32`
//! (one lane) and `wide::f32x8` (eight lanes; SSE2 on the x86-64 baseline, AVX where the
//! caller's function enables it), so that callers can evaluate or multiply 8 expansions
//! at once (structure of arrays): [`crate::eval_basis_lanes`],
//! [`crate::TripleProduct::product_lanes`].
//!
//! This module depends on nothing else in the crate (the generated code and its
//! dispatchers depend on it).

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
