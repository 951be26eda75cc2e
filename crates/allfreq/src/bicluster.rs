//! Lossless biclustering of a transfer matrix (dissertation eqs. 4.11–4.16, Algorithm 3).
//!
//! A bicluster is a row set `R` and a column set `K` on which all rows of `R` hold the same
//! values `a_K` (eq. 4.11); `B = 1_R a_Kᵀ`. `M = Σ_i B_i + D` with disjoint supports and `D`
//! the residual. Because every entry of `M` is `level · c_k` with one constant per column,
//! two entries of a column are equal exactly when their levels are: the search compares
//! `u8` levels, and equality is bit equality of the f32 values.
//!
//! **Greedy search (reconstruction of Algorithm 3).** The seed's legible lines are "pick
//! `(M_c)_jk`; `M_b ← M_c[j; K]`; for all moves `f`: keep `f` if `W(f(M_b))` improves"
//! (biscale.md §3(a)); which column set `K` a seed takes and the move set are not legible.
//! Three readings of the seed are implemented ([`BiclusterSearch`]):
//!
//! - **Tiles (the default).** `K` is a block of neighbouring texels of a cube face: a
//!   seed is a row's remaining entries in one block. Blocks go coarse to fine
//!   ([`TILE_LEVELS`]: 16 × 16 down to single texels, with 4 × 2 and 2 × 4 between 4 × 4 and
//!   2 × 2). At each level the seeds of all rows are sorted; rows with the same seed (same
//!   block, columns and levels) are one bicluster when there are at least `min_rows` of
//!   them ("f" = add a row equal on `K`, which always raises the saving), and their entries
//!   leave `M_c`; what a level leaves goes to the next. What the single-texel level leaves
//!   is `D`. Why blocks: a row's entries are the texels its local bin covers under its
//!   vertex's frame, a patch of about 7 × 7 texels, and inside the patch nearly every
//!   entry is a whole, visible texel (level 4). So two rows agree on a block wherever both
//!   patches cover it unshadowed — rows of close frames in the same bin, and just as well
//!   rows of different bins of vertices whose normals differ (bin `j` of one vertex covers
//!   the texels bin `j'` of another covers). The rows of all 64 bins are therefore searched
//!   together: a texel lies in the hemisphere of about half of the vertices, in one bin of
//!   each, so about `n/2` rows can share a block across bins against about `n/128` within
//!   one bin. Measured W / 2 nnz(M), all bins against within each bin:
//!   elephant (2,775 vertices) 22.9 % against 43.3 %, fandisk 11.2 against 16.1 %,
//!   armadillo (26,002) 16.2 against 27.9 %, bunny (37,706) 14.9 against 24.5 %.
//!   Seeds are collected in parallel over chunks of rows and sorted by a total order
//!   (seed words, then row), so the result does not depend on the thread count. Above
//!   [`MAX_NNZ_ACROSS_BINS`] non-zeros (`u32` seed indices) it runs within bins. Memory:
//!   a copy of `M` (3 bytes per entry) and per level about 12 bytes per alive entry of
//!   seeds; the bunny (110M non-zeros) peaked at 3.3 GB for the whole process.
//! - **BinTiles.** The same search on each bin's rows alone (the 64 bins run in parallel):
//!   every bicluster's rows share a bin, the layout [`crate::RelightPlan`] and
//!   [`crate::RunPlan`] need.
//! - **Rows (the design note's reading).** `K` is the seed row's whole remaining row, and
//!   candidates are rows of the seed's bin (whole rows of two bins are equal only where two
//!   frames differ by a whole bin, which this frame construction makes rare).
//!   1. An inverted index maps `(column, level)` to the vertices having that entry.
//!   2. Seeds are the rows in order of decreasing non-zero count (ties by vertex index).
//!      Candidate rows are those sharing at least one of `probe_columns` evenly spaced
//!      entries of `K` (counted through the index), ranked by that count (ties by index), at
//!      most `max_candidates` (4,096), then (with `agreement_order`, the default) re-ranked by
//!      their exact agreement with the seed's remaining entries (fandisk: nnz(D) 8.4 % →
//!      1.5 %, W 27.6 % → 19.5 %, against probe-count order with 1,024 candidates).
//!   3. Growth: each candidate in rank order is added to `R` (shrinking `K` to the columns
//!      where it agrees) when that raises the saving `(|R|−1)(2|K|−1)` (= 2 nnz(B) − W(B),
//!      eq. 4.14); otherwise skipped.
//!   4. With `|R| ≥ 2` the bicluster is emitted, its entries removed, and the seed searched
//!      again on what remains; with `|R| = 1` the seed's remaining entries go to `D`.
//!
//! Every entry ends in exactly one bicluster or in `D` with its own level, which is why
//! [`reconstruct`] returns `M` exactly.
//!
//! Cost model (eq. 4.16): `W = Σ_i (r_i + 2 l_i − 1) + 2 nnz(D)` flops per colour channel,
//! against `2 nnz(M)` for plain sparse `M·L`.

use rayon::prelude::*;

use crate::bake::TransferMatrix;
use crate::local::N_LOCAL;

/// Which seeds Algorithm 3 grows (module docs).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default)]
pub enum BiclusterSearch {
    /// Seeds are a row's entries in one block of neighbouring texels, coarse blocks first
    /// ([`TILE_LEVELS`]), and the rows of all bins are searched together.
    #[default]
    Tiles,
    /// [`BiclusterSearch::Tiles`] within each local bin: a bicluster's rows share a bin
    /// (the layout [`crate::RelightPlan`] and [`crate::RunPlan`] need).
    BinTiles,
    /// Seeds are whole rows, candidate rows found through an index, within each bin (the
    /// design note's reading of Algorithm 3).
    Rows,
}

/// Most non-zeros of `M` for [`BiclusterSearch::Tiles`] across bins, whose seed lists
/// index entries and words with `u32` (a larger `M`, about 2 billion entries or 700k
/// vertices at 6×32×32, is searched within each bin: [`BiclusterSearch::effective`]).
pub const MAX_NNZ_ACROSS_BINS: usize = (u32::MAX / 2) as usize;

impl BiclusterSearch {
    /// The search [`bicluster`] runs on `m`: `self`, except that [`BiclusterSearch::Tiles`]
    /// runs as [`BiclusterSearch::BinTiles`] above [`MAX_NNZ_ACROSS_BINS`] non-zeros.
    pub fn effective(self, m: &TransferMatrix) -> Self {
        if self == BiclusterSearch::Tiles && m.nnz() > MAX_NNZ_ACROSS_BINS {
            BiclusterSearch::BinTiles
        } else {
            self
        }
    }

    /// The name used on the command line.
    pub const fn name(self) -> &'static str {
        match self {
            BiclusterSearch::Tiles => "tiles",
            BiclusterSearch::BinTiles => "bin-tiles",
            BiclusterSearch::Rows => "rows",
        }
    }
}

/// The levels of [`BiclusterSearch::Tiles`] and [`BiclusterSearch::BinTiles`], coarse to
/// fine. A coarse bicluster of few rows takes its entries away from the finer levels, where
/// they could join biclusters of many rows, so coarse levels ask for more rows, and a
/// block's lone entries wait for the finer levels (`min_cols`). Chosen by W on bakes of
/// `prt allfreq bake` (`M` holds no lighting; `examples/bicluster_search.rs` reruns the
/// comparison on any bake).
///
/// Across bins (the default) these give W = 22.9 % of 2 nnz(M) on the elephant, 11.2 % on
/// the fandisk, 16.2 % on the armadillo, 14.9 % on the bunny. Measured on the elephant
/// across bins and not kept: an extra 32 × 32 level, coarse levels asking for 32 rows, or
/// for 8, 4 columns at the coarse levels, stricter 2 × 1 / 1 × 2 levels (all within
/// 22.8–23.4 % W and 30.7–31.0 % storage); single texels only from 24 rows (W 23.5 %,
/// storage 30.4 %: a single-column bicluster saves flops, `r + 1` against `2r`, but costs
/// storage, a 4-byte id per row against 3 bytes per residual entry), from 38 rows (W
/// 24.8 %, storage 29.9 %; fandisk 12.0 / 15.2 %, armadillo 16.3 / 22.0 %), from 48 (25.7 /
/// 29.6 %); no single-texel level (W 27.6 %, storage 28.8 %). The kept levels minimise W,
/// Algorithm 3's objective.
///
/// Within bins: bunny (37,706 vertices) 24.5 %, armadillo 27.9 %, fandisk 16.1 %, elephant
/// 43.3 %. Without the 4 × 2 and 2 × 4 levels: 25.1 / 28.3 / 16.3 / 43.3 %; with levels
/// 8 × 8, 4 × 4, 2 × 2 of 4 rows and 1 × 1 of 2 only: 28.1 / 29.2 / – / 46.5 %. Measured
/// and not kept: a second 2 × 2 grid shifted by one texel, and the best of four grid shifts
/// per bin (the unshifted grid won in every bin); 3 × 3 blocks; 8 × 4, 4 × 1 or 3 × 1
/// levels (within 0.1 point); growing a tile bicluster by the outside columns where all its
/// rows agree (armadillo 29.2 → 31.3 %: it breaks the seeds of other blocks); merging
/// biclusters of equal row sets (elephant 43.3 → 42.9 %, armadillo unchanged); emitting a
/// group only when it costs less than its rows' seeds of the next level would (from their
/// counts) instead of fixed thresholds (armadillo 28.2 %, elephant 43.3 %).
pub const TILE_LEVELS: [TileLevel; 9] = [
    TileLevel::new(16, 16, 16, 2),
    TileLevel::new(8, 8, 16, 2),
    TileLevel::new(4, 4, 8, 2),
    TileLevel::new(4, 2, 10, 5),
    TileLevel::new(2, 4, 10, 5),
    TileLevel::new(2, 2, 6, 3),
    TileLevel::new(2, 1, 4, 2),
    TileLevel::new(1, 2, 4, 2),
    TileLevel::new(1, 1, 2, 1),
];

/// One level of [`BiclusterSearch::Tiles`]: blocks of `w × h` texels of a cube face, and
/// the fewest rows and columns a bicluster of this level needs.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct TileLevel {
    /// Block width in texels.
    pub w: u32,
    /// Block height in texels.
    pub h: u32,
    /// Fewest rows of a bicluster (2 at the least).
    pub min_rows: usize,
    /// Fewest columns of a bicluster.
    pub min_cols: usize,
}

impl TileLevel {
    /// A level of `w × h` blocks.
    pub const fn new(w: u32, h: u32, min_rows: usize, min_cols: usize) -> Self {
        TileLevel {
            w,
            h,
            min_rows,
            min_cols,
        }
    }
}

/// Settings of [`bicluster`].
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct BiclusterConfig {
    /// The seeds (module docs).
    pub search: BiclusterSearch,
    /// The levels of [`BiclusterSearch::Tiles`] ([`TILE_LEVELS`] by default; each block
    /// edge 1 to the face size).
    pub tile_levels: &'static [TileLevel],
    /// [`BiclusterSearch::Rows`]: entries of the seed's column set probed through the
    /// index to find candidates.
    pub probe_columns: usize,
    /// [`BiclusterSearch::Rows`]: most candidate rows tried per growth.
    pub max_candidates: usize,
    /// [`BiclusterSearch::Rows`]: try candidates in order of decreasing agreement with the
    /// seed (the number of the seed's remaining entries they share exactly) instead of the
    /// probe count.
    pub agreement_order: bool,
}

impl Default for BiclusterConfig {
    fn default() -> Self {
        BiclusterConfig {
            search: BiclusterSearch::default(),
            tile_levels: &TILE_LEVELS,
            probe_columns: 4,
            max_candidates: 4096,
            agreement_order: true,
        }
    }
}

/// `M = Σ_i B_i + D` in the form Algorithm 4 consumes: per bicluster its columns and levels
/// (`a_K = level · c_K`), per row the biclusters containing it (`I[j]`), and the residual.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct BiclusteredTransfer {
    /// Vertices `n` (rows `64 n`).
    pub n_vertices: usize,
    /// Cube-map edge N.
    pub face_size: u32,
    /// Bicluster `i` owns `cluster_cols[cluster_ptr[i]..cluster_ptr[i+1]]`.
    pub cluster_ptr: Vec<u64>,
    /// Columns of every bicluster, increasing within one.
    pub cluster_cols: Vec<u16>,
    /// Levels of every bicluster (its `a` over `c_k`).
    pub cluster_levels: Vec<u8>,
    /// Row `r`'s biclusters are `row_clusters[row_ptr[r]..row_ptr[r+1]]` (increasing ids).
    pub row_ptr: Vec<u64>,
    /// Bicluster ids per row.
    pub row_clusters: Vec<u32>,
    /// Row `r`'s residual entries are `residual_*[residual_ptr[r]..residual_ptr[r+1]]`.
    pub residual_ptr: Vec<u64>,
    /// Residual columns.
    pub residual_cols: Vec<u16>,
    /// Residual levels.
    pub residual_levels: Vec<u8>,
}

/// The cost model of one decomposition (eqs. 4.14, 4.16) and its storage.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct BiclusterStats {
    /// Biclusters.
    pub n_clusters: usize,
    /// Σ r_i.
    pub sum_rows: usize,
    /// Σ l_i.
    pub sum_cols: usize,
    /// nnz(M).
    pub nnz_matrix: usize,
    /// nnz(D).
    pub nnz_residual: usize,
    /// W = Σ(r_i + 2l_i − 1) + 2 nnz(D), flops per channel.
    pub flops: usize,
    /// 2 nnz(M), flops per channel of plain sparse M·L.
    pub flops_csr: usize,
}

impl BiclusterStats {
    /// W / (2 nnz(M)).
    pub fn flops_ratio(&self) -> f64 {
        self.flops as f64 / self.flops_csr.max(1) as f64
    }

    /// Bytes at run time: per bicluster entry a u16 column and a u8 level, per row
    /// membership a u32 id, per residual entry u16 + u8, plus u32 offsets per bicluster, per
    /// row (twice) and the f32 column constants.
    pub fn bytes(&self, n_rows: usize, n_cols: usize) -> usize {
        3 * self.sum_cols
            + 4 * self.sum_rows
            + 3 * self.nnz_residual
            + 4 * (self.n_clusters + 1)
            + 8 * (n_rows + 1)
            + 4 * n_cols
    }

    /// Bytes of the CSR baseline as the dissertation counts it (6 bytes per non-zero: u16
    /// column, f32 value; biscale.md §3(b)) plus u32 row offsets.
    pub fn bytes_csr(&self, n_rows: usize) -> usize {
        6 * self.nnz_matrix + 4 * (n_rows + 1)
    }
}

impl BiclusteredTransfer {
    /// No biclusters and no rows yet (each offset list holds its leading 0): rows of
    /// `n_vertices` vertices are pushed after; valid as it is for `n_vertices = 0`.
    pub fn with_no_rows(n_vertices: usize, face_size: u32) -> Self {
        BiclusteredTransfer {
            n_vertices,
            face_size,
            cluster_ptr: vec![0],
            cluster_cols: Vec::new(),
            cluster_levels: Vec::new(),
            row_ptr: vec![0],
            row_clusters: Vec::new(),
            residual_ptr: vec![0],
            residual_cols: Vec::new(),
            residual_levels: Vec::new(),
        }
    }

    /// Bicluster `c`'s columns and levels.
    #[inline]
    pub fn cluster(&self, c: usize) -> (&[u16], &[u8]) {
        let (a, e) = (
            self.cluster_ptr[c] as usize,
            self.cluster_ptr[c + 1] as usize,
        );
        (&self.cluster_cols[a..e], &self.cluster_levels[a..e])
    }

    /// The ids of the biclusters containing row `r`.
    #[inline]
    pub fn clusters_of_row(&self, r: usize) -> &[u32] {
        &self.row_clusters[self.row_ptr[r] as usize..self.row_ptr[r + 1] as usize]
    }

    /// Row `r`'s residual columns and levels.
    #[inline]
    pub fn residual(&self, r: usize) -> (&[u16], &[u8]) {
        let (a, e) = (
            self.residual_ptr[r] as usize,
            self.residual_ptr[r + 1] as usize,
        );
        (&self.residual_cols[a..e], &self.residual_levels[a..e])
    }

    /// Number of biclusters.
    pub fn n_clusters(&self) -> usize {
        self.cluster_ptr.len() - 1
    }

    /// Rows, `64 n`.
    pub fn n_rows(&self) -> usize {
        self.row_ptr.len() - 1
    }

    /// Checks the structure (for data read from files): offsets, column and cluster ids in
    /// range, levels in 1..=4. Relighting a validated decomposition cannot index out of bounds.
    pub fn validate(&self) -> Result<(), String> {
        use crate::bake::check_rows;
        let n_cols = 6 * (self.face_size as usize).pow(2);
        let n_rows = self.n_vertices * N_LOCAL;
        if self.cluster_ptr.is_empty() {
            return Err("bicluster offsets are empty".into());
        }
        let n_clusters = self.cluster_ptr.len() - 1;
        check_rows(
            &self.cluster_ptr,
            n_clusters,
            &self.cluster_cols,
            n_cols,
            true,
        )
        .map_err(|e| format!("biclusters: {e}"))?;
        let ids: Vec<usize> = self.row_clusters.iter().map(|&c| c as usize).collect();
        check_rows(&self.row_ptr, n_rows, &ids, n_clusters, true)
            .map_err(|e| format!("row lists: {e}"))?;
        check_rows(
            &self.residual_ptr,
            n_rows,
            &self.residual_cols,
            n_cols,
            true,
        )
        .map_err(|e| format!("residual: {e}"))?;
        if self.cluster_levels.len() != self.cluster_cols.len()
            || self.residual_levels.len() != self.residual_cols.len()
        {
            return Err("levels and columns differ in length".into());
        }
        if self
            .cluster_levels
            .iter()
            .chain(&self.residual_levels)
            .any(|l| !(1..=4).contains(l))
        {
            return Err("a level is not in 1..=4".into());
        }
        Ok(())
    }

    /// The cost model and sizes.
    pub fn stats(&self) -> BiclusterStats {
        let sum_cols = self.cluster_cols.len();
        let sum_rows = self.row_clusters.len();
        let nnz_residual = self.residual_cols.len();
        let mut nnz_matrix = nnz_residual;
        let mut row_count = vec![0usize; self.n_clusters()];
        for &c in &self.row_clusters {
            row_count[c as usize] += 1;
        }
        let mut flops = 2 * nnz_residual;
        for i in 0..self.n_clusters() {
            let l = (self.cluster_ptr[i + 1] - self.cluster_ptr[i]) as usize;
            nnz_matrix += row_count[i] * l;
            flops += row_count[i] + 2 * l - 1;
        }
        BiclusterStats {
            n_clusters: self.n_clusters(),
            sum_rows,
            sum_cols,
            nnz_matrix,
            nnz_residual,
            flops,
            flops_csr: 2 * nnz_matrix,
        }
    }
}

/// Rows copied out of `M` (one bin's, or all).
struct RowSet {
    ptr: Vec<u32>,
    cols: Vec<u16>,
    levels: Vec<u8>,
}

/// A bicluster of one bin: its vertices (increasing), columns and levels.
type Cluster = (Vec<u32>, Vec<u16>, Vec<u8>);

/// One bin's result: its biclusters and the entry states (`RESIDUAL` marks D).
struct BinResult {
    clusters: Vec<Cluster>,
    rows: RowSet,
    state: Vec<u8>,
}

const ALIVE: u8 = 0;
const IN_CLUSTER: u8 = 1;
const RESIDUAL: u8 = 2;
const NONE: u32 = u32::MAX;

fn bin_rows(m: &TransferMatrix, j: usize) -> RowSet {
    let mut rows = RowSet {
        ptr: Vec::with_capacity(m.n_vertices + 1),
        cols: Vec::new(),
        levels: Vec::new(),
    };
    rows.ptr.push(0);
    for p in 0..m.n_vertices {
        let (c, l) = m.row(p * N_LOCAL + j);
        rows.cols.extend_from_slice(c);
        rows.levels.extend_from_slice(l);
        rows.ptr.push(rows.cols.len() as u32);
    }
    rows
}

/// Rows per rayon task when [`tile_rows`] collects seeds.
const SEED_CHUNK: usize = 4096;

/// One level's seeds of some rows: seed `i` has the words `[block, col << 3 | level, ...]`
/// `words[at[i]..at[i + 1]]`, its entries `ents[at[i] − i..at[i + 1] − i − 1]` and its row.
#[derive(Default)]
struct Seeds {
    words: Vec<u32>,
    ents: Vec<u32>,
    at: Vec<u32>,
    row: Vec<u32>,
}

/// Algorithm 3 with tile seeds (module docs) on `rows` (all rows of `M`, or one bin's).
/// Returns the biclusters (row indices of `rows`) and the entry states (every entry in a
/// bicluster or in `D`). Deterministic at any thread count: seeds are collected per chunk
/// of rows in row order, and sorted by a total order (their words, then their row).
fn tile_rows(rows: &RowSet, face_size: u32, levels: &[TileLevel]) -> (Vec<Cluster>, Vec<u8>) {
    let n = rows.ptr.len() - 1;
    let nf = face_size;
    let mut state = vec![ALIVE; rows.cols.len()];
    let mut clusters = Vec::new();
    for level in levels {
        let (bw, bh) = (level.w.clamp(1, nf), level.h.clamp(1, nf));
        let (nx, ny) = (nf.div_ceil(bw), nf.div_ceil(bh));
        let block = |k: u16| {
            let k = u32::from(k);
            let (face, y, x) = (k / (nf * nf), (k / nf) % nf, k % nf);
            (face * ny + y / bh) * nx + x / bw
        };
        let state_ro = &state;
        let chunks: Vec<Seeds> = (0..n.div_ceil(SEED_CHUNK))
            .into_par_iter()
            .map(|c| {
                let mut out = Seeds {
                    at: vec![0],
                    ..Seeds::default()
                };
                let mut row: Vec<(u32, u32)> = Vec::new(); // (block, entry)
                for p in c * SEED_CHUNK..((c + 1) * SEED_CHUNK).min(n) {
                    row.clear();
                    row.extend(
                        (rows.ptr[p]..rows.ptr[p + 1])
                            .filter(|&e| state_ro[e as usize] == ALIVE)
                            .map(|e| (block(rows.cols[e as usize]), e)),
                    );
                    // Columns increase within a row and the sort is stable, so they
                    // increase within each seed.
                    row.sort_by_key(|&(b, _)| b);
                    for run in row.chunk_by(|a, b| a.0 == b.0) {
                        if run.len() < level.min_cols {
                            continue;
                        }
                        out.words.push(run[0].0);
                        for &(_, e) in run {
                            let e_ = e as usize;
                            out.words
                                .push(u32::from(rows.cols[e_]) << 3 | u32::from(rows.levels[e_]));
                            out.ents.push(e);
                        }
                        out.at.push(out.words.len() as u32);
                        out.row.push(p as u32);
                    }
                }
                out
            })
            .collect();
        // Join the chunks (offsets shifted) in row order.
        let mut seeds = Seeds {
            at: vec![0],
            ..Seeds::default()
        };
        for c in chunks {
            let shift = seeds.words.len() as u32;
            seeds.at.extend(c.at[1..].iter().map(|&a| a + shift));
            seeds.words.extend_from_slice(&c.words);
            seeds.ents.extend_from_slice(&c.ents);
            seeds.row.extend_from_slice(&c.row);
        }
        let words =
            |i: u32| &seeds.words[seeds.at[i as usize] as usize..seeds.at[i as usize + 1] as usize];
        let mut order: Vec<u32> = (0..seeds.row.len() as u32).collect();
        // Equal seeds side by side, rows increasing among them.
        order.par_sort_unstable_by(|&a, &b| {
            words(a)
                .cmp(words(b))
                .then(seeds.row[a as usize].cmp(&seeds.row[b as usize]))
        });
        // The seeds of one level are disjoint, so every group is a bicluster of alive
        // entries ("f" = add a row equal on the block: each raises the saving).
        for group in order.chunk_by(|&a, &b| words(a) == words(b)) {
            if group.len() < level.min_rows.max(2) {
                continue;
            }
            for &i in group {
                let (a, e) = (seeds.at[i as usize] - i, seeds.at[i as usize + 1] - i - 1);
                for &en in &seeds.ents[a as usize..e as usize] {
                    state[en as usize] = IN_CLUSTER;
                }
            }
            let w = &words(group[0])[1..];
            clusters.push((
                group.iter().map(|&i| seeds.row[i as usize]).collect(),
                w.iter().map(|&x| (x >> 3) as u16).collect(),
                w.iter().map(|&x| (x & 7) as u8).collect(),
            ));
        }
    }
    for s in &mut state {
        if *s == ALIVE {
            *s = RESIDUAL;
        }
    }
    (clusters, state)
}

/// Algorithm 3 with row seeds on the rows of one bin (module docs).
fn bicluster_bin(
    rows: &RowSet,
    n_cols: usize,
    config: &BiclusterConfig,
) -> (Vec<Cluster>, Vec<u8>) {
    let n = rows.ptr.len() - 1;
    let nnz = rows.cols.len();
    let key = |e: usize| rows.cols[e] as usize * 4 + (rows.levels[e] as usize - 1);
    // Inverted index (column, level) → vertices, by counting sort (vertices increasing).
    let n_keys = n_cols * 4;
    let mut idx_ptr = vec![0u32; n_keys + 1];
    for e in 0..nnz {
        idx_ptr[key(e) + 1] += 1;
    }
    for k in 0..n_keys {
        idx_ptr[k + 1] += idx_ptr[k];
    }
    let mut fill = idx_ptr.clone();
    let mut idx = vec![0u32; nnz];
    for p in 0..n {
        for e in rows.ptr[p] as usize..rows.ptr[p + 1] as usize {
            let k = key(e);
            idx[fill[k] as usize] = p as u32;
            fill[k] += 1;
        }
    }
    drop(fill);

    let mut order: Vec<u32> = (0..n as u32).collect();
    order.sort_by_key(|&p| {
        let len = rows.ptr[p as usize + 1] - rows.ptr[p as usize];
        (std::cmp::Reverse(len), p)
    });

    let mut state = vec![ALIVE; nnz];
    let mut clusters = Vec::new();
    let mut count = vec![0u32; n];
    let mut touched: Vec<u32> = Vec::new();
    let mut slot = vec![NONE; n_cols];
    let mut kpos: Vec<u32> = Vec::new();
    let mut agreement: Vec<(u32, u32)> = Vec::new();
    for &s in &order {
        let s = s as usize;
        let (s0, s1) = (rows.ptr[s] as usize, rows.ptr[s + 1] as usize);
        loop {
            kpos.clear();
            kpos.extend((s0..s1).filter(|&e| state[e] == ALIVE).map(|e| e as u32));
            if kpos.is_empty() {
                break;
            }
            for (t, &e) in kpos.iter().enumerate() {
                slot[rows.cols[e as usize] as usize] = t as u32;
            }
            // Candidates through the index.
            let n_probe = config.probe_columns.clamp(1, kpos.len());
            for i in 0..n_probe {
                let e = kpos[i * kpos.len() / n_probe] as usize;
                let k = key(e);
                for &v in &idx[idx_ptr[k] as usize..idx_ptr[k + 1] as usize] {
                    if v as usize != s {
                        if count[v as usize] == 0 {
                            touched.push(v);
                        }
                        count[v as usize] += 1;
                    }
                }
            }
            touched.sort_unstable_by_key(|&v| (std::cmp::Reverse(count[v as usize]), v));
            for &v in &touched {
                count[v as usize] = 0;
            }
            touched.truncate(config.max_candidates);
            // Full agreement of each candidate with the seed's remaining entries: an upper
            // bound on how many columns it can keep, used to skip hopeless candidates below
            // (and, with `agreement_order`, their order).
            agreement.clear();
            for &c in &touched {
                let c = c as usize;
                let mut agree = 0u32;
                for e in rows.ptr[c] as usize..rows.ptr[c + 1] as usize {
                    if state[e] != ALIVE {
                        continue;
                    }
                    let t = slot[rows.cols[e] as usize];
                    if t != NONE && rows.levels[e] == rows.levels[kpos[t as usize] as usize] {
                        agree += 1;
                    }
                }
                agreement.push((agree, c as u32));
            }
            if config.agreement_order {
                agreement.sort_by_key(|&(a, v)| (std::cmp::Reverse(a), v));
            }
            // Growth.
            let mut mask = vec![true; kpos.len()];
            let mut l = kpos.len();
            let mut gain = 0usize;
            let mut members: Vec<(u32, Vec<u32>)> = Vec::new();
            let mut matched = vec![NONE; kpos.len()];
            for &(agree, c) in &agreement {
                let r = members.len() + 1;
                // Accepting needs r (2 l_new - 1) > gain with l_new <= agree: skip the scan
                // when even all agreeing columns could not (same decisions, less work).
                if agree == 0 || r * (2 * agree as usize - 1) <= gain {
                    continue;
                }
                matched.iter_mut().for_each(|m| *m = NONE);
                let mut l_new = 0usize;
                let c = c as usize;
                for e in rows.ptr[c] as usize..rows.ptr[c + 1] as usize {
                    if state[e] != ALIVE {
                        continue;
                    }
                    let t = slot[rows.cols[e] as usize];
                    if t != NONE
                        && mask[t as usize]
                        && rows.levels[e] == rows.levels[kpos[t as usize] as usize]
                    {
                        matched[t as usize] = e as u32;
                        l_new += 1;
                    }
                }
                if l_new > 0 && r * (2 * l_new - 1) > gain {
                    for t in 0..kpos.len() {
                        if matched[t] == NONE {
                            mask[t] = false;
                        }
                    }
                    l = l_new;
                    gain = r * (2 * l_new - 1);
                    members.push((c as u32, matched.clone()));
                }
            }
            touched.clear();
            for &e in &kpos {
                slot[rows.cols[e as usize] as usize] = NONE;
            }
            if members.is_empty() {
                for &e in &kpos {
                    state[e as usize] = RESIDUAL;
                }
                break;
            }
            debug_assert_eq!(mask.iter().filter(|&&m| m).count(), l);
            let mut vertices = vec![s as u32];
            let mut cols = Vec::with_capacity(l);
            let mut levels = Vec::with_capacity(l);
            for (t, &e) in kpos.iter().enumerate() {
                if mask[t] {
                    state[e as usize] = IN_CLUSTER;
                    cols.push(rows.cols[e as usize]);
                    levels.push(rows.levels[e as usize]);
                }
            }
            for (c, m) in &members {
                vertices.push(*c);
                for t in 0..kpos.len() {
                    if mask[t] {
                        debug_assert_ne!(m[t], NONE);
                        state[m[t] as usize] = IN_CLUSTER;
                    }
                }
            }
            vertices.sort_unstable();
            clusters.push((vertices, cols, levels));
        }
    }
    debug_assert!(state.iter().all(|&s| s != ALIVE));
    (clusters, state)
}

/// Decomposes `m` into biclusters and a residual (Algorithm 3, module docs). Deterministic
/// at any thread count (bins run in parallel, results are joined in bin order; the
/// all-bin search sorts its seeds by a total order).
pub fn bicluster(m: &TransferMatrix, config: &BiclusterConfig) -> BiclusteredTransfer {
    let search = config.search.effective(m);
    if search == BiclusterSearch::Tiles {
        return bicluster_all_rows(m, config);
    }
    let n_cols = 6 * (m.face_size * m.face_size) as usize;
    let bins: Vec<BinResult> = (0..N_LOCAL)
        .into_par_iter()
        .map(|j| {
            let rows = bin_rows(m, j);
            let (clusters, state) = match search {
                BiclusterSearch::BinTiles => tile_rows(&rows, m.face_size, config.tile_levels),
                BiclusterSearch::Rows | BiclusterSearch::Tiles => {
                    bicluster_bin(&rows, n_cols, config)
                }
            };
            BinResult {
                clusters,
                rows,
                state,
            }
        })
        .collect();
    // Cluster ids: bin by bin, in emission order.
    let mut out = BiclusteredTransfer::with_no_rows(m.n_vertices, m.face_size);
    // memberships[j][p] = cluster ids of row (p, j).
    let mut first_id = Vec::with_capacity(N_LOCAL);
    for b in &bins {
        first_id.push(out.n_clusters() as u32);
        for (_, cols, levels) in &b.clusters {
            out.cluster_cols.extend_from_slice(cols);
            out.cluster_levels.extend_from_slice(levels);
            out.cluster_ptr.push(out.cluster_cols.len() as u64);
        }
    }
    let memberships: Vec<Vec<Vec<u32>>> = bins
        .par_iter()
        .zip(&first_id)
        .map(|(b, &id0)| {
            let mut per_vertex = vec![Vec::new(); m.n_vertices];
            for (i, (vertices, _, _)) in b.clusters.iter().enumerate() {
                for &v in vertices {
                    per_vertex[v as usize].push(id0 + i as u32);
                }
            }
            per_vertex
        })
        .collect();
    out.row_ptr.reserve(m.n_rows());
    out.residual_ptr.reserve(m.n_rows());
    for p in 0..m.n_vertices {
        for (j, b) in bins.iter().enumerate() {
            out.row_clusters.extend_from_slice(&memberships[j][p]);
            out.row_ptr.push(out.row_clusters.len() as u64);
            for e in b.rows.ptr[p] as usize..b.rows.ptr[p + 1] as usize {
                if b.state[e] == RESIDUAL {
                    out.residual_cols.push(b.rows.cols[e]);
                    out.residual_levels.push(b.rows.levels[e]);
                }
            }
            out.residual_ptr.push(out.residual_cols.len() as u64);
        }
    }
    out
}

/// [`BiclusterSearch::Tiles`]: tile seeds over all rows of `m` at once (cluster ids in
/// emission order).
fn bicluster_all_rows(m: &TransferMatrix, config: &BiclusterConfig) -> BiclusteredTransfer {
    let rows = RowSet {
        ptr: m.row_ptr.iter().map(|&x| x as u32).collect(),
        cols: m.cols.clone(),
        levels: m.levels.clone(),
    };
    let (clusters, state) = tile_rows(&rows, m.face_size, config.tile_levels);
    let mut out = BiclusteredTransfer::with_no_rows(m.n_vertices, m.face_size);
    let mut per_row = vec![Vec::new(); m.n_rows()];
    for (i, (rs, cols, levels)) in clusters.iter().enumerate() {
        out.cluster_cols.extend_from_slice(cols);
        out.cluster_levels.extend_from_slice(levels);
        out.cluster_ptr.push(out.cluster_cols.len() as u64);
        for &r in rs {
            per_row[r as usize].push(i as u32);
        }
    }
    out.row_ptr.reserve(m.n_rows());
    out.residual_ptr.reserve(m.n_rows());
    for r in 0..m.n_rows() {
        out.row_clusters.extend_from_slice(&per_row[r]);
        out.row_ptr.push(out.row_clusters.len() as u64);
        for e in rows.ptr[r] as usize..rows.ptr[r + 1] as usize {
            if state[e] == RESIDUAL {
                out.residual_cols.push(rows.cols[e]);
                out.residual_levels.push(rows.levels[e]);
            }
        }
        out.residual_ptr.push(out.residual_cols.len() as u64);
    }
    out
}

/// `Σ_i B_i + D` as a [`TransferMatrix`] (the slow, obvious inverse of [`bicluster`]):
/// equal to the input of `bicluster`, entry for entry, when the decomposition is lossless.
pub fn reconstruct(b: &BiclusteredTransfer) -> TransferMatrix {
    let mut m = TransferMatrix {
        n_vertices: b.n_vertices,
        face_size: b.face_size,
        row_ptr: vec![0],
        cols: Vec::new(),
        levels: Vec::new(),
    };
    let mut row: Vec<(u16, u8)> = Vec::new();
    for r in 0..b.n_rows() {
        row.clear();
        for &c in b.clusters_of_row(r) {
            let (cols, levels) = b.cluster(c as usize);
            row.extend(cols.iter().copied().zip(levels.iter().copied()));
        }
        let (cols, levels) = b.residual(r);
        row.extend(cols.iter().copied().zip(levels.iter().copied()));
        row.sort_unstable();
        for &(k, l) in &row {
            m.cols.push(k);
            m.levels.push(l);
        }
        m.row_ptr.push(m.cols.len() as u64);
    }
    m
}
