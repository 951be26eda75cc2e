//! Radiance transfer textures: the SH projection over light directions of a BTF (per texel
//! and view bin), Sloan et al. 2003 "Bi-scale radiance transfer"; `B(u, v, s)_k =
//! ∫_H b(u, v, s, d) y_k(d) dd` (the RTT of dissertation eq. 4.1), evaluated by the BTF's
//! light quadrature: `B_k ≈ Σ_j w_j b_j y_k(d_j)` with `w_j` = [`DirSampling::weights`].

use crate::btf::{Btf, DirSampling};

/// Largest band count of an RTT.
pub const MAX_RTT_BANDS: usize = 8;

/// A radiance transfer texture: per texel and view bin, RGB SH coefficients over the local
/// light direction (the local frame of [`crate::btf`]).
#[derive(Clone, Debug, PartialEq)]
pub struct Rtt {
    /// Texels in u.
    pub res_u: u32,
    /// Texels in v.
    pub res_v: u32,
    /// View bins (those of the source BTF).
    pub view: DirSampling,
    /// SH bands.
    pub n_bands: u32,
    /// RGB coefficients, index `(texel * view.len() + view_idx) * n_bands² + k`,
    /// `texel = t_v * res_u + t_u`.
    pub coeffs: Vec<[f32; 3]>,
}

impl Rtt {
    /// Coefficients per (texel, view).
    pub fn n_coeffs(&self) -> usize {
        (self.n_bands * self.n_bands) as usize
    }

    /// Number of (texel, view) cells.
    pub fn n_cells(&self) -> usize {
        self.res_u as usize * self.res_v as usize * self.view.len()
    }

    /// The coefficients of one cell.
    pub fn cell(&self, texel: usize, view_idx: usize) -> &[[f32; 3]] {
        let n = self.n_coeffs();
        let s = (texel * self.view.len() + view_idx) * n;
        &self.coeffs[s..s + n]
    }
}

/// Projects `btf` onto `n_bands` SH bands over its light directions.
///
/// Panics if `n_bands` is 0 or above [`MAX_RTT_BANDS`].
pub fn project_rtt(btf: &Btf, n_bands: usize) -> Rtt {
    assert!(
        (1..=MAX_RTT_BANDS).contains(&n_bands),
        "project_rtt: n_bands {n_bands} outside 1..={MAX_RTT_BANDS}"
    );
    let nc = n_bands * n_bands;
    let dirs = btf.light.dirs();
    let w = btf.light.weights();
    let mut basis = vec![0.0f32; dirs.len() * nc];
    for (j, d) in dirs.iter().enumerate() {
        prt_sh::eval_basis(n_bands, *d, &mut basis[j * nc..(j + 1) * nc]);
    }
    let n_cells = btf.res_u as usize * btf.res_v as usize * btf.view.len();
    let mut coeffs = vec![[0.0f32; 3]; n_cells * nc];
    let n_l = dirs.len();
    for cell in 0..n_cells {
        let b = &btf.data[cell * n_l..(cell + 1) * n_l];
        let mut acc = vec![[0.0f64; 3]; nc];
        for j in 0..n_l {
            let wj = w[j] as f64;
            for k in 0..nc {
                let y = basis[j * nc + k] as f64 * wj;
                for c in 0..3 {
                    acc[k][c] += y * b[j][c] as f64;
                }
            }
        }
        for k in 0..nc {
            coeffs[cell * nc + k] = [acc[k][0] as f32, acc[k][1] as f32, acc[k][2] as f32];
        }
    }
    Rtt {
        res_u: btf.res_u,
        res_v: btf.res_v,
        view: btf.view,
        n_bands: n_bands as u32,
        coeffs,
    }
}
