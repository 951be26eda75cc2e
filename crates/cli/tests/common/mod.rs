//! Helpers shared by the CLI integration tests: a scratch folder per test and the real
//! `prt` binary run in it.

#![allow(dead_code)] // each test binary uses a different subset

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

/// A fresh empty folder for one test of `suite`, outside the repository (so commands are
/// tried from a folder that is not the repository root); nextest runs each test in its own
/// process, so the process id keeps concurrent runs apart.
pub fn scratch(suite: &str, test: &str) -> PathBuf {
    let dir = std::env::temp_dir()
        .join(format!("prt-cli-{suite}"))
        .join(format!("{test}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    dir
}

/// Runs `prt` in `cwd` with `args`, without `PRT_ASSETS` (the built-in demo assets are used).
pub fn prt(cwd: &Path, args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_prt"))
        .args(args)
        .current_dir(cwd)
        .env_remove("PRT_ASSETS")
        .output()
        .expect("cannot run prt")
}

/// A file under the repository's `assets/`.
pub fn asset(rel: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("../../assets")
        .join(rel)
}

/// The `r,g,b` values of a per-vertex CSV (`index,r,g,b` with a header), in order.
pub fn read_csv(p: &Path) -> Vec<f64> {
    std::fs::read_to_string(p)
        .unwrap()
        .lines()
        .skip(1)
        .flat_map(|l| {
            l.split(',')
                .skip(1)
                .map(|v| v.parse::<f64>().unwrap())
                .collect::<Vec<_>>()
        })
        .collect()
}

/// Standard error as text.
pub fn stderr(o: &Output) -> String {
    String::from_utf8_lossy(&o.stderr).into_owned()
}

/// Standard output as text.
pub fn stdout(o: &Output) -> String {
    String::from_utf8_lossy(&o.stdout).into_owned()
}

/// Asserts that `o` succeeded, printing its output otherwise.
pub fn ok(o: &Output) {
    assert!(
        o.status.success(),
        "status {:?}\nstdout:\n{}\nstderr:\n{}",
        o.status,
        stdout(o),
        stderr(o)
    );
}

/// Bakes the intersection field of `scene` at `res` into `dir/c.ifield`, asserting success.
pub fn bake_ifield(dir: &Path, scene: &str, res: u32) {
    let res = res.to_string();
    ok(&prt(
        dir,
        &[
            "ifield", "bake", "--scene", scene, "--res", &res, "--out", "c.ifield",
        ],
    ));
}

/// A tiny BTF (4×4 texels, 2×2 views, 8×8 lights) and its 2-lobe, 3-band RTT in `dir`.
pub fn tiny_rtt(dir: &Path) -> (PathBuf, PathBuf) {
    let btf = dir.join("t.btf");
    let rtt = dir.join("t.rtt");
    ok(&prt(
        dir,
        &[
            "btf",
            "synth",
            "--pattern",
            "bumps",
            "--brdf",
            "lambert",
            "--res",
            "4",
            "--views",
            "2x2",
            "--spp",
            "1",
            "--grid",
            "16",
            "--out",
            "t.btf",
        ],
    ));
    ok(&prt(
        dir,
        &[
            "btf", "fit", "--btf", "t.btf", "--lobes", "2", "--bands", "3", "--out", "t.rtt",
        ],
    ));
    (btf, rtt)
}
