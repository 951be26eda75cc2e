//! `prt bench shexp`: frames per second of SHEXP shading against the per-blocker
//! product baseline, measured side by side in one process.

use anyhow::{Context, bail};
use glam::Vec3;
use prt_geom::Sphere;
use prt_sh::{ExpMethod, Window, n_coeffs};
use prt_shexp::{FrameContext, ShLight, ShadeMethod, VisibilityMethod};
use std::time::Instant;

use super::common::sort_median;

use prt_shexp::bench_scene::{BenchScene, posed_receivers, posed_spheres};

/// Arguments of `prt bench shexp`.
#[derive(clap::Args, Debug)]
#[command(
    long_about = "Shades a dynamic scene of receivers and blocker spheres once per frame with each \
method and reports the median frame time, frames per second, the speed-up over per-blocker SH products \
(the shadow-fields baseline) run on the same scene, and the arithmetic rate of the SHEXP kernel. The scene \
is a grid of receivers on a ground plane (normal +Y) under spheres that move every frame; nothing is \
precomputed per pose."
)]
pub struct Args {
    /// Number of receivers (a square grid of about this many), at most 16 million.
    #[arg(long, default_value_t = 40_000, value_parser = super::common::in_range(1usize, MAX_RECEIVERS))]
    receivers: usize,
    /// Number of blocker spheres, at most 100 000 (4096 with --mesh, which fits them).
    #[arg(long, default_value_t = 100, value_parser = super::common::in_range(1usize, MAX_BLOCKERS))]
    blockers: usize,
    /// SH band count (2 to 8).
    #[arg(long, default_value_t = 4)]
    bands: usize,
    /// Timed frames per method (the median is reported).
    #[arg(long, default_value_t = 10)]
    frames: usize,
    /// Frames of the product baseline (it is slow).
    #[arg(long, default_value_t = 3)]
    product_frames: usize,
    /// Worker threads (default: all cores).
    #[arg(long)]
    threads: Option<usize>,
    /// Seed of the sphere layout.
    #[arg(long, default_value_t = 1)]
    seed: u64,
    /// Use this closed mesh instead of the grid: its vertices are the receivers and a
    /// variational set of `--blockers` spheres fitted to it the blockers (the dissertation's
    /// scene: the bunny with 63 spheres), moved rigidly every frame.
    #[arg(long)]
    mesh: Option<std::path::PathBuf>,
    /// Instruction set of the kernels: `sse` (the x86-64 baseline fallback), `avx2` (AVX2 +
    /// FMA), `avx512`, `auto` (the widest this CPU has), or `all`: the main table on `auto`,
    /// then OL, HYB and the SIMD product baseline on every ISA this CPU has, side by side,
    /// with each ISA's peak measured by a multiply-add loop on all threads, sampled once per
    /// round between the frames (the main table's fraction of peak likewise).
    #[arg(long, default_value = "all", value_parser = ["sse", "avx2", "avx512", "auto", "all"])]
    isa: String,
    /// Distance-culling threshold angles α₀ in degrees (comma-separated): for each, HYB and OL
    /// with and without culling side by side, blockers per receiver and the radiance change
    /// (`prt_shexp::cull`). Empty (`--cull-deg=`) skips the table.
    #[arg(long, default_value = "2,5", value_parser = parse_angles)]
    cull_deg: Angles,
    /// Frames of the overlap-remedy table (HYB with and without merging overlapping caps,
    /// `prt_shexp::overlap`); 0 skips it.
    #[arg(long, default_value_t = 5, value_parser = clap::value_parser!(u32).range(0..=1000))]
    overlap_frames: u32,
}

/// A comma-separated list of angles in degrees, each in (0, 90); empty for none.
#[derive(Clone, Debug)]
struct Angles(Vec<f32>);

/// Parses [`Angles`] (one value, so that `--cull-deg=` can mean "none").
fn parse_angles(s: &str) -> Result<Angles, String> {
    s.split(',')
        .map(str::trim)
        .filter(|t| !t.is_empty())
        .map(|t| {
            let a: f32 = t.parse().map_err(|e| format!("{t:?}: {e}"))?;
            if a > 0.0 && a < 90.0 {
                Ok(a)
            } else {
                Err(format!(
                    "{t}: an angle in degrees between 0 and 90, exclusive"
                ))
            }
        })
        .collect::<Result<Vec<_>, _>>()
        .map(Angles)
}

/// Floating-point operations of the SIMD kernel per receiver–sphere pair at `n` bands,
/// counted from `prt_shexp::frame::block`: culling and shrink 38, fade 24, direction and
/// cap angle 16 (+ asin ≈ 20), table interpolation 3n, basis evaluation ≈ 2.3n², accumulation 2n².
fn flops_per_pair(n: usize) -> f64 {
    let n = n as f64;
    38.0 + 24.0 + 36.0 + 3.0 * n + 4.3 * n * n
}

/// Upper bound of `--receivers`: 16 M receivers need about 0.8 GB.
const MAX_RECEIVERS: usize = 1 << 24;
/// Upper bound of `--blockers`.
const MAX_BLOCKERS: usize = 100_000;
/// Upper bound of `--blockers` with `--mesh` (the variational fit's own limit of sense).
const MAX_MESH_BLOCKERS: usize = 4096;
/// Upper bound of receiver–sphere pairs per frame (`--receivers × --blockers`): 4·10⁹ pairs
/// take about a minute per frame of the product baseline on 16 cores.
const MAX_PAIRS: u64 = 4_000_000_000;
/// Bytes per receiver: position, normal and output (12 B each), a posed copy of position and
/// normal (24 B), with headroom for the SIMD blocks.
const BYTES_PER_RECEIVER: u64 = 96;

/// The memory this machine has available (`MemAvailable` of /proc/meminfo), if known.
fn available_memory() -> Option<u64> {
    let info = std::fs::read_to_string("/proc/meminfo").ok()?;
    let line = info.lines().find(|l| l.starts_with("MemAvailable:"))?;
    let kb: u64 = line.split_whitespace().nth(1)?.parse().ok()?;
    Some(kb * 1024)
}

/// Refuses flag values whose work or memory would run away, before anything is allocated.
fn check_size(args: &Args) -> anyhow::Result<()> {
    if args.mesh.is_some() && args.blockers > MAX_MESH_BLOCKERS {
        bail!(
            "--blockers must be at most {MAX_MESH_BLOCKERS} with --mesh, got {}",
            args.blockers
        );
    }
    super::common::check_product(
        "--receivers × --blockers (receiver-sphere pairs per frame)",
        args.receivers as u64,
        args.blockers as u64,
        MAX_PAIRS,
    )?;
    let need = args.receivers as u64 * BYTES_PER_RECEIVER;
    if let Some(avail) = available_memory()
        && need > avail / 2
    {
        bail!(
            "--receivers {} needs about {} MB, more than half of the {} MB available",
            args.receivers,
            need >> 20,
            avail >> 20
        );
    }
    Ok(())
}

/// Runs the benchmark.
pub fn run(args: &Args) -> anyhow::Result<()> {
    if !(2..=prt_sh::MAX_BANDS).contains(&args.bands) {
        bail!("--bands must be between 2 and {}", prt_sh::MAX_BANDS);
    }
    if args.frames == 0 {
        bail!("need at least one frame");
    }
    check_size(args)?;
    let mut pool = rayon::ThreadPoolBuilder::new();
    if let Some(t) = args.threads {
        pool = pool.num_threads(t);
    }
    let pool = pool.build()?;
    let threads = pool.current_num_threads();
    pool.install(|| bench(args, threads))
}

fn bench(args: &Args, threads: usize) -> anyhow::Result<()> {
    let scene = match &args.mesh {
        None => BenchScene::grid(args.receivers, args.blockers, args.seed),
        Some(path) => {
            let mesh =
                prt_io::load_mesh(path).with_context(|| format!("loading {}", path.display()))?;
            let config = prt_sphereset::VariationalConfig {
                n_spheres: args.blockers,
                ..Default::default()
            };
            let t = Instant::now();
            let set = prt_sphereset::fit_variational(&mesh, &config, &|_, _| {})
                .map_err(|e| anyhow::anyhow!("fitting spheres to {}: {e}", path.display()))?;
            eprintln!(
                "fitted {} spheres in {:.1} s",
                set.len(),
                t.elapsed().as_secs_f64()
            );
            BenchScene::mesh("mesh", mesh, &set.spheres)
        }
    };
    // Blockers move every frame (nothing is precomputed per pose): on the grid each sphere
    // bobs and drifts; a mesh turns about the vertical with its spheres (receivers and
    // blockers are posed inside the timed frame).
    let BenchScene {
        positions,
        normals,
        rest,
        moving_mesh,
        ..
    } = scene;
    let pose = |frame: usize| -> Vec<Sphere> { posed_spheres(&rest, moving_mesh, frame) };
    let pose_receivers = |frame: usize| -> Option<(Vec<Vec3>, Vec<Vec3>)> {
        posed_receivers(&positions, &normals, moving_mesh, frame)
    };
    // A sky-like light: the exact lighting does not change the cost.
    let mut rgb = vec![[0.0f32; 3]; n_coeffs(args.bands)];
    rgb[0] = [3.5, 3.3, 3.0];
    rgb[1] = [1.5, 1.4, 1.2];
    let main_isa = prt_shexp::Isa::parse(&args.isa).unwrap_or_else(prt_shexp::Isa::detect);
    if main_isa.or_fallback() != main_isa {
        println!(
            "--isa {}: not available on this CPU, running {}",
            main_isa.name(),
            main_isa.or_fallback().name()
        );
    }
    let ctx =
        FrameContext::new(ShLight::from_rgb(&rgb).windowed(Window::shexp_default(args.bands)))
            .with_isa(main_isa);
    let n = positions.len();
    println!(
        "SHEXP frame benchmark: {n} receivers × {} spheres ({}), n = {} bands, {threads} thread(s), median of {} frames, ISA {}",
        rest.len(),
        args.mesh
            .as_ref()
            .map(|p| p.display().to_string())
            .unwrap_or_else(|| "grid under moving spheres".into()),
        args.bands,
        args.frames,
        main_isa.or_fallback().name()
    );
    if moving_mesh {
        println!(
            "receivers shaded in the order of `prt_shexp::receiver_order` (computed once per mesh), \
             radiance written back in the file's vertex order inside each timed frame; file-order rows below"
        );
    }
    let methods = [
        (
            ShadeMethod::Visibility(VisibilityMethod::Shexp(ExpMethod::Ol)),
            args.frames,
        ),
        (
            ShadeMethod::Visibility(VisibilityMethod::Shexp(ExpMethod::Hyb { threshold: 0.25 })),
            args.frames,
        ),
        (
            ShadeMethod::Visibility(VisibilityMethod::Shexp(ExpMethod::Hyb { threshold: 1.5 })),
            args.frames,
        ),
        (
            ShadeMethod::Visibility(VisibilityMethod::Shexp(ExpMethod::Ps2 {
                threshold: prt_sh::PS2_THRESHOLD,
            })),
            args.frames,
        ),
        (
            ShadeMethod::Visibility(VisibilityMethod::Shexp(ExpMethod::PsStar {
                terms: 4,
                squarings: 2,
            })),
            args.frames,
        ),
        (
            ShadeMethod::Visibility(VisibilityMethod::Shexp(ExpMethod::PsAdaptive {
                terms: 4,
                threshold: 1.0,
            })),
            args.frames,
        ),
        (ShadeMethod::AmbientOcclusion, args.frames),
        (
            ShadeMethod::Visibility(VisibilityMethod::Products),
            args.product_frames.max(1),
        ),
    ];
    // On a mesh, every row of the main table shades the receivers in the spatially coherent
    // order of `prt_shexp::receiver_order` (computed once, as a renderer reorders a vertex
    // buffer once per mesh; outside the timing) and writes each receiver's radiance back to
    // its place in the file's vertex order inside the timed frame, so callers see the same
    // array either way (the values are the same bits: lanes are independent). OL and HYB
    // also run in the file's own order, interleaved with the main rows, for comparison.
    let file_order = Receivers {
        positions: &positions,
        normals: &normals,
        order: None,
    };
    let ordered: Option<(Vec<Vec3>, Vec<Vec3>, Vec<u32>)> = moving_mesh.then(|| {
        let order = prt_shexp::receiver_order(&positions, &normals);
        (
            order.iter().map(|&i| positions[i as usize]).collect(),
            order.iter().map(|&i| normals[i as usize]).collect(),
            order,
        )
    });
    let main_receivers = match &ordered {
        Some((p, n, order)) => Receivers {
            positions: p,
            normals: n,
            order: Some(order),
        },
        None => file_order,
    };
    let file_methods: Vec<ShadeMethod> = if ordered.is_some() {
        vec![methods[0].0, methods[1].0]
    } else {
        Vec::new()
    };
    let mut file_times: Vec<Vec<f64>> = vec![Vec::new(); file_methods.len()];
    let mut out = vec![[0.0f32; 3]; n];
    let mut shaded = vec![[0.0f32; 3]; n];
    // One timed frame: pose the blockers and the receivers (on a mesh), shade, and write
    // the radiance back in file order where the receivers were reordered.
    let mut time_frame = |ctx: &FrameContext,
                          method: ShadeMethod,
                          frame: usize,
                          receivers: &Receivers<'_>,
                          out: &mut [[f32; 3]]|
     -> f64 {
        let t = Instant::now();
        let spheres = pose(frame);
        let (rp, rn) = (receivers.positions, receivers.normals);
        let posed = posed_receivers(rp, rn, moving_mesh, frame);
        let (p, nrm) = posed
            .as_ref()
            .map_or((rp, rn), |(p, n)| (p.as_slice(), n.as_slice()));
        match receivers.order {
            Some(order) => {
                prt_shexp::shade(ctx, &method.into(), p, nrm, &spheres, None, &mut shaded);
                for (&i, v) in order.iter().zip(&shaded) {
                    out[i as usize] = *v;
                }
            }
            None => {
                prt_shexp::shade(ctx, &method.into(), p, nrm, &spheres, None, out);
            }
        }
        t.elapsed().as_secs_f64()
    };
    // Methods are interleaved frame by frame (round robin, after one untimed warm-up
    // round), so that a change of load or clock on this shared machine hits every row alike
    // and the ratios stay fair; a method with fewer frames drops out of later rounds.
    let mut times: Vec<Vec<f64>> = vec![Vec::new(); methods.len()];
    // The arithmetic peak is sampled in every round as well (a multiply-add loop of about
    // 6 ms on all threads), so that it is measured under the same clock and load as the
    // frames it is compared with: on this shared machine one peak measurement before the
    // table moved between 270 and 420 GFLOP/s from run to run.
    let mut peak_samples: Vec<f64> = Vec::new();
    let rounds = methods.iter().map(|m| m.1).max().unwrap_or(1);
    for round in 0..=rounds {
        if round > 0 && round <= args.frames {
            peak_samples.push(prt_shexp::measure_peak_gflops(main_isa, 0.006));
        }
        for (m, &(method, frames)) in methods.iter().enumerate() {
            if round > frames {
                continue;
            }
            let t = time_frame(
                &ctx,
                method,
                round.saturating_sub(1),
                &main_receivers,
                &mut out,
            );
            if round > 0 {
                times[m].push(t);
            }
        }
        if round <= args.frames {
            for (m, &method) in file_methods.iter().enumerate() {
                let frame = round.saturating_sub(1);
                let t = time_frame(&ctx, method, frame, &file_order, &mut out);
                if round > 0 {
                    file_times[m].push(t);
                }
            }
        }
    }
    let mut results: Vec<(String, f64)> = Vec::new();
    for (m, (method, _)) in methods.iter().enumerate() {
        let t = &mut times[m];
        results.push((method.label(), sort_median(t)));
    }
    // The product baseline one receiver at a time (scalar), as CPU shadow-field
    // implementations and the paper's CPU timings run it; the `products` row above runs
    // the same products on 8 receivers per SIMD step.
    let mut times = Vec::new();
    for frame in 0..args.product_frames.max(1) {
        let t = Instant::now();
        let spheres = pose(frame);
        let posed = pose_receivers(frame);
        let (p, nrm) = posed
            .as_ref()
            .map_or((&positions, &normals), |(p, n)| (p, n));
        use rayon::prelude::*;
        let nc = n_coeffs(args.bands);
        out.par_iter_mut().enumerate().for_each(|(i, o)| {
            let mut g = [0.0f32; prt_sh::MAX_COEFFS];
            prt_shexp::receiver::product_visibility(
                &ctx.shexp,
                p[i],
                nrm[i],
                &spheres,
                &mut g[..nc],
            );
            *o = ctx.lh.shade(nrm[i], &g[..nc]);
        });
        times.push(t.elapsed().as_secs_f64());
    }
    let scalar_products = (
        "products (scalar, one receiver at a time)".to_string(),
        sort_median(&mut times),
    );
    // Squarings per receiver at frame 0 (the dissertation's fig. 3.11 counts them: HYB
    // 30,784 and PS*-2 45,518 on 16,384 bunny receivers, 1.88 and 2.78 per receiver).
    {
        let spheres = pose(0);
        let nc = n_coeffs(args.bands);
        let counted = [
            ExpMethod::Hyb { threshold: 0.25 },
            ExpMethod::Ps2 {
                threshold: prt_sh::PS2_THRESHOLD,
            },
        ];
        let mut totals = [0u64; 2];
        let mut f = [0.0f32; prt_sh::MAX_COEFFS];
        for (p, nrm) in positions.iter().zip(&normals) {
            prt_shexp::receiver::accumulate_log(&ctx.shexp, *p, *nrm, &spheres, &mut f);
            for (t, m) in totals.iter_mut().zip(&counted) {
                *t += u64::from(m.squarings(&f[..nc]));
            }
        }
        println!(
            "squarings per receiver at frame 0: {} {:.2} ({} in all), {} {:.2} ({} in all)",
            counted[0].label(),
            totals[0] as f64 / n.max(1) as f64,
            totals[0],
            counted[1].label(),
            totals[1] as f64 / n.max(1) as f64,
            totals[1]
        );
    }
    // Hierarchical culling: tree build, cluster cuts and ratio vectors every frame.
    let hierarchy = prt_shexp::hierarchy::HierarchyConfig::default();
    let mut times = Vec::new();
    let mut per_receiver = 0.0;
    for frame in 0..args.frames {
        let t = Instant::now();
        let spheres = pose(frame);
        let posed = pose_receivers(frame);
        let (p, nrm) = posed
            .as_ref()
            .map_or((&positions, &normals), |(p, n)| (p, n));
        per_receiver = prt_shexp::shade(
            &ctx,
            &prt_shexp::Shading {
                method: prt_shexp::ShadeMethod::Visibility(prt_shexp::VisibilityMethod::Shexp(
                    ExpMethod::Hyb { threshold: 0.25 },
                )),
                hierarchy: Some(hierarchy),
            },
            p,
            nrm,
            &spheres,
            None,
            &mut out,
        );
        times.push(t.elapsed().as_secs_f64());
    }
    let tree_row = (
        format!("shexp-hyb(t=0.25)+tree ({per_receiver:.0} blockers/receiver)"),
        sort_median(&mut times),
    );
    results.insert(results.len() - 1, tree_row);
    results.last_mut().expect("the product row").0 = "products (8 receivers per SIMD step)".into();
    results.push(scalar_products);
    // Speed-ups are against the SIMD product baseline (the second-last row).
    let products = results[results.len() - 2].1;
    let ghz = cpu_ghz();
    // Nominal peak of the ISA the main table ran on: its f32 lanes × 2 flops (multiply + add,
    // fused or not) × 2 ports per core. The per-ISA table below uses a measured peak instead.
    let run_isa = main_isa.or_fallback();
    let isa_lanes = match run_isa {
        prt_shexp::Isa::Sse => 4.0,
        prt_shexp::Isa::Avx2 => 8.0,
        prt_shexp::Isa::Avx512 => 16.0,
    };
    let peak_isa = threads as f64 * ghz * isa_lanes * 2.0 * 2.0;
    println!("\n| method | ms / frame | frames / s | speed-up vs SIMD products |");
    println!("|---|---|---|---|");
    for (label, t) in &results {
        println!(
            "| {label} | {:.2} | {:.1} | {:.1}× |",
            t * 1e3,
            1.0 / t,
            products / t
        );
    }
    if !file_methods.is_empty() {
        println!(
            "\nReceivers in the mesh's file order (the rows above shade them in the order of \
             `prt_shexp::receiver_order`, a 6D Morton code of position and normal, and write the \
             radiance back in file order; interleaved with them, same frames):\n"
        );
        println!(
            "| method | ms / frame | frames / s | speed-up of the spatial order (row above ÷ this) | speed-up vs SIMD products |"
        );
        println!("|---|---|---|---|---|");
        for (m, method) in file_methods.iter().enumerate() {
            let t = &mut file_times[m];
            let med = sort_median(t);
            println!(
                "| {} | {:.2} | {:.1} | {:.2}× | {:.1}× |",
                method.label(),
                med * 1e3,
                1.0 / med,
                med / results[m].1,
                products / med
            );
        }
    }
    let ol = results[0].1;
    let gflops = n as f64 * rest.len() as f64 * flops_per_pair(args.bands) / ol / 1e9;
    let peak_median = sort_median(&mut peak_samples);
    let peak_best = peak_samples.last().copied().unwrap_or(peak_median);
    println!(
        "\nSHEXP-OL frame: {gflops:.1} GFLOP/s by an operation-count model ({:.0} flops per receiver–sphere pair, \
         counted from the kernel's source as if every pair were kept and straddling: an upper bound of the flops done)\n\
         - {:.1}% of the measured {} peak, {peak_median:.0} GFLOP/s (median of {} multiply-add samples on {threads} thread(s), \
         one per round, interleaved with the frames above; best sample {peak_best:.0} GFLOP/s: {:.1}%)\n\
         - {:.0}% of the nominal peak of {peak_isa:.0} GFLOP/s ({}-wide multiply-add on 2 ports, {threads} cores × {ghz:.2} GHz \
         from /proc/cpuinfo, which turbo exceeds)",
        flops_per_pair(args.bands),
        100.0 * gflops / peak_median,
        run_isa.name(),
        peak_samples.len(),
        100.0 * gflops / peak_best,
        100.0 * gflops / peak_isa,
        isa_lanes as u32
    );
    if args.isa == "all" {
        let isa_methods = [
            (
                ShadeMethod::Visibility(VisibilityMethod::Shexp(ExpMethod::Ol)),
                args.frames,
            ),
            (
                ShadeMethod::Visibility(VisibilityMethod::Shexp(ExpMethod::Hyb {
                    threshold: 0.25,
                })),
                args.frames,
            ),
            (
                ShadeMethod::Visibility(VisibilityMethod::Products),
                args.product_frames.max(1),
            ),
        ];
        let mut isas = Vec::new();
        for isa in prt_shexp::Isa::ALL {
            if isa.available() {
                isas.push(isa);
            } else {
                println!("\nISA {}: skipped (this CPU lacks it)", isa.name());
            }
        }
        println!(
            "\nPer ISA (same process, same scene; peak = median of multiply-add samples on {threads} thread(s), \
             one per ISA and round, interleaved with the frames; GFLOP/s by the operation-count model above, \
             SHEXP rows only):\n"
        );
        println!(
            "| ISA | measured peak GFLOP/s | method | ms / frame | frames / s | GFLOP/s (model) | % of this ISA's peak | % of the best peak | speed-up vs products, same ISA |"
        );
        println!("|---|---|---|---|---|---|---|---|---|");
        // Every (ISA, method) pair interleaved frame by frame, as in the main table.
        let contexts: Vec<FrameContext> =
            isas.iter().map(|&isa| ctx.clone().with_isa(isa)).collect();
        let mut isa_times = vec![vec![Vec::new(); isa_methods.len()]; isas.len()];
        let mut isa_peaks = vec![Vec::new(); isas.len()];
        let rounds = isa_methods.iter().map(|m| m.1).max().unwrap_or(1);
        for round in 0..=rounds {
            for (c, ctx) in contexts.iter().enumerate() {
                if round > 0 && round <= args.frames {
                    isa_peaks[c].push(prt_shexp::measure_peak_gflops(isas[c], 0.006));
                }
                for (m, &(method, frames)) in isa_methods.iter().enumerate() {
                    if round > frames {
                        continue;
                    }
                    let t = time_frame(
                        ctx,
                        method,
                        round.saturating_sub(1),
                        &main_receivers,
                        &mut out,
                    );
                    if round > 0 {
                        isa_times[c][m].push(t);
                    }
                }
            }
        }
        let peaks: Vec<(prt_shexp::Isa, f64)> = isas
            .iter()
            .zip(&mut isa_peaks)
            .map(|(&isa, p)| (isa, sort_median(p)))
            .collect();
        let top_peak = peaks.iter().map(|p| p.1).fold(0.0, f64::max);
        for (c, &(isa, peak)) in peaks.iter().enumerate() {
            let rows: Vec<(ShadeMethod, f64)> = isa_methods
                .iter()
                .zip(&mut isa_times[c])
                .map(|(&(m, _), t)| (m, sort_median(t)))
                .collect();
            let products = rows.last().expect("the product row").1;
            for (m, t) in &rows {
                let (model, frac, frac_top) =
                    if matches!(m, ShadeMethod::Visibility(VisibilityMethod::Products)) {
                        ("—".to_string(), "—".to_string(), "—".to_string())
                    } else {
                        let g = n as f64 * rest.len() as f64 * flops_per_pair(args.bands) / t / 1e9;
                        (
                            format!("{g:.1}"),
                            format!("{:.0}%", 100.0 * g / peak),
                            format!("{:.0}%", 100.0 * g / top_peak),
                        )
                    };
                println!(
                    "| {} | {peak:.0} | {} | {:.2} | {:.1} | {model} | {frac} | {frac_top} | {:.1}× |",
                    isa.name(),
                    m.label(),
                    t * 1e3,
                    1.0 / t,
                    products / t
                );
            }
        }
    }
    super::bench_cull::report(
        &ctx,
        &args.cull_deg.0,
        args.frames,
        &positions,
        &normals,
        &pose,
        &pose_receivers,
    );
    super::bench_overlap::report(
        &ctx,
        args.overlap_frames as usize,
        &positions,
        &normals,
        &pose,
        &pose_receivers,
    );
    Ok(())
}

/// Receivers of a timed frame at rest: positions and normals in shading order, and where
/// each one's radiance goes in the file's vertex order (`None`: the same order).
#[derive(Clone, Copy)]
struct Receivers<'a> {
    positions: &'a [Vec3],
    normals: &'a [Vec3],
    order: Option<&'a [u32]>,
}

/// The CPU clock from /proc/cpuinfo (first core), or 3 GHz when it cannot be read.
fn cpu_ghz() -> f64 {
    std::fs::read_to_string("/proc/cpuinfo")
        .ok()
        .and_then(|s| {
            s.lines()
                .find(|l| l.starts_with("cpu MHz"))
                .and_then(|l| l.split(':').nth(1))
                .and_then(|v| v.trim().parse::<f64>().ok())
        })
        .map(|mhz| mhz / 1e3)
        .unwrap_or(3.0)
}

#[cfg(test)]
mod tests {
    use super::parse_angles;

    #[test]
    fn cull_angles_parse_empty_lists_and_refuse_bad_ones() {
        assert!(parse_angles("").unwrap().0.is_empty());
        assert_eq!(parse_angles("2, 5").unwrap().0, vec![2.0, 5.0]);
        assert!(parse_angles("90").unwrap_err().contains("between 0 and 90"));
        assert!(parse_angles("x").is_err());
        assert!(parse_angles("nan").is_err());
    }
}
