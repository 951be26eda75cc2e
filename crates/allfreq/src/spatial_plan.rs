//! Algorithm 4 for any decomposition, rows visited in groups by where they lie on the cube
//! ([`SpatialPlan`]). Biclusters whose rows come from several local bins (what the default
//! search, [`crate::BiclusterSearch::Tiles`], finds) have no bin-major layout, so
//! [`crate::RelightPlan`] refuses them; this plan takes any decomposition.

use glam::Vec4;
use rayon::prelude::*;

use crate::bicluster::BiclusteredTransfer;
use crate::local::N_LOCAL;
use crate::relight::{
    Responses, U16Table, ZERO_INDEX, key_index, shade_vertex, sum_padded, u16_table,
    write_key_entries,
};

/// Edge, in texels, of the cube-face tiles that group the rows ([`SpatialPlan`]).
/// Armadillo, rows alone: 46 ms in row order, 19 ms with tiles of 8 (4: 20 ms, 16: 29 ms).
const ORDER_TILE: u32 = 8;

/// Most rows in one group.
const GROUP_ROWS: usize = 1 << 16;

/// Most rayon tasks of [`SpatialPlan::relight_stored`]: runs of whole groups with about
/// equal numbers of rows, each with its own 1 MB table (armadillo, 99 groups: 2, 4 or 8
/// groups per task within the noise of each other, 1 per task 10 % slower).
const MAX_TASKS: usize = 16;

/// Biclusters and rows per rayon task of the other loops.
const CLUSTER_CHUNK: usize = 4096;

/// Algorithm 4 laid out for the cache and for `u16` indices (ours; every row sums the
/// values of [`crate::relight_biclustered`] in the same order, so the rows are
/// bit-identical to it):
///
/// - **Partial products once.** Per relight, the partial product `P_i` of every
///   multi-column bicluster (eq. 4.12) is computed once, from a table of
///   `level · c_k L_k` for every key `4k + level − 1` (`6N² · 4` of them). A
///   single-column bicluster's `P_i` is a key entry bit for bit, so its rows point at the
///   key; a residual entry is a key.
/// - **Rows in cube order.** A row's entries are a patch of about 7 × 7 texels. Rows are
///   visited in order of the [`ORDER_TILE`]-texel tile of their median column, then by
///   local bin, then by row, so consecutive rows use the same biclusters whatever their
///   bins (armadillo, rows alone: 46 ms in row order, 19 ms by tile, 13–16 ms by tile and
///   bin).
/// - **One `u16` table per group.** Consecutive rows of one tile form a group while the
///   multi-column biclusters they use number at most `base = 65,535 − n_keys`. A group
///   copies their `P_i` into a `2^16`-entry table (ids `0..` in order of first use; the
///   task's table holds the key entries at `base + key`, written once per relight, and
///   zero at [`ZERO_INDEX`]), so every index a row stores is a `u16` and any `u16`
///   indexes the table in bounds, with no bounds check.
/// - **No tail branches.** Each row's two lists (biclusters, residual) and each
///   bicluster's keys are padded with the zero entry to a multiple of 4; within a group
///   rows are stored in order of their padded lengths, so the loop counts repeat.
///
/// [`SpatialPlan::relight`] writes the rows back in row order (`out[64p + j]`);
/// [`SpatialPlan::relight_and_shade`] shades them where they are stored.
#[derive(Clone, Debug)]
pub struct SpatialPlan {
    /// Vertices `n` (rows `64 n`).
    pub n_vertices: usize,
    /// Cube-map edge N.
    pub face_size: u32,
    /// `4 · 6N²`: the number of keys.
    n_keys: usize,
    /// Multi-column bicluster `c` sums the key entries
    /// `cluster_keys[cluster_ptr[c]..cluster_ptr[c+1]]` (`u16` keys, padded with `n_keys`).
    cluster_ptr: Vec<u32>,
    cluster_keys: Vec<u16>,
    /// Group `g`: stored rows `group_rows[g]..group_rows[g+1]`, its biclusters (global
    /// multi-column ids, by local id) `group_clusters[group_cluster_ptr[g]..]`, its lists
    /// from `ids[group_ids[g]..]`.
    group_rows: Vec<u32>,
    group_cluster_ptr: Vec<u32>,
    group_clusters: Vec<u32>,
    group_ids: Vec<u64>,
    /// Task `t` runs the groups `task_groups[t]..task_groups[t+1]`.
    task_groups: Vec<u32>,
    /// Per stored row, the padded lengths of its two lists.
    counts: Vec<[u16; 2]>,
    /// The lists, row after row.
    ids: Vec<u16>,
    /// The stored position of each row.
    position: Vec<u32>,
}

/// Scratch of [`SpatialPlan::relight_stored`]: the key table with the partial products,
/// one `u16` table per task, and the rows in stored order.
#[derive(Debug, Default)]
pub struct SpatialScratch {
    partials: Vec<Vec4>,
    tables: Vec<U16Table>,
    stored: Vec<Vec4>,
}

impl Clone for SpatialScratch {
    /// A fresh scratch (every relight rewrites what it reads).
    fn clone(&self) -> Self {
        SpatialScratch::default()
    }
}

impl SpatialPlan {
    /// Lays out `b` (validated). `None` when the keys leave no room in a `u16` table (N >
    /// 52), a row uses more biclusters than a group can hold, or an index exceeds `u32`.
    pub fn new(b: &BiclusteredTransfer) -> Option<Self> {
        let nf = b.face_size;
        let n_keys = 4 * 6 * (nf as usize).pow(2);
        let base = usize::from(ZERO_INDEX).checked_sub(n_keys)?;
        let n_rows = b.n_rows();
        let n_clusters = b.n_clusters();
        if n_rows >= u32::MAX as usize || n_clusters >= u32::MAX as usize {
            return None;
        }
        // The visit order: by the tile of each row's median column, then bin, then row.
        let tile = |k: u16| {
            let k = u32::from(k);
            let (face, y, x) = (k / (nf * nf), (k / nf) % nf, k % nf);
            let t = nf.div_ceil(ORDER_TILE);
            (face * t + y / ORDER_TILE) * t + x / ORDER_TILE
        };
        let order_key: Vec<u32> = (0..n_rows)
            .into_par_iter()
            .map_init(Vec::new, |cols: &mut Vec<u16>, r| {
                cols.clear();
                for &c in b.clusters_of_row(r) {
                    cols.extend_from_slice(b.cluster(c as usize).0);
                }
                cols.extend_from_slice(b.residual(r).0);
                if cols.is_empty() {
                    return u32::MAX;
                }
                let mid = cols.len() / 2;
                tile(*cols.select_nth_unstable(mid).1)
            })
            .collect();
        let mut visit: Vec<u32> = (0..n_rows as u32).collect();
        visit.par_sort_by_key(|&r| (order_key[r as usize], r as usize % N_LOCAL, r));
        // Multi-column biclusters, numbered in order of first use.
        let mut index = vec![u32::MAX; n_clusters];
        let mut cluster_ptr = vec![0u32];
        let mut cluster_keys = Vec::new();
        for &r in &visit {
            for &c in b.clusters_of_row(r as usize) {
                let (cols, levels) = b.cluster(c as usize);
                if cols.len() > 1 && index[c as usize] == u32::MAX {
                    index[c as usize] = (cluster_ptr.len() - 1) as u32;
                    cluster_keys.extend(
                        cols.iter()
                            .zip(levels)
                            .map(|(&k, &l)| key_index(k, l) as u16),
                    );
                    cluster_keys.resize(cluster_keys.len().next_multiple_of(4), n_keys as u16);
                    cluster_ptr.push(u32::try_from(cluster_keys.len()).ok()?);
                }
            }
        }
        let mut plan = SpatialPlan {
            n_vertices: b.n_vertices,
            face_size: nf,
            n_keys,
            cluster_ptr,
            cluster_keys,
            group_rows: vec![0],
            group_cluster_ptr: vec![0],
            group_clusters: Vec::new(),
            group_ids: vec![0],
            task_groups: vec![0],
            counts: Vec::with_capacity(n_rows),
            ids: Vec::new(),
            position: vec![0; n_rows],
        };
        // Groups: runs of one tile, at most GROUP_ROWS rows and `base` biclusters.
        let mut local = vec![u32::MAX; plan.n_partials()];
        let mut members: Vec<u32> = Vec::new();
        let mut used: Vec<u32> = Vec::new();
        let mut stored = 0u32;
        let mut flush = |members: &mut Vec<u32>,
                         used: &mut Vec<u32>,
                         local: &mut [u32],
                         plan: &mut SpatialPlan| {
            let mut rows: Vec<(u32, [u16; 2], Vec<u16>)> = members
                .iter()
                .map(|&r| {
                    let mut out = Vec::new();
                    let mut counts = [0u16; 2];
                    let start = out.len();
                    out.extend(b.clusters_of_row(r as usize).iter().map(|&c| {
                        let (cols, levels) = b.cluster(c as usize);
                        match cols.len() {
                            // An empty bicluster adds zero (its P_i is zero).
                            0 => ZERO_INDEX,
                            1 => (base + key_index(cols[0], levels[0])) as u16,
                            _ => local[index[c as usize] as usize] as u16,
                        }
                    }));
                    out.resize(out.len().next_multiple_of(4), ZERO_INDEX);
                    counts[0] = (out.len() - start) as u16;
                    let start = out.len();
                    let (cols, levels) = b.residual(r as usize);
                    out.extend(
                        cols.iter()
                            .zip(levels)
                            .map(|(&k, &l)| (base + key_index(k, l)) as u16),
                    );
                    out.resize(start + (out.len() - start).next_multiple_of(4), ZERO_INDEX);
                    counts[1] = (out.len() - start) as u16;
                    (r, counts, out)
                })
                .collect();
            rows.sort_by_key(|g| g.1);
            for (r, counts, ids) in &rows {
                plan.position[*r as usize] = stored;
                stored += 1;
                plan.counts.push(*counts);
                plan.ids.extend_from_slice(ids);
            }
            for &m in used.iter() {
                local[m as usize] = u32::MAX;
            }
            plan.group_clusters.append(used);
            plan.group_cluster_ptr
                .push(u32::try_from(plan.group_clusters.len()).unwrap_or(u32::MAX));
            plan.group_rows.push(stored);
            plan.group_ids.push(plan.ids.len() as u64);
            members.clear();
        };
        let mut current_tile = u32::MAX;
        for &r in &visit {
            let list = b.clusters_of_row(r as usize);
            let n_res = b.residual(r as usize).0.len();
            if list.len() > usize::from(ZERO_INDEX) - 3 || n_res > usize::from(ZERO_INDEX) - 3 {
                return None;
            }
            // A row alone must fit a group's table (it may start a new group).
            if list
                .iter()
                .filter(|&&c| index[c as usize] != u32::MAX)
                .count()
                > base
            {
                return None;
            }
            let is_new = |c: &&u32| {
                let i = index[**c as usize];
                i != u32::MAX && local[i as usize] == u32::MAX
            };
            let new = list.iter().filter(is_new).count();
            if !members.is_empty()
                && (order_key[r as usize] != current_tile
                    || members.len() >= GROUP_ROWS
                    || used.len() + new > base)
            {
                flush(&mut members, &mut used, &mut local, &mut plan);
            }
            current_tile = order_key[r as usize];
            for &c in list {
                let i = index[c as usize];
                if i != u32::MAX && local[i as usize] == u32::MAX {
                    local[i as usize] = used.len() as u32;
                    used.push(i);
                }
            }
            members.push(r);
        }
        if !members.is_empty() {
            flush(&mut members, &mut used, &mut local, &mut plan);
        }
        debug_assert_eq!(stored as usize, n_rows);
        u32::try_from(plan.group_clusters.len()).ok()?;
        // Tasks: a cut at the first group starting at or past the next multiple of
        // n_rows / MAX_TASKS (a long group skips the multiples it spans).
        let per_task = n_rows.div_ceil(MAX_TASKS).max(1);
        let mut next = per_task;
        for g in 1..plan.n_groups() {
            let at = plan.group_rows[g] as usize;
            if at >= next {
                plan.task_groups.push(g as u32);
                next = (at / per_task + 1) * per_task;
            }
        }
        plan.task_groups.push(plan.n_groups() as u32);
        Some(plan)
    }

    /// Multi-column biclusters (the others are read from the key table).
    pub fn n_partials(&self) -> usize {
        self.cluster_ptr.len() - 1
    }

    /// Groups of rows.
    pub fn n_groups(&self) -> usize {
        self.group_rows.len() - 1
    }

    /// Partial products copied into group tables per relight (a bicluster used by `g`
    /// groups counts `g` times).
    pub fn n_copies(&self) -> usize {
        self.group_clusters.len()
    }

    /// Bytes at run time (what a relight reads): 2 per key and per row index (padding
    /// included), 4 per row (two counts) and for its position, 4 per bicluster offset and
    /// per group copy, 16 per group.
    pub fn bytes(&self) -> usize {
        2 * (self.cluster_keys.len() + self.ids.len())
            + 4 * (self.counts.len() + self.position.len() + self.cluster_ptr.len())
            + 4 * self.group_clusters.len()
            + 16 * self.group_rows.len()
    }
    /// `L_p` of every vertex, row-major like [`crate::relight_biclustered`] (bit-identical
    /// to it). `scaled` is `c_k L_k`, one per column of the plan's cube.
    pub fn relight(&self, scaled: &[Vec4], scratch: &mut SpatialScratch, out: &mut Vec<Vec4>) {
        self.relight_stored(scaled, scratch);
        let stored = &*scratch.stored;
        out.resize(stored.len(), Vec4::ZERO);
        out.par_chunks_mut(CLUSTER_CHUNK)
            .zip(self.position.par_chunks(CLUSTER_CHUNK))
            .for_each(|(o, pos)| {
                for (o, &v) in o.iter_mut().zip(pos) {
                    *o = stored[v as usize];
                }
            });
    }

    /// The lighting-change fast path: [`SpatialPlan::relight_stored`] then
    /// [`SpatialPlan::shade`], without writing the rows back in row order. Equal to
    /// [`crate::shade`] of [`SpatialPlan::relight`]'s rows, bit for bit.
    pub fn relight_and_shade(
        &self,
        scaled: &[Vec4],
        scratch: &mut SpatialScratch,
        responses: &Responses,
    ) -> Vec<[f32; 3]> {
        self.relight_stored(scaled, scratch);
        self.shade(scratch, responses)
    }

    /// The 64-D dot product of every vertex (as [`crate::shade`]) on the rows of the last
    /// [`SpatialPlan::relight_stored`] in `scratch`: the view-change fast path.
    pub fn shade(&self, scratch: &SpatialScratch, responses: &Responses) -> Vec<[f32; 3]> {
        let stored = &*scratch.stored;
        assert_eq!(stored.len(), self.position.len(), "shade before relight");
        self.position
            .par_chunks(N_LOCAL)
            .enumerate()
            .map(|(p, pos)| shade_vertex(responses.of(p), |j| stored[pos[j] as usize]))
            .collect()
    }

    /// Rows in stored order into `scratch` (the work of a relight; see
    /// [`SpatialPlan::relight`] for them in row order).
    pub fn relight_stored(&self, scaled: &[Vec4], scratch: &mut SpatialScratch) {
        assert_eq!(
            4 * scaled.len(),
            self.n_keys,
            "lighting of another cube size than the plan's"
        );
        let n_keys = self.n_keys;
        let base = usize::from(ZERO_INDEX) - n_keys;
        // Keys (and zero at `n_keys`), then the partial products.
        let n_partials = self.n_partials();
        let table = &mut scratch.partials;
        table.resize(n_keys + 1 + n_partials, Vec4::ZERO);
        let (keys, partials) = table.split_at_mut(n_keys + 1);
        write_key_entries(scaled, keys);
        keys[n_keys] = Vec4::ZERO;
        let keys = &*keys;
        partials
            .par_chunks_mut(CLUSTER_CHUNK)
            .enumerate()
            .for_each(|(c, chunk)| {
                for (i, p) in chunk.iter_mut().enumerate() {
                    let i = c * CLUSTER_CHUNK + i;
                    let (a, e) = (
                        self.cluster_ptr[i] as usize,
                        self.cluster_ptr[i + 1] as usize,
                    );
                    *p = sum_padded(&self.cluster_keys[a..e], |k| keys[usize::from(k)]);
                }
            });
        let partials = &*partials;
        let n_tasks = self.task_groups.len() - 1;
        scratch.tables.truncate(n_tasks);
        scratch.tables.resize_with(n_tasks, u16_table);
        scratch.stored.resize(self.position.len(), Vec4::ZERO);
        // The stored rows split at task boundaries.
        let mut parts: Vec<&mut [Vec4]> = Vec::with_capacity(n_tasks);
        let mut rest = &mut scratch.stored[..];
        for t in 0..n_tasks {
            let (g0, g1) = (
                self.task_groups[t] as usize,
                self.task_groups[t + 1] as usize,
            );
            let (head, tail) =
                rest.split_at_mut((self.group_rows[g1] - self.group_rows[g0]) as usize);
            parts.push(head);
            rest = tail;
        }
        scratch
            .tables
            .par_iter_mut()
            .zip(parts)
            .enumerate()
            .for_each(|(t, (table, mut part))| {
                table[base..=usize::from(ZERO_INDEX)].copy_from_slice(keys);
                for g in self.task_groups[t] as usize..self.task_groups[t + 1] as usize {
                    let used = &self.group_clusters[self.group_cluster_ptr[g] as usize
                        ..self.group_cluster_ptr[g + 1] as usize];
                    for (slot, &c) in table.iter_mut().zip(used) {
                        *slot = partials[c as usize];
                    }
                    let table = &**table;
                    let at = |i: u16| table[usize::from(i)];
                    let rows = (self.group_rows[g + 1] - self.group_rows[g]) as usize;
                    let (mine, later) = part.split_at_mut(rows);
                    part = later;
                    let counts =
                        &self.counts[self.group_rows[g] as usize..self.group_rows[g + 1] as usize];
                    let mut ia = self.group_ids[g] as usize;
                    for (o, &[na, nd]) in mine.iter_mut().zip(counts) {
                        let ib = ia + usize::from(na);
                        let ie = ib + usize::from(nd);
                        *o = sum_padded(&self.ids[ia..ib], at) + sum_padded(&self.ids[ib..ie], at);
                        ia = ie;
                    }
                }
            });
    }
}
