//! `prt view` as a user starts it, under Xvfb: `--screenshot` after a few frames of the
//! default scene (the `moving-objects` demo, the built-in studio map), the window's 3D
//! viewport compared with `--reference`, the CPU rasterizer's render of the same frame
//! (same camera, same per-vertex SHEXP colours). Without `xvfb-run` or a graphics adapter
//! the test prints `skipped: ...`; with `PRT_REQUIRE_GPU=1` (CI) it fails instead.
#![cfg(feature = "viewer")]

mod common;

use std::path::{Path, PathBuf};
use std::process::Command;

/// Mean absolute difference over the viewport's RGB bytes, in 8-bit steps (the reasons
/// and the figures measured on lavapipe are in `crates/viewer/tests/screenshot.rs`: mean
/// 0.0012, p99 0; room is left for hardware GPUs' 1-step unorm rounding).
const TOL_MEAN_ABS: f64 = 0.25;

/// 99th percentile of the per-byte absolute difference, in 8-bit steps (silhouette pixels,
/// where the rasterizers' coverage rules differ, are far fewer than 1 %).
const TOL_P99: u8 = 2;

fn require_gpu() -> bool {
    std::env::var("PRT_REQUIRE_GPU").is_ok_and(|v| v == "1")
}

fn skip_or_fail(why: &str) {
    assert!(
        !require_gpu(),
        "PRT_REQUIRE_GPU=1 but prt view cannot run: {why}"
    );
    println!("skipped: prt view screenshot test: {why}");
}

fn has_xvfb_run() -> bool {
    std::env::var_os("PATH")
        .is_some_and(|paths| std::env::split_paths(&paths).any(|p| p.join("xvfb-run").is_file()))
}

/// `(width, height, RGB bytes)` of an 8-bit RGB PNG.
fn read_png(path: &Path) -> (u32, u32, Vec<u8>) {
    let decoder = png::Decoder::new(std::io::BufReader::new(
        std::fs::File::open(path).expect("open png"),
    ));
    let mut reader = decoder.read_info().expect("png header");
    let mut buf = vec![0; reader.output_buffer_size().expect("png size")];
    let info = reader.next_frame(&mut buf).expect("png data");
    assert_eq!(info.color_type, png::ColorType::Rgb);
    buf.truncate(info.buffer_size());
    (info.width, info.height, buf)
}

/// A folder for `XDG_RUNTIME_DIR` inside `dir` (mode 0700, as the spec asks).
fn runtime_dir(dir: &Path) -> PathBuf {
    let runtime = dir.join("xdg");
    std::fs::create_dir_all(&runtime).expect("runtime dir");
    #[cfg(unix)]
    {
        use std::os::unix::fs::PermissionsExt;
        std::fs::set_permissions(&runtime, std::fs::Permissions::from_mode(0o700)).expect("chmod");
    }
    runtime
}

/// Runs `prt view ARGS --screenshot shot.png --reference ref.png` under `xvfb-run` in
/// `dir`; its stdout and stderr, or `None` when the test is skipped (no Xvfb, no adapter).
fn view_under_xvfb(dir: &Path, args: &[&str]) -> Option<(String, String)> {
    if !has_xvfb_run() {
        skip_or_fail("xvfb-run not found (apt-get install xvfb xauth)");
        return None;
    }
    let out = Command::new("xvfb-run")
        .args(["-a", "-s", "-screen 0 1024x768x24"])
        .arg(env!("CARGO_BIN_EXE_prt"))
        .arg("view")
        .args(args)
        .args(["--screenshot", "shot.png", "--reference", "ref.png"])
        .current_dir(dir)
        .env("XDG_RUNTIME_DIR", runtime_dir(dir))
        .env_remove("PRT_ASSETS")
        .output()
        .expect("cannot run xvfb-run");
    let (stdout, stderr) = (common::stdout(&out), common::stderr(&out));
    if !out.status.success() {
        if stderr.contains("no window or graphics adapter") {
            skip_or_fail(&stderr);
            return None;
        }
        panic!(
            "prt view {args:?} failed: {}\n{stdout}\n{stderr}",
            out.status
        );
    }
    Some((stdout, stderr))
}

/// The window's viewport (`shot.png`, at the `viewport:` line of `stdout`) against
/// `ref.png` in `dir`: the window size, the viewport size, and the mean and 99th
/// percentile of the per-byte absolute difference in 8-bit steps.
fn viewport_diff(dir: &Path, stdout: &str) -> ((u32, u32), (u32, u32), f64, u8) {
    let vp: Vec<u32> = stdout
        .lines()
        .find_map(|l| l.strip_prefix("viewport: "))
        .expect("viewport line")
        .split(' ')
        .map(|x| x.parse().expect("number"))
        .collect();
    let (x0, y0, w, h) = (vp[0], vp[1], vp[2], vp[3]);
    let (ww, wh, window) = read_png(&dir.join("shot.png"));
    let (rw, rh, reference) = read_png(&dir.join("ref.png"));
    assert_eq!((rw, rh), (w, h));
    let mut diffs = Vec::with_capacity(reference.len());
    for y in 0..h {
        for x in 0..w {
            let a = (((y0 + y) * ww + x0 + x) * 3) as usize;
            let b = ((y * w + x) * 3) as usize;
            for c in 0..3 {
                diffs.push(window[a + c].abs_diff(reference[b + c]));
            }
        }
    }
    let mean = diffs.iter().map(|&d| f64::from(d)).sum::<f64>() / diffs.len() as f64;
    diffs.sort_unstable();
    let p99 = diffs[diffs.len() * 99 / 100];
    ((ww, wh), (w, h), mean, p99)
}

#[test]
fn view_screenshot_matches_the_cpu_reference() {
    let dir = common::scratch("view", "screenshot");
    let Some((stdout, _)) = view_under_xvfb(&dir, &["--spheres", "8", "--frames", "6"]) else {
        return;
    };
    let (window, (w, h), mean, p99) = viewport_diff(&dir, &stdout);
    assert_eq!(window, (800, 600), "the default fixed window size");
    println!("prt view viewport {w}×{h} vs CPU reference: mean |Δ| {mean:.4} steps, p99 {p99}");
    assert!(mean <= TOL_MEAN_ABS, "{mean}");
    assert!(p99 <= TOL_P99, "{p99}");
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn view_rejects_bad_flags_before_opening_a_window() {
    let dir = common::scratch("view", "flags");
    let o = common::prt(&dir, &["view", "--method", "nope", "--screenshot", "a.png"]);
    assert!(!o.status.success());
    assert!(
        common::stderr(&o).contains("unknown --method nope"),
        "{}",
        common::stderr(&o)
    );
    let o = common::prt(&dir, &["view", "--screenshot", "a.jpg"]);
    assert!(
        common::stderr(&o).contains("must be a .png"),
        "{}",
        common::stderr(&o)
    );
    let o = common::prt(
        &dir,
        &["view", "--scene", "nowhere.txt", "--screenshot", "a.png"],
    );
    assert!(
        common::stderr(&o).contains("not a built-in scene"),
        "{}",
        common::stderr(&o)
    );
    assert!(!dir.join("a.png").exists());
}

#[test]
fn view_biscale_screenshot_matches_the_reference_path() {
    let dir = common::scratch("view", "biscale");
    // A user's own material: synthesise and fit it, then view it on the cloth.
    common::tiny_rtt(&dir);
    let args = ["--biscale", "cloth", "--rtt", "t.rtt", "--frames", "3"];
    let Some((stdout, stderr)) = view_under_xvfb(&dir, &args) else {
        return;
    };
    assert!(stderr.contains("bi-scale"), "{stderr}");
    let (_, (w, h), mean, p99) = viewport_diff(&dir, &stdout);
    println!("prt view --biscale viewport {w}×{h} vs reference: mean |Δ| {mean:.4}, p99 {p99}");
    // The texture shows the reference's bytes up to egui's sRGB round trip (see
    // crates/viewer/tests/screenshot.rs for the measured figures).
    assert!(mean <= TOL_MEAN_ABS, "{mean}");
    assert!(p99 <= TOL_P99, "{p99}");
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn view_biscale_rejects_bad_input_before_opening_a_window() {
    let dir = common::scratch("view", "biscale-flags");
    let o = common::prt(&dir, &["view", "--rtt", "x.rtt", "--screenshot", "a.png"]);
    assert!(!o.status.success());
    assert!(
        common::stderr(&o).contains("--biscale"),
        "{}",
        common::stderr(&o)
    );
    let o = common::prt(
        &dir,
        &["view", "--biscale", "nowhere.obj", "--screenshot", "a.png"],
    );
    assert!(!o.status.success());
    assert!(
        common::stderr(&o).contains("not cloth, bending, armadillo, or an existing mesh file"),
        "{}",
        common::stderr(&o)
    );
    std::fs::write(dir.join("bad.rtt"), b"not an archive").expect("write");
    let o = common::prt(
        &dir,
        &[
            "view",
            "--biscale",
            "cloth",
            "--rtt",
            "bad.rtt",
            "--screenshot",
            "a.png",
        ],
    );
    assert!(!o.status.success());
    assert!(
        common::stderr(&o).contains("bad.rtt"),
        "{}",
        common::stderr(&o)
    );
    assert!(!dir.join("a.png").exists());
}
