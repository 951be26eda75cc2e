//! Lossless biclustering of a transfer matrix (dissertation eqs. 4.11–4.16, Algorithm 3).
//!
//! A bicluster is a row set `R` and a column set `K` on which all rows of `R` hold the same
//! values `a_K` (eq. 4.11); `B = 1_R a_Kᵀ`. `M = Σ_i B_i + D` with disjoint supports and `D`
//! the residual. Because every entry of `M` is `level · c_k` with one constant per column,
//! two entries of a column are equal exactly when their levels are: the search compares
//! `u8` levels, and equality is bit equality of the f32 values.
//!
//! **Greedy search (reconstruction of Algorithm 3; the move set and seed order are
//! inferred, biscale.md §3(a)).** Rows are searched bin by bin: candidate rows of a seed
//! row `(p, j)` are rows `(q, j)` of the same local bin (rows of two different bins can only
//! be equal where two frames differ by a whole bin, which this frame construction makes rare;
//! restricting the search makes the 64 bins independent, so they run in parallel and
//! deterministically). Per bin:
//!
//! 1. An inverted index maps `(column, level)` to the vertices having that entry.
//! 2. Seeds are the rows in order of decreasing non-zero count (ties by vertex index). For a
//!    seed with remaining entries `K`, candidate rows are those sharing at least one of
//!    `probe_columns` evenly spaced entries of `K` (counted through the index), ranked by
//!    that count (ties by index), at most `max_candidates` (4,096), then (with
//!    `agreement_order`, the default) re-ranked by their exact agreement with the seed's
//!    remaining entries: rows that share most of the seed come first, which keeps the column
//!    set wide while rows are added (fandisk: nnz(D) 8.4 % → 1.5 %, W 27.6 % → 19.5 % of
//!    2 nnz(M), against probe-count order with 1,024 candidates).
//! 3. Growth: each candidate in rank order is added to `R` (shrinking `K` to the columns
//!    where it agrees) when that raises the saving `(|R|−1)(2|K|−1)` (= 2 nnz(B) − W(B),
//!    eq. 4.14); otherwise skipped ("if W(f(M_b)) > W_c" with `f` = add one row).
//! 4. With `|R| ≥ 2` the bicluster is emitted, its entries removed, and the seed searched
//!    again on what remains; with `|R| = 1` the seed's remaining entries go to `D`.
//!
//! Every entry ends in exactly one bicluster or in `D` with its own level, which is why
//! [`reconstruct`] returns `M` exactly.
//!
//! Cost model (eq. 4.16): `W = Σ_i (r_i + 2 l_i − 1) + 2 nnz(D)` flops per colour channel,
//! against `2 nnz(M)` for plain sparse `M·L`.

use rayon::prelude::*;

use crate::bake::TransferMatrix;
use crate::local::N_LOCAL;

/// Settings of [`bicluster`].
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct BiclusterConfig {
    /// Entries of the seed's column set probed through the index to find candidates.
    pub probe_columns: usize,
    /// Most candidate rows tried per growth.
    pub max_candidates: usize,
    /// Try candidates in order of decreasing agreement with the seed (the number of the
    /// seed's remaining entries they share exactly) instead of the probe count.
    pub agreement_order: bool,
}

impl Default for BiclusterConfig {
    fn default() -> Self {
        BiclusterConfig {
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

/// One bin's rows, copied out of `M`.
struct BinRows {
    ptr: Vec<u32>,
    cols: Vec<u16>,
    levels: Vec<u8>,
}

/// One bin's result: its biclusters (vertices, columns, levels) and the entry states
/// (`RESIDUAL` marks D).
struct BinResult {
    clusters: Vec<(Vec<u32>, Vec<u16>, Vec<u8>)>,
    rows: BinRows,
    state: Vec<u8>,
}

const ALIVE: u8 = 0;
const IN_CLUSTER: u8 = 1;
const RESIDUAL: u8 = 2;
const NONE: u32 = u32::MAX;

fn bin_rows(m: &TransferMatrix, j: usize) -> BinRows {
    let mut rows = BinRows {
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

/// Algorithm 3 on the rows of one bin (module docs).
fn bicluster_bin(rows: BinRows, n_cols: usize, config: &BiclusterConfig) -> BinResult {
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
    BinResult {
        clusters,
        rows,
        state,
    }
}

/// Decomposes `m` into biclusters and a residual (Algorithm 3, module docs). Deterministic
/// at any thread count (bins run in parallel, results are joined in bin order).
pub fn bicluster(m: &TransferMatrix, config: &BiclusterConfig) -> BiclusteredTransfer {
    let n_cols = 6 * (m.face_size * m.face_size) as usize;
    let bins: Vec<BinResult> = (0..N_LOCAL)
        .into_par_iter()
        .map(|j| bicluster_bin(bin_rows(m, j), n_cols, config))
        .collect();
    // Cluster ids: bin by bin, in emission order.
    let mut out = BiclusteredTransfer {
        n_vertices: m.n_vertices,
        face_size: m.face_size,
        cluster_ptr: vec![0],
        cluster_cols: Vec::new(),
        cluster_levels: Vec::new(),
        row_ptr: Vec::with_capacity(m.n_rows() + 1),
        row_clusters: Vec::new(),
        residual_ptr: Vec::with_capacity(m.n_rows() + 1),
        residual_cols: Vec::new(),
        residual_levels: Vec::new(),
    };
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
    out.row_ptr.push(0);
    out.residual_ptr.push(0);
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
        for &c in &b.row_clusters[b.row_ptr[r] as usize..b.row_ptr[r + 1] as usize] {
            let (a, e) = (
                b.cluster_ptr[c as usize] as usize,
                b.cluster_ptr[c as usize + 1] as usize,
            );
            row.extend(
                b.cluster_cols[a..e]
                    .iter()
                    .copied()
                    .zip(b.cluster_levels[a..e].iter().copied()),
            );
        }
        let (a, e) = (b.residual_ptr[r] as usize, b.residual_ptr[r + 1] as usize);
        row.extend(
            b.residual_cols[a..e]
                .iter()
                .copied()
                .zip(b.residual_levels[a..e].iter().copied()),
        );
        row.sort_unstable();
        for &(k, l) in &row {
            m.cols.push(k);
            m.levels.push(l);
        }
        m.row_ptr.push(m.cols.len() as u64);
    }
    m
}
