//! The bi-scale frame driver: a deforming receiver, its materials and the lighting, turned
//! into frames. Per frame ([`Pipeline::light_frame`]): pose the scene, per-vertex SHEXP
//! visibility `g` of the blocker spheres and `f = g ⋆ L` (eq. 4.4); then
//! ([`Pipeline::render`]) rasterise and shade every pixel by eq. 4.5 (lobes), eq. 4.6
//! (normal map) or the full RTT rotation. [`Pipeline::truth`] shades the same view by every
//! path, with ray-traced `g`, and by the BTF-direct reference, for the error table.
//!
//! `prt biscale`, `prt bench biscale` and the viewer's bi-scale mode all drive frames
//! through this one type, so what the viewer shows is what the command measures.
//!
//! Switches a viewer needs live here too: [`Pipeline::macro_shadows`] (SHEXP shadows of
//! the blocker spheres on or off), [`Pipeline::assign_materials`] (one material on the whole
//! receiver, or the materials in bands), and [`Pipeline::set_lobes`] (fewer ZH lobes per
//! texel, re-solved from the full fit by [`crate::lobes::truncate_lobes`]).

use std::path::PathBuf;
use std::time::Instant;

use glam::Vec3;
use prt_render::{Background, GBuffer, RasterConfig, frame_bounds_from, rasterize};
use prt_scene::{Camera, EnvironmentMap, RgbImage, TriangleMesh};
use prt_sh::{ExpMethod, ShLight, Shexp};
use rayon::prelude::*;

use crate::btf::Btf;
use crate::frame::{
    Material, ShadePath, VertexLighting, env_quadrature, raytraced_visibility,
    reference_pixel_quadrature, shade_pixel, shadowed_lighting, shexp_visibility,
};
use crate::scenes::{BiscaleScene, PosedFrame, sphere_mesh};

/// Why a [`Pipeline`] could not be built or could not render its reference.
#[derive(Debug, thiserror::Error)]
pub enum PipelineError {
    /// No material was given.
    #[error("no material")]
    NoMaterial,
    /// The materials do not share their SH band count, or there are more than 255.
    #[error("the materials of one frame must share their SH bands (at most 255 materials)")]
    Materials,
    /// The environment's SH projection is not finite (values too large).
    #[error("the SH projection of the environment map is not finite; its values are too large")]
    LightNotFinite,
    /// A material index or lobe count out of range.
    #[error("{0}")]
    Invalid(String),
    /// The reference's ray-casting structure could not be built.
    #[error("building the reference's ray-casting structure: {0}")]
    Accel(#[from] prt_accel::AccelError),
}

/// Which materials cover the receiver.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum MaterialLayout {
    /// The materials in equal bands across the rest receiver (along x on the cloth, up y
    /// on an object): every material in one frame.
    Bands,
    /// Material `k` on every triangle.
    Single(usize),
}

/// The SHEXP exponentiation of the frames (HYB, the demo's default).
pub const EXP_METHOD: ExpMethod = ExpMethod::Hyb { threshold: 0.25 };

/// One material of a frame: its label, the BTF of the reference (if known) and the fit's
/// eq. 4.7 error for 1..=N lobes (`exact`: from the fit itself; else the kept axes of the
/// file's lobes with re-solved ZH coefficients, an upper bound).
pub struct MaterialEntry {
    /// Label (file name or built-in pattern / BRDF).
    pub label: String,
    /// The material.
    pub material: Material,
    /// The BTF for the reference.
    pub btf: Option<(PathBuf, Btf)>,
    /// Σ over cells of E for N = 1, 2, …, and Σ ‖B‖².
    pub error_per_n: Vec<f64>,
    /// Σ over cells of ‖B‖² (E of zero lobes).
    pub energy: f64,
    /// Whether `error_per_n` comes from the fit (true) or from truncation.
    pub exact: bool,
}

/// The first `count` (1..=3) built-in materials: (pattern, brdf) synthesised at 16×16 texels, 4×4 views, 8×8
/// lights, projected on `n_bands` bands and fitted with `n_lobes` lobes.
pub fn builtin_materials(n_lobes: usize, n_bands: usize, count: usize) -> Vec<MaterialEntry> {
    use crate::btf::{DirSampling, MicroBrdf, Pattern, SynthConfig, synthesize};
    let set = [
        (Pattern::Weave, MicroBrdf::HELM, [0.55, 0.35, 0.25]),
        (Pattern::Bricks, MicroBrdf::Lambertian, [0.8, 0.8, 0.8]),
        (
            Pattern::Scales,
            MicroBrdf::Phong {
                kd: 0.6,
                ks: 0.3,
                exponent: 15.0,
            },
            [0.3, 0.5, 0.8],
        ),
    ];
    set.iter()
        .take(count.max(1))
        .map(|&(pattern, brdf, tint)| {
            let cfg = SynthConfig {
                pattern,
                brdf,
                grid: 32,
                res: 16,
                view: DirSampling::EqualArea {
                    n_theta: 4,
                    n_phi: 4,
                },
                light: DirSampling::EqualArea {
                    n_theta: 8,
                    n_phi: 8,
                },
                spp: 1,
                ..SynthConfig::default()
            };
            let mut btf = synthesize(&cfg);
            // A per-material tint so the materials differ in colour as well as in structure.
            for e in &mut btf.data {
                for c in 0..3 {
                    e[c] *= tint[c] / 0.8;
                }
            }
            let rtt = crate::rtt::project_rtt(&btf, n_bands);
            let (lobes, report) = crate::lobes::fit_lobes(
                &rtt,
                &crate::lobes::FitConfig {
                    n_lobes,
                    coherence: true,
                },
            );
            let label = format!("built-in {} / {}", pattern.name(), brdf.label());
            MaterialEntry {
                material: Material::new(rtt, lobes)
                    .expect("project_rtt and fit_lobes give the same texels, views and bands"),
                btf: Some((PathBuf::from(format!("<{label}>")), btf)),
                error_per_n: report.error_per_n,
                energy: report.energy,
                exact: true,
                label,
            }
        })
        .collect()
}

/// E for 1..=N lobes of `m` by truncation (kept axes, re-solved ZH), and Σ ‖B‖²: the
/// error column of a material read from a file (the fit's own E is not stored).
pub fn truncation_errors(m: &Material) -> (Vec<f64>, f64) {
    let n = m.lobes.n_lobes as usize;
    let errs = (1..=n)
        .map(|k| {
            let l = crate::lobes::truncate_lobes(&m.lobes, &m.rtt, k);
            l.error.iter().map(|&e| e as f64).sum()
        })
        .collect();
    let energy = m
        .rtt
        .coeffs
        .iter()
        .map(|c| c.iter().map(|&x| (x as f64).powi(2)).sum::<f64>())
        .sum();
    (errs, energy)
}

/// Milliseconds of one frame's stages.
#[derive(Clone, Copy, Debug, Default)]
pub struct StageMs {
    /// Posing the mesh, tangents, spheres.
    pub pose: f64,
    /// SHEXP visibility and `f = g ⋆ L` per vertex.
    pub vertex: f64,
    /// Rasterisation.
    pub raster: f64,
    /// Per-pixel shading.
    pub shade: f64,
}

impl StageMs {
    /// The whole frame.
    pub fn total(&self) -> f64 {
        self.pose + self.vertex + self.raster + self.shade
    }
}

/// The environment seen behind the object for one camera and size.
type CachedBackground = (Camera, u32, u32, Vec<[f32; 3]>);

/// Everything a frame needs: scene, materials, lighting and SHEXP tables.
pub struct Pipeline {
    /// The deforming receiver and its blockers.
    pub scene: BiscaleScene,
    /// The bi-scale materials (same bands), with the lobe count of [`Pipeline::set_lobes`].
    pub materials: Vec<Material>,
    /// The material of each receiver triangle ([`Pipeline::assign_materials`]).
    pub tri_material: Vec<u8>,
    /// Whether the blocker spheres shadow the receiver (SHEXP `g`); off: `f = L`, the
    /// unshadowed lighting (the meso-scale RTT still shadows itself).
    pub macro_shadows: bool,
    /// The lobes as given to [`Pipeline::new`], per material: what [`Pipeline::set_lobes`]
    /// truncates from.
    full_lobes: Vec<crate::lobes::LobeRtt>,
    /// The banded layout of [`MaterialLayout::Bands`].
    banded: Vec<u8>,
    /// The environment map.
    pub env: EnvironmentMap,
    /// Its SH projection at the material's bands.
    pub light: ShLight,
    /// SHEXP tables.
    pub shexp: Shexp,
    /// The environment seen behind the object, per camera and size (computed once).
    background: std::sync::Mutex<Option<CachedBackground>>,
    /// The order receivers are lit in ([`prt_shexp::receiver_order`] of the rest pose).
    order: Vec<u32>,
    /// The fast rasteriser's buffers, reused from frame to frame.
    raster: std::sync::Mutex<crate::render::RasterTarget>,
}

/// One posed, lit frame.
pub struct LitFrame {
    /// The geometry.
    pub posed: PosedFrame,
    /// The receiver and the drawn spheres, merged (receiver triangles first).
    pub mesh: TriangleMesh,
    /// `f = g ⋆ L` at the receiver's vertices.
    pub lighting: VertexLighting,
    /// Colours of the drawn spheres' vertices (unshadowed Lambert, albedo 0.6).
    pub sphere_colors: Vec<[f32; 3]>,
    /// Stage timings so far.
    pub ms: StageMs,
}

impl Pipeline {
    /// Builds the lighting and tables for the materials' bands (all must share them) and
    /// assigns materials to equal bands of the rest receiver: along x on the cloth, up y on
    /// an object.
    pub fn new(
        scene: BiscaleScene,
        materials: Vec<Material>,
        env: EnvironmentMap,
    ) -> Result<Pipeline, PipelineError> {
        let Some(first) = materials.first() else {
            return Err(PipelineError::NoMaterial);
        };
        let nb = first.n_bands();
        if materials.iter().any(|m| m.n_bands() != nb) || materials.len() > 255 {
            return Err(PipelineError::Materials);
        }
        let light = prt_envmap::project_sh(&env, nb);
        if !light.is_finite() {
            return Err(PipelineError::LightNotFinite);
        }
        let rest = scene.pose(0.0).receiver;
        let axis = match scene {
            BiscaleScene::Cloth(_) => 0,
            BiscaleScene::Object { .. } => 1,
        };
        let (lo, hi) = rest.bounding_box().unwrap_or((Vec3::ZERO, Vec3::ONE));
        let k = materials.len();
        let banded: Vec<u8> = rest
            .triangles
            .iter()
            .map(|t| {
                let c = t
                    .iter()
                    .map(|&v| rest.positions[v as usize][axis])
                    .sum::<f32>()
                    / 3.0;
                let x = (c - lo[axis]) / (hi[axis] - lo[axis]).max(1e-9);
                ((x * k as f32) as usize).min(k - 1) as u8
            })
            .collect();
        let order = prt_shexp::receiver_order(&rest.positions, &rest.normals);
        Ok(Pipeline {
            scene,
            full_lobes: materials.iter().map(|m| m.lobes.clone()).collect(),
            materials,
            tri_material: banded.clone(),
            banded,
            macro_shadows: true,
            env,
            light,
            shexp: Shexp::new(nb),
            background: std::sync::Mutex::new(None),
            order,
            raster: std::sync::Mutex::new(Default::default()),
        })
    }

    /// Lays the materials out on the receiver ([`MaterialLayout`]).
    pub fn assign_materials(&mut self, layout: MaterialLayout) -> Result<(), PipelineError> {
        match layout {
            MaterialLayout::Bands => self.tri_material.clone_from(&self.banded),
            MaterialLayout::Single(k) => {
                if k >= self.materials.len() {
                    return Err(PipelineError::Invalid(format!(
                        "material {k}: there are {} materials",
                        self.materials.len()
                    )));
                }
                self.tri_material.fill(k as u8);
            }
        }
        Ok(())
    }

    /// The most lobes every material has (what [`Pipeline::set_lobes`] accepts).
    pub fn max_lobes(&self) -> usize {
        self.full_lobes
            .iter()
            .map(|l| l.n_lobes as usize)
            .min()
            .unwrap_or(1)
    }

    /// Shades with the first `n` lobes of each material's fit (1..=[`Pipeline::max_lobes`]),
    /// their ZH coefficients re-solved for the kept axes
    /// ([`crate::lobes::truncate_lobes`]); `n` = the fitted count restores the fit.
    pub fn set_lobes(&mut self, n: usize) -> Result<(), PipelineError> {
        let max = self.max_lobes();
        if !(1..=max).contains(&n) {
            return Err(PipelineError::Invalid(format!(
                "{n} lobes: the materials have 1 to {max}"
            )));
        }
        for (m, full) in self.materials.iter_mut().zip(&self.full_lobes) {
            if m.lobes.n_lobes as usize != n {
                m.lobes = crate::lobes::truncate_lobes(full, &m.rtt, n);
            }
        }
        Ok(())
    }

    /// The lobe count the materials shade with now (that of the first material).
    pub fn lobes(&self) -> usize {
        self.materials
            .first()
            .map_or(0, |m| m.lobes.n_lobes as usize)
    }

    /// Poses the scene at `t` and computes the per-vertex lighting (SHEXP).
    pub fn light_frame(&self, t: f32) -> LitFrame {
        self.light_frame_with(t, false)
    }

    /// [`Pipeline::light_frame`]; with `reference`, the lighting by the general-purpose
    /// kernels (`shexp_visibility` + `shadowed_lighting`, receivers in mesh order) instead
    /// of `crate::render::vertex_lighting` (the same bits, faster).
    pub fn light_frame_with(&self, t: f32, reference: bool) -> LitFrame {
        let t0 = Instant::now();
        let posed = self.scene.pose(t);
        let mut mesh = posed.receiver.clone();
        let mut sphere_colors = Vec::new();
        for s in &posed.drawn_spheres {
            let sm = sphere_mesh(s, 32, 16);
            sphere_colors.extend(sm.normals.iter().map(|n| self.unshadowed(*n, 0.6)));
            let (uvs, tangents) = (mesh.uvs.take(), mesh.tangents.take());
            let nv = mesh.positions.len();
            mesh.append(&sm);
            // Keep the receiver's UVs and tangents (the spheres' are unused).
            mesh.uvs = uvs.map(|mut u| {
                u.resize(mesh.positions.len(), glam::Vec2::ZERO);
                u
            });
            mesh.tangents = tangents.map(|mut t| {
                t.resize(mesh.positions.len(), glam::Vec4::X);
                t
            });
            debug_assert!(mesh.positions.len() > nv);
        }
        let pose = t0.elapsed().as_secs_f64() * 1e3;
        let t1 = Instant::now();
        let (p, n) = (&posed.receiver.positions, &posed.receiver.normals);
        let spheres: &[prt_geom::Sphere] = if self.macro_shadows {
            &posed.spheres
        } else {
            &[]
        };
        let lighting = if reference {
            let g = shexp_visibility(&self.shexp, EXP_METHOD, p, n, spheres);
            shadowed_lighting(&self.shexp.tensor, &self.light, &g)
        } else {
            crate::render::vertex_lighting(
                &self.shexp,
                EXP_METHOD,
                &self.light,
                p,
                n,
                spheres,
                Some(&self.order),
            )
        };
        let vertex = t1.elapsed().as_secs_f64() * 1e3;
        LitFrame {
            posed,
            mesh,
            lighting,
            sphere_colors,
            ms: StageMs {
                pose,
                vertex,
                ..StageMs::default()
            },
        }
    }

    /// Unshadowed Lambertian radiance of albedo `a` about normal `n`.
    fn unshadowed(&self, n: Vec3, a: f32) -> [f32; 3] {
        let mut scratch = [0.0f32; 64];
        let f = self.light.channels();
        crate::shade::shade_normal_mapped(
            [a; 3],
            n.normalize_or(Vec3::Y),
            &self.materials[0].cosine_zh,
            [&f[0], &f[1], &f[2]],
            &mut scratch,
        )
        .map(|x| x.max(0.0))
    }

    /// Shades `gbuffer` of `frame` by `shader` for receiver pixels (spheres: their colour;
    /// empty pixels: the environment, or black with `env_behind` false).
    fn shade_gbuffer(
        &self,
        frame: &LitFrame,
        gbuffer: &GBuffer,
        config: &RasterConfig,
        env_behind: bool,
        shader: &(dyn Fn(usize, [f32; 3]) -> [f32; 3] + Sync),
    ) -> RgbImage {
        let n_rec = frame.posed.receiver.triangles.len();
        let bg = if env_behind {
            Background::Environment(&self.env)
        } else {
            Background::Constant([0.0; 3])
        };
        let colors = &frame.sphere_colors;
        let nv = frame.posed.receiver.positions.len();
        prt_render::shade(gbuffer, &frame.mesh, None, config, &bg, &|fr| {
            let tri = fr.triangle_idx as usize;
            if tri < n_rec {
                shader(tri, fr.bary)
            } else {
                let mut c = [0.0f32; 3];
                for (v, w) in fr.vertices.iter().zip(fr.bary) {
                    let col = colors[*v as usize - nv];
                    for k in 0..3 {
                        c[k] += w * col[k];
                    }
                }
                c
            }
        })
    }

    /// The environment behind the object for `camera` at `width × height` (looked up once
    /// per camera: it does not move).
    fn background(&self, camera: &Camera, width: u32, height: u32) -> Vec<[f32; 3]> {
        let mut cache = self.background.lock().unwrap_or_else(|e| e.into_inner());
        if !matches!(&*cache, Some((c, w, h, _)) if *c == *camera && *w == width && *h == height) {
            let rig = prt_render::CameraRig::new(camera, width, height);
            let bg = (0..width * height)
                .into_par_iter()
                .map(|k| {
                    let p = glam::Vec2::new((k % width) as f32 + 0.5, (k / width) as f32 + 0.5);
                    prt_envmap::sample_bilinear(&self.env, rig.ray_dir(p))
                })
                .collect();
            *cache = Some((*camera, width, height, bg));
        }
        cache
            .as_ref()
            .map(|(_, _, _, bg)| bg.clone())
            .unwrap_or_default()
    }

    /// Rasterises and shades `frame` by `path` at `width × height` (linear radiance): the
    /// fast path of `prt_biscale::render` (its rasteriser; eq. 4.5 on SIMD packets when the
    /// materials share a lobe count), the same bits as [`Pipeline::render_reference`].
    pub fn render(
        &self,
        frame: &mut LitFrame,
        path: ShadePath,
        camera: &Camera,
        width: u32,
        height: u32,
    ) -> RgbImage {
        let t0 = Instant::now();
        let mut target = self.raster.lock().unwrap_or_else(|e| e.into_inner());
        crate::render::rasterize(&frame.mesh, camera, width, height, &mut target);
        frame.ms.raster = t0.elapsed().as_secs_f64() * 1e3;
        let t1 = Instant::now();
        let mut texels = self.background(camera, width, height);
        let (l, eye) = (&frame.lighting, camera.eye);
        let rec = &frame.posed.receiver;
        let n_rec = rec.triangles.len();
        let (colors, nv) = (&frame.sphere_colors, rec.positions.len());
        let mesh = &frame.mesh;
        let sphere = |tri: usize, bary: [f32; 3]| {
            let mut c = [0.0f32; 3];
            for (v, w) in mesh.triangles[tri].iter().zip(bary) {
                let col = colors[*v as usize - nv];
                for k in 0..3 {
                    c[k] += w * col[k];
                }
            }
            c
        };
        let n_lobes = self.materials[0].lobes.n_lobes;
        if path == ShadePath::Lobes && self.materials.iter().all(|m| m.lobes.n_lobes == n_lobes) {
            crate::render::shade_lobes_into(
                &target,
                &mut texels,
                &|tri| self.material_of(tri),
                rec,
                l,
                eye,
                n_rec,
                &sphere,
            );
        } else {
            crate::render::shade_into(&target, &mut texels, &|tri, bary| {
                if tri < n_rec {
                    shade_pixel(self.material_of(tri), path, rec, l, tri, bary, eye)
                } else {
                    sphere(tri, bary)
                }
            });
        }
        frame.ms.shade = t1.elapsed().as_secs_f64() * 1e3;
        RgbImage {
            width,
            height,
            texels,
        }
    }

    /// [`Pipeline::render`] by the general-purpose path (`prt_render::rasterize` and
    /// `prt_render::shade` calling `shade_pixel` per pixel): the reference `prt bench
    /// biscale` times and checks the fast path against.
    pub fn render_reference(
        &self,
        frame: &mut LitFrame,
        path: ShadePath,
        camera: &Camera,
        width: u32,
        height: u32,
    ) -> RgbImage {
        let config = RasterConfig {
            width,
            height,
            camera: *camera,
            ..RasterConfig::default()
        };
        let t0 = Instant::now();
        let gbuffer = rasterize(&frame.mesh, &config);
        frame.ms.raster = t0.elapsed().as_secs_f64() * 1e3;
        let t1 = Instant::now();
        let (l, eye) = (&frame.lighting, camera.eye);
        let rec = &frame.posed.receiver;
        let mut image = self.shade_gbuffer(frame, &gbuffer, &config, false, &|tri, bary| {
            shade_pixel(self.material_of(tri), path, rec, l, tri, bary, eye)
        });
        let bg = self.background(camera, width, height);
        for ((px, s), b) in image.texels.iter_mut().zip(&gbuffer.samples).zip(&bg) {
            if s.is_none() {
                *px = *b;
            }
        }
        frame.ms.shade = t1.elapsed().as_secs_f64() * 1e3;
        image
    }

    /// The material of receiver triangle `tri`.
    #[inline]
    pub fn material_of(&self, tri: usize) -> &Material {
        &self.materials[self.tri_material[tri] as usize]
    }

    /// The camera framing the first frame's receiver and drawn spheres.
    pub fn camera(&self, frame: &LitFrame, width: u32, height: u32) -> Camera {
        let (lo, hi) = frame.mesh.bounding_box().unwrap_or((-Vec3::ONE, Vec3::ONE));
        let from = match self.scene {
            BiscaleScene::Cloth(_) => Vec3::new(0.0, 1.0, 1.1),
            BiscaleScene::Object { .. } => Vec3::new(0.35, 0.35, 1.0),
        };
        frame_bounds_from((lo, hi), 40.0, width as f32 / height as f32, from)
    }
}

/// Error of `a` against `b` over the covered pixels: relative RMS, mean and max absolute.
#[derive(Clone, Copy, Debug, Default)]
pub struct ErrorStats {
    /// `√(Σ‖a−b‖² / Σ‖b‖²)`.
    pub rel_rms: f64,
    /// Mean of `|a−b|` over pixels and channels (radiance units).
    pub mean_abs: f64,
    /// Largest `|a−b|`.
    pub max_abs: f64,
    /// Mean of `b` (for scale).
    pub mean_ref: f64,
}

/// [`ErrorStats`] of `a` against `b` over the pixels where `mask` holds.
pub fn error_stats(a: &[[f32; 3]], b: &[[f32; 3]], mask: &[bool]) -> ErrorStats {
    let (mut se, mut sr, mut sa, mut mx, mut mr, mut n) = (0.0, 0.0, 0.0, 0.0f64, 0.0, 0usize);
    for ((x, y), m) in a.iter().zip(b).zip(mask) {
        if !*m {
            continue;
        }
        for c in 0..3 {
            let d = (x[c] - y[c]) as f64;
            se += d * d;
            sr += (y[c] as f64).powi(2);
            sa += d.abs();
            mx = mx.max(d.abs());
            mr += y[c] as f64;
            n += 3;
        }
    }
    let n = n.max(1) as f64;
    ErrorStats {
        rel_rms: (se / sr.max(1e-30)).sqrt(),
        mean_abs: sa / n,
        max_abs: mx,
        mean_ref: mr / n,
    }
}

/// The truth images of one frame (receiver pixels only; others zero), at reduced size.
pub struct TruthImages {
    /// Width, height.
    pub size: (u32, u32),
    /// Whether each pixel shows the receiver.
    pub mask: Vec<bool>,
    /// (name, image) pairs: `rtt-lobes`, `rtt-rotation`, `normal-map` (SHEXP `f`),
    /// `rtt-rotation-raytraced-g` and `reference`.
    pub images: Vec<(String, Vec<[f32; 3]>)>,
    /// Seconds spent.
    pub seconds: f64,
}

/// The error-table rows: (what, compared, against).
pub const ERROR_ROWS: [(&str, &str, &str); 6] = [
    (
        "lobe fitting (eq. 4.5 vs full RTT rotation, both SHEXP g)",
        "rtt-lobes",
        "rtt-rotation",
    ),
    (
        "macro visibility: SHEXP g vs ray-traced g (full RTT)",
        "rtt-rotation",
        "rtt-rotation-raytraced-g",
    ),
    (
        "SH truncation: full RTT, ray-traced g vs BTF reference",
        "rtt-rotation-raytraced-g",
        "reference",
    ),
    (
        "total, RTT lobes path vs BTF reference",
        "rtt-lobes",
        "reference",
    ),
    (
        "total, full RTT rotation vs BTF reference",
        "rtt-rotation",
        "reference",
    ),
    (
        "total, normal-map path (eq. 4.6) vs BTF reference",
        "normal-map",
        "reference",
    ),
];

impl Pipeline {
    /// Shades `frame` by every path, with ray-traced `g`, and by the BTF reference, at
    /// `width × height`.
    #[allow(clippy::too_many_arguments)]
    pub fn truth(
        &self,
        frame: &LitFrame,
        btfs: &[&Btf],
        camera: &Camera,
        width: u32,
        height: u32,
        vis_samples: usize,
        env_width: u32,
    ) -> Result<TruthImages, PipelineError> {
        let t0 = Instant::now();
        let config = RasterConfig {
            width,
            height,
            camera: *camera,
            ..RasterConfig::default()
        };
        let gbuffer = rasterize(&frame.mesh, &config);
        let n_rec = frame.posed.receiver.triangles.len() as u32;
        let mask: Vec<bool> = gbuffer
            .samples
            .iter()
            .map(|s| s.is_some_and(|c| c.triangle_idx < n_rec))
            .collect();
        let tt = &frame.posed.truth_triangles;
        let accel = prt_accel::Bvh::build(
            &prt_accel::Geometry {
                positions: &tt.positions,
                triangles: &tt.triangles,
                spheres: &frame.posed.truth_spheres,
            },
            prt_accel::Backend::Obvhs,
        )?;
        let offset = tt.ray_offset();
        let rec = &frame.posed.receiver;
        let g = raytraced_visibility(
            self.materials[0].n_bands(),
            &rec.positions,
            &rec.normals,
            &accel,
            offset,
            vis_samples,
        );
        let traced = shadowed_lighting(&self.shexp.tensor, &self.light, &g);
        let quad = env_quadrature(&self.env, env_width);
        let eye = camera.eye;
        let m = |tri: usize| self.material_of(tri);
        let per_pixel = |f: &(dyn Fn(usize, [f32; 3]) -> [f32; 3] + Sync)| -> Vec<[f32; 3]> {
            gbuffer
                .samples
                .par_iter()
                .map(|s| match s {
                    Some(c) if c.triangle_idx < n_rec => f(c.triangle_idx as usize, c.bary),
                    _ => [0.0; 3],
                })
                .collect()
        };
        let mut images = Vec::new();
        for path in ShadePath::ALL {
            let l = &frame.lighting;
            images.push((
                path.name().to_string(),
                per_pixel(&|tri, bary| shade_pixel(m(tri), path, rec, l, tri, bary, eye)),
            ));
        }
        images.push((
            "rtt-rotation-raytraced-g".into(),
            per_pixel(&|tri, bary| {
                shade_pixel(m(tri), ShadePath::RttRotation, rec, &traced, tri, bary, eye)
            }),
        ));
        images.push((
            "reference".into(),
            per_pixel(&|tri, bary| {
                let btf = btfs[self.tri_material[tri] as usize];
                reference_pixel_quadrature(btf, rec, tri, bary, eye, &quad, &accel, offset)
            }),
        ));
        Ok(TruthImages {
            size: (width, height),
            mask,
            images,
            seconds: t0.elapsed().as_secs_f64(),
        })
    }
}

impl TruthImages {
    /// The image named `name`.
    pub fn get(&self, name: &str) -> &[[f32; 3]] {
        self.images
            .iter()
            .find(|(n, _)| n == name)
            .map_or(&[][..], |(_, i)| i.as_slice())
    }

    /// The rows of [`ERROR_ROWS`].
    pub fn errors(&self) -> Vec<(&'static str, ErrorStats)> {
        ERROR_ROWS
            .iter()
            .map(|(what, a, b)| (*what, error_stats(self.get(a), self.get(b), &self.mask)))
            .collect()
    }
}

/// Exposure in stops that maps the 95th percentile of the luminance of `px` to 0.9.
pub fn auto_exposure(px: &[[f32; 3]]) -> f32 {
    let mut lum: Vec<f32> = px
        .iter()
        .map(|c| prt_scene::luminance(*c))
        .filter(|l| *l > 0.0)
        .collect();
    lum.sort_by(f32::total_cmp);
    let p95 = lum.get(lum.len() * 95 / 100).copied().unwrap_or(1.0);
    (0.9 / p95.max(1e-6)).log2()
}
