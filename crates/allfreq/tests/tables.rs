//! Table 4.1 / 4.2 style figures on real meshes (slow: `PRT_SLOW_TESTS=1`). Timings printed
//! here are measurements of a debug-profile (opt-level 1) test binary; `prt bench allfreq`
//! is the place for release figures. Asserts only losslessness and the cost-model bounds.

use std::path::PathBuf;
use std::time::Instant;

use glam::{Mat3, Vec4};
use prt_accel::{Backend, Bvh, Geometry};
use prt_allfreq::*;
use prt_bake::{Receivers, Shard};

fn shared_data() -> PathBuf {
    std::env::var_os("PRT_SHARED_DATA")
        .map(PathBuf::from)
        .unwrap_or_else(|| PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../../shared/data"))
}

fn median(mut v: Vec<f64>) -> f64 {
    v.sort_by(f64::total_cmp);
    v[v.len() / 2]
}

#[test]
fn tables_on_real_meshes() {
    if std::env::var("PRT_SLOW_TESTS").as_deref() != Ok("1") {
        eprintln!("skipped: set PRT_SLOW_TESTS=1 for the real-mesh tables");
        return;
    }
    let data = shared_data();
    let env_path = data.join("env/polyhaven-1024/sunset.exr");
    let meshes: Vec<String> = std::env::var("PRT_ALLFREQ_MESHES")
        .unwrap_or_else(|_| "elephant.off,fandisk.off".into())
        .split(',')
        .map(str::to_owned)
        .collect();
    if !env_path.exists() {
        eprintln!("skipped: no {}", env_path.display());
        return;
    }
    let env = prt_io::load_environment(&env_path, prt_io::Layout::Auto).expect("env");
    for name in meshes {
        let path = data.join("meshes").join(&name);
        if !path.exists() {
            eprintln!("skipped: no {}", path.display());
            continue;
        }
        let mesh = prt_io::load_mesh(&path).expect("mesh");
        let accel = Bvh::build(
            &Geometry {
                positions: &mesh.positions,
                triangles: &mesh.triangles,
                spheres: &[],
            },
            Backend::Obvhs,
        )
        .expect("bvh");
        let t0 = Instant::now();
        let config = AllFreqConfig {
            face_size: 32,
            ray_offset: mesh.ray_offset(),
            shard: Shard::WHOLE,
        };
        let bake = bake_transfer(&Receivers::from_mesh(&mesh), &accel, &config, &|_, _| {});
        let t_bake = t0.elapsed().as_secs_f64();
        let t1 = Instant::now();
        let m = transfer_matrix(&bake);
        let t_matrix = t1.elapsed().as_secs_f64();
        let t2 = Instant::now();
        let b = bicluster(&m, &BiclusterConfig::default());
        let t_bic = t2.elapsed().as_secs_f64();
        assert_eq!(reconstruct(&b), m, "{name}: not lossless");
        let s = b.stats();
        assert!(s.flops <= s.flops_csr);
        let n_cols = 6 * 32 * 32;
        let scales = CubeBasis::new(32).column_scales();
        let lights: Vec<CubeLighting> = (0..4)
            .map(|i| CubeLighting::from_latlong(&env, 32, Mat3::from_rotation_y(i as f32), 4))
            .collect();
        let scaled: Vec<Vec<Vec4>> = lights.iter().map(|l| l.scaled(&scales)).collect();
        let rgb: Vec<Vec<Rgb>> = lights
            .iter()
            .map(|l| {
                l.texels
                    .iter()
                    .map(|t| Rgb(Vec4::new(t[0], t[1], t[2], 0.0)))
                    .collect()
            })
            .collect();
        let csr = CsrBaseline::new(&m, &scales);
        let mut rows = Vec::new();
        let mut sp = Vec::new();
        let mut scratch = RelightScratch::default();
        let (mut tb, mut tc, mut to) = (Vec::new(), Vec::new(), Vec::new());
        for i in 0..7 {
            let t = Instant::now();
            relight_biclustered(&b, &scaled[i % 4], &mut scratch, &mut rows);
            tb.push(t.elapsed().as_secs_f64());
            let t = Instant::now();
            csr.relight(&rgb[i % 4], &mut sp);
            tc.push(t.elapsed().as_secs_f64());
            let t = Instant::now();
            relight_matrix(&m, &scaled[i % 4], &mut rows);
            to.push(t.elapsed().as_secs_f64());
        }
        let (tb, tc, to) = (median(tb), median(tc), median(to));
        println!(
            "| {name} | {} | {:.2}M | {:.2}M | {:.2}M | {:.1} % | {:.1} MB | {:.1} MB | {:.1} % | {t_bake:.1} s | {t_matrix:.1} + {t_bic:.1} s | bic {:.1} ms | sprs {:.1} ms | own CSR {:.1} ms | {:.2}x |",
            m.n_vertices,
            m.nnz() as f64 / 1e6,
            s.flops_csr as f64 / 1e6,
            s.flops as f64 / 1e6,
            100.0 * s.flops_ratio(),
            s.bytes_csr(m.n_rows()) as f64 / 1e6,
            s.bytes(m.n_rows(), n_cols) as f64 / 1e6,
            100.0 * s.bytes(m.n_rows(), n_cols) as f64 / s.bytes_csr(m.n_rows()) as f64,
            tb * 1e3,
            tc * 1e3,
            to * 1e3,
            tc / tb,
        );
    }
}
