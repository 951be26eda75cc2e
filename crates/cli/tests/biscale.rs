//! `prt btf synth → prt btf fit → prt biscale` as a user runs them (the real binary, tiny
//! settings, from a scratch folder), and bad input refused with a clear message.

use std::path::{Path, PathBuf};
use std::process::Output;

mod common;
use common::{ok, prt, stderr, tiny_rtt};

fn scratch(name: &str) -> PathBuf {
    common::scratch("biscale", name)
}

fn biscale(dir: &Path, extra: &[&str]) -> Output {
    let mut args = vec![
        "biscale",
        "--rtt",
        "t.rtt",
        "--frames",
        "2",
        "--width",
        "64",
        "--height",
        "48",
        "--truth-scale",
        "2",
        "--vis-samples",
        "64",
        "--out",
        "out",
    ];
    args.extend(extra);
    prt(dir, &args)
}

#[test]
fn synth_fit_biscale_writes_frames_animation_and_error_table() {
    let dir = scratch("pipeline");
    tiny_rtt(&dir);
    let o = biscale(&dir, &[]);
    ok(&o);
    let out = dir.join("out");
    for f in [
        "frame_0000.png",
        "frame_0001.png",
        "animation.png",
        "strip.png",
        "timings.csv",
        "accuracy.csv",
        "summary.md",
    ] {
        assert!(out.join(f).is_file(), "missing {f}");
    }
    let md = std::fs::read_to_string(out.join("summary.md")).unwrap();
    assert!(md.starts_with("# prt biscale"), "{md}");
    assert!(
        md.contains("lobe fitting") && md.contains("SH truncation"),
        "{md}"
    );
    let acc = std::fs::read_to_string(out.join("accuracy.csv")).unwrap();
    assert_eq!(acc.lines().count(), 1 + 6, "{acc}");
    assert!(
        md.contains("Lobe fitting error") && md.contains("kept axes"),
        "{md}"
    );
    // A second run replaces the first without --force; the normal-map path runs too, with
    // the same material twice (two bands of the cloth).
    ok(&biscale(
        &dir,
        &[
            "--path",
            "normal-map",
            "--truth-frames",
            "0",
            "--lobes",
            "1",
            "--rtt",
            "t.rtt",
        ],
    ));
    let md = std::fs::read_to_string(out.join("summary.md")).unwrap();
    assert!(md.contains("material 2: t.rtt"), "{md}");
    assert!(!out.join("frame_0002.png").exists());
}

#[test]
fn bad_input_is_refused_clearly() {
    let dir = scratch("bad");
    // A missing RTT.
    let o = biscale(&dir, &[]);
    assert!(!o.status.success());
    assert!(stderr(&o).contains("t.rtt"), "{}", stderr(&o));
    assert!(!dir.join("out").exists(), "nothing is created on error");
    // A file that is not an archive.
    std::fs::write(dir.join("t.rtt"), b"not an archive").unwrap();
    let o = biscale(&dir, &[]);
    assert!(!o.status.success());
    assert!(stderr(&o).contains("t.rtt"), "{}", stderr(&o));
    // Sizes beyond their bounds, and an unknown scene.
    for (flag, value) in [("--width", "100000"), ("--frames", "0"), ("--lobes", "9")] {
        let o = biscale(&dir, &[flag, value]);
        assert!(!o.status.success(), "{flag} {value} accepted");
        assert!(stderr(&o).contains(flag), "{flag}: {}", stderr(&o));
    }
    let o = biscale(&dir, &["--scene", "no-such-scene"]);
    assert!(!o.status.success());
    assert!(stderr(&o).contains("no-such-scene"), "{}", stderr(&o));
    // A non-empty folder that is not an earlier output.
    std::fs::create_dir_all(dir.join("out")).unwrap();
    std::fs::write(dir.join("out/notes.txt"), b"mine").unwrap();
    let (_, _) = tiny_rtt(&dir);
    let o = biscale(&dir, &[]);
    assert!(!o.status.success());
    assert!(stderr(&o).contains("--force"), "{}", stderr(&o));
    // Asking for more lobes than were fitted.
    let o = biscale(&dir, &["--lobes", "3", "--force"]);
    assert!(!o.status.success());
    assert!(stderr(&o).contains("only 2 lobes"), "{}", stderr(&o));
    // Two materials with different band counts: refused, naming the second file.
    ok(&prt(
        &dir,
        &[
            "btf", "fit", "--btf", "t.btf", "--lobes", "1", "--bands", "4", "--out", "t4.rtt",
        ],
    ));
    let o = biscale(&dir, &["--rtt", "t4.rtt", "--force"]);
    assert!(!o.status.success());
    assert!(
        stderr(&o).contains("t4.rtt") && stderr(&o).contains("bands"),
        "{}",
        stderr(&o)
    );
    // A --btf per --rtt or none.
    let o = biscale(&dir, &["--btf", "t.btf", "--btf", "t.btf", "--force"]);
    assert!(!o.status.success());
    assert!(stderr(&o).contains("--btf"), "{}", stderr(&o));
    // A BTF that is not the RTT's shape.
    ok(&prt(
        &dir,
        &[
            "btf",
            "synth",
            "--pattern",
            "bumps",
            "--res",
            "2",
            "--views",
            "2x2",
            "--spp",
            "1",
            "--grid",
            "16",
            "--out",
            "small.btf",
        ],
    ));
    let o = biscale(&dir, &["--btf", "small.btf", "--force"]);
    assert!(!o.status.success());
    assert!(stderr(&o).contains("small.btf"), "{}", stderr(&o));
    assert_eq!(
        std::fs::read(dir.join("out/notes.txt")).unwrap(),
        b"mine",
        "a refused run leaves the folder as it was"
    );
}
