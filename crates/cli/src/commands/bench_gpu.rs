//! `prt bench gpu`: SHEXP frames on the wgpu runtime (`prt_gpu`), timed per stage, beside
//! the CPU runtime (`prt_shexp::shade`) on the same posed scenes in the same process; and
//! the GPU backends of `prt shade-vertices` ([`shade_vertices_gpu`], [`relight_gpu`]).

use std::path::PathBuf;
use std::time::Instant;

use super::common::median;

use anyhow::{Context, bail};
use glam::Vec3;
use prt_geom::Sphere;
use prt_gpu::{
    FrameOptions, GpuContext, GpuFrame, GpuShexp, SphereTransform, StageTimings, Timing,
    TimingClock,
};
use prt_sh::{ExpMethod, Window, n_coeffs};
use prt_shexp::cull::DistanceCull;
use prt_shexp::{FrameContext, ShLight, ShadeMethod, VisibilityMethod};

use prt_shexp::bench_scene::{BenchScene, drift, turn};

/// Arguments of `prt bench gpu`.
#[derive(clap::Args, Debug)]
#[command(
    long_about = "Shades the two scenes of `prt bench shexp` once per frame on the GPU (wgpu compute: \
sphere posing, distance culling, log accumulation, exponentiation, shading, each timed with GPU timestamps \
when the adapter has them, else by wall clock with a queue wait after each pass) and on the CPU runtime, side \
by side in one process, and prints median times, frames per second and the CPU/GPU ratio. Rows: OL, HYB and \
PS*-2 with host-posed spheres; HYB with the spheres posed on the GPU from one transform per moving part; HYB \
with distance culling (3°) on both sides; the per-blocker SH product baseline on both sides. Scenes: a grid \
of --receivers receivers under --blockers moving spheres, and a mesh (default: bunny00 of the shared data, \
with --mesh-spheres variational spheres) turning with its spheres. On a software adapter (lavapipe) the GPU \
numbers are CPU numbers; the output says so."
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
    /// Timed frames per row and backend (the median is reported), 1 to 1000.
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
    /// Per-pixel row: a G-buffer of this many pixels wide (and 9/16 as high) of the grid
    /// scene's ground seen from above, its pixels the receivers (`prt_gpu::GBuffer`), under
    /// the grid's spheres; 0 skips it. 1920 is the 1080p row (slow on a software
    /// adapter: some seconds per frame). At most 7680.
    #[arg(long, default_value_t = 0, value_parser = super::common::in_range(0u32, 7680))]
    pixels_wide: u32,
}

/// One row of the table: what the CPU and the GPU run.
struct Row {
    label: String,
    cpu: ShadeMethod,
    cull: Option<DistanceCull>,
    gpu: FrameOptions,
    /// Spheres posed on the GPU from transforms.
    gpu_posed: bool,
    /// The untiled accumulation (what the tiling buys).
    flat: bool,
}

/// The default mesh scene: bunny00 of the shared data, if present.
fn default_mesh() -> Option<PathBuf> {
    let root = std::env::var_os("PRT_SHARED_DATA")
        .map(PathBuf::from)
        .unwrap_or_else(|| PathBuf::from("../shared/data"));
    let p = root.join("meshes/bunny00.off");
    p.is_file().then_some(p)
}

/// The scene's moving parts as GPU transforms: one translation per grid sphere, or one
/// rotation for the mesh and all its spheres; and which transform poses each sphere.
fn transforms(scene: &BenchScene, frame: usize) -> Vec<SphereTransform> {
    if scene.moving_mesh {
        vec![SphereTransform::new(
            glam::Affine3A::from_quat(turn(frame)),
            1.0,
        )]
    } else {
        scene
            .rest
            .iter()
            .map(|&(_, _, phase)| SphereTransform::from_translation(drift(phase, frame)))
            .collect()
    }
}

fn transform_of(scene: &BenchScene) -> Vec<u32> {
    if scene.moving_mesh {
        vec![0; scene.rest.len()]
    } else {
        (0..scene.rest.len() as u32).collect()
    }
}

fn rest_spheres(scene: &BenchScene) -> Vec<Sphere> {
    scene
        .rest
        .iter()
        .map(|&(c, r, _)| Sphere {
            center: c,
            radius: r,
        })
        .collect()
}

/// Runs `prt bench gpu`.
pub fn run(args: &Args) -> anyhow::Result<()> {
    let gpu = GpuContext::new_headless().context("prt bench gpu needs a GPU adapter")?;
    let mut scenes = vec![BenchScene::grid(args.receivers, args.blockers, args.seed)];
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
            let name = path.file_stem().unwrap_or_default().to_string_lossy();
            scenes.push(BenchScene::mesh(&name, mesh, &set.spheres));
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
        "\n| scene | row | CPU ms | GPU pose ms | GPU cull ms | GPU accumulate ms | GPU exponentiate ms | GPU shade ms | GPU passes ms | GPU frame ms (wall, with upload + readback) | GPU passes frames/s | CPU / GPU frame | max |ΔR| / mean R |"
    );
    println!("|---|---|---|---|---|---|---|---|---|---|---|---|---|");
    let hyb = ExpMethod::Hyb { threshold: 0.25 };
    let shexp = |m| ShadeMethod::Visibility(VisibilityMethod::Shexp(m));
    let mut rows: Vec<Row> = [
        ExpMethod::Ol,
        hyb,
        ExpMethod::Ps2 {
            threshold: prt_sh::PS2_THRESHOLD,
        },
    ]
    .into_iter()
    .map(|m| Row {
        label: m.label(),
        cpu: shexp(m),
        cull: None,
        gpu: FrameOptions::new(m),
        gpu_posed: false,
        flat: false,
    })
    .collect();
    rows.push(Row {
        label: format!("{}, untiled accumulation", hyb.label()),
        cpu: shexp(hyb),
        cull: None,
        gpu: FrameOptions::new(hyb),
        gpu_posed: false,
        flat: true,
    });
    rows.push(Row {
        label: format!("{}, spheres posed on the GPU", hyb.label()),
        cpu: shexp(hyb),
        cull: None,
        gpu: FrameOptions::new(hyb),
        gpu_posed: true,
        flat: false,
    });
    let cull = DistanceCull::standard();
    rows.push(Row {
        label: format!("{}, distance culling 3°", hyb.label()),
        cpu: shexp(hyb),
        cull: Some(cull),
        gpu: FrameOptions {
            cull: Some(cull),
            ..FrameOptions::new(hyb)
        },
        gpu_posed: false,
        flat: false,
    });
    rows.push(Row {
        label: "products (per-blocker baseline)".into(),
        cpu: ShadeMethod::Visibility(VisibilityMethod::Products),
        cull: None,
        gpu: FrameOptions {
            products: true,
            ..FrameOptions::new(ExpMethod::Ol)
        },
        gpu_posed: false,
        flat: false,
    });
    for scene in &scenes {
        pipe.bind_rest_spheres(&gpu, &rest_spheres(scene), &transform_of(scene))?;
        for row in &rows {
            bench_row(&gpu, &mut pipe, &ctx, scene, row, args.frames)?;
        }
    }
    if args.pixels_wide > 0 {
        per_pixel_row(
            &gpu,
            &mut pipe,
            &ctx,
            &scenes[0],
            args.pixels_wide,
            args.frames,
        )?;
    }
    println!(
        "\nCPU / GPU frame compares whole frames (the GPU's with upload and readback); on a software adapter both run on the same cores."
    );
    Ok(())
}

fn bench_row(
    gpu: &GpuContext,
    pipe: &mut GpuShexp,
    ctx: &FrameContext,
    scene: &BenchScene,
    row: &Row,
    frames: usize,
) -> anyhow::Result<()> {
    let n = scene.positions.len();
    let mut cpu_out = vec![[0.0f32; 3]; n];
    let own;
    let cpu_ctx = if row.cull.is_some() {
        own = FrameContext {
            cull: row.cull,
            ..ctx.clone()
        };
        &own
    } else {
        ctx
    };
    let shading = row.cpu.into();
    let options = FrameOptions {
        timing: Timing::PerStage,
        ..row.gpu
    };
    let gpu_frame = |pipe: &mut GpuShexp, frame: usize| -> anyhow::Result<GpuFrame> {
        let posed = scene.receivers(frame);
        let (p, nrm) = posed
            .as_ref()
            .map_or((&scene.positions, &scene.normals), |(p, n)| (p, n));
        Ok(if row.gpu_posed {
            pipe.shade_posed(gpu, &options, p, nrm, &transforms(scene, frame))?
        } else {
            pipe.shade(gpu, &options, p, nrm, &scene.spheres(frame))?
        })
    };
    pipe.set_tiled(gpu, !row.flat)?;
    // One untimed warm-up (pipeline caches, buffer allocation).
    gpu_frame(pipe, 0)?;
    let (mut cpu_t, mut gpu_t) = (Vec::new(), Vec::<StageTimings>::new());
    let mut max_err = 0.0f64;
    // Interleave the backends frame by frame, so load from other processes hits both.
    for frame in 0..frames {
        let t = Instant::now();
        let spheres = scene.spheres(frame);
        let posed = scene.receivers(frame);
        let (p, nrm) = posed
            .as_ref()
            .map_or((&scene.positions, &scene.normals), |(p, n)| (p, n));
        prt_shexp::shade(cpu_ctx, &shading, p, nrm, &spheres, None, &mut cpu_out);
        cpu_t.push(t.elapsed().as_secs_f64());
        let t = Instant::now();
        let mut g = gpu_frame(pipe, frame)?;
        g.timings.total_s = t.elapsed().as_secs_f64();
        if frame == 0 {
            let mean = cpu_out.iter().flatten().map(|&x| x as f64).sum::<f64>() / (3 * n) as f64;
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
    pipe.set_tiled(gpu, true)?;
    let cpu = median(cpu_t);
    let stage = |f: fn(&StageTimings) -> f64| median(gpu_t.iter().map(f).collect());
    let pose = stage(|t| t.pose_s);
    let cull = stage(|t| t.cull_s);
    let acc = stage(|t| t.accumulate_s);
    let exp = stage(|t| t.exponentiate_s);
    let shade = stage(|t| t.shade_s);
    let passes = stage(|t| t.pose_s + t.cull_s + t.accumulate_s + t.exponentiate_s + t.shade_s);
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
        "| {} | {} | {:.3} | {} | {} | {} | {} | {} | {} | {:.3} | {:.1} | {:.2}x | {:.1e} |",
        scene.name,
        row.label,
        cpu * 1e3,
        ms(pose),
        ms(cull),
        ms(acc),
        ms(exp),
        ms(shade),
        ms(passes),
        total * 1e3,
        1.0 / passes,
        cpu / total,
        max_err
    );
    Ok(())
}

/// The per-pixel row: the grid's ground as a G-buffer of `width × 9/16 width` pixels seen
/// from above and in front, every pixel a receiver (background pixels included, culled at
/// the first test), HYB, beside the CPU on the covered pixels read back once.
fn per_pixel_row(
    gpu: &GpuContext,
    pipe: &mut GpuShexp,
    ctx: &FrameContext,
    grid: &BenchScene,
    width: u32,
    frames: usize,
) -> anyhow::Result<()> {
    let height = (width * 9 / 16).max(1);
    let quad = [
        Vec3::new(-2.0, 0.0, -2.0),
        Vec3::new(2.0, 0.0, -2.0),
        Vec3::new(2.0, 0.0, 2.0),
        Vec3::new(-2.0, 0.0, 2.0),
    ];
    let mesh = prt_gpu::GBufferMesh::new(gpu, &quad, &[Vec3::Y; 4], &[[0, 1, 2], [0, 2, 3]])?;
    let vp = prt_gpu::gbuffer::look_at_perspective(
        Vec3::new(0.0, 2.2, 3.0),
        Vec3::new(0.0, 0.0, -0.3),
        55.0,
        width as f32 / height as f32,
    );
    let mut gb = prt_gpu::GBuffer::new(gpu, width, height)?;
    gb.render(gpu, &mesh, vp);
    let (pos, nrm) = gb.read_pixels(gpu)?;
    let covered: Vec<usize> = (0..pos.len()).filter(|&i| pos[i][3] > 0.5).collect();
    let p: Vec<Vec3> = covered
        .iter()
        .map(|&i| Vec3::new(pos[i][0], pos[i][1], pos[i][2]))
        .collect();
    let n: Vec<Vec3> = covered
        .iter()
        .map(|&i| Vec3::new(nrm[i][0], nrm[i][1], nrm[i][2]))
        .collect();
    let hyb = ExpMethod::Hyb { threshold: 0.25 };
    let options = FrameOptions {
        timing: Timing::PerStageWall,
        read_radiance: false,
        ..FrameOptions::new(hyb)
    };
    let shading = ShadeMethod::Visibility(VisibilityMethod::Shexp(hyb)).into();
    pipe.shade_gbuffer(gpu, &options, &gb, &grid.spheres(0))?;
    let mut cpu_out = vec![[0.0f32; 3]; p.len()];
    let (mut cpu_t, mut gpu_t) = (Vec::new(), Vec::<StageTimings>::new());
    for frame in 0..frames {
        let spheres = grid.spheres(frame);
        let t = Instant::now();
        prt_shexp::shade(ctx, &shading, &p, &n, &spheres, None, &mut cpu_out);
        cpu_t.push(t.elapsed().as_secs_f64());
        let t = Instant::now();
        let mut g = pipe.shade_gbuffer(gpu, &options, &gb, &spheres)?;
        g.timings.total_s = t.elapsed().as_secs_f64();
        gpu_t.push(g.timings);
    }
    let cpu = median(cpu_t);
    let stage = |f: fn(&StageTimings) -> f64| median(gpu_t.iter().map(f).collect());
    let passes = stage(|t| t.gather_s + t.accumulate_s + t.exponentiate_s + t.shade_s);
    println!(
        "| per-pixel {width}x{height} ({} covered) x {} | {} (no readback; stages by wall clock, one queue wait each) | {:.3} (covered pixels only) | gather {:.3} | - | {:.3} | {:.3} | {:.3} | {:.3} | {:.3} | {:.1} | {:.2}x | - |",
        covered.len(),
        grid.rest.len(),
        hyb.label(),
        cpu * 1e3,
        stage(|t| t.gather_s) * 1e3,
        stage(|t| t.accumulate_s) * 1e3,
        stage(|t| t.exponentiate_s) * 1e3,
        stage(|t| t.shade_s) * 1e3,
        passes * 1e3,
        stage(|t| t.total_s) * 1e3,
        1.0 / passes,
        cpu / stage(|t| t.total_s),
    );
    Ok(())
}

/// The GPU backend of `prt shade-vertices` for the SHEXP methods and the per-blocker
/// products: the same inputs as the
/// CPU path (`FrameContext` built from the same windowed lighting), exit radiance per
/// receiver for albedo 1.
///
/// # Errors
/// No adapter, or a method the GPU path lacks (exact).
pub fn shade_vertices_gpu(
    ctx: &FrameContext,
    method: VisibilityMethod,
    positions: &[Vec3],
    normals: &[Vec3],
    spheres: &[Sphere],
) -> anyhow::Result<Vec<[f32; 3]>> {
    let options = match method {
        VisibilityMethod::Shexp(e) if e != ExpMethod::Exact => FrameOptions::new(e),
        VisibilityMethod::Products => FrameOptions {
            products: true,
            ..FrameOptions::new(ExpMethod::Ol)
        },
        m => bail!(
            "--backend gpu runs shexp-ol, shexp-hyb, shexp-ps and shexp-product; {} has no GPU path yet (use --backend cpu)",
            m.label()
        ),
    };
    let gpu = GpuContext::new_headless().context("--backend gpu needs a GPU adapter")?;
    eprintln!("GPU: {}", gpu.describe());
    let mut pipe = GpuShexp::new(&gpu, ctx).context("building the GPU pipelines")?;
    let frame = pipe
        .shade(&gpu, &options, positions, normals, spheres)
        .context("shading on the GPU")?;
    Ok(frame.radiance)
}

/// The GPU backend of `prt shade-vertices` for the prt-* methods: `prt_transfer::relight`
/// (`T_p · L`, irradiance / π) on `prt_gpu::GpuTransfer`.
///
/// # Errors
/// No adapter, or a bake the GPU pipeline refuses.
pub fn relight_gpu(
    bake: &prt_transfer::TransferBake,
    light: &ShLight,
) -> anyhow::Result<Vec<[f32; 3]>> {
    let gpu = GpuContext::new_headless().context("--backend gpu needs a GPU adapter")?;
    eprintln!("GPU: {}", gpu.describe());
    let mut pipe =
        prt_gpu::GpuTransfer::new(&gpu, bake).context("building the GPU relighting pipeline")?;
    pipe.relight(&gpu, light, 1.0)
        .context("relighting on the GPU")
}
