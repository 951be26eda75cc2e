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
//! rounding in the query's locate) may list the triangle; each such cell then keeps it only
//! if the edge test ([`EdgeTest`]) cannot show that no line of the cell crosses it. The box
//! is loose for a triangle that a cell's lines pass beside (the box of its projection
//! covers the cell, the projection does not); the edge test drops the pairs where one edge
//! of the triangle separates it from every line of the cell (not those whose lines pass
//! on either side of a vertex). Measured with the crate's query bench at res 32
//! (candidates listed and tested exactly per query, before → after the edge test): the
//! Cornell box 7.0 → 4.5 and 3.9 → 2.5, the bunny room 23.9 → 21.7 and 10.6 → 9.7; the
//! lists differ more, so there are more distinct ones (box 9,814 → 23,786, cells 2.26 →
//! 2.92 MB; room 164,873 → 197,576, 33.9 → 35.0 MB, both in the layout of then: two
//! copies of each list, `u32` ids).
//! Lists are in triangle order, then interned (identical lists stored once per family) and
//! stored sorted by the low end of each triangle's extent along the family axis. A ray up
//! the axis searches a list in that order and stops at the first candidate beyond its best
//! hit; a ray down the axis searches it backwards, from the first candidate not wholly
//! behind its origin (the ones behind are a suffix), with no stop. A second copy sorted by
//! the high end, for a stop down the axis too, doubled the pool (bunny room, res 32: 35.0
//! against 18.9 MB) and ran 5–10 % slower there, one thread (on the Cornell box the same
//! within the noise): the stop seldom comes (the search scanned 20.4 of 21.7 candidates up
//! the axis), and the pool's cache misses weigh more.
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

use glam::{DVec3, Vec3};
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
    /// Lists: `[len, ids]`, the ids sorted by the low end of their extent along the family
    /// axis; offset 0 is the empty list.
    pub pool: ListPool,
    /// Half-width of the window of second-plane samples per family.
    pub window: [u32; 3],
    /// First slice of each family.
    pub slice_base: [usize; 3],
    pub stats: CellStats,
}

/// The lists of a [`CellIndex`]: `u16` ids (and lengths) where the mesh has at most 2¹⁶
/// triangles, half the bytes of the largest array a query reads at random (bunny room,
/// res 32: 18.9 → 10.5 MB of cells; one thread 5–8 % faster there).
pub(crate) enum ListPool {
    Narrow(Vec<u16>),
    Wide(Vec<u32>),
}

impl ListPool {
    /// The ids of the list at pool offset `e` (its length first, then its ids).
    #[inline(always)]
    pub(crate) fn ids_at(&self, e: usize) -> CellIds<'_> {
        match self {
            ListPool::Narrow(p) => CellIds::Narrow(&p[e + 1..e + 1 + usize::from(p[e])]),
            ListPool::Wide(p) => CellIds::Wide(&p[e + 1..e + 1 + p[e] as usize]),
        }
    }

    /// Bytes held.
    fn bytes(&self) -> usize {
        match self {
            ListPool::Narrow(p) => 2 * p.len(),
            ListPool::Wide(p) => 4 * p.len(),
        }
    }
}

/// A triangle id of a cell list ([`ListPool`]): `u16` or `u32`.
pub(crate) trait CellId: Copy {
    fn get(self) -> u32;
}

impl CellId for u16 {
    #[inline(always)]
    fn get(self) -> u32 {
        u32::from(self)
    }
}

impl CellId for u32 {
    #[inline(always)]
    fn get(self) -> u32 {
        self
    }
}

/// A cell list's triangle ids, of the pool's width.
#[derive(Clone, Copy, Debug)]
pub(crate) enum CellIds<'a> {
    Narrow(&'a [u16]),
    Wide(&'a [u32]),
}

impl CellIds<'_> {
    pub(crate) fn len(self) -> usize {
        match self {
            CellIds::Narrow(ids) => ids.len(),
            CellIds::Wide(ids) => ids.len(),
        }
    }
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
            // The same vertices as grid points `(u, v, α)`, α from plane α₀, for the edge test.
            let grid: Vec<[DVec3; 3]> = tris
                .iter()
                .map(|t| {
                    t.map(|x| {
                        let x = x.as_dvec3();
                        DVec3::new((x[u] - c0[0]) / h, (x[v] - c0[1]) / h, (x[a] - p0) / h)
                    })
                })
                .collect();
            let n = s.n;
            let outs: Vec<SliceOut> = (0..s.n_samples())
                .into_par_iter()
                .map(|sl| {
                    let (i, j) = ((sl % u64::from(n[0])) as u32, (sl / u64::from(n[0])) as u32);
                    build_slice(&pre, &grid, l / h, n, i, j, window[a])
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
                        pool.extend(asc);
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
        // Lengths are at most `MAX_CELL_CANDIDATES`, so `u16` holds every entry when the ids do.
        let pool = if tris.len() <= 1 << 16 {
            ListPool::Narrow(pool.iter().map(|&x| x as u16).collect())
        } else {
            ListPool::Wide(pool)
        };
        stats.bytes = (std::mem::size_of::<SliceCells>() * slices.len()
            + 4 * cells.len()
            + narrow.as_ref().map_or(0, |n| 2 * n.len())
            + 4 * list_offsets.len()
            + pool.bytes()) as u64;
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
/// docs), `pre` the triangles' vertices in grid units with their scales, `grid` the same
/// vertices as grid points and `lg` the plane distance in grid units (for [`EdgeTest`]).
fn build_slice(
    pre: &[[[f64; 3]; 3]],
    grid: &[[DVec3; 3]],
    lg: f64,
    n: [u32; 2],
    i: u32,
    j: u32,
    w: u32,
) -> SliceOut {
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
    // The (cell, triangle) pairs of the boxes that the edge test keeps, then a counting
    // sort of them, triangles ascending within a cell.
    let mut pairs: Vec<(u32, u32)> = Vec::new();
    for (t, s) in &spans {
        let edges = EdgeTest::new(&grid[*t as usize], lg, i, j);
        for m in s[2]..=s[3] {
            for k in s[0]..=s[1] {
                if !edges.misses(k, m) {
                    pairs.push((cell(k, m) as u32, *t));
                }
            }
        }
    }
    let mut start = vec![0u32; n_cells + 1];
    for &(c, _) in &pairs {
        start[c as usize + 1] += 1;
    }
    for c in 0..n_cells {
        start[c + 1] += start[c];
    }
    let mut fill = start.clone();
    let mut ids = vec![0u32; pairs.len()];
    for &(c, t) in &pairs {
        ids[fill[c as usize] as usize] = t;
        fill[c as usize] += 1;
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

/// Half-width of a cell in the edge test, in cells: half a cell and the box test's padding.
const CELL_HALF: f64 = 0.5 + PAD;

/// Relative margin of the edge test's f64 sums: a pair is dropped only when its bound is
/// negative by more than this share of the magnitude of its terms.
const EDGE_TOL: f64 = 1e-9;

/// The edge test of one triangle seen from one eye cell `(i, j)`: whether no line of a cell
/// `(i, j, k, m)` crosses the triangle (see the module docs).
///
/// A line through `E = (e_u, e_v, 0)` and `F = (f_u, f_v, L)` (grid units, α from plane α₀)
/// crosses triangle `ABC` iff the triple products `s_AB = (F − E) · ((A − E) × (B − E))`,
/// `s_BC` and `s_CA` all have the sign of `(F − E) · n`, `n = (B − A) × (C − A)` (their
/// sum), or are zero. `s_AB = F · (A × B + (B − A) × E) − E · (A × B)` has degree one in
/// each of `e_u, e_v, f_u, f_v` (it is multilinear), and so is `(F − E) · n`, so over the
/// cell's box both take their extremes at its 16 corner lines. Where `(F − E) · n` keeps
/// one sign `σ` over the box and some edge has `σ · s < 0` at all 16 corners, no line of
/// the cell crosses the triangle. Per eye corner `E`, `s` is affine in `F`, so its maximum
/// over the target cell's four corners is its value at the centre plus `r (|g_u| + |g_v|)`.
struct EdgeTest {
    /// Per edge and eye corner: `s = g_u f_u + g_v f_v + c` for `F` on the plane α₁.
    s: [[[f64; 3]; 4]; 3],
    /// `(F − E) · n = n_u (f_u − i) + n_v (f_v − j) + c` at the eye cell's centre.
    n: [f64; 3],
    /// Margins of `s` and of `(F − E) · n` below which their sign is in doubt.
    tol_s: [[f64; 4]; 3],
    tol_n: f64,
    i: f64,
    j: f64,
}

impl EdgeTest {
    /// The test of the triangle of grid points `v` from eye cell `(i, j)`, `lg` the plane
    /// distance in grid units.
    fn new(v: &[DVec3; 3], lg: f64, i: u32, j: u32) -> Self {
        let (fi, fj) = (f64::from(i), f64::from(j));
        let r = CELL_HALF;
        let eyes = [
            DVec3::new(fi - r, fj - r, 0.0),
            DVec3::new(fi + r, fj - r, 0.0),
            DVec3::new(fi - r, fj + r, 0.0),
            DVec3::new(fi + r, fj + r, 0.0),
        ];
        let mut s = [[[0.0; 3]; 4]; 3];
        let mut tol_s = [[0.0; 4]; 3];
        // Bound on |f_u|, |f_v| of a target cell of this slice's window.
        let reach = fi.abs().max(fj.abs()) + lg + 2.0;
        for e in 0..3 {
            let (a, b) = (v[e], v[(e + 1) % 3]);
            let ab = a.cross(b);
            for (q, &eye) in eyes.iter().enumerate() {
                let g = ab + (b - a).cross(eye);
                s[e][q] = [g.x, g.y, g.z * lg - eye.dot(ab)];
                tol_s[e][q] = EDGE_TOL
                    * ((g.x.abs() + g.y.abs()) * reach + g.z.abs() * lg + eye.dot(ab).abs());
            }
        }
        let nrm = (v[1] - v[0]).cross(v[2] - v[0]);
        let tol_n = EDGE_TOL * ((nrm.x.abs() + nrm.y.abs()) * (reach + lg) + nrm.z.abs() * lg);
        EdgeTest {
            s,
            n: [nrm.x, nrm.y, nrm.z * lg],
            tol_s,
            tol_n,
            i: fi,
            j: fj,
        }
    }

    /// Whether no line of cell `(i, j, k, m)` crosses the triangle (`false` when in doubt).
    #[inline]
    fn misses(&self, k: u32, m: u32) -> bool {
        let (fk, fm) = (f64::from(k), f64::from(m));
        let r = CELL_HALF;
        let [nu, nv, nc] = self.n;
        let centre = nu * (fk - self.i) + nv * (fm - self.j) + nc;
        let spread = 2.0 * r * (nu.abs() + nv.abs()) + self.tol_n;
        let sigma = if centre > spread {
            1.0
        } else if centre < -spread {
            -1.0
        } else {
            return false;
        };
        (0..3).any(|e| {
            (0..4).all(|q| {
                let [gu, gv, c] = self.s[e][q];
                let top = sigma * (gu * fk + gv * fm + c) + r * (gu.abs() + gv.abs());
                top < -self.tol_s[e][q]
            })
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Whether the line through `e` and `f` crosses triangle `v` (f64, closed: a line on an
    /// edge counts).
    fn crosses(v: &[DVec3; 3], e: DVec3, f: DVec3) -> bool {
        let d = f - e;
        let s: [f64; 3] = std::array::from_fn(|q| d.dot((v[q] - e).cross(v[(q + 1) % 3] - e)));
        s.iter().all(|&x| x >= 0.0) || s.iter().all(|&x| x <= 0.0)
    }

    /// The edge test never drops a (cell, triangle) pair that a line of the cell crosses:
    /// random triangles between the planes and across them, every cell of a small grid,
    /// lines through the cell's corners, edge midpoints and random points of both cell
    /// squares. And it is not vacuous: it drops most of the pairs no sampled line crosses.
    #[test]
    fn edge_test_keeps_every_pair_a_line_of_the_cell_crosses() {
        let mut rng = 0x2545_f491_4f6c_dd1d_u64;
        let mut next = move || {
            rng ^= rng << 13;
            rng ^= rng >> 7;
            rng ^= rng << 17;
            (rng >> 11) as f64 / (1u64 << 53) as f64
        };
        let lg = 6.0;
        let offsets = [-0.5, 0.0, 0.5];
        let (mut crossed, mut dropped, mut missed) = (0, 0, 0);
        for q in 0..60 {
            // Small and large triangles; some vertices outside the slab (q % 5 == 0).
            let size = if q % 2 == 0 { 1.5 } else { 6.0 };
            let c = DVec3::new(next() * 8.0, next() * 8.0, next() * lg);
            let v: [DVec3; 3] = std::array::from_fn(|_| {
                let mut p = c + (DVec3::new(next(), next(), next()) - 0.5) * size;
                if q % 5 != 0 {
                    p.z = p.z.clamp(0.1, lg - 0.1);
                }
                p
            });
            for (i, j) in [(2u32, 3u32), (5, 5), (0, 7)] {
                let edges = EdgeTest::new(&v, lg, i, j);
                for k in 0..8u32 {
                    for m in 0..8u32 {
                        let mut lines: Vec<(DVec3, DVec3)> = Vec::new();
                        for a in offsets {
                            for b in offsets {
                                for c in offsets {
                                    for d in offsets {
                                        lines.push((
                                            DVec3::new(f64::from(i) + a, f64::from(j) + b, 0.0),
                                            DVec3::new(f64::from(k) + c, f64::from(m) + d, lg),
                                        ));
                                    }
                                }
                            }
                        }
                        for _ in 0..64 {
                            let mut r = |x: u32| f64::from(x) + next() - 0.5;
                            lines.push((DVec3::new(r(i), r(j), 0.0), DVec3::new(r(k), r(m), lg)));
                        }
                        let hit = lines.iter().any(|&(e, f)| crosses(&v, e, f));
                        let drop = edges.misses(k, m);
                        assert!(!(hit && drop), "triangle {v:?}, cell ({i}, {j}, {k}, {m})");
                        crossed += usize::from(hit);
                        dropped += usize::from(drop);
                        missed += usize::from(!hit);
                    }
                }
            }
        }
        println!("{crossed} pairs crossed, {missed} not, {dropped} dropped");
        assert!(crossed > 500, "{crossed}");
        assert!(dropped > missed / 2, "{dropped} of {missed}");
    }
}
