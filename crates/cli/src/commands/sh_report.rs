//! `prt sh-report`: how well each SH exponentiation method reproduces the product of
//! many blockers' visibilities, and what it costs per receiver (`shexp.md` test 10).

use anyhow::{Context, bail};
use prt_sh::{
    ExpMethod,
    experiment::{CompareConfig, compare_methods},
};
use std::io::Write;

/// Arguments of `prt sh-report`.
#[derive(clap::Args, Debug)]
#[command(
    long_about = "For random sets of spherical blockers around one receiver, compares the SH \
visibility from per-blocker sequential products and from log-space accumulation followed by one \
exponentiation (exact eigen, OL, HYB, the dissertation's PS*-2 = two-term series with per-receiver squarings, \
and our 4-term PS4-fixed2 and PS4+auto) against the exact product of the binary visibilities, \
projected on a fine grid. Errors are relative L2 over the coefficients and relative error of the \
shaded value under a sky light (1 above the horizon, 0.2 below) for normal +z; costs are medians \
per receiver on one thread."
)]
pub struct Args {
    /// SH band count n (n² coefficients), 2 to 8.
    #[arg(long, default_value_t = 4)]
    bands: usize,
    /// Comma-separated blocker counts K.
    #[arg(long, value_delimiter = ',', default_value = "8,20,40")]
    blockers: Vec<usize>,
    /// Random configurations per blocker count.
    #[arg(long, default_value_t = 30)]
    trials: usize,
    /// Seed of the random configurations.
    #[arg(long, default_value_t = 1)]
    seed: u64,
    /// Smallest cap half-angle in degrees.
    #[arg(long, default_value_t = 3.0)]
    alpha_min_deg: f64,
    /// Largest cap half-angle in degrees.
    #[arg(long, default_value_t = 30.0)]
    alpha_max_deg: f64,
    /// HYB threshold T on ‖f̂‖ before squaring.
    #[arg(long, default_value_t = 0.25)]
    hyb_threshold: f32,
    /// Ground-truth grid resolution in z (φ gets twice as many).
    #[arg(long, default_value_t = 400)]
    grid: usize,
}

/// A speed-up with two significant digits below 10 (`0.013`, `0.50`, `2.4`) and none
/// above, so that a method much slower than the baseline never shows as `0.0`.
fn ratio(x: f64) -> String {
    if !x.is_finite() || x <= 0.0 {
        return format!("{x}");
    }
    if x >= 10.0 {
        return format!("{x:.0}");
    }
    let decimals = (1.0 - x.log10().floor()).max(1.0) as usize;
    format!("{x:.decimals$}")
}

/// Runs the report and prints a Markdown table.
pub fn run(args: &Args) -> anyhow::Result<()> {
    if !(2..=prt_sh::MAX_BANDS).contains(&args.bands) {
        bail!(
            "--bands must be between 2 and {}, got {}",
            prt_sh::MAX_BANDS,
            args.bands
        );
    }
    if args.blockers.is_empty() || args.trials == 0 {
        bail!("need at least one blocker count and one trial");
    }
    if args.blockers.iter().any(|&k| k > 10_000) || args.trials > 10_000 || args.grid > 20_000 {
        bail!("--blockers and --trials are limited to 10000 each and --grid to 20000");
    }
    if !(args.hyb_threshold > 0.0 && args.hyb_threshold.is_finite()) {
        bail!(
            "--hyb-threshold must be a positive number, got {}",
            args.hyb_threshold
        );
    }
    if !(0.0..=90.0).contains(&args.alpha_min_deg)
        || !(args.alpha_min_deg..=90.0).contains(&args.alpha_max_deg)
    {
        bail!("need 0 ≤ --alpha-min-deg ≤ --alpha-max-deg ≤ 90");
    }
    if args.grid < 10 {
        bail!("--grid must be at least 10");
    }
    let config = CompareConfig {
        n_bands: args.bands,
        blocker_counts: args.blockers.clone(),
        trials: args.trials,
        alpha_range_deg: (args.alpha_min_deg, args.alpha_max_deg),
        grid: (args.grid, 2 * args.grid),
        seed: args.seed,
        methods: vec![
            ExpMethod::Exact,
            ExpMethod::Ol,
            ExpMethod::Hyb {
                threshold: args.hyb_threshold,
            },
            ExpMethod::Ps2 {
                threshold: prt_sh::PS2_THRESHOLD,
            },
            ExpMethod::PsStar {
                terms: 4,
                squarings: 2,
            },
            ExpMethod::PsAdaptive {
                terms: 4,
                threshold: 1.0,
            },
        ],
    };
    let bar = super::common::progress_bar("trials", 1);
    let rows = compare_methods(&config, |done, total| {
        bar.set_length(total as u64);
        bar.set_position(done as u64);
    });
    bar.finish_and_clear();
    let mut out = std::io::stdout().lock();
    writeln!(
        out,
        "SH exponentiation vs exact blocker products: n = {} bands, {} trials per K, cap half-angles {}°–{}°, seed {}",
        args.bands, args.trials, args.alpha_min_deg, args.alpha_max_deg, args.seed
    )?;
    writeln!(
        out,
        "error = mean relative error vs ground truth, coefficients / shading; cost = median µs per receiver (1 thread)"
    )?;
    for row in &rows {
        writeln!(
            out,
            "\nK = {} blockers (mean ‖f̂‖ = {:.2})\n",
            row.n_blockers, row.mean_norm
        )?;
        writeln!(
            out,
            "| method | coeff. error | shading error | µs / receiver | speed-up vs products |"
        )?;
        writeln!(out, "|---|---|---|---|---|")?;
        let base = row.methods[0].micros_per_receiver;
        for m in &row.methods {
            writeln!(
                out,
                "| {} | {:.2}% | {:.2}% | {:.2} | {}× |",
                m.label,
                100.0 * m.coeff_error,
                100.0 * m.shading_error,
                m.micros_per_receiver,
                ratio(base / m.micros_per_receiver)
            )?;
        }
    }
    out.flush().context("writing the report")?;
    Ok(())
}

#[cfg(test)]
mod tests {
    #[test]
    fn ratios_keep_two_significant_digits() {
        assert_eq!(super::ratio(0.0123), "0.012");
        assert_eq!(super::ratio(0.5), "0.50");
        assert_eq!(super::ratio(1.0), "1.0");
        assert_eq!(super::ratio(2.44), "2.4");
        assert_eq!(super::ratio(123.4), "123");
        assert_ne!(super::ratio(0.04), "0.0");
    }
}
