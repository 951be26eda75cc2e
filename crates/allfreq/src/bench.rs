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
    /// Methods in order (the plan first, `sprs` fourth).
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
    let csr = crate::CsrBaseline::new(m, scales);
    let t_plan0 = Instant::now();
    let plan = crate::RelightPlan::new(b)
        .ok_or("the decomposition is not bin-contiguous (not from prt allfreq compress)")?;
    let plan_s = t_plan0.elapsed().as_secs_f64();
    let n = scaled.len();
    let s = b.stats();
    let n_cols = 6 * (m.face_size as usize).pow(2);
    let nv = m.n_vertices;
    let exact = crate::relight_reference(m, &scaled[0]);
    let mut rows = Vec::new();
    let mut scratch = RelightScratch::default();
    let mut sink = 0.0f32;
    // (name, storage bytes, lighting-change seconds, error vs exact M·L)
    let mut table: Vec<(String, usize, f64, f64)> = Vec::new();
    let bytes_csr = s.bytes_csr(m.n_rows());
    let t_plan = time_it(config.repeats, |i| {
        plan.relight(&scaled[i % n], &mut scratch, &mut rows);
        sink += crate::shade_bin_major(&rows, nv, resp)[0][0];
    });
    plan.relight(&scaled[0], &mut scratch, &mut rows);
    let plan_rows = to_row_major(&rows, nv);
    table.push((
        "biclustered, Algorithm 4 (bin-major plan)".into(),
        plan.bytes(),
        t_plan,
        rows_error(&plan_rows, &exact),
    ));
    let t_bic = time_it(config.repeats, |i| {
        crate::relight_biclustered(b, &scaled[i % n], &mut scratch, &mut rows);
        sink += crate::shade(&rows, resp)[0][0];
    });
    crate::relight_biclustered(b, &scaled[0], &mut scratch, &mut rows);
    if rows != plan_rows {
        return Err(
            "internal error: the bin-major plan differs from Algorithm 4 row by row".into(),
        );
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
        let c1 = crate::Cpca::new(m, &first);
        // Per-row weights are fixed; the bases scale with the cluster count.
        let row_bytes = 4 * (1 + config.cpca_pcs) * m.n_rows();
        let basis1 = c1.bytes().saturating_sub(row_bytes).max(1);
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
    plan.relight(&scaled[0], &mut scratch, &mut rows);
    let t_view = time_it(config.repeats, |i| {
        let r = view_responses(i);
        sink += crate::shade_bin_major(&rows, nv, &r)[0][0];
    });
    let t_view_dot = time_it(config.repeats, |_| {
        sink += crate::shade_bin_major(&rows, nv, resp)[0][0];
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
