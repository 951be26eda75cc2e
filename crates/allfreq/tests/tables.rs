//! Table 4.1 / 4.2 figures on a real mesh (slow: `PRT_SLOW_TESTS=1`), through the same
//! [`prt_allfreq::bench::table_case`] as `prt bench allfreq --tables` (which runs the three
//! meshes × three materials at 6×32×32; see its help).
//!
//! Here (CI, debug build): the elephant (2,775 vertices) with a Phong material at a 6×16×16
//! cube, to stay well under a minute. Timings are printed, never asserted; the asserts are
//! losslessness (inside `table_case`), the plan's bit-identity with Algorithm 4 (inside
//! `bench_relight`), the exactness of the lossless methods (run-length ones included), the
//! cost model's bounds and the error ordering of the lossy baselines.

mod common;

use common::{shared_data, shared_mesh};
use prt_allfreq::bench::{BenchConfig, TableCase, TableMaterial, table_case};

/// Lossless methods (plan, row-major Algorithm 4, both CSR) against the f64 `M·L`: f32
/// sums of ≤ a few hundred positive terms (relative rounding ≤ 1e-7 each, ≈ 1e-6 worst).
const TOL_LOSSLESS: f64 = 1e-5;
/// Biclustering must cut the flops of CSR well below CSR's on an organic mesh: measured
/// 0.288 here with tile seeds across bins (the elephant, Phong 15, 6×16×16; 0.490 within
/// bins, 0.521 with whole-row seeds; W counts flops, so it is exact and deterministic),
/// 0.229 for the Lambertian elephant at 6×32×32, 0.112 on the fandisk.
const MAX_FLOPS_RATIO: f64 = 0.35;

#[test]
fn tables_on_a_real_mesh() {
    if std::env::var("PRT_SLOW_TESTS").as_deref() != Ok("1") {
        eprintln!("skipped: set PRT_SLOW_TESTS=1 for the real-mesh table row");
        return;
    }
    let env_path = shared_data().join("env/polyhaven-512/city.exr");
    if !env_path.exists() {
        eprintln!("skipped: no {}", env_path.display());
        return;
    }
    let Some((mesh, accel)) = shared_mesh("elephant.off") else {
        return;
    };
    let env = prt_io::load_environment(&env_path, prt_io::Layout::Auto).expect("env");
    let case = TableCase {
        mesh: &mesh,
        occluder: &accel,
        env: &env,
        material: TableMaterial::Phong(15.0),
        face_size: 16,
        lightings: 3,
        search: prt_allfreq::BiclusterSearch::default(),
        bench: BenchConfig {
            repeats: 3,
            haar_terms: vec![64, 1024],
            cpca_pcs: 4,
        },
    };
    let row = table_case(&case, &|what, s| eprintln!("  {what}: {s:.2} s")).expect("table case");
    let r = &row.report;
    for m in &r.rows {
        eprintln!(
            "{:50} {:7.2} MB {:8.2} ms  error {:.2e}",
            m.name,
            m.bytes as f64 / 1e6,
            m.lighting_s * 1e3,
            m.error
        );
    }
    assert_eq!(row.vertices, 2775);
    // Every method but the lossy baselines (Haar, CPCA) is exact: the plan, row-major
    // Algorithm 4, both CSR, run-length CSR.
    let lossy = |name: &str| name.starts_with("Haar") || name.starts_with("CPCA");
    let exact: Vec<_> = r.rows.iter().filter(|m| !lossy(&m.name)).collect();
    assert_eq!(exact.len(), 5, "lossless methods");
    for m in exact {
        assert!(m.error < TOL_LOSSLESS, "{}: {}", m.name, m.error);
    }
    assert!(
        row.stats.flops_ratio() < MAX_FLOPS_RATIO,
        "flops ratio {}",
        row.stats.flops_ratio()
    );
    assert!(row.bytes_model < r.bytes_csr);
    // Haar: more terms, less error (64 then 1024 of 1,536).
    let haar: Vec<_> = r
        .rows
        .iter()
        .filter(|m| m.name.starts_with("Haar"))
        .collect();
    assert_eq!(haar.len(), 2);
    assert!(haar[1].error < haar[0].error, "Haar errors do not fall");
    // CPCA at the plan's memory is lossy.
    let cpca = r.rows.last().expect("rows");
    assert!(cpca.name.starts_with("CPCA"), "{}", cpca.name);
    assert!(cpca.error > TOL_LOSSLESS && cpca.error < 1.0);
}

/// The default search (tile seeds across bins) must beat tile seeds within each bin, and
/// those the design note's whole-row seeds, on a real organic mesh, or the default has no
/// reason to be. Elephant (2,775 vertices) at 6×16×16: all are lossless, and W falls in
/// that order.
#[test]
fn tile_seeds_beat_row_seeds_on_a_real_mesh() {
    use prt_allfreq::{
        AllFreqConfig, BiclusterConfig, BiclusterSearch, bake_transfer, bicluster, reconstruct,
        transfer_matrix,
    };
    if std::env::var("PRT_SLOW_TESTS").as_deref() != Ok("1") {
        eprintln!("skipped: set PRT_SLOW_TESTS=1 for the real-mesh bake");
        return;
    }
    let Some((mesh, accel)) = shared_mesh("elephant.off") else {
        return;
    };
    let config = AllFreqConfig {
        face_size: 16,
        ray_offset: mesh.ray_offset(),
        ..AllFreqConfig::default()
    };
    let bake = bake_transfer(
        &prt_bake::Receivers::from_mesh(&mesh),
        &accel,
        &config,
        &prt_bake::no_progress,
    );
    let m = transfer_matrix(&bake);
    let w = |search| {
        let b = bicluster(
            &m,
            &BiclusterConfig {
                search,
                ..BiclusterConfig::default()
            },
        );
        assert_eq!(reconstruct(&b), m, "{search:?} is not lossless");
        b.stats().flops_ratio()
    };
    let (tiles, bin_tiles, rows) = (
        w(BiclusterSearch::Tiles),
        w(BiclusterSearch::BinTiles),
        w(BiclusterSearch::Rows),
    );
    eprintln!("W / 2 nnz(M): tiles {tiles:.4}, bin tiles {bin_tiles:.4}, rows {rows:.4}");
    assert!(
        tiles < bin_tiles,
        "tiles {tiles} not below bin tiles {bin_tiles}"
    );
    assert!(
        bin_tiles < rows,
        "bin tiles {bin_tiles} not below rows {rows}"
    );
}
