//! `prt allfreq` as a user runs it: bake → compress → shade-vertices / render, from a scratch
//! folder, and the refusals of bad inputs.

mod common;

use std::path::Path;

use common::{ok, prt, read_csv, scratch, stderr, stdout};

fn asset(rel: &str) -> String {
    common::asset(rel).display().to_string()
}

/// Bakes the teapot at cube edge 8 into `dir/t.prt`.
fn bake_teapot(dir: &Path) {
    let mesh = asset("meshes/teapot_792v.obj");
    ok(&prt(
        dir,
        &[
            "allfreq",
            "bake",
            "--mesh",
            &mesh,
            "--face-size",
            "8",
            "--out",
            "t.prt",
        ],
    ));
}

#[test]
fn compressed_shading_equals_the_uncompressed_transfer_for_every_search() {
    let d = scratch("allfreq", "flow");
    bake_teapot(&d);
    let (mesh, env) = (
        asset("meshes/teapot_792v.obj"),
        asset("env/sky_512x256.exr"),
    );
    let shade = |transfer: &str, out: &str| {
        ok(&prt(
            &d,
            &[
                "allfreq",
                "shade-vertices",
                "--mesh",
                &mesh,
                "--env",
                &env,
                "--transfer",
                transfer,
                "--out",
                out,
            ],
        ))
    };
    shade("t.prt", "full.csv");
    let full = read_csv(&d.join("full.csv"));
    assert_eq!(full.len(), 3 * 792);
    let peak = full.iter().cloned().fold(0.0, f64::max);
    assert!(peak > 0.0, "the sky lights nothing");
    for search in ["tiles", "bin-tiles", "rows"] {
        let bic = format!("t-{search}.bic");
        let o = prt(
            &d,
            &[
                "allfreq", "compress", "t.prt", "--search", search, "--out", &bic,
            ],
        );
        ok(&o);
        let report = stdout(&o);
        assert!(report.contains(&format!("({search} seeds)")), "{report}");
        assert!(report.contains("lossless"), "{report}");
        let csv = format!("{search}.csv");
        shade(&bic, &csv);
        let got = read_csv(&d.join(&csv));
        assert_eq!(got.len(), full.len());
        // Equal up to the order of float summation.
        let worst = got
            .iter()
            .zip(&full)
            .map(|(a, b)| (a - b).abs())
            .fold(0.0, f64::max);
        assert!(
            worst <= 1e-5 * peak,
            "{search}: differs by {worst} (peak {peak})"
        );
    }
    ok(&prt(
        &d,
        &[
            "allfreq",
            "render",
            "--mesh",
            &mesh,
            "--env",
            &env,
            "--transfer",
            "t-tiles.bic",
            "--out",
            "img.png",
        ],
    ));
    let png = std::fs::read(d.join("img.png")).unwrap();
    assert_eq!(&png[1..4], b"PNG");
}

#[test]
fn compress_refuses_what_it_cannot_read_and_writes_nothing() {
    let d = scratch("allfreq", "refusals");
    let o = prt(
        &d,
        &["allfreq", "compress", "missing.prt", "--out", "x.bic"],
    );
    assert!(!o.status.success());
    assert!(stderr(&o).contains("missing.prt"), "{}", stderr(&o));
    std::fs::write(d.join("junk.prt"), b"not an archive at all").unwrap();
    let o = prt(&d, &["allfreq", "compress", "junk.prt", "--out", "x.bic"]);
    assert!(!o.status.success());
    assert!(stderr(&o).contains("junk.prt"), "{}", stderr(&o));
    assert!(
        !d.join("x.bic").exists(),
        "a refused compress wrote its output"
    );
    bake_teapot(&d);
    ok(&prt(
        &d,
        &["allfreq", "compress", "t.prt", "--out", "t.bic"],
    ));
    let o = prt(&d, &["allfreq", "compress", "t.bic", "--out", "again.bic"]);
    assert!(!o.status.success());
    assert!(stderr(&o).contains("already biclustered"), "{}", stderr(&o));
    assert!(!d.join("again.bic").exists());
    // The transfer of one mesh does not shade another.
    let o = prt(
        &d,
        &[
            "allfreq",
            "shade-vertices",
            "--mesh",
            &asset("meshes/bunny_1839v.obj"),
            "--env",
            &asset("env/sky_512x256.exr"),
            "--transfer",
            "t.bic",
            "--out",
            "b.csv",
        ],
    );
    assert!(!o.status.success());
    assert!(stderr(&o).contains("t.bic"), "{}", stderr(&o));
    assert!(!d.join("b.csv").exists());
}

/// `prt bench allfreq` on one mesh, with the GPU row where an adapter exists (lavapipe in
/// CI; `PRT_REQUIRE_GPU=1` makes a missing one a failure): the tables print, the plan's
/// rows equal Algorithm 4's (checked inside the bench), and the GPU agrees with the CPU.
#[test]
fn bench_runs_on_one_mesh_with_the_gpu_row() {
    let d = scratch("allfreq", "bench");
    bake_teapot(&d);
    let mesh = asset("meshes/teapot_792v.obj");
    let env = asset("env/city_64x32.exr");
    let gpu = match prt_gpu::GpuContext::new_headless() {
        Ok(_) => true,
        Err(e) => {
            assert!(
                std::env::var("PRT_REQUIRE_GPU").as_deref() != Ok("1"),
                "PRT_REQUIRE_GPU=1 but no GPU: {e}"
            );
            eprintln!("no GPU adapter ({e}): the bench runs without --gpu");
            false
        }
    };
    let mut args = vec![
        "bench",
        "allfreq",
        "--mesh",
        &mesh,
        "--env",
        &env,
        "--transfer",
        "t.prt",
        "--repeats",
        "1",
        "--lightings",
        "2",
        "--haar-terms",
        "",
        "--cpca-pcs",
        "0",
    ];
    if gpu {
        args.push("--gpu");
    }
    let o = prt(&d, &args);
    ok(&o);
    let out = stdout(&o);
    assert!(out.contains("Table 4.1 row"), "{out}");
    assert!(out.contains("Algorithm 4 (plan"), "{out}");
    if gpu {
        let line = out
            .lines()
            .find(|l| l.starts_with("GPU ("))
            .unwrap_or_else(|| panic!("no GPU row: {out}"));
        let diff: f64 = line
            .rsplit("max difference from the CPU ")
            .next()
            .and_then(|t| t.split_whitespace().next())
            .and_then(|x| x.parse().ok())
            .unwrap_or_else(|| panic!("no difference in {line}"));
        assert!(diff < 1e-5, "{line}");
    }
}
