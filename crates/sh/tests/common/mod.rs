//! Shared helpers of the `prt-sh` integration tests: a seeded RNG, random directions
//! and rotations, and brute-force quadrature.
#![allow(dead_code)]

use prt_sh::{eval_basis_reference, linalg::gauss_legendre, n_coeffs};
use std::f64::consts::PI;

/// Seeded test inputs, drawn from the library's `SplitMix64`.
pub struct Rng(pub u64);

impl Rng {
    pub fn next_u64(&mut self) -> u64 {
        let mut s = prt_sh::experiment::SplitMix64(self.0);
        let v = s.next_u64();
        self.0 = s.0;
        v
    }
    /// Uniform in [0, 1).
    pub fn uniform(&mut self) -> f64 {
        (self.next_u64() >> 11) as f64 / (1u64 << 53) as f64
    }
    pub fn range(&mut self, lo: f64, hi: f64) -> f64 {
        lo + (hi - lo) * self.uniform()
    }
    pub fn direction(&mut self) -> [f64; 3] {
        let z = 1.0 - 2.0 * self.uniform();
        let r = (1.0 - z * z).max(0.0).sqrt();
        let phi = 2.0 * PI * self.uniform();
        [r * phi.cos(), r * phi.sin(), z]
    }
    /// A uniformly random rotation matrix (from a random unit quaternion).
    pub fn rotation(&mut self) -> [[f64; 3]; 3] {
        let (u1, u2, u3) = (self.uniform(), self.uniform(), self.uniform());
        let q = [
            (1.0 - u1).sqrt() * (2.0 * PI * u2).sin(),
            (1.0 - u1).sqrt() * (2.0 * PI * u2).cos(),
            u1.sqrt() * (2.0 * PI * u3).sin(),
            u1.sqrt() * (2.0 * PI * u3).cos(),
        ];
        quaternion_matrix(q)
    }
}

pub fn quaternion_matrix([x, y, z, w]: [f64; 4]) -> [[f64; 3]; 3] {
    [
        [
            1.0 - 2.0 * (y * y + z * z),
            2.0 * (x * y - z * w),
            2.0 * (x * z + y * w),
        ],
        [
            2.0 * (x * y + z * w),
            1.0 - 2.0 * (x * x + z * z),
            2.0 * (y * z - x * w),
        ],
        [
            2.0 * (x * z - y * w),
            2.0 * (y * z + x * w),
            1.0 - 2.0 * (x * x + y * y),
        ],
    ]
}

pub fn mat_vec(r: &[[f64; 3]; 3], v: [f64; 3]) -> [f64; 3] {
    [0, 1, 2].map(|i| r[i][0] * v[0] + r[i][1] * v[1] + r[i][2] * v[2])
}

pub fn transpose(r: &[[f64; 3]; 3]) -> [[f64; 3]; 3] {
    [0, 1, 2].map(|i| [0, 1, 2].map(|j| r[j][i]))
}

pub fn normalize(v: [f64; 3]) -> [f64; 3] {
    let l = (v[0] * v[0] + v[1] * v[1] + v[2] * v[2]).sqrt();
    v.map(|c| c / l)
}

pub fn to_f32(v: &[f64]) -> Vec<f32> {
    v.iter().map(|&x| x as f32).collect()
}

pub fn to_f64(v: &[f32]) -> Vec<f64> {
    v.iter().map(|&x| x as f64).collect()
}

pub fn rel_err_f64(a: &[f64], b: &[f64]) -> f64 {
    let num: f64 = a.iter().zip(b).map(|(x, y)| (x - y).powi(2)).sum();
    let den: f64 = b.iter().map(|y| y * y).sum();
    (num / den).sqrt()
}

/// Projects `f` with a Gauss–Legendre (cos θ) × uniform φ product rule: exact for
/// band-limited polynomials up to degree ≈ 2·n_theta − 1.
pub fn project_smooth(
    n_bands: usize,
    n_theta: usize,
    n_phi: usize,
    f: impl Fn([f64; 3]) -> f64,
) -> Vec<f64> {
    let (zs, ws) = gauss_legendre(n_theta);
    let mut out = vec![0.0; n_coeffs(n_bands)];
    for (&z, &wz) in zs.iter().zip(&ws) {
        let r = (1.0 - z * z).sqrt();
        for p in 0..n_phi {
            let phi = 2.0 * PI * (p as f64 + 0.5) / n_phi as f64;
            let d = [r * phi.cos(), r * phi.sin(), z];
            let w = wz * 2.0 * PI / n_phi as f64 * f(d);
            let y = eval_basis_reference(n_bands, d);
            for i in 0..out.len() {
                out[i] += w * y[i];
            }
        }
    }
    out
}

/// Projects a discontinuous function (e.g. binary visibility) on an equal-area
/// `n_z × n_phi` midpoint grid (uniform in z = cos θ and φ).
pub fn project_binary(
    n_bands: usize,
    n_z: usize,
    n_phi: usize,
    f: impl Fn([f64; 3]) -> f64,
) -> Vec<f64> {
    let mut out = vec![0.0; n_coeffs(n_bands)];
    let w = 4.0 * PI / (n_z * n_phi) as f64;
    for iz in 0..n_z {
        let z = 1.0 - 2.0 * (iz as f64 + 0.5) / n_z as f64;
        let r = (1.0 - z * z).sqrt();
        for p in 0..n_phi {
            let phi = 2.0 * PI * (p as f64 + 0.5) / n_phi as f64;
            let d = [r * phi.cos(), r * phi.sin(), z];
            let v = f(d);
            if v == 0.0 {
                continue;
            }
            let y = eval_basis_reference(n_bands, d);
            for i in 0..out.len() {
                out[i] += w * v * y[i];
            }
        }
    }
    out
}

/// The full SH vector of a zonal function `z` rotated to `axis`, in f64.
pub fn rotate_zonal_f64(z: &[f64], axis: [f64; 3]) -> Vec<f64> {
    let n = z.len();
    let y = eval_basis_reference(n, axis);
    let mut out = vec![0.0; n * n];
    for l in 0..n {
        let s = (4.0 * PI / (2 * l + 1) as f64).sqrt() * z[l];
        for i in l * l..(l + 1) * (l + 1) {
            out[i] = s * y[i];
        }
    }
    out
}
