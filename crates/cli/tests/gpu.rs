//! `prt shade-vertices --backend gpu` writes the CPU path's CSV within a stated tolerance
//! (shipped teapot under a shipped map); skipped with a visible line without an adapter
//! (a failure when `PRT_REQUIRE_GPU=1`).

mod common;

use common::{asset, prt, read_csv, scratch, stderr};

/// End-to-end GPU against CPU radiance, relative to the mean radiance: f32 rounding of the
/// log sums and squarings (≲ 1e-5) and HYB's squaring count flipping for a receiver whose
/// `log2(‖f̂‖/T)` sits on an integer (≲ 1e-3; the parity tests of prt-gpu measure it).
const TOL_CSV: f64 = 1e-3;

#[test]
fn gpu_backend_matches_the_cpu_csv() {
    if prt_gpu::context_or_skip("gpu_backend_matches_the_cpu_csv").is_none() {
        return;
    }
    let d = scratch("gpu", "csv");
    let mesh = asset("meshes/teapot_792v.obj");
    let env = asset("env/city_64x32.hdr");
    // prt-shadowed bakes on the CPU in each run (same seed: the same bake) and relights on
    // the chosen backend; shexp-product is the per-blocker product baseline.
    for method in [
        "shexp-hyb",
        "shexp-ol",
        "shexp-ps",
        "shexp-product",
        "prt-shadowed",
    ] {
        let mut csv = Vec::new();
        for backend in ["cpu", "gpu"] {
            let out = d.join(format!("{method}-{backend}.csv"));
            let o = prt(
                &d,
                &[
                    "shade-vertices",
                    "--mesh",
                    mesh.to_str().unwrap(),
                    "--env",
                    env.to_str().unwrap(),
                    "--method",
                    method,
                    "--bands",
                    "4",
                    "--sphere-count",
                    "12",
                    "--samples",
                    "64",
                    "--backend",
                    backend,
                    "--out",
                    out.to_str().unwrap(),
                ],
            );
            assert!(o.status.success(), "{method} {backend}: {}", stderr(&o));
            csv.push(read_csv(&out));
        }
        assert_eq!(csv[0].len(), csv[1].len());
        assert_eq!(csv[0].len(), 792 * 3);
        let mean = csv[0].iter().sum::<f64>() / csv[0].len() as f64;
        let worst = csv[0]
            .iter()
            .zip(&csv[1])
            .map(|(a, b)| (a - b).abs() / mean)
            .fold(0.0, f64::max);
        eprintln!("{method}: max |gpu - cpu| / mean = {worst:.2e}");
        assert!(worst < TOL_CSV, "{method}: {worst}");
    }
}

#[test]
fn gpu_backend_refuses_methods_it_lacks() {
    let d = scratch("gpu", "refuse");
    let o = prt(
        &d,
        &[
            "shade-vertices",
            "--mesh",
            asset("meshes/teapot_792v.obj").to_str().unwrap(),
            "--env",
            asset("env/city_64x32.hdr").to_str().unwrap(),
            "--method",
            "shexp-exact",
            "--backend",
            "gpu",
            "--out",
            d.join("x.csv").to_str().unwrap(),
        ],
    );
    assert!(!o.status.success());
    assert!(stderr(&o).contains("--backend gpu runs"), "{}", stderr(&o));
}
