//! `prt`: the command line of the precomputed-radiance-transfer toolkit.
//!
//! Each subcommand parses its arguments into a config and calls one library function;
//! its body lives in `commands/NAME.rs`.

mod commands;

use clap::{Parser, Subcommand};

/// Precomputation-based interactive global illumination: bakes, renders, reports and benchmarks.
#[derive(Parser)]
#[command(name = "prt", version, about, long_about = None, propagate_version = true)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand)]
enum Command {
    /// Compare SH exponentiation methods (OL, HYB, PS*-2, PS4 variants, exact) against the exact product of random blockers.
    ShReport(commands::sh_report::Args),
    /// SHEXP soft shadows on a built-in dynamic scene: PNG frames, timings, accuracy against ray tracing.
    Shexp(commands::shexp::Args),
    /// Throughput benchmarks (`prt bench rays --mesh M`).
    Bench(commands::bench::Args),
    /// Render an image of a mesh under an environment map (path-traced reference or classic PRT).
    Render(commands::render::Args),
    /// Per-vertex radiance for albedo 1 (irradiance / π) as CSV, by Monte Carlo or classic PRT.
    ShadeVertices(commands::shade_vertices::Args),
    /// Per-vertex bakes as archives, shardable with --shard i/N: `transfer`, `spheres`, `selfvis`.
    Bake(commands::bake::Args),
    /// Join the shard archives of one bake into the archive of the whole bake.
    Merge(commands::merge::Args),
    /// Print a summary of a bake archive.
    Inspect(commands::inspect::Args),
    /// Synthetic BTFs: `synth` (height field + micro BRDF, ray traced), `fit` (RTT and ZH lobes, prints E), `inspect`.
    Btf(commands::btf::Args),
    /// Bi-scale radiance transfer on a deforming object: SHEXP macro shadows + RTT lobes, PNG frames, APNG, error and timing tables.
    Biscale(commands::biscale::Args),
    /// Intersection fields: `bake`, `merge`, `stats`, `query` (line-space visibility, Ren et al. 2005).
    Ifield(commands::ifield::Args),
    /// All-frequency bi-scale transfer: bake, compress (lossless biclustering), shade-vertices, render.
    Allfreq(commands::allfreq::Args),
    /// Interactive viewer: SHEXP soft shadows on a demo scene, a glTF scene or a mesh (`--screenshot F.png` for a headless capture).
    #[cfg(feature = "viewer")]
    View(commands::view::Args),
}

/// Prints errors as one chain of causes (`error: what: why`, each cause once), without a
/// backtrace, and exits with status 1. SIGINT and SIGTERM remove the temporary files of
/// writes in progress and exit with status 130. Standard output closed or full mid-print
/// ends the run quietly too (see [`install_stdout_error_hook`]).
fn main() -> std::process::ExitCode {
    install_interrupt_handler();
    install_stdout_error_hook();
    match run(Cli::parse()) {
        Ok(()) => std::process::ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("error: {}", error_chain(&e));
            std::process::ExitCode::FAILURE
        }
    }
}

/// On SIGINT / SIGTERM (and SIGHUP): remove what `prt_io::write_atomically` has not yet
/// renamed into place, then exit 130 (128 + SIGINT, the shell convention).
fn install_interrupt_handler() {
    let r = ctrlc::set_handler(|| {
        let n = prt_io::remove_temporary_files();
        if n > 0 {
            eprintln!("\ninterrupted: removed {n} unfinished output file(s)");
        } else {
            eprintln!("\ninterrupted");
        }
        std::process::exit(130);
    });
    if let Err(e) = r {
        eprintln!("warning: cannot install the interrupt handler: {e}");
    }
}

/// `println!` panics when standard output is a pipe closed early (`prt ifield stats F |
/// head -1`) or a full device (`> /dev/full`). Such a panic ends the run without a panic
/// report: quietly with status 141 (128 + SIGPIPE, what a tool killed by the signal
/// reports) for a closed pipe, else with a one-line error and status 1; the temporary
/// files of writes in progress are removed first. Every other panic keeps the default
/// report.
fn install_stdout_error_hook() {
    use std::io::Write;
    let default = std::panic::take_hook();
    std::panic::set_hook(Box::new(move |info| {
        let payload = info.payload();
        let msg = payload
            .downcast_ref::<String>()
            .map(String::as_str)
            .or_else(|| payload.downcast_ref::<&str>().copied())
            .unwrap_or("");
        if let Some(why) = msg.strip_prefix("failed printing to stdout: ") {
            prt_io::remove_temporary_files();
            if why.starts_with("Broken pipe") {
                std::process::exit(141);
            }
            // Not `eprintln!`: a closed standard error would panic inside the hook.
            let _ = writeln!(
                std::io::stderr(),
                "error: writing to standard output: {why}"
            );
            std::process::exit(1);
        }
        default(info);
    }));
}

/// The message and its causes joined by `: `, leaving out a cause whose text the
/// message so far already contains (an error that prints its source, as `std::io`
/// wrappers do, would otherwise show it twice).
fn error_chain(e: &anyhow::Error) -> String {
    let mut msg = e.to_string();
    for cause in e.chain().skip(1) {
        let c = cause.to_string();
        if !msg.contains(&c) {
            msg.push_str(": ");
            msg.push_str(&c);
        }
    }
    msg
}

fn run(cli: Cli) -> anyhow::Result<()> {
    match cli.command {
        Command::ShReport(args) => commands::sh_report::run(&args),
        Command::Bench(args) => commands::bench::run(&args),
        Command::Shexp(args) => commands::shexp::run(&args),
        Command::Render(args) => commands::render::run(&args),
        Command::ShadeVertices(args) => commands::shade_vertices::run(&args),
        Command::Bake(args) => commands::bake::run(&args),
        Command::Merge(args) => commands::merge::run(&args),
        Command::Inspect(args) => commands::inspect::run(&args),
        Command::Btf(args) => commands::btf::run(&args),
        Command::Biscale(args) => commands::biscale::run(&args),
        Command::Ifield(args) => commands::ifield::run(&args),
        Command::Allfreq(args) => commands::allfreq::run(&args),
        #[cfg(feature = "viewer")]
        Command::View(args) => commands::view::run(&args),
    }
}
