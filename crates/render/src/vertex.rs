//! Per-vertex Monte Carlo ground truth: irradiance / π at every vertex, on the per-receiver
//! driver of `prt-bake` (vertex `v` draws from `Rng::for_item(seed, v)`).

use glam::Vec3;
use prt_bake::{BakeSettings, Receivers, bake_items};
use prt_geom::{Frame, Ray, lowdisc, sampling};

use crate::arealight::AreaLights;
use crate::pathtrace::{PathTracerInputs, li};

/// Which light reaches the vertices.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum VertexLighting {
    /// The whole upper hemisphere of the normal sees the environment.
    Unshadowed,
    /// Environment light blocked by the scene.
    Shadowed,
    /// Shadowed plus light reflected by the scene's materials, up to `n_bounces` bounces
    /// (path tracing from the hit points with next-event estimation).
    Interreflected {
        /// Bounces (0 is the shadowed case).
        n_bounces: u32,
    },
}

/// Parameters of [`vertex_radiance`].
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct VertexConfig {
    /// What to estimate.
    pub lighting: VertexLighting,
    /// Samples per vertex: half cosine-weighted, half from the environment (at least one
    /// cosine sample).
    pub n_samples: u32,
    /// Seed; vertex `v` uses `Rng::for_item(seed, v)`.
    pub seed: u64,
    /// Origin offset along the vertex normal; `None` is `10⁻⁴ ×` the bounding-box diagonal
    /// (the rule of `prt-transfer` and the Mitsuba validation).
    pub ray_offset: Option<f32>,
}

impl Default for VertexConfig {
    fn default() -> Self {
        Self {
            lighting: VertexLighting::Shadowed,
            n_samples: 256,
            seed: 0,
            ray_offset: None,
        }
    }
}

/// Irradiance / π (the outgoing radiance of a white Lambertian receiver) at each of the
/// first `n_vertices` vertices of `scene.mesh`, with the vertex normal as receiver normal and
/// rays leaving from the vertex offset along that normal.
///
/// Estimator: the multi-sample balance heuristic (Veach 1997 eq. 9.12) over `n_cos`
/// cosine-weighted and `n_env` environment samples for the environment term,
/// `Σ_s L(ω_s) V(ω_s) cos θ_s / π / (n_cos p_cos(ω_s) + n_env p_env(ω_s))`, with Hammersley
/// points shifted per vertex; for `Interreflected` the radiance of blocked directions is
/// estimated from the cosine samples alone (`L_o(q) / n_cos`), path-traced from the hit `q`
/// with `n_bounces` interactions. Reports `(vertices done, total)`.
pub fn vertex_radiance(
    scene: &PathTracerInputs<'_>,
    n_vertices: usize,
    config: &VertexConfig,
    progress: &(dyn Fn(usize, usize) + Sync),
) -> Vec<[f32; 3]> {
    let mesh = scene.mesh;
    assert!(
        n_vertices <= mesh.n_vertices(),
        "more vertices asked for than the mesh has"
    );
    let offset = config.ray_offset.unwrap_or_else(|| scene.default_offset());
    let n_cos = (config.n_samples / 2).max(1);
    let n_env = config.n_samples.saturating_sub(n_cos);
    let (fc, fe) = (n_cos as f32, n_env as f32);
    let receivers = Receivers::new(&mesh.positions[..n_vertices], &mesh.normals[..n_vertices]);
    let settings = BakeSettings {
        n_samples: config.n_samples,
        seed: config.seed,
        ray_offset: offset,
        ..BakeSettings::default()
    };
    bake_items(&receivers, &settings, progress, |r, rng| {
        let (n, origin) = (r.normal, r.origin);
        let frame = Frame::from_normal(n);
        let (shift_c, shift_e) = (rng.uniform_vec2(), rng.uniform_vec2());
        let mut acc = [0.0f64; 3];
        let mut add = |x: Vec3| {
            for c in 0..3 {
                acc[c] += f64::from(x[c]);
            }
        };
        let env_term = |dir: Vec3, cos: f32, rng_blocked: bool| -> Vec3 {
            if rng_blocked {
                return Vec3::ZERO;
            }
            let p_cos = cos * std::f32::consts::FRAC_1_PI;
            let denom = fc * p_cos + fe * scene.env.pdf(dir);
            scene.env.eval(dir) * (p_cos / denom)
        };
        for s in 0..n_cos {
            let u = lowdisc::cranley_patterson(lowdisc::hammersley(s, n_cos), shift_c);
            let local = sampling::sample_cosine_hemisphere(u);
            if local.z <= 0.0 {
                continue;
            }
            let dir = frame.to_world(local).normalize();
            let cos = dir.dot(n);
            match config.lighting {
                VertexLighting::Unshadowed => add(env_term(dir, cos, false)),
                VertexLighting::Shadowed | VertexLighting::Interreflected { n_bounces: 0 } => {
                    let blocked = scene.accel.occluded(&Ray::new(origin, dir), f32::INFINITY);
                    add(env_term(dir, cos, blocked));
                }
                VertexLighting::Interreflected { n_bounces } => {
                    let ray = Ray::new(origin, dir);
                    match scene.accel.intersect(&ray, f32::INFINITY) {
                        None => add(env_term(dir, cos, false)),
                        Some(h) => {
                            // The escape of the path from q is weighted against q's NEE, so
                            // the previous density is q's own BSDF density; `li` starts at q.
                            let lo = li(
                                scene,
                                &AreaLights::none(),
                                ray,
                                Some(h),
                                Some(0.0),
                                n_bounces,
                                3,
                                offset,
                                rng,
                            );
                            if lo.is_finite() {
                                add(lo / fc);
                            }
                        }
                    }
                }
            }
        }
        for s in 0..n_env {
            let u = lowdisc::cranley_patterson(lowdisc::hammersley(s, n_env), shift_e);
            let ls = scene.env.sample(u);
            let cos = ls.dir.dot(n);
            if cos <= 0.0 || ls.pdf <= 0.0 {
                continue;
            }
            let blocked = match config.lighting {
                VertexLighting::Unshadowed => false,
                _ => scene
                    .accel
                    .occluded(&Ray::new(origin, ls.dir), f32::INFINITY),
            };
            add(env_term(ls.dir, cos, blocked));
        }
        acc.map(|x| x as f32)
    })
}
