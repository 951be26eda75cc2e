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
//! The frame driver is `prt_biscale::pipeline::Pipeline`, shared with `prt bench biscale`
//! and the viewer's bi-scale mode.

use std::path::{Path, PathBuf};
use std::time::Instant;

use super::common::median;

use anyhow::{Context, bail};
use prt_biscale::btf::Btf;
use prt_biscale::frame::{Material, ShadePath};
use prt_biscale::pipeline::{
    ERROR_ROWS, MaterialEntry, Pipeline, StageMs, TruthImages, auto_exposure, builtin_materials,
    truncation_errors,
};
use prt_biscale::scenes::{BiscaleScene, ClothConfig, cylindrical_uvs};
use prt_render::tone_map;
use prt_scene::{EnvironmentMap, RgbImage};

use super::common;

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
    let pipe = Pipeline::new(scene, materials, env)
        .with_context(|| format!("lighting from {}", env_path.display()))?;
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
