//! The final covering pass: grow spheres until the whole surface lies in the union.
//!
//! Every triangle is subdivided into a barycentric lattice with sub-edges of at most
//! `spacing`; every point of a sub-triangle is within `μ = (longest sub-edge)/√3` of one of its
//! corners (the equilateral triangle is the worst case). A lattice point `p` counts as covered
//! only if some sphere contains the ball of radius μ around it, `|p − c| + μ ≤ r`; otherwise the
//! sphere that needs the least growth is grown to `|p − c| + μ`. After the pass the union
//! contains the whole surface, up to f32 rounding (the margin carries 1 % slack for it).
//!
//! [`shrink`] then removes slack without losing that guarantee: a sphere only needs to hold the
//! balls that no other sphere holds.

use glam::Vec3;
use prt_geom::Sphere;
use prt_scene::TriangleMesh;
use rayon::prelude::*;

/// Most lattice points per mesh; beyond it the spacing is widened (only meshes whose area is
/// thousands of times their squared diagonal reach it).
const MAX_LATTICE_POINTS: f64 = 8.0e6;

/// The radius that sphere `s` needs to hold the ball of radius `margin` around `p`.
#[inline]
fn needed(s: &Sphere, p: Vec3, margin: f32) -> f32 {
    (p - s.center).length() + margin
}

/// Points that the union must hold, each with a ball of radius `margin` around it.
pub(crate) struct CoverPoints {
    pub points: Vec<Vec3>,
    pub margins: Vec<f32>,
}

impl CoverPoints {
    /// `points` with margin 0 (they need only lie in a sphere).
    pub fn bare(points: Vec<Vec3>) -> Self {
        let margins = vec![0.0; points.len()];
        Self { points, margins }
    }

    /// The barycentric lattice of every triangle of `mesh`, sub-edges at most `spacing`,
    /// each point with the margin that makes its sub-triangles covered (module docs).
    pub fn surface_lattice(mesh: &TriangleMesh, spacing: f32) -> Self {
        let tri = |t: &[u32; 3]| t.map(|i| mesh.positions[i as usize]);
        let longest =
            |[a, b, c]: [Vec3; 3]| (b - a).length().max((c - b).length()).max((a - c).length());
        let estimate: f64 = mesh
            .triangles
            .iter()
            .map(|t| {
                let m = (longest(tri(t)) / spacing).ceil().max(1.0) as f64;
                (m + 1.0) * (m + 2.0) / 2.0
            })
            .sum();
        let spacing = if estimate > MAX_LATTICE_POINTS {
            spacing * (estimate / MAX_LATTICE_POINTS).sqrt() as f32
        } else {
            spacing
        };
        let per_tri: Vec<(Vec<Vec3>, f32)> = mesh
            .triangles
            .par_iter()
            .map(|t| {
                let [a, b, c] = tri(t);
                let edge = longest([a, b, c]);
                let m = (edge / spacing).ceil().max(1.0) as u32;
                let margin = edge / m as f32 / 3f32.sqrt() * 1.01;
                let mut pts = Vec::with_capacity(((m + 1) * (m + 2) / 2) as usize);
                for i in 0..=m {
                    for j in 0..=m - i {
                        let (u, v) = (i as f32 / m as f32, j as f32 / m as f32);
                        pts.push(a + (b - a) * u + (c - a) * v);
                    }
                }
                (pts, margin)
            })
            .collect();
        let mut out = Self {
            points: Vec::new(),
            margins: Vec::new(),
        };
        for (pts, margin) in per_tri {
            out.margins.extend(std::iter::repeat_n(margin, pts.len()));
            out.points.extend(pts);
        }
        out
    }

    /// Appends `other`.
    pub fn extend(&mut self, other: Self) {
        self.points.extend(other.points);
        self.margins.extend(other.margins);
    }
}

/// Whether sphere `s` holds the ball `(p, margin)` (for margin 0: contains `p`, exactly as
/// [`crate::SphereSet::contains`] tests it).
#[inline]
pub(crate) fn holds(s: &Sphere, p: Vec3, margin: f32) -> bool {
    if margin > 0.0 {
        needed(s, p, margin) <= s.radius
    } else {
        (p - s.center).length_squared() <= s.radius * s.radius
    }
}

/// The smallest radius of a sphere centred at `c` that [`holds`] the ball `(p, margin)`.
pub(crate) fn needed_exact(c: Vec3, p: Vec3, margin: f32) -> f32 {
    let mut r = needed(&Sphere::new(c, 0.0), p, margin);
    while !holds(&Sphere::new(c, r), p, margin) {
        r = r.next_up();
    }
    r
}

/// Grows spheres (radius > 0 only) so that every ball of `cover` lies in one sphere.
pub(crate) fn grow(spheres: &mut [Sphere], cover: &CoverPoints) {
    let grown = cover
        .points
        .par_iter()
        .zip(cover.margins.par_iter())
        .fold(
            || vec![0.0f32; spheres.len()],
            |mut acc, (p, m)| {
                grow_for(spheres, *p, *m, &mut acc);
                acc
            },
        )
        .reduce(|| vec![0.0f32; spheres.len()], max_merge);
    apply(spheres, &grown);
}

/// Shrinks each sphere in turn (largest outside volume first, as ranked by `priority`) to the
/// smallest radius that still holds every ball of `cover` that no other sphere holds; the
/// union keeps covering `cover` (precondition: it does on entry, e.g. after [`grow`]).
pub(crate) fn shrink(spheres: &mut [Sphere], cover: &CoverPoints, priority: &[f64]) {
    let mut count: Vec<u16> = cover
        .points
        .par_iter()
        .zip(cover.margins.par_iter())
        .map(|(p, m)| {
            spheres
                .iter()
                .filter(|s| holds(s, *p, *m))
                .count()
                .min(u16::MAX as usize) as u16
        })
        .collect();
    let mut order: Vec<usize> = (0..spheres.len()).collect();
    order.sort_by(|&a, &b| priority[b].total_cmp(&priority[a]).then(a.cmp(&b)));
    for i in order {
        let s = spheres[i];
        if s.radius <= 0.0 {
            continue;
        }
        // The radius that the balls held only by sphere i need.
        let r_new = cover
            .points
            .par_iter()
            .zip(cover.margins.par_iter())
            .zip(count.par_iter())
            .filter(|((p, m), c)| **c == 1 && holds(&s, **p, **m))
            .map(|((p, m), _)| {
                let mut r = needed(&s, *p, *m);
                while !holds(&Sphere::new(s.center, r), *p, *m) {
                    r = r.next_up();
                }
                r
            })
            .reduce(|| 0.0f32, f32::max);
        if r_new >= s.radius {
            continue;
        }
        let shrunk = Sphere::new(s.center, r_new);
        count
            .par_iter_mut()
            .zip(cover.points.par_iter().zip(cover.margins.par_iter()))
            .for_each(|(c, (p, m))| {
                if holds(&s, *p, *m) && !holds(&shrunk, *p, *m) {
                    *c -= 1;
                }
            });
        spheres[i] = shrunk;
    }
}

/// If no sphere holds the ball `(p, margin)`, records the growth of the sphere that needs least.
#[inline]
fn grow_for(spheres: &[Sphere], p: Vec3, margin: f32, acc: &mut [f32]) {
    let mut best = usize::MAX;
    let mut best_gap = f32::INFINITY;
    for (i, s) in spheres.iter().enumerate() {
        if s.radius <= 0.0 {
            continue;
        }
        if holds(s, p, margin) {
            return;
        }
        let gap = needed(s, p, margin) - s.radius;
        if gap < best_gap {
            best_gap = gap;
            best = i;
        }
    }
    if best != usize::MAX {
        let s = &spheres[best];
        let mut r = needed(s, p, margin).max(s.radius);
        while !holds(&Sphere::new(s.center, r), p, margin) {
            r = r.next_up();
        }
        acc[best] = acc[best].max(r);
    }
}

fn max_merge(mut a: Vec<f32>, b: Vec<f32>) -> Vec<f32> {
    for (x, y) in a.iter_mut().zip(b) {
        *x = x.max(y);
    }
    a
}

fn apply(spheres: &mut [Sphere], grown: &[f32]) {
    for (s, g) in spheres.iter_mut().zip(grown) {
        s.radius = s.radius.max(*g);
    }
}
