//! Rotation of SH expansions.
//!
//! - [`ShRotation`]: the block-diagonal rotation matrix of an arbitrary 3×3 rotation,
//!   built band by band with the Ivanic–Ruedenberg recurrences (J. Phys. Chem. 1996,
//!   with the corrections of the 1998 erratum; the same form as Google's
//!   `spherical-harmonics` library).
//! - [`rotate_zonal`]: the cheap special case of a zonal function rotated so that its
//!   axis points along `s` (Sloan, Luna, Snyder 2005, eq. 4):
//!   `f_lm = √(4π/(2l+1)) · z_l · y_lm(s)`.
//!
//! "Rotating f by R" means the function `g(ω) = f(Rᵀ ω)`: a feature of `f` at
//! direction `d` appears in `g` at `R d`.

use crate::{MAX_COEFFS, eval_basis, n_coeffs};

/// The SH rotation matrix of one 3×3 rotation, for `n_bands` bands.
#[derive(Clone, Debug)]
pub struct ShRotation {
    n_bands: usize,
    /// Band `l` matrix, `(2l+1)²` entries row-major, indexed `[m + l][m' + l]`.
    bands_f64: Vec<Vec<f64>>,
    bands_f32: Vec<Vec<f32>>,
}

impl ShRotation {
    /// Builds the rotation for `n_bands` bands (any count) from the row-major rotation
    /// matrix `r` (orthonormal with determinant +1; not checked beyond a debug assert).
    pub fn from_matrix(n_bands: usize, r: [[f64; 3]; 3]) -> Self {
        debug_assert!(is_rotation(&r), "not a rotation matrix: {r:?}");
        let mut bands: Vec<Vec<f64>> = Vec::with_capacity(n_bands);
        if n_bands > 0 {
            bands.push(vec![1.0]);
        }
        if n_bands > 1 {
            // Band 1 acts on (y, z, x): permute the Cartesian matrix.
            let p = [1usize, 2, 0];
            let mut b1 = vec![0.0; 9];
            for i in 0..3 {
                for j in 0..3 {
                    b1[i * 3 + j] = r[p[i]][p[j]];
                }
            }
            bands.push(b1);
        }
        for l in 2..n_bands {
            let next = {
                let r1 = &bands[1];
                let prev = &bands[l - 1];
                band_from_previous(l, r1, prev)
            };
            bands.push(next);
        }
        let bands_f32 = bands
            .iter()
            .map(|b| b.iter().map(|&x| x as f32).collect())
            .collect();
        ShRotation {
            n_bands,
            bands_f64: bands,
            bands_f32,
        }
    }

    /// Builds the rotation from an `f32` row-major matrix.
    pub fn from_matrix_f32(n_bands: usize, r: [[f32; 3]; 3]) -> Self {
        let r = r.map(|row| row.map(|x| x as f64));
        Self::from_matrix(n_bands, r)
    }

    /// Band count.
    pub fn n_bands(&self) -> usize {
        self.n_bands
    }

    /// The band-`l` block as a row-major `(2l+1)×(2l+1)` matrix, in f64.
    pub fn band(&self, l: usize) -> &[f64] {
        &self.bands_f64[l]
    }

    /// Writes the rotated coefficients of `f` into `out` (both of length `n_bands²`).
    pub fn apply(&self, f: &[f32], out: &mut [f32]) {
        let n = n_coeffs(self.n_bands);
        assert!(
            f.len() >= n && out.len() >= n,
            "coefficient vectors too short"
        );
        for (l, b) in self.bands_f32.iter().enumerate() {
            let w = 2 * l + 1;
            let off = l * l;
            for i in 0..w {
                let row = &b[i * w..(i + 1) * w];
                out[off + i] = row.iter().zip(&f[off..off + w]).map(|(a, x)| a * x).sum();
            }
        }
    }

    /// Rotates in f64 (for table construction and tests).
    pub fn apply_f64(&self, f: &[f64]) -> Vec<f64> {
        let mut out = vec![0.0; n_coeffs(self.n_bands)];
        for (l, b) in self.bands_f64.iter().enumerate() {
            let w = 2 * l + 1;
            let off = l * l;
            for i in 0..w {
                out[off + i] = (0..w).map(|j| b[i * w + j] * f[off + j]).sum();
            }
        }
        out
    }
}

fn is_rotation(r: &[[f64; 3]; 3]) -> bool {
    let det = r[0][0] * (r[1][1] * r[2][2] - r[1][2] * r[2][1])
        - r[0][1] * (r[1][0] * r[2][2] - r[1][2] * r[2][0])
        + r[0][2] * (r[1][0] * r[2][1] - r[1][1] * r[2][0]);
    let mut ok = (det - 1.0).abs() < 1e-3;
    for i in 0..3 {
        for j in 0..3 {
            let d: f64 = (0..3).map(|k| r[i][k] * r[j][k]).sum();
            ok &= (d - if i == j { 1.0 } else { 0.0 }).abs() < 1e-3;
        }
    }
    ok
}

/// Band `l ≥ 2` from band 1 and band `l − 1` (Ivanic & Ruedenberg, Table 2, corrected).
fn band_from_previous(l: usize, r1: &[f64], prev: &[f64]) -> Vec<f64> {
    let li = l as i64;
    let w = 2 * l + 1;
    let pw = 2 * l - 1;
    // Accessors with signed indices centred on zero.
    let r1_at = |i: i64, j: i64| r1[((i + 1) * 3 + (j + 1)) as usize];
    let prev_at = |i: i64, j: i64| prev[((i + li - 1) * pw as i64 + (j + li - 1)) as usize];
    let p = |i: i64, a: i64, b: i64| -> f64 {
        if b == li {
            r1_at(i, 1) * prev_at(a, li - 1) - r1_at(i, -1) * prev_at(a, -li + 1)
        } else if b == -li {
            r1_at(i, 1) * prev_at(a, -li + 1) + r1_at(i, -1) * prev_at(a, li - 1)
        } else {
            r1_at(i, 0) * prev_at(a, b)
        }
    };
    let delta = |a: i64, b: i64| if a == b { 1.0 } else { 0.0 };
    let mut out = vec![0.0; w * w];
    for m in -li..=li {
        for n in -li..=li {
            let d = delta(m, 0);
            let denom = if n.abs() == li {
                (2 * li * (2 * li - 1)) as f64
            } else {
                ((li + n) * (li - n)) as f64
            };
            let am = m.abs();
            let u = (((li + m) * (li - m)) as f64 / denom).sqrt();
            let v = 0.5
                * ((1.0 + d) * ((li + am - 1) * (li + am)) as f64 / denom).sqrt()
                * (1.0 - 2.0 * d);
            let wc = -0.5 * (((li - am - 1) * (li - am)) as f64 / denom).sqrt() * (1.0 - d);
            let mut val = 0.0;
            if u != 0.0 {
                val += u * p(0, m, n);
            }
            if v != 0.0 {
                let vv = if m == 0 {
                    p(1, 1, n) + p(-1, -1, n)
                } else if m > 0 {
                    p(1, m - 1, n) * (1.0 + delta(m, 1)).sqrt()
                        - p(-1, -m + 1, n) * (1.0 - delta(m, 1))
                } else {
                    p(1, m + 1, n) * (1.0 - delta(m, -1))
                        + p(-1, -m - 1, n) * (1.0 + delta(m, -1)).sqrt()
                };
                val += v * vv;
            }
            if wc != 0.0 {
                let ww = if m > 0 {
                    p(1, m + 1, n) + p(-1, -m - 1, n)
                } else {
                    p(1, m - 1, n) - p(-1, -m + 1, n)
                };
                val += wc * ww;
            }
            out[((m + li) * w as i64 + (n + li)) as usize] = val;
        }
    }
    out
}

/// Rotates the zonal function with per-band coefficients `zh` (length `n_bands`) so
/// that its axis (+z) points along the unit direction `axis`, writing `n_bands²`
/// coefficients into `out`: `f_lm = √(4π/(2l+1)) · zh_l · y_lm(axis)`.
///
/// Cost: one basis evaluation and `n_bands²` multiplies.
#[inline]
pub fn rotate_zonal(zh: &[f32], axis: [f32; 3], out: &mut [f32]) {
    let n_bands = zh.len();
    let mut y = [0.0f32; MAX_COEFFS];
    eval_basis(n_bands, axis, &mut y);
    for l in 0..n_bands {
        let s = zonal_rotation_scale(l) * zh[l];
        for i in l * l..(l + 1) * (l + 1) {
            out[i] = s * y[i];
        }
    }
}

/// `√(4π/(2l+1))`, the per-band factor of zonal rotation (multiplied, never divided).
#[inline]
pub fn zonal_rotation_scale(l: usize) -> f32 {
    #[allow(clippy::excessive_precision)]
    const TABLE: [f32; 8] = [
        3.5449077018110318,
        2.046653415892977,
        1.5853309190424043,
        1.3398491713813576,
        1.1816359006036774,
        1.0688298875771143,
        0.9831804988974527,
        0.9152912328637689,
    ];
    if l < TABLE.len() {
        TABLE[l]
    } else {
        (4.0 * std::f64::consts::PI / (2 * l + 1) as f64).sqrt() as f32
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn zonal_rotation_scale_table_is_exact() {
        for l in 0..8 {
            let e = (4.0 * std::f64::consts::PI / (2 * l + 1) as f64).sqrt();
            assert!((zonal_rotation_scale(l) as f64 - e).abs() < 1e-6);
        }
    }
}
