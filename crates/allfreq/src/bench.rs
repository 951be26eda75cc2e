//! The measurements of `prt bench allfreq` (Table 4.2 of the dissertation and the
//! baselines of issue 12), as a library function so that the CLI and the real-mesh table
//! test run the same code: per method the run-time storage, the median time of one
//! lighting change (relight + 64-D shading of every vertex) and the error of its rows
//! against the exact `M·L` (f64); then the view change (new responses + shading only).
//!
//! Methods: Algorithm 4 as [`crate::RelightPlan`] (bin-major, `u16` keys) and as the plain
//! row-major [`crate::relight_biclustered`]; CSR with our kernel and with `sprs`'s SpMV
//! (both parallel over row blocks); Haar-wavelet lighting approximation with the given term
//! counts ([`crate::HaarTransfer`]); clustered PCA ([`crate::Cpca`]) sized to the plan's
//! memory (the cluster count is set from a first 16-per-bin build, proportionally).

use std::time::Instant;

use glam::Vec4;

use crate::{BiclusteredTransfer, RelightScratch, Responses, Rgb, TransferMatrix};

/// Settings of [`bench_relight`].
#[derive(Clone, Debug, PartialEq)]
pub struct BenchConfig {
    /// Timed repeats per method (median reported; one warm-up before).
    pub repeats: usize,
    /// Wavelet terms of the Haar baseline (empty: skipped).
    pub haar_terms: Vec<usize>,
    /// Principal vectors per cluster of the CPCA baseline (0: skipped).
    pub cpca_pcs: usize,
}

impl Default for BenchConfig {
    fn default() -> Self {
        BenchConfig {
            repeats: 9,
            haar_terms: vec![64, 256, 1024],
            cpca_pcs: 4,
        }
    }
}

/// One method of [`BenchReport`].
#[derive(Clone, Debug, PartialEq)]
pub struct BenchRow {
    /// What ran.
    pub name: String,
    /// Bytes it reads per relight (its run-time storage).
    pub bytes: usize,
    /// Median seconds of one lighting change (relight + shading).
    pub lighting_s: f64,
    /// `‖rows − M L‖ / ‖M L‖` (the exact rows in f64).
    pub error: f64,
}

/// What [`bench_relight`] measured.
#[derive(Clone, Debug, PartialEq)]
pub struct BenchReport {
    /// Methods in order: the plan first, row-major Algorithm 4, our CSR, `sprs` fourth,
    /// then the lossless bin-major layouts (when the decomposition has them) and run-length
    /// CSR, then the lossy baselines (names starting `Haar` and `CPCA`).
    pub rows: Vec<BenchRow>,
    /// Median seconds of the `sprs` lighting change (the speed reference).
    pub sprs_s: f64,
    /// CSR bytes as the dissertation counts them (u16 column + f32 value, u32 row offsets).
    pub bytes_csr: usize,
    /// Seconds to build the plan, the Haar matrix and the CPCA (NaN when skipped).
    pub plan_s: f64,
    /// See `plan_s`.
    pub haar_s: f64,
    /// See `plan_s`.
    pub cpca_s: f64,
    /// Median seconds of a view change (new responses + shading).
    pub view_s: f64,
    /// Median seconds of the 64-D dot products alone.
    pub view_dot_s: f64,
}

fn median(mut v: Vec<f64>) -> f64 {
    v.sort_by(f64::total_cmp);
    v[v.len() / 2]
}

fn time_it(repeats: usize, mut f: impl FnMut(usize)) -> f64 {
    f(0);
    median(
        (0..repeats.max(1))
            .map(|i| {
                let t = Instant::now();
                f(i);
                t.elapsed().as_secs_f64()
            })
            .collect(),
    )
}

/// Relative RMS `‖x − r‖ / ‖r‖` of row-major rows against the exact f64 rows.
pub fn rows_error(x: &[Vec4], exact: &[[f64; 3]]) -> f64 {
    let (mut e2, mut r2) = (0.0f64, 0.0f64);
    for (a, b) in x.iter().zip(exact) {
        for c in 0..3 {
            e2 += (f64::from(a[c]) - b[c]).powi(2);
            r2 += b[c] * b[c];
        }
    }
    (e2 / r2.max(f64::MIN_POSITIVE)).sqrt()
}

/// Bin-major rows (`x[j·n + p]`) to row-major.
pub fn to_row_major(x: &[Vec4], n: usize) -> Vec<Vec4> {
    let mut out = vec![Vec4::ZERO; x.len()];
    for j in 0..crate::N_LOCAL {
        for p in 0..n {
            out[p * crate::N_LOCAL + j] = x[j * n + p];
        }
    }
    out
}

/// Runs the measurements (module docs) for `m` and its decomposition `b`, cycling through
/// the lightings `lights` (radiance per texel) with the column constants `scales`; `resp`
/// are the responses of the lighting change, `view_responses(i)` those of the `i`-th moved
/// eye. Errors when the decomposition does not make a plan or the bench finds the plan
/// differing from Algorithm 4.
pub fn bench_relight(
    m: &TransferMatrix,
    b: &BiclusteredTransfer,
    lights: &[Vec<[f32; 3]>],
    scales: &[f32],
    resp: &Responses,
    view_responses: &dyn Fn(usize) -> Responses,
    config: &BenchConfig,
) -> Result<BenchReport, String> {
    bench_relight_with(
        m,
        b,
        lights,
        scales,
        resp,
        view_responses,
        config,
        &|_, _| {},
    )
}

/// [`bench_relight`], telling `phase` each step as it ends (name, seconds).
pub fn bench_relight_with(
    m: &TransferMatrix,
    b: &BiclusteredTransfer,
    lights: &[Vec<[f32; 3]>],
    scales: &[f32],
    resp: &Responses,
    view_responses: &dyn Fn(usize) -> Responses,
    config: &BenchConfig,
    phase: &dyn Fn(&str, f64),
) -> Result<BenchReport, String> {
    let scaled: Vec<Vec<Vec4>> = lights
        .iter()
        .map(|l| {
            l.iter()
                .zip(scales)
                .map(|(t, &c)| Vec4::new(t[0] * c, t[1] * c, t[2] * c, 0.0))
                .collect()
        })
        .collect();
    let rgb: Vec<Vec<Rgb>> = lights
        .iter()
        .map(|l| {
            l.iter()
                .map(|t| Rgb(Vec4::new(t[0], t[1], t[2], 0.0)))
                .collect()
        })
        .collect();
    let t0 = Instant::now();
    let csr = crate::CsrBaseline::new(m, scales);
    phase("sprs matrix", t0.elapsed().as_secs_f64());
    let t_plan0 = Instant::now();
    let plan = crate::SpatialPlan::new(b)
        .ok_or("the decomposition makes no relight plan (cube faces above 52 texels, or a row of more biclusters than a plan's table holds)")?;
    let plan_s = t_plan0.elapsed().as_secs_f64();
    phase("plan", plan_s);
    let n = scaled.len();
    let s = b.stats();
    let n_cols = 6 * (m.face_size as usize).pow(2);
    let nv = m.n_vertices;
    let t0 = Instant::now();
    let exact = crate::relight_reference(m, &scaled[0]);
    phase("exact M L (f64)", t0.elapsed().as_secs_f64());
    let mut rows = Vec::new();
    let mut scratch = RelightScratch::default();
    let mut spatial = crate::SpatialScratch::default();
    let mut sink = 0.0f32;
    // (name, storage bytes, lighting-change seconds, error vs exact M·L)
    let mut table: Vec<(String, usize, f64, f64)> = Vec::new();
    let bytes_csr = s.bytes_csr(m.n_rows());
    let t_plan = time_it(config.repeats, |i| {
        sink += plan.relight_and_shade(&scaled[i % n], &mut spatial, resp)[0][0];
    });
    plan.relight(&scaled[0], &mut spatial, &mut rows);
    let plan_rows = rows.clone();
    table.push((
        format!(
            "biclustered, Algorithm 4 (plan: rows by cube tile, u16 ids; {} groups)",
            plan.n_groups()
        ),
        plan.bytes(),
        t_plan,
        rows_error(&plan_rows, &exact),
    ));
    phase("timing the plan", f64::NAN);
    let t_bic = time_it(config.repeats, |i| {
        crate::relight_biclustered(b, &scaled[i % n], &mut scratch, &mut rows);
        sink += crate::shade(&rows, resp)[0][0];
    });
    crate::relight_biclustered(b, &scaled[0], &mut scratch, &mut rows);
    if rows != plan_rows {
        return Err("internal error: the plan differs from Algorithm 4 row by row".into());
    }
    table.push((
        "biclustered, Algorithm 4 (row-major)".into(),
        s.bytes(m.n_rows(), n_cols),
        t_bic,
        rows_error(&rows, &exact),
    ));
    let t_own = time_it(config.repeats, |i| {
        crate::relight_matrix(m, &scaled[i % n], &mut rows);
        sink += crate::shade(&rows, resp)[0][0];
    });
    crate::relight_matrix(m, &scaled[0], &mut rows);
    table.push((
        "CSR, our kernel (u16 col + u8 level)".into(),
        3 * m.nnz() + 8 * (m.n_rows() + 1),
        t_own,
        rows_error(&rows, &exact),
    ));
    let mut sp = Vec::new();
    let t_sprs = time_it(config.repeats, |i| {
        csr.relight(&rgb[i % n], &mut sp);
        let rows: Vec<Vec4> = sp.iter().map(|r| r.0).collect();
        sink += crate::shade(&rows, resp)[0][0];
    });
    csr.relight(&rgb[0], &mut sp);
    let sp_rows: Vec<Vec4> = sp.iter().map(|r| r.0).collect();
    table.push((
        "CSR, sprs SpMV (u32 col + f32 value)".into(),
        8 * m.nnz() + 4 * (m.n_rows() + 1),
        t_sprs,
        rows_error(&sp_rows, &exact),
    ));
    phase("timing row-major Algorithm 4 and both CSR", f64::NAN);
    let mut prefix = crate::PrefixTable::default();
    // The bin-major layouts, for decompositions whose biclusters stay in one bin
    // (`--search bin-tiles` or `rows`).
    if let Some(bin_plan) = crate::RelightPlan::new(b) {
        let t_bin = time_it(config.repeats, |i| {
            bin_plan.relight(&scaled[i % n], &mut scratch, &mut rows);
            sink += crate::shade_bin_major(&rows, nv, resp)[0][0];
        });
        bin_plan.relight(&scaled[0], &mut scratch, &mut rows);
        let bin_rows = to_row_major(&rows, nv);
        if bin_rows != plan_rows {
            return Err(
                "internal error: the bin-major plan differs from Algorithm 4 row by row".into(),
            );
        }
        table.push((
            "biclustered, Algorithm 4 (bin-major plan)".into(),
            bin_plan.bytes(),
            t_bin,
            rows_error(&bin_rows, &exact),
        ));
    }
    // Run-length column sets with per-lighting prefix sums ([`crate::runs`]): Algorithm 4
    // in the bin-major layout, and the same trick on plain rows (the fair comparison).
    if let Some(run_plan) = crate::RunPlan::new(b) {
        let mut run_scratch = crate::RunScratch::default();
        let t_run_plan = time_it(config.repeats, |i| {
            prefix.build(&scaled[i % n]);
            run_plan.relight(&prefix, &mut run_scratch, &mut rows);
            sink += crate::shade_bin_major(&rows, nv, resp)[0][0];
        });
        prefix.build(&scaled[0]);
        run_plan.relight(&prefix, &mut run_scratch, &mut rows);
        let (cluster_runs, residual_runs) = run_plan.n_runs();
        table.push((
            format!(
                "biclustered, Algorithm 4, run-length ({:.1}M runs for {:.1}M entries)",
                (cluster_runs + residual_runs) as f64 / 1e6,
                (s.sum_cols + s.nnz_residual) as f64 / 1e6
            ),
            run_plan.bytes(),
            t_run_plan,
            rows_error(&to_row_major(&rows, nv), &exact),
        ));
    }
    let t0 = Instant::now();
    let run_csr = crate::RunCsr::new(m).ok_or("the matrix has too many runs")?;
    phase("run-length CSR", t0.elapsed().as_secs_f64());
    let t_run_csr = time_it(config.repeats, |i| {
        prefix.build(&scaled[i % n]);
        run_csr.relight(&prefix, &mut rows);
        sink += crate::shade(&rows, resp)[0][0];
    });
    prefix.build(&scaled[0]);
    run_csr.relight(&prefix, &mut rows);
    table.push((
        format!(
            "CSR, run-length, ours ({:.1}M runs for {:.1}M nnz)",
            run_csr.n_runs() as f64 / 1e6,
            m.nnz() as f64 / 1e6
        ),
        run_csr.bytes(),
        t_run_csr,
        rows_error(&rows, &exact),
    ));
    phase("timing the run-length layouts", f64::NAN);
    // Haar wavelets (Ng et al. 2003).
    let haar_terms: Vec<usize> = config
        .haar_terms
        .iter()
        .copied()
        .filter(|&k| (1..=n_cols).contains(&k))
        .collect();
    let mut haar_s = f64::NAN;
    if !haar_terms.is_empty() {
        let t0 = Instant::now();
        let haar = crate::HaarTransfer::new(m)
            .ok_or("the Haar baseline needs a power-of-two cube face")?;
        haar_s = t0.elapsed().as_secs_f64();
        phase("Haar matrix", haar_s);
        for &k in &haar_terms {
            let t = time_it(config.repeats, |i| {
                haar.relight(&scaled[i % n], k, &mut rows);
                sink += crate::shade(&rows, resp)[0][0];
            });
            haar.relight(&scaled[0], k, &mut rows);
            table.push((
                format!(
                    "Haar wavelets, {k} terms ({:.1} %)",
                    100.0 * k as f64 / n_cols as f64
                ),
                haar.bytes(),
                t,
                rows_error(&rows, &exact),
            ));
        }
    }
    // Clustered PCA at the plan's memory.
    let mut cpca_s = f64::NAN;
    if config.cpca_pcs > 0 {
        let t0 = Instant::now();
        let target = plan.bytes();
        let first = crate::CpcaConfig {
            clusters_per_bin: 16,
            n_pc: config.cpca_pcs,
            ..crate::CpcaConfig::default()
        };
        // Supports only (no principal vectors): per-row weights are fixed, the bases
        // scale with the cluster count, each support entry holding a u16 column and
        // 1 + n_pc f32 values.
        let c1 = crate::Cpca::new(m, &crate::CpcaConfig { n_pc: 0, ..first });
        let row_bytes = 4 * (1 + config.cpca_pcs) * m.n_rows();
        let basis1 = (c1.support_total() * (2 + 4 * (1 + config.cpca_pcs))).max(1);
        let want = target.saturating_sub(row_bytes).max(1);
        let per_bin = ((16.0 * want as f64 / basis1 as f64).round() as usize).clamp(1, nv.max(1));
        let cpca = crate::Cpca::new(
            m,
            &crate::CpcaConfig {
                clusters_per_bin: per_bin,
                ..first
            },
        );
        cpca_s = t0.elapsed().as_secs_f64();
        phase("CPCA", cpca_s);
        let t = time_it(config.repeats, |i| {
            cpca.relight(&scaled[i % n], &mut rows);
            sink += crate::shade(&rows, resp)[0][0];
        });
        cpca.relight(&scaled[0], &mut rows);
        table.push((
            format!(
                "CPCA, {} clusters ({per_bin} per bin) x {} PCs",
                cpca.n_clusters(),
                config.cpca_pcs
            ),
            cpca.bytes(),
            t,
            rows_error(&rows, &exact),
        ));
    }
    // View change: new responses for a moved eye, then the 64-D dot products only.
    plan.relight_stored(&scaled[0], &mut spatial);
    let t_view = time_it(config.repeats, |i| {
        let r = view_responses(i);
        sink += plan.shade(&spatial, &r)[0][0];
    });
    let t_view_dot = time_it(config.repeats, |_| {
        sink += plan.shade(&spatial, resp)[0][0];
    });
    std::hint::black_box(sink);
    Ok(BenchReport {
        rows: table
            .into_iter()
            .map(|(name, bytes, lighting_s, error)| BenchRow {
                name,
                bytes,
                lighting_s,
                error,
            })
            .collect(),
        sprs_s: t_sprs,
        bytes_csr,
        plan_s,
        haar_s,
        cpca_s,
        view_s: t_view,
        view_dot_s: t_view_dot,
    })
}

/// The material of one table case.
#[derive(Clone, Debug)]
pub enum TableMaterial {
    /// Lambertian (view-independent: a view change costs nothing but the dot products).
    Lambert,
    /// Modified Phong with this exponent (`ks = 0.3`).
    Phong(f32),
    /// A BTF with its texel per vertex ([`crate::vertex_texels`]) and a label.
    Btf(Box<prt_biscale::btf::Btf>, Vec<u32>, String),
}

impl TableMaterial {
    /// A short name for tables.
    pub fn label(&self) -> String {
        match self {
            TableMaterial::Lambert => "Lambert".into(),
            TableMaterial::Phong(n) => format!("Phong n = {n}"),
            TableMaterial::Btf(_, _, l) => l.clone(),
        }
    }
}

/// One row of the dissertation's Tables 4.1 and 4.2 ([`table_case`]).
pub struct TableCase<'a> {
    /// The mesh (vertex normals used as receivers).
    pub mesh: &'a prt_scene::TriangleMesh,
    /// Its occluder (the whole mesh).
    pub occluder: &'a dyn prt_accel::Occluder,
    /// The environment; rotated about +Y for the lighting changes.
    pub env: &'a prt_scene::EnvironmentMap,
    /// The material.
    pub material: TableMaterial,
    /// Cube-map edge N.
    pub face_size: u32,
    /// Distinct lightings cycled through.
    pub lightings: usize,
    /// The seeds of Algorithm 3.
    pub search: crate::BiclusterSearch,
    /// What [`bench_relight`] runs.
    pub bench: BenchConfig,
}

/// Everything one table row reports; times in seconds.
#[derive(Clone, Debug)]
pub struct TableRow {
    /// Vertices.
    pub vertices: usize,
    /// nnz(M).
    pub nnz: usize,
    /// The cost model of the decomposition.
    pub stats: crate::BiclusterStats,
    /// Storage of `Σ B_i + D` as the cost model counts it.
    pub bytes_model: usize,
    /// Bytes of `M` as this crate holds it (u16 column + u8 level + u64 row offsets).
    pub bytes_matrix: usize,
    /// Ray casting (the bake).
    pub bake_s: f64,
    /// Assembling `M` from the bits.
    pub matrix_s: f64,
    /// Algorithm 3.
    pub bicluster_s: f64,
    /// Checking `Σ B_i + D = M` entry by entry.
    pub check_s: f64,
    /// Material responses at the table's eye.
    pub responses_s: f64,
    /// What [`bench_relight`] measured.
    pub report: BenchReport,
}

/// Runs one case: bake, `M`, Algorithm 3 (checked lossless, an error otherwise), the plan
/// and the baselines (through [`bench_relight`]). `phase` is told each step as it ends
/// (name, seconds), so a caller can print progress.
pub fn table_case(case: &TableCase<'_>, phase: &dyn Fn(&str, f64)) -> Result<TableRow, String> {
    use glam::{Mat3, Vec3};
    let mesh = case.mesh;
    let t = Instant::now();
    let config = crate::AllFreqConfig {
        face_size: case.face_size,
        ray_offset: mesh.ray_offset(),
        shard: prt_bake::Shard::WHOLE,
    };
    let bake = crate::bake_transfer(
        &prt_bake::Receivers::from_mesh(mesh),
        case.occluder,
        &config,
        &|_, _| {},
    );
    let bake_s = t.elapsed().as_secs_f64();
    phase("bake", bake_s);
    let t = Instant::now();
    let m = crate::transfer_matrix(&bake);
    let matrix_s = t.elapsed().as_secs_f64();
    phase("matrix", matrix_s);
    let t = Instant::now();
    let b = crate::bicluster(
        &m,
        &crate::BiclusterConfig {
            search: case.search,
            ..crate::BiclusterConfig::default()
        },
    );
    let bicluster_s = t.elapsed().as_secs_f64();
    phase("biclustering", bicluster_s);
    let t = Instant::now();
    if crate::reconstruct(&b) != m {
        return Err("internal error: the biclustering is not lossless".into());
    }
    let check_s = t.elapsed().as_secs_f64();
    phase("lossless check", check_s);
    let s = b.stats();
    let n_cols = 6 * (case.face_size as usize).pow(2);
    let scales = crate::CubeBasis::new(case.face_size).column_scales();
    let n_light = case.lightings.max(1);
    let lights: Vec<Vec<[f32; 3]>> = (0..n_light)
        .map(|i| {
            let a = std::f32::consts::TAU * i as f32 / n_light as f32;
            crate::CubeLighting::from_latlong(case.env, case.face_size, Mat3::from_rotation_y(a), 2)
                .texels
        })
        .collect();
    let bounds = mesh.bounding_box().unwrap_or((Vec3::ZERO, Vec3::ONE));
    let eye = prt_render::frame_bounds(bounds, 40.0, 1.0).eye;
    let centre = 0.5 * (bounds.0 + bounds.1);
    let resp_at = |e: Vec3| -> Result<Responses, String> {
        Ok(match &case.material {
            TableMaterial::Lambert => crate::responses(
                &prt_scene::Material::default(),
                &bake.frames,
                &mesh.positions,
                None,
                8,
            ),
            TableMaterial::Phong(n) => crate::responses(
                &prt_scene::Material {
                    kind: prt_scene::MaterialKind::Phong {
                        exponent: *n,
                        ks: 0.3,
                    },
                    ..prt_scene::Material::default()
                },
                &bake.frames,
                &mesh.positions,
                Some(e),
                2,
            ),
            TableMaterial::Btf(btf, texels, _) => {
                crate::btf_responses(btf, &bake.frames, &mesh.positions, texels, e)?
            }
        })
    };
    let t = Instant::now();
    let resp = resp_at(eye)?;
    let responses_s = t.elapsed().as_secs_f64();
    // A moved eye per view change: orbits the box centre about +Y.
    let view = |i: usize| {
        let e = centre + Mat3::from_rotation_y(0.2 * (i + 1) as f32) * (eye - centre);
        resp_at(e).unwrap_or_else(|_| Responses::Shared(Box::new([Vec3::ZERO; crate::N_LOCAL])))
    };
    let t = Instant::now();
    let report = bench_relight_with(&m, &b, &lights, &scales, &resp, &view, &case.bench, phase)?;
    phase(
        "baselines and relighting benchmark",
        t.elapsed().as_secs_f64(),
    );
    Ok(TableRow {
        vertices: m.n_vertices,
        nnz: m.nnz(),
        stats: s,
        bytes_model: s.bytes(m.n_rows(), n_cols),
        bytes_matrix: 3 * m.nnz() + 8 * (m.n_rows() + 1),
        bake_s,
        matrix_s,
        bicluster_s,
        check_s,
        responses_s,
        report,
    })
}
