//! All-frequency relighting on the GPU (Algorithm 4 + 64-D shading) against the CPU's
//! `prt_allfreq` (`relight_biclustered` then `shade`, and the f64 `relight_reference`), on a
//! bake of a real occluder: a plate over a floor, 6×8×8 cube, the default biclustering
//! (across bins) and the one within bins, shared and per-vertex responses. Skips visibly
//! without an adapter (fails with `PRT_REQUIRE_GPU=1`).

use glam::{Vec3, Vec4};
use prt_accel::{Backend, Bvh, Geometry};
use prt_allfreq::*;
use prt_bake::{Receivers, Shard};
use prt_gpu::{AllFreqLists, GpuAllFreq, context_or_skip};

/// Relative to the largest vertex radiance: f32 sums of a few hundred positive terms in
/// another order than the CPU's four lanes (≲ 1e-6 each side).
const TOL_RADIANCE: f64 = 1e-5;

fn plate_over_floor() -> (Vec<Vec3>, Vec<[u32; 3]>) {
    let p = vec![
        Vec3::new(-4.0, 0.0, -4.0),
        Vec3::new(4.0, 0.0, -4.0),
        Vec3::new(4.0, 0.0, 4.0),
        Vec3::new(-4.0, 0.0, 4.0),
        Vec3::new(-0.6, 0.5, -0.6),
        Vec3::new(0.6, 0.5, -0.6),
        Vec3::new(0.6, 0.5, 0.6),
        Vec3::new(-0.6, 0.5, 0.6),
    ];
    let t = vec![[0, 2, 1], [0, 3, 2], [4, 5, 6], [4, 6, 7]];
    (p, t)
}

#[test]
fn gpu_relighting_matches_the_cpu() {
    let Some(gpu) = context_or_skip("gpu_relighting_matches_the_cpu") else {
        return;
    };
    let (positions, triangles) = plate_over_floor();
    let accel = Bvh::build(
        &Geometry {
            positions: &positions,
            triangles: &triangles,
            spheres: &[],
        },
        Backend::Obvhs,
    )
    .expect("bvh");
    // A 7 × 7 grid of receivers on the floor, normals up.
    let p: Vec<Vec3> = (0..49)
        .map(|i| Vec3::new((i % 7) as f32 * 0.3 - 0.9, 0.0, (i / 7) as f32 * 0.3 - 0.9))
        .collect();
    let n = vec![Vec3::Y; p.len()];
    let config = AllFreqConfig {
        face_size: 8,
        ray_offset: 1e-4,
        shard: Shard::WHOLE,
    };
    let bake = bake_transfer(&Receivers::new(&p, &n), &accel, &config, &|_, _| {});
    let m = transfer_matrix(&bake);
    let scales = CubeBasis::new(8).column_scales();
    let texels: Vec<[f32; 3]> = (0..6 * 64)
        .map(|k| {
            let x = k as f32;
            [
                1.0 + (x * 0.37).sin(),
                0.5 + 0.4 * (x * 0.11).cos(),
                0.2 + (k % 7) as f32 * 0.1,
            ]
        })
        .collect();
    let scaled: Vec<Vec4> = texels
        .iter()
        .zip(&scales)
        .map(|(t, &c)| Vec4::new(t[0] * c, t[1] * c, t[2] * c, 0.0))
        .collect();
    let exact = relight_reference(&m, &scaled);
    let shared = responses(&prt_scene::Material::default(), &bake.frames, &p, None, 4);
    let per_vertex = Responses::PerVertex(
        (0..p.len())
            .map(|v| {
                let mut r = [Vec3::ZERO; N_LOCAL];
                for (j, x) in r.iter_mut().enumerate() {
                    *x = Vec3::new(0.01 * (j + v % 5) as f32, 0.02, 0.005 * j as f32);
                }
                r
            })
            .collect(),
    );
    for search in [BiclusterSearch::Tiles, BiclusterSearch::BinTiles] {
        let b = bicluster(
            &m,
            &BiclusterConfig {
                search,
                ..BiclusterConfig::default()
            },
        );
        let flat = FlatAlgorithm4::new(&b).expect("flat lists");
        let lists = AllFreqLists {
            n_vertices: flat.n_vertices,
            n_keys: flat.n_keys,
            cluster_ptr: &flat.cluster_ptr,
            cluster_keys: &flat.cluster_keys,
            row_ptr: &flat.row_ptr,
            row_ids: &flat.row_ids,
        };
        let mut g = GpuAllFreq::new(&gpu, &lists).expect("gpu lists");
        let mut rows = Vec::new();
        relight_biclustered(&b, &scaled, &mut RelightScratch::default(), &mut rows);
        for resp in [&shared, &per_vertex] {
            g.set_responses(&gpu, &resp.to_rgba()).expect("responses");
            let got = g
                .relight_and_shade(&gpu, &FlatAlgorithm4::key_table(&scaled))
                .expect("relight");
            let cpu = shade(&rows, resp);
            // The f64 truth: shade the exact rows in f64.
            let truth: Vec<[f64; 3]> = (0..p.len())
                .map(|v| {
                    let mut acc = [0.0f64; 3];
                    for j in 0..N_LOCAL {
                        let bj = match resp {
                            Responses::Shared(b) => b[j],
                            Responses::PerVertex(x) => x[v][j],
                        };
                        for c in 0..3 {
                            acc[c] += exact[v * N_LOCAL + j][c] * f64::from(bj[c]);
                        }
                    }
                    acc
                })
                .collect();
            let peak = truth.iter().flatten().fold(0.0f64, |a, &x| a.max(x.abs()));
            assert!(peak > 0.0);
            for v in 0..p.len() {
                for c in 0..3 {
                    let (gv, cv, t) = (f64::from(got[v][c]), f64::from(cpu[v][c]), truth[v][c]);
                    assert!(
                        (gv - t).abs() <= TOL_RADIANCE * peak,
                        "{search:?} vertex {v} channel {c}: gpu {gv} vs truth {t}"
                    );
                    assert!(
                        (gv - cv).abs() <= TOL_RADIANCE * peak,
                        "{search:?} vertex {v} channel {c}: gpu {gv} vs cpu {cv}"
                    );
                }
            }
        }
    }
}

#[test]
fn inconsistent_lists_are_refused_and_empty_meshes_work() {
    let Some(gpu) = context_or_skip("inconsistent_lists_are_refused_and_empty_meshes_work") else {
        return;
    };
    let row_ptr = vec![0u32; 65];
    let bad_key = AllFreqLists {
        n_vertices: 1,
        n_keys: 4,
        cluster_ptr: &[0, 2],
        cluster_keys: &[1, 9],
        row_ptr: &row_ptr,
        row_ids: &[],
    };
    assert!(GpuAllFreq::new(&gpu, &bad_key).is_err());
    let short_rows = AllFreqLists {
        row_ptr: &row_ptr[..10],
        cluster_keys: &[1, 2],
        ..bad_key
    };
    assert!(GpuAllFreq::new(&gpu, &short_rows).is_err());
    // A mesh of no vertices: valid, shared responses accepted, nothing to read back.
    let nothing = AllFreqLists {
        n_vertices: 0,
        n_keys: 4,
        cluster_ptr: &[0],
        cluster_keys: &[],
        row_ptr: &[0],
        row_ids: &[],
    };
    let mut g = GpuAllFreq::new(&gpu, &nothing).expect("empty mesh");
    g.set_responses(&gpu, &[[0.5; 4]; 64])
        .expect("shared responses");
    assert!(g.set_responses(&gpu, &[[0.5; 4]; 3]).is_err());
    assert!(
        g.relight_and_shade(&gpu, &[[1.0; 4]; 4])
            .expect("relight")
            .is_empty()
    );
    assert!(g.relight_and_shade(&gpu, &[[1.0; 4]; 3]).is_err());
}
