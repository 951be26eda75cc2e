//! Relighting: local incident radiance `L_p = M_p L` per vertex (eq. 4.9) by Algorithm 4
//! over biclusters, by plain CSR (ours and `sprs`'s), and by a slow f64 reference; then the
//! per-vertex 64-D dot product with the material response (eq. 4.8/4.10).
//!
//! Values are 4-lane `glam::Vec4` (RGB and an unused lane) so each multiply-add is one
//! SIMD instruction; loops run in parallel over vertices (rayon) and biclusters.
//!
//! Fast paths: a lighting change runs [`relight_biclustered`] then [`shade`]; a view change
//! keeps the `L_p` rows and re-runs [`shade`] only (for a Lambertian material nothing at
//! all changes with the view).

use glam::{Vec3, Vec4};
use prt_geom::Frame;
use prt_scene::Material;
use rayon::prelude::*;

use crate::bake::TransferMatrix;
use crate::bicluster::BiclusteredTransfer;
use crate::local::{N_LOCAL, response};

/// Vertices per rayon task (64 rows each).
const VERTEX_CHUNK: usize = 64;

/// `L_p` of every vertex from `M` directly, f64 accumulation in row order: the reference
/// that the fast paths are tested against. `scaled` is `c_k L_k`
/// ([`crate::CubeLighting::scaled`]).
pub fn relight_reference(m: &TransferMatrix, scaled: &[Vec4]) -> Vec<[f64; 3]> {
    (0..m.n_rows())
        .into_par_iter()
        .map(|r| {
            let (cols, levels) = m.row(r);
            let mut acc = [0.0f64; 3];
            for (&k, &l) in cols.iter().zip(levels) {
                let v = scaled[k as usize];
                for c in 0..3 {
                    acc[c] += f64::from(l) * f64::from(v[c]);
                }
            }
            acc
        })
        .collect()
}

/// `L_p` of every vertex from `M` in CSR form (our kernel): row `r` of the result is
/// `Σ_k level · (c_k L_k)`.
pub fn relight_matrix(m: &TransferMatrix, scaled: &[Vec4], out: &mut Vec<Vec4>) {
    out.resize(m.n_rows(), Vec4::ZERO);
    out.par_chunks_mut(N_LOCAL * VERTEX_CHUNK)
        .enumerate()
        .for_each(|(c, block)| {
            let r0 = c * N_LOCAL * VERTEX_CHUNK;
            for (i, o) in block.iter_mut().enumerate() {
                let (cols, levels) = m.row(r0 + i);
                let mut acc = Vec4::ZERO;
                for (&k, &l) in cols.iter().zip(levels) {
                    acc += f32::from(l) * scaled[k as usize];
                }
                *o = acc;
            }
        });
}

/// Scratch of [`relight_biclustered`]: one partial product `P_i` per bicluster.
#[derive(Clone, Debug, Default)]
pub struct RelightScratch {
    partials: Vec<Vec4>,
}

/// Algorithm 4: `P_i = a_i · L_{K_i}` per bicluster (eq. 4.12), then per row the sum of its
/// biclusters' `P_i` (eq. 4.13) plus its residual row (eq. 4.15), into `out` (one `Vec4` per row).
pub fn relight_biclustered(
    b: &BiclusteredTransfer,
    scaled: &[Vec4],
    scratch: &mut RelightScratch,
    out: &mut Vec<Vec4>,
) {
    let n_clusters = b.n_clusters();
    scratch.partials.resize(n_clusters, Vec4::ZERO);
    scratch
        .partials
        .par_chunks_mut(1024)
        .enumerate()
        .for_each(|(c, block)| {
            for (i, p) in block.iter_mut().enumerate() {
                let id = c * 1024 + i;
                let (a, e) = (b.cluster_ptr[id] as usize, b.cluster_ptr[id + 1] as usize);
                let mut acc = Vec4::ZERO;
                for (&k, &l) in b.cluster_cols[a..e].iter().zip(&b.cluster_levels[a..e]) {
                    acc += f32::from(l) * scaled[k as usize];
                }
                *p = acc;
            }
        });
    let partials = &scratch.partials;
    out.resize(b.n_rows(), Vec4::ZERO);
    out.par_chunks_mut(N_LOCAL * VERTEX_CHUNK)
        .enumerate()
        .for_each(|(c, block)| {
            let r0 = c * N_LOCAL * VERTEX_CHUNK;
            for (i, o) in block.iter_mut().enumerate() {
                let r = r0 + i;
                let mut acc = Vec4::ZERO;
                for &id in &b.row_clusters[b.row_ptr[r] as usize..b.row_ptr[r + 1] as usize] {
                    acc += partials[id as usize];
                }
                let (a, e) = (b.residual_ptr[r] as usize, b.residual_ptr[r + 1] as usize);
                for (&k, &l) in b.residual_cols[a..e].iter().zip(&b.residual_levels[a..e]) {
                    acc += f32::from(l) * scaled[k as usize];
                }
                *o = acc;
            }
        });
}

/// The per-vertex material response for [`shade`]: one shared table (view-independent
/// material) or one per vertex.
#[derive(Clone, Debug)]
pub enum Responses {
    /// The same `b_j` for every vertex (Lambertian).
    Shared(Box<[Vec3; N_LOCAL]>),
    /// `b_j(ω_o)` per vertex, 64 per vertex.
    PerVertex(Vec<[Vec3; N_LOCAL]>),
}

/// The responses of `material` seen from `eye` (`None`: view-independent use, the normal
/// direction), per vertex in the vertex's frame (`frames` as stored by the bake).
/// `quadrature` points per axis per bin (see [`response`]).
pub fn responses(
    material: &Material,
    frames: &[[f32; 9]],
    positions: &[Vec3],
    eye: Option<Vec3>,
    quadrature: usize,
) -> Responses {
    match eye {
        Some(eye) if crate::local::view_dependent(material) => Responses::PerVertex(
            frames
                .par_iter()
                .zip(positions)
                .map(|(f, &p)| {
                    let frame = Frame {
                        x: Vec3::new(f[0], f[1], f[2]),
                        y: Vec3::new(f[3], f[4], f[5]),
                        z: Vec3::new(f[6], f[7], f[8]),
                    };
                    let wo = frame.to_local((eye - p).normalize_or(frame.z));
                    response(material, wo, quadrature)
                })
                .collect(),
        ),
        _ => Responses::Shared(Box::new(response(material, Vec3::Z, quadrature))),
    }
}

/// Outgoing radiance per vertex: `R_p = Σ_j b_j · (L_p)_j` per channel (eq. 4.10).
pub fn shade(rows: &[Vec4], responses: &Responses) -> Vec<[f32; 3]> {
    rows.par_chunks(N_LOCAL)
        .enumerate()
        .map(|(p, lp)| {
            let b = match responses {
                Responses::Shared(b) => &**b,
                Responses::PerVertex(v) => &v[p],
            };
            let mut acc = Vec3::ZERO;
            for (l, bj) in lp.iter().zip(b) {
                acc += l.truncate() * *bj;
            }
            acc.to_array()
        })
        .collect()
}

/// One colour as a sparse-crate scalar: `sprs`'s SpMV accumulates `N += A · B` with
/// `A = f32` (matrix) and `B = N = Rgb` (vector), so one pass serves three channels.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Rgb(pub Vec4);

impl std::ops::Add for Rgb {
    type Output = Rgb;
    fn add(self, o: Rgb) -> Rgb {
        Rgb(self.0 + o.0)
    }
}

impl std::ops::AddAssign for Rgb {
    fn add_assign(&mut self, o: Rgb) {
        self.0 += o.0;
    }
}

impl<'a> std::ops::Mul<&'a Rgb> for &'a f32 {
    type Output = Rgb;
    fn mul(self, o: &'a Rgb) -> Rgb {
        Rgb(*self * o.0)
    }
}

impl num_traits::Zero for Rgb {
    fn zero() -> Self {
        Rgb(Vec4::ZERO)
    }
    fn is_zero(&self) -> bool {
        self.0 == Vec4::ZERO
    }
}

/// The CSR baseline: `M` as an `sprs` matrix with f32 values `level · c_k`, u32 indices.
pub struct CsrBaseline {
    /// The matrix, `64n × 6N²`.
    pub matrix: sprs::CsMatI<f32, u32, u32>,
}

impl CsrBaseline {
    /// Builds the `sprs` matrix of `m` with column constants `col_scale`.
    pub fn new(m: &TransferMatrix, col_scale: &[f32]) -> Self {
        let indptr: Vec<u32> = m.row_ptr.iter().map(|&x| x as u32).collect();
        let indices: Vec<u32> = m.cols.iter().map(|&k| u32::from(k)).collect();
        let data: Vec<f32> = m
            .cols
            .iter()
            .zip(&m.levels)
            .map(|(&k, &l)| f32::from(l) * col_scale[k as usize])
            .collect();
        let matrix = sprs::CsMatI::new((m.n_rows(), col_scale.len()), indptr, indices, data);
        CsrBaseline { matrix }
    }

    /// `M · L` with `sprs::prod::mul_acc_mat_vec_csr` on row blocks of 64 vertices in
    /// parallel (the crate's SpMV is single-threaded). `light` is `L_k` (not scaled).
    pub fn relight(&self, light: &[Rgb], out: &mut Vec<Rgb>) {
        let n_rows = self.matrix.rows();
        out.clear();
        out.resize(n_rows, Rgb::default());
        let block = N_LOCAL * VERTEX_CHUNK;
        out.par_chunks_mut(block).enumerate().for_each(|(c, o)| {
            let r0 = c * block;
            let view = self.matrix.slice_outer(r0..r0 + o.len());
            sprs::prod::mul_acc_mat_vec_csr(view, light, o);
        });
    }
}
