//! Queries: a ray is mapped to its nearest line(s) of the line space in constant time, the
//! lines' stored triangle sequences are read from their pages in constant time, and
//! (optionally) refined against the true triangles.
//!
//! Mapping (the f32 twin of [`LineSpace::locate`], constants per family precomputed): the
//! family is the ray's dominant axis; the ray's infinite line meets the family's two planes
//! at continuous grid coordinates `(i, j)` and `(k, m)`; the nearest line rounds each, the
//! cell's corners are the floor and floor + 1 of each (16 lines; at a border the cell is
//! moved inside the grid). The 16 corner lines lie in 8 pages (4 slices × 2 rows `m`), two
//! lines `k`, `k + 1` per page.
//!
//! Decoding in O(1) (no scan of a page's runs): each page keeps a bitmap of the lines `k`
//! that start a run, in 64-bit words, each with the global index of the runs before it
//! (`rank`); the run holding line `k` is `rank + popcount(bits[0..=k]) − 1`, its triangles
//! `ids[run_start[r]..run_start[r + 1]]`.
//!
//! Refinement ([`Refine`]): `None` returns the nearest line's first triangle beyond the
//! origin in the ray's direction (the paper's table lookup; `t` is where the ray meets that
//! triangle's plane, the slides' "refine the hit point", without an inside test). `Nearest`
//! tests the nearest line's triangles exactly against the ray (Möller–Trumbore) and keeps
//! the closest hit. `Corners` tests the union of the 16 corner lines' triangles: distinct
//! runs only (neighbouring lines mostly share one), each triangle once, in the ray's
//! direction along each list, nearest corner first, and a candidate is skipped without a
//! test when its extent along the family axis (the exact bound `t ∈ [t_lo, t_hi]` of any
//! hit of the ray with it) lies behind the origin or beyond the best hit so far. A candidate
//! the ray misses although it crosses the candidate's plane in `(0, best t)` starts a walk
//! over the mesh: across the edge opposite the most negative barycentric of the crossing
//! (the edge the crossing lies beyond) to the neighbour there, tested exactly, for at most
//! `WALK_STEPS` steps (edge adjacency by quantised vertex position, built once). The ray
//! passes at most a cell beside the corner lines, so where they cross the neighbours of the
//! triangle it meets (a grazing ray over a finely split face, a silhouette, a crease), the
//! walk reaches it. Whenever the true first triangle is a candidate or reached by a walk,
//! the refined answer is exact, because every candidate that could be closer is tested
//! against the true ray. A first-hit query that hits nothing although a candidate's bound
//! overlapped `(0, t_max]` is in doubt: near a closed box's edges the corner lines can lie
//! outside it, with no candidate to walk from (the furnace test's photons). It falls back
//! to exact ray casting of the same triangles (an obvhs BVH built by
//! [`IntersectionField::new`]; [`IntersectionField::falls_back`] tells which rays do). This
//! replaced a re-search of the 256 lines around the ray, which cost ten corner searches
//! and was still not exact: on the Cornell box's photon rays 11 % of the queries (those
//! leaving by the open front near its edges) took that path, half of the photon tracing's
//! time. Occlusion queries do not fall back: the walk alone makes the GI's direct light
//! equal to ray casting (see `tests/gi_solve.rs`).
//!
//! `Cells`, the default, tests the conservative list of the ray's cell ([`crate::cells`]):
//! exact with no walk. A dense cell's first-hit and occlusion queries go to the same exact
//! fallback. Batches run in stages over groups of rays (locate and prefetch the cell
//! entries, read them and prefetch the lists, search), so that the cache misses of a group
//! overlap. A `line` mode (the nearest line's triangles tested exactly, the cell list only
//! when none is hit) was measured in the bunny room at 0.8–1.4× obvhs with 0.5–1.8 %
//! mismatch, slower than `Cells` and not exact, and not kept.

use glam::{Vec3, Vec3A};
use prt_accel::{Backend, Bvh, Geometry, Occluder};
use prt_geom::{Ray, TriangleEdges};
use rayon::prelude::*;

use crate::cells::{CellId, CellIds, CellIndex, CellStats, DENSE, DENSE16, ListPool};
use crate::space::{LineCoord, LineSpace};
use crate::store::{IFieldBake, StoreError};

/// Relative t below which two hits are one crossing (an edge shared by two triangles):
/// a few f32 ulps, far below any distance between distinct surfaces of a sane scene.
const TOL_SAME_T: f32 = 1e-6;

/// Rays per rayon task in the batched calls (as `prt-accel`'s batches).
const BATCH_CHUNK: usize = 256;

/// Rays of one group of [`IntersectionField::first_hit_batch`] with [`Refine::Cells`].
const GROUP: usize = 8;

/// Longest walk from a missed candidate across its neighbours (see the module docs): a ray
/// passes at most a cell beside the corner lines, so the triangle it meets lies a few
/// triangles away from a candidate unless the mesh is much finer than the grid.
const WALK_STEPS: u32 = 32;

/// [`IntersectionField`]'s adjacency marker for a boundary edge.
const NO_NEIGHBOUR: u32 = u32::MAX;

/// Möller–Trumbore without the inside and range tests: where the ray meets the triangle's
/// plane (`t`) and its barycentrics there (`u` of vertex 1, `v` of vertex 2). A ray in the
/// plane gives a non-finite `t`, which every range test rejects.
#[derive(Clone, Copy, Debug)]
struct PlaneCrossing {
    t: f32,
    u: f32,
    v: f32,
}

#[inline(always)]
fn crossing(tri: &TriangleEdges, o: Vec3A, d: Vec3A) -> PlaneCrossing {
    let pvec = d.cross(tri.e2);
    let det = tri.e1.dot(pvec);
    let inv_det = 1.0 / det;
    let s = o - tri.p0;
    let qvec = s.cross(tri.e1);
    PlaneCrossing {
        t: tri.e2.dot(qvec) * inv_det,
        u: s.dot(pvec) * inv_det,
        v: d.dot(qvec) * inv_det,
    }
}

/// Edge adjacency of `triangles`: per triangle, the neighbour across the edge opposite each
/// vertex, vertices identified by their position quantised to `space`'s integer grid (so
/// separately indexed copies of a vertex, as at the edges of a box's faces, are joined). An
/// edge shared by more than two triangles keeps the first other one.
pub(crate) fn adjacency(
    space: &LineSpace,
    positions: &[Vec3],
    triangles: &[[u32; 3]],
) -> Vec<[u32; 3]> {
    use std::collections::HashMap;
    let mut ids: HashMap<[i64; 3], u32> = HashMap::with_capacity(positions.len());
    let canon: Vec<u32> = positions
        .iter()
        .map(|&p| {
            let n = ids.len() as u32;
            *ids.entry(space.quantise(p)).or_insert(n)
        })
        .collect();
    let vert = |v: u32| canon.get(v as usize).copied().unwrap_or(u32::MAX);
    let mut edges: HashMap<(u32, u32), (u32, u32)> = HashMap::with_capacity(3 * triangles.len());
    for (t, tri) in triangles.iter().enumerate() {
        for e in 0..3 {
            let (a, b) = (vert(tri[(e + 1) % 3]), vert(tri[(e + 2) % 3]));
            let key = (a.min(b), a.max(b));
            let slot = edges.entry(key).or_insert((NO_NEIGHBOUR, NO_NEIGHBOUR));
            if slot.0 == NO_NEIGHBOUR {
                slot.0 = t as u32;
            } else if slot.1 == NO_NEIGHBOUR {
                slot.1 = t as u32;
            }
        }
    }
    triangles
        .iter()
        .enumerate()
        .map(|(t, tri)| {
            std::array::from_fn(|e| {
                let (a, b) = (vert(tri[(e + 1) % 3]), vert(tri[(e + 2) % 3]));
                let (x, y) = edges[&(a.min(b), a.max(b))];
                if x == t as u32 { y } else { x }
            })
        })
        .collect()
}

/// How a query is refined against the true triangles (see the module docs).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Hash)]
pub enum Refine {
    /// The nearest line's next triangle, no exact test.
    None,
    /// Exact tests against the nearest line's triangles.
    Nearest,
    /// Exact tests against the union of the cell's corner lines' triangles.
    Corners,
    /// Exact tests against the conservative list of the ray's cell ([`crate::cells`]):
    /// exact by construction; a dense cell is answered by the exact fallback (ray casting).
    #[default]
    Cells,
}

impl Refine {
    /// Every mode.
    pub const ALL: [Refine; 4] = [
        Refine::None,
        Refine::Nearest,
        Refine::Corners,
        Refine::Cells,
    ];

    /// Lower-case name.
    pub const fn name(self) -> &'static str {
        match self {
            Refine::None => "none",
            Refine::Nearest => "nearest",
            Refine::Corners => "corners",
            Refine::Cells => "cells",
        }
    }
}

/// A stage of a [`Refine::Cells`] query ([`IntersectionField::stage_batch`]).
#[doc(hidden)]
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum QueryStage {
    /// Find the ray's family and grid coordinates.
    Locate,
    /// Also read its cell's candidate list.
    CellList,
}

/// How a query was answered (see [`IntersectionField::route`]).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum Route {
    /// By the field's lists and exact tests alone.
    Field,
    /// By the exact fallback (ray casting): a dense cell of [`Refine::Cells`], or a corner
    /// search of [`Refine::Corners`] in doubt.
    Fallback,
}

/// A hit found by the field.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct FieldHit {
    /// Triangle index.
    pub triangle: u32,
    /// Ray parameter.
    pub t: f32,
}

/// Per-family constants of the f32 locate, in world units.
#[derive(Clone, Copy, Debug)]
struct Family {
    axes: [usize; 3],
    /// World α of the two planes.
    plane: [f32; 2],
    /// World `(u, v)` of sample 0.
    c0: [f32; 2],
    /// 1 / cell size (world).
    inv_h: f32,
    n: [u32; 2],
    /// First page of the family.
    page_base: usize,
}

/// One 64-line word of a page's run-start bitmap.
#[derive(Clone, Copy, Debug, Default)]
#[repr(C)]
struct PageWord {
    /// Bit `b`: line `64·w + b` of the page starts a run.
    bits: u64,
    /// Global index of the runs started before this word.
    rank: u32,
}

/// Where a located ray's cell sits ([`IntersectionField::cell_slot`]), and after the
/// grouped query's second stage, its list.
#[derive(Clone, Copy, Debug)]
enum CellSlot {
    /// Not in the stored cells (outside the window), or (after the second stage) dense:
    /// the exact fallback answers.
    Unlisted,
    /// Outside its slice's box: no triangle.
    Empty,
    /// At this index of the cell table.
    At(usize),
    /// The cell's list (second stage: the entry at `At` read).
    List(u32),
}

/// A hint to the CPU that `x` will be read soon (no effect off x86-64).
#[inline(always)]
#[allow(unsafe_code)]
fn prefetch<T>(x: &T) {
    #[cfg(target_arch = "x86_64")]
    {
        use std::arch::x86_64::{_MM_HINT_T0, _mm_prefetch};
        // SAFETY: SSE is part of the x86-64 baseline, and a prefetch of any address (here
        // a live reference) neither faults nor changes memory.
        unsafe { _mm_prefetch::<_MM_HINT_T0>((x as *const T).cast::<i8>()) };
    }
    #[cfg(not(target_arch = "x86_64"))]
    let _ = x;
}

/// A ray located by the f32 locate.
#[derive(Clone, Copy, Debug)]
struct Loc {
    fam: usize,
    g: [f32; 4],
    ascending: bool,
    /// Origin's α and 1/d_α.
    o_a: f32,
    inv_da: f32,
}

/// The runs of the lines around a ray, distinct (by first id), at most `N`. Runs belong to
/// one page, so only the runs pushed since the current page began ([`Runs::page`]) can
/// repeat one: the check is over at most `2R − 1` entries, not all of them.
struct Runs<const N: usize> {
    n: usize,
    page_start: usize,
    r: [(u32, u32); N],
}

impl<const N: usize> Runs<N> {
    fn new() -> Self {
        Runs {
            n: 0,
            page_start: 0,
            r: [(0, 0); N],
        }
    }

    /// The next pushes come from a new page.
    #[inline(always)]
    fn page(&mut self) {
        self.page_start = self.n;
    }

    #[inline(always)]
    fn push(&mut self, run: (u32, u32)) {
        if run.0 == run.1 || self.r[self.page_start..self.n].iter().any(|x| x.0 == run.0) {
            return;
        }
        if self.n < N {
            self.r[self.n] = run;
            self.n += 1;
        }
    }
}

/// The search state of one refined query.
struct Search {
    o: Vec3A,
    d: Vec3A,
    best_t: f32,
    best: Option<u32>,
    /// Some candidate's bound overlapped `(0, t_max]`.
    plausible: bool,
    tested: CandidateSet,
}

/// A whole intersection field, indexed for queries, with the triangles it refines against.
pub struct IntersectionField {
    space: LineSpace,
    fams: [Family; 3],
    /// 64-line words per page.
    words_per_page: usize,
    words: Vec<PageWord>,
    /// First id of each run, `n_runs + 1` entries.
    run_start: Vec<u32>,
    ids: Vec<u32>,
    tris: Vec<TriangleEdges>,
    /// Per family α, per triangle: `[min α, max α]` of its vertices.
    extent: [Vec<[f32; 2]>; 3],
    /// Per triangle, the neighbour across the edge opposite each vertex (`NO_NEIGHBOUR` on a
    /// boundary), vertices matched by their quantised position (see [`adjacency`]).
    adj: Vec<[u32; 3]>,
    /// Exact ray casting of the same triangles, for the first-hit queries the corner
    /// search leaves in doubt (see the module docs); `None` without triangles.
    exact: Option<Bvh>,
    /// The conservative cells of [`Refine::Cells`].
    cells: CellIndex,
    /// Refinement of [`Occluder`] queries.
    pub occluder_refine: Refine,
}

impl IntersectionField {
    /// Indexes a whole bake for queries against the mesh `(positions, triangles)` it was baked
    /// from. Refuses a shard, inconsistent arrays and a different triangle count.
    pub fn new(
        bake: &IFieldBake,
        positions: &[Vec3],
        triangles: &[[u32; 3]],
    ) -> Result<IntersectionField, StoreError> {
        if !bake.is_whole() {
            return Err(StoreError::Inconsistent(format!(
                "holds slices {}..{} of {}: merge the shards first",
                bake.first_slice,
                bake.first_slice + bake.n_slices,
                bake.space.n_slices()
            )));
        }
        bake.validate()?;
        if triangles.len() != bake.n_triangles as usize {
            return Err(StoreError::Inconsistent(format!(
                "baked from {} triangles, the mesh has {}",
                bake.n_triangles,
                triangles.len()
            )));
        }
        let mut tris = Vec::with_capacity(triangles.len());
        let mut corners = Vec::with_capacity(triangles.len());
        let mut extent: [Vec<[f32; 2]>; 3] = Default::default();
        for (i, t) in triangles.iter().enumerate() {
            let p = |k: usize| positions.get(t[k] as usize).copied();
            match (p(0), p(1), p(2)) {
                (Some(a), Some(b), Some(c)) => {
                    tris.push(TriangleEdges::new(a, b, c));
                    corners.push([a, b, c]);
                    let (lo, hi) = (a.min(b).min(c), a.max(b).max(c));
                    for (ax, e) in extent.iter_mut().enumerate() {
                        e.push([lo[ax], hi[ax]]);
                    }
                }
                _ => {
                    return Err(StoreError::Inconsistent(format!(
                        "triangle {i} has an index out of range"
                    )));
                }
            }
        }
        let space = bake.space;
        let adj = adjacency(&space, positions, triangles);
        let cells = CellIndex::build(&space, &corners, &extent);
        let exact = if triangles.is_empty() {
            None
        } else {
            Some(
                Bvh::build(
                    &Geometry {
                        positions,
                        triangles,
                        spheres: &[],
                    },
                    Backend::Obvhs,
                )
                .map_err(|e| StoreError::Inconsistent(format!("exact fallback: {e}")))?,
            )
        };
        let words_per_page = space
            .slabs
            .iter()
            .map(|s| s.n[0].div_ceil(64) as usize)
            .max()
            .unwrap_or(1);
        let n_pages = bake.page_runs.len();
        let mut words = vec![PageWord::default(); n_pages * words_per_page];
        let mut run_start = Vec::with_capacity(bake.runs.len() + 1);
        let (mut r, mut id) = (0usize, 0u32);
        for (p, &n_runs) in bake.page_runs.iter().enumerate() {
            let w0 = p * words_per_page;
            let mut k = 0usize;
            // Ranks: runs started before each word of the page.
            for wd in &mut words[w0..w0 + words_per_page] {
                wd.rank = r as u32;
            }
            for _ in 0..n_runs {
                let word = bake.runs[r];
                words[w0 + k / 64].bits |= 1 << (k % 64);
                for wd in &mut words[w0 + k / 64 + 1..w0 + words_per_page] {
                    wd.rank += 1;
                }
                run_start.push(id);
                id += word & 0xffff;
                k += (word >> 16) as usize;
                r += 1;
            }
        }
        run_start.push(id);
        let fams = std::array::from_fn(|a| {
            let s = &space.slabs[a];
            let [_, u, v] = s.axes();
            let q = space.quantum;
            let h = s.step as f64 * q;
            Family {
                axes: s.axes(),
                plane: [
                    (space.origin[a] + s.planes[0] as f64 * q) as f32,
                    (space.origin[a] + s.planes[1] as f64 * q) as f32,
                ],
                c0: [
                    (space.origin[u] + (s.lo[0] as f64 + s.step as f64 / 2.0) * q) as f32,
                    (space.origin[v] + (s.lo[1] as f64 + s.step as f64 / 2.0) * q) as f32,
                ],
                inv_h: (1.0 / h) as f32,
                n: s.n,
                page_base: space.page_base(a as u8) as usize,
            }
        });
        Ok(IntersectionField {
            space,
            fams,
            words_per_page,
            words,
            run_start,
            ids: bake.ids.clone(),
            tris,
            extent,
            adj,
            exact,
            cells,
            occluder_refine: Refine::Cells,
        })
    }

    /// The line space.
    pub fn space(&self) -> &LineSpace {
        &self.space
    }

    /// Triangles the field refines against.
    pub fn n_triangles(&self) -> usize {
        self.tris.len()
    }

    /// Bytes of the query index (page bitmaps, run table, ids, triangles and their extents;
    /// not the exact fallback's BVH).
    pub fn runtime_bytes(&self) -> usize {
        std::mem::size_of::<PageWord>() * self.words.len()
            + 4 * self.run_start.len()
            + 4 * self.ids.len()
            + (std::mem::size_of::<TriangleEdges>() + 3 * 8 + 3 * 4) * self.tris.len()
            + self.cells.stats.bytes as usize
    }

    /// Sizes of the conservative cells of [`Refine::Cells`] (their bytes are part of
    /// [`IntersectionField::runtime_bytes`]).
    pub fn cell_stats(&self) -> CellStats {
        self.cells.stats
    }

    /// The conservative list of the located ray's cell, sorted by the low end of the
    /// extents (see [`crate::cells`]); `None` for a dense cell or a cell outside the stored
    /// window (then the exact fallback answers).
    #[inline(always)]
    fn cell_list(&self, loc: &Loc) -> Option<CellIds<'_>> {
        match self.cell_slot(loc) {
            CellSlot::Unlisted => None,
            CellSlot::Empty => Some(CellIds::Wide(&[])),
            CellSlot::At(at) => Some(self.list_ids(self.slot_list(at)?)),
            CellSlot::List(list) => Some(self.list_ids(list)),
        }
    }

    /// The first stage of [`IntersectionField::cell_list`]: where the ray's cell sits in
    /// the cell table (reads only the small slice table).
    #[inline(always)]
    fn cell_slot(&self, loc: &Loc) -> CellSlot {
        let c = &self.cells;
        let f = &self.fams[loc.fam];
        // `as u32` saturates a negative value to 0 and truncates (floors) a positive one: the
        // rounding and clamping of `(x + 0.5).floor().max(0.0)` without a libm `floorf` call.
        let r = |x: f32, n: u32| ((x + 0.5) as u32).min(n - 1);
        let (i, j) = (r(loc.g[0], f.n[0]), r(loc.g[1], f.n[1]));
        let (k, m) = (r(loc.g[2], f.n[0]), r(loc.g[3], f.n[1]));
        let w = c.window[loc.fam];
        if k.abs_diff(i) > w || m.abs_diff(j) > w {
            return CellSlot::Unlisted;
        }
        let sl = c.slices[c.slice_base[loc.fam] + j as usize * f.n[0] as usize + i as usize];
        let (dk, dm) = (k.wrapping_sub(sl.k0.into()), m.wrapping_sub(sl.m0.into()));
        if dk >= u32::from(sl.kn) || dm >= u32::from(sl.mn) {
            return CellSlot::Empty;
        }
        CellSlot::At(sl.base as usize + (dm * u32::from(sl.kn) + dk) as usize)
    }

    /// Prefetches the cell-table entry at `at` (see [`IntersectionField::cell_slot`]).
    #[inline(always)]
    fn prefetch_slot(&self, at: usize) {
        match &self.cells.narrow {
            Some(n) => prefetch(&n[at]),
            None => prefetch(&self.cells.cells[at]),
        }
    }

    /// The second stage: the list index of the cell at `at`, `None` when it is dense.
    #[inline(always)]
    fn slot_list(&self, at: usize) -> Option<u32> {
        let c = &self.cells;
        match &c.narrow {
            Some(n) if n[at] == DENSE16 => None,
            Some(n) => Some(u32::from(n[at])),
            None if c.cells[at] == DENSE => None,
            None => Some(c.cells[at]),
        }
    }

    /// Prefetches the start of list `list` in the pool: its length and first ids.
    #[inline(always)]
    fn prefetch_list(&self, list: u32) {
        let c = &self.cells;
        let e = c.offsets[list as usize] as usize;
        /// The list at `e` and the next 64 bytes of the pool.
        fn start<T>(p: &[T], e: usize) {
            prefetch(&p[e]);
            if let Some(next) = p.get(e + 64 / std::mem::size_of::<T>()) {
                prefetch(next);
            }
        }
        match &c.pool {
            ListPool::Narrow(p) => start(p, e),
            ListPool::Wide(p) => start(p, e),
        }
    }

    /// The last stage: list `list`'s ids (sorted by the low end of their extents).
    #[inline(always)]
    fn list_ids(&self, list: u32) -> CellIds<'_> {
        let c = &self.cells;
        c.pool.ids_at(c.offsets[list as usize] as usize)
    }

    /// The candidates of a cell's list `ids` (sorted by the low end of each triangle's
    /// extent along the family axis) that a ray going down that axis must test: all but
    /// the suffix that lies wholly above (behind) its origin.
    #[inline(always)]
    fn ids_not_behind<'a, I: CellId>(&self, loc: &Loc, ids: &'a [I]) -> &'a [I] {
        let ext = &self.extent[loc.fam];
        let behind = |tri: I| ext[tri.get() as usize][0] > loc.o_a;
        let mut end = ids.len();
        while end >= 4 && behind(ids[end - 4]) {
            end -= 4;
        }
        while end > 0 && behind(ids[end - 1]) {
            end -= 1;
        }
        &ids[..end]
    }

    /// Tests a cell's list (sorted by the low end of each triangle's extent along the
    /// family axis) exactly. A ray up the axis goes through it in order and stops at the
    /// first candidate whose extent begins beyond the best hit; a ray down the axis goes
    /// through it backwards, from the first candidate not wholly behind its origin
    /// ([`IntersectionField::ids_not_behind`]). `any` stops at the first hit; triangles
    /// `skip` names are left out.
    #[inline(always)]
    fn cell_search<I: CellId>(
        &self,
        loc: &Loc,
        ids: &[I],
        s: &mut Best,
        any: bool,
        skip: impl Fn(u32) -> bool,
    ) {
        let ext = &self.extent[loc.fam];
        let visit = |tri: u32, s: &mut Best| -> bool {
            let [lo, hi] = ext[tri as usize];
            let (near, far) = if loc.ascending { (lo, hi) } else { (hi, lo) };
            if (far - loc.o_a) * loc.inv_da < 0.0
                || (near - loc.o_a) * loc.inv_da > s.best_t
                || skip(tri)
            {
                return false;
            }
            let c = crossing(&self.tris[tri as usize], s.o, s.d);
            if c.t > 0.0 && c.t <= s.best_t && c.u >= 0.0 && c.v >= 0.0 && c.u + c.v <= 1.0 {
                s.best_t = c.t;
                s.best = Some(tri);
                return any;
            }
            false
        };
        if loc.ascending {
            for tri in ids.iter().map(|t| t.get()) {
                let near = ext[tri as usize][0];
                if (near - loc.o_a) * loc.inv_da > s.best_t {
                    return;
                }
                if visit(tri, s) {
                    return;
                }
            }
        } else {
            for tri in self.ids_not_behind(loc, ids).iter().rev().map(|t| t.get()) {
                if visit(tri, s) {
                    return;
                }
            }
        }
    }

    /// [`IntersectionField::cell_search`] four candidates at a time (SSE lanes of
    /// `glam::Vec4`): the same Möller–Trumbore arithmetic, branch-free within a group of
    /// four, up the axis stopping at the first group whose nearest extent lies beyond the
    /// best hit; `any` stops after the first group with a hit (occlusion). The closest lane
    /// wins (the last one visited on a tie in `t`, as in the scalar search; a short group
    /// repeats that one). Same arithmetic in the same order as `crossing`, so the same `t`
    /// bit for bit. (Up the axis, dropping each candidate wholly behind the origin before
    /// it takes a lane was measured: no gain in the bunny room, 1.0–1.25× slower on the
    /// Cornell box; not kept. Down the axis those form a suffix of the list, which
    /// [`IntersectionField::ids_not_behind`] cuts off at no cost per candidate. Nor were
    /// lists sorted by the far end, whose prefix behind the origin is skipped: in the
    /// bunny room at res 32 the search scans 20.4 of a cell's 21.7 candidates, 9.9 of them
    /// wholly behind the origin, yet skipping them ran at the same speed, one thread,
    /// 3.6–4.3 against 3.9–4.3 Mrays/s: the triangle tests are not what bounds the query.)
    #[inline(always)]
    fn cell_search4<I: CellId>(&self, loc: &Loc, ids: &[I], s: &mut Best, any: bool) {
        let ext = &self.extent[loc.fam];
        if loc.ascending {
            for group in ids.chunks(4) {
                let first = group[0].get();
                if (ext[first as usize][0] - loc.o_a) * loc.inv_da > s.best_t {
                    return;
                }
                // A short group repeats its last candidate, so that a tie in `t` goes to the
                // same triangle as in the scalar search (the last one visited).
                let last = group[group.len() - 1].get();
                let id = |q: usize| group.get(q).map_or(last, |t| t.get());
                self.test4([id(0), id(1), id(2), id(3)], s);
                if any && s.best.is_some() {
                    return;
                }
            }
        } else {
            for group in self.ids_not_behind(loc, ids).rchunks(4) {
                // Lanes take the group backwards; a short one repeats `group[0]`, the last
                // visited (see above).
                let last = group[0].get();
                let id = |q: usize| {
                    group
                        .len()
                        .checked_sub(q + 1)
                        .map_or(last, |x| group[x].get())
                };
                self.test4([id(0), id(1), id(2), id(3)], s);
                if any && s.best.is_some() {
                    return;
                }
            }
        }
    }

    /// [`IntersectionField::cell_search`] of a list of either id width.
    #[inline(always)]
    fn search_list(
        &self,
        loc: &Loc,
        ids: CellIds,
        s: &mut Best,
        any: bool,
        skip: impl Fn(u32) -> bool,
    ) {
        match ids {
            CellIds::Narrow(ids) => self.cell_search(loc, ids, s, any, skip),
            CellIds::Wide(ids) => self.cell_search(loc, ids, s, any, skip),
        }
    }

    /// [`IntersectionField::cell_search4`] of a list of either id width.
    #[inline(always)]
    fn search_list4(&self, loc: &Loc, ids: CellIds, s: &mut Best, any: bool) {
        match ids {
            CellIds::Narrow(ids) => self.cell_search4(loc, ids, s, any),
            CellIds::Wide(ids) => self.cell_search4(loc, ids, s, any),
        }
    }

    /// Möller–Trumbore of one ray against four triangles on SSE lanes, updating `s`.
    #[inline(always)]
    fn test4(&self, ids4: [u32; 4], s: &mut Best) {
        use glam::{Mat4, Vec4};
        let sp = |x: f32| Vec4::splat(x);
        let (ox, oy, oz) = (sp(s.o.x), sp(s.o.y), sp(s.o.z));
        let (dx, dy, dz) = (sp(s.d.x), sp(s.d.y), sp(s.d.z));
        let t4 = ids4.map(|i| &self.tris[i as usize]);
        let rows = |f: fn(&TriangleEdges) -> Vec3A| {
            Mat4::from_cols(
                f(t4[0]).extend(0.0),
                f(t4[1]).extend(0.0),
                f(t4[2]).extend(0.0),
                f(t4[3]).extend(0.0),
            )
            .transpose()
        };
        let p0 = rows(|t| t.p0);
        let e1 = rows(|t| t.e1);
        let e2 = rows(|t| t.e2);
        let (e1x, e1y, e1z) = (e1.x_axis, e1.y_axis, e1.z_axis);
        let (e2x, e2y, e2z) = (e2.x_axis, e2.y_axis, e2.z_axis);
        // pvec = d × e2, det = e1 · pvec, s = o − p0, qvec = s × e1.
        let px = dy * e2z - dz * e2y;
        let py = dz * e2x - dx * e2z;
        let pz = dx * e2y - dy * e2x;
        let det = e1x * px + e1y * py + e1z * pz;
        let inv = Vec4::ONE / det;
        let (sx, sy, sz) = (ox - p0.x_axis, oy - p0.y_axis, oz - p0.z_axis);
        let qx = sy * e1z - sz * e1y;
        let qy = sz * e1x - sx * e1z;
        let qz = sx * e1y - sy * e1x;
        let t = (e2x * qx + e2y * qy + e2z * qz) * inv;
        let u = (sx * px + sy * py + sz * pz) * inv;
        let v = (dx * qx + dy * qy + dz * qz) * inv;
        let hit = t.cmpgt(Vec4::ZERO)
            & t.cmple(sp(s.best_t))
            & u.cmpge(Vec4::ZERO)
            & v.cmpge(Vec4::ZERO)
            & (u + v).cmple(Vec4::ONE);
        let mask = hit.bitmask();
        if mask != 0 {
            let ts = t.to_array();
            for q in 0..4 {
                if mask & (1 << q) != 0 && ts[q] <= s.best_t {
                    s.best_t = ts[q];
                    s.best = Some(ids4[q]);
                }
            }
        }
    }

    /// The [`Refine::Cells`] first hit among the triangles `skip` does not name (exact, as
    /// the cell lists are conservative), or `None` when the ray's cell is dense.
    pub(crate) fn cells_first_hit_skipping(
        &self,
        ray: &Ray,
        t_max: f32,
        skip: impl Fn(u32) -> bool,
    ) -> Option<Option<FieldHit>> {
        let Some(loc) = self.locate(ray.origin, ray.dir) else {
            return Some(None);
        };
        let ids = self.cell_list(&loc)?;
        let mut s = Best::new(Vec3A::from(ray.origin), Vec3A::from(ray.dir), t_max);
        self.search_list(&loc, ids, &mut s, false, skip);
        Some(s.hit())
    }

    /// The work of a [`Refine::Cells`] first-hit query: `(listed, tested)`, the length of
    /// the ray's cell list and how many of its triangles were tested exactly; `None` for a
    /// dense cell or a ray the field cannot locate (for the benches).
    pub fn cell_work(&self, ray: &Ray, t_max: f32) -> Option<(usize, usize)> {
        let loc = self.locate(ray.origin, ray.dir)?;
        let ids = self.cell_list(&loc)?;
        let mut s = Best::new(Vec3A::from(ray.origin), Vec3A::from(ray.dir), t_max);
        let tested = std::cell::Cell::new(0usize);
        self.search_list(&loc, ids, &mut s, false, |_| {
            tested.set(tested.get() + 1);
            false
        });
        Some((ids.len(), tested.get()))
    }

    /// How a first-hit query with `refine` is answered: by the field alone, by the corner
    /// search (a dense cell of [`Refine::Cells`]), or by the exact fallback, for the
    /// benches' shares. [`Route::Field`] for a ray the field cannot locate.
    pub fn route(&self, ray: &Ray, t_max: f32, refine: Refine) -> Route {
        let Some(loc) = self.locate(ray.origin, ray.dir) else {
            return Route::Field;
        };
        match refine {
            Refine::None | Refine::Nearest => Route::Field,
            Refine::Cells if self.cell_list(&loc).is_some() => Route::Field,
            Refine::Cells => Route::Fallback,
            Refine::Corners => {
                if self.corners_doubtful(&loc, ray, t_max) {
                    Route::Fallback
                } else {
                    Route::Field
                }
            }
        }
    }

    /// Whether the corner search leaves the ray in doubt (then the exact fallback answers).
    fn corners_doubtful(&self, loc: &Loc, ray: &Ray, t_max: f32) -> bool {
        let mut runs = Runs::<16>::new();
        self.gather::<1, 16>(loc, &mut runs);
        let mut s = Search::new(Vec3A::from(ray.origin), Vec3A::from(ray.dir), t_max);
        self.search(loc, &runs, &mut s, false);
        s.best.is_none() && s.plausible
    }

    /// The `[start, end)` ids of the run holding line `k` of global page `p`: O(1).
    #[inline(always)]
    fn run_of(&self, page: usize, k: u32) -> (u32, u32) {
        let w = self.words[page * self.words_per_page + (k >> 6) as usize];
        let below = (w.bits << (63 - (k & 63))).count_ones();
        let r = (w.rank + below) as usize - 1;
        (self.run_start[r], self.run_start[r + 1])
    }

    /// The ordered triangle sequence of line `l` (ascending T), decoded in O(1).
    #[inline]
    pub fn line(&self, l: &LineCoord) -> &[u32] {
        let (s, e) = self.run_of(self.space.page_of(l) as usize, l.k);
        &self.ids[s as usize..e as usize]
    }

    /// The f32 locate (see the module docs); `None` for a zero or non-finite ray.
    #[inline(always)]
    fn locate(&self, o: Vec3, d: Vec3) -> Option<Loc> {
        let ad = d.abs();
        let a = if ad.x >= ad.y && ad.x >= ad.z {
            0
        } else if ad.y >= ad.z {
            1
        } else {
            2
        };
        let f = &self.fams[a];
        let [_, u, v] = f.axes;
        let inv = 1.0 / d[a];
        if !(inv.is_finite() && o.is_finite() && d.is_finite()) {
            return None;
        }
        let t0 = (f.plane[0] - o[a]) * inv;
        let t1 = (f.plane[1] - o[a]) * inv;
        let g = [
            (o[u] + t0 * d[u] - f.c0[0]) * f.inv_h,
            (o[v] + t0 * d[v] - f.c0[1]) * f.inv_h,
            (o[u] + t1 * d[u] - f.c0[0]) * f.inv_h,
            (o[v] + t1 * d[v] - f.c0[1]) * f.inv_h,
        ];
        Some(Loc {
            fam: a,
            g,
            ascending: d[a] > 0.0,
            o_a: o[a],
            inv_da: inv,
        })
    }

    /// Global page of `(i, j, m)` in family `f`.
    #[inline(always)]
    fn page(f: &Family, i: u32, j: u32, m: u32) -> usize {
        f.page_base + ((j as usize * f.n[0] as usize + i as usize) * f.n[1] as usize) + m as usize
    }

    /// The nearest line's run.
    #[inline(always)]
    fn nearest_run(&self, loc: &Loc) -> (u32, u32) {
        let f = &self.fams[loc.fam];
        // `as u32` saturates a negative value to 0 and truncates (floors) a positive one: the
        // rounding and clamping of `(x + 0.5).floor().max(0.0)` without a libm `floorf` call.
        let r = |x: f32, n: u32| ((x + 0.5) as u32).min(n - 1);
        let (i, j) = (r(loc.g[0], f.n[0]), r(loc.g[1], f.n[1]));
        let (k, m) = (r(loc.g[2], f.n[0]), r(loc.g[3], f.n[1]));
        self.run_of(Self::page(f, i, j, m), k)
    }

    /// Calls `visit(page, k)` for each of the `(2R)⁴` lines around the ray (`R = 1`: the
    /// cell's 16 corners; the window moved inside the grid at its borders), the nearest
    /// corner first.
    #[inline(always)]
    fn window<const R: u32>(&self, loc: &Loc, mut visit: impl FnMut(usize, u32)) {
        let f = &self.fams[loc.fam];
        let w = 2 * R;
        // Lowest sample of the window along each coordinate, and the nearest as an offset.
        let base = |x: f32, n: u32| -> (u32, u32) {
            let lo = x.floor() - (R as f32 - 1.0);
            let b = lo.clamp(0.0, n.saturating_sub(w) as f32) as u32;
            let near = ((x + 0.5).floor() - b as f32).clamp(0.0, (w - 1) as f32) as u32;
            (b, near)
        };
        let (bi, ni) = base(loc.g[0], f.n[0]);
        let (bj, nj) = base(loc.g[1], f.n[1]);
        let (bk, nk) = base(loc.g[2], f.n[0]);
        let (bm, nm) = base(loc.g[3], f.n[1]);
        let at = |b: u32, near: u32, o: u32, n: u32| (b + (near + o) % w).min(n - 1);
        for om in 0..w {
            let m = at(bm, nm, om, f.n[1]);
            for oj in 0..w {
                let j = at(bj, nj, oj, f.n[1]);
                for oi in 0..w {
                    let i = at(bi, ni, oi, f.n[0]);
                    let page = Self::page(f, i, j, m);
                    for ok in 0..w {
                        visit(page, at(bk, nk, ok, f.n[0]));
                    }
                }
            }
        }
    }

    /// The distinct runs of the `(2R)⁴` lines around the ray.
    #[inline(always)]
    fn gather<const R: u32, const N: usize>(&self, loc: &Loc, out: &mut Runs<N>) {
        let mut last = usize::MAX;
        self.window::<R>(loc, |page, k| {
            if page != last {
                out.page();
                last = page;
            }
            out.push(self.run_of(page, k));
        });
    }

    /// Bits of a line mask over every line of the field (see [`IntersectionField::mask_bit`]).
    pub(crate) fn mask_words(&self) -> usize {
        self.words.len()
    }

    /// Word and bit of line `(page, k)` in a line mask: the page-word layout of the run
    /// bitmaps, so a mask costs one bit per line.
    #[inline(always)]
    pub(crate) fn mask_bit(&self, page: usize, k: u32) -> (usize, u64) {
        (
            page * self.words_per_page + (k >> 6) as usize,
            1 << (k & 63),
        )
    }

    /// Whether any of the 16 corner lines around the ray (every line a refined first-hit
    /// query reads; the mesh walk and the exact fallback read none) is set in `mask`.
    /// `false` for a ray the field cannot locate.
    pub(crate) fn window_touches(&self, ray: &Ray, mask: &[u64]) -> bool {
        let Some(loc) = self.locate(ray.origin, ray.dir) else {
            return false;
        };
        let mut hit = false;
        let mut visit = |page: usize, k: u32| {
            let (w, b) = self.mask_bit(page, k);
            hit |= mask[w] & b != 0;
        };
        self.window::<1>(&loc, &mut visit);
        hit
    }

    /// Tests the candidates of `runs` (see the module docs); `any` stops at the first hit.
    /// A plain loop over each run's ids in the ray's direction (the per-id work inlined:
    /// a closure per id was a call, 40 % of a query's time under perf).
    #[inline(always)]
    fn search<const N: usize>(&self, loc: &Loc, runs: &Runs<N>, s: &mut Search, any: bool) {
        let ext = &self.extent[loc.fam];
        for &(a, b) in &runs.r[..runs.n] {
            let (a, b) = (a as usize, b as usize);
            let n = b - a;
            for q in 0..n {
                let tri = self.ids[if loc.ascending { a + q } else { b - 1 - q }];
                if self.visit(ext, loc, tri, s) && any {
                    return;
                }
            }
        }
    }

    /// One candidate of [`IntersectionField::search`]: skipped when its extent along the
    /// family axis lies behind the origin or beyond the best hit, else tested once (and
    /// walked from); returns whether it (or its walk) hit.
    #[inline(always)]
    fn visit(&self, ext: &[[f32; 2]], loc: &Loc, tri: u32, s: &mut Search) -> bool {
        let [lo, hi] = ext[tri as usize];
        let (ta, tb) = ((lo - loc.o_a) * loc.inv_da, (hi - loc.o_a) * loc.inv_da);
        let (tn, tf) = if loc.ascending { (ta, tb) } else { (tb, ta) };
        if tf < 0.0 || tn > s.best_t {
            return false;
        }
        s.plausible = true;
        if !s.tested.insert(tri) {
            return false;
        }
        self.test_and_walk(tri, s)
    }

    /// Tests candidate `tri` exactly; on a miss whose plane crossing lies in `(0, best_t)`,
    /// walks across the edge the crossing lies beyond, to the neighbour there, and tests
    /// that, for at most [`WALK_STEPS`] steps (see the module docs). Returns whether a hit
    /// was found (then `s.best` holds it).
    #[inline(always)]
    fn test_and_walk(&self, tri: u32, s: &mut Search) -> bool {
        let mut cur = tri;
        for step in 0..=WALK_STEPS {
            let c = crossing(&self.tris[cur as usize], s.o, s.d);
            if !(c.t > 0.0 && c.t <= s.best_t && c.t.is_finite()) {
                return false;
            }
            let w = [1.0 - c.u - c.v, c.u, c.v];
            if w[0] >= 0.0 && w[1] >= 0.0 && w[2] >= 0.0 {
                s.best_t = c.t;
                s.best = Some(cur);
                return true;
            }
            if step == WALK_STEPS {
                return false;
            }
            // The edge opposite the most negative barycentric faces the crossing point.
            let e = if w[0] <= w[1] && w[0] <= w[2] {
                0
            } else if w[1] <= w[2] {
                1
            } else {
                2
            };
            let nb = self.adj[cur as usize][e];
            if nb == NO_NEIGHBOUR || !s.tested.insert(nb) {
                return false;
            }
            cur = nb;
        }
        false
    }

    /// The ray parameter where the ray meets triangle `tri`'s plane (no inside test).
    #[inline]
    fn plane_t(&self, tri: u32, o: Vec3A, d: Vec3A) -> f32 {
        let t = &self.tris[tri as usize];
        let n = t.e1.cross(t.e2);
        n.dot(t.p0 - o) / n.dot(d)
    }

    /// The closest hit at `0 < t ≤ t_max` along `ray`, by the field with refinement `refine`.
    pub fn first_hit(&self, ray: &Ray, t_max: f32, refine: Refine) -> Option<FieldHit> {
        let loc = self.locate(ray.origin, ray.dir)?;
        let (o, d) = (Vec3A::from(ray.origin), Vec3A::from(ray.dir));
        match refine {
            Refine::None => self.table_hit(&loc, o, d, t_max),
            Refine::Nearest => {
                // Exact tests; when no candidate is hit exactly (the ray passes beside the
                // line's triangle, e.g. onto its coplanar neighbour), the table's answer.
                let mut runs = Runs::<1>::new();
                runs.push(self.nearest_run(&loc));
                let mut s = Search::new(o, d, t_max);
                self.search(&loc, &runs, &mut s, false);
                s.hit().or_else(|| self.table_hit(&loc, o, d, t_max))
            }
            Refine::Cells => {
                if let Some(ids) = self.cell_list(&loc) {
                    let mut s = Best::new(o, d, t_max);
                    self.search_list4(&loc, ids, &mut s, false);
                    s.hit()
                } else {
                    self.exact_hit(ray, t_max)
                }
            }
            Refine::Corners => self.corners_hit(&loc, ray, t_max),
        }
    }

    /// The corner search, with the exact fallback when it is in doubt.
    fn corners_hit(&self, loc: &Loc, ray: &Ray, t_max: f32) -> Option<FieldHit> {
        let (o, d) = (Vec3A::from(ray.origin), Vec3A::from(ray.dir));
        let mut runs = Runs::<16>::new();
        self.gather::<1, 16>(loc, &mut runs);
        let mut s = Search::new(o, d, t_max);
        self.search(loc, &runs, &mut s, false);
        if s.best.is_none() && s.plausible {
            return self.exact_hit(ray, t_max);
        }
        s.hit()
    }

    /// The exact first hit by ray casting (the fallback of a dense cell or of a doubtful
    /// corner search).
    fn exact_hit(&self, ray: &Ray, t_max: f32) -> Option<FieldHit> {
        self.exact
            .as_ref()?
            .intersect(ray, t_max)
            .map(|h| FieldHit {
                triangle: h.prim_idx,
                t: h.t,
            })
    }

    /// The index of the ray's nearest line in the page-major storage order (`page · 2¹⁶ +
    /// k`; `u64::MAX` for a ray the field cannot locate): rays sorted by it read
    /// neighbouring pages, runs and ids, so a batch in that order runs from cache.
    pub fn line_key(&self, ray: &Ray) -> u64 {
        let Some(loc) = self.locate(ray.origin, ray.dir) else {
            return u64::MAX;
        };
        let f = &self.fams[loc.fam];
        // `as u32` saturates a negative value to 0 and truncates (floors) a positive one: the
        // rounding and clamping of `(x + 0.5).floor().max(0.0)` without a libm `floorf` call.
        let r = |x: f32, n: u32| ((x + 0.5) as u32).min(n - 1);
        let (i, j) = (r(loc.g[0], f.n[0]), r(loc.g[1], f.n[1]));
        let (k, m) = (r(loc.g[2], f.n[0]), r(loc.g[3], f.n[1]));
        ((Self::page(f, i, j, m) as u64) << 16) | u64::from(k)
    }

    /// Whether a first-hit query with [`Refine::Corners`] is answered by the exact fallback
    /// (no corner candidate hit although one's bound overlapped `(0, t_max]`), for the
    /// benches' fallback rates. `false` for a ray the field cannot locate.
    pub fn falls_back(&self, ray: &Ray, t_max: f32) -> bool {
        self.route(ray, t_max, Refine::Corners) == Route::Fallback
    }

    fn table_hit(&self, loc: &Loc, o: Vec3A, d: Vec3A, t_max: f32) -> Option<FieldHit> {
        let (a, b) = self.nearest_run(loc);
        let ids = &self.ids[a as usize..b as usize];
        let first = |tri: &u32| {
            let t = self.plane_t(*tri, o, d);
            (t > 0.0 && t <= t_max).then_some(FieldHit { triangle: *tri, t })
        };
        if loc.ascending {
            ids.iter().find_map(first)
        } else {
            ids.iter().rev().find_map(first)
        }
    }

    /// [`IntersectionField::first_hit`] for each ray, in parallel over chunks of rays (the
    /// current rayon pool); `out[i]` answers `rays[i]`. Panics if the lengths differ.
    ///
    /// (Answering a large batch in the order of the rays' cells, radix-sorted by cell-table
    /// index, was measured and not kept: rays sorted beforehand ran 1.33× faster in the
    /// bunny room and 1.29× on the Cornell box, but with the sort, the gather and the
    /// scatter inside the call the room ran at the same speed and the box at res 48 25 %
    /// slower, one thread.)
    pub fn first_hit_batch(
        &self,
        rays: &[Ray],
        t_max: f32,
        refine: Refine,
        out: &mut [Option<FieldHit>],
    ) {
        assert_eq!(rays.len(), out.len(), "first_hit_batch: lengths differ");
        out.par_chunks_mut(BATCH_CHUNK)
            .zip(rays.par_chunks(BATCH_CHUNK))
            .for_each(|(o, r)| {
                if refine == Refine::Cells {
                    self.first_hit_cells_grouped(r, t_max, o);
                } else {
                    for (h, ray) in o.iter_mut().zip(r) {
                        *h = self.first_hit(ray, t_max, refine);
                    }
                }
            });
    }

    /// [`Refine::Cells`] first hits of `rays` in groups of [`GROUP`], in stages so that
    /// the group's cache misses overlap instead of queueing behind each search: every ray
    /// of the group is located and its cell-table entry prefetched; then every entry is
    /// read and the start of its list prefetched; then the lists are searched. (A deeper
    /// pipeline, group `g` searched while group `g + 1`'s entries are read and group
    /// `g + 2` located, ran slower: in the bunny room at res 32, one thread, 3.3–3.6
    /// against 4.0–4.3 Mrays/s.)
    fn first_hit_cells_grouped(&self, rays: &[Ray], t_max: f32, out: &mut [Option<FieldHit>]) {
        for (rs, os) in rays.chunks(GROUP).zip(out.chunks_mut(GROUP)) {
            let mut locs: [Option<Loc>; GROUP] = [None; GROUP];
            let mut slots = [CellSlot::Empty; GROUP];
            for (q, ray) in rs.iter().enumerate() {
                locs[q] = self.locate(ray.origin, ray.dir);
                if let Some(loc) = &locs[q] {
                    slots[q] = self.cell_slot(loc);
                    if let CellSlot::At(at) = slots[q] {
                        self.prefetch_slot(at);
                    }
                }
            }
            for slot in &mut slots[..rs.len()] {
                if let CellSlot::At(at) = *slot {
                    *slot = match self.slot_list(at) {
                        Some(list) => {
                            self.prefetch_list(list);
                            CellSlot::List(list)
                        }
                        None => CellSlot::Unlisted,
                    };
                }
            }
            for (q, (ray, h)) in rs.iter().zip(os.iter_mut()).enumerate() {
                let Some(loc) = &locs[q] else {
                    *h = None;
                    continue;
                };
                let ids = match slots[q] {
                    CellSlot::Unlisted => {
                        *h = self.exact_hit(ray, t_max);
                        continue;
                    }
                    CellSlot::List(list) => self.list_ids(list),
                    CellSlot::Empty => CellIds::Wide(&[]),
                    CellSlot::At(_) => unreachable!("every cell entry is read in stage two"),
                };
                let mut s = Best::new(Vec3A::from(ray.origin), Vec3A::from(ray.dir), t_max);
                self.search_list4(loc, ids, &mut s, false);
                *h = s.hit();
            }
        }
    }

    /// The first stages of a [`Refine::Cells`] query alone, for the query bench to show
    /// where the time goes: [`QueryStage::Locate`] writes each ray's family (`u32::MAX`
    /// for a ray the field cannot locate), [`QueryStage::CellList`] also looks up the cell
    /// and writes its list's length (`u32::MAX` for a dense cell or none). Same parallel
    /// chunks as [`IntersectionField::first_hit_batch`]. Panics if the lengths differ.
    #[doc(hidden)]
    pub fn stage_batch(&self, rays: &[Ray], stage: QueryStage, out: &mut [u32]) {
        assert_eq!(rays.len(), out.len(), "stage_batch: lengths differ");
        out.par_chunks_mut(BATCH_CHUNK)
            .zip(rays.par_chunks(BATCH_CHUNK))
            .for_each(|(o, r)| {
                for (ray, x) in r.iter().zip(o.iter_mut()) {
                    *x = match (stage, self.locate(ray.origin, ray.dir)) {
                        (_, None) => u32::MAX,
                        (QueryStage::Locate, Some(l)) => l.fam as u32,
                        (QueryStage::CellList, Some(l)) => {
                            self.cell_list(&l).map_or(u32::MAX, |ids| ids.len() as u32)
                        }
                    };
                }
            });
    }

    /// Whether anything is hit at `0 < t ≤ t_max`, refined with `refine` (for
    /// [`Refine::None`]: whether the nearest line has a triangle between).
    pub fn occluded_with(&self, ray: &Ray, t_max: f32, refine: Refine) -> bool {
        let Some(loc) = self.locate(ray.origin, ray.dir) else {
            return false;
        };
        let (o, d) = (Vec3A::from(ray.origin), Vec3A::from(ray.dir));
        match refine {
            Refine::None => {
                let (a, b) = self.nearest_run(&loc);
                self.ids[a as usize..b as usize].iter().any(|&tri| {
                    let t = self.plane_t(tri, o, d);
                    t > 0.0 && t <= t_max
                })
            }
            Refine::Nearest => {
                let mut runs = Runs::<1>::new();
                runs.push(self.nearest_run(&loc));
                let mut s = Search::new(o, d, t_max);
                self.search(&loc, &runs, &mut s, true);
                s.best.is_some()
            }
            Refine::Cells => match (self.cell_list(&loc), &self.exact) {
                (Some(ids), _) => {
                    let mut s = Best::new(o, d, t_max);
                    self.search_list4(&loc, ids, &mut s, true);
                    s.best.is_some()
                }
                (None, Some(bvh)) => bvh.occluded(ray, t_max),
                (None, None) => false,
            },
            Refine::Corners => {
                let mut runs = Runs::<16>::new();
                self.gather::<1, 16>(&loc, &mut runs);
                let mut s = Search::new(o, d, t_max);
                self.search(&loc, &runs, &mut s, true);
                s.best.is_some()
            }
        }
    }

    /// Whether the points `x` and `y` see each other: nothing on the open segment between
    /// them, shortened by `eps` (world units) at both ends to step off their surfaces.
    pub fn visible(&self, x: Vec3, y: Vec3, eps: f32) -> bool {
        let d = y - x;
        let len = d.length();
        if len <= 2.0 * eps || !len.is_finite() {
            return true;
        }
        let dir = d / len;
        !self.occluded_with(
            &Ray::new(x + dir * eps, dir),
            len - 2.0 * eps,
            self.occluder_refine,
        )
    }

    /// Every hit at `t > 0` along `ray`, sorted by `t`: the cell's corner lines' triangles
    /// tested exactly (each once).
    pub fn all_hits(&self, ray: &Ray) -> Vec<FieldHit> {
        let Some(loc) = self.locate(ray.origin, ray.dir) else {
            return Vec::new();
        };
        let (o, d) = (Vec3A::from(ray.origin), Vec3A::from(ray.dir));
        let mut runs = Runs::<16>::new();
        self.gather::<1, 16>(&loc, &mut runs);
        let mut tris: Vec<u32> = runs.r[..runs.n]
            .iter()
            .flat_map(|&(a, b)| self.ids[a as usize..b as usize].iter().copied())
            .collect();
        tris.sort_unstable();
        tris.dedup();
        let mut hits: Vec<FieldHit> = tris
            .into_iter()
            .filter_map(|tri| {
                self.tris[tri as usize]
                    .intersect(o, d, f32::INFINITY)
                    .map(|h| FieldHit {
                        triangle: tri,
                        t: h.t,
                    })
            })
            .collect();
        hits.sort_by(|a, b| a.t.total_cmp(&b.t).then(a.triangle.cmp(&b.triangle)));
        // Möller–Trumbore accepts closed barycentrics: a ray through a shared edge hits
        // both triangles at the same t. Keep the first (lowest index) of such a pair.
        hits.dedup_by(|b, a| (b.t - a.t).abs() <= TOL_SAME_T * (1.0 + a.t.abs()));
        hits
    }
}

/// The search state of a [`Refine::Cells`] query: the ray and its closest hit so far.
struct Best {
    o: Vec3A,
    d: Vec3A,
    best_t: f32,
    best: Option<u32>,
}

impl Best {
    #[inline(always)]
    fn new(o: Vec3A, d: Vec3A, t_max: f32) -> Self {
        Best {
            o,
            d,
            best_t: t_max,
            best: None,
        }
    }

    #[inline(always)]
    fn hit(&self) -> Option<FieldHit> {
        self.best.map(|triangle| FieldHit {
            triangle,
            t: self.best_t,
        })
    }
}

impl Search {
    #[inline(always)]
    fn new(o: Vec3A, d: Vec3A, t_max: f32) -> Self {
        Search {
            o,
            d,
            best_t: t_max,
            best: None,
            plausible: false,
            tested: CandidateSet::default(),
        }
    }

    #[inline(always)]
    fn hit(&self) -> Option<FieldHit> {
        self.best.map(|triangle| FieldHit {
            triangle,
            t: self.best_t,
        })
    }
}

impl Occluder for IntersectionField {
    fn occluded(&self, ray: &Ray, t_max: f32) -> bool {
        self.occluded_with(ray, t_max, self.occluder_refine)
    }

    fn occluded_batch(&self, rays: &[Ray], t_max: f32, out: &mut [bool]) {
        assert_eq!(rays.len(), out.len(), "occluded_batch: lengths differ");
        out.par_chunks_mut(BATCH_CHUNK)
            .zip(rays.par_chunks(BATCH_CHUNK))
            .for_each(|(o, r)| {
                for (h, ray) in o.iter_mut().zip(r) {
                    *h = self.occluded(ray, t_max);
                }
            });
    }
}

/// Triangles already tested in one query: a small inline set (linear search behind a
/// 64-bit filter of `id mod 64`, so that most new ids skip the search), which stops
/// deduplicating (and lets duplicates be retested, still correct) once full.
struct CandidateSet {
    n: usize,
    filter: u64,
    ids: [u32; 32],
}

impl Default for CandidateSet {
    #[inline(always)]
    fn default() -> Self {
        CandidateSet {
            n: 0,
            filter: 0,
            ids: [0; 32],
        }
    }
}

impl CandidateSet {
    /// Whether `id` is new (then it is recorded); `true` once the set is full.
    #[inline(always)]
    fn insert(&mut self, id: u32) -> bool {
        let bit = 1u64 << (id & 63);
        if self.filter & bit != 0 && self.ids[..self.n].contains(&id) {
            return false;
        }
        if self.n < self.ids.len() {
            self.ids[self.n] = id;
            self.n += 1;
            self.filter |= bit;
        }
        true
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::scan::Crossing;
    use crate::space::Slab;
    use crate::store::encode_slice;

    /// A small LCG: uniform f32 in [0, 1), reproducible from `seed`.
    fn uniform_f32s(mut rng: u64) -> impl FnMut() -> f32 {
        move || {
            rng = rng
                .wrapping_mul(6364136223846793005)
                .wrapping_add(1442695040888963407);
            (rng >> 40) as f32 / (1u64 << 24) as f32
        }
    }

    /// The conservative cells are exact: on a soup of random triangles (sizes from a tenth
    /// of a cell to several cells, so that many triangles fall between the sampled lines),
    /// every ray answered by a cell gets exactly the closest hit of the same f32 test run
    /// over all triangles (same triangle, same t), rays starting inside and outside the box,
    /// at several resolutions, and occlusion agrees too.
    #[test]
    fn cells_equal_brute_force_on_a_triangle_soup() {
        let mut next = uniform_f32s(987);
        let mut p = Vec::new();
        let mut t = Vec::new();
        for q in 0..48u32 {
            let c = Vec3::new(next(), next(), next()) * 2.0 - 1.0;
            let size = [0.01, 0.1, 0.5, 1.5][q as usize % 4];
            for _ in 0..3 {
                p.push(c + (Vec3::new(next(), next(), next()) - 0.5) * size);
            }
            t.push([3 * q, 3 * q + 1, 3 * q + 2]);
        }
        for res in [4, 8, 16] {
            let b = crate::bake(
                &p,
                &t,
                &crate::IFieldConfig { res, slices: None },
                &|_, _| {},
            )
            .unwrap();
            let f = IntersectionField::new(&b, &p, &t).unwrap();
            let (mut n_cells, mut n_hits) = (0, 0);
            for q in 0..20_000 {
                let o = Vec3::new(next(), next(), next()) * 3.0 - 1.5;
                // Aimed at a random point of the soup's box.
                let d = Vec3::new(next(), next(), next()) * 2.0 - 1.0 - o;
                if d.length() < 1e-3 {
                    continue;
                }
                let ray = Ray::new(o, d.normalize());
                let t_max = if q % 3 == 0 { 0.5 } else { f32::INFINITY };
                if f.route(&ray, t_max, Refine::Cells) != Route::Field {
                    continue;
                }
                n_cells += 1;
                let (o3, d3) = (Vec3A::from(ray.origin), Vec3A::from(ray.dir));
                let mut truth: Option<FieldHit> = None;
                for (i, tri) in f.tris.iter().enumerate() {
                    let c = crossing(tri, o3, d3);
                    let best = truth.map_or(t_max, |h| h.t);
                    if c.t > 0.0 && c.t <= best && c.u >= 0.0 && c.v >= 0.0 && c.u + c.v <= 1.0 {
                        truth = Some(FieldHit {
                            triangle: i as u32,
                            t: c.t,
                        });
                    }
                }
                let got = f.first_hit(&ray, t_max, Refine::Cells);
                assert_eq!(
                    got.map(|h| h.t),
                    truth.map(|h| h.t),
                    "res {res} ray {ray:?}"
                );
                assert_eq!(
                    f.occluded_with(&ray, t_max, Refine::Cells),
                    truth.is_some(),
                    "res {res} ray {ray:?}"
                );
                n_hits += usize::from(truth.is_some());
            }
            // Most rays are answered by cells, and many of them hit.
            println!("res {res}: {n_cells} rays by cells, {n_hits} hits");
            assert!(
                n_cells > 15_000 && n_hits > 4_000,
                "res {res}: {n_cells} {n_hits}"
            );
        }
    }

    /// A cluster of small triangles dense enough that cells overflow
    /// [`MAX_CELL_CANDIDATES`](crate::MAX_CELL_CANDIDATES): rays in a dense cell are routed
    /// to the exact fallback and get the closest hit of a brute-force test (same hit or
    /// miss, same t up to the BVH's rounding), and the staged, grouped batch query returns
    /// exactly what the one-ray query does for every ray, dense or not. The lists' `u16`
    /// ids widened to `u32` (the layout of a mesh above 2¹⁶ triangles) give the same bits.
    #[test]
    fn dense_cells_fall_back_exactly_and_the_batch_equals_single_queries() {
        let mut next = uniform_f32s(4242);
        let mut p = Vec::new();
        let mut t = Vec::new();
        for q in 0..700u32 {
            let (c, size) = if q < 680 {
                ((Vec3::new(next(), next(), next()) - 0.5) * 0.6, 0.08)
            } else {
                ((Vec3::new(next(), next(), next()) * 2.0 - 1.0), 1.0)
            };
            for _ in 0..3 {
                p.push(c + (Vec3::new(next(), next(), next()) - 0.5) * size);
            }
            t.push([3 * q, 3 * q + 1, 3 * q + 2]);
        }
        let cfg = crate::IFieldConfig {
            res: 4,
            slices: None,
        };
        let b = crate::bake(&p, &t, &cfg, &|_, _| {}).unwrap();
        let f = IntersectionField::new(&b, &p, &t).unwrap();
        assert!(f.cell_stats().n_dense > 0, "{:?}", f.cell_stats());
        let rays: Vec<Ray> = (0..6000)
            .filter_map(|_| {
                let o = Vec3::new(next(), next(), next()) * 3.0 - 1.5;
                let d = (Vec3::new(next(), next(), next()) - 0.5) * 0.8 - o;
                (d.length() > 1e-3).then(|| Ray::new(o, d.normalize()))
            })
            .collect();
        let mut batch = vec![None; rays.len()];
        f.first_hit_batch(&rays, f32::INFINITY, Refine::Cells, &mut batch);
        let mut n_dense = 0;
        for (ray, got) in rays.iter().zip(&batch) {
            let single = f.first_hit(ray, f32::INFINITY, Refine::Cells);
            assert_eq!(got.map(|h| h.t.to_bits()), single.map(|h| h.t.to_bits()));
            if f.route(ray, f32::INFINITY, Refine::Cells) != Route::Fallback {
                continue;
            }
            n_dense += 1;
            let (o3, d3) = (Vec3A::from(ray.origin), Vec3A::from(ray.dir));
            let truth = f
                .tris
                .iter()
                .map(|tri| crossing(tri, o3, d3))
                .filter(|c| c.t > 0.0 && c.u >= 0.0 && c.v >= 0.0 && c.u + c.v <= 1.0)
                .map(|c| c.t)
                .min_by(f32::total_cmp);
            match (single, truth) {
                (Some(h), Some(t)) => assert!((h.t - t).abs() <= 1e-4 * (1.0 + t), "{ray:?}"),
                (None, None) => {}
                _ => panic!("{ray:?}: {single:?} against {truth:?}"),
            }
            assert_eq!(
                f.occluded_with(ray, f32::INFINITY, Refine::Cells),
                truth.is_some()
            );
        }
        assert!(n_dense > 500, "{n_dense} rays in dense cells");
        // The same lists with `u32` ids (a mesh of more than 2¹⁶ triangles) answer with the
        // same bits, batch and single, first hit and occlusion.
        let mut wide = f;
        let ListPool::Narrow(p16) = &wide.cells.pool else {
            panic!("a small mesh's lists have u16 ids");
        };
        let narrow_answers: Vec<_> = rays
            .iter()
            .map(|r| {
                let h = wide.first_hit(r, 0.7, Refine::Cells).map(|h| h.t.to_bits());
                (h, wide.occluded_with(r, 0.7, Refine::Cells))
            })
            .collect();
        wide.cells.pool = ListPool::Wide(p16.iter().map(|&x| u32::from(x)).collect());
        let mut wide_batch = vec![None; rays.len()];
        wide.first_hit_batch(&rays, f32::INFINITY, Refine::Cells, &mut wide_batch);
        for (q, ray) in rays.iter().enumerate() {
            assert_eq!(
                wide_batch[q].map(|h| h.t.to_bits()),
                batch[q].map(|h| h.t.to_bits())
            );
            let h = wide
                .first_hit(ray, 0.7, Refine::Cells)
                .map(|h| h.t.to_bits());
            assert_eq!(
                (h, wide.occluded_with(ray, 0.7, Refine::Cells)),
                narrow_answers[q]
            );
        }
    }

    /// Pages wider than 64 lines use several bitmap words: on a hand-made line space with
    /// 150-line pages and random runs, the O(1) decode equals the bake's linear decoder on
    /// every line.
    #[test]
    fn multi_word_pages_decode_like_the_linear_walk() {
        let slab = |axis: u8, n: [u32; 2]| Slab {
            axis,
            planes: [0, 100],
            lo: [0, 0],
            step: 2,
            n,
        };
        let space = LineSpace {
            origin: glam::DVec3::ZERO,
            quantum: 1.0,
            slabs: [slab(0, [150, 1]), slab(1, [1, 2]), slab(2, [3, 1])],
        };
        let mut b = IFieldBake {
            space,
            res: 150,
            n_triangles: 4,
            first_slice: 0,
            n_slices: space.n_slices(),
            page_runs: Vec::new(),
            runs: Vec::new(),
            ids: Vec::new(),
        };
        let mut rng = 12345u64;
        let mut next = move || {
            rng = rng
                .wrapping_mul(6364136223846793005)
                .wrapping_add(1442695040888963407);
            (rng >> 33) as u32
        };
        for s in 0..space.n_slices() {
            let (f, _, _) = space.slice_coord(s);
            let n = space.slabs[f as usize].n;
            let mut lines = Vec::new();
            let mut cur: Vec<Crossing> = Vec::new();
            for _ in 0..n[0] * n[1] {
                if next() % 5 == 0 {
                    cur = (0..next() % 4)
                        .map(|q| Crossing {
                            triangle: next() % 4,
                            t: f64::from(q),
                            front: true,
                        })
                        .collect();
                }
                lines.push(cur.clone());
            }
            encode_slice(
                &lines,
                n[0] as usize,
                &mut b.page_runs,
                &mut b.runs,
                &mut b.ids,
            )
            .unwrap();
        }
        let p = vec![Vec3::ZERO, Vec3::X, Vec3::Y, Vec3::Z];
        let t = vec![[0, 1, 2], [0, 1, 3], [1, 2, 3], [0, 2, 3]];
        let f = IntersectionField::new(&b, &p, &t).unwrap();
        assert_eq!(f.words_per_page, 3);
        let mut checked = 0;
        for s in &space.slabs {
            for j in 0..s.n[1] {
                for i in 0..s.n[0] {
                    for m in 0..s.n[1] {
                        for k in 0..s.n[0] {
                            let l = LineCoord {
                                family: s.axis,
                                i,
                                j,
                                k,
                                m,
                            };
                            assert_eq!(f.line(&l), &b.line(&l).unwrap()[..], "{l:?}");
                            checked += 1;
                        }
                    }
                }
            }
        }
        assert_eq!(checked as u64, space.n_lines());
    }
}
