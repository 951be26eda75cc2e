//! Dynamic scenes: a global field of the whole scene at rest, local fields of its rigidly
//! moving objects merged by their transforms, invalidation of the global lines an object
//! has left, and an exact fallback for them (the slides' "local/global IF"; the abstract's
//! "by quickly detecting invalid portions").
//!
//! - The global field is baked once from every triangle at rest (objects included).
//! - When object `o` first leaves its rest pose, the global lines that may hold its records
//!   are marked invalid: its rest bounding box, enlarged by a margin, is scan-converted into
//!   every slice with the bake's own exact scan conversion ([`crate::scan::scan_slice`] on
//!   the box's 12 triangles), and every line crossing it gets its bit in a line mask (one
//!   bit per line). A line crossing a triangle inside the box crosses the box's surface, so
//!   the mask is conservative (tested against brute force).
//! - A query whose window (the 16 corner lines it reads; the refinement's mesh walk and
//!   the global field's own exact fallback read none) touches an invalid line falls back to
//!   exact ray casting of the static triangles (a
//!   `prt-accel` BVH built once over the triangles of no object). Otherwise the global field
//!   answers; its lists hold no record of a moved object, since no line it read crosses the
//!   object's rest box. A walk (or the global field's exact fallback, which casts against
//!   every rest triangle) may still land on a moved object's rest triangle: a winner that
//!   is a moved object's triangle (stale) also falls back. A static winner is right either
//!   way: nothing at rest lies closer.
//! - Each moved object answers through its [`LocalField`] (culled by its world box), and the
//!   closest `t` wins. An object at rest is answered by the global field.
//!
//! - With [`crate::Refine::Cells`] (the global field's default), a query whose cell is
//!   not dense skips all of that: the cell lists are conservative, so the global field's
//!   search leaving out the moved objects' rest triangles is exact for the static scene,
//!   and needs neither the invalid lines nor the fallback. Dense cells go the way above.
//!
//! Filtering the moved objects' ids out of the global lists is exact for the conservative
//! cells; for the sampled lines, the invalidation and fallback are what the method
//! describes.

use std::ops::Range;

use glam::{Affine3A, Vec3};
use prt_accel::{Backend, Bvh, Geometry, Occluder};
use prt_geom::Ray;
use rayon::prelude::*;

use crate::bake::quantised_triangles;
use crate::local::{LocalField, ray_box};
use crate::query::{FieldHit, IntersectionField};
use crate::scan::scan_slice;
use crate::space::LineCoord;
use crate::store::StoreError;

/// Margin added to an object's rest box before it is scan-converted, relative to the
/// scene's largest extent: many quanta (2⁻²⁴ of the extent), so that triangles lying on a
/// face of the box are inside it whatever the tie rule decides.
const MARGIN_REL: f32 = 1e-4;

struct Object {
    local: LocalField,
    /// Rest box (world), enlarged.
    rest: (Vec3, Vec3),
    moved: bool,
}

/// A global field with local fields for its moving objects (see the module docs).
pub struct DynamicField {
    global: IntersectionField,
    objects: Vec<Object>,
    /// The global triangle's object, or `u32::MAX` for static triangles.
    owner: Vec<u32>,
    /// Invalid global lines, one bit per line.
    invalid: Vec<u64>,
    n_invalid: u64,
    /// Exact fallback over the static triangles, and their global ids.
    fallback: Option<(Bvh, Vec<u32>)>,
    rest_positions: Vec<Vec3>,
    triangles: Vec<[u32; 3]>,
}

/// Counts of how the queries of a batch were answered.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct DynamicStats {
    /// Rays answered by the global field (plus local fields).
    pub field: u64,
    /// Rays that fell back to exact ray casting of the static triangles.
    pub fallback: u64,
}

impl DynamicField {
    /// The scene `(positions, triangles)` at rest with its global field `global`, and its
    /// moving objects: each a range of triangles (disjoint) and its local field (baked in an
    /// object frame that equals the world at rest, placed at the identity).
    pub fn new(
        global: IntersectionField,
        positions: &[Vec3],
        triangles: &[[u32; 3]],
        objects: Vec<LocalField>,
    ) -> Result<DynamicField, StoreError> {
        if global.n_triangles() != triangles.len() {
            return Err(StoreError::Inconsistent(format!(
                "the global field has {} triangles, the scene {}",
                global.n_triangles(),
                triangles.len()
            )));
        }
        let mut owner = vec![u32::MAX; triangles.len()];
        let (lo, hi) = bounds(positions, triangles, 0..triangles.len() as u32);
        let margin = Vec3::splat(MARGIN_REL * (hi - lo).max_element());
        let mut objs = Vec::new();
        for (o, local) in objects.into_iter().enumerate() {
            let r = local.triangles();
            if r.end as usize > triangles.len() {
                return Err(StoreError::Inconsistent(format!(
                    "object {o} has triangles {r:?} beyond the scene's {}",
                    triangles.len()
                )));
            }
            for t in r.clone() {
                if owner[t as usize] != u32::MAX {
                    return Err(StoreError::Inconsistent(format!(
                        "triangle {t} belongs to two objects"
                    )));
                }
                owner[t as usize] = o as u32;
            }
            let (a, b) = bounds(positions, triangles, r);
            objs.push(Object {
                local,
                rest: (a - margin, b + margin),
                moved: false,
            });
        }
        Ok(DynamicField {
            invalid: vec![0; global.mask_words()],
            global,
            objects: objs,
            owner,
            n_invalid: 0,
            fallback: None,
            rest_positions: positions.to_vec(),
            triangles: triangles.to_vec(),
        })
    }

    /// The global field.
    pub fn global(&self) -> &IntersectionField {
        &self.global
    }

    /// Invalid global lines so far.
    pub fn n_invalid(&self) -> u64 {
        self.n_invalid
    }

    /// Whether global line `l` is marked invalid.
    pub fn is_invalid(&self, l: &LineCoord) -> bool {
        let (w, b) = self
            .global
            .mask_bit(self.global.space().page_of(l) as usize, l.k);
        self.invalid[w] & b != 0
    }

    /// Places object `o` by the rigid map `t` (rest frame → world). The first move marks
    /// the global lines crossing its rest box invalid (scan conversion of the box, parallel
    /// over slices) and builds the exact fallback if it is not there yet.
    pub fn set_transform(&mut self, o: usize, t: Affine3A) -> Result<(), StoreError> {
        let obj = self
            .objects
            .get_mut(o)
            .ok_or_else(|| StoreError::Inconsistent(format!("no object {o}")))?;
        obj.local.set_transform(t)?;
        if obj.moved {
            return Ok(());
        }
        obj.moved = true;
        let rest = obj.rest;
        self.invalidate_box(rest.0, rest.1);
        if self.fallback.is_none() {
            let ids: Vec<u32> = (0..self.triangles.len() as u32)
                .filter(|&t| self.owner[t as usize] == u32::MAX)
                .collect();
            let tris: Vec<[u32; 3]> = ids.iter().map(|&t| self.triangles[t as usize]).collect();
            let bvh = Bvh::build(
                &Geometry {
                    positions: &self.rest_positions,
                    triangles: &tris,
                    spheres: &[],
                },
                Backend::Obvhs,
            )
            .map_err(|e| StoreError::Inconsistent(format!("static fallback: {e}")))?;
            self.fallback = Some((bvh, ids));
        }
        Ok(())
    }

    /// Marks every global line crossing the box `[lo, hi]`.
    fn invalidate_box(&mut self, lo: Vec3, hi: Vec3) {
        let space = *self.global.space();
        let corners: Vec<Vec3> = (0..8)
            .map(|c| {
                Vec3::new(
                    if c & 1 == 0 { lo.x } else { hi.x },
                    if c & 2 == 0 { lo.y } else { hi.y },
                    if c & 4 == 0 { lo.z } else { hi.z },
                )
            })
            .collect();
        // The 12 triangles of the box's faces, counter-clockwise seen from outside, so that
        // shared edges run opposite ways and the tie rule counts a line through an edge or
        // a corner exactly once (a line through the box crosses its surface).
        const FACES: [[u32; 4]; 6] = [
            [0, 4, 6, 2],
            [1, 3, 7, 5],
            [0, 1, 5, 4],
            [2, 6, 7, 3],
            [0, 2, 3, 1],
            [4, 5, 7, 6],
        ];
        let tris: Vec<[u32; 3]> = FACES
            .iter()
            .flat_map(|f| [[f[0], f[1], f[2]], [f[0], f[2], f[3]]])
            .collect();
        let Ok(q) = quantised_triangles(&space, &corners, &tris) else {
            return;
        };
        let marks: Vec<Vec<(usize, u64)>> = (0..space.n_slices())
            .into_par_iter()
            .map(|s| {
                let (f, i, j) = space.slice_coord(s);
                let nu = space.slabs[f as usize].n[0];
                scan_slice(&space, &q, f, i, j)
                    .iter()
                    .enumerate()
                    .filter(|(_, c)| !c.is_empty())
                    .map(|(l, _)| {
                        let (k, m) = (l as u32 % nu, l as u32 / nu);
                        let line = LineCoord {
                            family: f,
                            i,
                            j,
                            k,
                            m,
                        };
                        self.global.mask_bit(space.page_of(&line) as usize, k)
                    })
                    .collect()
            })
            .collect();
        for (w, b) in marks.into_iter().flatten() {
            if self.invalid[w] & b == 0 {
                self.invalid[w] |= b;
                self.n_invalid += 1;
            }
        }
    }

    /// The closest hit at `0 < t ≤ t_max` in the moved scene, and whether it fell back.
    pub fn first_hit_traced(&self, ray: &Ray, t_max: f32) -> (Option<FieldHit>, bool) {
        let stale = |h: &FieldHit| {
            let o = self.owner[h.triangle as usize];
            o != u32::MAX && self.objects[o as usize].moved
        };
        // Cells: the lists are conservative, so leaving the moved objects' rest triangles
        // out answers the static scene exactly, with no invalidation and no fallback.
        let cells = (self.global.occluder_refine == crate::Refine::Cells)
            .then(|| {
                self.global.cells_first_hit_skipping(ray, t_max, |t| {
                    let o = self.owner[t as usize];
                    o != u32::MAX && self.objects[o as usize].moved
                })
            })
            .flatten();
        let mut fell_back =
            cells.is_none() && self.n_invalid > 0 && self.global.window_touches(ray, &self.invalid);
        let mut best = cells.flatten();
        if !fell_back && cells.is_none() {
            best = self
                .global
                .first_hit(ray, t_max, self.global.occluder_refine);
            if best.as_ref().is_some_and(stale) {
                fell_back = true;
            }
        }
        if fell_back {
            best = self.fallback.as_ref().and_then(|(bvh, ids)| {
                bvh.intersect(ray, t_max).map(|h| FieldHit {
                    triangle: ids[h.prim_idx as usize],
                    t: h.t,
                })
            });
        }
        let mut limit = best.map_or(t_max, |h| h.t);
        for obj in self.objects.iter().filter(|o| o.moved) {
            let (lo, hi) = obj.local.world_bounds();
            if ray_box(ray, lo, hi, limit).is_none() {
                continue;
            }
            if let Some(h) = obj.local.first_hit(ray, limit) {
                limit = h.t;
                best = Some(h);
            }
        }
        (best, fell_back)
    }

    /// The closest hit at `0 < t ≤ t_max` in the moved scene.
    pub fn first_hit(&self, ray: &Ray, t_max: f32) -> Option<FieldHit> {
        self.first_hit_traced(ray, t_max).0
    }

    /// [`DynamicField::first_hit`] for each ray in parallel, with how they were answered.
    pub fn first_hit_batch(
        &self,
        rays: &[Ray],
        t_max: f32,
        out: &mut [Option<FieldHit>],
    ) -> DynamicStats {
        assert_eq!(rays.len(), out.len(), "first_hit_batch: lengths differ");
        let fallback: u64 = out
            .par_chunks_mut(256)
            .zip(rays.par_chunks(256))
            .map(|(o, r)| {
                let mut n = 0;
                for (h, ray) in o.iter_mut().zip(r) {
                    let (x, f) = self.first_hit_traced(ray, t_max);
                    *h = x;
                    n += u64::from(f);
                }
                n
            })
            .sum();
        DynamicStats {
            field: rays.len() as u64 - fallback,
            fallback,
        }
    }

    /// The moved scene's positions (objects under their transforms), for references.
    pub fn moved_positions(&self) -> Vec<Vec3> {
        let mut p = self.rest_positions.clone();
        for obj in self.objects.iter().filter(|o| o.moved) {
            let t = obj.local.transform();
            let mut done = vec![false; p.len()];
            for tri in obj.local.triangles() {
                for &v in &self.triangles[tri as usize] {
                    if !done[v as usize] {
                        done[v as usize] = true;
                        p[v as usize] = t.transform_point3(self.rest_positions[v as usize]);
                    }
                }
            }
        }
        p
    }
}

impl Occluder for DynamicField {
    fn occluded(&self, ray: &Ray, t_max: f32) -> bool {
        self.first_hit(ray, t_max).is_some()
    }
}

/// Box of the vertices of triangles `r`.
fn bounds(positions: &[Vec3], triangles: &[[u32; 3]], r: Range<u32>) -> (Vec3, Vec3) {
    let mut lo = Vec3::INFINITY;
    let mut hi = Vec3::NEG_INFINITY;
    for t in r {
        for &v in &triangles[t as usize] {
            if let Some(&p) = positions.get(v as usize) {
                lo = lo.min(p);
                hi = hi.max(p);
            }
        }
    }
    (lo, hi)
}
