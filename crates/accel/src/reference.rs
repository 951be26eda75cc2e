//! Brute-force references: every primitive against every ray. Slow (O(n) per ray) and
//! obviously right; the tests check each backend against these.

use glam::{Vec2, Vec3A};
use prt_geom::{Ray, TriangleEdges, intersect_sphere};

use crate::{Geometry, Hit, PrimKind};

fn edges(g: &Geometry<'_>, t: [u32; 3]) -> TriangleEdges {
    let p = |i: u32| g.positions[i as usize];
    TriangleEdges::new(p(t[0]), p(t[1]), p(t[2]))
}

/// Whether any triangle or sphere of `g` is hit at `0 < t ≤ t_max`.
pub fn occluded(g: &Geometry<'_>, ray: &Ray, t_max: f32) -> bool {
    let (o, d) = (Vec3A::from(ray.origin), Vec3A::from(ray.dir));
    g.triangles
        .iter()
        .any(|&t| edges(g, t).intersect(o, d, t_max).is_some())
        || g.spheres
            .iter()
            .any(|s| intersect_sphere(ray, s, t_max).is_some())
}

/// The closest hit over all triangles, then all spheres, of `g` at `0 < t ≤ t_max`.
/// On equal `t` the lower triangle index, then triangles before spheres, win.
pub fn intersect(g: &Geometry<'_>, ray: &Ray, t_max: f32) -> Option<Hit> {
    let (o, d) = (Vec3A::from(ray.origin), Vec3A::from(ray.dir));
    let mut best: Option<Hit> = None;
    let mut t_best = t_max;
    for (i, &tri) in g.triangles.iter().enumerate() {
        let e = edges(g, tri);
        if let Some(h) = e.intersect(o, d, t_best)
            && best.is_none_or(|b| h.t < b.t)
        {
            t_best = h.t;
            best = Some(Hit {
                t: h.t,
                kind: PrimKind::Triangle,
                prim_idx: i as u32,
                uv: Vec2::new(h.u, h.v),
                normal: e.normal_unnormalized().normalize_or_zero(),
            });
        }
    }
    for (i, s) in g.spheres.iter().enumerate() {
        if let Some(h) = intersect_sphere(ray, s, t_best)
            && best.is_none_or(|b| h.t < b.t)
        {
            t_best = h.t;
            best = Some(Hit {
                t: h.t,
                kind: PrimKind::Sphere,
                prim_idx: i as u32,
                uv: Vec2::ZERO,
                normal: h.normal,
            });
        }
    }
    best
}

/// The brute-force loops as an [`crate::Occluder`] (borrowing the geometry): the slow,
/// obvious visibility that any faster occluder is compared against.
#[derive(Clone, Copy, Debug)]
pub struct BruteForce<'a> {
    /// The geometry every ray is tested against.
    pub geometry: Geometry<'a>,
}

impl crate::Occluder for BruteForce<'_> {
    fn occluded(&self, ray: &Ray, t_max: f32) -> bool {
        occluded(&self.geometry, ray, t_max)
    }
}
