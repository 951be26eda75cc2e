//! SH triple products: the tensor `Γ_ijk = ∫ y_i y_j y_k dω`, the product
//! `(f*g)_k = Σ_ij Γ_ijk f_i g_j`, squaring, and the product matrix `M_f`.
//!
//! Γ is computed exactly: `y_i y_j y_k` is a polynomial of degree ≤ 3(n−1) on the
//! sphere, so a Gauss–Legendre rule in cos θ with `⌈(3(n−1)+1)/2⌉` nodes times a
//! uniform rule in φ with `3(n−1)+1` nodes integrates it without error (one more node
//! of each is used here). Entries below `1e-12` are dropped as structural zeros.
//!
//! # The kernel and its multiply count
//!
//! Γ is symmetric, so the product groups its terms by unordered pair `{i, j}`:
//! `s = f_i g_j + f_j g_i` (2 multiplies, or 1 when `i = j`), then `out_k += Γ_ijk s`
//! for each `k` (1 multiply). Squaring needs one multiply per pair (`s = f_i f_j`,
//! with the factor 2 folded into Γ). [`TripleProduct::n_multiplies_product`] reports
//! the resulting count; for reference the factored products of Snyder / DirectXMath
//! use 399 multiplies at 4 bands and 2,527 at 6.

use crate::{
    MAX_COEFFS, eval_basis_reference, generated::product as generated, lanes::ShLane,
    linalg::gauss_legendre, n_coeffs,
};

/// The band counts that have generated straight-line kernels (`crates/sh/src/generated/
/// product.rs`, written by `cargo run -p prt-xtask -- codegen` from this tensor); others
/// use the grouped sparse loop.
pub const GENERATED_BANDS: std::ops::RangeInclusive<usize> = 2..=6;

/// One non-zero entry `Γ_ijk` of the triple-product tensor.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct GammaEntry {
    /// First index.
    pub i: u16,
    /// Second index.
    pub j: u16,
    /// Output index.
    pub k: u16,
    /// `∫ y_i y_j y_k dω`.
    pub value: f64,
}

/// The pair `{i, j}` of the grouped kernel and the range of its `(k, Γ)` targets.
#[derive(Clone, Copy, Debug)]
struct Pair {
    i: u16,
    j: u16,
    start: u32,
    end: u32,
}

/// The SH triple-product tensor of `n_bands` bands, stored sparse, with fast product
/// and squaring kernels.
#[derive(Clone, Debug)]
pub struct TripleProduct {
    n_bands: usize,
    /// Every non-zero `Γ_ijk` (all orderings), sorted by `(i, j, k)`.
    entries: Vec<GammaEntry>,
    pairs: Vec<Pair>,
    /// `(k, Γ_ijk)` per pair, for the product.
    targets_product: Vec<(u16, f32)>,
    /// `(k, c·Γ_ijk)` per pair with `c = 2` off the diagonal, for squaring.
    targets_square: Vec<(u16, f32)>,
}

impl TripleProduct {
    /// Computes Γ for `n_bands` bands (`1 ≤ n_bands`; the f32 kernels need ≤ 8).
    pub fn new(n_bands: usize) -> Self {
        let nc = n_coeffs(n_bands);
        let degree = 3 * n_bands.saturating_sub(1);
        let n_theta = degree.div_ceil(2) + 1;
        let n_phi = degree + 2;
        let (zs, ws) = gauss_legendre(n_theta);
        // Accumulate the dense tensor over the quadrature nodes (nc ≤ 64 ⇒ ≤ 262k entries).
        let mut dense = vec![0.0f64; nc * nc * nc];
        for (&z, &wz) in zs.iter().zip(&ws) {
            let r = (1.0 - z * z).max(0.0).sqrt();
            for p in 0..n_phi {
                let phi = 2.0 * std::f64::consts::PI * (p as f64 + 0.5) / n_phi as f64;
                let w = wz * 2.0 * std::f64::consts::PI / n_phi as f64;
                let y = eval_basis_reference(n_bands, [r * phi.cos(), r * phi.sin(), z]);
                for i in 0..nc {
                    let wi = w * y[i];
                    for j in i..nc {
                        let wij = wi * y[j];
                        let row = &mut dense[(i * nc + j) * nc..(i * nc + j + 1) * nc];
                        for k in j..nc {
                            row[k] += wij * y[k];
                        }
                    }
                }
            }
        }
        // Expand the i ≤ j ≤ k triangle to every ordering.
        let mut entries = Vec::new();
        for i in 0..nc {
            for j in 0..nc {
                for k in 0..nc {
                    let mut s = [i, j, k];
                    s.sort_unstable();
                    let v = dense[(s[0] * nc + s[1]) * nc + s[2]];
                    if v.abs() > 1e-12 {
                        entries.push(GammaEntry {
                            i: i as u16,
                            j: j as u16,
                            k: k as u16,
                            value: v,
                        });
                    }
                }
            }
        }
        // Entries are sorted by (i, j, k): group the i ≤ j ones by pair.
        let mut pairs: Vec<Pair> = Vec::new();
        let mut targets_product = Vec::new();
        let mut targets_square = Vec::new();
        for e in entries.iter().filter(|e| e.i <= e.j) {
            let idx = targets_product.len() as u32;
            match pairs.last_mut() {
                Some(p) if p.i == e.i && p.j == e.j => p.end = idx + 1,
                _ => pairs.push(Pair {
                    i: e.i,
                    j: e.j,
                    start: idx,
                    end: idx + 1,
                }),
            }
            targets_product.push((e.k, e.value as f32));
            let c = if e.i == e.j { 1.0 } else { 2.0 };
            targets_square.push((e.k, (c * e.value) as f32));
        }
        TripleProduct {
            n_bands,
            entries,
            pairs,
            targets_product,
            targets_square,
        }
    }

    /// Band count.
    pub fn n_bands(&self) -> usize {
        self.n_bands
    }

    /// Every non-zero entry, all index orderings.
    pub fn entries(&self) -> &[GammaEntry] {
        &self.entries
    }

    /// Number of non-zero entries with `i ≤ j` (what the kernels iterate over).
    pub fn n_entries_folded(&self) -> usize {
        self.targets_product.len()
    }

    /// Multiplies per [`product`](Self::product): 2 per off-diagonal pair, 1 per
    /// diagonal pair, 1 per folded entry.
    pub fn n_multiplies_product(&self) -> usize {
        let pair_mults: usize = self
            .pairs
            .iter()
            .map(|p| if p.i == p.j { 1 } else { 2 })
            .sum();
        pair_mults + self.targets_product.len()
    }

    /// Multiplies per [`square`](Self::square): 1 per pair, 1 per folded entry.
    pub fn n_multiplies_square(&self) -> usize {
        self.pairs.len() + self.targets_square.len()
    }

    /// `out = f * g`, the projection of the pointwise product of two `n_bands`
    /// expansions. `out` must not alias the inputs.
    ///
    /// Dispatches to generated straight-line code for 2 to 6 bands (the same
    /// arithmetic as [`product_sparse`](Self::product_sparse), unrolled).
    #[inline]
    pub fn product(&self, f: &[f32], g: &[f32], out: &mut [f32]) {
        match self.n_bands {
            2 => generated::product_2::<f32>(f, g, out),
            3 => generated::product_3::<f32>(f, g, out),
            4 => generated::product_4::<f32>(f, g, out),
            5 => generated::product_5::<f32>(f, g, out),
            6 => generated::product_6::<f32>(f, g, out),
            _ => self.product_sparse(f, g, out),
        }
    }

    /// `out = f * f`, about 25% cheaper than [`product`](Self::product); generated code
    /// for 2 to 6 bands.
    #[inline]
    pub fn square(&self, f: &[f32], out: &mut [f32]) {
        match self.n_bands {
            2 => generated::square_2::<f32>(f, out),
            3 => generated::square_3::<f32>(f, out),
            4 => generated::square_4::<f32>(f, out),
            5 => generated::square_5::<f32>(f, out),
            6 => generated::square_6::<f32>(f, out),
            _ => self.square_sparse(f, out),
        }
    }

    /// `out = f * g` on SIMD lanes (8 independent products at once with `wide::f32x8`):
    /// generated code for 2 to 6 bands, the grouped loop otherwise.
    #[inline]
    pub fn product_lanes<T: ShLane>(&self, f: &[T], g: &[T], out: &mut [T]) {
        match self.n_bands {
            2 => generated::product_2(f, g, out),
            3 => generated::product_3(f, g, out),
            4 => generated::product_4(f, g, out),
            5 => generated::product_5(f, g, out),
            6 => generated::product_6(f, g, out),
            _ => {
                let nc = n_coeffs(self.n_bands);
                let mut o = [T::splat(0.0); MAX_COEFFS];
                for p in &self.pairs {
                    let (i, j) = (p.i as usize, p.j as usize);
                    let s = if i == j {
                        f[i] * g[i]
                    } else {
                        f[i] * g[j] + f[j] * g[i]
                    };
                    for &(k, gamma) in &self.targets_product[p.start as usize..p.end as usize] {
                        o[k as usize] = o[k as usize] + T::splat(gamma) * s;
                    }
                }
                out[..nc].copy_from_slice(&o[..nc]);
            }
        }
    }

    /// The product by the grouped sparse loop over the tensor (any band count).
    #[inline]
    pub fn product_sparse(&self, f: &[f32], g: &[f32], out: &mut [f32]) {
        let nc = n_coeffs(self.n_bands);
        let (f, g, out) = (&f[..nc], &g[..nc], &mut out[..nc]);
        out.fill(0.0);
        for p in &self.pairs {
            let (i, j) = (p.i as usize, p.j as usize);
            let s = if i == j {
                f[i] * g[i]
            } else {
                f[i] * g[j] + f[j] * g[i]
            };
            for &(k, gamma) in &self.targets_product[p.start as usize..p.end as usize] {
                out[k as usize] += gamma * s;
            }
        }
    }

    /// Squaring by the grouped sparse loop (any band count).
    #[inline]
    pub fn square_sparse(&self, f: &[f32], out: &mut [f32]) {
        let nc = n_coeffs(self.n_bands);
        let (f, out) = (&f[..nc], &mut out[..nc]);
        out.fill(0.0);
        for p in &self.pairs {
            let s = f[p.i as usize] * f[p.j as usize];
            for &(k, gamma) in &self.targets_square[p.start as usize..p.end as usize] {
                out[k as usize] += gamma * s;
            }
        }
    }

    /// Squares `f` in place `n` times: `f ← f^{*2^n}`.
    pub fn square_n_times(&self, f: &mut [f32], n: u32) {
        let nc = n_coeffs(self.n_bands);
        let mut tmp = [0.0f32; MAX_COEFFS];
        for _ in 0..n {
            self.square(f, &mut tmp[..nc]);
            f[..nc].copy_from_slice(&tmp[..nc]);
        }
    }

    /// The product matrix `(M_f)_jk = Σ_i Γ_ijk f_i` (row-major, f64), so that
    /// `f * g = M_f g`. Symmetric; `M_u = I` for the unit function `u`.
    pub fn product_matrix(&self, f: &[f64]) -> Vec<f64> {
        let nc = n_coeffs(self.n_bands);
        let mut m = vec![0.0; nc * nc];
        for e in &self.entries {
            m[e.j as usize * nc + e.k as usize] += e.value * f[e.i as usize];
        }
        m
    }

    /// `f * g` in f64 through the full tensor (reference for tests and tables).
    pub fn product_f64(&self, f: &[f64], g: &[f64]) -> Vec<f64> {
        let mut out = vec![0.0; n_coeffs(self.n_bands)];
        for e in &self.entries {
            out[e.k as usize] += e.value * f[e.i as usize] * g[e.j as usize];
        }
        out
    }
}
