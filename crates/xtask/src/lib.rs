//! Developer tasks of the `prt` workspace (not published, not a dependency of any
//! runtime crate).
//!
//! The only task is `codegen`: it writes the generated sources of `prt-sh` under
//! `crates/sh/src/generated/`, each emitted as text and formatted with the `rustfmt`
//! binary (the workspace's `rustfmt.toml`, edition 2024), so that `cargo fmt --check`
//! leaves them alone:
//!
//! - `basis.rs` ([`basis::source`]): the hard-coded real SH basis for 1 to 8 bands,
//!   generic over `prt_sh::lanes::ShLane` (Cartesian associated-Legendre recurrence
//!   with the normalisation folded into its constants; Sloan, "Efficient spherical
//!   harmonic evaluation", JCGT 2013).
//! - `product.rs` ([`kernels::source`]): straight-line SH product and squaring kernels
//!   for `prt_sh::product::GENERATED_BANDS`, from the exact triple-product tensor Γ
//!   that `prt_sh::TripleProduct` computes at run time.
//!
//! - `crates/gpu/src/generated/basis.wgsl` and `product.wgsl` ([`basis::wgsl_source`],
//!   [`kernels::wgsl_source`]): the WGSL twins of the two files above for `prt-gpu`'s
//!   compute shaders, the same programs, pair order and `f32` constants (not formatted).
//!
//! The generated files are data of `prt-sh` and `prt-gpu`, checked in; `prt-sh` does not depend on
//! this crate. Entry points: [`codegen`] (what `cargo run -p prt-xtask -- codegen
//! [--check]` runs), [`generated_files`] (the files as they should be, in memory; the
//! staleness tests compare them with the checked-in ones).

pub mod basis;
pub mod kernels;

use std::io::Write;
use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};

/// The command that regenerates every generated file.
pub const REGENERATE: &str = "cargo run -p prt-xtask -- codegen";

/// One generated file: its path relative to the workspace root and its contents.
#[derive(Clone, Debug)]
pub struct GeneratedFile {
    /// Path relative to the workspace root, `/`-separated.
    pub path: &'static str,
    /// The formatted source.
    pub contents: String,
}

/// What [`codegen`] did: one line per file, and how many were stale.
#[derive(Clone, Debug, Default)]
pub struct CodegenReport {
    /// `"<path>: up to date"`, `"<path>: rewritten"` or `"<path>: stale"`.
    pub lines: Vec<String>,
    /// Files whose checked-in contents differ from the generators' output.
    pub n_stale: usize,
}

/// The workspace root (two levels above this crate's manifest).
pub fn workspace_root() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .ancestors()
        .nth(2)
        .map(Path::to_path_buf)
        .unwrap_or_else(|| PathBuf::from("."))
}

/// Formats Rust source text with the `rustfmt` binary (`--edition 2024 --emit stdout`,
/// the workspace's `rustfmt.toml`).
///
/// # Errors
/// If `rustfmt` cannot be started or rejects the text (its stderr is returned).
pub fn rustfmt(source: &str) -> Result<String, String> {
    let root = workspace_root();
    let mut cmd = Command::new(std::env::var_os("RUSTFMT").unwrap_or_else(|| "rustfmt".into()));
    cmd.args(["--edition", "2024", "--emit", "stdout"]);
    let config = root.join("rustfmt.toml");
    if config.is_file() {
        cmd.arg("--config-path").arg(config);
    }
    let mut child = cmd
        .current_dir(&root)
        .stdin(Stdio::piped())
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .map_err(|e| {
            format!("cannot run rustfmt (is it installed? `rustup component add rustfmt`): {e}")
        })?;
    let mut stdin = child.stdin.take().ok_or("rustfmt: no stdin")?;
    let text = source.to_owned();
    // Write from another thread so a large output cannot dead-lock the pipes.
    let writer = std::thread::spawn(move || stdin.write_all(text.as_bytes()));
    let out = child
        .wait_with_output()
        .map_err(|e| format!("rustfmt: {e}"))?;
    writer
        .join()
        .map_err(|_| "rustfmt: writer thread panicked".to_string())?
        .map_err(|e| format!("rustfmt: writing its input: {e}"))?;
    if !out.status.success() {
        return Err(format!(
            "rustfmt failed ({}): {}",
            out.status,
            String::from_utf8_lossy(&out.stderr)
        ));
    }
    String::from_utf8(out.stdout).map_err(|e| format!("rustfmt printed invalid UTF-8: {e}"))
}

/// Every generated file as the generators emit it now, formatted.
///
/// # Errors
/// If `rustfmt` fails (see [`rustfmt`]).
pub fn generated_files() -> Result<Vec<GeneratedFile>, String> {
    Ok(vec![
        GeneratedFile {
            path: "crates/sh/src/generated/basis.rs",
            contents: rustfmt(&basis::source())?,
        },
        GeneratedFile {
            path: "crates/sh/src/generated/product.rs",
            contents: rustfmt(&kernels::source())?,
        },
        GeneratedFile {
            path: "crates/gpu/src/generated/basis.wgsl",
            contents: basis::wgsl_source(),
        },
        GeneratedFile {
            path: "crates/gpu/src/generated/product.wgsl",
            contents: kernels::wgsl_source(),
        },
    ])
}

/// Regenerates every file (`check == false`: rewrites the stale ones) or only compares
/// (`check == true`: writes nothing and counts the stale ones).
///
/// # Errors
/// If `rustfmt` fails or a file cannot be written.
pub fn codegen(check: bool) -> Result<CodegenReport, String> {
    let root = workspace_root();
    let mut report = CodegenReport::default();
    for file in generated_files()? {
        let path = root.join(file.path);
        let have = std::fs::read_to_string(&path).unwrap_or_default();
        let status = if have == file.contents {
            "up to date"
        } else if check {
            report.n_stale += 1;
            "stale"
        } else {
            write_atomically(&path, &file.contents)?;
            "rewritten"
        };
        report.lines.push(format!("{}: {status}", file.path));
    }
    Ok(report)
}

/// Writes `contents` to a temporary file beside `path`, then renames it over `path`.
fn write_atomically(path: &Path, contents: &str) -> Result<(), String> {
    let dir = path
        .parent()
        .ok_or_else(|| format!("{}: no parent folder", path.display()))?;
    std::fs::create_dir_all(dir).map_err(|e| format!("{}: {e}", dir.display()))?;
    let tmp = dir.join(format!(
        ".{}.tmp-{}",
        path.file_name()
            .map(|n| n.to_string_lossy())
            .unwrap_or_default(),
        std::process::id()
    ));
    std::fs::write(&tmp, contents).map_err(|e| format!("{}: {e}", tmp.display()))?;
    std::fs::rename(&tmp, path).map_err(|e| {
        let _ = std::fs::remove_file(&tmp);
        format!("{}: {e}", path.display())
    })
}
