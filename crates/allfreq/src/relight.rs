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

/// `Σ_i f(i)` over `0..n` with four independent accumulators (lanes `i mod 4`, joined as
/// `(a0 + a1) + (a2 + a3)`), so consecutive gathers do not wait on one add chain. Every
/// Algorithm 4 kernel sums through this, in the same order, so they agree bit for bit.
#[inline(always)]
fn sum4(n: usize, f: impl Fn(usize) -> Vec4) -> Vec4 {
    let (mut a0, mut a1, mut a2, mut a3) = (Vec4::ZERO, Vec4::ZERO, Vec4::ZERO, Vec4::ZERO);
    let mut i = 0;
    while i + 4 <= n {
        a0 += f(i);
        a1 += f(i + 1);
        a2 += f(i + 2);
        a3 += f(i + 3);
        i += 4;
    }
    if i < n {
        a0 += f(i);
    }
    if i + 1 < n {
        a1 += f(i + 1);
    }
    if i + 2 < n {
        a2 += f(i + 2);
    }
    (a0 + a1) + (a2 + a3)
}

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
                *o = sum4(cols.len(), |t| {
                    f32::from(levels[t]) * scaled[cols[t] as usize]
                });
            }
        });
}

/// Scratch of [`relight_biclustered`]: one partial product `P_i` per bicluster.
#[derive(Clone, Debug, Default)]
pub struct RelightScratch {
    partials: Vec<Vec4>,
    /// [`RelightPlan`]'s key table, `2^16` entries so that a `u16` key needs no bounds check.
    keys: Option<U16Table>,
    /// [`RelightPlan`]'s partial products, one `2^16` table per group of bins (a bin's
    /// bin-local `u16` ids index it without a bounds check).
    groups: Vec<U16Table>,
}

/// Entries of a table indexed by any `u16`.
pub(crate) const U16_SPAN: usize = 1 << 16;

/// A table that every `u16` indexes in bounds (the compiler drops the check), 1 MB; only
/// the entries a plan uses are written or read.
pub(crate) type U16Table = Box<[Vec4; U16_SPAN]>;

pub(crate) fn u16_table() -> U16Table {
    vec![Vec4::ZERO; U16_SPAN]
        .into_boxed_slice()
        .try_into()
        .expect("a slice of U16_SPAN values")
}

/// The `u16` index that pads key and id lists to a multiple of 4: its entry of a
/// [`U16Table`] is always zero (keys end below `2^16 / 4 · 4 − 1`, a bin's partial products
/// below 65,535), and `x + 0 = x`, so padding changes no sum.
pub(crate) const ZERO_INDEX: u16 = u16::MAX;

/// `Σ at(i)` over a list of indices padded to a multiple of 4 ([`ZERO_INDEX`], whose entry
/// is zero), in the order of [`sum4`] (lanes `i mod 4`, joined as `(a0 + a1) + (a2 + a3)`):
/// the same bits as `sum4` of the unpadded list, without its tail branches (most
/// bicluster column sets have 1–3 entries, so those branches were mispredicted on every
/// bicluster). `at` reads a [`U16Table`] (no bounds check) or a part of one.
#[inline(always)]
pub(crate) fn sum_padded(idx: &[u16], at: impl Fn(u16) -> Vec4) -> Vec4 {
    let (mut a0, mut a1, mut a2, mut a3) = (Vec4::ZERO, Vec4::ZERO, Vec4::ZERO, Vec4::ZERO);
    for g in idx.chunks_exact(4) {
        a0 += at(g[0]);
        a1 += at(g[1]);
        a2 += at(g[2]);
        a3 += at(g[3]);
    }
    (a0 + a1) + (a2 + a3)
}

/// Bins per rayon task of [`RelightPlan::relight`] (64 / 8 = 8 tasks, each with one table
/// of partial products).
const BINS_PER_GROUP: usize = 8;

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
                let (cols, levels) = b.cluster(c * 1024 + i);
                *p = sum4(cols.len(), |t| {
                    f32::from(levels[t]) * scaled[cols[t] as usize]
                });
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
                let ids = b.clusters_of_row(r);
                let (cols, levels) = b.residual(r);
                *o = sum4(ids.len(), |t| partials[ids[t] as usize])
                    + sum4(cols.len(), |t| {
                        f32::from(levels[t]) * scaled[cols[t] as usize]
                    });
            }
        });
}

/// Algorithm 4 laid out for the cache and for small indices (ours; the sums are those of
/// [`relight_biclustered`], in the same order, so the results are bit-identical to it):
///
/// - **Bin-major.** Rows are visited bin by bin (all vertices of local bin 0, then bin 1,
///   …), one rayon task per group of 8 bins. [`crate::bicluster`] within bins
///   ([`crate::BiclusterSearch::BinTiles`] or `Rows`) emits biclusters bin by bin, so a
///   task computes the partial products of its own biclusters (eq. 4.12) and
///   gathers only from them (≈ 0.1–0.7 MB, resident in L2). Output is bin-major
///   (`out[j·n + p]`), read by [`shade_bin_major`].
/// - **Keys.** A column and its level are one `u16` key `4k + level − 1` (`6N² · 4 = 24,576`
///   for N = 32; plans need N ≤ 52), indexing a table `level · c_k L_k` built once per
///   relight: one load and one add per entry, no conversion or multiply.
/// - **No bounds checks, no tail branches.** Tables have `2^16` entries, so any `u16`
///   indexes them in bounds, and every list (a bicluster's keys, a row's ids, a residual
///   row) is padded with [`ZERO_INDEX`], whose entry is zero, to a multiple of 4, so the
///   sums run whole groups of 4 ([`sum_padded`]). Most biclusters have 1–3 columns: the
///   branches of an unpadded tail were mispredicted on nearly every one.
/// - **Single-column biclusters read the key table.** Their `P_i` is a key-table entry bit
///   for bit, so [`RelightPlan::fold_single_columns`] points their rows at it and drops
///   them from the partial products (the armadillo: 36 % of its biclusters, 70 % of its row
///   memberships).
/// - **Small row lists.** Bicluster ids are local to their bin (`u16` when every bin has
///   fewer than 65,535 biclusters, else `u32`), and per row only two `u16` counts are
///   stored (offsets are running sums inside a bin).
///
/// On the armadillo (26,002 vertices, 76.4M non-zeros; `examples/relight_kernels.rs`) the
/// last three changes together took the plan from 1.3× to 2.5× the speed of `sprs`'s CSR
/// in the same run, and from below our own CSR kernels to 1.6× them. Visiting vertices in
/// order of their normal direction, and numbering biclusters in order of first use, were
/// measured too and changed nothing.
///
/// Built by [`RelightPlan::new`] from a decomposition whose biclusters are bin-contiguous
/// (what the searches within bins produce; others, such as the default search across
/// bins, are refused with `None`: [`crate::SpatialPlan`] takes any). See also
/// [`crate::RunPlan`], the same layout with run-length column sets.
#[derive(Clone, Debug)]
pub struct RelightPlan {
    /// Vertices `n`.
    pub n_vertices: usize,
    /// Cube-map edge N.
    pub face_size: u32,
    /// The bin-major layout with one `u16` key per entry.
    layout: BinMajor<u16>,
    /// With `Some(base)`, the layout is in one index space per bin (see
    /// [`RelightPlan::fold_single_columns`]): indices below `base` are the bin's
    /// multi-column biclusters, `base + key` is entry `key` of the key table.
    key_base: Option<u16>,
    /// With `u16` ids, the rows of each bin are stored in order of their list lengths
    /// ([`RelightPlan::sort_rows_by_length`]): `row_vertex[j·n + r]` is the vertex of the
    /// bin's `r`-th stored row.
    row_vertex: Option<Vec<u32>>,
}

/// The bin-major layout of a decomposition shared by [`RelightPlan`] (one `u16` key per
/// entry) and [`crate::RunPlan`] (one run per stretch of consecutive columns): entries `E`
/// encode the column sets of the biclusters and of the residual rows.
#[derive(Clone, Debug)]
pub(crate) struct BinMajor<E> {
    /// Vertices `n`.
    pub n_vertices: usize,
    /// Per bin, the first bicluster (global id), `65` values.
    pub bin_clusters: Vec<u32>,
    /// Bicluster `i` owns `cluster_entries[cluster_ptr[i]..cluster_ptr[i+1]]`.
    pub cluster_ptr: Vec<u32>,
    pub cluster_entries: Vec<E>,
    /// Bin-major per row: number of bicluster ids and of residual entries.
    pub row_counts: Vec<[u16; 2]>,
    /// Per bin, the first entry of `row_ids` / `residual` (`65` values each).
    pub bin_ids: Vec<u64>,
    pub bin_residual: Vec<u64>,
    /// Bin-local bicluster ids, bin-major rows.
    pub row_ids: LocalIds,
    /// Residual entries, bin-major rows.
    pub residual: Vec<E>,
}

/// Bin-local bicluster ids of [`BinMajor`].
#[derive(Clone, Debug)]
pub(crate) enum LocalIds {
    U16(Vec<u16>),
    U32(Vec<u32>),
}

impl LocalIds {
    /// Bytes at run time.
    pub(crate) fn bytes(&self) -> usize {
        match self {
            LocalIds::U16(v) => 2 * v.len(),
            LocalIds::U32(v) => 4 * v.len(),
        }
    }
}

/// The key of entry `(k, level)`, `4k + level − 1`: its index in a key table
/// ([`write_key_entries`]).
#[inline]
pub(crate) fn key_index(k: u16, level: u8) -> usize {
    4 * usize::from(k) + usize::from(level) - 1
}

/// [`key_index`] as a `u16`, for plans (which need N ≤ 52, so that it fits).
#[inline]
fn key(k: u16, level: u8) -> u16 {
    key_index(k, level) as u16
}

/// The key entries of a lighting, `level · c_k L_k` at [`key_index`]`(k, level)`, into
/// `out` (`scaled` is `c_k L_k`; `out` holds at least `4 · scaled.len()` entries).
pub(crate) fn write_key_entries(scaled: &[Vec4], out: &mut [Vec4]) {
    for (t, &v) in out.chunks_exact_mut(4).zip(scaled) {
        t.copy_from_slice(&[v, 2.0 * v, 3.0 * v, 4.0 * v]);
    }
}

impl<E> BinMajor<E> {
    /// Reorders `b` (validated), encoding each column set (columns, levels) with `encode`
    /// (which appends its entries); `None` when its biclusters are not bin-contiguous (every
    /// bicluster's rows in one bin, bins in increasing order), a row has more than 65,535
    /// entries of a kind, or an index exceeds `u32`.
    ///
    /// With `pad_ids`, every row's `u16` id list is padded with [`ZERO_INDEX`] to a multiple
    /// of 4 entries (for [`sum_padded`]), and a bin may hold at most 65,535 biclusters.
    pub(crate) fn new(
        b: &BiclusteredTransfer,
        pad_ids: bool,
        encode: impl Fn(&[u16], &[u8], &mut Vec<E>),
    ) -> Option<Self> {
        let n = b.n_vertices;
        let n_clusters = b.n_clusters();
        if n_clusters >= u32::MAX as usize {
            return None;
        }
        // The bin of every bicluster, from its rows.
        let mut bin_of = vec![u8::MAX; n_clusters];
        for r in 0..b.n_rows() {
            let j = (r % N_LOCAL) as u8;
            for &c in b.clusters_of_row(r) {
                let slot = &mut bin_of[c as usize];
                if *slot != u8::MAX && *slot != j {
                    return None;
                }
                *slot = j;
            }
        }
        if bin_of.windows(2).any(|w| w[0] > w[1] && w[1] != u8::MAX) || bin_of.contains(&u8::MAX) {
            return None;
        }
        let mut bin_clusters = vec![0u32; N_LOCAL + 1];
        for &j in &bin_of {
            bin_clusters[j as usize + 1] += 1;
        }
        for j in 0..N_LOCAL {
            bin_clusters[j + 1] += bin_clusters[j];
        }
        let max_bin = (0..N_LOCAL)
            .map(|j| bin_clusters[j + 1] - bin_clusters[j])
            .max()
            .unwrap_or(0);
        let small = max_bin <= u32::from(u16::MAX) + u32::from(!pad_ids);
        let mut ids16 = Vec::new();
        let mut ids32 = Vec::new();
        let mut row_counts = Vec::with_capacity(n * N_LOCAL);
        let mut residual = Vec::with_capacity(b.residual_cols.len());
        let (mut bin_ids, mut bin_residual) = (vec![0u64], vec![0u64]);
        for j in 0..N_LOCAL {
            let base = bin_clusters[j];
            for p in 0..n {
                let r = p * N_LOCAL + j;
                let ids = b.clusters_of_row(r);
                let (cols, levels) = b.residual(r);
                let before = residual.len();
                encode(cols, levels, &mut residual);
                let n_res = residual.len() - before;
                let n_ids = if pad_ids && small {
                    ids.len().next_multiple_of(4)
                } else {
                    ids.len()
                };
                if n_ids > usize::from(u16::MAX) || n_res > usize::from(u16::MAX) {
                    return None;
                }
                row_counts.push([n_ids as u16, n_res as u16]);
                for &c in ids {
                    if small {
                        ids16.push((c - base) as u16);
                    } else {
                        ids32.push(c - base);
                    }
                }
                if small {
                    ids16.resize(ids16.len() + n_ids - ids.len(), ZERO_INDEX);
                }
            }
            bin_ids.push((ids16.len() + ids32.len()) as u64);
            bin_residual.push(residual.len() as u64);
        }
        let mut cluster_entries = Vec::with_capacity(b.cluster_cols.len());
        let mut cluster_ptr = Vec::with_capacity(n_clusters + 1);
        cluster_ptr.push(0u32);
        for i in 0..n_clusters {
            let (cols, levels) = b.cluster(i);
            encode(cols, levels, &mut cluster_entries);
            cluster_ptr.push(u32::try_from(cluster_entries.len()).ok()?);
        }
        Some(BinMajor {
            n_vertices: n,
            bin_clusters,
            cluster_ptr,
            cluster_entries,
            row_counts,
            bin_ids,
            bin_residual,
            row_ids: if small {
                LocalIds::U16(ids16)
            } else {
                LocalIds::U32(ids32)
            },
            residual,
        })
    }

    /// Bytes at run time, entries of `entry_bytes` each: the entries, 2 or 4 per row
    /// membership, 4 per row (two counts), 4 per bicluster offset.
    pub(crate) fn bytes(&self, entry_bytes: usize) -> usize {
        entry_bytes * (self.cluster_entries.len() + self.residual.len())
            + self.row_ids.bytes()
            + 4 * self.row_counts.len()
            + 4 * self.cluster_ptr.len()
    }

    /// `partials` (one per bicluster) split into one slice per bin.
    pub(crate) fn split_bins<'a, P>(&self, mut rest: &'a mut [P]) -> Vec<&'a mut [P]> {
        let mut bins = Vec::with_capacity(N_LOCAL);
        for j in 0..N_LOCAL {
            let len = (self.bin_clusters[j + 1] - self.bin_clusters[j]) as usize;
            let (head, tail) = rest.split_at_mut(len);
            bins.push(head);
            rest = tail;
        }
        bins
    }

    /// The entries of the `i`-th bicluster of bin `j`.
    #[inline(always)]
    pub(crate) fn cluster(&self, j: usize, i: usize) -> &[E] {
        let c = self.bin_clusters[j] as usize + i;
        &self.cluster_entries[self.cluster_ptr[c] as usize..self.cluster_ptr[c + 1] as usize]
    }

    /// [`Self::for_rows`] for a bin whose rows are stored in the order `order` (the vertex
    /// of each stored row): row `r`'s result goes to `out[order[r]]`.
    #[inline(always)]
    pub(crate) fn for_rows_in<T: Copy, V>(
        &self,
        j: usize,
        ids: &[T],
        order: &[u32],
        out: &mut [V],
        mut f: impl FnMut(&[T], &[E]) -> V,
    ) {
        let n = self.n_vertices;
        let mut ia = self.bin_ids[j] as usize;
        let mut ra = self.bin_residual[j] as usize;
        let counts = &self.row_counts[j * n..(j + 1) * n];
        for (&p, &[nc, nr]) in order.iter().zip(counts) {
            let (ie, re) = (ia + nc as usize, ra + nr as usize);
            out[p as usize] = f(&ids[ia..ie], &self.residual[ra..re]);
            (ia, ra) = (ie, re);
        }
    }

    /// Calls `f(bicluster ids, residual entries)` for every row of bin `j` in vertex order,
    /// writing its result to `out` (`n` values).
    #[inline(always)]
    pub(crate) fn for_rows<T: Copy, V>(
        &self,
        j: usize,
        ids: &[T],
        out: &mut [V],
        mut f: impl FnMut(&[T], &[E]) -> V,
    ) {
        let n = self.n_vertices;
        let mut ia = self.bin_ids[j] as usize;
        let mut ra = self.bin_residual[j] as usize;
        let counts = &self.row_counts[j * n..(j + 1) * n];
        for (o, &[nc, nr]) in out.iter_mut().zip(counts) {
            let (ie, re) = (ia + nc as usize, ra + nr as usize);
            *o = f(&ids[ia..ie], &self.residual[ra..re]);
            (ia, ra) = (ie, re);
        }
    }
}

impl RelightPlan {
    /// Reorders `b` (validated); `None` when its biclusters are not bin-contiguous (every
    /// bicluster's rows in one bin, bins in increasing order), a row has more than 65,535
    /// entries of a kind, or an index exceeds `u32`.
    pub fn new(b: &BiclusteredTransfer) -> Option<Self> {
        // Keys `4k + level − 1` of every column must fit a `u16` below [`ZERO_INDEX`] (N ≤ 52).
        let n_keys = 4 * 6 * (b.face_size as usize).pow(2);
        if n_keys > usize::from(ZERO_INDEX) {
            return None;
        }
        let mut layout = BinMajor::new(b, true, |cols, levels, out| {
            out.extend(cols.iter().zip(levels).map(|(&k, &l)| key(k, l)));
            out.resize(out.len().next_multiple_of(4), ZERO_INDEX);
        })?;
        let key_base = Self::fold_single_columns(&mut layout, n_keys);
        let row_vertex = Self::sort_rows_by_length(&mut layout);
        Some(RelightPlan {
            n_vertices: b.n_vertices,
            face_size: b.face_size,
            layout,
            key_base,
            row_vertex,
        })
    }

    /// Stores the rows of every bin in order of (padded id count, padded residual count),
    /// vertex order among equals, and returns the vertex of each stored row (`None`, layout
    /// unchanged, for `u32` ids). In vertex order the two inner loops of a row ran a
    /// different number of groups from one row to the next, so their exits were
    /// mispredicted about once per row; sorted, the counts repeat in long runs. Each row
    /// keeps its own lists in their order, so every sum is unchanged, bit for bit.
    fn sort_rows_by_length(layout: &mut BinMajor<u16>) -> Option<Vec<u32>> {
        let LocalIds::U16(ids) = &layout.row_ids else {
            return None;
        };
        let n = layout.n_vertices;
        let mut new_ids = Vec::with_capacity(ids.len());
        let mut new_residual = Vec::with_capacity(layout.residual.len());
        let mut new_counts = Vec::with_capacity(layout.row_counts.len());
        let mut row_vertex = Vec::with_capacity(layout.row_counts.len());
        let mut starts = vec![[0usize; 2]; n];
        for j in 0..N_LOCAL {
            let counts = &layout.row_counts[j * n..(j + 1) * n];
            let (mut ia, mut ra) = (layout.bin_ids[j] as usize, layout.bin_residual[j] as usize);
            for (start, &[nc, nr]) in starts.iter_mut().zip(counts) {
                *start = [ia, ra];
                ia += usize::from(nc);
                ra += usize::from(nr);
            }
            let mut order: Vec<u32> = (0..n as u32).collect();
            order.sort_by_key(|&p| counts[p as usize]);
            for &p in &order {
                let ([ia, ra], [nc, nr]) = (starts[p as usize], counts[p as usize]);
                new_ids.extend_from_slice(&ids[ia..ia + usize::from(nc)]);
                new_residual.extend_from_slice(&layout.residual[ra..ra + usize::from(nr)]);
                new_counts.push([nc, nr]);
            }
            row_vertex.extend(order);
        }
        layout.row_ids = LocalIds::U16(new_ids);
        layout.residual = new_residual;
        layout.row_counts = new_counts;
        Some(row_vertex)
    }

    /// Single-column biclusters (a third of the armadillo's, holding 70 % of its row
    /// memberships) have the partial product `P_i = a · L_k` (eq. 4.12), which is entry
    /// `key` of the key table, bit for bit. When every bin's other biclusters number at most
    /// `ZERO_INDEX − n_keys`, this rewrites the layout into one `u16` index space per bin:
    /// multi-column biclusters get ids `0..` in order of their length, a single-column one and
    /// every residual or bicluster key become `base + key` with `base = ZERO_INDEX − n_keys`.
    /// A relight then reads those `P_i` from the key table instead of copying them first;
    /// every row still sums the same values in the same order. Returns `Some(base)`, or
    /// `None` (layout unchanged) when a bin has too many biclusters or ids are not `u16`.
    fn fold_single_columns(layout: &mut BinMajor<u16>, n_keys: usize) -> Option<u16> {
        if !matches!(layout.row_ids, LocalIds::U16(_)) {
            return None;
        }
        let base = usize::from(ZERO_INDEX).checked_sub(n_keys)?;
        let single = |e: &[u16]| e.len() == 4 && e[1..].iter().all(|&x| x == ZERO_INDEX);
        // New index of every bicluster (bin-local), and per bin the multi-column ones in
        // their new order: by padded length, old order among equals, so that the loop of
        // partial products runs the same number of groups for long stretches (its exit was
        // mispredicted whenever the length changed).
        let mut new_index = Vec::with_capacity(layout.cluster_ptr.len() - 1);
        let mut multi_order: Vec<Vec<usize>> = Vec::with_capacity(N_LOCAL);
        for j in 0..N_LOCAL {
            let first = new_index.len();
            let mut multi = Vec::new();
            for i in 0..(layout.bin_clusters[j + 1] - layout.bin_clusters[j]) as usize {
                let e = layout.cluster(j, i);
                if single(e) {
                    new_index.push(base + usize::from(e[0]));
                } else {
                    new_index.push(usize::MAX);
                    multi.push(i);
                }
            }
            if multi.len() > base {
                return None;
            }
            multi.sort_by_key(|&i| layout.cluster(j, i).len());
            for (rank, &i) in multi.iter().enumerate() {
                new_index[first + i] = rank;
            }
            multi_order.push(multi);
        }
        let shift = |k: u16| {
            if k == ZERO_INDEX {
                k
            } else {
                (base + usize::from(k)) as u16
            }
        };
        // Row ids, bin by bin.
        let LocalIds::U16(ids) = &mut layout.row_ids else {
            return None;
        };
        for j in 0..N_LOCAL {
            let first = layout.bin_clusters[j] as usize;
            let range = layout.bin_ids[j] as usize..layout.bin_ids[j + 1] as usize;
            for id in &mut ids[range] {
                if *id != ZERO_INDEX {
                    *id = new_index[first + usize::from(*id)] as u16;
                }
            }
        }
        for k in &mut layout.residual {
            *k = shift(*k);
        }
        // Keep the multi-column biclusters' entries only, in the new index space.
        let mut entries = Vec::new();
        let mut ptr = vec![0u32];
        let mut bin_clusters = vec![0u32];
        for (j, multi) in multi_order.iter().enumerate() {
            for &i in multi {
                entries.extend(layout.cluster(j, i).iter().map(|&k| shift(k)));
                ptr.push(u32::try_from(entries.len()).ok()?);
            }
            bin_clusters.push(bin_clusters[j] + multi.len() as u32);
        }
        layout.cluster_entries = entries;
        layout.cluster_ptr = ptr;
        layout.bin_clusters = bin_clusters;
        Some(base as u16)
    }

    /// Bytes of the plan at run time (what a relight reads): 2 per bicluster key, 2 or 4 per
    /// row membership, 2 per residual key, 4 per row (two counts), 4 per bicluster offset,
    /// and 4 per row for its vertex where rows are sorted.
    pub fn bytes(&self) -> usize {
        self.layout.bytes(2) + self.row_vertex.as_ref().map_or(0, |v| 4 * v.len())
    }

    /// `L_p` of every vertex, bin-major: `out[j·n + p]` is row `64p + j` of
    /// [`relight_biclustered`] (bit-identical: `f32::from(l) · x` is the same product).
    pub fn relight(&self, scaled: &[Vec4], scratch: &mut RelightScratch, out: &mut Vec<Vec4>) {
        let n = self.n_vertices;
        assert!(
            4 * scaled.len() <= usize::from(ZERO_INDEX),
            "lighting of more columns than a plan has"
        );
        let table = &mut **scratch.keys.get_or_insert_with(u16_table);
        write_key_entries(scaled, &mut table[..]);
        let table = &*table;
        let layout = &self.layout;
        out.resize(n * N_LOCAL, Vec4::ZERO);
        if n == 0 {
            return;
        }
        match &layout.row_ids {
            LocalIds::U16(ids) => {
                let row_vertex = self
                    .row_vertex
                    .as_deref()
                    .expect("u16 plans sort their rows");
                let order = |j: usize| &row_vertex[j * n..(j + 1) * n];
                // One task per group of bins, each with its own table of partial products.
                let n_groups = N_LOCAL / BINS_PER_GROUP;
                scratch.groups.resize_with(n_groups, u16_table);
                scratch
                    .groups
                    .par_iter_mut()
                    .zip(out.par_chunks_mut(n * BINS_PER_GROUP))
                    .enumerate()
                    .for_each(|(g, (partials, bins))| {
                        if let Some(base) = self.key_base {
                            // One table: the partial products below `base`, the key table
                            // above it (written once per group), zero at ZERO_INDEX.
                            let base = usize::from(base);
                            let n_keys = 4 * scaled.len();
                            partials[base..base + n_keys].copy_from_slice(&table[..n_keys]);
                            partials[usize::from(ZERO_INDEX)] = Vec4::ZERO;
                        }
                        for (jg, bin) in bins.chunks_mut(n).enumerate() {
                            let j = g * BINS_PER_GROUP + jg;
                            let n_bin =
                                (layout.bin_clusters[j + 1] - layout.bin_clusters[j]) as usize;
                            match self.key_base {
                                Some(base) => {
                                    let (low, keys) = partials.split_at_mut(usize::from(base));
                                    // `keys[i − base]`; `ZERO_INDEX − base` is its last, zero entry.
                                    let at = |i: u16| keys[usize::from(i - base)];
                                    for (i, p) in low[..n_bin].iter_mut().enumerate() {
                                        *p = sum_padded(layout.cluster(j, i), at);
                                    }
                                    let all = &**partials;
                                    let at = |i: u16| all[usize::from(i)];
                                    layout.for_rows_in(j, ids, order(j), bin, |a, k| {
                                        sum_padded(a, at) + sum_padded(k, at)
                                    });
                                }
                                None => {
                                    let key = |i: u16| table[usize::from(i)];
                                    for (i, p) in partials[..n_bin].iter_mut().enumerate() {
                                        *p = sum_padded(layout.cluster(j, i), key);
                                    }
                                    partials[usize::from(ZERO_INDEX)] = Vec4::ZERO;
                                    let partials = &**partials;
                                    layout.for_rows_in(j, ids, order(j), bin, |a, k| {
                                        sum_padded(a, |i| partials[usize::from(i)])
                                            + sum_padded(k, key)
                                    });
                                }
                            }
                        }
                    });
            }
            LocalIds::U32(ids) => {
                scratch
                    .partials
                    .resize(layout.cluster_ptr.len() - 1, Vec4::ZERO);
                layout
                    .split_bins(&mut scratch.partials)
                    .into_par_iter()
                    .zip(out.par_chunks_mut(n))
                    .enumerate()
                    .for_each(|(j, (partials, bin))| {
                        for (i, p) in partials.iter_mut().enumerate() {
                            let keys = layout.cluster(j, i);
                            *p = sum4(keys.len(), |t| table[usize::from(keys[t])]);
                        }
                        let partials = &*partials;
                        layout.for_rows(j, ids, bin, |a, k| plan_row(a, k, partials, table));
                    });
            }
        }
    }
}

/// One row of [`RelightPlan::relight`]: its biclusters' partial products (eq. 4.13) plus
/// its residual keys (eq. 4.15).
#[inline(always)]
fn plan_row<T: Copy + Into<u64>>(
    row_ids: &[T],
    keys: &[u16],
    partials: &[Vec4],
    table: &[Vec4],
) -> Vec4 {
    sum4(row_ids.len(), |t| partials[row_ids[t].into() as usize])
        + sum4(keys.len(), |t| table[keys[t] as usize])
}

/// [`shade`] of bin-major rows (`rows[j·n + p]`, as [`RelightPlan::relight`] writes them).
pub fn shade_bin_major(rows: &[Vec4], n_vertices: usize, responses: &Responses) -> Vec<[f32; 3]> {
    const CHUNK: usize = 1024;
    let mut out = vec![[0.0f32; 3]; n_vertices];
    out.par_chunks_mut(CHUNK)
        .enumerate()
        .for_each(|(c, block)| {
            let p0 = c * CHUNK;
            let mut acc = vec![Vec3::ZERO; block.len()];
            for j in 0..N_LOCAL {
                let lp = &rows[j * n_vertices + p0..j * n_vertices + p0 + block.len()];
                match responses {
                    Responses::Shared(b) => {
                        let bj = b[j];
                        for (a, l) in acc.iter_mut().zip(lp) {
                            *a += l.truncate() * bj;
                        }
                    }
                    Responses::PerVertex(v) => {
                        for (i, (a, l)) in acc.iter_mut().zip(lp).enumerate() {
                            *a += l.truncate() * v[p0 + i][j];
                        }
                    }
                }
            }
            for (o, a) in block.iter_mut().zip(acc) {
                *o = a.to_array();
            }
        });
    out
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

impl Responses {
    /// Vertex `p`'s 64 responses.
    #[inline]
    pub fn of(&self, p: usize) -> &[Vec3; N_LOCAL] {
        match self {
            Responses::Shared(b) => b,
            Responses::PerVertex(v) => &v[p],
        }
    }

    /// The responses as `[r, g, b, 0]`, 64 shared or 64 per vertex (vertex-major): the
    /// layout of `prt_gpu::GpuAllFreq::set_responses`.
    pub fn to_rgba(&self) -> Vec<[f32; 4]> {
        let rgba = |b: &[Vec3; N_LOCAL]| b.map(|x| x.extend(0.0).to_array());
        match self {
            Responses::Shared(b) => rgba(b).to_vec(),
            Responses::PerVertex(v) => v.iter().flat_map(rgba).collect(),
        }
    }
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
        .map(|(p, lp)| shade_vertex(responses.of(p), |j| lp[j]))
        .collect()
}

/// `Σ_j b_j · (L_p)_j` of one vertex, `row(j)` its row of bin `j`, summed in bin order
/// (the order of every shading path, so they agree bit for bit).
#[inline]
pub(crate) fn shade_vertex(b: &[Vec3; N_LOCAL], row: impl Fn(usize) -> Vec4) -> [f32; 3] {
    let mut acc = Vec3::ZERO;
    for (j, bj) in b.iter().enumerate() {
        acc += row(j).truncate() * *bj;
    }
    acc.to_array()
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

#[cfg(test)]
mod tests {
    use super::*;
    use crate::{BiclusterConfig, bicluster};

    /// `n` vertices on a 6×4×4 cube (96 columns): row `(p, j)` keeps the columns of a
    /// prototype of `(p mod 3, j)` that vertex `p`'s pattern does not drop, so rows share
    /// column sets of every width, down to single columns.
    fn matrix(n: usize) -> TransferMatrix {
        let (mut row_ptr, mut cols, mut levels) = (vec![0u64], Vec::new(), Vec::new());
        for p in 0..n {
            for j in 0..N_LOCAL {
                for k in 0..96u16 {
                    let proto = (usize::from(k) * 7 + j * 3 + p % 3) % 5 < 2;
                    let dropped = (usize::from(k) + p * 11) % 13 == 0;
                    if proto && !dropped {
                        cols.push(k);
                        levels.push(1 + ((usize::from(k) + j) % 4) as u8);
                    }
                }
                row_ptr.push(cols.len() as u64);
            }
        }
        TransferMatrix {
            n_vertices: n,
            face_size: 4,
            row_ptr,
            cols,
            levels,
        }
    }

    #[test]
    fn plan_layouts_are_bit_identical_to_algorithm_4() {
        let m = matrix(40);
        // The bin-major layout needs biclusters within one bin.
        let b = bicluster(
            &m,
            &BiclusterConfig {
                search: crate::BiclusterSearch::BinTiles,
                ..BiclusterConfig::default()
            },
        );
        let scaled: Vec<Vec4> = (0..96)
            .map(|k| Vec4::new(0.1 + k as f32 * 0.37, 1.0 / (1.0 + k as f32), 0.5, 0.0))
            .collect();
        let mut reference = Vec::new();
        relight_biclustered(&b, &scaled, &mut RelightScratch::default(), &mut reference);
        let folded = RelightPlan::new(&b).expect("plan");
        assert!(folded.key_base.is_some(), "small bins fold");
        let singles = (0..b.n_clusters())
            .filter(|&i| b.cluster_ptr[i + 1] - b.cluster_ptr[i] == 1)
            .count();
        assert!(singles > 0, "the case has single-column biclusters");
        // The same plan without the fold: every bicluster's partial product computed.
        let mut layout = BinMajor::new(&b, true, |cols, levels, out| {
            out.extend(cols.iter().zip(levels).map(|(&k, &l)| key(k, l)));
            out.resize(out.len().next_multiple_of(4), ZERO_INDEX);
        })
        .expect("layout");
        let row_vertex = RelightPlan::sort_rows_by_length(&mut layout);
        let unfolded = RelightPlan {
            layout,
            key_base: None,
            row_vertex,
            ..folded.clone()
        };
        // Sorting reorders rows: this case has rows of several lengths in one bin.
        let order = folded.row_vertex.as_ref().expect("u16 rows are sorted");
        assert!(
            order[..m.n_vertices].windows(2).any(|w| w[0] > w[1]),
            "the sort moves rows"
        );
        // One scratch for both, in both orders: a table left by one plan must not leak.
        let mut scratch = RelightScratch::default();
        for plan in [&folded, &unfolded, &folded] {
            let mut rows = Vec::new();
            plan.relight(&scaled, &mut scratch, &mut rows);
            for p in 0..m.n_vertices {
                for j in 0..N_LOCAL {
                    assert_eq!(
                        rows[j * m.n_vertices + p].to_array().map(f32::to_bits),
                        reference[p * N_LOCAL + j].to_array().map(f32::to_bits),
                        "row ({p}, {j}), folded {}",
                        plan.key_base.is_some()
                    );
                }
            }
        }
    }
}

/// Algorithm 4 as plain `u32` lists, for a GPU (`prt_gpu::GpuAllFreq`): one table holds
/// the `n_keys = 4 · 6N²` key entries `level · c_k L_k` (index `4k + level − 1`), then the
/// partial product of every multi-column bicluster; a row sums the table entries its ids
/// name (its biclusters, single-column ones as their key, then its residual keys).
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct FlatAlgorithm4 {
    /// Vertices `n` (rows `64 n`).
    pub n_vertices: usize,
    /// `4 · 6N²`.
    pub n_keys: usize,
    /// Multi-column bicluster `i` (table entry `n_keys + i`) sums the keys
    /// `cluster_keys[cluster_ptr[i]..cluster_ptr[i+1]]`.
    pub cluster_ptr: Vec<u32>,
    /// Keys of the multi-column biclusters.
    pub cluster_keys: Vec<u32>,
    /// Row `r` sums the table entries `row_ids[row_ptr[r]..row_ptr[r+1]]`.
    pub row_ptr: Vec<u32>,
    /// Table indices of every row.
    pub row_ids: Vec<u32>,
}

impl FlatAlgorithm4 {
    /// The lists of `b` (validated); `None` when an index or offset exceeds `u32`.
    pub fn new(b: &BiclusteredTransfer) -> Option<Self> {
        let n_keys = 4 * 6 * (b.face_size as usize).pow(2);
        // Below 4 · 6 · 64² for every face size, so a u32.
        let key = |k: u16, l: u8| key_index(k, l) as u32;
        let mut index = vec![u32::MAX; b.n_clusters()];
        let mut cluster_ptr = vec![0u32];
        let mut cluster_keys = Vec::new();
        for (c, slot) in index.iter_mut().enumerate() {
            let (cols, levels) = b.cluster(c);
            if cols.len() == 1 {
                *slot = key(cols[0], levels[0]);
            } else {
                *slot = u32::try_from(n_keys + cluster_ptr.len() - 1).ok()?;
                cluster_keys.extend(cols.iter().zip(levels).map(|(&k, &l)| key(k, l)));
                cluster_ptr.push(u32::try_from(cluster_keys.len()).ok()?);
            }
        }
        let mut row_ptr = Vec::with_capacity(b.n_rows() + 1);
        let mut row_ids = Vec::with_capacity(b.row_clusters.len() + b.residual_cols.len());
        row_ptr.push(0u32);
        for r in 0..b.n_rows() {
            row_ids.extend(b.clusters_of_row(r).iter().map(|&c| index[c as usize]));
            let (cols, levels) = b.residual(r);
            row_ids.extend(cols.iter().zip(levels).map(|(&k, &l)| key(k, l)));
            row_ptr.push(u32::try_from(row_ids.len()).ok()?);
        }
        Some(FlatAlgorithm4 {
            n_vertices: b.n_vertices,
            n_keys,
            cluster_ptr,
            cluster_keys,
            row_ptr,
            row_ids,
        })
    }

    /// The key entries of a lighting (`scaled` is `c_k L_k`): the first `n_keys` entries
    /// of the table, `[r, g, b, 0]`.
    pub fn key_table(scaled: &[Vec4]) -> Vec<[f32; 4]> {
        let mut keys = vec![Vec4::ZERO; 4 * scaled.len()];
        write_key_entries(scaled, &mut keys);
        keys.iter().map(|v| v.to_array()).collect()
    }
}
