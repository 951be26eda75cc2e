//! Baseline: clustered PCA of the transfer (Sloan, Hall, Hart, Snyder 2003, "Clustered
//! principal components for precomputed radiance transfer"; Liu et al. 2004 use it for
//! all-frequency glossy transfer), with `faer` SVDs.
//!
//! **What is clustered (ours, to stay comparable with Algorithm 4).** The rows of `M`
//! (one per vertex and local bin, 6N² long, levels) are clustered per local bin: rows of one
//! bin are the same local direction seen from different vertices, the natural population
//! of one PCA. Per cluster: the mean `μ` and `n_pc` principal vectors over the cluster's
//! column support `S` (the union of its rows' columns; zero elsewhere, so nothing is lost by
//! the restriction), and per row its `n_pc` weights. A relight computes `μ·L` and `v_i·L`
//! per cluster (eq. 4 of Sloan et al.: the cluster's basis times the lighting) and per row
//! `μ·L + Σ_i w_i (v_i·L)`.
//!
//! **Clustering (ours).** Deterministic k-means (Lloyd, [`CpcaConfig::iterations`]) of
//! each bin's rows, seeded at evenly spaced vertices, in a 16-D random projection of the
//! rows (a fixed hash-based Gaussian per column; Johnson–Lindenstrauss), then one PCA per
//! cluster. Sloan et al. iterate clustering and PCA jointly; this is their simpler
//! "cluster then PCA" variant. Lossy: the error against the exact `M·L` is what the
//! benchmark reports.

use glam::Vec4;
use rayon::prelude::*;

use crate::bake::TransferMatrix;
use crate::local::N_LOCAL;

/// Dimensions of the random projection used by the clustering.
const PROJ_DIM: usize = 16;

/// Settings of [`Cpca::new`].
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct CpcaConfig {
    /// Clusters per local bin (at least 1; at most the vertex count).
    pub clusters_per_bin: usize,
    /// Principal vectors per cluster.
    pub n_pc: usize,
    /// Lloyd iterations of the clustering.
    pub iterations: usize,
}

impl Default for CpcaConfig {
    fn default() -> Self {
        CpcaConfig {
            clusters_per_bin: 32,
            n_pc: 4,
            iterations: 8,
        }
    }
}

/// One cluster: support, mean and principal vectors over it, its rows and their weights.
#[derive(Clone, Debug, PartialEq)]
struct Cluster {
    support: Vec<u16>,
    /// `(1 + n_pc) × |S|`: the mean, then the principal vectors.
    basis: Vec<f32>,
    /// Rows (global row indices `64p + j`).
    rows: Vec<u32>,
    /// `n_pc` weights per row.
    weights: Vec<f32>,
}

/// The clustered-PCA approximation of a transfer matrix.
#[derive(Clone, Debug, PartialEq)]
pub struct Cpca {
    /// Vertices.
    pub n_vertices: usize,
    /// Principal vectors per cluster.
    pub n_pc: usize,
    clusters: Vec<Cluster>,
}

/// A deterministic standard-normal-ish value for `(column, dim)` (sum of 4 hashed uniforms,
/// centred and scaled: variance 1).
fn proj_weight(k: usize, d: usize) -> f32 {
    let mut acc = 0.0f32;
    for t in 0..4u64 {
        let mut x = (k as u64) << 20 ^ (d as u64) << 8 ^ t;
        x = x.wrapping_mul(0x9E37_79B9_7F4A_7C15);
        x ^= x >> 31;
        x = x.wrapping_mul(0xBF58_476D_1CE4_E5B9);
        x ^= x >> 29;
        acc += (x >> 40) as f32 / (1u64 << 24) as f32;
    }
    (acc - 2.0) * 3.0f32.sqrt()
}

impl Cpca {
    /// Clusters and compresses `m` (module docs). Deterministic at any thread count.
    pub fn new(m: &TransferMatrix, config: &CpcaConfig) -> Self {
        let n = m.n_vertices;
        let n_cols = 6 * (m.face_size as usize).pow(2);
        let proj: Vec<[f32; PROJ_DIM]> = (0..n_cols)
            .map(|k| std::array::from_fn(|d| proj_weight(k, d)))
            .collect();
        let per_bin: Vec<Vec<Cluster>> = (0..N_LOCAL)
            .into_par_iter()
            .map(|j| cluster_bin(m, j, n, &proj, config))
            .collect();
        Cpca {
            n_vertices: n,
            n_pc: config.n_pc,
            clusters: per_bin.into_iter().flatten().collect(),
        }
    }

    /// Number of clusters.
    pub fn n_clusters(&self) -> usize {
        self.clusters.len()
    }

    /// Bytes at run time: per cluster its support (u16) and `1 + n_pc` f32 vectors over it,
    /// per row its `n_pc` f32 weights and a u32 row index.
    pub fn bytes(&self) -> usize {
        self.clusters
            .iter()
            .map(|c| {
                2 * c.support.len() + 4 * c.basis.len() + 4 * c.rows.len() + 4 * c.weights.len()
            })
            .sum()
    }

    /// Approximate `M · L` row by row (row-major, as [`crate::relight_biclustered`]);
    /// `scaled` is `c_k L_k`.
    pub fn relight(&self, scaled: &[Vec4], out: &mut Vec<Vec4>) {
        let k = self.n_pc;
        out.clear();
        out.resize(self.n_vertices * N_LOCAL, Vec4::ZERO);
        let rows: Vec<Vec<(u32, Vec4)>> = self
            .clusters
            .par_iter()
            .map(|c| {
                let s = c.support.len();
                let mut y = vec![Vec4::ZERO; 1 + k];
                for (i, yi) in y.iter_mut().enumerate() {
                    let v = &c.basis[i * s..(i + 1) * s];
                    let mut acc = Vec4::ZERO;
                    for (&col, &w) in c.support.iter().zip(v) {
                        acc += w * scaled[col as usize];
                    }
                    *yi = acc;
                }
                c.rows
                    .iter()
                    .enumerate()
                    .map(|(r, &row)| {
                        let mut acc = y[0];
                        for i in 0..k {
                            acc += c.weights[r * k + i] * y[1 + i];
                        }
                        (row, acc)
                    })
                    .collect()
            })
            .collect();
        for list in rows {
            for (row, v) in list {
                out[row as usize] = v;
            }
        }
    }
}

fn cluster_bin(
    m: &TransferMatrix,
    j: usize,
    n: usize,
    proj: &[[f32; PROJ_DIM]],
    config: &CpcaConfig,
) -> Vec<Cluster> {
    // Projected rows.
    let points: Vec<[f32; PROJ_DIM]> = (0..n)
        .map(|p| {
            let (cols, levels) = m.row(p * N_LOCAL + j);
            let mut x = [0.0f32; PROJ_DIM];
            for (&k, &l) in cols.iter().zip(levels) {
                for d in 0..PROJ_DIM {
                    x[d] += f32::from(l) * proj[k as usize][d];
                }
            }
            x
        })
        .collect();
    // Non-empty rows only take part; empty rows are exactly zero (no cluster needed).
    let live: Vec<usize> = (0..n)
        .filter(|&p| !m.row(p * N_LOCAL + j).0.is_empty())
        .collect();
    if live.is_empty() {
        return Vec::new();
    }
    let c = config.clusters_per_bin.clamp(1, live.len());
    let mut centres: Vec<[f32; PROJ_DIM]> =
        (0..c).map(|i| points[live[i * live.len() / c]]).collect();
    let mut assign = vec![0usize; live.len()];
    let dist = |a: &[f32; PROJ_DIM], b: &[f32; PROJ_DIM]| -> f32 {
        a.iter().zip(b).map(|(x, y)| (x - y) * (x - y)).sum()
    };
    for _ in 0..config.iterations.max(1) {
        for (i, &p) in live.iter().enumerate() {
            let mut best = (f32::INFINITY, 0);
            for (ci, cc) in centres.iter().enumerate() {
                let d = dist(&points[p], cc);
                if d < best.0 {
                    best = (d, ci);
                }
            }
            assign[i] = best.1;
        }
        let mut sums = vec![[0.0f64; PROJ_DIM]; c];
        let mut counts = vec![0usize; c];
        for (i, &p) in live.iter().enumerate() {
            counts[assign[i]] += 1;
            for d in 0..PROJ_DIM {
                sums[assign[i]][d] += f64::from(points[p][d]);
            }
        }
        for ci in 0..c {
            if counts[ci] > 0 {
                centres[ci] = std::array::from_fn(|d| (sums[ci][d] / counts[ci] as f64) as f32);
            }
        }
    }
    let mut members: Vec<Vec<usize>> = vec![Vec::new(); c];
    for (i, &p) in live.iter().enumerate() {
        members[assign[i]].push(p);
    }
    members
        .into_iter()
        .filter(|v| !v.is_empty())
        .map(|verts| pca_cluster(m, j, &verts, config.n_pc))
        .collect()
}

fn pca_cluster(m: &TransferMatrix, j: usize, verts: &[usize], n_pc: usize) -> Cluster {
    let mut support: Vec<u16> = verts
        .iter()
        .flat_map(|&p| m.row(p * N_LOCAL + j).0.iter().copied())
        .collect();
    support.sort_unstable();
    support.dedup();
    let s = support.len();
    let rows = verts.len();
    let mut dense = vec![0.0f32; rows * s];
    for (r, &p) in verts.iter().enumerate() {
        let (cols, levels) = m.row(p * N_LOCAL + j);
        for (&k, &l) in cols.iter().zip(levels) {
            let t = support.binary_search(&k).unwrap_or(0);
            dense[r * s + t] = f32::from(l);
        }
    }
    let mut mean = vec![0.0f32; s];
    for r in 0..rows {
        for t in 0..s {
            mean[t] += dense[r * s + t];
        }
    }
    mean.iter_mut().for_each(|x| *x /= rows as f32);
    for r in 0..rows {
        for t in 0..s {
            dense[r * s + t] -= mean[t];
        }
    }
    let k = n_pc.min(rows).min(s);
    let mut basis = mean;
    let mut weights = vec![0.0f32; rows * n_pc];
    if k > 0 {
        let x = faer::Mat::<f32>::from_fn(rows, s, |r, t| dense[r * s + t]);
        if let Ok(svd) = x.thin_svd() {
            let v = svd.V();
            for i in 0..k {
                basis.extend((0..s).map(|t| v[(t, i)]));
            }
            for r in 0..rows {
                for i in 0..k {
                    let mut w = 0.0f32;
                    for t in 0..s {
                        w += dense[r * s + t] * v[(t, i)];
                    }
                    weights[r * n_pc + i] = w;
                }
            }
        } else {
            basis.extend(std::iter::repeat_n(0.0, k * s));
        }
    }
    // Pad missing components (tiny clusters) with zeros so every cluster has n_pc vectors.
    basis.resize((1 + n_pc) * s, 0.0);
    Cluster {
        support,
        basis,
        rows: verts.iter().map(|&p| (p * N_LOCAL + j) as u32).collect(),
        weights,
    }
}
