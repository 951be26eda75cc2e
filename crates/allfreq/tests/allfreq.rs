//! Lossless biclustering, fast paths against references, shards, and absolute accuracy of
//! all-frequency relighting against ray-cast quadrature.

mod common;

use common::bvh;
use glam::{Vec3, Vec4};
use prt_accel::Bvh;
use prt_allfreq::*;
use prt_bake::{Receivers, Shard};
use prt_geom::Rng;
use prt_scene::{Material, TriangleMesh};

/// f32 sums of ≤ a few thousand positive terms against f64: relative rounding ≲ 1e-5;
/// 1e-4 of the row's magnitude leaves margin for the different summation orders.
const TOL_SUM_ORDER: f64 = 1e-4;

fn random_matrix(seed: u64, n_vertices: usize, face_size: u32, density: f32) -> TransferMatrix {
    // Rows drawn from a few prototypes with random edits, so biclusters exist but rows differ.
    let n_cols = 6 * (face_size * face_size) as usize;
    let mut rng = Rng::for_item(seed, 0);
    let prototypes: Vec<Vec<(u16, u8)>> = (0..5)
        .map(|_| {
            let mut row = Vec::new();
            for k in 0..n_cols {
                if rng.uniform_f32() < density {
                    row.push((k as u16, 1 + (rng.uniform_f32() * 4.0).min(3.0) as u8));
                }
            }
            row
        })
        .collect();
    let mut m = TransferMatrix {
        n_vertices,
        face_size,
        row_ptr: vec![0],
        cols: Vec::new(),
        levels: Vec::new(),
    };
    for _ in 0..n_vertices * N_LOCAL {
        let proto = &prototypes[(rng.uniform_f32() * 5.0) as usize % 5];
        for &(k, l) in proto {
            let u = rng.uniform_f32();
            if u < 0.1 {
                continue; // dropped
            }
            let l = if u < 0.2 { 1 + (l % 4) } else { l }; // changed level
            m.cols.push(k);
            m.levels.push(l);
        }
        m.row_ptr.push(m.cols.len() as u64);
    }
    m
}

fn check_lossless(m: &TransferMatrix, b: &BiclusteredTransfer) {
    assert_eq!(&reconstruct(b), m, "Σ B_i + D differs from M");
    let s = b.stats();
    assert_eq!(s.nnz_matrix, m.nnz());
    assert!(
        s.flops <= s.flops_csr,
        "W {} > 2 nnz {}",
        s.flops,
        s.flops_csr
    );
    // Every bicluster has r ≥ 2 rows and ≥ 1 column.
    let mut rows = vec![0usize; b.n_clusters()];
    for &c in &b.row_clusters {
        rows[c as usize] += 1;
    }
    for i in 0..b.n_clusters() {
        assert!(rows[i] >= 2, "bicluster {i} has {} rows", rows[i]);
        assert!(b.cluster_ptr[i + 1] > b.cluster_ptr[i]);
    }
}

/// The three searches of Algorithm 3.
fn searches() -> [BiclusterConfig; 3] {
    [
        BiclusterSearch::Tiles,
        BiclusterSearch::BinTiles,
        BiclusterSearch::Rows,
    ]
    .map(|search| BiclusterConfig {
        search,
        ..BiclusterConfig::default()
    })
}

#[test]
fn biclustering_random_matrices_is_lossless_and_deterministic() {
    for config in searches() {
        for seed in 0..4 {
            let m = random_matrix(seed, 40, 4, 0.3);
            let b = bicluster(&m, &config);
            check_lossless(&m, &b);
            assert!(b.n_clusters() > 0);
            let single = rayon::ThreadPoolBuilder::new()
                .num_threads(1)
                .build()
                .unwrap()
                .install(|| bicluster(&m, &config));
            assert_eq!(single, b, "thread count changed the result");
        }
    }
}

#[test]
fn identical_rows_form_one_bicluster_per_bin() {
    let mut m = random_matrix(7, 1, 4, 0.5);
    let one_vertex = m.clone();
    for _ in 1..30 {
        let base = m.cols.len() as u64;
        m.cols.extend_from_slice(&one_vertex.cols);
        m.levels.extend_from_slice(&one_vertex.levels);
        m.row_ptr
            .extend(one_vertex.row_ptr[1..].iter().map(|&x| x + base));
    }
    m.n_vertices = 30;
    for config in searches() {
        let b = bicluster(&m, &config);
        check_lossless(&m, &b);
        assert_eq!(b.residual_cols.len(), 0);
        // Every bicluster holds all 30 copies of each of its rows (one row within a bin;
        // across bins, equal rows of several bins may share one): r_i is a multiple of 30,
        // exactly 30 within a bin, and W = Σ (r_i + 2 l_i − 1).
        let mut r = vec![0usize; b.n_clusters()];
        for &c in &b.row_clusters {
            r[c as usize] += 1;
        }
        for &ri in &r {
            assert_eq!(ri % 30, 0, "{:?}: a bicluster of {ri} rows", config.search);
            if config.search != BiclusterSearch::Tiles {
                assert_eq!(ri, 30, "{:?}", config.search);
            }
        }
        let s = b.stats();
        assert_eq!(
            s.flops,
            r.iter().sum::<usize>() + 2 * s.sum_cols - b.n_clusters()
        );
        if config.search == BiclusterSearch::Rows {
            // A row seed takes its whole row: one bicluster per non-empty bin.
            let non_empty = (0..N_LOCAL)
                .filter(|&j| !one_vertex.row(j).0.is_empty())
                .count();
            assert_eq!(b.n_clusters(), non_empty);
        }
    }
}

#[test]
fn distinct_rows_leave_everything_in_the_residual() {
    // Row r has the single entry (r mod n_cols, 1): no two rows of a bin share an entry.
    let n_cols = 6 * 16;
    let mut m = TransferMatrix {
        n_vertices: 1,
        face_size: 4,
        row_ptr: vec![0],
        cols: Vec::new(),
        levels: Vec::new(),
    };
    for r in 0..N_LOCAL {
        m.cols.push((r % n_cols) as u16);
        m.levels.push(1);
        m.row_ptr.push(m.cols.len() as u64);
    }
    for config in searches() {
        let b = bicluster(&m, &config);
        check_lossless(&m, &b);
        assert_eq!(b.n_clusters(), 0);
        assert_eq!(b.residual_cols.len(), N_LOCAL);
    }
}

/// A floor quad (y = 0, 2×2) under a square plate at height `h` covering x ∈ [−0.5, 0.5].
fn floor_and_plate(h: f32) -> TriangleMesh {
    let positions = vec![
        Vec3::new(-1.0, 0.0, -1.0),
        Vec3::new(1.0, 0.0, -1.0),
        Vec3::new(1.0, 0.0, 1.0),
        Vec3::new(-1.0, 0.0, 1.0),
        Vec3::new(-0.5, h, -0.5),
        Vec3::new(0.5, h, -0.5),
        Vec3::new(0.5, h, 0.5),
        Vec3::new(-0.5, h, 0.5),
    ];
    let normals = vec![Vec3::Y; 4]
        .into_iter()
        .chain(vec![Vec3::NEG_Y; 4])
        .collect();
    TriangleMesh {
        positions,
        normals,
        triangles: vec![[0, 2, 1], [0, 3, 2], [4, 5, 6], [4, 6, 7]],
        ..TriangleMesh::default()
    }
}

/// Receivers on the floor (normal +Y) along x, some under the plate's shadow.
fn floor_receivers(n: usize) -> (Vec<Vec3>, Vec<Vec3>) {
    let p = (0..n)
        .map(|i| Vec3::new(-0.9 + 1.8 * (i as f32 + 0.5) / n as f32, 0.0, 0.1))
        .collect();
    (p, vec![Vec3::Y; n])
}

fn some_lighting(face_size: u32) -> CubeLighting {
    let sun = Vec3::new(0.3, 0.8, 0.2).normalize();
    let cube = prt_envmap::cube_from_fn(face_size, 2, |d| {
        let s = if d.dot(sun) > 0.99 { 50.0 } else { 0.0 };
        [0.3 + s + d.x.max(0.0), 0.4 + s, 0.5 + s * 0.5 + d.y.abs()]
    });
    CubeLighting::from_cube(&cube)
}

#[test]
fn fast_paths_match_the_reference_on_a_bake() {
    let mesh = floor_and_plate(0.4);
    let accel = bvh(&mesh);
    let (p, n) = floor_receivers(24);
    let config = AllFreqConfig {
        face_size: 8,
        ray_offset: 1e-4,
        shard: Shard::WHOLE,
    };
    let bake = bake_transfer(&Receivers::new(&p, &n), &accel, &config, &|_, _| {});
    let m = transfer_matrix(&bake);
    assert!(m.levels.iter().all(|&l| (1..=4).contains(&l)));
    // The bin-major layouts need biclusters within one bin.
    let b = bicluster(
        &m,
        &BiclusterConfig {
            search: BiclusterSearch::BinTiles,
            ..BiclusterConfig::default()
        },
    );
    check_lossless(&m, &b);
    let basis = CubeBasis::new(8);
    let scales = basis.column_scales();
    let light = some_lighting(8);
    let scaled = light.scaled(&scales);
    let reference = relight_reference(&m, &scaled);
    let mut fast = Vec::new();
    relight_biclustered(&b, &scaled, &mut RelightScratch::default(), &mut fast);
    let mut plain = Vec::new();
    relight_matrix(&m, &scaled, &mut plain);
    let csr = CsrBaseline::new(&m, &scales);
    let rgb: Vec<Rgb> = light
        .texels
        .iter()
        .map(|t| Rgb(Vec4::new(t[0], t[1], t[2], 0.0)))
        .collect();
    let mut sparse = Vec::new();
    csr.relight(&rgb, &mut sparse);
    // The bin-major plan is Algorithm 4 with the same sums in the same order: bit-identical.
    let plan = RelightPlan::new(&b).expect("bin-contiguous biclusters");
    let mut bin_major = Vec::new();
    plan.relight(&scaled, &mut RelightScratch::default(), &mut bin_major);
    let nv = m.n_vertices;
    for p in 0..nv {
        for j in 0..N_LOCAL {
            assert_eq!(
                bin_major[j * nv + p],
                fast[p * N_LOCAL + j],
                "plan row ({p}, {j})"
            );
        }
    }
    let resp = responses(&Material::default(), &bake.frames, &p, None, 4);
    assert_eq!(shade(&fast, &resp), shade_bin_major(&bin_major, nv, &resp));
    // The spatial plan, on this decomposition and on the default all-bin one: the rows of
    // Algorithm 4 bit for bit, and its own shading equals `shade` of them.
    let across = bicluster(&m, &BiclusterConfig::default());
    check_lossless(&m, &across);
    assert!(
        RelightPlan::new(&across).is_none(),
        "the all-bin search found no bicluster across bins"
    );
    for d in [&b, &across] {
        let mut rows = Vec::new();
        relight_biclustered(d, &scaled, &mut RelightScratch::default(), &mut rows);
        let plan = SpatialPlan::new(d).expect("spatial plan");
        let (mut got, mut scratch) = (Vec::new(), SpatialScratch::default());
        plan.relight(&scaled, &mut scratch, &mut got);
        assert_eq!(got, rows, "spatial plan rows");
        assert_eq!(
            plan.relight_and_shade(&scaled, &mut scratch, &resp),
            shade(&rows, &resp)
        );
        assert_eq!(plan.shade(&scratch, &resp), shade(&rows, &resp));
    }
    // Run-length column sets from f64 prefix sums: M·L up to summation order; the AVX2 and
    // scalar kernels sum in the same order, so they agree bit for bit.
    let mut prefix = PrefixTable::default();
    prefix.build(&scaled);
    let run_csr = RunCsr::new(&m).expect("runs");
    assert!(run_csr.n_runs() < m.nnz(), "no runs longer than one column");
    let run_plan = RunPlan::new(&b).expect("bin-contiguous biclusters");
    let (mut runs_plain, mut runs_scalar) = (Vec::new(), Vec::new());
    run_csr.relight(&prefix, &mut runs_plain);
    run_csr.relight_with(&prefix, RunKernel::Scalar, &mut runs_scalar);
    assert_eq!(
        runs_plain, runs_scalar,
        "run-length CSR: AVX2 against scalar"
    );
    let (mut runs_bic, mut runs_bic_scalar) = (Vec::new(), Vec::new());
    let mut run_scratch = RunScratch::default();
    run_plan.relight(&prefix, &mut run_scratch, &mut runs_bic);
    run_plan.relight_with(
        &prefix,
        RunKernel::Scalar,
        &mut run_scratch,
        &mut runs_bic_scalar,
    );
    assert_eq!(
        runs_bic, runs_bic_scalar,
        "run-length plan: AVX2 against scalar"
    );
    let runs_bic = prt_allfreq::bench::to_row_major(&runs_bic, nv);
    // Haar with every wavelet term is M·L up to rounding (an orthonormal change of basis).
    let haar = HaarTransfer::new(&m).expect("power-of-two face");
    let mut wavelet = Vec::new();
    haar.relight(&scaled, 6 * 64, &mut wavelet);
    // CPCA with one row per cluster: the mean is the row itself.
    let cpca = Cpca::new(
        &m,
        &CpcaConfig {
            clusters_per_bin: nv,
            n_pc: 2,
            iterations: 2,
        },
    );
    let mut pca = Vec::new();
    cpca.relight(&scaled, &mut pca);
    let scale = reference
        .iter()
        .flat_map(|r| r.iter().copied())
        .fold(0.0f64, f64::max);
    assert!(scale > 0.0);
    for r in 0..m.n_rows() {
        for c in 0..3 {
            let want = reference[r][c];
            for (what, got) in [
                ("bicluster", fast[r][c]),
                ("matrix", plain[r][c]),
                ("sprs", sparse[r].0[c]),
                ("run-length CSR", runs_plain[r][c]),
                ("run-length Algorithm 4", runs_bic[r][c]),
                ("haar, all terms", wavelet[r][c]),
                ("cpca, one row per cluster", pca[r][c]),
            ] {
                assert!(
                    (f64::from(got) - want).abs() <= TOL_SUM_ORDER * scale,
                    "{what} row {r} channel {c}: {got} vs {want}"
                );
            }
        }
    }
}

#[test]
fn shards_concatenate_to_the_whole_bake() {
    let mesh = floor_and_plate(0.3);
    let accel = bvh(&mesh);
    let (p, n) = floor_receivers(13);
    let recv = Receivers::new(&p, &n);
    let whole_cfg = AllFreqConfig {
        face_size: 4,
        ray_offset: 1e-4,
        shard: Shard::WHOLE,
    };
    let whole = bake_transfer(&recv, &accel, &whole_cfg, &|_, _| {});
    let mut frames = Vec::new();
    let mut bits = Vec::new();
    for i in 0..3 {
        let s = bake_transfer(
            &recv,
            &accel,
            &AllFreqConfig {
                shard: Shard::new(i, 3).unwrap(),
                ..whole_cfg
            },
            &|_, _| {},
        );
        frames.extend(s.frames);
        bits.extend(s.visibility);
    }
    assert_eq!(frames, whole.frames);
    assert_eq!(bits, whole.visibility);
}

/// Truth: `ρ/π ∫ V L cos` by ray casting a 256×256 equal-area grid of the hemisphere
/// (65,536 rays) against the analytic lighting function.
fn quadrature_truth(
    accel: &Bvh,
    p: Vec3,
    light: &dyn Fn(Vec3) -> [f32; 3],
    albedo: f32,
) -> [f64; 3] {
    let q = 256;
    let mut acc = [0.0f64; 3];
    let frame = prt_geom::Frame::from_normal(Vec3::Y);
    let origin = p + Vec3::Y * 1e-4;
    for b in 0..q {
        for a in 0..q {
            let u = glam::Vec2::new((a as f32 + 0.5) / q as f32, (b as f32 + 0.5) / q as f32);
            let w = prt_geom::sampling::sample_uniform_hemisphere(u);
            let d = frame.to_world(w);
            if accel.occluded(&prt_geom::Ray::new(origin, d), f32::INFINITY) {
                continue;
            }
            let l = light(d);
            for c in 0..3 {
                acc[c] += f64::from(l[c]) * f64::from(w.z);
            }
        }
    }
    let dw = 2.0 * std::f64::consts::PI / (q * q) as f64;
    acc.map(|x| x * dw * f64::from(albedo) / std::f64::consts::PI)
}

/// Measured 8.0 % max relative error (N = 32, 24 floor receivers, an 8° sun whose shadow
/// edge the plate casts across them, Lambertian albedo 0.7): the worst receivers are in the
/// penumbra, where 2×2 visibility samples per 2.8° texel are coarse (with each
/// sub-direction's own cosine the error there is still 5.5 %); 12 % leaves margin.
const TOL_ACCURACY_REL: f64 = 0.12;
/// Measured RMS over receivers and channels (see the line above); 1.5× margin.
const TOL_ACCURACY_RMS: f64 = 0.04;

#[test]
fn lambert_relighting_matches_ray_cast_quadrature() {
    let mesh = floor_and_plate(0.5);
    let accel = bvh(&mesh);
    let (p, n) = floor_receivers(24);
    let config = AllFreqConfig {
        face_size: 32,
        ray_offset: 1e-4,
        shard: Shard::WHOLE,
    };
    let bake = bake_transfer(&Receivers::new(&p, &n), &accel, &config, &|_, _| {});
    let m = transfer_matrix(&bake);
    let b = bicluster(&m, &BiclusterConfig::default());
    check_lossless(&m, &b);
    let sun = Vec3::new(0.35, 0.9, 0.1).normalize();
    let f = move |d: Vec3| {
        let s = if d.dot(sun) > (8f32).to_radians().cos() {
            20.0
        } else {
            0.0
        };
        [0.2 + s + 0.3 * d.x.max(0.0), 0.3 + s, 0.5 + s]
    };
    let light = CubeLighting::from_cube(&prt_envmap::cube_from_fn(32, 8, f));
    let scaled = light.scaled(&CubeBasis::new(32).column_scales());
    let mut rows = Vec::new();
    relight_biclustered(&b, &scaled, &mut RelightScratch::default(), &mut rows);
    let material = Material::default();
    let resp = responses(
        &material,
        &bake.frames,
        &p,
        None,
        prt_allfreq::local::RESPONSE_Q,
    );
    let got = shade(&rows, &resp);
    let (mut worst, mut sq) = (0.0f64, 0.0f64);
    for (i, &pi) in p.iter().enumerate() {
        let want = quadrature_truth(&accel, pi, &f, material.albedo.x);
        for c in 0..3 {
            let e = (f64::from(got[i][c]) - want[c]).abs() / want[c];
            worst = worst.max(e);
            sq += e * e;
        }
    }
    let rms = (sq / (3 * p.len()) as f64).sqrt();
    eprintln!("lambert vs quadrature: max relative error {worst:.4}, rms {rms:.4}");
    assert!(worst < TOL_ACCURACY_REL, "max relative error {worst}");
    assert!(rms < TOL_ACCURACY_RMS, "rms relative error {rms}");
}

/// A decomposition made up to stress [`SpatialPlan`]'s layout: many multi-column
/// biclusters, rows using up to 1,000 of them from all over the id range (so groups fill
/// their `u16` tables and split, and share biclusters), single-column biclusters and
/// residual entries. Its rows must be Algorithm 4's, bit for
/// bit.
#[test]
fn spatial_plan_groups_match_algorithm_4() {
    let (n_vertices, face_size) = (40usize, 4u32);
    let n_cols = 6 * (face_size * face_size) as u16;
    let mut rng = Rng::new(11);
    let mut pick = |n: usize| ((rng.uniform_f32() * n as f32) as usize).min(n - 1);
    let n_clusters = 300_000;
    let mut b = BiclusteredTransfer::with_no_rows(n_vertices, face_size);
    for c in 0..n_clusters {
        let len = 1 + c % 5;
        let first = pick(usize::from(n_cols) - len) as u16;
        for k in 0..len as u16 {
            b.cluster_cols.push(first + k);
            b.cluster_levels.push(1 + pick(4) as u8);
        }
        b.cluster_ptr.push(b.cluster_cols.len() as u64);
    }
    for r in 0..n_vertices * N_LOCAL {
        // Most rows: a few biclusters near one place in the id range; every 3rd: 1000
        // biclusters from anywhere.
        let mut ids: Vec<u32> = if r % 3 == 0 {
            (0..1000).map(|_| pick(n_clusters) as u32).collect()
        } else {
            let at = pick(n_clusters - 3000);
            (0..1 + r % 23).map(|_| (at + pick(3000)) as u32).collect()
        };
        ids.sort_unstable();
        ids.dedup();
        b.row_clusters.extend_from_slice(&ids);
        b.row_ptr.push(b.row_clusters.len() as u64);
        let mut residual: Vec<u16> = (0..r % 3)
            .map(|_| pick(usize::from(n_cols)) as u16)
            .collect();
        residual.sort_unstable();
        residual.dedup();
        for k in residual {
            b.residual_cols.push(k);
            b.residual_levels.push(1 + pick(4) as u8);
        }
        b.residual_ptr.push(b.residual_cols.len() as u64);
    }
    b.validate().expect("a valid decomposition");
    let plan = SpatialPlan::new(&b).expect("plan");
    // Groups split when their biclusters fill a table, and share biclusters.
    // (a 6×4×4 cube is 6 tiles of rows: more groups than 6 are splits).
    assert!(plan.n_groups() > 12, "{} groups", plan.n_groups());
    assert!(
        plan.n_copies() > plan.n_partials(),
        "no bicluster shared by groups"
    );
    let scaled = some_lighting(face_size).scaled(&CubeBasis::new(face_size).column_scales());
    let mut want = Vec::new();
    relight_biclustered(&b, &scaled, &mut RelightScratch::default(), &mut want);
    let mut got = Vec::new();
    let mut scratch = SpatialScratch::default();
    plan.relight(&scaled, &mut scratch, &mut got);
    assert_eq!(got, want);
    // A second lighting through the same scratch.
    let twice: Vec<Vec4> = scaled.iter().map(|&v| 2.0 * v).collect();
    relight_biclustered(&b, &twice, &mut RelightScratch::default(), &mut want);
    plan.relight(&twice, &mut scratch, &mut got);
    assert_eq!(got, want);
}

/// `SpatialPlan` on a decomposition with an empty bicluster (valid: no columns) in some
/// rows' lists: it adds zero, as in Algorithm 4; and a plan of no vertices relights to
/// nothing.
#[test]
fn spatial_plan_takes_empty_biclusters_and_empty_meshes() {
    let m = {
        let mut m = TransferMatrix {
            n_vertices: 3,
            face_size: 4,
            row_ptr: vec![0],
            cols: Vec::new(),
            levels: Vec::new(),
        };
        for r in 0..3 * N_LOCAL {
            for k in (r % 5) as u16..(r % 5 + 4) as u16 {
                m.cols.push(k);
                m.levels.push(1 + (k % 4) as u8);
            }
            m.row_ptr.push(m.cols.len() as u64);
        }
        m
    };
    let mut b = bicluster(&m, &BiclusterConfig::default());
    // Prepend an empty bicluster (id 0) to every third row's list.
    let shift = |ids: &mut Vec<u32>| ids.iter_mut().for_each(|c| *c += 1);
    let mut row_clusters = Vec::new();
    let mut row_ptr = vec![0u64];
    for r in 0..b.n_rows() {
        let mut ids = b.clusters_of_row(r).to_vec();
        shift(&mut ids);
        if r % 3 == 0 {
            ids.insert(0, 0);
        }
        row_clusters.extend(ids);
        row_ptr.push(row_clusters.len() as u64);
    }
    b.cluster_ptr.insert(0, 0);
    b.row_clusters = row_clusters;
    b.row_ptr = row_ptr;
    b.validate().expect("valid with an empty bicluster");
    let scaled = some_lighting(4).scaled(&CubeBasis::new(4).column_scales());
    let mut want = Vec::new();
    relight_biclustered(&b, &scaled, &mut RelightScratch::default(), &mut want);
    let plan = SpatialPlan::new(&b).expect("plan");
    let mut got = Vec::new();
    plan.relight(&scaled, &mut SpatialScratch::default(), &mut got);
    assert_eq!(got, want);
    let empty = BiclusteredTransfer::with_no_rows(0, 4);
    let plan = SpatialPlan::new(&empty).expect("plan of nothing");
    plan.relight(&scaled, &mut SpatialScratch::default(), &mut got);
    assert!(got.is_empty());
}
