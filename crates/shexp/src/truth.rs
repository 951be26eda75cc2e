//! Ground truth for SHEXP by ray casting, with the same band-limited lighting, so
//! that each source of error can be separated:
//!
//! - [`raytrace_spheres`]: binary visibility against the receiver's *culled and
//!   shrunk* sphere set (exactly the blockers SHEXP sees). SHEXP's difference from it
//!   is SH truncation plus the exponentiation method.
//! - [`raytrace_mesh`]: binary visibility against the true triangle meshes. Its
//!   difference from `raytrace_spheres` is the sphere approximation (and culling).
//! - [`projected_visibility`]: the ray-cast sphere visibility projected onto `n`
//!   bands and shaded through `LH`: SHEXP's difference from it is the exponentiation
//!   alone; its difference from `raytrace_spheres` is SH truncation.
//!
//! Estimates use cosine-weighted hemisphere samples with per-receiver seeded streams,
//! so `radiance ≈ mean_i L(ω_i) V(ω_i)` (the pdf `cos/π` cancels the cosine kernel ÷ π).

use crate::{cull::effective_sphere, lighting::ShLighting};
use glam::{Vec2, Vec3};
use prt_geom::{Frame, Ray, Rng, Sphere, intersect_sphere, sampling::sample_cosine_hemisphere};
use prt_sh::Projector;
use rayon::prelude::*;

/// Sampling settings of the ground truth.
#[derive(Clone, Copy, Debug)]
pub struct TruthConfig {
    /// Rays per receiver (stratified `√n × √n` when `n` is a square).
    pub n_samples: usize,
    /// Seed of the per-receiver streams.
    pub seed: u64,
    /// Ray origin offset along the normal, in scene units.
    pub offset: f32,
}

impl Default for TruthConfig {
    fn default() -> Self {
        TruthConfig {
            n_samples: 1024,
            seed: 7,
            offset: 1e-4,
        }
    }
}

/// The spheres receiver `(p, n)` sees after culling, shrink and fade.
fn seen_spheres(p: Vec3, n: Vec3, spheres: &[Sphere]) -> Vec<Sphere> {
    spheres
        .iter()
        .filter_map(|s| {
            effective_sphere(p, n, s.center, s.radius).map(|(c, r)| Sphere {
                center: c,
                radius: r,
            })
        })
        .collect()
}

/// Stratum `s` of a `side × side` grid over [0,1)², jittered.
pub(crate) fn stratum(s: usize, side: usize, rng: &mut Rng) -> Vec2 {
    let j = rng.uniform_vec2();
    let u = Vec2::new(
        ((s % side) as f32 + j.x) / side as f32,
        ((s / side) as f32 + j.y) / side as f32,
    );
    u.min(Vec2::splat(1.0 - f32::EPSILON))
}

/// Stratified cosine-weighted directions about `n` for receiver `index`.
fn directions(n: Vec3, index: usize, config: &TruthConfig) -> impl Iterator<Item = Vec3> {
    let frame = Frame::from_normal(n);
    let mut rng = Rng::for_item(config.seed, index as u64);
    let side = (config.n_samples as f64).sqrt() as usize;
    let stratified = side * side == config.n_samples;
    (0..config.n_samples).map(move |s| {
        let u = if stratified {
            stratum(s, side, &mut rng)
        } else {
            rng.uniform_vec2().min(Vec2::splat(1.0 - f32::EPSILON))
        };
        frame.to_world(sample_cosine_hemisphere(u))
    })
}

/// Exit radiance (albedo 1) with binary visibility against each receiver's culled and
/// shrunk spheres.
pub fn raytrace_spheres(
    lighting: &ShLighting,
    positions: &[Vec3],
    normals: &[Vec3],
    spheres: &[Sphere],
    config: &TruthConfig,
) -> Vec<[f32; 3]> {
    (0..positions.len())
        .into_par_iter()
        .map(|i| {
            let (p, n) = (positions[i], normals[i]);
            let seen = seen_spheres(p, n, spheres);
            let mut sum = [0.0f64; 3];
            for dir in directions(n, i, config) {
                let ray = Ray::new(p, dir);
                if !seen
                    .iter()
                    .any(|s| intersect_sphere(&ray, s, f32::INFINITY).is_some())
                {
                    let l = lighting.eval(dir);
                    for c in 0..3 {
                        sum[c] += l[c] as f64;
                    }
                }
            }
            sum.map(|s| (s / config.n_samples as f64) as f32)
        })
        .collect()
}

/// Exit radiance (albedo 1) with binary visibility against the triangles of `accel`.
pub fn raytrace_mesh(
    lighting: &ShLighting,
    accel: &prt_accel::Bvh,
    positions: &[Vec3],
    normals: &[Vec3],
    config: &TruthConfig,
) -> Vec<[f32; 3]> {
    (0..positions.len())
        .into_par_iter()
        .map(|i| {
            let (p, n) = (positions[i], normals[i]);
            let origin = p + n * config.offset;
            let mut sum = [0.0f64; 3];
            for dir in directions(n, i, config) {
                if !accel.occluded(&Ray::new(origin, dir), f32::INFINITY) {
                    let l = lighting.eval(dir);
                    for c in 0..3 {
                        sum[c] += l[c] as f64;
                    }
                }
            }
            sum.map(|s| (s / config.n_samples as f64) as f32)
        })
        .collect()
}

/// The ray-cast visibility against each receiver's culled spheres, projected onto the
/// lighting's bands (uniform-sphere samples over the whole sphere, `4π/n` weights).
/// Returns `n²` coefficients per receiver.
pub fn projected_visibility(
    n_bands: usize,
    positions: &[Vec3],
    normals: &[Vec3],
    spheres: &[Sphere],
    config: &TruthConfig,
) -> Vec<Vec<f32>> {
    (0..positions.len())
        .into_par_iter()
        .map(|i| {
            let (p, n) = (positions[i], normals[i]);
            let seen = seen_spheres(p, n, spheres);
            let mut rng = Rng::for_item(config.seed ^ 0x5eed, i as u64);
            let mut proj = Projector::<1>::new(n_bands);
            let side = (config.n_samples as f64).sqrt().max(1.0) as usize;
            let total = side * side;
            for s in 0..total {
                let dir = prt_geom::sampling::sample_uniform_sphere(stratum(s, side, &mut rng));
                let ray = Ray::new(p, dir);
                let visible = !seen
                    .iter()
                    .any(|s| intersect_sphere(&ray, s, f32::INFINITY).is_some());
                proj.add(
                    dir.to_array(),
                    4.0 * std::f64::consts::PI / total as f64,
                    [visible as u8 as f32],
                );
            }
            proj.channel(0)
        })
        .collect()
}
