//! Evaluation across SIMD lanes: the hard-coded basis, generic over a lane type, so
//! that callers can evaluate 8 directions at once (structure of arrays).
//!
//! [`ShLane`] is implemented for `f32` (one lane) and `wide::f32x8` (eight lanes; SSE2
//! on the x86-64 baseline, AVX where the caller's function enables it).

use crate::{MAX_BANDS, basis_generated as generated};
use std::ops::{Add, Mul, Sub};

/// A number type the generated basis code can run on.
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

/// [`crate::eval_basis`] on lanes: writes `n_bands²` lane values into `out`.
///
/// # Panics
/// If `n_bands > 8` or `out` is too short.
#[inline(always)]
pub fn eval_basis_lanes<T: ShLane>(n_bands: usize, x: T, y: T, z: T, out: &mut [T]) {
    match n_bands {
        0 => {}
        1 => generated::eval_lanes_1(x, y, z, out),
        2 => generated::eval_lanes_2(x, y, z, out),
        3 => generated::eval_lanes_3(x, y, z, out),
        4 => generated::eval_lanes_4(x, y, z, out),
        5 => generated::eval_lanes_5(x, y, z, out),
        6 => generated::eval_lanes_6(x, y, z, out),
        7 => generated::eval_lanes_7(x, y, z, out),
        8 => generated::eval_lanes_8(x, y, z, out),
        _ => panic!("eval_basis_lanes supports at most {MAX_BANDS} bands, got {n_bands}"),
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use wide::f32x8;

    #[test]
    fn eight_lanes_match_the_scalar_basis() {
        let dirs: Vec<[f32; 3]> = (0..8)
            .map(|i| {
                let t = i as f32 * 0.7 + 0.1;
                let v = [
                    t.cos() * (0.3 * t).sin(),
                    t.sin() * (0.3 * t).sin(),
                    (0.3 * t).cos(),
                ];
                let l = (v[0] * v[0] + v[1] * v[1] + v[2] * v[2]).sqrt();
                v.map(|c| c / l)
            })
            .collect();
        for n in 1..=MAX_BANDS {
            let lane = |k: usize| f32x8::from(std::array::from_fn::<f32, 8, _>(|i| dirs[i][k]));
            let mut out = vec![f32x8::splat(0.0); n * n];
            eval_basis_lanes(n, lane(0), lane(1), lane(2), &mut out);
            for (i, d) in dirs.iter().enumerate() {
                let mut s = [0.0f32; crate::MAX_COEFFS];
                crate::eval_basis(n, *d, &mut s);
                for c in 0..n * n {
                    assert_eq!(out[c].to_array()[i], s[c], "n={n} lane {i} coefficient {c}");
                }
            }
        }
    }
}
