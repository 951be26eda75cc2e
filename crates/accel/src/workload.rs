//! Standard ray workloads: cosine-distributed rays leaving area-sampled surface points, the
//! rays that PRT bakes cast. Used by `prt bench rays` and by the backend comparison tests.

use glam::Vec3;
use prt_geom::{Frame, Ray, Rng, sampling};

/// How to generate a [`surface_hemisphere_rays`] workload.
#[derive(Clone, Copy, Debug)]
pub struct SurfaceRays {
    /// Surface points, chosen with probability proportional to triangle area.
    pub n_points: usize,
    /// Cosine-distributed directions per point, around the triangle's geometric normal
    /// (front side, counter-clockwise winding).
    pub rays_per_point: usize,
    /// Origin offset along the normal, relative to the mesh's bounding-box diagonal.
    pub offset_rel: f32,
    /// RNG seed; point `i` uses `Rng::for_item(seed, i)`.
    pub seed: u64,
}

impl Default for SurfaceRays {
    fn default() -> Self {
        Self {
            n_points: 1000,
            rays_per_point: 64,
            offset_rel: 1e-4,
            seed: 1,
        }
    }
}

/// Rays leaving area-sampled points of the mesh `(positions, triangles)`, `rays_per_point`
/// consecutive rays per point, deterministic given `cfg.seed`. Empty for a mesh of zero area.
///
/// Precondition: triangle indices are in range.
pub fn surface_hemisphere_rays(
    positions: &[Vec3],
    triangles: &[[u32; 3]],
    cfg: &SurfaceRays,
) -> Vec<Ray> {
    let p = |i: u32| positions[i as usize];
    let mut cdf = Vec::with_capacity(triangles.len());
    let mut total = 0.0f64;
    for t in triangles {
        total += 0.5 * f64::from((p(t[1]) - p(t[0])).cross(p(t[2]) - p(t[0])).length());
        cdf.push(total);
    }
    if total <= 0.0 || cfg.n_points == 0 {
        return Vec::new();
    }
    let (lo, hi) = positions.iter().fold(
        (Vec3::splat(f32::MAX), Vec3::splat(f32::MIN)),
        |(lo, hi), &q| (lo.min(q), hi.max(q)),
    );
    let eps = cfg.offset_rel * (hi - lo).length();
    // Reserve at most 2²⁴ rays up front: a huge request grows (and fails) as it fills,
    // instead of overflowing the capacity computation.
    let mut rays = Vec::with_capacity(cfg.n_points.saturating_mul(cfg.rays_per_point).min(1 << 24));
    for i in 0..cfg.n_points {
        let mut rng = Rng::for_item(cfg.seed, i as u64);
        let x = rng.uniform_f64() * total;
        let k = cdf.partition_point(|&c| c <= x).min(triangles.len() - 1);
        let t = triangles[k];
        let n = (p(t[1]) - p(t[0]))
            .cross(p(t[2]) - p(t[0]))
            .normalize_or_zero();
        if n == Vec3::ZERO {
            continue;
        }
        let b = sampling::sample_uniform_triangle(rng.uniform_vec2());
        let point = b.x * p(t[0]) + b.y * p(t[1]) + (1.0 - b.x - b.y) * p(t[2]);
        let frame = Frame::from_normal(n);
        let origin = point + eps * n;
        for _ in 0..cfg.rays_per_point {
            let d = frame.to_world(sampling::sample_cosine_hemisphere(rng.uniform_vec2()));
            rays.push(Ray::new(origin, d.normalize()));
        }
    }
    rays
}
