//! `prt biscale`: bi-scale radiance transfer (SHEXP + LDPRT, dissertation §4.2) on a
//! deforming object, as glue around `prt_biscale::{frame, scenes}`: flags → scene, material
//! and lighting → per frame: pose, per-vertex SHEXP visibility `g` and `f = g ⋆ L`,
//! rasterisation, per-pixel shading (eq. 4.5 lobes, eq. 4.6 normal map, or the full RTT
//! rotation) → PNG frames, APNG, strip, CSVs and `summary.md` (the style of `prt shexp`).
//!
//! At `--truth-frames` frames the same view is also shaded, at `1/--truth-scale` size, by
//! every path and by the BTF-direct reference (quadrature over the BTF's light bins against
//! the environment map, ray-cast visibility through `prt-accel` against the true geometry),
//! and with the macro visibility ray-traced instead of SHEXP; the error table separates
//! lobe-fitting error, SHEXP error and SH truncation.
//!
//! The pipeline ([`Pipeline`]) is shared with `prt bench biscale`.

use std::path::{Path, PathBuf};
use std::time::Instant;

use anyhow::{Context, bail};
use glam::Vec3;
use prt_biscale::btf::Btf;
use prt_biscale::frame::{
    Material, ShadePath, VertexLighting, env_quadrature, raytraced_visibility,
    reference_pixel_quadrature, shade_pixel, shadowed_lighting, shexp_visibility,
};
use prt_biscale::scenes::{BiscaleScene, ClothConfig, PosedFrame, cylindrical_uvs, sphere_mesh};
use prt_render::{Background, GBuffer, RasterConfig, frame_bounds_from, rasterize, tone_map};
use prt_scene::{Camera, EnvironmentMap, RgbImage, TriangleMesh};
use prt_sh::{ExpMethod, ShLight, Shexp};
use rayon::prelude::*;

use super::common;

/// The SHEXP exponentiation of the frames (HYB, the demo's default).
pub const EXP_METHOD: ExpMethod = ExpMethod::Hyb { threshold: 0.25 };

/// Tiles of the BTF around a mesh given cylindrical UVs.
const TILES_AROUND: u32 = 8;

/// The `--path` values.
#[derive(Clone, Copy, Debug, PartialEq, Eq, clap::ValueEnum)]
pub enum PathArg {
    /// Eq. 4.5: ZH lobes of the RTT rotated by the deformed frame (SHEXP + LDPRT).
    Rtt,
    /// The full RTT with an exact SH rotation per pixel (no lobes; slow reference).
    RttRotation,
    /// Eq. 4.6: normal-mapped Lambertian BRDF (cheaper).
    NormalMap,
}

impl PathArg {
    fn path(self) -> ShadePath {
        match self {
            PathArg::Rtt => ShadePath::Lobes,
            PathArg::RttRotation => ShadePath::RttRotation,
            PathArg::NormalMap => ShadePath::NormalMap,
        }
    }
}

/// Arguments of `prt biscale`.
#[derive(clap::Args, Debug)]
#[command(
    long_about = "Renders bi-scale radiance transfer (SHEXP macro shadows + LDPRT lobes of a \
radiance transfer texture, dissertation §4.2) on a deforming object: per vertex the SHEXP visibility \
of the blocker spheres times the environment's SH lighting, per pixel the RTT's ZH lobes rotated by \
the deformed tangent frame (or a normal-mapped BRDF, or the full RTT rotated exactly). Writes PNG \
frames, an APNG, a comparison strip, timings and an error table against a BTF-direct ray-traced \
reference into --out (missing, empty, or an earlier prt biscale output; otherwise --force)."
)]
pub struct Args {
    /// Scene: `cloth` (51×51 waving grid under a circling sphere), `bending` (the skinned
    /// elephant of the SHEXP demo), `armadillo` (`$PRT_SHARED_DATA/meshes/armadillo.off`,
    /// `PRT_SHARED_DATA` defaulting to `../shared/data`), or a mesh file (OBJ/PLY/OFF/glTF)
    /// bent by a skinned bone chain and shadowing itself through fitted spheres.
    #[arg(long, default_value = "cloth")]
    pub scene: String,
    /// Environment map (lat-long EXR or HDR); default: the built-in `studio_512x256.exr`.
    #[arg(long)]
    pub env: Option<PathBuf>,
    /// RTT archive with lobes (`prt btf fit`); repeat for several materials, laid out in
    /// bands across the object (same band count each). Default: three built-in materials
    /// synthesised and fitted in memory (weave / Ashikhmin–Shirley, bricks / Lambert,
    /// scales / Phong; 16×16 texels, 4×4 views, 8×8 lights, 4 bands, 4 lobes).
    #[arg(long)]
    pub rtt: Vec<PathBuf>,
    /// BTF archive of each `--rtt` for the reference (default: the `btf` each RTT was fitted
    /// from, looked up as written and beside the RTT; no error table if one is missing).
    #[arg(long)]
    pub btf: Vec<PathBuf>,
    /// Frames, evenly spaced over one period of the motion (1..=10000).
    #[arg(long, default_value_t = 24, value_parser = common::in_range(1usize, 10_000))]
    pub frames: usize,
    /// Lobes used per texel (1..=the file's count; fewer lobes keep the first ones and
    /// re-solve their ZH coefficients). Default: all.
    #[arg(long, value_parser = common::in_range(1usize, prt_biscale::lobes::MAX_LOBES))]
    pub lobes: Option<usize>,
    /// Shading path of the frames.
    #[arg(long, value_enum, default_value = "rtt")]
    pub path: PathArg,
    /// Image width in pixels (16..=4096).
    #[arg(long, default_value_t = 640, value_parser = common::in_range(16u32, 4096))]
    pub width: u32,
    /// Image height in pixels (16..=4096).
    #[arg(long, default_value_t = 480, value_parser = common::in_range(16u32, 4096))]
    pub height: u32,
    /// Blocker spheres fitted to a deforming mesh (bending or FILE; 1..=256).
    #[arg(long, default_value_t = 32, value_parser = common::in_range(1usize, 256))]
    pub spheres: usize,
    /// Frames measured against the reference (0..=--frames, at most 16).
    #[arg(long, default_value_t = 1, value_parser = common::in_range(0usize, 16))]
    pub truth_frames: usize,
    /// The reference images are 1/N of the frame size per axis (1..=16).
    #[arg(long, default_value_t = 4, value_parser = common::in_range(1u32, 16))]
    pub truth_scale: u32,
    /// Width of the lat-long quadrature of the environment in the reference (16..=1024, the
    /// height is half): the map box-filtered onto that many cells, one ray per cell above the
    /// horizon per pixel.
    #[arg(long, default_value_t = 64, value_parser = common::in_range(16u32, 1024))]
    pub truth_env: u32,
    /// Rays per vertex of the ray-traced SH visibility (16..=65536).
    #[arg(long, default_value_t = 512, value_parser = common::in_range(16usize, 65_536))]
    pub vis_samples: usize,
    /// Exposure in stops (finite); default: the 95th percentile of frame 0 maps to 0.9.
    #[arg(long, value_parser = common::finite, allow_hyphen_values = true)]
    pub exposure: Option<f32>,
    /// Frames per second of `animation.png` (1..=1000).
    #[arg(long, default_value_t = 12, value_parser = common::in_range(1u16, 1000))]
    pub fps: u16,
    /// Write into a non-empty folder that is not an earlier `prt biscale` output.
    #[arg(long)]
    pub force: bool,
    /// Output folder (created if missing).
    #[arg(long)]
    pub out: PathBuf,
}

/// Builds the scene named by `--scene` (`cloth`, `bending` or a mesh file).
pub fn build_scene(name: &str, n_spheres: usize) -> anyhow::Result<(String, BiscaleScene)> {
    if name == "cloth" {
        return Ok((
            "cloth 51x51".into(),
            BiscaleScene::Cloth(ClothConfig::default()),
        ));
    }
    let (label, mesh) = if name == "bending" {
        let (path, bytes) = super::shexp::asset("meshes/elephant.off")?;
        let mesh = prt_io::load_mesh_from_bytes(
            &bytes,
            prt_io::MeshFormat::Off,
            &path,
            &Default::default(),
        )
        .with_context(|| format!("loading {}", path.display()))?;
        ("bending elephant".to_string(), mesh)
    } else {
        let shared;
        let path = if name == "armadillo" {
            shared = shared_data().join("meshes/armadillo.off");
            if !shared.exists() {
                bail!(
                    "--scene armadillo: {} not found (set PRT_SHARED_DATA)",
                    shared.display()
                );
            }
            shared.as_path()
        } else {
            Path::new(name)
        };
        if !path.exists() {
            bail!("--scene {name:?}: not cloth, bending, armadillo, or an existing mesh file");
        }
        (
            path.file_stem()
                .map_or("mesh".into(), |s| s.to_string_lossy().into_owned()),
            common::load_mesh(path)?,
        )
    };
    if mesh.triangles.is_empty() {
        bail!("--scene {name}: the mesh has no triangles");
    }
    let mesh = cylindrical_uvs(&mesh, TILES_AROUND);
    let scene = prt_deform::bending(&label, &mesh, &prt_deform::BendConfig::default());
    let rest = &scene.objects[0].mesh;
    let (spheres, _) = prt_shexp::demo::fit_blocker_spheres(rest, n_spheres)
        .with_context(|| format!("fitting {n_spheres} blocker spheres to {label}"))?;
    let s = BiscaleScene::object(&scene, &spheres).context("the scene has no object")?;
    Ok((
        format!(
            "{label} ({} vertices, {} spheres)",
            rest.n_vertices(),
            spheres.len()
        ),
        s,
    ))
}

/// `PRT_SHARED_DATA`, defaulting to `../shared/data` beside the repository.
pub fn shared_data() -> PathBuf {
    std::env::var_os("PRT_SHARED_DATA")
        .map(PathBuf::from)
        .unwrap_or_else(|| Path::new(env!("CARGO_MANIFEST_DIR")).join("../../../shared/data"))
}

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
    use prt_biscale::btf::{DirSampling, MicroBrdf, Pattern, SynthConfig, synthesize};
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
            let rtt = prt_biscale::rtt::project_rtt(&btf, n_bands);
            let (lobes, report) = prt_biscale::lobes::fit_lobes(
                &rtt,
                &prt_biscale::lobes::FitConfig {
                    n_lobes,
                    coherence: true,
                },
            );
            let label = format!("built-in {} / {}", pattern.name(), brdf.label());
            MaterialEntry {
                material: Material::new(rtt, lobes).expect("the built-in rtt and lobes agree"),
                btf: Some((PathBuf::from(format!("<{label}>")), btf)),
                error_per_n: report.error_per_n,
                energy: report.energy,
                exact: true,
                label,
            }
        })
        .collect()
}

/// E for 1..=N lobes of `m` by truncation (kept axes, re-solved ZH), and Σ ‖B‖².
fn truncation_errors(m: &Material) -> (Vec<f64>, f64) {
    let n = m.lobes.n_lobes as usize;
    let errs = (1..=n)
        .map(|k| {
            let l = prt_biscale::lobes::truncate_lobes(&m.lobes, &m.rtt, k);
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

/// Loads an RTT with lobes (`prt btf fit`), optionally keeping fewer lobes; returns the
/// material and the archive's source parameters.
pub fn load_material(
    path: &Path,
    lobes: Option<usize>,
) -> anyhow::Result<(Material, Vec<(String, String)>)> {
    let (rtt, fitted, src) = prt_io::btf::read_rtt(path)?;
    let Some(fitted) = fitted else {
        bail!(
            "{}: the rtt archive has no lobes; fit them with prt btf fit",
            path.display()
        );
    };
    if let Some(n) = lobes
        && n > fitted.n_lobes as usize
    {
        bail!(
            "--lobes {n}: {} has only {} lobes per texel",
            path.display(),
            fitted.n_lobes
        );
    }
    let fitted = match lobes {
        Some(n) => prt_biscale::lobes::truncate_lobes(&fitted, &rtt, n),
        None => fitted,
    };
    let material =
        Material::new(rtt, fitted).map_err(|e| anyhow::anyhow!("{}: {e}", path.display()))?;
    Ok((material, src))
}

/// The materials of `--rtt` (with their reference BTFs) or the built-in set.
pub fn load_materials(args: &Args) -> anyhow::Result<Vec<MaterialEntry>> {
    if args.rtt.is_empty() {
        if !args.btf.is_empty() {
            bail!("--btf needs the --rtt it belongs to");
        }
        return Ok(builtin_materials(args.lobes.unwrap_or(4), 4, 3));
    }
    if !args.btf.is_empty() && args.btf.len() != args.rtt.len() {
        bail!(
            "--btf is given {} times but --rtt {} times (one BTF per RTT, or none)",
            args.btf.len(),
            args.rtt.len()
        );
    }
    let mut out: Vec<MaterialEntry> = Vec::new();
    for (i, path) in args.rtt.iter().enumerate() {
        let (material, src) = load_material(path, args.lobes)?;
        if let Some(first) = out.first()
            && first.material.n_bands() != material.n_bands()
        {
            bail!(
                "{}: {} bands, but {} has {} (the materials of one frame share the lighting's bands)",
                path.display(),
                material.n_bands(),
                args.rtt[0].display(),
                first.material.n_bands()
            );
        }
        let btf = reference_btf(args.btf.get(i).map(PathBuf::as_path), path, &src, &material)?;
        let (error_per_n, energy) = truncation_errors(&material);
        out.push(MaterialEntry {
            label: path.display().to_string(),
            material,
            btf,
            error_per_n,
            energy,
            exact: false,
        });
    }
    Ok(out)
}

/// The environment of `--env`, or the built-in studio map.
pub fn load_env(env: Option<&Path>) -> anyhow::Result<(PathBuf, EnvironmentMap)> {
    match env {
        Some(p) => Ok((
            p.to_path_buf(),
            common::load_environment(p, prt_io::Layout::Auto)?,
        )),
        None => {
            let (path, bytes) = super::shexp::asset("env/studio_512x256.exr")?;
            let (map, _) = prt_io::load_environment_from_bytes(&bytes, &path, &Default::default())
                .with_context(|| format!("loading {}", path.display()))?;
            common::check_environment(&map, &path)?;
            Ok((path, map))
        }
    }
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
    /// The bi-scale materials (same bands), laid out in bands across the receiver.
    pub materials: Vec<Material>,
    /// The material of each receiver triangle.
    pub tri_material: Vec<u8>,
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
    raster: std::sync::Mutex<prt_biscale::render::RasterTarget>,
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
        env_path: &Path,
    ) -> anyhow::Result<Pipeline> {
        let Some(first) = materials.first() else {
            bail!("no material");
        };
        let nb = first.n_bands();
        if materials.iter().any(|m| m.n_bands() != nb) || materials.len() > 255 {
            bail!("the materials of one frame must share their SH bands (at most 255 materials)");
        }
        let light = common::project_sh(&env, nb, env_path)?;
        let rest = scene.pose(0.0).receiver;
        let axis = match scene {
            BiscaleScene::Cloth(_) => 0,
            BiscaleScene::Object { .. } => 1,
        };
        let (lo, hi) = rest.bounding_box().unwrap_or((Vec3::ZERO, Vec3::ONE));
        let k = materials.len();
        let tri_material = rest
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
            materials,
            tri_material,
            env,
            light,
            shexp: Shexp::new(nb),
            background: std::sync::Mutex::new(None),
            order,
            raster: std::sync::Mutex::new(Default::default()),
        })
    }

    /// Poses the scene at `t` and computes the per-vertex lighting (SHEXP).
    pub fn light_frame(&self, t: f32) -> LitFrame {
        self.light_frame_with(t, false)
    }

    /// [`Pipeline::light_frame`]; with `reference`, the lighting by the general-purpose
    /// kernels (`shexp_visibility` + `shadowed_lighting`, receivers in mesh order) instead
    /// of `prt_biscale::render::vertex_lighting` (the same bits, faster).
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
        let lighting = if reference {
            let g = shexp_visibility(&self.shexp, EXP_METHOD, p, n, &posed.spheres);
            shadowed_lighting(&self.shexp.tensor, &self.light, &g)
        } else {
            prt_biscale::render::vertex_lighting(
                &self.shexp,
                EXP_METHOD,
                &self.light,
                p,
                n,
                &posed.spheres,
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
        prt_biscale::shade::shade_normal_mapped(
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
        prt_biscale::render::rasterize(&frame.mesh, camera, width, height, &mut target);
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
            prt_biscale::render::shade_lobes_into(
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
            prt_biscale::render::shade_into(&target, &mut texels, &|tri, bary| {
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
    ) -> anyhow::Result<TruthImages> {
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
        )
        .context("building the reference's ray-casting structure")?;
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

/// The output folder may be written: missing, empty, an earlier `prt biscale` output, or
/// anything with `--force`.
fn check_out(path: &Path, force: bool) -> anyhow::Result<()> {
    if force || !path.exists() {
        return Ok(());
    }
    if !path.is_dir() {
        bail!("--out {} exists and is not a folder", path.display());
    }
    let empty = std::fs::read_dir(path)
        .with_context(|| format!("reading {}", path.display()))?
        .filter_map(Result::ok)
        .all(|e| {
            e.file_name()
                .to_string_lossy()
                .starts_with(".prt-shexp-staging-")
        });
    let earlier = std::fs::read_to_string(path.join("summary.md"))
        .is_ok_and(|s| s.starts_with("# prt biscale"));
    if !empty && !earlier {
        bail!(
            "--out {} is not empty and is not an earlier prt biscale output; pass --force to \
             write into it (only prt biscale's own file names are replaced)",
            path.display()
        );
    }
    Ok(())
}

/// The BTF of the reference: `--btf`, else the RTT's source `btf` (as written, then beside
/// the RTT) if it exists.
fn reference_btf(
    given: Option<&Path>,
    rtt_path: &Path,
    src: &[(String, String)],
    material: &Material,
) -> anyhow::Result<Option<(PathBuf, Btf)>> {
    let path = match given {
        Some(p) => p.to_path_buf(),
        None => match src.iter().find(|(k, _)| k == "btf") {
            Some((_, p)) => {
                let beside = rtt_path
                    .parent()
                    .map(|d| d.join(Path::new(p).file_name().unwrap_or_default()));
                if Path::new(p).exists() {
                    PathBuf::from(p)
                } else if let Some(b) = beside.filter(|b| b.exists()) {
                    b
                } else {
                    eprintln!(
                        "reference: the btf {p} of {} is not there (pass --btf); no error table",
                        rtt_path.display()
                    );
                    return Ok(None);
                }
            }
            None => return Ok(None),
        },
    };
    let (btf, _) = prt_io::btf::read_btf(&path)?;
    let r = &material.rtt;
    if (btf.res_u, btf.res_v, btf.view) != (r.res_u, r.res_v, r.view) {
        bail!(
            "--btf {}: {}x{} texels, views {}, but the rtt has {}x{}, views {}",
            path.display(),
            btf.res_u,
            btf.res_v,
            btf.view.label(),
            r.res_u,
            r.res_v,
            r.view.label()
        );
    }
    Ok(Some((path, btf)))
}

fn image_of(size: (u32, u32), texels: &[[f32; 3]]) -> RgbImage {
    RgbImage {
        width: size.0,
        height: size.1,
        texels: texels.to_vec(),
    }
}

/// Exposure in stops that maps the 95th percentile of the luminance of `px` to 0.9.
fn auto_exposure(px: &[[f32; 3]]) -> f32 {
    let mut lum: Vec<f32> = px
        .iter()
        .map(|c| prt_scene::luminance(*c))
        .filter(|l| *l > 0.0)
        .collect();
    lum.sort_by(f32::total_cmp);
    let p95 = lum.get(lum.len() * 95 / 100).copied().unwrap_or(1.0);
    (0.9 / p95.max(1e-6)).log2()
}

/// Runs `prt biscale`.
pub fn run(args: &Args) -> anyhow::Result<()> {
    if args.truth_frames > args.frames {
        bail!(
            "--truth-frames ({}) must not exceed --frames ({})",
            args.truth_frames,
            args.frames
        );
    }
    check_out(&args.out, args.force)?;
    let t_setup = Instant::now();
    let (env_path, env) = load_env(args.env.as_deref())?;
    let (scene_label, scene) = build_scene(&args.scene, args.spheres)?;
    let mut entries = load_materials(args)?;
    let materials = entries.iter().map(|e| e.material.clone()).collect();
    let pipe = Pipeline::new(scene, materials, env, &env_path)?;
    for e in &mut entries {
        // The pipeline holds the materials; keep only the labels, BTFs and errors here.
        e.material.rtt.coeffs = Vec::new();
    }
    let setup_s = t_setup.elapsed().as_secs_f64();
    for (e, m) in entries.iter().zip(&pipe.materials) {
        eprintln!(
            "material {}: {}x{} texels, {} views, {} bands, {} lobes",
            e.label,
            m.rtt.res_u,
            m.rtt.res_v,
            m.rtt.view.len(),
            m.n_bands(),
            m.lobes.n_lobes
        );
    }
    eprintln!("scene {scene_label}; setup {setup_s:.2} s");
    let out = super::shexp_out::OutputDir::check(&args.out, true)?.begin()?;
    let result = frames(
        args,
        &pipe,
        &entries,
        &out,
        &scene_label,
        &env_path,
        setup_s,
    );
    out.finish(result)
}

#[allow(clippy::too_many_arguments)]
fn frames(
    args: &Args,
    pipe: &Pipeline,
    entries: &[MaterialEntry],
    out: &super::shexp_out::Staging,
    scene_label: &str,
    env_path: &Path,
    setup_s: f64,
) -> anyhow::Result<()> {
    let path = args.path.path();
    let period = pipe.scene.period();
    let btfs: Option<Vec<&Btf>> = entries
        .iter()
        .map(|e| e.btf.as_ref().map(|(_, b)| b))
        .collect();
    let truth_at: Vec<usize> = (0..args.truth_frames)
        .map(|k| k * args.frames / args.truth_frames.max(1))
        .collect();
    let mut camera = None;
    let mut exposure = args.exposure;
    let mut images = Vec::new();
    let mut stages = Vec::new();
    let mut timings = String::from("frame,t_s,pose_ms,vertex_ms,raster_ms,shade_ms,total_ms\n");
    let mut truths: Vec<(usize, TruthImages)> = Vec::new();
    let bar = common::progress_bar("frames", args.frames as u64);
    for k in 0..args.frames {
        let t = period * k as f32 / args.frames as f32;
        let mut frame = pipe.light_frame(t);
        let cam = *camera.get_or_insert_with(|| pipe.camera(&frame, args.width, args.height));
        let img = pipe.render(&mut frame, path, &cam, args.width, args.height);
        let ev = *exposure.get_or_insert_with(|| auto_exposure(&img.texels));
        out.write_png(&format!("frame_{k:04}.png"), &tone_map(&img, ev, 4.0))?;
        images.push(tone_map(&img, ev, 4.0));
        let ms = frame.ms;
        timings.push_str(&format!(
            "{k},{t:.4},{:.3},{:.3},{:.3},{:.3},{:.3}\n",
            ms.pose,
            ms.vertex,
            ms.raster,
            ms.shade,
            ms.total()
        ));
        stages.push(ms);
        if let (true, Some(btfs)) = (truth_at.contains(&k), &btfs) {
            bar.suspend(|| eprintln!("  frame {k}: reference"));
            let s = args.truth_scale;
            let tr = pipe.truth(
                &frame,
                btfs,
                &cam,
                (args.width / s).max(8),
                (args.height / s).max(8),
                args.vis_samples,
                args.truth_env,
            )?;
            truths.push((k, tr));
        }
        bar.inc(1);
    }
    bar.finish_and_clear();
    let views: Vec<prt_io::ImageView> = images.iter().map(Into::into).collect();
    out.write_apng("animation.png", &views, args.fps)?;
    drop(views);
    let ev = exposure.unwrap_or(0.0);
    if let Some((_, tr)) = truths.first() {
        let mut panels: Vec<RgbImage> = ["rtt-lobes", "rtt-rotation", "normal-map", "reference"]
            .iter()
            .map(|n| tone_map(&image_of(tr.size, tr.get(n)), ev, 4.0))
            .collect();
        let diff: Vec<[f32; 3]> = tr
            .get("rtt-lobes")
            .iter()
            .zip(tr.get("reference"))
            .map(|(a, b)| {
                let d = (0..3).map(|c| (a[c] - b[c]).abs()).fold(0.0f32, f32::max);
                [d * 4.0; 3]
            })
            .collect();
        panels.push(tone_map(&image_of(tr.size, &diff), ev, 4.0));
        out.write_png("strip.png", &prt_shexp::demo::side_by_side(&panels))?;
    }
    let mut acc = String::from("frame,error,compared,against,rel_rms,mean_abs,max_abs,mean_ref\n");
    for (k, tr) in &truths {
        for ((what, e), (_, a, b)) in tr.errors().iter().zip(ERROR_ROWS) {
            acc.push_str(&format!(
                "{k},\"{what}\",{a},{b},{:.6},{:.6},{:.6},{:.6}\n",
                e.rel_rms, e.mean_abs, e.max_abs, e.mean_ref
            ));
        }
    }
    out.write_text("timings.csv", &timings)?;
    out.write_text("accuracy.csv", &acc)?;
    let md = summary(
        args,
        pipe,
        entries,
        scene_label,
        env_path,
        setup_s,
        &stages,
        &truths,
    );
    out.write_text("summary.md", &md)?;
    println!("{md}");
    Ok(())
}

fn median(mut v: Vec<f64>) -> f64 {
    if v.is_empty() {
        return 0.0;
    }
    v.sort_by(f64::total_cmp);
    v[v.len() / 2]
}

#[allow(clippy::too_many_arguments)]
fn summary(
    args: &Args,
    pipe: &Pipeline,
    entries: &[MaterialEntry],
    scene_label: &str,
    env_path: &Path,
    setup_s: f64,
    stages: &[StageMs],
    truths: &[(usize, TruthImages)],
) -> String {
    let mut s = String::from("# prt biscale\n\n");
    s.push_str(&format!(
        "- scene: {scene_label}; {} frames at {}x{}, path `{}`\n",
        args.frames,
        args.width,
        args.height,
        args.path.path().name()
    ));
    for (i, (e, m)) in entries.iter().zip(&pipe.materials).enumerate() {
        s.push_str(&format!(
            "- material {}: {} ({}x{} texels, {} view bins, {} bands, {} lobes)\n",
            i + 1,
            e.label,
            m.rtt.res_u,
            m.rtt.res_v,
            m.rtt.view.len(),
            m.n_bands(),
            m.lobes.n_lobes,
        ));
    }
    s.push_str(&format!(
        "- environment: {}; SHEXP HYB, {} threads; setup {setup_s:.2} s\n\n",
        env_path.display(),
        rayon::current_num_threads()
    ));
    s.push_str("## Timing (median per frame, ms)\n\n| pose | per-vertex g, f = g ⋆ L | raster | per-pixel shade | total | frames/s |\n|---|---|---|---|---|---|\n");
    let med = |f: fn(&StageMs) -> f64| median(stages.iter().map(f).collect());
    let total = med(StageMs::total);
    s.push_str(&format!(
        "| {:.2} | {:.2} | {:.2} | {:.2} | {:.2} | {:.1} |\n\n",
        med(|m| m.pose),
        med(|m| m.vertex),
        med(|m| m.raster),
        med(|m| m.shade),
        total,
        1e3 / total.max(1e-9)
    ));
    s.push_str("Frame rates beside the dissertation: `prt bench biscale`.\n\n");
    s.push_str(
        "## Lobe fitting error (eq. 4.7)\n\nE = Σ over (texel, view) cells of ‖B − Σᵢ y(sᵢ) ⊙ Gᵢ‖² \
         (RGB summed); relative = E / Σ‖B‖². *fit*: from the fit itself; *kept axes*: the first N \
         lobes of the file with re-solved ZH coefficients (an upper bound on an N-lobe fit; \
         `prt btf fit` prints the fit's own E per N).\n\n| material | N | E | mean E per cell | relative | source |\n|---|---|---|---|---|---|\n",
    );
    for (e, m) in entries.iter().zip(&pipe.materials) {
        let cells = m.rtt.n_cells().max(1) as f64;
        for (n, err) in e.error_per_n.iter().enumerate() {
            s.push_str(&format!(
                "| {} | {} | {:.4e} | {:.3e} | {:.3e} | {} |\n",
                e.label,
                n + 1,
                err,
                err / cells,
                err / e.energy.max(1e-30),
                if e.exact { "fit" } else { "kept axes" }
            ));
        }
    }
    s.push_str("\n## Error against the BTF reference\n\n");
    let labels: Vec<String> = entries
        .iter()
        .map(|e| {
            e.btf
                .as_ref()
                .map_or("?".into(), |(p, _)| p.display().to_string())
        })
        .collect();
    match entries.iter().all(|e| e.btf.is_some()) {
        false => s.push_str("No reference: pass `--btf` (the BTF each RTT was fitted from).\n"),
        true => {
            let p = labels.join(", ");
            s.push_str(&format!(
                "Reference: {} directly against the environment box-filtered onto {}×{} lat-long cells \
                 (one ray per cell above the horizon per pixel, each cell's power in the BTF light bin \
                 of its direction), visibility ray-cast against the true geometry (the receiver's \
                 triangles{}); ray-traced g from {} rays per vertex. Images at 1/{} size; relative RMS \
                 over receiver pixels. Rows: lobe fitting = eq. 4.5 against the full RTT rotated \
                 exactly (same SHEXP f); macro visibility = SHEXP g against g projected from ray casting \
                 (full RTT both); SH truncation = full RTT with ray-traced g against the reference \
                 (n-band truncation of the BTF's light response, of g, of L and of their product).\n\n",
                p,
                args.truth_env,
                args.truth_env / 2,
                if matches!(pipe.scene, BiscaleScene::Cloth(_)) { " and the sphere" } else { "" },
                args.vis_samples,
                args.truth_scale
            ));
            s.push_str("| frame | error | rel. RMS | mean abs | max abs | mean reference |\n|---|---|---|---|---|---|\n");
            for (k, tr) in truths {
                for (what, e) in tr.errors() {
                    s.push_str(&format!(
                        "| {k} | {what} | {:.4} | {:.4} | {:.4} | {:.4} |\n",
                        e.rel_rms, e.mean_abs, e.max_abs, e.mean_ref
                    ));
                }
            }
            if let Some((_, tr)) = truths.first() {
                s.push_str(&format!(
                    "\nReference time {:.1} s. `strip.png`: RTT lobes | full RTT rotation | normal map | \
                     BTF reference | 4 × |lobes − reference|.\n",
                    tr.seconds
                ));
            }
        }
    }
    s
}
