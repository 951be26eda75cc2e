//! `cargo run -p prt-xtask -- codegen [--check]`: regenerates the generated sources of
//! `prt-sh` and `prt-gpu` (or, with `--check`, fails if a checked-in file differs from what the
//! generators emit now). See the library docs of `prt_xtask`.

use std::process::ExitCode;

const USAGE: &str = "usage: cargo run -p prt-xtask -- codegen [--check]
  codegen          rewrite crates/sh/src/generated/*.rs and crates/gpu/src/generated/*.wgsl
  codegen --check  fail (exit 1) if a generated file is stale; write nothing";

fn main() -> ExitCode {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let check = match args.iter().map(String::as_str).collect::<Vec<_>>()[..] {
        ["codegen"] => false,
        ["codegen", "--check"] => true,
        ["-h"] | ["--help"] | ["help"] => {
            println!("{USAGE}");
            return ExitCode::SUCCESS;
        }
        _ => {
            eprintln!("{USAGE}");
            return ExitCode::from(2);
        }
    };
    match prt_xtask::codegen(check) {
        Ok(report) => {
            for line in &report.lines {
                println!("{line}");
            }
            if check && report.n_stale > 0 {
                eprintln!(
                    "{} generated file(s) stale: run `{}`",
                    report.n_stale,
                    prt_xtask::REGENERATE
                );
                ExitCode::FAILURE
            } else {
                ExitCode::SUCCESS
            }
        }
        Err(e) => {
            eprintln!("error: {e}");
            ExitCode::FAILURE
        }
    }
}
