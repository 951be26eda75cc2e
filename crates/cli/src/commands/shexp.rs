//! `prt shexp`: the SHEXP demo on a dynamic scene, as glue around `prt_shexp::ShexpScene`:
//! flags → demo scene (`prt_deform::scenes`) → sphere fits → frames, images, CSVs, summary.
//!
//! Outputs in `--out DIR`: `frame_NNNN.png`, `animation.png` (an APNG of the frames),
//! `strip.png` (HYB, products, ray tracing and the error image of one frame side by side),
//! `timings.csv` (one row per frame), `accuracy.csv` (one row per method and truth frame)
//! and `summary.md`. The library half (blockers, ground proxy, glossy object, exposure,
//! reference image, summary) is `prt_shexp::demo`. They are written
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
use prt_deform::scenes::DemoScene;
use prt_render::{Background, RasterConfig, frame_bounds_from, render_raster, tone_map};
use prt_scene::{AnimatedScene, Motion, RgbImage, TriangleMesh};
use prt_shexp::demo::{self, DemoSummary, GlossyObject};
use prt_shexp::{ShadeOptions, ShexpScene, TruthSettings};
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
    /// The elephant skinned to a bone chain, its raised trunk curling (linear blend skinning).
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
    #[arg(long, default_value_t = 1280, value_parser = common::in_range(1u32, 16384))]
    pub width: u32,
    /// Image height in pixels.
    #[arg(long, default_value_t = 720, value_parser = common::in_range(1u32, 16384))]
    pub height: u32,
    /// Diffuse albedo of every surface.
    #[arg(long, default_value_t = 0.7, value_parser = common::in_range(0.0f32, 1.0))]
    pub albedo: f32,
    /// Exposure in stops before sRGB encoding (finite); by default chosen on the first frame
    /// so that the 95th percentile of the vertex radiance maps to 0.9.
    #[arg(long, value_parser = common::finite, allow_hyphen_values = true)]
    pub exposure: Option<f32>,
    /// The object with a glossy Phong material: the first whose name starts with this (none
    /// if no name does).
    #[arg(long, default_value = "teapot")]
    pub glossy_object: String,
    /// Phong exponent of the glossy object.
    #[arg(long, default_value_t = 16.0, value_parser = common::in_range(1.0f32, 128.0))]
    pub phong: f32,
    /// Specular weight k_s of the glossy object (the diffuse part gets 1 − k_s).
    #[arg(long, default_value_t = 0.5, value_parser = common::in_range(0.0f32, 1.0))]
    pub specular: f32,
    /// The ground receives only (no proxy sphere blocks the objects from below).
    #[arg(long)]
    pub no_ground_blocker: bool,
    /// Frames per second of `animation.png`.
    #[arg(long, default_value_t = 12, value_parser = common::in_range(1u16, 1000))]
    pub fps: u16,
    /// Rays per vertex of the ray-traced panel of `strip.png` (0: no strip).
    #[arg(long, default_value_t = 256, value_parser = common::in_range(0usize, 1 << 16))]
    pub strip_samples: usize,
    /// Hierarchical culling: a sphere tree cut per receiver cluster (SHEXP methods only).
    #[arg(long)]
    pub hierarchy: bool,
    /// Bake the exact self-visibility of rigid objects (as SH logs) and use it instead of
    /// their own spheres for their own receivers (SHEXP methods only).
    #[arg(long)]
    pub self_visibility: bool,
    /// The overlap remedy (ours, `prt_shexp::overlap`): per receiver, caps that share more
    /// than 75 % of the smaller one merge into one before the log sum (SHEXP methods only).
    /// The accuracy table reports HYB with it either way.
    #[arg(long)]
    pub overlap: bool,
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
pub fn asset(name: &str) -> anyhow::Result<(PathBuf, std::borrow::Cow<'static, [u8]>)> {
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

pub fn build_scene(name: SceneName) -> anyhow::Result<AnimatedScene> {
    let kind = match name {
        SceneName::MovingObjects => DemoScene::MovingObjects,
        SceneName::Bending => DemoScene::Bending,
        SceneName::MvcDeform => DemoScene::MvcDeform,
    };
    let meshes = kind.mesh_files().iter().map(|n| demo_mesh(n));
    Ok(kind.build(&meshes.collect::<anyhow::Result<Vec<_>>>()?))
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
        overlap: args.overlap.then(prt_shexp::overlap::OverlapMerge::default),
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
    let ground = (!args.no_ground_blocker).then_some(demo::GROUND_PROXY_RADIUS_REL);
    let bound = demo::bind_demo_blockers(&mut shexp, args.spheres, ground)?;
    for (o, b) in scene.objects.iter().zip(&bound) {
        if let Some((n, source)) = b {
            eprintln!("  {}: {n} spheres ({source:?})", o.name);
        }
    }
    for (i, o) in scene.objects.iter().enumerate() {
        if args.self_visibility && matches!(o.motion, Motion::Rigid(_)) {
            shexp.bake_self_visibility(i, args.bands, args.self_visibility_samples, 11)?;
        }
    }
    let glossy = match scene
        .objects
        .iter()
        .position(|o| o.name == args.glossy_object)
    {
        Some(i) => Some(GlossyObject::new(
            &shexp,
            args.bands,
            i,
            args.phong,
            args.specular,
        )?),
        None => None,
    };
    let setup_s = t_setup.elapsed().as_secs_f64();
    let out = out.begin()?;
    let run = Run {
        args,
        options: &options,
        shexp: &shexp,
        env: &env,
        glossy: glossy.as_ref(),
    };
    let result = run.frames(&out, setup_s, &env_path);
    out.finish(result)
}

/// One run's settings, shared by its steps.
struct Run<'a> {
    args: &'a Args,
    options: &'a ShadeOptions,
    shexp: &'a ShexpScene,
    env: &'a prt_scene::EnvironmentMap,
    glossy: Option<&'a GlossyObject>,
}

impl Run<'_> {
    /// Rasterizes per-vertex colours at `1/scale` size, tone-mapped, with the environment
    /// (or black) behind.
    fn image(
        &self,
        frame: &prt_shexp::ShadedFrame,
        colors: &[[f32; 3]],
        view: &View,
        scale: u32,
        env_behind: bool,
    ) -> RgbImage {
        let config = RasterConfig {
            width: (self.args.width / scale).max(1),
            height: (self.args.height / scale).max(1),
            camera: view.camera,
            supersample: 2,
            ..RasterConfig::default()
        };
        let mesh = frame.merged_mesh(self.shexp.scene());
        let image = render_raster(
            &mesh,
            Some(colors),
            &config,
            &if env_behind {
                Background::Environment(self.env)
            } else {
                Background::Constant([0.0; 3])
            },
            &|f| f.color.to_array(),
        );
        tone_map(&image, view.exposure, 4.0)
    }

    fn frames(
        &self,
        out: &super::shexp_out::Staging,
        setup_s: f64,
        env_path: &Path,
    ) -> anyhow::Result<()> {
        let (args, shexp) = (self.args, self.shexp);
        let scene = shexp.scene();
        let truth_at: Vec<usize> = (0..args.truth_frames)
            .map(|k| k * args.frames / args.truth_frames)
            .collect();
        let mut timings =
            String::from("frame,t_s,n_receivers,n_spheres,pose_ms,shade_ms,raster_ms\n");
        let (mut accuracy, mut shade_ms, mut images) = (Vec::new(), Vec::new(), Vec::new());
        let mut view: Option<View> = None;
        let bar = common::progress_bar("frames", args.frames as u64);
        for frame in 0..args.frames {
            let t = scene.period * frame as f32 / args.frames as f32;
            let shaded = shexp.shade(t, self.options)?;
            shade_ms.push(shaded.shade_s * 1e3);
            let t2 = std::time::Instant::now();
            let v = *view.get_or_insert_with(|| View::new(args, &shaded, scene));
            let glossy = self.glossy.map(|g| (g, v.camera.eye));
            let colors = demo::vertex_colors(shexp, &shaded, self.options, args.albedo, glossy)?;
            if frame == 0 && args.exposure.is_none() {
                view = Some(View {
                    exposure: demo::auto_exposure(&colors),
                    ..v
                });
            }
            let image = self.image(&shaded, &colors, view.as_ref().unwrap_or(&v), 1, true);
            out.write_png(&format!("frame_{frame:04}.png"), &image)?;
            images.push(image);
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
                    accuracy.push((frame, r));
                }
            }
            bar.inc(1);
        }
        bar.finish_and_clear();
        let views: Vec<prt_io::ImageView> = images.iter().map(Into::into).collect();
        out.write_apng("animation.png", &views, args.fps)?;
        drop(views);
        let strip = match (args.strip_samples, view) {
            (0, _) | (_, None) => None,
            (_, Some(v)) => Some(self.strip(out, &v)?),
        };
        let summary = DemoSummary {
            scene: format!("{:?}", args.scene),
            n_bands: args.bands,
            method: format!(
                "{}{}{}",
                self.options.method.label(),
                if args.hierarchy { " + hierarchy" } else { "" },
                if args.self_visibility {
                    " + self-visibility"
                } else {
                    ""
                }
            ),
            environment: env_path.display().to_string(),
            objects: scene.objects.iter().map(|o| o.name.clone()).collect(),
            n_receivers: shexp.n_receivers(),
            n_spheres: shexp.n_spheres(),
            spheres_asked: args.spheres,
            ground_blocks: !args.no_ground_blocker && scene.has_static_object(),
            setup_s,
            shade_ms,
            threads: rayon::current_num_threads(),
            truth_receivers: args.truth_receivers,
            truth_samples: args.truth_samples,
            accuracy,
            strip,
        };
        out.write_text("timings.csv", &timings)?;
        out.write_text("accuracy.csv", &summary.accuracy_csv())?;
        let md = summary.markdown();
        out.write_text("summary.md", &md)?;
        println!("{md}");
        Ok(())
    }

    /// `strip.png` of frame 0 at half size ([`demo::strip`], diffuse); returns the frame and the
    /// method's and the products' relative RMS against ray tracing.
    fn strip(
        &self,
        out: &super::shexp_out::Staging,
        view: &View,
    ) -> anyhow::Result<(usize, f64, f64)> {
        // Diffuse everywhere: the ray-traced reference has no glossy term.
        let args = self.args;
        let s = demo::strip(
            self.shexp,
            self.options,
            args.albedo,
            None,
            args.strip_samples,
        )?;
        let panels: Vec<RgbImage> = s
            .panels
            .iter()
            .enumerate()
            .map(|(k, c)| self.image(&s.frame, c, view, 2, k < 3))
            .collect();
        out.write_png("strip.png", &demo::side_by_side(&panels))?;
        Ok((0, s.rel_rms[0], s.rel_rms[1]))
    }
}

/// The camera and exposure, fixed on the first frame.
#[derive(Clone, Copy)]
struct View {
    camera: prt_scene::Camera,
    exposure: f32,
}

impl View {
    /// Frames the moving objects from the front and above.
    fn new(args: &Args, frame: &prt_shexp::ShadedFrame, scene: &AnimatedScene) -> View {
        let bounds = demo::framing_bounds(frame, scene);
        let aspect = args.width as f32 / args.height as f32;
        View {
            camera: frame_bounds_from(bounds, 40.0, aspect, glam::Vec3::new(0.0, 0.6, 1.0)),
            exposure: args.exposure.unwrap_or(0.0),
        }
    }
}
