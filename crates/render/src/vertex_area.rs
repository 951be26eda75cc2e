//! Per-point ground truth under area lights: direct and indirect irradiance at given points
//! (the reference the intersection-field GI of `prt-ifield` is compared with).

use glam::{DVec3, Vec3};
use prt_geom::{Frame, Ray, Rng, sampling};
use rayon::prelude::*;

use crate::arealight::AreaLights;
use crate::pathtrace::{PathTracerInputs, li};

/// Parameters of [`point_irradiance_area`].
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct AreaIrradianceConfig {
    /// Light samples per point for the direct irradiance.
    pub direct_samples: u32,
    /// Cosine-weighted gather rays per point for the indirect irradiance.
    pub indirect_samples: u32,
    /// Surface interactions of each gather path after its first hit (1: one bounce of
    /// indirect light).
    pub max_depth: u32,
    /// Seed; point `i` uses `Rng::for_item(seed, i)`.
    pub seed: u64,
    /// Origin offset along the normal; `None` is `10⁻⁴ ×` the bounding-box diagonal.
    pub ray_offset: Option<f32>,
}

impl Default for AreaIrradianceConfig {
    fn default() -> Self {
        Self {
            direct_samples: 256,
            indirect_samples: 256,
            max_depth: 32,
            seed: 0,
            ray_offset: None,
        }
    }
}

/// Direct and indirect irradiance (RGB) at a point.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct IrradianceSplit {
    /// Irradiance straight from the area lights, occluded by the scene.
    pub direct: Vec3,
    /// Irradiance from every other surface (light reflected once or more).
    pub indirect: Vec3,
}

/// Irradiance at `points` with normals `normals` (one-sided, the normal's hemisphere):
/// `direct = Σ_s L_e cos θ V / p(ω_s) / n` over [`AreaLights::sample`] points (unbiased for
/// front-facing emitters), `indirect = π · mean L_o(q)` over cosine-weighted gather rays, where
/// `L_o(q)` is the path-traced radiance leaving the first hit `q` without `q`'s own emission
/// (`li` with the previous density 0). The environment of `scene` is not gathered by the
/// direct term, and escapes count zero in the indirect one: use a black environment.
pub fn point_irradiance_area(
    scene: &PathTracerInputs<'_>,
    area: &AreaLights,
    points: &[Vec3],
    normals: &[Vec3],
    config: &AreaIrradianceConfig,
) -> Vec<IrradianceSplit> {
    let offset = config.ray_offset.unwrap_or_else(|| scene.default_offset());
    (0..points.len())
        .into_par_iter()
        .with_min_len(8)
        .map(|i| {
            let mut rng = Rng::for_item(config.seed, i as u64);
            let n = normals
                .get(i)
                .copied()
                .unwrap_or(Vec3::Y)
                .normalize_or(Vec3::Y);
            let origin = points[i] + n * offset;
            let mut direct = DVec3::ZERO;
            for _ in 0..config.direct_samples {
                let u_l = rng.uniform_f32();
                let u = rng.uniform_vec2();
                let Some(s) = area.sample(origin, u_l, u) else {
                    continue;
                };
                let cos = s.dir.dot(n);
                if s.pdf <= 0.0 || cos <= 0.0 {
                    continue;
                }
                if !scene
                    .accel
                    .occluded(&Ray::new(origin, s.dir), s.dist * (1.0 - 1e-4))
                {
                    direct += (s.radiance * (cos / s.pdf)).as_dvec3();
                }
            }
            let frame = Frame::from_normal(n);
            let mut indirect = DVec3::ZERO;
            for _ in 0..config.indirect_samples {
                let d = frame
                    .to_world(sampling::sample_cosine_hemisphere(rng.uniform_vec2()))
                    .normalize();
                let ray = Ray::new(origin, d);
                let Some(h) = scene.accel.intersect(&ray, f32::INFINITY) else {
                    continue;
                };
                let lo = li(
                    scene,
                    area,
                    ray,
                    Some(h),
                    Some(0.0),
                    config.max_depth,
                    3,
                    offset,
                    &mut rng,
                );
                if lo.is_finite() {
                    indirect += lo.as_dvec3();
                }
            }
            let nd = f64::from(config.direct_samples.max(1));
            let ni = f64::from(config.indirect_samples.max(1));
            IrradianceSplit {
                direct: (direct / nd).as_vec3(),
                indirect: (indirect * (std::f64::consts::PI / ni)).as_vec3(),
            }
        })
        .collect()
}
