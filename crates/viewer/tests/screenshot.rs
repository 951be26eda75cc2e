//! The viewer in a real window under Xvfb on the machine's wgpu adapter (Mesa lavapipe in
//! CI): the headless mode renders the `moving-objects` demo for a few frames, captures the
//! window, and the 3D viewport is compared with the CPU reference of the same frame (same
//! camera, same per-vertex SHEXP colours, `prt_render`'s rasterizer).
//!
//! The window runs in a child process (this test binary again, running
//! [`screenshot_child`] under `xvfb-run -a` with [`CHILD_ENV`] naming an output folder), so
//! the test needs no display of its own. Without `xvfb-run` or without an adapter it prints
//! `skipped: ...`; with `PRT_REQUIRE_GPU=1` (CI) it fails instead.

mod common;

use std::path::{Path, PathBuf};
use std::process::Command;
use std::time::{Duration, Instant};

/// Set in the child: the folder it writes the capture to.
const CHILD_ENV: &str = "PRT_VIEWER_SCREENSHOT_CHILD";

/// Set in the child: `shexp` (the demo scene) or `biscale` (the bi-scale mode).
const MODE_ENV: &str = "PRT_VIEWER_SCREENSHOT_MODE";

/// Frames rendered before the capture (frame k at t = k / 30 s).
const FRAMES: usize = 6;

/// Mean absolute difference over the viewport's RGB bytes, in 8-bit steps. The two
/// renderers shade identically (same vertex colours, same tone curve, same sRGB encoding,
/// same pixel-centre rays for the background); what differs is float rounding (GPU
/// interpolation, `atan2`/`acos`/`pow` of the shader vs Rust's libm, which move a value
/// across a rounding boundary: 1 step) and the pixels along silhouettes where the two
/// rasterizers' coverage rules pick different triangles (any step). Measured on lavapipe
/// (llvmpipe, LLVM 15): mean 0.0012 steps, p99 0, max 196, 0.001 % of bytes beyond 3 steps;
/// the bound leaves room for hardware GPUs, whose unorm rounding differs by 1 step.
const TOL_MEAN_ABS: f64 = 0.25;

/// The 99th percentile of the per-byte absolute difference, in 8-bit steps: silhouettes
/// are well under 1 % of the viewport's pixels, so the 99th percentile sees only rounding
/// (measured 0 on lavapipe).
const TOL_P99: u8 = 2;

/// Largest fraction of bytes off by more than [`TOL_P99`]: silhouette pixels where the
/// coverage rules differ (measured 0.001 % on lavapipe).
const TOL_OUTLIERS: f64 = 0.002;

/// How long the child may take (debug build, software rendering, sphere fitting).
const CHILD_TIMEOUT: Duration = Duration::from_secs(300);

fn skip_or_fail(why: &str) {
    if std::env::var("PRT_REQUIRE_GPU").is_ok_and(|v| v == "1") {
        panic!("PRT_REQUIRE_GPU=1 but the viewer test cannot run: {why}");
    }
    println!("skipped: viewer screenshot test: {why}");
}

fn which(name: &str) -> Option<PathBuf> {
    std::env::var_os("PATH").and_then(|paths| {
        std::env::split_paths(&paths)
            .map(|p| p.join(name))
            .find(|p| p.is_file())
    })
}

fn scratch(name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("prt-viewer-{name}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).expect("scratch folder");
    #[cfg(unix)]
    {
        use std::os::unix::fs::PermissionsExt;
        std::fs::set_permissions(&dir, std::fs::Permissions::from_mode(0o700)).expect("chmod");
    }
    dir
}

/// Runs in the child only: the window, the capture, the reference; files into the folder.
#[test]
fn screenshot_child() {
    let Some(out) = std::env::var_os(CHILD_ENV) else {
        return;
    };
    let out = PathBuf::from(out);
    let content: prt_viewer::ViewerContent =
        if std::env::var(MODE_ENV).is_ok_and(|m| m == "biscale") {
            prt_viewer::BiscaleState::new(common::biscale_view_quick(), false)
                .expect("bi-scale state")
                .into()
        } else {
            prt_viewer::ViewerState::new(common::demo_scene_fitted(8), false)
                .expect("viewer state")
                .into()
        };
    let options = prt_viewer::RunOptions {
        window_size: [800.0, 600.0],
        screenshot_frames: Some(FRAMES),
        reference: true,
        playing: false,
    };
    let shot = match prt_viewer::run(content, &options) {
        Ok(Some(s)) => s,
        Ok(None) => panic!("no screenshot"),
        Err(e) => {
            std::fs::write(out.join("error.txt"), e.to_string()).expect("write error");
            return;
        }
    };
    let [x, y, w, h] = shot.viewport;
    std::fs::write(
        out.join("meta.txt"),
        format!(
            "{} {} {x} {y} {w} {h} {}",
            shot.width, shot.height, shot.time
        ),
    )
    .expect("meta");
    std::fs::write(out.join("window.rgba"), &shot.rgba).expect("window");
    std::fs::write(out.join("viewport.rgb"), shot.viewport_rgb()).expect("viewport");
    std::fs::write(
        out.join("reference.rgb"),
        shot.reference_rgb.as_deref().expect("reference asked for"),
    )
    .expect("reference");
    let rgb: Vec<u8> = shot
        .rgba
        .chunks_exact(4)
        .flat_map(|p| [p[0], p[1], p[2]])
        .collect();
    let png = prt_viewer::encode_png_rgb8(&rgb, shot.width, shot.height).expect("png");
    std::fs::write(out.join("window.png"), png).expect("png");
}

fn run_child(out: &Path, mode: &str) -> Result<(), String> {
    let Some(xvfb) = which("xvfb-run") else {
        return Err("xvfb-run not found (apt-get install xvfb xauth)".into());
    };
    let runtime = scratch("xdg");
    let exe = std::env::current_exe().map_err(|e| e.to_string())?;
    let mut child = Command::new(xvfb)
        .args(["-a", "-s", "-screen 0 1024x768x24"])
        .arg(exe)
        .args([
            "--exact",
            "screenshot_child",
            "--nocapture",
            "--test-threads=1",
        ])
        .env(CHILD_ENV, out)
        .env(MODE_ENV, mode)
        .env("XDG_RUNTIME_DIR", &runtime)
        .spawn()
        .map_err(|e| format!("starting xvfb-run: {e}"))?;
    let t0 = Instant::now();
    let status = loop {
        if let Some(s) = child.try_wait().map_err(|e| e.to_string())? {
            break s;
        }
        if t0.elapsed() > CHILD_TIMEOUT {
            let _ = child.kill();
            let _ = child.wait();
            return Err(format!("the viewer did not finish in {CHILD_TIMEOUT:?}"));
        }
        std::thread::sleep(Duration::from_millis(200));
    };
    let _ = std::fs::remove_dir_all(&runtime);
    if let Ok(e) = std::fs::read_to_string(out.join("error.txt")) {
        return Err(format!("the viewer could not start: {e}"));
    }
    if !status.success() {
        return Err(format!("the viewer child failed: {status}"));
    }
    Ok(())
}

/// The window's capture in `out` against its reference: (mean |Δ| in 8-bit steps, p99,
/// max, fraction of bytes beyond `p99_bound`), after the checks every capture must pass.
fn compare(out: &Path, what: &str, p99_bound: u8) -> (f64, u8, u8, f64) {
    let meta = std::fs::read_to_string(out.join("meta.txt")).expect("meta");
    let m: Vec<f64> = meta
        .split(' ')
        .map(|x| x.parse().expect("number"))
        .collect();
    let (ww, wh, vw, vh, t) = (m[0], m[1], m[4] as usize, m[5] as usize, m[6]);
    println!("{what}: window {ww}×{wh}, viewport {meta} (x y w h t), t = {t:.4} s");
    assert_eq!((ww, wh), (800.0, 600.0), "the fixed window size");
    assert!(
        (t - (FRAMES - 1) as f64 / 30.0).abs() < 1e-4,
        "frame k at t = k/30"
    );
    let window = std::fs::read(out.join("viewport.rgb")).expect("viewport");
    let cpu = std::fs::read(out.join("reference.rgb")).expect("reference");
    assert_eq!(window.len(), vw * vh * 3);
    assert_eq!(cpu.len(), window.len());
    let mut diffs: Vec<u8> = window
        .iter()
        .zip(&cpu)
        .map(|(a, b)| a.abs_diff(*b))
        .collect();
    let mean = diffs.iter().map(|&d| f64::from(d)).sum::<f64>() / diffs.len() as f64;
    diffs.sort_unstable();
    let p99 = diffs[diffs.len() * 99 / 100];
    let max = *diffs.last().unwrap_or(&0);
    let outliers = diffs.iter().filter(|&&d| d > p99_bound).count() as f64 / diffs.len() as f64;
    println!(
        "{what} ({vw}×{vh}): mean |Δ| {mean:.4} steps, p99 {p99}, max {max}, {:.3} % of \
         bytes beyond {p99_bound}",
        100.0 * outliers
    );
    // Not a blank or uniform image: the scene and the sky are both in view.
    let distinct: std::collections::HashSet<&[u8]> = window.chunks_exact(3).collect();
    assert!(distinct.len() > 500, "{} distinct colours", distinct.len());
    (mean, p99, max, outliers)
}

/// Runs the child in `mode`; false when the test is skipped.
fn capture(mode: &str, out: &Path) -> bool {
    if let Err(why) = run_child(out, mode) {
        // A crash or a hang is a bug, not a missing display or adapter.
        if why.contains("child failed") || why.contains("did not finish") {
            panic!("{why}");
        }
        skip_or_fail(&why);
        return false;
    }
    true
}

#[test]
fn viewport_matches_the_cpu_reference() {
    if std::env::var_os(CHILD_ENV).is_some() {
        return;
    }
    let out = scratch("shot");
    if !capture("shexp", &out) {
        return;
    }
    let (mean, p99, _, outliers) = compare(&out, "GPU viewport vs CPU reference", TOL_P99);
    assert!(mean <= TOL_MEAN_ABS, "{mean}");
    assert!(p99 <= TOL_P99, "{p99}");
    assert!(outliers <= TOL_OUTLIERS, "{outliers}");
    let _ = std::fs::remove_dir_all(&out);
}

/// Bi-scale mode: the frame is rendered on the CPU at the viewport's size and drawn as an
/// 8-bit sRGB texture with nearest filtering, so the window should show the reference's
/// bytes (the general-purpose path of `prt_biscale`, bit for bit the fast path) up to
/// egui's colour pipeline (sRGB texture decode, blend, encode: at most 1 step) and a
/// half-pixel placement rounding of the texture rectangle. Measured on lavapipe
/// (llvmpipe, LLVM 15), 530 × 600 viewport: mean 0, p99 0, max 0 (the same bytes); the
/// bounds leave room for a hardware GPU's rounding.
const TOL_BISCALE_MEAN_ABS: f64 = 0.25;
const TOL_BISCALE_P99: u8 = 1;
const TOL_BISCALE_OUTLIERS: f64 = 0.002;

#[test]
fn biscale_viewport_matches_the_cpu_reference() {
    if std::env::var_os(CHILD_ENV).is_some() {
        return;
    }
    let out = scratch("shot-biscale");
    if !capture("biscale", &out) {
        return;
    }
    let (mean, p99, _, outliers) = compare(
        &out,
        "bi-scale viewport vs prt_biscale reference",
        TOL_BISCALE_P99,
    );
    assert!(mean <= TOL_BISCALE_MEAN_ABS, "{mean}");
    assert!(p99 <= TOL_BISCALE_P99, "{p99}");
    assert!(outliers <= TOL_BISCALE_OUTLIERS, "{outliers}");
    let _ = std::fs::remove_dir_all(&out);
}
