//! Table 4.1 / 4.2 style figures on real meshes (slow: `PRT_SLOW_TESTS=1`), through the
//! same [`prt_allfreq::bench::bench_relight`] as `prt bench allfreq`.
//!
//! Default (CI): the elephant with a Lambertian material at a 6×16×16 cube, to stay well
//! under 30 s in a debug build. `PRT_ALLFREQ_TABLES=full` runs the three meshes with three
//! materials at 6×32×32 (elephant Lambert, fandisk Phong n = 15, armadillo with a
//! synthesised weave BTF, Ashikhmin–Shirley micro BRDF): minutes, meant for a release build
//! (`cargo test --release -p prt-allfreq --test tables -- --nocapture`). Timings are printed;
//! the asserts are losslessness, the cost-model bounds, the plan's bit-identity with
//! Algorithm 4 (inside `bench_relight`) and the error ordering of the baselines.

use std::path::PathBuf;
use std::time::Instant;

use glam::{Mat3, Vec3};
use prt_accel::{Backend, Bvh, Geometry};
use prt_allfreq::bench::{BenchConfig, bench_relight};
use prt_allfreq::*;
use prt_bake::{Receivers, Shard};
use prt_biscale::btf::{MicroBrdf, Pattern, SynthConfig, synthesize};
use prt_scene::{Material, MaterialKind};

fn shared_data() -> PathBuf {
    std::env::var_os("PRT_SHARED_DATA")
        .map(PathBuf::from)
        .unwrap_or_else(|| PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../../shared/data"))
}

#[derive(Clone, Copy)]
enum Mat {
    Lambert,
    Phong,
    Btf,
}

#[test]
fn tables_on_real_meshes() {
    if std::env::var("PRT_SLOW_TESTS").as_deref() != Ok("1") {
        eprintln!("skipped: set PRT_SLOW_TESTS=1 for the real-mesh tables");
        return;
    }
    let full = std::env::var("PRT_ALLFREQ_TABLES").as_deref() == Ok("full");
    let data = shared_data();
    let env_path = data.join("env/polyhaven-1024/city.exr");
    if !env_path.exists() {
        eprintln!("skipped: no {}", env_path.display());
        return;
    }
    let cases: Vec<(&str, Mat)> = if full {
        vec![
            ("elephant.off", Mat::Lambert),
            ("fandisk.off", Mat::Phong),
            ("armadillo.off", Mat::Btf),
        ]
    } else {
        vec![("elephant.off", Mat::Lambert)]
    };
    let face: u32 = if full { 32 } else { 16 };
    let env = prt_io::load_environment(&env_path, prt_io::Layout::Auto).expect("env");
    let mut t41 = Vec::new();
    let mut t42 = Vec::new();
    for (name, mat) in cases {
        let path = data.join("meshes").join(name);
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
            face_size: face,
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
        let scales = CubeBasis::new(face).column_scales();
        let lights: Vec<Vec<[f32; 3]>> = (0..4)
            .map(|i| {
                CubeLighting::from_latlong(&env, face, Mat3::from_rotation_y(i as f32), 2).texels
            })
            .collect();
        let (lo, hi) = mesh.bounding_box().expect("box");
        let eye = 0.5 * (lo + hi) + Vec3::new(0.0, 0.3, 2.5) * (hi - lo).length();
        let (label, resp_at): (String, Box<dyn Fn(Vec3) -> Responses>) = match mat {
            Mat::Lambert => (
                "Lambert".into(),
                Box::new(|_| {
                    responses(&Material::default(), &bake.frames, &mesh.positions, None, 8)
                }),
            ),
            Mat::Phong => {
                let phong = Material {
                    kind: MaterialKind::Phong {
                        exponent: 15.0,
                        ks: 0.3,
                    },
                    ..Material::default()
                };
                (
                    "Phong n = 15".into(),
                    Box::new(move |e| responses(&phong, &bake.frames, &mesh.positions, Some(e), 2)),
                )
            }
            Mat::Btf => {
                let t = Instant::now();
                let btf = synthesize(&SynthConfig {
                    pattern: Pattern::Weave,
                    brdf: MicroBrdf::parse("as").expect("as"),
                    res: 16,
                    ..SynthConfig::default()
                });
                let texels = vertex_texels(&btf, &mesh.positions, &mesh.normals, None, 8.0);
                let label = format!(
                    "BTF weave/AS 16x16 texels, 4x4 views (synthesised in {:.1} s)",
                    t.elapsed().as_secs_f64()
                );
                (
                    label,
                    Box::new(move |e| {
                        btf_responses(&btf, &bake.frames, &mesh.positions, &texels, e).expect("btf")
                    }),
                )
            }
        };
        let resp = resp_at(eye);
        let view = |i: usize| resp_at(Mat3::from_rotation_y(0.2 * i as f32) * eye);
        let r = bench_relight(
            &m,
            &b,
            &lights,
            &scales,
            &resp,
            &view,
            &BenchConfig {
                repeats: if full { 9 } else { 3 },
                ..BenchConfig::default()
            },
        )
        .expect("bench");
        // Lossless methods are exact to rounding; the lossy ones are not.
        for row in &r.rows[..4] {
            assert!(row.error < 1e-5, "{name} {}: {}", row.name, row.error);
        }
        let n_cols = 6 * (face * face) as usize;
        t41.push(format!(
            "| {name} | {} | {:.2}M | {:.2}M | {:.2}M | {:.1} % | {:.1} MB | {:.1} MB ({:.1} MB as a u16-key plan) | {:.1} % ({:.1} %) | {t_bake:.1} s | {t_matrix:.1} + {t_bic:.1} s | {} biclusters, mean r {:.1}, l {:.1}, nnz(D) {:.1} % |",
            m.n_vertices,
            m.nnz() as f64 / 1e6,
            s.flops_csr as f64 / 1e6,
            s.flops as f64 / 1e6,
            100.0 * s.flops_ratio(),
            r.bytes_csr as f64 / 1e6,
            s.bytes(m.n_rows(), n_cols) as f64 / 1e6,
            r.rows[0].bytes as f64 / 1e6,
            100.0 * s.bytes(m.n_rows(), n_cols) as f64 / r.bytes_csr as f64,
            100.0 * r.rows[0].bytes as f64 / r.bytes_csr as f64,
            s.n_clusters,
            s.sum_rows as f64 / s.n_clusters.max(1) as f64,
            s.sum_cols as f64 / s.n_clusters.max(1) as f64,
            100.0 * s.nnz_residual as f64 / m.nnz().max(1) as f64,
        ));
        t42.push(format!(
            "\n{name}, {label}: view change {:.2} ms ({:.1}/s), dot products alone {:.2} ms",
            r.view_s * 1e3,
            1.0 / r.view_s,
            r.view_dot_s * 1e3
        ));
        for row in &r.rows {
            t42.push(format!(
                "| {name} | {} | {:.1} MB ({:.1} %) | {:.2} ms | {:.1}/s | {:.2}x | {:.2e} |",
                row.name,
                row.bytes as f64 / 1e6,
                100.0 * row.bytes as f64 / r.bytes_csr as f64,
                row.lighting_s * 1e3,
                1.0 / row.lighting_s,
                r.sprs_s / row.lighting_s,
                row.error
            ));
        }
    }
    println!(
        "\nTable 4.1 (6x{face}x{face} cube, {} threads):\n| mesh | vertices | nnz(M) | flops before | flops after | ratio | storage CSR | storage after (model) | ratio (plan) | bake | matrix + biclustering | clusters |\n|---|---|---|---|---|---|---|---|---|---|---|---|",
        rayon::current_num_threads()
    );
    for l in &t41 {
        println!("{l}");
    }
    println!(
        "\nTable 4.2 (relight + 64-D shading per lighting change, median):\n| mesh | method | storage (vs CSR) | lighting change | per s | vs sprs | error vs exact M L |\n|---|---|---|---|---|---|---|"
    );
    for l in &t42 {
        println!("{l}");
    }
}
