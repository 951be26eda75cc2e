//! Conservative cells: the query layout of [`crate::Refine::Cells`].
//!
//! The stored field samples lines at the grid points; a ray between them is only
//! approximated by its nearest line(s), which is why the corner refinement needs a mesh
//! walk and an exact fallback. A *cell* is the bundle of every line whose first-plane point
//! lies in the grid cell `[i − ½, i + ½] × [j − ½, j + ½]` around sample `(i, j)` and whose
//! second-plane point lies in the cell around `(k, m)`: exactly the rays whose nearest line
//! is `(i, j, k, m)`, and the cells of a family tile its whole line space. Each cell lists
//! every triangle that some line of its bundle may cross (a superset), so testing the list
//! exactly answers any ray of the cell exactly: no walk, no fallback, no doubt about a miss.
//!
//! Conservative test (all in grid units of the family, `s = L / (x_α − α₀) ≥ 1` for a
//! vertex `x` between the planes): seen from an eye `e` on plane α₀, vertex `x` projects to
//! `e + (x − e)·s = x·s + e·(1 − s)` on plane α₁, affine in `e`, so over the eye cell it
//! sweeps the interval centred at `x·s + i·(1 − s)` of half-width `(s − 1)/2` along each
//! axis. The projection of the triangle from one eye is the convex hull of its projected
//! vertices, so the union over the eye cell lies in the bounding box of the three vertex
//! intervals. The cells `(k, m)` overlapping that box (padded by `PAD` cells against f32
//! rounding in the query's locate) list the triangle. Lists are in triangle order, then
//! interned (identical lists stored once per family) and stored twice, sorted by the near
//! end of each triangle's extent along the family axis for either ray direction, so that a
//! search can stop at the first candidate beyond its best hit.
//!
//! Only the cells a located ray can round to are stored: a ray of family α has
//! `|d_u|, |d_v| ≤ |d_α|`, so its second-plane sample lies within `L / h + 1` samples of its
//! first-plane one (`L` the plane distance, `h` the cell size). Per slice `(i, j)` the
//! bounding box of the non-empty cells of that window is stored; a ray outside the box but
//! inside the window meets no triangle. A cell with more than [`MAX_CELL_CANDIDATES`]
//! triangles (a fine mesh under a coarse grid) is *dense*, and a first-hit or occlusion
//! query in it is answered by the field's exact fallback (ray casting), as is a ray outside
//! the window (none, short of rounding). The corner refinement answered them before; in the
//! bunny room (res 32) it took 1.8 µs per ray there against the BVH's 0.62 µs, and it was
//! not exact (mismatch 0.10–0.27 %).
//!
//! Storage: a slice table (12 bytes per slice), a cell table of list indices (`u16` while
//! there are fewer than 2¹⁶ − 1 distinct lists, else `u32`), the lists' pool offsets, and
//! the pool.

use std::collections::HashMap;

use glam::Vec3;
use rayon::prelude::*;

use crate::space::LineSpace;

/// Most candidates of a cell before it is dense. At 64, 1 % of the cells of the Cornell
/// box split 4× at res 16 were dense, and their corner search let photon paths diverge
/// (indirect 3.6 % off ray casting); at 256 none is (longest list 102 at res 24). In the
/// bunny room at res 32, 1024 instead of 256 left 0.2 % of the rays in dense cells instead
/// of 7 %, at 82.8 MB of cells instead of 33.9, with no gain in speed.
pub const MAX_CELL_CANDIDATES: usize = 256;

/// Padding of the conservative box in cells: far above the f32 error of a located ray's
/// grid coordinates (about 1e-4 cells at 1024 samples), far below a cell.
const PAD: f64 = 0.01;

/// A cell entry: a dense cell.
pub(crate) const DENSE: u32 = u32::MAX;

/// A narrow cell entry: a dense cell.
pub(crate) const DENSE16: u16 = u16::MAX;

/// The stored cells of one slice: the box `k0..k0 + kn`, `m0..m0 + mn` of its non-empty
/// cells, at `base` in the cell table, `m` major.
#[derive(Clone, Copy, Debug, Default)]
pub(crate) struct SliceCells {
    pub k0: u16,
    pub m0: u16,
    pub kn: u16,
    pub mn: u16,
    pub base: u32,
}

/// Sizes of the conservative cells of a field ([`crate::IntersectionField::cell_stats`]).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct CellStats {
    /// Cells stored (inside the slices' boxes).
    pub n_cells: u64,
    /// Dense cells among them.
    pub n_dense: u64,
    /// Distinct lists.
    pub n_lists: u64,
    /// Longest list that is not dense.
    pub max_len: u32,
    /// Bytes: slice table, cell table and list pool.
    pub bytes: u64,
}

/// The conservative cells of every family (see the module docs).
pub(crate) struct CellIndex {
    /// Per global slice (families in order, `j` major, `i` minor).
    pub slices: Vec<SliceCells>,
    /// List indices of the cells, or [`DENSE`] (empty when `narrow` holds them).
    pub cells: Vec<u32>,
    /// The same as `u16` ([`DENSE16`] for a dense cell), when there are fewer than 2¹⁶ − 1
    /// lists: half the bytes of the largest table, which a query reads at random.
    pub narrow: Option<Vec<u16>>,
    /// Pool offset of each list (index 0: the empty list).
    pub offsets: Vec<u32>,
    /// Lists: `[len, ids ascending, ids descending]`; offset 0 is the empty list.
    pub pool: Vec<u32>,
    /// Half-width of the window of second-plane samples per family.
    pub window: [u32; 3],
    /// First slice of each family.
    pub slice_base: [usize; 3],
    pub stats: CellStats,
}

/// One slice's cells before interning: its box and each cell's list (an index into
/// `lists`, or [`DENSE`]).
struct SliceOut {
    cells: SliceCells,
    entries: Vec<u32>,
    lists: Vec<Vec<u32>>,
}

impl CellIndex {
    /// Builds the cells of `space` for the triangles `tris` (world positions; vertices
    /// between the planes of every family, as for the field's own mesh), with `extent[a][t]`
    /// the `[min, max]` of triangle `t` along axis `a`. Deterministic, parallel over slices.
    pub(crate) fn build(
        space: &LineSpace,
        tris: &[[Vec3; 3]],
        extent: &[Vec<[f32; 2]>; 3],
    ) -> Self {
        let mut slices = Vec::new();
        let mut cells = Vec::new();
        let mut pool = vec![0u32];
        let mut list_offsets = vec![0u32];
        let mut window = [0u32; 3];
        let mut slice_base = [0usize; 3];
        let mut stats = CellStats::default();
        for a in 0..3 {
            let s = &space.slabs[a];
            let [_, u, v] = s.axes();
            let q = space.quantum;
            let h = s.step as f64 * q;
            let p0 = space.origin[a] + s.planes[0] as f64 * q;
            let l = (s.planes[1] - s.planes[0]) as f64 * q;
            let c0 = [
                space.origin[u] + (s.lo[0] as f64 + s.step as f64 / 2.0) * q,
                space.origin[v] + (s.lo[1] as f64 + s.step as f64 / 2.0) * q,
            ];
            window[a] = (l / h).floor() as u32 + 2;
            slice_base[a] = slices.len();
            // Per triangle vertex: grid (u, v) and the scale s (infinite when the vertex is
            // not strictly between the planes: then the triangle is listed everywhere).
            let pre: Vec<[[f64; 3]; 3]> = tris
                .iter()
                .map(|t| {
                    t.map(|x| {
                        let x = x.as_dvec3();
                        let da = x[a] - p0;
                        let sc = if da > 0.0 && da < l {
                            l / da
                        } else {
                            f64::INFINITY
                        };
                        [(x[u] - c0[0]) / h, (x[v] - c0[1]) / h, sc]
                    })
                })
                .collect();
            let n = s.n;
            let outs: Vec<SliceOut> = (0..s.n_samples())
                .into_par_iter()
                .map(|sl| {
                    let (i, j) = ((sl % u64::from(n[0])) as u32, (sl / u64::from(n[0])) as u32);
                    build_slice(&pre, n, i, j, window[a])
                })
                .collect();
            let ext = &extent[a];
            let mut interned: HashMap<Vec<u32>, u32> = HashMap::new();
            for out in outs {
                let mut sc = out.cells;
                sc.base = cells.len() as u32;
                let offsets: Vec<u32> = out
                    .lists
                    .into_iter()
                    .map(|list| {
                        if list.is_empty() {
                            return 0;
                        }
                        if let Some(&o) = interned.get(&list) {
                            return o;
                        }
                        let o = list_offsets.len() as u32;
                        list_offsets.push(pool.len() as u32);
                        stats.max_len = stats.max_len.max(list.len() as u32);
                        pool.push(list.len() as u32);
                        let mut asc = list.clone();
                        asc.sort_by(|&x, &y| {
                            ext[x as usize][0]
                                .total_cmp(&ext[y as usize][0])
                                .then(x.cmp(&y))
                        });
                        let mut desc = list.clone();
                        desc.sort_by(|&x, &y| {
                            ext[y as usize][1]
                                .total_cmp(&ext[x as usize][1])
                                .then(x.cmp(&y))
                        });
                        pool.extend(asc);
                        pool.extend(desc);
                        interned.insert(list, o);
                        o
                    })
                    .collect();
                for e in out.entries {
                    if e == DENSE {
                        stats.n_dense += 1;
                        cells.push(DENSE);
                    } else {
                        cells.push(offsets[e as usize]);
                    }
                }
                slices.push(sc);
            }
            stats.n_lists += interned.len() as u64;
        }
        stats.n_cells = cells.len() as u64;
        let narrow = (list_offsets.len() < usize::from(DENSE16)).then(|| {
            cells
                .iter()
                .map(|&e| if e == DENSE { DENSE16 } else { e as u16 })
                .collect::<Vec<u16>>()
        });
        if narrow.is_some() {
            cells = Vec::new();
        }
        stats.bytes = (std::mem::size_of::<SliceCells>() * slices.len()
            + 4 * cells.len()
            + narrow.as_ref().map_or(0, |n| 2 * n.len())
            + 4 * list_offsets.len()
            + 4 * pool.len()) as u64;
        CellIndex {
            slices,
            cells,
            narrow,
            offsets: list_offsets,
            pool,
            window,
            slice_base,
            stats,
        }
    }
}

/// The cells of slice `(i, j)` of a family with `n` samples per plane side (see the module
/// docs), `pre` the triangles' vertices in grid units with their scales.
fn build_slice(pre: &[[[f64; 3]; 3]], n: [u32; 2], i: u32, j: u32, w: u32) -> SliceOut {
    let win = [
        (i.saturating_sub(w), (i + w).min(n[0] - 1)),
        (j.saturating_sub(w), (j + w).min(n[1] - 1)),
    ];
    let e = [f64::from(i), f64::from(j)];
    let mut spans: Vec<(u32, [u32; 4])> = Vec::new();
    let mut bbox = [u32::MAX, 0, u32::MAX, 0];
    'tri: for (t, vs) in pre.iter().enumerate() {
        let mut lo = [f64::INFINITY; 2];
        let mut hi = [f64::NEG_INFINITY; 2];
        for p in vs {
            let sc = p[2];
            if !sc.is_finite() {
                lo = [f64::NEG_INFINITY; 2];
                hi = [f64::INFINITY; 2];
                break;
            }
            for ax in 0..2 {
                let c = p[ax] * sc + e[ax] * (1.0 - sc);
                let r = 0.5 * (sc - 1.0);
                lo[ax] = lo[ax].min(c - r);
                hi[ax] = hi[ax].max(c + r);
            }
        }
        let mut span = [0u32; 4];
        for ax in 0..2 {
            let (w0, w1) = (f64::from(win[ax].0), f64::from(win[ax].1));
            let a = (lo[ax] - PAD - 0.5).ceil().max(w0);
            let b = (hi[ax] + PAD + 0.5).floor().min(w1);
            // `max` and `min` drop a NaN bound, so neither is NaN here.
            if a > b {
                continue 'tri;
            }
            span[2 * ax] = a as u32;
            span[2 * ax + 1] = b as u32;
        }
        bbox[0] = bbox[0].min(span[0]);
        bbox[1] = bbox[1].max(span[1]);
        bbox[2] = bbox[2].min(span[2]);
        bbox[3] = bbox[3].max(span[3]);
        spans.push((t as u32, span));
    }
    if spans.is_empty() {
        return SliceOut {
            cells: SliceCells::default(),
            entries: Vec::new(),
            lists: Vec::new(),
        };
    }
    let (kn, mn) = (bbox[1] - bbox[0] + 1, bbox[3] - bbox[2] + 1);
    let n_cells = (kn * mn) as usize;
    let cell = |k: u32, m: u32| ((m - bbox[2]) * kn + (k - bbox[0])) as usize;
    // Counting sort of (cell, triangle) pairs, triangles ascending within a cell.
    let mut start = vec![0u32; n_cells + 1];
    for (_, s) in &spans {
        for m in s[2]..=s[3] {
            for k in s[0]..=s[1] {
                start[cell(k, m) + 1] += 1;
            }
        }
    }
    for c in 0..n_cells {
        start[c + 1] += start[c];
    }
    let mut fill = start.clone();
    let mut ids = vec![0u32; start[n_cells] as usize];
    for (t, s) in &spans {
        for m in s[2]..=s[3] {
            for k in s[0]..=s[1] {
                let c = cell(k, m);
                ids[fill[c] as usize] = *t;
                fill[c] += 1;
            }
        }
    }
    let mut lists: Vec<Vec<u32>> = vec![Vec::new()];
    let mut local: HashMap<&[u32], u32> = HashMap::new();
    local.insert(&[], 0);
    let mut entries = Vec::with_capacity(n_cells);
    let mut prev: (&[u32], u32) = (&[], 0);
    for c in 0..n_cells {
        let list = &ids[start[c] as usize..start[c + 1] as usize];
        let id = if list.len() > MAX_CELL_CANDIDATES {
            DENSE
        } else if list == prev.0 {
            prev.1
        } else {
            let next = lists.len() as u32;
            let id = *local.entry(list).or_insert(next);
            if id == next {
                lists.push(list.to_vec());
            }
            prev = (list, id);
            id
        };
        entries.push(id);
    }
    SliceOut {
        cells: SliceCells {
            k0: bbox[0] as u16,
            m0: bbox[2] as u16,
            kn: kn as u16,
            mn: mn as u16,
            base: 0,
        },
        entries,
        lists,
    }
}
