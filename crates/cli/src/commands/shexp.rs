//! `prt shexp`: the SHEXP demo on a dynamic scene, as glue around `prt_shexp::ShexpScene`:
//! flags → demo scene (`prt_deform::scenes`) → sphere fits → frames, images, CSVs, summary.
//!
//! Outputs in `--out DIR`: `frame_NNNN.png`, `timings.csv` (one row per frame),
//! `accuracy.csv` (one row per method and truth frame) and `summary.md`. They are written
//! into a hidden staging folder inside `DIR` and moved in only when all are complete, so
//! `DIR` never holds a partial or mixed set. `DIR` may be missing, empty, or hold an
//! earlier `prt shexp` output (recognised by its `summary.md`), whose outputs are then
//! replaced; any other non-empty folder is refused unless `--force` (which replaces only
//! this command's own file names and leaves other files alone). Nothing is created when
//! the flags, the environment map or the scene fail.
//!
//! The demo meshes and the default environment map are embedded in the binary; with
//! `PRT_ASSETS=DIR` set they are read from `DIR/meshes/…` and `DIR/env/…` instead.

use anyhow::{Context, bail};
use glam::Vec3;
use prt_deform::scenes::{BendConfig, MovingObjectsConfig, bending, moving_objects, mvc_deform};
use prt_render::{Background, RasterConfig, frame_bounds, render_raster};
use prt_scene::{AnimatedScene, Motion, TriangleMesh};
use prt_shexp::{ShadeOptions, ShexpScene, TruthSettings};
use prt_sphereset::{OctreeConfig, VariationalConfig, fit_octree, fit_variational};
use std::path::{Path, PathBuf};

use super::common;

/// The embedded demo assets: (name under `assets/`, bytes).
const ASSETS: [(&str, &[u8]); 4] = [
    (
        "meshes/bunny_1839v.obj",
        include_bytes!("../../../../assets/meshes/bunny_1839v.obj"),
    ),
    (
        "meshes/teapot_792v.obj",
        include_bytes!("../../../../assets/meshes/teapot_792v.obj"),
    ),
    (
        "meshes/elephant.off",
        include_bytes!("../../../../assets/meshes/elephant.off"),
    ),
    (
        "env/studio_512x256.exr",
        include_bytes!("../../../../assets/env/studio_512x256.exr"),
    ),
];

/// The scenes `prt shexp` knows by name.
#[derive(Clone, Copy, Debug, PartialEq, Eq, clap::ValueEnum)]
pub enum SceneName {
    /// Bunny, teapot and elephant moving rigidly over a ground plane.
    MovingObjects,
    /// The elephant skinned to a 3-bone chain, swaying (linear blend skinning).
    Bending,
    /// The elephant deformed by a twist-and-wave field, spheres bound by mean value coordinates.
    MvcDeform,
}

/// The `--method` values: the names of `prt_shexp::METHOD_NAMES`, with their descriptions.
fn method_names() -> clap::builder::PossibleValuesParser {
    prt_shexp::METHOD_NAMES
        .iter()
        .map(|(name, help)| clap::builder::PossibleValue::new(*name).help(*help))
        .collect::<Vec<_>>()
        .into()
}

/// Arguments of `prt shexp`.
#[derive(clap::Args, Debug)]
#[command(
    long_about = "Runs SHEXP soft shadows (Ren et al. 2006) on a built-in dynamic scene: sphere \
sets are fitted to each moving object in its rest pose, carried by its motion (rigid, skinned, or mean \
value coordinates), and every vertex of every object and of the ground is shaded each frame under the \
environment's windowed SH lighting. Writes PNG frames, per-frame timings and an accuracy summary against \
ray-cast ground truth into --out (a missing or empty folder, or an earlier prt shexp output, whose files \
are replaced; any other folder needs --force). The demo assets are built in (PRT_ASSETS=DIR overrides)."
)]
pub struct Args {
    /// Built-in scene.
    #[arg(long, value_enum, default_value = "moving-objects")]
    pub scene: SceneName,
    /// Environment map (lat-long EXR or HDR); default: the built-in `studio_512x256.exr`.
    #[arg(long)]
    pub env: Option<PathBuf>,
    /// SH band count n (n² coefficients).
    #[arg(long, default_value_t = 4, value_parser = common::in_range(2usize, prt_sh::MAX_BANDS))]
    pub bands: usize,
    /// Shading method of the frames.
    #[arg(long, default_value = "hyb", value_parser = method_names())]
    pub method: String,
    /// Number of frames, evenly spaced over one period of the scene's motion.
    #[arg(long, default_value_t = 24, value_parser = common::in_range(1usize, 100_000))]
    pub frames: usize,
    /// Spheres fitted to each moving object (variational; octree if that fails).
    #[arg(long, default_value_t = 32, value_parser = common::in_range(1usize, 4096))]
    pub spheres: usize,
    /// Frames at which every method is measured against ray-cast ground truth (0 to --frames).
    #[arg(long, default_value_t = 2)]
    pub truth_frames: usize,
    /// Receivers sampled for the ground truth (every k-th vertex).
    #[arg(long, default_value_t = 1500, value_parser = common::in_range(1usize, 10_000_000))]
    pub truth_receivers: usize,
    /// Rays per receiver for the ground truth.
    #[arg(long, default_value_t = 1024, value_parser = common::in_range(1usize, 1 << 20))]
    pub truth_samples: usize,
    /// Image width in pixels.
    #[arg(long, default_value_t = 480, value_parser = common::in_range(1u32, 16384))]
    pub width: u32,
    /// Image height in pixels.
    #[arg(long, default_value_t = 320, value_parser = common::in_range(1u32, 16384))]
    pub height: u32,
    /// Diffuse albedo of every surface.
    #[arg(long, default_value_t = 0.7, value_parser = common::in_range(0.0f32, 1.0))]
    pub albedo: f32,
    /// Exposure in stops before sRGB encoding (finite); by default chosen on the first frame
    /// so that the 95th percentile of the vertex radiance maps to 0.9.
    #[arg(long, value_parser = common::finite, allow_hyphen_values = true)]
    pub exposure: Option<f32>,
    /// Hierarchical culling: a sphere tree cut per receiver cluster (SHEXP methods only).
    #[arg(long)]
    pub hierarchy: bool,
    /// Bake the exact self-visibility of rigid objects (as SH logs) and use it instead of
    /// their own spheres for their own receivers (SHEXP methods only).
    #[arg(long)]
    pub self_visibility: bool,
    /// Rays per vertex of the self-visibility bake.
    #[arg(long, default_value_t = 1024, value_parser = common::in_range(1usize, 1 << 20))]
    pub self_visibility_samples: usize,
    /// Write into a non-empty folder that is not an earlier `prt shexp` output.
    #[arg(long)]
    pub force: bool,
    /// Output folder (created if missing).
    #[arg(long)]
    pub out: PathBuf,
}

/// The bytes of asset `name`: from `PRT_ASSETS` when it is set, else the embedded copy.
fn asset(name: &str) -> anyhow::Result<(PathBuf, std::borrow::Cow<'static, [u8]>)> {
    if let Some(dir) = std::env::var_os("PRT_ASSETS") {
        let path = Path::new(&dir).join(name);
        let bytes = std::fs::read(&path)
            .with_context(|| format!("reading {} (PRT_ASSETS)", path.display()))?;
        return Ok((path, bytes.into()));
    }
    let (_, bytes) = ASSETS
        .iter()
        .find(|(n, _)| *n == name)
        .context("no such asset")?;
    Ok((PathBuf::from(format!("<built-in>/{name}")), (*bytes).into()))
}

fn demo_mesh(name: &str) -> anyhow::Result<(String, TriangleMesh)> {
    let (path, bytes) = asset(&format!("meshes/{name}"))?;
    let format = prt_io::MeshFormat::from_path(&path).context("demo mesh format")?;
    let mesh = prt_io::load_mesh_from_bytes(&bytes, format, &path, &Default::default())
        .with_context(|| format!("loading {}", path.display()))?;
    let stem = name.split('.').next().unwrap_or(name).to_string();
    Ok((stem, mesh))
}

fn build_scene(name: SceneName) -> anyhow::Result<AnimatedScene> {
    let mut scene = match name {
        SceneName::MovingObjects => {
            let meshes = ["bunny_1839v.obj", "teapot_792v.obj", "elephant.off"]
                .map(demo_mesh)
                .into_iter()
                .collect::<anyhow::Result<Vec<_>>>()?;
            // Closer orbits than the default, so that the objects shadow each other.
            let config = MovingObjectsConfig {
                object_size: 0.75,
                orbit_step: 1.1,
                ground_cells: 96,
                ..MovingObjectsConfig::default()
            };
            moving_objects(&meshes, &config)
        }
        SceneName::Bending => bending(
            "elephant",
            &demo_mesh("elephant.off")?.1,
            &BendConfig::default(),
        ),
        SceneName::MvcDeform => mvc_deform(
            "elephant",
            &demo_mesh("elephant.off")?.1,
            &BendConfig::default(),
        ),
    };
    // Scenes of one object get a ground to receive its shadow.
    prt_deform::scenes::add_ground(&mut scene, 128);
    Ok(scene)
}

fn fit_spheres(mesh: &TriangleMesh, n: usize, name: &str) -> anyhow::Result<Vec<prt_geom::Sphere>> {
    let config = VariationalConfig {
        n_spheres: n,
        ..VariationalConfig::default()
    };
    let set = match fit_variational(mesh, &config, &|_, _| {}) {
        Ok(s) => s,
        Err(e) => {
            eprintln!("  {name}: variational fit failed ({e}); using the octree sphere set");
            fit_octree(
                mesh,
                &OctreeConfig {
                    n_spheres: n,
                    ..OctreeConfig::default()
                },
            )
            .map_err(|e| anyhow::anyhow!("fitting spheres to {name}: {e}"))?
        }
    };
    Ok(set.spheres)
}

/// The flags that contradict each other, checked before anything is loaded or created.
fn check_args(args: &Args) -> anyhow::Result<ShadeOptions> {
    if args.truth_frames > args.frames {
        bail!(
            "--truth-frames ({}) must not exceed --frames ({})",
            args.truth_frames,
            args.frames
        );
    }
    common::check_product(
        "--width × --height",
        u64::from(args.width) * 4,
        u64::from(args.height),
        super::render::MAX_RASTER_SAMPLES,
    )?;
    let method = prt_shexp::method_by_name(&args.method).context("unknown --method")?;
    let options = ShadeOptions {
        hierarchy: args.hierarchy,
        self_visibility: args.self_visibility,
        ..ShadeOptions::new(method, args.bands)
    };
    options
        .check()
        .map_err(|e| anyhow::anyhow!("--method {}: {e}", args.method))?;
    Ok(options)
}

/// Runs `prt shexp`.
pub fn run(args: &Args) -> anyhow::Result<()> {
    let options = check_args(args)?;
    let out = super::shexp_out::OutputDir::check(&args.out, args.force)?;
    let t_setup = std::time::Instant::now();
    let (env_path, env) = match &args.env {
        Some(p) => (
            p.clone(),
            common::load_environment(p, prt_io::Layout::Auto)?,
        ),
        None => {
            let (path, bytes) = asset("env/studio_512x256.exr")?;
            let (map, _) = prt_io::load_environment_from_bytes(&bytes, &path, &Default::default())
                .with_context(|| format!("loading {}", path.display()))?;
            common::check_environment(&map, &path)?;
            (path, map)
        }
    };
    let light = common::project_sh(&env, args.bands, &env_path)?;
    let scene = build_scene(args.scene)?;
    eprintln!(
        "scene {:?}: {} objects, fitting {} spheres per moving object",
        args.scene,
        scene.objects.len(),
        args.spheres
    );
    let mut shexp = ShexpScene::new(scene.clone(), light);
    for (i, o) in scene.objects.iter().enumerate() {
        if o.motion.is_static() {
            continue;
        }
        let spheres = fit_spheres(&o.mesh, args.spheres, &o.name)?;
        eprintln!("  {}: {} spheres", o.name, spheres.len());
        shexp.bind_spheres(i, &spheres)?;
        if args.self_visibility && matches!(o.motion, Motion::Rigid(_)) {
            shexp.bake_self_visibility(i, args.bands, args.self_visibility_samples, 11)?;
        }
    }
    let setup_s = t_setup.elapsed().as_secs_f64();
    let out = out.begin()?;
    let result = render_frames(args, &options, &shexp, &env, &out, setup_s, &env_path);
    out.finish(result)
}

fn render_frames(
    args: &Args,
    options: &ShadeOptions,
    shexp: &ShexpScene,
    env: &prt_scene::EnvironmentMap,
    out: &super::shexp_out::Staging,
    setup_s: f64,
    env_path: &Path,
) -> anyhow::Result<()> {
    let scene = shexp.scene();
    let truth_at: Vec<usize> = (0..args.truth_frames)
        .map(|k| k * args.frames / args.truth_frames)
        .collect();
    let mut timings = String::from("frame,t_s,n_receivers,n_spheres,pose_ms,shade_ms,raster_ms\n");
    let mut accuracy =
        String::from("frame,method,rel_rms_vs_mesh,rel_rms_vs_spheres,mean_ratio_vs_mesh\n");
    let (mut shade_times, mut camera) = (Vec::new(), None);
    let bar = common::progress_bar("frames", args.frames as u64);
    for frame in 0..args.frames {
        let t = scene.period * frame as f32 / args.frames as f32;
        let shaded = shexp.shade(t, options)?;
        shade_times.push(shaded.shade_s * 1e3);
        let t2 = std::time::Instant::now();
        let merged = shaded.merged_mesh(scene);
        let colors: Vec<[f32; 3]> = shaded
            .merged_radiance()
            .iter()
            .map(|c| c.map(|x| (x * args.albedo).max(0.0)))
            .collect();
        let (cam, exposure) = *camera.get_or_insert_with(|| {
            // Frame the moving objects (not the whole ground), seen from the front and above.
            let (lo, hi) = shaded
                .moving_bounds(scene)
                .unwrap_or((-Vec3::ONE, Vec3::ONE));
            let (lo, hi) = (lo - 0.1 * (hi - lo), hi + 0.1 * (hi - lo));
            let mut c = frame_bounds((lo, hi), 40.0, args.width as f32 / args.height as f32);
            c.eye = c.target + Vec3::new(0.0, 0.75, 1.0).normalize() * (c.eye - c.target).length();
            let exposure = args.exposure.unwrap_or_else(|| {
                let mut lum: Vec<f32> = colors.iter().map(|c| prt_scene::luminance(*c)).collect();
                lum.sort_by(f32::total_cmp);
                let p95 = lum.get(lum.len() * 95 / 100).copied().unwrap_or(1.0);
                (0.9 / p95.max(1e-6)).log2()
            });
            (c, exposure)
        });
        let config = RasterConfig {
            width: args.width,
            height: args.height,
            camera: cam,
            supersample: 2,
            ..RasterConfig::default()
        };
        let image = render_raster(
            &merged,
            Some(&colors),
            &config,
            &Background::Environment(env),
            &|f| f.color.to_array(),
        );
        out.write_png(
            &format!("frame_{frame:04}.png"),
            &prt_render::expose(&image, exposure),
        )?;
        timings.push_str(&format!(
            "{frame},{t:.4},{},{},{:.3},{:.3},{:.3}\n",
            shexp.n_receivers(),
            shaded.spheres.len(),
            shaded.pose_s * 1e3,
            shaded.shade_s * 1e3,
            t2.elapsed().as_secs_f64() * 1e3
        ));
        if truth_at.contains(&frame) {
            bar.suspend(|| {
                eprintln!(
                    "  frame {frame}: ground truth ({} receivers × {} rays)",
                    args.truth_receivers, args.truth_samples
                )
            });
            let truth = TruthSettings {
                receivers: args.truth_receivers,
                samples: args.truth_samples,
                seed: frame as u64 + 1,
            };
            for r in shexp.accuracy(&shaded, args.bands, &truth)? {
                accuracy.push_str(&format!(
                    "{frame},{},{:.4},{:.4},{:.4}\n",
                    r.method, r.rel_rms_vs_mesh, r.rel_rms_vs_spheres, r.mean_ratio_vs_mesh
                ));
            }
        }
        bar.inc(1);
    }
    bar.finish_and_clear();
    out.write_text("timings.csv", &timings)?;
    out.write_text("accuracy.csv", &accuracy)?;
    shade_times.sort_by(f64::total_cmp);
    let median = shade_times[shade_times.len() / 2];
    let per_object: Vec<&str> = scene.objects.iter().map(|o| o.name.as_str()).collect();
    let summary = format!(
        "# prt shexp: {:?}, {} bands, method {}{}\n\n\
         - environment: {}\n- objects: {}\n- receivers (vertices of every object): {}\n- blocker spheres: {} ({} asked per moving object)\n\
         - setup (load, SH projection, sphere fitting and binding): {setup_s:.2} s\n\
         - shading: median {median:.2} ms per frame ({:.1} frames/s, {} threads), {} frames\n\n\
         ## Accuracy against ray-cast ground truth\n\n\
         Relative RMS error of the per-vertex luminance (√mean((a−b)²) / mean(b)) over about {} receivers, \
         {} rays each, same windowed SH lighting; `vs mesh` casts rays against the true triangles of the \
         moving objects (static objects such as the ground are receivers only), `vs spheres` against each \
         receiver's culled and shrunk spheres, so their gap is the sphere approximation and the rest is SH \
         truncation and exponentiation (`sh-truncation` shades the ray-cast sphere visibility projected on {} bands).\n\n\
         | frame | method | rel. RMS vs mesh | rel. RMS vs spheres | mean ratio vs mesh |\n|---|---|---|---|---|\n{}",
        args.scene,
        args.bands,
        options.method.label(),
        [options.hierarchy, options.self_visibility]
            .iter()
            .zip([" + hierarchy", " + self-visibility"])
            .filter(|(on, _)| **on)
            .map(|(_, s)| s)
            .collect::<String>(),
        env_path.display(),
        per_object.join(", "),
        shexp.n_receivers(),
        shexp.n_spheres(),
        args.spheres,
        1e3 / median,
        rayon::current_num_threads(),
        args.frames,
        args.truth_receivers,
        args.truth_samples,
        args.bands,
        accuracy
            .lines()
            .skip(1)
            .map(|l| format!("| {} |\n", l.split(',').collect::<Vec<_>>().join(" | ")))
            .collect::<String>()
    );
    out.write_text("summary.md", &summary)?;
    println!("{summary}");
    Ok(())
}
