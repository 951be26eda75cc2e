//! `prt bench`: throughput benchmarks.
//!
//! `prt bench rays --mesh M` measures shadow (occlusion) and closest-hit rays per second over
//! the cosine-weighted hemispheres of area-sampled surface points, the workload of PRT bakes,
//! for each ray-casting backend side by side, and checks that the backends agree.

use std::path::PathBuf;
use std::time::Instant;

use super::common::median;

use anyhow::{Context, bail};
use prt_accel::{Backend, Bvh, Geometry, workload};

/// Arguments of `prt bench`.
#[derive(clap::Args)]
pub struct Args {
    #[command(subcommand)]
    what: What,
}

#[derive(clap::Subcommand)]
enum What {
    /// Shadow and closest-hit ray throughput (Mrays/s) of each ray-casting backend on a mesh.
    Rays(RaysArgs),
    /// Frames per second of SHEXP shading against per-blocker SH products on a dynamic scene.
    Shexp(super::bench_shexp::Args),
    /// SHEXP frames on the wgpu runtime, per stage, beside the CPU runtime.
    Gpu(super::bench_gpu::Args),
    /// Intersection-field first-hit queries against obvhs and Embree on the same rays.
    Ifield(super::bench_ifield::Args),
    /// All-frequency transfer: biclustering tables and relights per second against CSR.
    Allfreq(super::bench_allfreq::Args),
    /// Bi-scale frames per second per shading path on the cloth and the armadillo.
    Biscale(super::bench_biscale::Args),
}

/// Which backends to measure.
#[derive(Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
enum BackendChoice {
    Obvhs,
    Embree,
    Both,
}

/// Arguments of `prt bench rays`.
#[derive(clap::Args)]
struct RaysArgs {
    /// Triangle mesh (OBJ, PLY, OFF, glTF; see `prt_io::load_mesh`).
    #[arg(long)]
    mesh: PathBuf,
    /// Backend(s) to measure; `both` skips Embree with a note when it is not compiled in.
    #[arg(long, value_enum, default_value = "both")]
    backend: BackendChoice,
    /// Surface points, sampled by area (1 to 2²⁴; points × rays per point at most 2²⁴).
    #[arg(long, default_value_t = 4096, value_parser = super::common::in_range(1usize, MAX_RAYS))]
    points: usize,
    /// Cosine-distributed rays per point (1 to 2¹⁶).
    #[arg(long, default_value_t = 64, value_parser = super::common::in_range(1usize, 1 << 16))]
    rays_per_point: usize,
    /// Worker threads (default: all cores; at most 1024).
    #[arg(long, value_parser = super::common::in_range(1usize, 1024))]
    threads: Option<usize>,
    /// Timed repeats per measurement; the median is reported (1 to 1000).
    #[arg(long, default_value_t = 5, value_parser = super::common::in_range(1usize, 1000))]
    repeats: usize,
    /// Seed of the point and direction sampling.
    #[arg(long, default_value_t = 1)]
    seed: u64,
    /// Shadow-ray origin offset along the normal, relative to the bounding-box diagonal
    /// (0 to 1).
    #[arg(long, default_value_t = prt_scene::RAY_OFFSET_REL, value_parser = super::common::in_range(0.0f32, 1.0))]
    offset: f32,
}

/// Most rays of one `prt bench rays` workload: 2²⁴ rays take about 1.3 GB with their
/// results for two backends (a 32-byte ray, a 40-byte hit, a flag, each per backend).
const MAX_RAYS: usize = 1 << 24;

/// Runs `prt bench ...`.
pub fn run(args: &Args) -> anyhow::Result<()> {
    match &args.what {
        What::Rays(a) => run_rays(a),
        What::Shexp(a) => super::bench_shexp::run(a),
        What::Gpu(a) => super::bench_gpu::run(a),
        What::Ifield(a) => super::bench_ifield::run(a),
        What::Allfreq(a) => super::bench_allfreq::run(a),
        What::Biscale(a) => super::bench_biscale::run(a),
    }
}

struct Measured {
    backend: Backend,
    build_s: f64,
    shadow_mrays: f64,
    closest_mrays: f64,
    occluded: Vec<bool>,
    hits: Vec<Option<prt_accel::Hit>>,
}

fn run_rays(a: &RaysArgs) -> anyhow::Result<()> {
    super::common::check_product(
        "--points × --rays-per-point",
        a.points as u64,
        a.rays_per_point as u64,
        MAX_RAYS as u64,
    )?;
    let backends: Vec<Backend> = match a.backend {
        BackendChoice::Obvhs => vec![Backend::Obvhs],
        BackendChoice::Embree => vec![Backend::Embree],
        BackendChoice::Both => {
            if !Backend::Embree.is_available() {
                eprintln!(
                    "note: embree not compiled in (build with `--features embree`); obvhs only"
                );
            }
            Backend::ALL
                .into_iter()
                .filter(|b| b.is_available())
                .collect()
        }
    };
    let mesh = super::common::load_mesh(&a.mesh).context("loading the mesh")?;
    let (positions, triangles) = (mesh.positions, mesh.triangles);
    let mut pool = rayon::ThreadPoolBuilder::new();
    if let Some(t) = a.threads {
        pool = pool.num_threads(t);
    }
    let pool = pool.build().context("cannot start the thread pool")?;
    let cfg = workload::SurfaceRays {
        n_points: a.points,
        rays_per_point: a.rays_per_point,
        offset_rel: a.offset,
        seed: a.seed,
    };
    let rays = workload::surface_hemisphere_rays(&positions, &triangles, &cfg);
    if rays.is_empty() {
        bail!("{}: mesh has zero area, no rays to cast", a.mesh.display());
    }
    println!(
        "mesh {}: {} vertices, {} triangles; {} rays ({} points x {}), {} threads, median of {}",
        a.mesh.display(),
        positions.len(),
        triangles.len(),
        rays.len(),
        a.points,
        a.rays_per_point,
        pool.current_num_threads(),
        a.repeats
    );
    let g = Geometry {
        positions: &positions,
        triangles: &triangles,
        spheres: &[],
    };
    let n = rays.len();
    // Build every scene first, then interleave the backends within each repeat, so that load
    // from other processes affects all of them alike and the ratio stays meaningful.
    let mut results = Vec::new();
    let mut scenes = Vec::new();
    for backend in backends {
        let t0 = Instant::now();
        let scene = pool.install(|| Bvh::build(&g, backend))?;
        let build_s = t0.elapsed().as_secs_f64();
        let mut occluded = vec![false; n];
        let mut hits = vec![None; n];
        // One untimed warm-up of each.
        pool.install(|| {
            scene.occluded_batch(&rays, f32::INFINITY, &mut occluded);
            scene.intersect_batch(&rays, &mut hits);
        });
        scenes.push(scene);
        results.push(Measured {
            backend,
            build_s,
            shadow_mrays: 0.0,
            closest_mrays: 0.0,
            occluded,
            hits,
        });
    }
    let mut shadow = vec![Vec::new(); scenes.len()];
    let mut closest = vec![Vec::new(); scenes.len()];
    let bar = super::common::progress_bar("repeats", a.repeats as u64);
    for _ in 0..a.repeats {
        bar.inc(1);
        for (k, (scene, m)) in scenes.iter().zip(&mut results).enumerate() {
            let t = Instant::now();
            pool.install(|| scene.occluded_batch(&rays, f32::INFINITY, &mut m.occluded));
            shadow[k].push(n as f64 / t.elapsed().as_secs_f64() / 1e6);
            let t = Instant::now();
            pool.install(|| scene.intersect_batch(&rays, &mut m.hits));
            closest[k].push(n as f64 / t.elapsed().as_secs_f64() / 1e6);
        }
    }
    bar.finish_and_clear();
    for (k, m) in results.iter_mut().enumerate() {
        m.shadow_mrays = median(std::mem::take(&mut shadow[k]));
        m.closest_mrays = median(std::mem::take(&mut closest[k]));
    }
    println!(
        "{:<8} {:>9} {:>15} {:>16} {:>9}",
        "backend", "build ms", "shadow Mrays/s", "closest Mrays/s", "occluded"
    );
    for m in &results {
        let frac = m.occluded.iter().filter(|&&o| o).count() as f64 / n as f64;
        println!(
            "{:<8} {:>9.1} {:>15.2} {:>16.2} {:>9.4}",
            m.backend.name(),
            m.build_s * 1e3,
            m.shadow_mrays,
            m.closest_mrays,
            frac
        );
    }
    if let [a_, b] = &results[..] {
        println!(
            "ratio {}/{}: shadow {:.2}x, closest hit {:.2}x",
            b.backend,
            a_.backend,
            b.shadow_mrays / a_.shadow_mrays,
            b.closest_mrays / a_.closest_mrays
        );
        let vis_diff = a_
            .occluded
            .iter()
            .zip(&b.occluded)
            .filter(|(x, y)| x != y)
            .count();
        let hit_diff = a_
            .hits
            .iter()
            .zip(&b.hits)
            .filter(|(x, y)| x.is_some() != y.is_some())
            .count();
        let t_diff = a_
            .hits
            .iter()
            .zip(&b.hits)
            .filter(|(x, y)| match (x, y) {
                (Some(x), Some(y)) => (x.t - y.t).abs() > 1e-4 * x.t.abs().max(y.t.abs()),
                _ => false,
            })
            .count();
        println!(
            "agreement: visibility differs on {vis_diff} of {n} rays, hit/miss on {hit_diff}, \
             closest t beyond 1e-4 relative on {t_diff}"
        );
    }
    Ok(())
}
