//! Queries: a ray is mapped to its nearest line(s) of the line space in constant time, the
//! line's stored triangle sequence is read from its page, and (optionally) refined against
//! the true triangles.
//!
//! Mapping ([`LineSpace::locate`]): the family is the ray's dominant axis; the ray's
//! infinite line meets the family's two planes at continuous grid coordinates `(i, j)` and
//! `(k, m)`; the nearest line rounds each, the cell's corners are the floor and floor + 1 of
//! each (up to 16 lines). The ray's own origin has parameter `T₀`; it runs towards ascending
//! T when its α component is positive.
//!
//! Refinement ([`Refine`]): `None` returns the nearest line's first triangle beyond `T₀` in
//! the ray's direction (the paper's table lookup; `t` is where the ray meets that triangle's
//! plane, the slides' "refine the hit point", without an inside test). `Nearest` tests the
//! nearest line's triangles exactly against the ray (Möller–Trumbore) and keeps the closest
//! hit; `Corners` does the same for the union of the cell's up to 16 corner lines, and when
//! none of them is hit although a candidate's plane lies ahead, for the 256 lines around the
//! ray (a ray near a crease or silhouette that no corner line shares). Whenever
//! the true first triangle is among the candidates the refined answer is exact, because every
//! candidate is tested against the true ray.

use glam::{Vec3, Vec3A};
use prt_accel::Occluder;
use prt_geom::{Ray, TriangleEdges};

use crate::space::{LineCoord, LineSpace};
use crate::store::{IFieldBake, StoreError};

/// Relative t below which two hits are one crossing (an edge shared by two triangles):
/// a few f32 ulps, far below any distance between distinct surfaces of a sane scene.
const TOL_SAME_T: f32 = 1e-6;

/// Neighbourhood radius of the fallback search of [`Refine::Corners`]: `(2·2)⁴ = 256` lines.
const WIDE_RADIUS: u32 = 2;

/// How a query is refined against the true triangles (see the module docs).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Hash)]
pub enum Refine {
    /// The nearest line's next triangle, no exact test.
    None,
    /// Exact tests against the nearest line's triangles.
    Nearest,
    /// Exact tests against the union of the cell's corner lines' triangles.
    #[default]
    Corners,
}

impl Refine {
    /// Every mode.
    pub const ALL: [Refine; 3] = [Refine::None, Refine::Nearest, Refine::Corners];

    /// Lower-case name.
    pub const fn name(self) -> &'static str {
        match self {
            Refine::None => "none",
            Refine::Nearest => "nearest",
            Refine::Corners => "corners",
        }
    }
}

/// A hit found by the field.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct FieldHit {
    /// Triangle index.
    pub triangle: u32,
    /// Ray parameter.
    pub t: f32,
}

/// A whole intersection field, indexed for queries, with the triangles it refines against.
pub struct IntersectionField {
    space: LineSpace,
    /// First run of each page, `n_pages + 1` entries.
    page_first_run: Vec<u32>,
    /// Last line (exclusive `k`) of each run within its page.
    run_k_end: Vec<u16>,
    /// First id of each run, `n_runs + 1` entries.
    run_ids: Vec<u32>,
    ids: Vec<u32>,
    tris: Vec<TriangleEdges>,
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
        for (i, t) in triangles.iter().enumerate() {
            let p = |k: usize| positions.get(t[k] as usize).copied();
            match (p(0), p(1), p(2)) {
                (Some(a), Some(b), Some(c)) => tris.push(TriangleEdges::new(a, b, c)),
                _ => {
                    return Err(StoreError::Inconsistent(format!(
                        "triangle {i} has an index out of range"
                    )));
                }
            }
        }
        let mut page_first_run = Vec::with_capacity(bake.page_runs.len() + 1);
        let mut acc = 0u32;
        for &n in &bake.page_runs {
            page_first_run.push(acc);
            acc += n;
        }
        page_first_run.push(acc);
        let mut run_k_end = Vec::with_capacity(bake.runs.len());
        let mut run_ids = Vec::with_capacity(bake.runs.len() + 1);
        let mut id = 0u32;
        for p in 0..bake.page_runs.len() {
            let mut k = 0u32;
            for w in &bake.runs[page_first_run[p] as usize..page_first_run[p + 1] as usize] {
                k += w >> 16;
                run_k_end.push(k as u16);
                run_ids.push(id);
                id += w & 0xffff;
            }
        }
        run_ids.push(id);
        Ok(IntersectionField {
            space: bake.space,
            page_first_run,
            run_k_end,
            run_ids,
            ids: bake.ids.clone(),
            tris,
            occluder_refine: Refine::Corners,
        })
    }

    /// The line space.
    pub fn space(&self) -> &LineSpace {
        &self.space
    }

    /// Bytes of the query index (page and run tables, ids, triangles).
    pub fn runtime_bytes(&self) -> usize {
        4 * self.page_first_run.len()
            + 2 * self.run_k_end.len()
            + 4 * self.run_ids.len()
            + 4 * self.ids.len()
            + std::mem::size_of::<TriangleEdges>() * self.tris.len()
    }

    /// The ordered triangle sequence of line `l` (ascending T): index table, then the run of
    /// the page that holds `k`.
    #[inline]
    pub fn line(&self, l: &LineCoord) -> &[u32] {
        let p = self.space.page_of(l) as usize;
        let (r0, r1) = (
            self.page_first_run[p] as usize,
            self.page_first_run[p + 1] as usize,
        );
        let k = l.k as u16;
        let mut r = r0;
        while r + 1 < r1 && self.run_k_end[r] <= k {
            r += 1;
        }
        &self.ids[self.run_ids[r] as usize..self.run_ids[r + 1] as usize]
    }

    #[inline(always)]
    fn test(&self, tri: u32, o: Vec3A, d: Vec3A, t_max: f32) -> Option<f32> {
        self.tris[tri as usize].intersect(o, d, t_max).map(|h| h.t)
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
        let loc = self.space.locate(ray.origin, ray.dir)?;
        let (o, d) = (Vec3A::from(ray.origin), Vec3A::from(ray.dir));
        match refine {
            Refine::None => {
                let ids = self.line(&self.space.nearest(&loc));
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
            Refine::Nearest => {
                // Exact tests; when no candidate is hit exactly (the ray passes beside the
                // line's triangle, e.g. onto its coplanar neighbour), the table's answer.
                let ids = self.line(&self.space.nearest(&loc));
                self.closest_of(ids.iter().copied(), o, d, t_max)
                    .or_else(|| self.first_hit(ray, t_max, Refine::None))
            }
            Refine::Corners => {
                let mut lines = Vec::with_capacity(16);
                self.space.corners(&loc, &mut lines);
                let best = self.closest_on_lines(&lines, o, d, t_max);
                if best.is_some() {
                    return best;
                }
                // No candidate is hit, but the table says a surface lies ahead (a plane of a
                // candidate is crossed): the ray passes where no corner line does (near a
                // silhouette or a crease), so widen to the 256 lines around it.
                let ahead = lines.iter().any(|l| {
                    self.line(l).iter().any(|&tri| {
                        let t = self.plane_t(tri, o, d);
                        t > 0.0 && t <= t_max
                    })
                });
                if !ahead {
                    return None;
                }
                self.space.neighbourhood(&loc, WIDE_RADIUS, &mut lines);
                self.closest_on_lines(&lines, o, d, t_max)
            }
        }
    }

    fn closest_on_lines(
        &self,
        lines: &[LineCoord],
        o: Vec3A,
        d: Vec3A,
        t_max: f32,
    ) -> Option<FieldHit> {
        let mut seen = CandidateSet::default();
        let mut best: Option<FieldHit> = None;
        let mut limit = t_max;
        for l in lines {
            for &tri in self.line(l) {
                if !seen.insert(tri) {
                    continue;
                }
                if let Some(t) = self.test(tri, o, d, limit) {
                    limit = t;
                    best = Some(FieldHit { triangle: tri, t });
                }
            }
        }
        best
    }

    fn closest_of(
        &self,
        ids: impl Iterator<Item = u32>,
        o: Vec3A,
        d: Vec3A,
        t_max: f32,
    ) -> Option<FieldHit> {
        let mut best = None;
        let mut limit = t_max;
        for tri in ids {
            if let Some(t) = self.test(tri, o, d, limit) {
                limit = t;
                best = Some(FieldHit { triangle: tri, t });
            }
        }
        best
    }

    /// Whether anything is hit at `0 < t ≤ t_max`, refined with `refine` (for
    /// [`Refine::None`]: whether the nearest line has a triangle between).
    pub fn occluded_with(&self, ray: &Ray, t_max: f32, refine: Refine) -> bool {
        let Some(loc) = self.space.locate(ray.origin, ray.dir) else {
            return false;
        };
        let (o, d) = (Vec3A::from(ray.origin), Vec3A::from(ray.dir));
        match refine {
            Refine::None => self.line(&self.space.nearest(&loc)).iter().any(|&tri| {
                let t = self.plane_t(tri, o, d);
                t > 0.0 && t <= t_max
            }),
            Refine::Nearest => self
                .line(&self.space.nearest(&loc))
                .iter()
                .any(|&tri| self.test(tri, o, d, t_max).is_some()),
            Refine::Corners => {
                let mut lines = Vec::with_capacity(16);
                self.space.corners(&loc, &mut lines);
                let mut seen = CandidateSet::default();
                lines.iter().any(|l| {
                    self.line(l)
                        .iter()
                        .any(|&tri| seen.insert(tri) && self.test(tri, o, d, t_max).is_some())
                })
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
        let Some(loc) = self.space.locate(ray.origin, ray.dir) else {
            return Vec::new();
        };
        let (o, d) = (Vec3A::from(ray.origin), Vec3A::from(ray.dir));
        let mut lines = Vec::with_capacity(16);
        self.space.corners(&loc, &mut lines);
        let mut tris: Vec<u32> = lines.iter().flat_map(|l| self.line(l)).copied().collect();
        tris.sort_unstable();
        tris.dedup();
        let mut hits: Vec<FieldHit> = tris
            .into_iter()
            .filter_map(|tri| {
                self.test(tri, o, d, f32::INFINITY)
                    .map(|t| FieldHit { triangle: tri, t })
            })
            .collect();
        hits.sort_by(|a, b| a.t.total_cmp(&b.t).then(a.triangle.cmp(&b.triangle)));
        // Möller–Trumbore accepts closed barycentrics: a ray through a shared edge hits
        // both triangles at the same t. Keep the first (lowest index) of such a pair.
        hits.dedup_by(|b, a| (b.t - a.t).abs() <= TOL_SAME_T * (1.0 + a.t.abs()));
        hits
    }
}

impl Occluder for IntersectionField {
    fn occluded(&self, ray: &Ray, t_max: f32) -> bool {
        self.occluded_with(ray, t_max, self.occluder_refine)
    }
}

/// Triangles already tested in one query: a small inline set (linear search), which stops
/// deduplicating (and lets duplicates be retested, still correct) once full.
struct CandidateSet {
    n: usize,
    ids: [u32; 64],
}

impl Default for CandidateSet {
    fn default() -> Self {
        CandidateSet { n: 0, ids: [0; 64] }
    }
}

impl CandidateSet {
    /// Whether `id` is new (then it is recorded); `true` once the set is full.
    #[inline(always)]
    fn insert(&mut self, id: u32) -> bool {
        if self.ids[..self.n].contains(&id) {
            return false;
        }
        if self.n < self.ids.len() {
            self.ids[self.n] = id;
            self.n += 1;
        }
        true
    }
}
