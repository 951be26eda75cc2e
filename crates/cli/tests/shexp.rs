//! `prt shexp` and `prt bench shexp` run as a user would: the real binary, tiny settings,
//! started from a scratch folder (not the repository), checking exit status, messages and
//! what is (or is not) left on disk.

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

mod common;
use common::{prt, stderr};

fn scratch(name: &str) -> PathBuf {
    common::scratch("shexp", name)
}

/// Tiny settings: the single-object scene (one sphere fit), 8 spheres, 64×48 frames, no
/// ground truth unless `extra` asks for it.
fn tiny(cwd: &Path, frames: &str, extra: &[&str]) -> Output {
    let mut args = vec![
        "shexp",
        "--scene",
        "bending",
        "--spheres",
        "8",
        "--width",
        "64",
        "--height",
        "48",
        "--frames",
        frames,
        "--strip-samples",
        "16",
    ];
    if !extra.iter().any(|a| a.starts_with("--truth-frames")) {
        args.push("--truth-frames=0");
    }
    args.extend(extra);
    prt(cwd, &args)
}

fn names(dir: &Path) -> Vec<String> {
    let mut v: Vec<String> = std::fs::read_dir(dir)
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .collect();
    v.sort();
    v
}

#[test]
fn runs_from_any_folder_and_writes_a_complete_set() {
    let dir = scratch("complete");
    let o = prt(
        &dir,
        &[
            "shexp",
            "--scene",
            "bending",
            "--spheres",
            "8",
            "--width",
            "64",
            "--height",
            "48",
            "--frames",
            "2",
            "--truth-frames",
            "1",
            "--truth-receivers",
            "50",
            "--truth-samples",
            "16",
            "--strip-samples",
            "16",
            "--out",
            "out",
        ],
    );
    assert!(o.status.success(), "{}", stderr(&o));
    let out = dir.join("out");
    assert_eq!(
        names(&out),
        [
            "accuracy.csv",
            "animation.png",
            "frame_0000.png",
            "frame_0001.png",
            "strip.png",
            "summary.md",
            "timings.csv"
        ]
    );
    let timings = std::fs::read_to_string(out.join("timings.csv")).unwrap();
    assert_eq!(timings.lines().count(), 3, "{timings}");
    // The receiver count of the summary is every vertex shaded per frame (elephant + ground).
    let receivers: usize = timings
        .lines()
        .nth(1)
        .unwrap()
        .split(',')
        .nth(2)
        .unwrap()
        .parse()
        .unwrap();
    let summary = std::fs::read_to_string(out.join("summary.md")).unwrap();
    assert!(
        summary.contains(&format!(
            "- receivers (vertices of every object): {receivers}\n"
        )),
        "{summary}"
    );
    assert_eq!(
        receivers,
        2775 + 129 * 129,
        "elephant vertices plus the 128² ground grid"
    );
    // The animation holds every frame at the frames' size; the strip is four half-size
    // panels (HYB, products, ray tracing, error) side by side.
    let decoder = png::Decoder::new(std::io::BufReader::new(
        std::fs::File::open(out.join("animation.png")).unwrap(),
    ));
    let reader = decoder.read_info().unwrap();
    let info = reader.info();
    assert_eq!(info.animation_control.unwrap().num_frames, 2);
    assert_eq!((info.width, info.height), (64, 48));
    let strip = png::Decoder::new(std::io::BufReader::new(
        std::fs::File::open(out.join("strip.png")).unwrap(),
    ))
    .read_info()
    .unwrap();
    assert_eq!((strip.info().width, strip.info().height), (4 * 32, 24));
    assert!(summary.contains("## Side by side"), "{summary}");
    let accuracy = std::fs::read_to_string(out.join("accuracy.csv")).unwrap();
    assert!(
        accuracy
            .lines()
            .any(|l| l.starts_with("0,shexp-hyb(t=0.25),")),
        "{accuracy}"
    );
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn a_rerun_replaces_earlier_outputs_and_foreign_folders_need_force() {
    let dir = scratch("rerun");
    let out = dir.join("out");
    let out_s = out.to_str().unwrap();
    assert!(tiny(&dir, "3", &["--out", out_s]).status.success());
    assert_eq!(names(&out).len(), 8);
    // An earlier prt shexp output is replaced whole: no frame 2 beside a 2-frame summary.
    let o = tiny(&dir, "2", &["--out", out_s]);
    assert!(o.status.success(), "{}", stderr(&o));
    assert_eq!(
        names(&out),
        [
            "accuracy.csv",
            "animation.png",
            "frame_0000.png",
            "frame_0001.png",
            "strip.png",
            "summary.md",
            "timings.csv"
        ]
    );
    // A folder holding other files is refused, and left as it was.
    let other = dir.join("other");
    std::fs::create_dir(&other).unwrap();
    std::fs::write(other.join("notes.txt"), "mine").unwrap();
    let o = tiny(&dir, "1", &["--out", other.to_str().unwrap()]);
    assert!(!o.status.success());
    assert!(stderr(&o).contains("--force"), "{}", stderr(&o));
    assert_eq!(names(&other), ["notes.txt"]);
    // With --force the outputs are added and the foreign file kept.
    let o = tiny(&dir, "1", &["--force", "--out", other.to_str().unwrap()]);
    assert!(o.status.success(), "{}", stderr(&o));
    assert_eq!(
        names(&other),
        [
            "accuracy.csv",
            "animation.png",
            "frame_0000.png",
            "notes.txt",
            "strip.png",
            "summary.md",
            "timings.csv"
        ]
    );
    let _ = std::fs::remove_dir_all(&dir);
}

/// Runs `prt shexp` with a bad flag set and checks it fails with `message` and creates
/// nothing.
fn refused(name: &str, extra: &[&str], message: &str) {
    let dir = scratch(name);
    let out = dir.join("never");
    let mut args = extra.to_vec();
    args.extend(["--out", out.to_str().unwrap()]);
    let o = tiny(&dir, "2", &args);
    assert!(!o.status.success(), "{name}: accepted");
    assert!(stderr(&o).contains(message), "{name}: {}", stderr(&o));
    assert!(!out.exists(), "{name}: created the output folder");
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn a_missing_environment_map_creates_nothing() {
    refused("env", &["--env", "no/such/map.exr"], "no/such/map.exr");
}

#[test]
fn non_finite_exposure_is_refused() {
    refused("nan", &["--exposure", "NaN"], "finite");
    refused("inf", &["--exposure", "inf"], "finite");
    refused("neginf", &["--exposure=-inf"], "finite");
}

#[test]
fn hierarchy_needs_a_shexp_method() {
    refused(
        "hier",
        &["--hierarchy", "--method", "products"],
        "hierarchical culling needs a SHEXP method",
    );
    refused(
        "selfvis",
        &["--self-visibility", "--method", "ao"],
        "self-visibility needs a SHEXP method",
    );
}

#[test]
fn truth_frames_beyond_frames_are_refused() {
    refused(
        "truth",
        &["--truth-frames=5"],
        "--truth-frames (5) must not exceed --frames (2)",
    );
}

#[test]
fn bench_shexp_sizes_are_bounded() {
    let dir = scratch("bench");
    for (args, message) in [
        (
            vec!["bench", "shexp", "--receivers", "4000000000"],
            "--receivers",
        ),
        (
            vec!["bench", "shexp", "--blockers", "100000000"],
            "--blockers",
        ),
        (
            vec![
                "bench",
                "shexp",
                "--receivers",
                "10000000",
                "--blockers",
                "100000",
            ],
            "receiver-sphere pairs",
        ),
    ] {
        let o = prt(&dir, &args);
        assert!(!o.status.success(), "{args:?} accepted");
        assert!(stderr(&o).contains(message), "{args:?}: {}", stderr(&o));
    }
    let o = prt(
        &dir,
        &[
            "bench",
            "shexp",
            "--receivers",
            "256",
            "--blockers",
            "4",
            "--frames",
            "1",
            "--product-frames",
            "1",
        ],
    );
    assert!(o.status.success(), "{}", stderr(&o));
    assert!(String::from_utf8_lossy(&o.stdout).contains("| shexp-ol |"));
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn prt_assets_overrides_the_built_in_assets() {
    let dir = scratch("assets");
    let assets = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../assets");
    let run = |assets: &Path, out: &str| {
        let mut args = vec![
            "shexp",
            "--scene",
            "mvc-deform",
            "--spheres",
            "4",
            "--width",
            "32",
            "--height",
            "24",
            "--frames",
            "1",
            "--truth-frames",
            "0",
            "--out",
        ];
        args.push(out);
        Command::new(env!("CARGO_BIN_EXE_prt"))
            .args(&args)
            .current_dir(&dir)
            .env("PRT_ASSETS", assets)
            .output()
            .unwrap()
    };
    let o = run(&assets, "ok");
    assert!(o.status.success(), "{}", stderr(&o));
    assert!(String::from_utf8_lossy(&o.stdout).contains("assets/env/studio_512x256.exr"));
    // A PRT_ASSETS folder without the assets is an error naming the file, and creates nothing.
    let o = run(&dir, "never");
    assert!(!o.status.success());
    assert!(stderr(&o).contains("PRT_ASSETS"), "{}", stderr(&o));
    assert!(!dir.join("never").exists());
    let _ = std::fs::remove_dir_all(&dir);
}
