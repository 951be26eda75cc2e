//! `prt bench gpu`: SHEXP frames on the wgpu runtime (`prt_gpu`), timed per stage, beside
//! the CPU runtime (`prt_shexp::shade`) on the same posed scenes in the same process; and
//! the GPU backend of `prt shade-vertices` ([`shade_vertices_gpu`]).

use std::path::PathBuf;
use std::time::Instant;

use anyhow::{Context, bail};
use glam::Vec3;
use prt_geom::{Rng, Sphere};
use prt_gpu::{FrameOptions, GpuContext, GpuShexp, StageTimings, Timing, TimingClock};
use prt_sh::{ExpMethod, Window, n_coeffs};
use prt_shexp::{FrameContext, ShLight, ShadeMethod, VisibilityMethod};

/// Arguments of `prt bench gpu`.
#[derive(clap::Args, Debug)]
#[command(
    long_about = "Shades the two scenes of `prt bench shexp` once per frame on the GPU (wgpu compute: \
log accumulation, exponentiation, shading, each timed with GPU timestamps when the adapter has them, else \
by wall clock with a queue wait after each pass) and on the CPU runtime, side by side in one process, and \
prints median times, frames per second and the CPU/GPU ratio. Scenes: a grid of --receivers receivers \
under --blockers moving spheres, and a mesh (default: bunny00 of the shared data, with --mesh-spheres \
variational spheres) turning with its spheres. On a software adapter (lavapipe) the GPU numbers are CPU \
numbers; the output says so."
)]
pub struct Args {
    /// Receivers of the grid scene (a square grid of about this many), 1 to 4 million.
    #[arg(long, default_value_t = 40_000, value_parser = super::common::in_range(1usize, 1 << 22))]
    receivers: usize,
    /// Blocker spheres of the grid scene, 1 to 10 000.
    #[arg(long, default_value_t = 100, value_parser = super::common::in_range(1usize, 10_000))]
    blockers: usize,
    /// SH band count (2 to 8).
    #[arg(long, default_value_t = 4, value_parser = super::common::in_range(2usize, prt_sh::MAX_BANDS))]
    bands: usize,
    /// Timed frames per method and backend (the median is reported), 1 to 1000.
    #[arg(long, default_value_t = 10, value_parser = super::common::in_range(1usize, 1000))]
    frames: usize,
    /// Seed of the grid's sphere layout.
    #[arg(long, default_value_t = 1)]
    seed: u64,
    /// The mesh scene (OBJ/PLY/OFF/glTF): its vertices are the receivers. Default:
    /// `$PRT_SHARED_DATA/meshes/bunny00.off` (PRT_SHARED_DATA defaults to `../shared/data`);
    /// skipped with a note when absent.
    #[arg(long)]
    mesh: Option<PathBuf>,
    /// Variational spheres fitted to the mesh (the dissertation's bunny has 63), 1 to 4096.
    #[arg(long, default_value_t = 63, value_parser = super::common::in_range(1usize, 4096))]
    mesh_spheres: usize,
}

/// A blocker's rest centre, radius and motion phase (as in `prt bench shexp`).
type RestSphere = (Vec3, f32, f32);

/// One benchmark scene.
struct Scene {
    name: String,
    positions: Vec<Vec3>,
    normals: Vec<Vec3>,
    rest: Vec<RestSphere>,
    moving_mesh: bool,
}

impl Scene {
    /// The grid scene of `prt bench shexp` (the same generator, seed and motion).
    fn grid(receivers: usize, blockers: usize, seed: u64) -> Self {
        let side = (receivers as f64).sqrt().ceil() as usize;
        let positions: Vec<Vec3> = (0..side * side)
            .map(|i| {
                Vec3::new(
                    (i % side) as f32 / side as f32 * 4.0 - 2.0,
                    0.0,
                    (i / side) as f32 / side as f32 * 4.0 - 2.0,
                )
            })
            .collect();
        let normals = vec![Vec3::Y; positions.len()];
        let mut rng = Rng::new(seed);
        let rest = (0..blockers)
            .map(|_| {
                let c = Vec3::new(
                    rng.uniform_f32() * 4.0 - 2.0,
                    0.1 + rng.uniform_f32() * 0.8,
                    rng.uniform_f32() * 4.0 - 2.0,
                );
                (
                    c,
                    0.05 + 0.15 * rng.uniform_f32(),
                    rng.uniform_f32() * std::f32::consts::TAU,
                )
            })
            .collect();
        Scene {
            name: format!("grid {} x {blockers}", side * side),
            positions,
            normals,
            rest,
            moving_mesh: false,
        }
    }

    /// Spheres at `frame`: on the grid each bobs and drifts; a mesh turns with its spheres.
    fn spheres(&self, frame: usize) -> Vec<Sphere> {
        let t = frame as f32 * 0.05;
        let turn = glam::Quat::from_rotation_y(0.3 * t.sin());
        self.rest
            .iter()
            .map(|&(c, r, phase)| Sphere {
                center: if self.moving_mesh {
                    turn * c
                } else {
                    c + Vec3::new(
                        0.2 * (t + phase).sin(),
                        0.1 * (2.0 * t + phase).cos(),
                        0.2 * (t + phase).cos(),
                    )
                },
                radius: r,
            })
            .collect()
    }

    /// Posed receivers at `frame` (`None`: the rest positions).
    fn receivers(&self, frame: usize) -> Option<(Vec<Vec3>, Vec<Vec3>)> {
        self.moving_mesh.then(|| {
            let turn = glam::Quat::from_rotation_y(0.3 * (frame as f32 * 0.05).sin());
            (
                self.positions.iter().map(|&p| turn * p).collect(),
                self.normals.iter().map(|&n| turn * n).collect(),
            )
        })
    }
}

fn median(mut v: Vec<f64>) -> f64 {
    v.sort_by(f64::total_cmp);
    v[v.len() / 2]
}

/// The default mesh scene: bunny00 of the shared data, if present.
fn default_mesh() -> Option<PathBuf> {
    let root = std::env::var_os("PRT_SHARED_DATA")
        .map(PathBuf::from)
        .unwrap_or_else(|| PathBuf::from("../shared/data"));
    let p = root.join("meshes/bunny00.off");
    p.is_file().then_some(p)
}

/// Runs `prt bench gpu`.
pub fn run(args: &Args) -> anyhow::Result<()> {
    let gpu = GpuContext::new_headless().context("prt bench gpu needs a GPU adapter")?;
    let mut scenes = vec![Scene::grid(args.receivers, args.blockers, args.seed)];
    match args.mesh.clone().or_else(default_mesh) {
        Some(path) => {
            let mesh = super::common::load_mesh(&path)
                .with_context(|| format!("loading {}", path.display()))?;
            let config = prt_sphereset::VariationalConfig {
                n_spheres: args.mesh_spheres,
                ..Default::default()
            };
            let t = Instant::now();
            let set = prt_sphereset::fit_variational(&mesh, &config, &|_, _| {})
                .map_err(|e| anyhow::anyhow!("fitting spheres to {}: {e}", path.display()))?;
            eprintln!(
                "fitted {} spheres to {} in {:.1} s",
                set.len(),
                path.display(),
                t.elapsed().as_secs_f64()
            );
            scenes.push(Scene {
                name: format!(
                    "{} {} x {}",
                    path.file_stem().unwrap_or_default().to_string_lossy(),
                    mesh.positions.len(),
                    set.len()
                ),
                normals: mesh
                    .normals
                    .iter()
                    .map(|n| n.normalize_or(Vec3::Y))
                    .collect(),
                positions: mesh.positions,
                rest: set
                    .spheres
                    .iter()
                    .map(|s| (s.center, s.radius, 0.0))
                    .collect(),
                moving_mesh: true,
            });
        }
        None => println!(
            "skipped: the mesh scene (no --mesh, and no bunny00.off under $PRT_SHARED_DATA/meshes)"
        ),
    }
    let mut rgb = vec![[0.0f32; 3]; n_coeffs(args.bands)];
    rgb[0] = [3.5, 3.3, 3.0];
    rgb[1] = [1.5, 1.4, 1.2];
    let ctx =
        FrameContext::new(ShLight::from_rgb(&rgb).windowed(Window::shexp_default(args.bands)));
    let mut pipe = GpuShexp::new(&gpu, &ctx).context("building the GPU pipelines")?;
    println!("GPU: {}", gpu.describe());
    if gpu.is_software() {
        println!(
            "note: this adapter is a software rasteriser (device type Cpu): its \"GPU\" times are CPU times of the same {} core(s) the CPU path uses",
            std::thread::available_parallelism().map_or(1, |n| n.get())
        );
    }
    println!(
        "SHEXP frames, {} bands, median of {} frames; CPU: prt_shexp::shade on {} thread(s), ISA {}; GPU stage clock: {}",
        args.bands,
        args.frames,
        rayon::current_num_threads(),
        ctx.isa.or_fallback().name(),
        if gpu.has_timestamps() {
            "GPU timestamps"
        } else {
            "wall clock with a queue wait per pass"
        }
    );
    println!(
        "\n| scene | method | CPU ms | GPU accumulate ms | GPU exponentiate ms | GPU shade ms | GPU passes ms | GPU frame ms (wall, with upload + readback) | GPU passes frames/s | CPU / GPU frame | max |ΔR| / mean R |"
    );
    println!("|---|---|---|---|---|---|---|---|---|---|---|");
    let methods = [
        ExpMethod::Ol,
        ExpMethod::Hyb { threshold: 0.25 },
        ExpMethod::Ps2 {
            threshold: prt_sh::PS2_THRESHOLD,
        },
    ];
    for scene in &scenes {
        let n = scene.positions.len();
        let mut cpu_out = vec![[0.0f32; 3]; n];
        for method in methods {
            let shading = ShadeMethod::Visibility(VisibilityMethod::Shexp(method)).into();
            let options = FrameOptions {
                timing: Timing::PerStage,
                ..FrameOptions::new(method)
            };
            // One untimed warm-up of each (pipeline caches, buffer allocation).
            pipe.shade(
                &gpu,
                &options,
                &scene.positions,
                &scene.normals,
                &scene.spheres(0),
            )?;
            let (mut cpu_t, mut gpu_t) = (Vec::new(), Vec::<StageTimings>::new());
            let mut max_err = 0.0f64;
            // Interleave the backends frame by frame, so load from other processes hits both.
            for frame in 0..args.frames {
                let t = Instant::now();
                let spheres = scene.spheres(frame);
                let posed = scene.receivers(frame);
                let (p, nrm) = posed
                    .as_ref()
                    .map_or((&scene.positions, &scene.normals), |(p, n)| (p, n));
                prt_shexp::shade(&ctx, &shading, p, nrm, &spheres, None, &mut cpu_out);
                cpu_t.push(t.elapsed().as_secs_f64());
                let t = Instant::now();
                let spheres = scene.spheres(frame);
                let posed = scene.receivers(frame);
                let (p, nrm) = posed
                    .as_ref()
                    .map_or((&scene.positions, &scene.normals), |(p, n)| (p, n));
                let mut g = pipe.shade(&gpu, &options, p, nrm, &spheres)?;
                g.timings.total_s = t.elapsed().as_secs_f64();
                if frame == 0 {
                    let mean =
                        cpu_out.iter().flatten().map(|&x| x as f64).sum::<f64>() / (3 * n) as f64;
                    max_err = g
                        .radiance
                        .iter()
                        .flatten()
                        .zip(cpu_out.iter().flatten())
                        .map(|(a, b)| (*a as f64 - *b as f64).abs() / mean)
                        .fold(0.0, f64::max);
                }
                gpu_t.push(g.timings);
            }
            let cpu = median(cpu_t);
            let stage = |f: fn(&StageTimings) -> f64| median(gpu_t.iter().map(f).collect());
            let acc = stage(|t| t.accumulate_s);
            let exp = stage(|t| t.exponentiate_s);
            let shade = stage(|t| t.shade_s);
            let passes = stage(|t| t.accumulate_s + t.exponentiate_s + t.shade_s);
            let total = stage(|t| t.total_s);
            let clock_ok = gpu_t.iter().all(|t| t.clock != TimingClock::NotMeasured);
            let ms = |s: f64| {
                if clock_ok {
                    format!("{:.3}", s * 1e3)
                } else {
                    "n/a".into()
                }
            };
            println!(
                "| {} | {} | {:.3} | {} | {} | {} | {} | {:.3} | {:.1} | {:.2}x | {:.1e} |",
                scene.name,
                method.label(),
                cpu * 1e3,
                ms(acc),
                ms(exp),
                ms(shade),
                ms(passes),
                total * 1e3,
                1.0 / passes,
                cpu / total,
                max_err
            );
        }
    }
    println!(
        "\nCPU / GPU frame compares whole frames (the GPU's with upload and readback); on a software adapter both run on the same cores."
    );
    Ok(())
}

/// The GPU backend of `prt shade-vertices` for the SHEXP methods: the same inputs as the
/// CPU path (`FrameContext` built from the same windowed lighting), exit radiance per
/// receiver for albedo 1.
///
/// # Errors
/// No adapter, or a method the GPU path lacks (exact, products).
pub fn shade_vertices_gpu(
    ctx: &FrameContext,
    method: VisibilityMethod,
    positions: &[Vec3],
    normals: &[Vec3],
    spheres: &[Sphere],
) -> anyhow::Result<Vec<[f32; 3]>> {
    let exp = match method {
        VisibilityMethod::Shexp(e) if e != ExpMethod::Exact => e,
        m => bail!(
            "--backend gpu runs shexp-ol, shexp-hyb and shexp-ps; {} has no GPU path yet (use --backend cpu)",
            m.label()
        ),
    };
    let gpu = GpuContext::new_headless().context("--backend gpu needs a GPU adapter")?;
    eprintln!("GPU: {}", gpu.describe());
    let mut pipe = GpuShexp::new(&gpu, ctx).context("building the GPU pipelines")?;
    let frame = pipe
        .shade(&gpu, &FrameOptions::new(exp), positions, normals, spheres)
        .context("shading on the GPU")?;
    Ok(frame.radiance)
}
