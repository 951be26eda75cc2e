//! Baseline: Haar-wavelet non-linear approximation of the lighting (Ng, Ramamoorthi,
//! Hanrahan 2003, "All-frequency shadows using non-linear wavelet lighting approximation").
//!
//! Each cube face is transformed by the orthonormal non-standard 2-D Haar transform
//! ([`haar_forward`]); the matrix rows are stored in the same basis, `M̃ = M Wᵀ`, so that
//! `M L = M̃ (W L)` exactly. A relight transforms the (texel-area-weighted) lighting
//! `c_k L_k`, keeps its `keep` largest coefficients (by `|r| + |g| + |b|`, ties by index:
//! Ng et al.'s area-weighted selection) and accumulates only those columns of `M̃`.
//!
//! Ours, where the paper differs: the rows of `M̃` are kept whole in f32 (not truncated or
//! quantised), so the only approximation is the one of the lighting; `M̃` is stored per
//! block of [`HAAR_BLOCK`] vertices in column-major order so blocks run in parallel and
//! each scatters into its own rows.

use glam::Vec4;
use rayon::prelude::*;

use crate::bake::TransferMatrix;
use crate::local::N_LOCAL;

/// Vertices per column-major block of [`HaarTransfer`] (64 rows each, row indices `u16`).
pub const HAAR_BLOCK: usize = 256;

/// In place, the orthonormal non-standard 2-D Haar transform of an `n × n` image
/// (`n` a power of two, row-major): at each level the 2×2 blocks of the current low-pass
/// become `(a+b+c+d)/2` (top-left quadrant) and three details `(a−b+c−d)/2`,
/// `(a+b−c−d)/2`, `(a−b−c+d)/2` (top-right, bottom-left, bottom-right).
pub fn haar_forward<T>(data: &mut [T], n: usize, tmp: &mut Vec<T>)
where
    T: Copy
        + std::ops::Add<Output = T>
        + std::ops::Sub<Output = T>
        + std::ops::Mul<f32, Output = T>
        + Default,
{
    assert!(
        n.is_power_of_two() && data.len() == n * n,
        "haar: not an n x n power of two"
    );
    tmp.clear();
    tmp.resize(n * n, T::default());
    let mut s = n;
    while s > 1 {
        let h = s / 2;
        for y in 0..h {
            for x in 0..h {
                let a = data[(2 * y) * n + 2 * x];
                let b = data[(2 * y) * n + 2 * x + 1];
                let c = data[(2 * y + 1) * n + 2 * x];
                let d = data[(2 * y + 1) * n + 2 * x + 1];
                tmp[y * n + x] = (a + b + c + d) * 0.5;
                tmp[y * n + x + h] = (a - b + c - d) * 0.5;
                tmp[(y + h) * n + x] = (a + b - c - d) * 0.5;
                tmp[(y + h) * n + x + h] = (a - b - c + d) * 0.5;
            }
        }
        for y in 0..s {
            data[y * n..y * n + s].copy_from_slice(&tmp[y * n..y * n + s]);
        }
        s = h;
    }
}

/// The inverse of [`haar_forward`].
pub fn haar_inverse<T>(data: &mut [T], n: usize, tmp: &mut Vec<T>)
where
    T: Copy
        + std::ops::Add<Output = T>
        + std::ops::Sub<Output = T>
        + std::ops::Mul<f32, Output = T>
        + Default,
{
    assert!(
        n.is_power_of_two() && data.len() == n * n,
        "haar: not an n x n power of two"
    );
    tmp.clear();
    tmp.resize(n * n, T::default());
    let mut s = 2;
    while s <= n {
        let h = s / 2;
        for y in 0..h {
            for x in 0..h {
                let m = data[y * n + x];
                let p = data[y * n + x + h];
                let q = data[(y + h) * n + x];
                let r = data[(y + h) * n + x + h];
                tmp[(2 * y) * n + 2 * x] = (m + p + q + r) * 0.5;
                tmp[(2 * y) * n + 2 * x + 1] = (m - p + q - r) * 0.5;
                tmp[(2 * y + 1) * n + 2 * x] = (m + p - q - r) * 0.5;
                tmp[(2 * y + 1) * n + 2 * x + 1] = (m - p - q + r) * 0.5;
            }
        }
        for y in 0..s {
            data[y * n..y * n + s].copy_from_slice(&tmp[y * n..y * n + s]);
        }
        s *= 2;
    }
}

/// Per-face Haar transform of a lighting vector in cube-basis order (6 faces of `n × n`).
pub fn haar_lighting(light: &[Vec4], n: usize) -> Vec<Vec4> {
    let mut out = light.to_vec();
    let mut tmp = Vec::new();
    for face in out.chunks_mut(n * n) {
        haar_forward(face, n, &mut tmp);
    }
    out
}

/// `M̃ = M Wᵀ` (levels, so it multiplies `W (c ⊙ L)`), column-major per block of
/// [`HAAR_BLOCK`] vertices.
#[derive(Clone, Debug, PartialEq)]
pub struct HaarTransfer {
    /// Vertices.
    pub n_vertices: usize,
    /// Cube-map edge N (a power of two).
    pub face_size: u32,
    /// Per block, `6N² + 1` column offsets into `rows` / `vals` (absolute).
    pub col_ptr: Vec<Vec<u64>>,
    /// Row within the block of each entry.
    pub rows: Vec<u16>,
    /// Value of each entry.
    pub vals: Vec<f32>,
}

impl HaarTransfer {
    /// Transforms every row of `m` (exact zeros dropped). `m.face_size` must be a power of
    /// two (checked: returns `None` otherwise).
    pub fn new(m: &TransferMatrix) -> Option<Self> {
        let n = m.face_size as usize;
        if !n.is_power_of_two() {
            return None;
        }
        let n2 = n * n;
        let n_cols = 6 * n2;
        let n_blocks = m.n_vertices.div_ceil(HAAR_BLOCK);
        let blocks: Vec<(Vec<u64>, Vec<u16>, Vec<f32>)> = (0..n_blocks)
            .into_par_iter()
            .map(|bi| {
                let v0 = bi * HAAR_BLOCK;
                let v1 = (v0 + HAAR_BLOCK).min(m.n_vertices);
                let mut triplets: Vec<(u16, u16, f32)> = Vec::new();
                let mut face = vec![0.0f32; n2];
                let mut tmp = Vec::new();
                for r in v0 * N_LOCAL..v1 * N_LOCAL {
                    let (cols, levels) = m.row(r);
                    let local = (r - v0 * N_LOCAL) as u16;
                    let mut i = 0;
                    while i < cols.len() {
                        let f = cols[i] as usize / n2;
                        face.iter_mut().for_each(|x| *x = 0.0);
                        while i < cols.len() && cols[i] as usize / n2 == f {
                            face[cols[i] as usize % n2] = f32::from(levels[i]);
                            i += 1;
                        }
                        haar_forward(&mut face, n, &mut tmp);
                        for (t, &v) in face.iter().enumerate() {
                            if v != 0.0 {
                                triplets.push(((f * n2 + t) as u16, local, v));
                            }
                        }
                    }
                }
                triplets.sort_by_key(|&(c, r, _)| (c, r));
                let mut ptr = vec![0u64; n_cols + 1];
                for &(c, _, _) in &triplets {
                    ptr[c as usize + 1] += 1;
                }
                for k in 0..n_cols {
                    ptr[k + 1] += ptr[k];
                }
                let rows = triplets.iter().map(|t| t.1).collect();
                let vals = triplets.iter().map(|t| t.2).collect();
                (ptr, rows, vals)
            })
            .collect();
        let mut out = HaarTransfer {
            n_vertices: m.n_vertices,
            face_size: m.face_size,
            col_ptr: Vec::with_capacity(n_blocks),
            rows: Vec::new(),
            vals: Vec::new(),
        };
        for (ptr, rows, vals) in blocks {
            let base = out.rows.len() as u64;
            out.col_ptr.push(ptr.iter().map(|&x| x + base).collect());
            out.rows.extend(rows);
            out.vals.extend(vals);
        }
        Some(out)
    }

    /// Non-zeros of `M̃`.
    pub fn nnz(&self) -> usize {
        self.vals.len()
    }

    /// Bytes at run time: u16 row + f32 value per entry, u32 column offsets per block.
    pub fn bytes(&self) -> usize {
        6 * self.nnz() + 4 * self.col_ptr.iter().map(Vec::len).sum::<usize>()
    }

    /// The `keep` wavelet coefficients of `W scaled` with the largest `|r|+|g|+|b|` (ties
    /// by index), as `(index, value)` sorted by index.
    pub fn select(&self, scaled: &[Vec4], keep: usize) -> Vec<(usize, Vec4)> {
        let n = self.face_size as usize;
        let w = haar_lighting(scaled, n);
        let mut idx: Vec<usize> = (0..w.len()).collect();
        let mag = |k: usize| w[k].x.abs() + w[k].y.abs() + w[k].z.abs();
        idx.sort_by(|&a, &b| mag(b).total_cmp(&mag(a)).then(a.cmp(&b)));
        idx.truncate(keep.min(w.len()));
        idx.sort_unstable();
        idx.into_iter().map(|k| (k, w[k])).collect()
    }

    /// `M̃ (W scaled)` restricted to the `keep` largest lighting coefficients, one `Vec4`
    /// per row (as [`crate::relight_biclustered`]). `keep = 6N²` is exact up to rounding.
    pub fn relight(&self, scaled: &[Vec4], keep: usize, out: &mut Vec<Vec4>) {
        let kept = self.select(scaled, keep);
        out.clear();
        out.resize(self.n_vertices * N_LOCAL, Vec4::ZERO);
        out.par_chunks_mut(HAAR_BLOCK * N_LOCAL)
            .zip(&self.col_ptr)
            .for_each(|(block, ptr)| {
                for &(k, l) in &kept {
                    let (a, e) = (ptr[k] as usize, ptr[k + 1] as usize);
                    for (&r, &v) in self.rows[a..e].iter().zip(&self.vals[a..e]) {
                        block[r as usize] += v * l;
                    }
                }
            });
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn haar_round_trips_and_preserves_energy() {
        let n = 8;
        let data: Vec<f32> = (0..n * n).map(|i| ((i * 37) % 11) as f32 - 3.0).collect();
        let mut w = data.clone();
        let mut tmp = Vec::new();
        haar_forward(&mut w, n, &mut tmp);
        let e0: f32 = data.iter().map(|x| x * x).sum();
        let e1: f32 = w.iter().map(|x| x * x).sum();
        assert!((e0 - e1).abs() < 1e-3 * e0, "{e0} vs {e1}");
        // The scaling coefficient of an orthonormal transform is n · mean.
        let mean = data.iter().sum::<f32>() / (n * n) as f32;
        assert!((w[0] - n as f32 * mean).abs() < 1e-4);
        haar_inverse(&mut w, n, &mut tmp);
        for (a, b) in w.iter().zip(&data) {
            assert!((a - b).abs() < 1e-5);
        }
    }
}
