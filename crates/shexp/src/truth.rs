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
//! Each runs on the per-receiver driver of `prt-bake` (receiver `i` draws from
//! `Rng::for_item(seed, i)`; [`projected_visibility`] from `Rng::for_item(seed ^ 0x5eed, i)`).

use crate::cull::effective_sphere;
use glam::{Vec2, Vec3};
use prt_accel::Occluder;
use prt_bake::{BakeSettings, Receivers, bake_items, no_progress};
use prt_geom::{Frame, Ray, Rng, Sphere, intersect_sphere, sampling::sample_cosine_hemisphere};
use prt_sh::Projector;
use prt_sh::ShLight;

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

/// The driver settings of a truth: every receiver, `config`'s samples, seed and offset.
fn settings(config: &TruthConfig, seed: u64, offset: f32) -> BakeSettings {
    BakeSettings {
        n_samples: config.n_samples as u32,
        seed,
        ray_offset: offset,
        ..BakeSettings::default()
    }
}

/// Stratified cosine-weighted directions about `n` from the receiver's stream.
fn directions<'r>(
    n: Vec3,
    rng: &'r mut Rng,
    config: &TruthConfig,
) -> impl Iterator<Item = Vec3> + 'r {
    let frame = Frame::from_normal(n);
    let side = (config.n_samples as f64).sqrt() as usize;
    let stratified = side * side == config.n_samples;
    (0..config.n_samples).map(move |s| {
        let u = if stratified {
            stratum(s, side, rng)
        } else {
            rng.uniform_vec2().min(Vec2::splat(1.0 - f32::EPSILON))
        };
        frame.to_world(sample_cosine_hemisphere(u))
    })
}

/// Exit radiance (albedo 1) with binary visibility against each receiver's culled and
/// shrunk spheres.
pub fn raytrace_spheres(
    lighting: &ShLight,
    positions: &[Vec3],
    normals: &[Vec3],
    spheres: &[Sphere],
    config: &TruthConfig,
) -> Vec<[f32; 3]> {
    let receivers = Receivers::new(positions, normals);
    let settings = settings(config, config.seed, 0.0);
    bake_items(&receivers, &settings, &no_progress, |r, rng| {
        let (p, n) = (r.position, r.normal);
        let seen = seen_spheres(p, n, spheres);
        let mut sum = [0.0f64; 3];
        for dir in directions(n, rng, config) {
            let ray = Ray::new(p, dir);
            if !seen
                .iter()
                .any(|s| intersect_sphere(&ray, s, f32::INFINITY).is_some())
            {
                let l = lighting.eval(dir.to_array());
                for c in 0..3 {
                    sum[c] += l[c] as f64;
                }
            }
        }
        sum.map(|s| (s / config.n_samples as f64) as f32)
    })
}

/// Exit radiance (albedo 1) with binary visibility against the triangles of `accel`.
pub fn raytrace_mesh(
    lighting: &ShLight,
    accel: &dyn Occluder,
    positions: &[Vec3],
    normals: &[Vec3],
    config: &TruthConfig,
) -> Vec<[f32; 3]> {
    let receivers = Receivers::new(positions, normals);
    let settings = settings(config, config.seed, config.offset);
    bake_items(&receivers, &settings, &no_progress, |r, rng| {
        let mut sum = [0.0f64; 3];
        for dir in directions(r.normal, rng, config) {
            if !accel.occluded(&Ray::new(r.origin, dir), f32::INFINITY) {
                let l = lighting.eval(dir.to_array());
                for c in 0..3 {
                    sum[c] += l[c] as f64;
                }
            }
        }
        sum.map(|s| (s / config.n_samples as f64) as f32)
    })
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
    let receivers = Receivers::new(positions, normals);
    let settings = settings(config, config.seed ^ 0x5eed, 0.0);
    bake_items(&receivers, &settings, &no_progress, |r, rng| {
        let (p, n) = (r.position, r.normal);
        let seen = seen_spheres(p, n, spheres);
        let mut proj = Projector::<1>::new(n_bands);
        let side = (config.n_samples as f64).sqrt().max(1.0) as usize;
        let total = side * side;
        for s in 0..total {
            let dir = prt_geom::sampling::sample_uniform_sphere(stratum(s, side, rng));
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
}
