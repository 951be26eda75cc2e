//! `prt btf synth | fit | inspect`: synthetic BTFs, their RTT and ZH lobes, and images of
//! BTF slices.
//!
//! - `prt btf synth --pattern weave|bricks|bumps|scales|flat --brdf lambert|phong[:EXP]|as[:NU:NV]
//!   [--res 32] [--views 4x4] [--lights 8x8] [--spp 4] [--amplitude 0.08] [--grid 64]
//!   [--seed 0] --out F.btf [--ubo2003 DIR]`
//! - `prt btf fit --btf F.btf [--lobes 4] [--bands 4] --out F.rtt` prints `E = …` for every
//!   lobe count up to `--lobes` (absolute, summed over texels, view bins and RGB, and relative
//!   to the RTT's energy).
//! - `prt btf inspect F.btf [--out DIR]` prints the shape and writes PNGs of texel images for a
//!   few (view, light) pairs.

use std::path::PathBuf;
use std::time::Instant;

use anyhow::{Context, bail};
use prt_biscale::btf::{Btf, DirSampling, MicroBrdf, Pattern, SynthConfig, synthesize};
use prt_biscale::lobes::{FitConfig, MAX_LOBES, fit_lobes};
use prt_biscale::rtt::{MAX_RTT_BANDS, project_rtt};

/// Arguments of `prt btf`.
#[derive(clap::Args)]
pub struct Args {
    #[command(subcommand)]
    command: Sub,
}

#[derive(clap::Subcommand)]
enum Sub {
    /// Synthesise a BTF by ray tracing a tileable height field (masking, self-shadowing).
    Synth(SynthArgs),
    /// Project a BTF onto SH (the RTT) and fit ZH lobes; prints the fitting error E.
    Fit(FitArgs),
    /// Print a BTF's shape and write PNG images of a few view/light slices.
    Inspect(InspectArgs),
}

#[derive(clap::Args)]
struct SynthArgs {
    /// Meso geometry: weave, bricks, bumps, scales or flat.
    #[arg(long, default_value = "bumps")]
    pattern: String,
    /// Micro BRDF: lambert, phong[:EXP] (kd 0.6, ks 0.3, default exponent 15) or as[:NU:NV]
    /// (Ashikhmin–Shirley, R_d 0.58, R_s 0.42, default 16:160, the dissertation's Helm).
    #[arg(long, default_value = "lambert")]
    brdf: String,
    /// Texels per side (1..=512).
    #[arg(long, default_value_t = 32)]
    res: u32,
    /// View sampling: THETAxPHI equal-area bins, or ubo81.
    #[arg(long, default_value = "4x4")]
    views: String,
    /// Light sampling: THETAxPHI equal-area bins (default 8x8 = 64), or ubo81.
    #[arg(long, default_value = "8x8")]
    lights: String,
    /// View rays per texel (1..=256, rounded up to a square).
    #[arg(long, default_value_t = 4)]
    spp: u32,
    /// Peak height of the pattern in tile units (0..=0.5).
    #[arg(long, default_value_t = 0.08)]
    amplitude: f32,
    /// Height grid points per tile side (4..=1024).
    #[arg(long, default_value_t = 64)]
    grid: u32,
    /// Seed of the texel jitter.
    #[arg(long, default_value_t = 0)]
    seed: u64,
    /// Output BTF archive.
    #[arg(long)]
    out: PathBuf,
    /// Also write the Bonn UBO2003 image directory (needs --views ubo81 --lights ubo81).
    #[arg(long)]
    ubo2003: Option<PathBuf>,
}

#[derive(clap::Args)]
struct FitArgs {
    /// Input BTF archive (`prt btf synth`).
    #[arg(long)]
    btf: PathBuf,
    /// ZH lobes per texel and view bin (1..=4).
    #[arg(long, default_value_t = 4)]
    lobes: usize,
    /// SH bands of the RTT (2..=8; the dissertation uses 4 to 6).
    #[arg(long, default_value_t = 4)]
    bands: usize,
    /// Output RTT archive (RTT and lobes).
    #[arg(long)]
    out: PathBuf,
}

#[derive(clap::Args)]
struct InspectArgs {
    /// A BTF archive, or a UBO2003 directory.
    file: PathBuf,
    /// Folder for the slice images (none written without it).
    #[arg(long)]
    out: Option<PathBuf>,
}

/// Runs `prt btf`.
pub fn run(args: &Args) -> anyhow::Result<()> {
    match &args.command {
        Sub::Synth(a) => synth(a),
        Sub::Fit(a) => fit(a),
        Sub::Inspect(a) => inspect(a),
    }
}

fn synth(a: &SynthArgs) -> anyhow::Result<()> {
    let pattern = Pattern::from_name(&a.pattern).with_context(|| {
        format!(
            "--pattern {:?}: expected weave, bricks, bumps, scales or flat",
            a.pattern
        )
    })?;
    let brdf = MicroBrdf::parse(&a.brdf).map_err(|e| anyhow::anyhow!("--brdf: {e}"))?;
    let view = DirSampling::parse(&a.views).map_err(|e| anyhow::anyhow!("--views: {e}"))?;
    let light = DirSampling::parse(&a.lights).map_err(|e| anyhow::anyhow!("--lights: {e}"))?;
    if !(1..=256).contains(&a.spp) {
        bail!("--spp {} outside 1..=256", a.spp);
    }
    if !(4..=1024).contains(&a.grid) {
        bail!("--grid {} outside 4..=1024", a.grid);
    }
    if !(a.amplitude.is_finite() && (0.0..=0.5).contains(&a.amplitude)) {
        bail!("--amplitude {} outside 0..=0.5", a.amplitude);
    }
    Btf::checked_len(a.res, a.res, view, light).map_err(|e| anyhow::anyhow!("{e}"))?;
    let cfg = SynthConfig {
        pattern,
        brdf,
        amplitude: a.amplitude,
        grid: a.grid,
        res: a.res,
        view,
        light,
        spp: a.spp,
        seed: a.seed,
    };
    let t0 = Instant::now();
    let btf = synthesize(&cfg);
    let secs = t0.elapsed().as_secs_f64();
    let src = vec![
        ("pattern".to_owned(), pattern.name().to_owned()),
        ("brdf".to_owned(), brdf.label()),
        ("amplitude".to_owned(), a.amplitude.to_string()),
        ("grid".to_owned(), a.grid.to_string()),
        ("spp".to_owned(), a.spp.to_string()),
        ("seed".to_owned(), a.seed.to_string()),
    ];
    prt_io::btf::write_btf(&a.out, &btf, &src)?;
    if let Some(dir) = &a.ubo2003 {
        prt_io::btf::write_ubo2003(dir, &btf, None)?;
        println!("wrote {}", dir.display());
    }
    println!(
        "btf {}x{} texels, {} views x {} lights, {} / {}: {:.2} s, wrote {}",
        a.res,
        a.res,
        view.len(),
        light.len(),
        pattern.name(),
        brdf.label(),
        secs,
        a.out.display()
    );
    Ok(())
}

fn fit(a: &FitArgs) -> anyhow::Result<()> {
    if !(1..=MAX_LOBES).contains(&a.lobes) {
        bail!("--lobes {} outside 1..={MAX_LOBES}", a.lobes);
    }
    if !(2..=MAX_RTT_BANDS).contains(&a.bands) {
        bail!("--bands {} outside 2..={MAX_RTT_BANDS}", a.bands);
    }
    let (btf, mut src) = prt_io::btf::read_btf(&a.btf)?;
    let t0 = Instant::now();
    let rtt = project_rtt(&btf, a.bands);
    let (lobes, report) = fit_lobes(
        &rtt,
        &FitConfig {
            n_lobes: a.lobes,
            coherence: true,
        },
    );
    let secs = t0.elapsed().as_secs_f64();
    let cells = rtt.n_cells() as f64;
    println!(
        "rtt: {} bands, {} texels x {} view bins; energy sum |B|^2 = {:.6e}",
        a.bands,
        rtt.res_u * rtt.res_v,
        rtt.view.len(),
        report.energy
    );
    for (n, e) in report.error_per_n.iter().enumerate() {
        println!(
            "N = {}: E = {:.6e} (mean per cell {:.3e}, relative {:.3e})",
            n + 1,
            e,
            e / cells,
            e / report.energy.max(1e-30)
        );
    }
    println!("fit time {secs:.2} s");
    src.push(("btf".to_owned(), a.btf.display().to_string()));
    src.push((
        "fit_error_rel".to_owned(),
        format!(
            "{:.6}",
            report.error_per_n.last().copied().unwrap_or(0.0) / report.energy.max(1e-30)
        ),
    ));
    prt_io::btf::write_rtt(&a.out, &rtt, Some(&lobes), &src)?;
    println!("wrote {}", a.out.display());
    Ok(())
}

fn inspect(a: &InspectArgs) -> anyhow::Result<()> {
    let (btf, src) = if a.file.is_dir() {
        (
            prt_io::btf::read_ubo2003(&a.file, &prt_io::Limits::default())?,
            Vec::new(),
        )
    } else {
        prt_io::btf::read_btf(&a.file)?
    };
    println!("file: {}", a.file.display());
    println!("texels: {}x{}", btf.res_u, btf.res_v);
    println!("views: {} ({})", btf.view.len(), btf.view.label());
    println!("lights: {} ({})", btf.light.len(), btf.light.label());
    for (k, v) in &src {
        println!("source {k}: {v}");
    }
    let max = btf.data.iter().flatten().fold(0.0f32, |m, &x| m.max(x));
    let mean = btf.data.iter().flatten().map(|&x| x as f64).sum::<f64>()
        / (btf.data.len() * 3).max(1) as f64;
    println!("values: max {max:.4}, mean {mean:.4}");
    let Some(dir) = &a.out else {
        return Ok(());
    };
    std::fs::create_dir_all(dir).with_context(|| format!("creating {}", dir.display()))?;
    let views = btf.view.dirs();
    let lights = btf.light.dirs();
    // Head-on view, and the most grazing view; lights head-on, 45° and grazing.
    let pick = |dirs: &[[f32; 3]], z: f32| {
        (0..dirs.len())
            .min_by(|&i, &j| {
                (dirs[i][2] - z)
                    .abs()
                    .partial_cmp(&(dirs[j][2] - z).abs())
                    .unwrap_or(std::cmp::Ordering::Equal)
            })
            .unwrap_or(0)
    };
    let scale = if max > 0.0 { 0.8 / max } else { 1.0 };
    let tile = 3u32;
    for vi in [pick(&views, 1.0), pick(&views, 0.0)] {
        for li in [pick(&lights, 1.0), pick(&lights, 0.707), pick(&lights, 0.0)] {
            // 3 × 3 tiles of the texel image, to show that tiles join without seams.
            let (w, h) = (btf.res_u * tile, btf.res_v * tile);
            let mut img = Vec::with_capacity((w * h) as usize);
            for y in 0..h {
                for x in 0..w {
                    let b = btf.get(x % btf.res_u, btf.res_v - 1 - (y % btf.res_v), vi, li);
                    img.push(b.map(|c| c * scale));
                }
            }
            let name = format!("slice_v{vi:03}_l{li:03}.png");
            let path = dir.join(&name);
            prt_io::write_png_srgb(
                &path,
                prt_io::ImageView {
                    width: w,
                    height: h,
                    texels: &img,
                },
            )?;
            println!(
                "wrote {} (view {:?}, light {:?})",
                path.display(),
                views[vi],
                lights[li]
            );
        }
    }
    Ok(())
}
