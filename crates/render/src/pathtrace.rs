//! The reference path tracer.

use std::sync::atomic::{AtomicUsize, Ordering};

use glam::{Vec2, Vec3};
use prt_accel::{Bvh, Hit};
use prt_geom::{Ray, Rng};
use prt_scene::{Camera, Material, RgbImage, TriangleMesh};
use rayon::prelude::*;

use crate::arealight::AreaLights;
use crate::bsdf;
use crate::camera::CameraRig;
use crate::envlight::EnvLight;

/// What the path tracer renders: one mesh (possibly several objects appended), its
/// acceleration structure, materials and the environment light.
#[derive(Clone, Copy)]
pub struct PathTracerInputs<'a> {
    /// Geometry and shading normals.
    pub mesh: &'a TriangleMesh,
    /// Built from `mesh.positions` and `mesh.triangles`.
    pub accel: &'a Bvh,
    /// Materials; at least one.
    pub materials: &'a [Material],
    /// Material index per triangle; empty means every triangle uses `materials[0]`.
    pub triangle_materials: &'a [u32],
    /// The only light.
    pub env: &'a EnvLight,
}

/// Parameters of [`render_reference`].
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct PathConfig {
    /// Image width in pixels.
    pub width: u32,
    /// Image height in pixels.
    pub height: u32,
    /// The camera.
    pub camera: Camera,
    /// Samples per pixel (box filter over the pixel).
    pub spp: u32,
    /// Surface interactions per path: 1 is direct lighting only (Mitsuba's `max_depth = 2`),
    /// 2 adds one bounce, and so on.
    pub max_depth: u32,
    /// Russian roulette starts after this many interactions.
    pub rr_depth: u32,
    /// Seed; pixel `p` uses the stream `Rng::for_item(seed, p)`.
    pub seed: u64,
    /// Offset of secondary ray origins along the geometric normal; `None` is `10⁻⁴ ×` the
    /// mesh's bounding-box diagonal.
    pub ray_offset: Option<f32>,
}

impl Default for PathConfig {
    fn default() -> Self {
        Self {
            width: 256,
            height: 256,
            camera: Camera::default(),
            spp: 64,
            max_depth: 1,
            rr_depth: 3,
            seed: 0,
            ray_offset: None,
        }
    }
}

/// Balance of two strategies' densities seen as the power heuristic with β = 2
/// (Veach 1997 eq. 9.14): `a² / (a² + b²)`.
#[inline]
pub(crate) fn power_heuristic(a: f32, b: f32) -> f32 {
    let (a2, b2) = (a * a, b * b);
    if a2 + b2 > 0.0 { a2 / (a2 + b2) } else { 0.0 }
}

/// A surface point seen from a ray.
pub(crate) struct SurfacePoint {
    pub position: Vec3,
    /// Geometric normal on the side of the incoming ray's origin.
    pub ng: Vec3,
    /// Shading normal on the same side as `ng`.
    pub ns: Vec3,
    pub material: Material,
}

impl PathTracerInputs<'_> {
    pub(crate) fn surface(&self, hit: &Hit, incoming_dir: Vec3) -> SurfacePoint {
        let t = self.mesh.triangles[hit.prim_idx as usize];
        let b = [1.0 - hit.uv.x - hit.uv.y, hit.uv.x, hit.uv.y];
        let position: Vec3 = (0..3)
            .map(|k| self.mesh.positions[t[k] as usize] * b[k])
            .sum();
        let mut ns: Vec3 = (0..3)
            .map(|k| self.mesh.normals[t[k] as usize] * b[k])
            .sum();
        ns = ns.normalize_or(hit.normal);
        let ng = if hit.normal.dot(incoming_dir) > 0.0 {
            -hit.normal
        } else {
            hit.normal
        };
        if ns.dot(ng) < 0.0 {
            ns = -ns;
        }
        let m_idx = self
            .triangle_materials
            .get(hit.prim_idx as usize)
            .copied()
            .unwrap_or(0) as usize;
        SurfacePoint {
            position,
            ng,
            ns,
            material: self.materials[m_idx.min(self.materials.len() - 1)],
        }
    }

    pub(crate) fn default_offset(&self) -> f32 {
        self.mesh.ray_offset()
    }
}

/// Radiance arriving along `ray`, whose first hit `first` is known (`None`: it escapes).
/// `max_depth` surface interactions, next-event estimation of the environment and of the
/// area lights `area`, each with MIS against BSDF sampling (power heuristic), Russian
/// roulette after `rr_depth`. `prev_pdf` is the BSDF density that generated `ray` (`None`
/// for camera rays: an escape or an emitter hit is counted with weight 1; `Some(0.0)`: the
/// first hit's emission and an escape are not counted, they belong to the caller's own
/// estimate).
#[allow(clippy::too_many_arguments)]
pub(crate) fn li(
    scene: &PathTracerInputs<'_>,
    area: &AreaLights,
    mut ray: Ray,
    first: Option<Hit>,
    mut prev_pdf: Option<f32>,
    max_depth: u32,
    rr_depth: u32,
    offset: f32,
    rng: &mut Rng,
) -> Vec3 {
    let mut radiance = Vec3::ZERO;
    let mut beta = Vec3::ONE;
    let mut hit = first;
    let mut depth = 0u32;
    loop {
        let Some(h) = hit else {
            let le = scene.env.eval(ray.dir);
            let w = match prev_pdf {
                None => 1.0,
                Some(p) => power_heuristic(p, scene.env.pdf(ray.dir)),
            };
            radiance += beta * le * w;
            break;
        };
        // An emitter hit by BSDF sampling, weighted against the area NEE of the previous
        // vertex (Veach 1997 eq. 9.13 with the power heuristic).
        let le = area.emitted(h.prim_idx, ray.dir);
        if le != Vec3::ZERO {
            let w = match prev_pdf {
                None => 1.0,
                Some(p) => {
                    let point = ray.at(h.t);
                    power_heuristic(p, area.pdf(h.prim_idx, ray.origin, point))
                }
            };
            radiance += beta * le * w;
        }
        if depth >= max_depth {
            break;
        }
        depth += 1;
        let sp = scene.surface(&h, ray.dir);
        let wo = -ray.dir;
        let origin = sp.position + sp.ng * offset;
        // Next-event estimation (pbrt-v4 PathIntegrator::SampleLd).
        let ls = scene.env.sample(rng.uniform_vec2());
        if ls.pdf > 0.0 && ls.dir.dot(sp.ng) > 0.0 && ls.radiance != Vec3::ZERO {
            let f = bsdf::eval(&sp.material, sp.ns, wo, ls.dir) * ls.dir.dot(sp.ns).max(0.0);
            if f != Vec3::ZERO
                && !scene
                    .accel
                    .occluded(&Ray::new(origin, ls.dir), f32::INFINITY)
            {
                let pb = bsdf::pdf(&sp.material, sp.ns, wo, ls.dir);
                radiance += beta * f * ls.radiance * (power_heuristic(ls.pdf, pb) / ls.pdf);
            }
        }
        // Next-event estimation of the area lights (a shadow ray up to the light point).
        if !area.is_empty() {
            let u_light = rng.uniform_f32();
            let u_point = rng.uniform_vec2();
            if let Some(ls) = area.sample(origin, u_light, u_point)
                && ls.pdf > 0.0
                && ls.dir.dot(sp.ng) > 0.0
            {
                let f = bsdf::eval(&sp.material, sp.ns, wo, ls.dir) * ls.dir.dot(sp.ns).max(0.0);
                if f != Vec3::ZERO
                    && !scene
                        .accel
                        .occluded(&Ray::new(origin, ls.dir), ls.dist * (1.0 - 1e-4))
                {
                    let pb = bsdf::pdf(&sp.material, sp.ns, wo, ls.dir);
                    radiance += beta * f * ls.radiance * (power_heuristic(ls.pdf, pb) / ls.pdf);
                }
            }
        }
        // BSDF sampling.
        let u = rng.uniform_vec2();
        let u_lobe = rng.uniform_f32();
        let Some(wi) = bsdf::sample(&sp.material, sp.ns, wo, u, u_lobe) else {
            break;
        };
        if wi.dot(sp.ng) <= 0.0 {
            break;
        }
        let p = bsdf::pdf(&sp.material, sp.ns, wo, wi);
        if p <= 0.0 {
            break;
        }
        beta *= bsdf::eval(&sp.material, sp.ns, wo, wi) * wi.dot(sp.ns) / p;
        if depth >= rr_depth {
            let q = beta.max_element().min(0.95);
            if rng.uniform_f32() >= q {
                break;
            }
            beta /= q;
        }
        prev_pdf = Some(p);
        ray = Ray::new(origin, wi);
        hit = scene.accel.intersect(&ray, f32::INFINITY);
    }
    radiance
}

/// Renders the scene with the reference path tracer (see [`PathConfig`]), reporting
/// `(rows done, rows)`; deterministic at any thread count. The environment is the only
/// light: emissive materials are ignored (see [`render_reference_area`]).
pub fn render_reference(
    scene: &PathTracerInputs<'_>,
    config: &PathConfig,
    progress: &(dyn Fn(usize, usize) + Sync),
) -> RgbImage {
    render_reference_area(scene, &AreaLights::none(), config, progress)
}

/// [`render_reference`] with the area lights `area` as well (usually
/// [`AreaLights::from_mesh`] of the same mesh and materials): emitters seen by camera rays
/// and by BSDF-sampled rays, next-event estimation on the emitters, MIS between the two.
/// With no area lights it is bit-identical to [`render_reference`].
pub fn render_reference_area(
    scene: &PathTracerInputs<'_>,
    area: &AreaLights,
    config: &PathConfig,
    progress: &(dyn Fn(usize, usize) + Sync),
) -> RgbImage {
    let (w, h) = (config.width, config.height);
    let rig = CameraRig::new(&config.camera, w, h);
    let offset = config.ray_offset.unwrap_or_else(|| scene.default_offset());
    let done = AtomicUsize::new(0);
    let mut texels = vec![[0.0f32; 3]; (w * h) as usize];
    texels
        .par_chunks_mut(w as usize)
        .enumerate()
        .for_each(|(j, row)| {
            for (i, px) in row.iter_mut().enumerate() {
                let idx = j as u64 * u64::from(w) + i as u64;
                let mut rng = Rng::for_item(config.seed, idx);
                let mut acc = [0.0f64; 3];
                for _ in 0..config.spp {
                    let jitter = rng.uniform_vec2();
                    let dir = rig.ray_dir(Vec2::new(i as f32, j as f32) + jitter);
                    let ray = Ray::new(rig.eye, dir);
                    let first = scene.accel.intersect(&ray, f32::INFINITY);
                    let l = li(
                        scene,
                        area,
                        ray,
                        first,
                        None,
                        config.max_depth,
                        config.rr_depth,
                        offset,
                        &mut rng,
                    );
                    if l.is_finite() {
                        for c in 0..3 {
                            acc[c] += f64::from(l[c]);
                        }
                    }
                }
                let inv = 1.0 / f64::from(config.spp.max(1));
                *px = acc.map(|x| (x * inv) as f32);
            }
            let d = done.fetch_add(1, Ordering::Relaxed) + 1;
            progress(d, h as usize);
        });
    RgbImage {
        width: w,
        height: h,
        texels,
    }
}
