//! The bake (visibility of every sub-direction of every texel from every vertex) and the
//! transfer matrix `M` assembled from it (eq. 4.9).
//!
//! **What is stored.** `M_p` is a function of two things only: the vertex's tangent frame
//! (which bin each sub-direction falls in) and one visibility bit per sub-direction. The bake
//! therefore stores, per vertex, the frame (9 floats) and `4·6N²` bits (768 `u32` for N = 32,
//! 3 KiB), a fixed-width record that the bake driver shards and an archive concatenates;
//! [`transfer_matrix`] rebuilds `M` from it exactly (same f32 frame, same binning code).
//! A sparse `M` itself is about 3 bytes per non-zero (u16 column + u8 level), ≈ 10 KB per vertex.
//!
//! **Entries (inferred construction of biscale.md §3(a)).** `(M_p)_{jk} = level · c_k` with
//! `level` = the number of the texel's 2×2 sub-directions that are above the horizon, not
//! occluded (ray cast from the vertex offset along its normal), and fall in local bin `j`;
//! `c_k = Δω_k/4` (exact texel solid angle over 4). Only the level (1..=4) is stored per
//! entry; the column constants once.

use glam::Vec3;
use prt_accel::Occluder;
use prt_bake::{BakeSettings, Progress, Receivers, Shard};
use prt_geom::{Frame, Ray};
use rayon::prelude::*;

use crate::basis::{CubeBasis, SUBSAMPLES};
use crate::local::{N_LOCAL, local_bin};

/// Settings of [`bake_transfer`].
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct AllFreqConfig {
    /// Cube-map edge N (6·N² global directions; 32 by default).
    pub face_size: u32,
    /// Distance ray origins move along the normal (world units).
    pub ray_offset: f32,
    /// Which receivers to bake.
    pub shard: Shard,
}

impl Default for AllFreqConfig {
    fn default() -> Self {
        AllFreqConfig {
            face_size: crate::basis::DEFAULT_FACE_SIZE,
            ray_offset: prt_scene::RAY_OFFSET_MIN,
            shard: Shard::WHOLE,
        }
    }
}

/// The output of [`bake_transfer`] for one shard: plain data.
#[derive(Clone, Debug, PartialEq)]
pub struct AllFreqBake {
    /// Cube-map edge N.
    pub face_size: u32,
    /// Global index of the first vertex here.
    pub first_vertex: usize,
    /// Tangent frames `(x, y, z)` row by row, 9 floats per vertex (`z` is the normal).
    pub frames: Vec<[f32; 9]>,
    /// Visibility bits, [`words_per_vertex`] words per vertex: bit `4k + q` of the vertex's
    /// words is sub-direction `q` of texel `k` (word `b / 32`, bit `b % 32`); 0 below the horizon.
    pub visibility: Vec<u32>,
}

impl AllFreqBake {
    /// Checks sizes and values (for data read from files): face size in
    /// `1..=MAX_FACE_SIZE`, [`words_per_vertex`] words per frame, finite unit-length frames.
    pub fn validate(&self) -> Result<(), String> {
        if !(1..=crate::basis::MAX_FACE_SIZE).contains(&self.face_size) {
            return Err(format!(
                "cube face size {} outside 1..={}",
                self.face_size,
                crate::basis::MAX_FACE_SIZE
            ));
        }
        let words = words_per_vertex(self.face_size);
        if self.visibility.len() != self.frames.len() * words {
            return Err(format!(
                "{} visibility words for {} vertices, expected {words} each",
                self.visibility.len(),
                self.frames.len()
            ));
        }
        for (i, f) in self.frames.iter().enumerate() {
            let z = Vec3::new(f[6], f[7], f[8]);
            if f.iter().any(|x| !x.is_finite()) || (z.length() - 1.0).abs() > 1e-3 {
                return Err(format!("frame {i} is not a finite orthonormal frame"));
            }
        }
        Ok(())
    }
}

/// `u32` words of visibility per vertex for edge `face_size`: `⌈4·6N² / 32⌉`.
pub fn words_per_vertex(face_size: u32) -> usize {
    (SUBSAMPLES * 6 * (face_size * face_size) as usize).div_ceil(32)
}

/// The frame of a vertex normal (`Frame::from_normal` of the normalised normal, +Y when
/// degenerate), as stored.
pub fn vertex_frame(normal: Vec3) -> [f32; 9] {
    let f = Frame::from_normal(normal.try_normalize().unwrap_or(Vec3::Y));
    [
        f.x.x, f.x.y, f.x.z, f.y.x, f.y.y, f.y.z, f.z.x, f.z.y, f.z.z,
    ]
}

fn frame_of(f: &[f32; 9]) -> Frame {
    Frame {
        x: Vec3::new(f[0], f[1], f[2]),
        y: Vec3::new(f[3], f[4], f[5]),
        z: Vec3::new(f[6], f[7], f[8]),
    }
}

/// Bakes the visibility of every sub-direction for the receivers of `config.shard`
/// (streamed through `prt_bake::bake_records`: parallel, deterministic, shardable).
/// Rays are cast with `occluder` from `position + ray_offset · normal` to infinity.
pub fn bake_transfer(
    receivers: &Receivers<'_>,
    occluder: &dyn Occluder,
    config: &AllFreqConfig,
    progress: Progress<'_>,
) -> AllFreqBake {
    let basis = CubeBasis::new(config.face_size);
    let words = words_per_vertex(config.face_size);
    let settings = BakeSettings {
        n_samples: (basis.n_texels() * SUBSAMPLES) as u32,
        seed: 0,
        ray_offset: config.ray_offset,
        shard: config.shard,
    };
    let range = config.shard.range(receivers.len());
    let frames: Vec<[f32; 9]> = receivers.normals[range.clone()]
        .iter()
        .map(|&n| vertex_frame(n))
        .collect();
    let visibility = prt_bake::bake_records(receivers, &settings, words, progress, |r, _, out| {
        let f = frame_of(&vertex_frame(r.normal));
        let origin = r.position + f.z * config.ray_offset;
        for (b, d) in basis.sub_directions.iter().enumerate() {
            if f.to_local(*d).z > 0.0 && !occluder.occluded(&Ray::new(origin, *d), f32::INFINITY) {
                out[b / 32] |= 1 << (b % 32);
            }
        }
    });
    AllFreqBake {
        face_size: config.face_size,
        first_vertex: range.start,
        frames,
        visibility,
    }
}

/// The stacked transfer matrix `M ∈ R^{64n × 6N²}` in CSR form with level-valued entries:
/// row `64·p + j` is local bin `j` of vertex `p`; entry value `level · col_scale[k]`.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct TransferMatrix {
    /// Vertices `n` (rows are `64 n`).
    pub n_vertices: usize,
    /// Cube-map edge N (columns are `6N²`).
    pub face_size: u32,
    /// Row starts, `64n + 1` offsets into `cols` / `levels`.
    pub row_ptr: Vec<u64>,
    /// Column (texel) of each entry, increasing within a row.
    pub cols: Vec<u16>,
    /// Level 1..=4 of each entry.
    pub levels: Vec<u8>,
}

impl TransferMatrix {
    /// Rows, `64 n`.
    pub fn n_rows(&self) -> usize {
        self.row_ptr.len() - 1
    }

    /// Non-zeros.
    pub fn nnz(&self) -> usize {
        self.cols.len()
    }

    /// Checks the structure (for data read from files): `64n + 1` increasing offsets ending at
    /// the entry count, columns below `6N²` and increasing within a row, levels in 1..=4.
    pub fn validate(&self) -> Result<(), String> {
        let n_cols = 6 * (self.face_size as usize).pow(2);
        check_rows(
            &self.row_ptr,
            self.n_vertices * N_LOCAL,
            &self.cols,
            n_cols,
            true,
        )?;
        if self.levels.len() != self.cols.len() {
            return Err("levels and columns differ in length".into());
        }
        if let Some(i) = self.levels.iter().position(|l| !(1..=4).contains(l)) {
            return Err(format!("entry {i} has level {}, not 1..=4", self.levels[i]));
        }
        Ok(())
    }

    /// The entries of row `r`: `(columns, levels)`.
    pub fn row(&self, r: usize) -> (&[u16], &[u8]) {
        let (a, b) = (self.row_ptr[r] as usize, self.row_ptr[r + 1] as usize);
        (&self.cols[a..b], &self.levels[a..b])
    }
}

/// The 64 rows of one vertex: `(col, level)` pairs per bin, columns increasing.
fn vertex_rows(basis: &CubeBasis, frame: &[f32; 9], bits: &[u32]) -> Vec<Vec<(u16, u8)>> {
    let f = frame_of(frame);
    let mut rows: Vec<Vec<(u16, u8)>> = vec![Vec::new(); N_LOCAL];
    for k in 0..basis.n_texels() {
        let base = SUBSAMPLES * k;
        let nibble = (bits[base / 32] >> (base % 32)) & 0xF;
        if nibble == 0 {
            continue;
        }
        let mut bins = [(usize::MAX, 0u8); SUBSAMPLES];
        for q in 0..SUBSAMPLES {
            if nibble & (1 << q) == 0 {
                continue;
            }
            let Some(j) = local_bin(f.to_local(basis.sub_directions[base + q])) else {
                continue;
            };
            if let Some(slot) = bins.iter_mut().find(|(b, _)| *b == j || *b == usize::MAX) {
                slot.0 = j;
                slot.1 += 1;
            }
        }
        for &(j, level) in bins.iter().filter(|(b, _)| *b != usize::MAX) {
            rows[j].push((k as u16, level));
        }
    }
    rows
}

/// Assembles `M` from a bake (all its vertices, in order), in parallel over vertices.
pub fn transfer_matrix(bake: &AllFreqBake) -> TransferMatrix {
    let basis = CubeBasis::new(bake.face_size);
    let words = words_per_vertex(bake.face_size);
    let per_vertex: Vec<Vec<Vec<(u16, u8)>>> = bake
        .frames
        .par_iter()
        .enumerate()
        .map(|(p, f)| vertex_rows(&basis, f, &bake.visibility[p * words..(p + 1) * words]))
        .collect();
    let nnz: usize = per_vertex.iter().flatten().map(Vec::len).sum();
    let mut m = TransferMatrix {
        n_vertices: bake.frames.len(),
        face_size: bake.face_size,
        row_ptr: Vec::with_capacity(per_vertex.len() * N_LOCAL + 1),
        cols: Vec::with_capacity(nnz),
        levels: Vec::with_capacity(nnz),
    };
    m.row_ptr.push(0);
    for row in per_vertex.iter().flatten() {
        for &(k, l) in row {
            m.cols.push(k);
            m.levels.push(l);
        }
        m.row_ptr.push(m.cols.len() as u64);
    }
    m
}

/// Checks CSR-like offsets `ptr` (`n_rows + 1`, from 0, non-decreasing, ending at
/// `cols.len()`) and that every column is below `n_cols` (and increasing within a row when
/// `increasing`).
pub(crate) fn check_rows<T: Copy + Into<usize>>(
    ptr: &[u64],
    n_rows: usize,
    cols: &[T],
    n_cols: usize,
    increasing: bool,
) -> Result<(), String> {
    if ptr.len() != n_rows + 1 || ptr[0] != 0 || ptr[n_rows] as usize != cols.len() {
        return Err(format!(
            "row offsets: {} offsets ending at {:?} for {n_rows} rows and {} entries",
            ptr.len(),
            ptr.last(),
            cols.len()
        ));
    }
    for r in 0..n_rows {
        let (a, b) = (ptr[r] as usize, ptr[r + 1] as usize);
        if a > b {
            return Err(format!("row {r}: offsets decrease"));
        }
        let row = &cols[a..b];
        if let Some(c) = row.iter().find(|&&c| c.into() >= n_cols) {
            return Err(format!(
                "row {r}: index {} out of range 0..{n_cols}",
                (*c).into()
            ));
        }
        if increasing && row.windows(2).any(|w| w[0].into() >= w[1].into()) {
            return Err(format!("row {r}: indices not increasing"));
        }
    }
    Ok(())
}
