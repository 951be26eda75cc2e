//! Development profile of Algorithm 4 (`PRT_ALLFREQ_PERF=mesh.off`): bakes (or reads a raw
//! cache in the system temp folder), biclusters, and times the relight kernels. Does nothing
//! without the variable; prints only.

use std::path::PathBuf;
use std::time::Instant;

use glam::{Mat3, Vec4};
use prt_accel::{Backend, Bvh, Geometry};
use prt_allfreq::*;
use prt_bake::{Receivers, Shard};

fn median(mut v: Vec<f64>) -> f64 {
    v.sort_by(f64::total_cmp);
    v[v.len() / 2]
}

#[test]
fn profile_relight() {
    let Ok(name) = std::env::var("PRT_ALLFREQ_PERF") else {
        return;
    };
    let data = std::env::var_os("PRT_SHARED_DATA")
        .map(PathBuf::from)
        .unwrap_or_else(|| PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../../shared/data"));
    let mesh = prt_io::load_mesh(&data.join("meshes").join(&name)).expect("mesh");
    let cache = std::env::temp_dir().join(format!("prt-allfreq-perf-{name}.bin"));
    let words = words_per_vertex(32);
    let bake = if let Ok(bytes) = std::fs::read(&cache) {
        let nv = mesh.n_vertices();
        let f: Vec<f32> = bytes[..nv * 36]
            .chunks_exact(4)
            .map(|c| f32::from_le_bytes(c.try_into().unwrap()))
            .collect();
        let v: Vec<u32> = bytes[nv * 36..]
            .chunks_exact(4)
            .map(|c| u32::from_le_bytes(c.try_into().unwrap()))
            .collect();
        assert_eq!(v.len(), nv * words);
        AllFreqBake {
            face_size: 32,
            first_vertex: 0,
            frames: f.chunks_exact(9).map(|c| c.try_into().unwrap()).collect(),
            visibility: v,
        }
    } else {
        let accel = Bvh::build(
            &Geometry {
                positions: &mesh.positions,
                triangles: &mesh.triangles,
                spheres: &[],
            },
            Backend::Obvhs,
        )
        .unwrap();
        let config = AllFreqConfig {
            face_size: 32,
            ray_offset: mesh.ray_offset(),
            shard: Shard::WHOLE,
        };
        let b = bake_transfer(&Receivers::from_mesh(&mesh), &accel, &config, &|_, _| {});
        let mut bytes = Vec::new();
        for f in &b.frames {
            for x in f {
                bytes.extend_from_slice(&x.to_le_bytes());
            }
        }
        for x in &b.visibility {
            bytes.extend_from_slice(&x.to_le_bytes());
        }
        std::fs::write(&cache, bytes).unwrap();
        b
    };
    let m = transfer_matrix(&bake);
    let t = Instant::now();
    let env_or = |k: &str, d: usize| {
        std::env::var(k)
            .ok()
            .and_then(|v| v.parse().ok())
            .unwrap_or(d)
    };
    let cfg = BiclusterConfig {
        probe_columns: env_or("PRT_BIC_PROBE", 4),
        max_candidates: env_or("PRT_BIC_CAND", 1024),
        agreement_order: env_or("PRT_BIC_AGREE", 1) == 1,
    };
    println!("{cfg:?}");
    let b = bicluster(&m, &cfg);
    let t_bic = t.elapsed().as_secs_f64();
    let s = b.stats();
    println!(
        "{name}: nnz {:.2}M, clusters {}, mean r {:.1}, mean l {:.1}, D {:.1} %, flops {:.1} %, bytes {:.1} %, bicluster {t_bic:.1} s",
        m.nnz() as f64 / 1e6,
        s.n_clusters,
        s.sum_rows as f64 / s.n_clusters.max(1) as f64,
        s.sum_cols as f64 / s.n_clusters.max(1) as f64,
        100.0 * s.nnz_residual as f64 / m.nnz() as f64,
        100.0 * s.flops_ratio(),
        100.0 * s.bytes(m.n_rows(), 6144) as f64 / s.bytes_csr(m.n_rows()) as f64
    );
    let env = prt_io::load_environment(
        &data.join("env/polyhaven-1024/city.exr"),
        prt_io::Layout::Auto,
    )
    .unwrap();
    let scales = CubeBasis::new(32).column_scales();
    let light = CubeLighting::from_latlong(&env, 32, Mat3::IDENTITY, 2);
    let scaled = light.scaled(&scales);
    let rgb: Vec<Rgb> = light
        .texels
        .iter()
        .map(|t| Rgb(Vec4::new(t[0], t[1], t[2], 0.0)))
        .collect();
    let csr = CsrBaseline::new(&m, &scales);
    let mut rows = Vec::new();
    let mut sp = Vec::new();
    let mut scratch = RelightScratch::default();
    let mut time = |f: &mut dyn FnMut()| {
        f();
        median(
            (0..9)
                .map(|_| {
                    let t = Instant::now();
                    f();
                    t.elapsed().as_secs_f64() * 1e3
                })
                .collect(),
        )
    };
    let tb = time(&mut || relight_biclustered(&b, &scaled, &mut scratch, &mut rows));
    let plan = RelightPlan::new(&b).unwrap();
    let mut rows_bm = Vec::new();
    let tp = time(&mut || plan.relight(&scaled, &mut scratch, &mut rows_bm));
    relight_biclustered(&b, &scaled, &mut scratch, &mut rows);
    let n = m.n_vertices;
    for p in 0..n {
        for j in 0..64 {
            assert_eq!(rows[p * 64 + j], rows_bm[j * n + p]);
        }
    }
    let resp = responses(
        &prt_scene::Material::default(),
        &bake.frames,
        &mesh.positions,
        None,
        8,
    );
    let ts = time(&mut || {
        std::hint::black_box(shade(&rows, &resp));
    });
    let tsb = time(&mut || {
        std::hint::black_box(shade_bin_major(&rows_bm, n, &resp));
    });
    println!(
        "plan bytes {:.1} % of CSR",
        100.0 * plan.bytes() as f64 / s.bytes_csr(m.n_rows()) as f64
    );
    println!("plan {tp:.2} ms; shade row-major {ts:.2} ms, bin-major {tsb:.2} ms");
    let to = time(&mut || relight_matrix(&m, &scaled, &mut rows));
    let tc = time(&mut || csr.relight(&rgb, &mut sp));
    println!(
        "bic {tb:.2} ms, own CSR {to:.2} ms, sprs {tc:.2} ms: sprs/bic {:.2}x",
        tc / tb
    );
}
