//! `prt render`: an image of a mesh under an environment map, by the reference path tracer
//! or by classic PRT (per-vertex transfer, relit and rasterized).
//!
//! Also holds what `prt shade-vertices` shares with it: scene loading, the ground plane,
//! transfer bakes with a progress bar.

use std::path::{Path, PathBuf};
use std::time::Instant;

use anyhow::{Context, bail};
use glam::Vec3;
use prt_accel::{Backend, Bvh, Geometry};
use prt_render::{
    Background, EnvLight, PathConfig, PathTracerInputs, RasterConfig, frame_bounds, render_raster,
    render_reference,
};
use prt_scene::{Camera, EnvironmentMap, Material, MaterialKind, RgbImage, TriangleMesh};
use prt_transfer::{TransferBake, TransferConfig, TransferKind};

/// How `prt render` computes the image.
#[derive(Clone, Copy, Debug, PartialEq, Eq, clap::ValueEnum)]
pub enum RenderMethod {
    /// Path-traced reference (environment importance sampling, NEE + MIS, `--max-depth`).
    Reference,
    /// PRT with unshadowed (cosine-only) transfer.
    PrtUnshadowed,
    /// PRT with self-shadowed transfer (ray-cast visibility).
    PrtShadowed,
    /// PRT with shadowed transfer plus `--bounces` diffuse interreflection bounces.
    PrtInterreflected,
}

/// Environment-map pixel layouts accepted by `--env-layout`.
#[derive(Clone, Copy, Debug, PartialEq, Eq, clap::ValueEnum)]
pub enum EnvLayout {
    /// Guess from the aspect ratio (2:1 lat-long, 1:1 probe, 3:4 cross, 6:1 strip).
    Auto,
    /// Equirectangular (OpenEXR / Mitsuba 3 orientation).
    Latlong,
    /// Angular light probe.
    Probe,
    /// Vertical cross.
    Cross,
    /// Six faces in a row or column.
    Strip,
}

/// Scene options shared by `render` and `shade-vertices`.
#[derive(clap::Args, Clone, Debug)]
pub struct SceneArgs {
    /// Triangle mesh: OBJ, PLY (.ply.gz too), OFF or glTF.
    #[arg(long)]
    pub mesh: PathBuf,
    /// Environment map: OpenEXR or Radiance .hdr.
    #[arg(long)]
    pub env: PathBuf,
    /// Pixel layout of the environment map.
    #[arg(long, value_enum, default_value = "auto")]
    pub env_layout: EnvLayout,
    /// Add a ground plane: a square at the mesh's lowest y, centred under its bounding box,
    /// half side 2 × the box diagonal, 64 × 64 quads (same albedo), normal +Y.
    #[arg(long)]
    pub ground_plane: bool,
    /// Diffuse albedo of every surface (PRT bounces and shading; path-tracer material), 0 to 1.
    #[arg(long, default_value_t = 0.7, value_parser = super::common::in_range(0.0f32, 1.0))]
    pub albedo: f32,
    /// SH band count for PRT methods (1-8; n² coefficients).
    #[arg(long, default_value_t = 6, value_parser = clap::value_parser!(u32).range(1..=8))]
    pub bands: u32,
    /// Interreflection bounces for the *-interreflected methods (at most 64).
    #[arg(long, default_value_t = 2, value_parser = clap::value_parser!(u32).range(0..=64))]
    pub bounces: u32,
    /// Seed of every Monte Carlo estimate.
    #[arg(long, default_value_t = 0)]
    pub seed: u64,
    /// Ray origin offset along normals, as a fraction of the mesh's bounding-box diagonal
    /// (0 to 1).
    #[arg(long, default_value_t = prt_scene::RAY_OFFSET_REL, value_parser = super::common::in_range(0.0f32, 1.0))]
    pub ray_offset: f32,
}

/// Arguments of `prt render`.
#[derive(clap::Args, Debug)]
pub struct Args {
    #[command(flatten)]
    pub scene: SceneArgs,
    /// How to compute the image.
    #[arg(long, value_enum, default_value = "reference")]
    pub method: RenderMethod,
    /// Samples per pixel of the reference path tracer (1 to 2²⁰).
    #[arg(long, default_value_t = 64, value_parser = super::common::in_range(1u32, 1 << 20))]
    pub spp: u32,
    /// Ray samples per vertex of the PRT transfer bake (1 to 2²⁰).
    #[arg(long, default_value_t = 256, value_parser = super::common::in_range(1u32, 1 << 20))]
    pub samples: u32,
    /// Path-tracer surface interactions: 1 = direct light only (Mitsuba max_depth 2), at most 64.
    #[arg(long, default_value_t = 1, value_parser = clap::value_parser!(u32).range(1..=64))]
    pub max_depth: u32,
    /// Image width in pixels.
    #[arg(long, default_value_t = 512)]
    pub width: u32,
    /// Image height in pixels.
    #[arg(long, default_value_t = 512)]
    pub height: u32,
    /// Camera as `eye=x,y,z:target=x,y,z:fov=deg[:up=x,y,z]` (fov is the full vertical
    /// angle); any part left out comes from the default camera, which frames the mesh's
    /// bounding box from the front (+Z), slightly above.
    #[arg(long)]
    pub camera: Option<String>,
    /// Camera position `x,y,z` (overrides --camera's eye).
    #[arg(long, allow_hyphen_values = true)]
    pub eye: Option<String>,
    /// Point looked at `x,y,z` (overrides --camera's target).
    #[arg(long, allow_hyphen_values = true)]
    pub target: Option<String>,
    /// Up direction `x,y,z` (default 0,1,0).
    #[arg(long, allow_hyphen_values = true)]
    pub up: Option<String>,
    /// Full vertical field of view in degrees (default 40).
    #[arg(long)]
    pub fov: Option<f32>,
    /// Exposure in stops applied before writing (2^ev scale).
    #[arg(long, default_value_t = 0.0, allow_hyphen_values = true, value_parser = super::common::finite)]
    pub exposure: f32,
    /// Rasterizer samples per pixel axis for PRT methods (box filter), 1 to 8.
    #[arg(long, default_value_t = 3, value_parser = clap::value_parser!(u32).range(1..=8))]
    pub supersample: u32,
    /// Output image: .png (8-bit sRGB), .exr (linear float) or .hdr.
    #[arg(long)]
    pub out: PathBuf,
}

/// A loaded scene: the mesh (with the ground plane appended when asked) and the light.
pub struct LoadedInputs {
    /// Mesh, then ground plane.
    pub mesh: TriangleMesh,
    /// Vertices of the mesh before the ground plane was appended.
    pub n_mesh_vertices: usize,
    /// Bounding box of the mesh alone.
    pub bounds: (Vec3, Vec3),
    /// Ray casting over `mesh`.
    pub accel: Bvh,
    /// The environment map, lat-long.
    pub env: EnvironmentMap,
}

pub use super::common::progress_bar;

fn layout(l: EnvLayout) -> prt_io::Layout {
    match l {
        EnvLayout::Auto => prt_io::Layout::Auto,
        EnvLayout::Latlong => prt_io::Layout::LatLong,
        EnvLayout::Probe => prt_io::Layout::Probe,
        EnvLayout::Cross => prt_io::Layout::VerticalCross,
        EnvLayout::Strip => prt_io::Layout::CubeStrip,
    }
}

/// Loads mesh and environment, appends the ground plane, builds the accel scene.
pub fn load_scene(args: &SceneArgs) -> anyhow::Result<LoadedInputs> {
    let t0 = Instant::now();
    let mesh = super::common::load_mesh(&args.mesh).context("loading the mesh")?;
    let env = super::common::load_environment(&args.env, layout(args.env_layout))
        .context("loading the environment map")?;
    let bounds = mesh
        .bounding_box()
        .with_context(|| format!("mesh {} has no vertices", args.mesh.display()))?;
    let n_mesh_vertices = mesh.n_vertices();
    let mesh = if args.ground_plane {
        let g = prt_scene::ground_grid_under(bounds, 64);
        let (lo, hi) = g.bounding_box().unwrap_or(bounds);
        eprintln!(
            "ground plane: y = {:.6}, x in [{:.6}, {:.6}], z in [{:.6}, {:.6}]",
            lo.y, lo.x, hi.x, lo.z, hi.z
        );
        let mut mesh = mesh;
        mesh.append(&g);
        mesh
    } else {
        mesh
    };
    let accel = Bvh::build(
        &Geometry {
            positions: &mesh.positions,
            triangles: &mesh.triangles,
            spheres: &[],
        },
        Backend::Obvhs,
    )
    .with_context(|| format!("building the ray-casting scene of {}", args.mesh.display()))?;
    eprintln!(
        "scene: {} vertices, {} triangles; environment {}x{}; loaded in {:.2} s",
        mesh.n_vertices(),
        mesh.n_triangles(),
        env.width,
        env.height,
        t0.elapsed().as_secs_f64()
    );
    Ok(LoadedInputs {
        mesh,
        n_mesh_vertices,
        bounds,
        accel,
        env,
    })
}

/// The absolute ray offset of `--ray-offset`: relative to the bounding-box diagonal of the
/// loaded mesh (before `--ground-plane` is appended; a mesh file that contains its own
/// ground counts whole, as the Mitsuba validation assumes).
/// The default `rel` is `prt_scene::RAY_OFFSET_REL`, which makes this
/// `prt_scene::ray_offset_for_bounds`; the floor is `prt_scene::RAY_OFFSET_MIN` either way.
pub fn ray_offset(scene: &LoadedInputs, rel: f32) -> f32 {
    let (lo, hi) = scene.bounds;
    (rel * (hi - lo).length()).max(prt_scene::RAY_OFFSET_MIN)
}

/// Bakes transfer vectors of `kind` over the whole scene mesh with a progress bar.
pub fn bake(
    scene: &LoadedInputs,
    args: &SceneArgs,
    kind: TransferKind,
    n_samples: u32,
) -> TransferBake {
    let config = TransferConfig {
        n_bands: args.bands as usize,
        kind,
        n_samples,
        seed: args.seed,
        albedo: args.albedo,
        ray_offset: Some(ray_offset(scene, args.ray_offset)),
        ..TransferConfig::default()
    };
    let t0 = Instant::now();
    let bar = progress_bar("bake", 1);
    let cb = |done: usize, total: usize| {
        bar.set_length(total as u64);
        bar.set_position(done as u64);
    };
    let bake = prt_transfer::bake_transfer(&scene.mesh, &scene.accel, &config, &cb);
    bar.finish_and_clear();
    eprintln!(
        "bake: {} transfer, {} bands, {} samples/vertex, {} vertices in {:.2} s",
        kind.name(),
        args.bands,
        n_samples,
        scene.mesh.n_vertices(),
        t0.elapsed().as_secs_f64()
    );
    bake
}

fn parse_vec3(s: &str, what: &str) -> anyhow::Result<Vec3> {
    let v: Vec<f32> = s
        .split(',')
        .map(|x| x.trim().parse::<f32>())
        .collect::<Result<_, _>>()
        .with_context(|| format!("{what}: expected x,y,z, got `{s}`"))?;
    if v.len() != 3 || v.iter().any(|x| !x.is_finite()) {
        bail!("{what}: expected three finite numbers x,y,z, got `{s}`");
    }
    Ok(Vec3::new(v[0], v[1], v[2]))
}

/// The camera of `--camera` / `--eye` / `--target` / `--up` / `--fov` over the default one.
pub fn camera(args: &Args, bounds: (Vec3, Vec3)) -> anyhow::Result<Camera> {
    let aspect = args.width as f32 / args.height as f32;
    let mut fov = 40.0f32;
    let (mut eye, mut target, mut up) = (None, None, Vec3::Y);
    if let Some(spec) = &args.camera {
        for part in spec.split(':').filter(|p| !p.is_empty()) {
            let (k, v) = part
                .split_once('=')
                .with_context(|| format!("--camera: expected key=value, got `{part}`"))?;
            match k.trim() {
                "eye" => eye = Some(parse_vec3(v, "--camera eye")?),
                "target" => target = Some(parse_vec3(v, "--camera target")?),
                "up" => up = parse_vec3(v, "--camera up")?,
                "fov" => {
                    fov = v
                        .trim()
                        .parse()
                        .with_context(|| format!("--camera fov: not a number: `{v}`"))?
                }
                other => bail!("--camera: unknown key `{other}` (expected eye, target, up, fov)"),
            }
        }
    }
    if let Some(e) = &args.eye {
        eye = Some(parse_vec3(e, "--eye")?);
    }
    if let Some(t) = &args.target {
        target = Some(parse_vec3(t, "--target")?);
    }
    if let Some(u) = &args.up {
        up = parse_vec3(u, "--up")?;
    }
    if let Some(f) = args.fov {
        fov = super::common::check_finite("--fov", f)?;
    }
    if !(fov > 0.0 && fov < 180.0) {
        bail!("field of view must be in (0, 180) degrees, got {fov}");
    }
    let default = frame_bounds(bounds, fov, aspect);
    let cam = Camera {
        eye: eye.unwrap_or(default.eye),
        target: target.unwrap_or(default.target),
        up,
        vfov_deg: fov,
    };
    if (cam.target - cam.eye).length() < 1e-9 {
        bail!("camera eye and target coincide");
    }
    if (cam.target - cam.eye)
        .normalize()
        .cross(up.normalize_or_zero())
        .length()
        < 1e-6
    {
        bail!("camera up direction is parallel to the view direction");
    }
    Ok(cam)
}

/// Writes a linear image (after exposure) as PNG, EXR or HDR by extension.
pub fn write_image(path: &Path, image: &RgbImage, exposure_ev: f32) -> anyhow::Result<()> {
    let img = prt_render::expose(image, exposure_ev);
    let ext = path
        .extension()
        .and_then(|e| e.to_str())
        .unwrap_or("")
        .to_ascii_lowercase();
    match ext.as_str() {
        "png" => prt_io::write_png_srgb(path, &img),
        "exr" => prt_io::write_exr(path, &img),
        "hdr" => prt_io::write_hdr(path, &img),
        _ => bail!(
            "{}: unknown image extension (expected .png, .exr or .hdr)",
            path.display()
        ),
    }
    .context("writing the image")
}

/// Fails early (before any computation) when the output's folder does not exist or the
/// output names a folder.
pub fn check_out_path(path: &Path) -> anyhow::Result<()> {
    if path.is_dir() {
        bail!("{}: output is a folder, not a file", path.display());
    }
    let parent = path
        .parent()
        .filter(|p| !p.as_os_str().is_empty())
        .unwrap_or(Path::new("."));
    if !parent.is_dir() {
        bail!(
            "{}: the output folder {} does not exist",
            path.display(),
            parent.display()
        );
    }
    Ok(())
}

/// Largest raster work area, `width · height · supersample²` samples (≈ 1 GiB of coverage).
pub const MAX_RASTER_SAMPLES: u64 = 1 << 27;

pub(crate) fn check_out_extension(path: &Path, allowed: &[&str]) -> anyhow::Result<()> {
    let ext = path
        .extension()
        .and_then(|e| e.to_str())
        .unwrap_or("")
        .to_ascii_lowercase();
    if !allowed.contains(&ext.as_str()) {
        let list: Vec<String> = allowed.iter().map(|e| format!(".{e}")).collect();
        bail!("{}: output must end in {}", path.display(), list.join(", "));
    }
    Ok(())
}

/// Runs `prt render`.
pub fn run(args: &Args) -> anyhow::Result<()> {
    check_out_extension(&args.out, &["png", "exr", "hdr"])?;
    check_out_path(&args.out)?;
    super::common::check_range("--width", args.width, 1..=16384)?;
    super::common::check_range("--height", args.height, 1..=16384)?;
    let samples =
        u64::from(args.width) * u64::from(args.height) * u64::from(args.supersample).pow(2);
    if samples > MAX_RASTER_SAMPLES {
        bail!(
            "{}x{} with --supersample {} needs {samples} raster samples, more than {MAX_RASTER_SAMPLES}: lower the size or the supersampling",
            args.width,
            args.height,
            args.supersample
        );
    }
    let scene = load_scene(&args.scene)?;
    let cam = camera(args, scene.bounds)?;
    eprintln!(
        "camera: eye={},{},{}:target={},{},{}:fov={}",
        cam.eye.x, cam.eye.y, cam.eye.z, cam.target.x, cam.target.y, cam.target.z, cam.vfov_deg
    );
    let t0 = Instant::now();
    let image = match args.method {
        RenderMethod::Reference => {
            let env = EnvLight::new(&scene.env);
            let materials = [Material {
                albedo: Vec3::splat(args.scene.albedo),
                kind: MaterialKind::Diffuse,
                ..Material::default()
            }];
            let rs = PathTracerInputs {
                mesh: &scene.mesh,
                accel: &scene.accel,
                materials: &materials,
                triangle_materials: &[],
                env: &env,
            };
            let config = PathConfig {
                width: args.width,
                height: args.height,
                camera: cam,
                spp: args.spp,
                max_depth: args.max_depth,
                seed: args.scene.seed,
                ray_offset: Some(ray_offset(&scene, args.scene.ray_offset)),
                ..PathConfig::default()
            };
            let bar = progress_bar("render", u64::from(args.height));
            let img = render_reference(&rs, &config, &|d, _| bar.set_position(d as u64));
            bar.finish_and_clear();
            let secs = t0.elapsed().as_secs_f64();
            let n = f64::from(args.width) * f64::from(args.height) * f64::from(config.spp);
            eprintln!(
                "reference: {}x{} at {} spp, max depth {} in {secs:.2} s ({:.3} Msamples/s)",
                args.width,
                args.height,
                config.spp,
                config.max_depth,
                n / secs / 1e6
            );
            img
        }
        method => {
            let kind = match method {
                RenderMethod::PrtUnshadowed => TransferKind::Unshadowed,
                RenderMethod::PrtShadowed => TransferKind::Shadowed,
                _ => TransferKind::Interreflected {
                    n_bounces: args.scene.bounces,
                },
            };
            let bake = bake(&scene, &args.scene, kind, args.samples);
            let light =
                super::common::project_sh(&scene.env, args.scene.bands as usize, &args.scene.env)?;
            let t1 = Instant::now();
            let colors = prt_transfer::shade_vertices(&bake, &light);
            let relight_ms = t1.elapsed().as_secs_f64() * 1e3;
            let config = RasterConfig {
                width: args.width,
                height: args.height,
                camera: cam,
                near: 1e-4 * (scene.bounds.1 - scene.bounds.0).length().max(1e-6),
                supersample: args.supersample,
                ..RasterConfig::default()
            };
            let t2 = Instant::now();
            let img = render_raster(
                &scene.mesh,
                Some(&colors),
                &config,
                &Background::Environment(&scene.env),
                &|f| f.color.max(Vec3::ZERO).to_array(),
            );
            eprintln!(
                "prt: relit {} vertices in {relight_ms:.2} ms, rasterized {}x{} (x{} supersampling) in {:.1} ms",
                colors.len(),
                args.width,
                args.height,
                config.supersample,
                t2.elapsed().as_secs_f64() * 1e3
            );
            img
        }
    };
    write_image(&args.out, &image, args.exposure)?;
    eprintln!("wrote {}", args.out.display());
    Ok(())
}
