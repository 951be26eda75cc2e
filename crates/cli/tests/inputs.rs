//! The `prt` binary on tiny inputs written to a per-test folder: the success paths of
//! `render`, `shade-vertices`, `bench rays` and `sh-report`, and the failure paths of bad
//! inputs and flags (issue 7's list): exit status, one message naming the file, no output
//! file (nor temporary) left behind.

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

use prt_scene::RgbImage;

mod common;
use common::{prt, stderr, stdout};

fn scratch(test: &str) -> PathBuf {
    common::scratch("inputs", test)
}

/// Exit status 1 (a runtime error, not a panic), one `error:` line containing `needle`.
fn assert_fails_with(o: &Output, needle: &str) {
    let err = stderr(o);
    assert_eq!(o.status.code(), Some(1), "stderr: {err}");
    assert!(!err.contains("panicked"), "{err}");
    let error_lines = err.lines().filter(|l| l.starts_with("error:")).count();
    assert_eq!(error_lines, 1, "{err}");
    assert!(err.contains(needle), "expected `{needle}` in: {err}");
}

/// Exit status 2 (clap's usage error) naming the flag, with `needle`.
fn assert_flag_refused(o: &Output, flag: &str, needle: &str) {
    let err = stderr(o);
    assert_eq!(o.status.code(), Some(2), "stderr: {err}");
    assert!(err.contains(flag) && err.contains(needle), "{err}");
}

/// The file names in `dir`, sorted.
fn names(dir: &Path) -> Vec<String> {
    let mut v: Vec<String> = std::fs::read_dir(dir)
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .collect();
    v.sort();
    v
}

/// A closed tetrahedron, outward faces.
const TETRA: &str = "v 0 0 0\nv 1 0 0\nv 0 1 0\nv 0 0 1\nf 1 3 2\nf 1 2 4\nf 1 4 3\nf 2 3 4\n";

/// Writes the tetrahedron and a constant 8×4 sky (`sky.hdr`); returns the folder.
fn tiny_scene(test: &str) -> PathBuf {
    let dir = scratch(test);
    std::fs::write(dir.join("tetra.obj"), TETRA).unwrap();
    prt_io::write_hdr(
        dir.join("sky.hdr"),
        &RgbImage::filled(8, 4, [1.0, 0.8, 0.6]),
    )
    .unwrap();
    dir
}

/// `prt render` of a tiny PRT image: `mesh` under `env` by `method`, then `extra` flags.
fn render<'a>(mesh: &'a str, env: &'a str, method: &'a str, extra: &[&'a str]) -> Vec<&'a str> {
    let mut v = vec![
        "render",
        "--mesh",
        mesh,
        "--env",
        env,
        "--method",
        method,
        "--bands",
        "2",
        "--spp",
        "1",
        "--width",
        "8",
        "--height",
        "8",
        "--supersample",
        "1",
    ];
    if !extra.iter().any(|a| a.starts_with("--samples")) {
        v.extend_from_slice(&["--samples", "4"]);
    }
    v.extend_from_slice(extra);
    v
}

/// `render` of the tetrahedron under the sky, PRT unshadowed.
fn tiny_render<'a>(extra: &[&'a str]) -> Vec<&'a str> {
    render("tetra.obj", "sky.hdr", "prt-unshadowed", extra)
}

/// `prt shade-vertices` of `mesh` under `env`, PRT shadowed, then `extra`.
fn shade<'a>(mesh: &'a str, env: &'a str, extra: &[&'a str]) -> Vec<&'a str> {
    let mut v = vec![
        "shade-vertices",
        "--mesh",
        mesh,
        "--env",
        env,
        "--method",
        "prt-shadowed",
        "--bands",
        "2",
        "--out",
        "v.csv",
    ];
    if !extra.iter().any(|a| a.starts_with("--samples")) {
        v.extend_from_slice(&["--samples", "8"]);
    }
    v.extend_from_slice(extra);
    v
}

// ---- success paths ----

#[test]
fn render_writes_an_image_and_nothing_else() {
    let dir = tiny_scene("render-ok");
    for (method, out) in [("prt-shadowed", "a.png"), ("reference", "b.exr")] {
        let o = prt(
            &dir,
            &render("tetra.obj", "sky.hdr", method, &["--out", out]),
        );
        assert!(o.status.success(), "{method}: {}", stderr(&o));
        assert!(stderr(&o).contains(&format!("wrote {out}")));
        assert!(
            stdout(&o).is_empty(),
            "results of render go to files: {}",
            stdout(&o)
        );
    }
    assert_eq!(names(&dir), ["a.png", "b.exr", "sky.hdr", "tetra.obj"]);
    let (img, _) = prt_io::load_rgb_image(dir.join("b.exr"), &prt_io::Limits::default()).unwrap();
    assert_eq!((img.width, img.height), (8, 8));
}

#[test]
fn shade_vertices_writes_one_row_per_vertex() {
    let dir = tiny_scene("shade-ok");
    for method in ["prt-shadowed", "reference-unshadowed"] {
        let mut args = shade("tetra.obj", "sky.hdr", &[]);
        args[6] = method;
        let o = prt(&dir, &args);
        assert!(o.status.success(), "{method}: {}", stderr(&o));
        let csv = std::fs::read_to_string(dir.join("v.csv")).unwrap();
        let lines: Vec<&str> = csv.lines().collect();
        assert_eq!(lines[0], "index,r,g,b");
        assert_eq!(lines.len(), 1 + 4, "{csv}");
        for l in &lines[1..] {
            let v: Vec<f32> = l.split(',').skip(1).map(|x| x.parse().unwrap()).collect();
            assert!(v.iter().all(|x| x.is_finite() && *x >= 0.0), "{l}");
        }
    }
}

#[test]
fn bench_rays_reports_on_stdout() {
    let dir = tiny_scene("bench-ok");
    let o = prt(
        &dir,
        &[
            "bench",
            "rays",
            "--mesh",
            "tetra.obj",
            "--backend",
            "obvhs",
            "--points",
            "16",
            "--rays-per-point",
            "2",
            "--repeats",
            "1",
        ],
    );
    assert!(o.status.success(), "{}", stderr(&o));
    let out = stdout(&o);
    assert!(
        out.contains("32 rays (16 points x 2)") && out.contains("obvhs"),
        "{out}"
    );
}

#[test]
fn sh_report_prints_a_table_with_no_zero_speed_ups() {
    let dir = scratch("sh-report-ok");
    let o = prt(
        &dir,
        &[
            "sh-report",
            "--bands",
            "3",
            "--blockers",
            "2",
            "--trials",
            "1",
            "--grid",
            "10",
        ],
    );
    assert!(o.status.success(), "{}", stderr(&o));
    let out = stdout(&o);
    assert!(out.contains("| method |"), "{out}");
    let rows: Vec<&str> = out.lines().filter(|l| l.ends_with("× |")).collect();
    // products, exact, OL, HYB, PS*-2, PS4-fixed2, PS4+auto.
    assert_eq!(rows.len(), 7, "{out}");
    assert!(
        !out.contains("| 0.0× |"),
        "a speed-up printed as 0.0: {out}"
    );
    assert!(names(&dir).is_empty());
}

// ---- inputs ----

#[test]
fn a_missing_file_is_reported_once_naming_it() {
    let dir = tiny_scene("missing");
    let o = prt(
        &dir,
        &render("nope.obj", "sky.hdr", "prt-unshadowed", &["--out", "o.png"]),
    );
    assert_fails_with(&o, "nope.obj");
    let err = stderr(&o);
    assert_eq!(err.matches("os error 2").count(), 1, "{err}");
    assert!(!dir.join("o.png").exists());
}

#[test]
fn huge_coordinates_are_a_clear_error_in_every_command() {
    let dir = tiny_scene("huge");
    std::fs::write(
        dir.join("huge.obj"),
        format!("{TETRA}v 1e20 0 0\nf 1 2 5\n"),
    )
    .unwrap();
    let o = prt(
        &dir,
        &render("huge.obj", "sky.hdr", "reference", &["--out", "o.png"]),
    );
    assert_fails_with(
        &o,
        "huge.obj: vertex 4 has a coordinate of magnitude above 1e12",
    );
    let o = prt(&dir, &shade("huge.obj", "sky.hdr", &[]));
    assert_fails_with(&o, "rescale the mesh");
    let o = prt(
        &dir,
        &["bench", "rays", "--mesh", "huge.obj", "--repeats", "1"],
    );
    assert_fails_with(&o, "rescale the mesh");
    assert!(!stderr(&o).contains("zero area"));
    assert_eq!(names(&dir), ["huge.obj", "sky.hdr", "tetra.obj"]);
}

#[test]
fn degenerate_triangles_are_counted_and_all_degenerate_meshes_refused() {
    let dir = tiny_scene("degenerate");
    std::fs::write(dir.join("some.obj"), format!("{TETRA}f 1 1 2\nl 1 2 3\n")).unwrap();
    let o = prt(
        &dir,
        &render("some.obj", "sky.hdr", "prt-shadowed", &["--out", "o.png"]),
    );
    assert!(o.status.success(), "{}", stderr(&o));
    let err = stderr(&o);
    assert!(
        err.contains("some.obj: 1 of 5 triangles have zero area"),
        "{err}"
    );
    assert!(err.contains("ignored 1 polyline"), "{err}");
    std::fs::write(dir.join("flat.obj"), "v 0 0 0\nv 1 0 0\nv 2 0 0\nf 1 2 3\n").unwrap();
    let o = prt(
        &dir,
        &render("flat.obj", "sky.hdr", "prt-shadowed", &["--out", "p.png"]),
    );
    assert_fails_with(&o, "flat.obj: all 1 triangles have zero area");
    assert!(!dir.join("p.png").exists());
}

#[test]
fn obj_errors_name_their_line() {
    let dir = tiny_scene("obj-line");
    std::fs::write(dir.join("bad.obj"), "v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 7\n").unwrap();
    let o = prt(
        &dir,
        &render("bad.obj", "sky.hdr", "prt-shadowed", &["--out", "o.png"]),
    );
    assert_fails_with(&o, "bad.obj: line 4 (`f 1 2 7`)");
}

#[test]
fn a_ply_without_faces_is_refused_from_its_header() {
    let dir = tiny_scene("ply-faceless");
    let mut ply = "ply\nformat ascii 1.0\nelement vertex 3\nproperty float x\nproperty float y\nproperty float z\nelement face 0\nproperty list uchar int vertex_indices\nend_header\n".to_string();
    // Vertex lines that do not parse: refused from the header, they are never read.
    ply.push_str("not a number\nnot a number\nnot a number\n");
    std::fs::write(dir.join("v.ply"), ply).unwrap();
    let o = prt(
        &dir,
        &["bench", "rays", "--mesh", "v.ply", "--repeats", "1"],
    );
    assert_fails_with(
        &o,
        "v.ply: the file contains no faces (the header declares 'element face 0')",
    );
}

#[test]
fn maps_too_bright_for_single_precision_are_refused() {
    let dir = tiny_scene("bright");
    prt_io::write_exr(dir.join("sun.exr"), &RgbImage::filled(8, 4, [3e38; 3])).unwrap();
    // Radiance RGBE with exponent 255: (128.5/256)·2¹²⁷ ≈ 8.5e37 per channel.
    let mut hdr = b"#?RADIANCE\nFORMAT=32-bit_rle_rgbe\n\n-Y 4 +X 8\n".to_vec();
    for _ in 0..32 {
        hdr.extend_from_slice(&[128, 128, 128, 255]);
    }
    std::fs::write(dir.join("e255.hdr"), hdr).unwrap();
    for env in ["sun.exr", "e255.hdr"] {
        for method in ["prt-unshadowed", "reference"] {
            let o = prt(&dir, &render("tetra.obj", env, method, &["--out", "o.exr"]));
            assert_fails_with(&o, &format!("{env}: pixel values sum to"));
        }
        let o = prt(&dir, &shade("tetra.obj", env, &[]));
        assert_fails_with(&o, "beyond single precision");
    }
    assert!(!dir.join("o.exr").exists() && !dir.join("v.csv").exists());
}

#[test]
fn clamped_pixels_are_counted_on_stderr_and_all_invalid_maps_refused() {
    let dir = tiny_scene("clamped");
    let mut img = RgbImage::filled(8, 4, [1.0; 3]);
    img.texels[0] = [f32::NAN, f32::INFINITY, -2.0];
    prt_io::write_exr(dir.join("some.exr"), &img).unwrap();
    let o = prt(
        &dir,
        &render("tetra.obj", "some.exr", "reference", &["--out", "o.png"]),
    );
    assert!(o.status.success(), "{}", stderr(&o));
    let err = stderr(&o);
    assert!(
        err.contains(
            "some.exr: set 1 negative (down to -2) and 2 NaN or infinite channel values to 0, of 96"
        ),
        "{err}"
    );
    prt_io::write_exr(dir.join("nan.exr"), &RgbImage::filled(8, 4, [f32::NAN; 3])).unwrap();
    let o = prt(
        &dir,
        &render("tetra.obj", "nan.exr", "reference", &["--out", "p.png"]),
    );
    assert_fails_with(&o, "nan.exr: the map is black everywhere");
    assert!(!dir.join("p.png").exists());
}

#[test]
fn a_probe_layout_needs_a_square_image() {
    let dir = tiny_scene("probe");
    let o = prt(
        &dir,
        &tiny_render(&["--env-layout", "probe", "--out", "o.png"]),
    );
    assert_fails_with(
        &o,
        "sky.hdr: a 8×4 image cannot be a Probe map (probe is square",
    );
}

// ---- outputs ----

#[cfg(unix)]
#[test]
fn outputs_go_only_to_regular_files() {
    use std::os::unix::fs::FileTypeExt;
    let dir = tiny_scene("outputs");
    if Path::new("/dev/full").exists() {
        std::os::unix::fs::symlink("/dev/full", dir.join("dev.png")).unwrap();
        let o = prt(&dir, &tiny_render(&["--out", "dev.png"]));
        assert_fails_with(&o, "dev.png: unsupported: the output is a character device");
        assert!(
            std::fs::metadata("/dev/full")
                .unwrap()
                .file_type()
                .is_char_device()
        );
        std::fs::remove_file(dir.join("dev.png")).unwrap();
    } else {
        println!("skipped the /dev/full part: no /dev/full");
    }
    std::fs::create_dir(dir.join("images")).unwrap();
    std::os::unix::fs::symlink("images/real.png", dir.join("link.png")).unwrap();
    let o = prt(&dir, &tiny_render(&["--out", "link.png"]));
    assert!(o.status.success(), "{}", stderr(&o));
    assert!(
        std::fs::symlink_metadata(dir.join("link.png"))
            .unwrap()
            .file_type()
            .is_symlink()
    );
    assert_eq!(names(&dir.join("images")), ["real.png"]);
    // Stale temporaries of a dead process are removed on the next write.
    std::fs::write(dir.join("images/.real.png.tmp-999999999-3"), "partial").unwrap();
    let o = prt(&dir, &tiny_render(&["--out", "images/real.png"]));
    assert!(o.status.success(), "{}", stderr(&o));
    assert_eq!(names(&dir.join("images")), ["real.png"]);
}

#[cfg(unix)]
#[test]
fn an_interrupted_write_leaves_no_temporary_file() {
    use std::time::{Duration, Instant};
    let dir = tiny_scene("sigint");
    for signal in ["INT", "TERM"] {
        let child = Command::new(env!("CARGO_BIN_EXE_prt"))
            .args(tiny_render(&["--out", "o.png"]))
            .current_dir(&dir)
            .env(prt_io::PAUSE_ENV, "60000")
            .stderr(std::process::Stdio::piped())
            .spawn()
            .unwrap();
        // Wait until the writer has created its temporary file (it then pauses 60 s).
        let t0 = Instant::now();
        let tmp_exists = || names(&dir).iter().any(|n| n.starts_with(".o.png.tmp-"));
        while !tmp_exists() {
            assert!(
                t0.elapsed() < Duration::from_secs(120),
                "no temporary file appeared"
            );
            std::thread::sleep(Duration::from_millis(20));
        }
        // The shell's builtin `kill` (no procps needed).
        let ok = Command::new("sh")
            .args(["-c", &format!("kill -{signal} {}", child.id())])
            .status()
            .unwrap();
        assert!(ok.success());
        let o = child.wait_with_output().unwrap();
        assert_eq!(o.status.code(), Some(130), "SIG{signal}: {}", stderr(&o));
        assert!(
            stderr(&o).contains("removed 1 unfinished output file"),
            "SIG{signal}: {}",
            stderr(&o)
        );
        assert_eq!(names(&dir), ["sky.hdr", "tetra.obj"], "SIG{signal}");
    }
}

// ---- flags ----

#[test]
fn non_finite_and_negative_offsets_are_refused() {
    let dir = tiny_scene("offsets");
    for v in ["NaN", "-1", "inf", "2"] {
        let flag = format!("--ray-offset={v}");
        let o = prt(&dir, &tiny_render(&["--out", "o.png", &flag]));
        assert_flag_refused(&o, "--ray-offset", "expected a number in 0..=1");
        let o = prt(&dir, &shade("tetra.obj", "sky.hdr", &[&flag]));
        assert_flag_refused(&o, "--ray-offset", "expected a number in 0..=1");
        let flag = format!("--offset={v}");
        let o = prt(&dir, &["bench", "rays", "--mesh", "tetra.obj", &flag]);
        assert_flag_refused(&o, "--offset", "expected a number in 0..=1");
    }
    assert_eq!(names(&dir), ["sky.hdr", "tetra.obj"]);
}

#[test]
fn bench_ray_counts_are_bounded_before_allocating() {
    let dir = tiny_scene("bench-bounds");
    let o = prt(
        &dir,
        &[
            "bench",
            "rays",
            "--mesh",
            "tetra.obj",
            "--points",
            "4000000000",
            "--rays-per-point",
            "4000000000",
        ],
    );
    assert_flag_refused(&o, "--points", "expected a number in 1..=16777216");
    let o = prt(
        &dir,
        &[
            "bench",
            "rays",
            "--mesh",
            "tetra.obj",
            "--points",
            "1000000",
            "--rays-per-point",
            "1000",
        ],
    );
    assert_fails_with(
        &o,
        "--points × --rays-per-point: 1000000 × 1000 is more than the limit 16777216",
    );
}

#[test]
fn sample_counts_have_one_range_and_one_message() {
    let dir = tiny_scene("samples");
    let mut messages = Vec::new();
    for v in ["-5", "0", "x", "99999999999"] {
        let flag = format!("--samples={v}");
        let o = prt(&dir, &tiny_render(&["--out", "o.png", &flag]));
        assert_flag_refused(&o, "--samples", "expected a number in 1..=1048576");
        let o = prt(&dir, &shade("tetra.obj", "sky.hdr", &[&flag]));
        assert_flag_refused(&o, "--samples", "expected a number in 1..=1048576");
        let err = stderr(&o);
        messages.push(
            err.lines()
                .next()
                .unwrap_or("")
                .replace(&format!("'{v}'"), "'V'"),
        );
    }
    messages.dedup();
    assert_eq!(messages.len(), 1, "{messages:?}");
}
