//! `prt bench allfreq --mesh M --env E [--transfer T]`: the dissertation's Table 4.1 row
//! (vertices, nnz(M), flops and storage before/after biclustering, bake and biclustering
//! times) and Table 4.2 row (relights per second for a lighting change and a view change),
//! with Algorithm 4 (cache-laid-out [`prt_allfreq::RelightPlan`] and the plain row-major
//! kernel) beside our CSR kernel, `sprs`'s CSR SpMV (both multithreaded), Haar-wavelet
//! non-linear lighting approximation (Ng et al. 2003) and clustered PCA (Sloan et al. 2003)
//! at the biclustered plan's memory, each with its error against the exact `M·L`, in one
//! process.

use std::path::PathBuf;
use std::time::Instant;

use anyhow::{Context, bail};
use glam::{Mat3, Vec3, Vec4};
use prt_allfreq::{BiclusterConfig, CubeBasis, CubeLighting, RelightScratch, Rgb};
use prt_bake::Shard;
use prt_scene::{Material, MaterialKind};

use super::allfreq::{LoadedTransfer, MaterialSpec, parse_material_spec};
use super::common::in_range;

/// Arguments of `prt bench allfreq`.
#[derive(clap::Args)]
pub struct Args {
    /// Triangle mesh.
    #[arg(long)]
    mesh: PathBuf,
    /// Environment map (lat-long EXR/HDR); rotated about +Y for each lighting change.
    #[arg(long)]
    env: PathBuf,
    /// A whole transfer archive of the mesh (`prt allfreq bake`); baked here when absent.
    #[arg(long)]
    transfer: Option<PathBuf>,
    /// Material for the view-change measurement when baking here: `lambert` or `phong:N`.
    #[arg(long, default_value = "phong:15", value_parser = parse_material_spec)]
    material: MaterialSpec,
    /// Distinct lightings (rotations) cycled through (1 to 64).
    #[arg(long, default_value_t = 8, value_parser = in_range(1usize, 64))]
    lightings: usize,
    /// Timed repeats per method; the median is reported (1 to 1000).
    #[arg(long, default_value_t = 9, value_parser = in_range(1usize, 1000))]
    repeats: usize,
    /// Wavelet terms kept by the Haar baseline, comma separated (each 1 to 6N²; empty: skip).
    #[arg(long, default_value = "64,256,1024")]
    haar_terms: String,
    /// Principal vectors per cluster of the CPCA baseline (0 skips it; at most 32).
    #[arg(long, default_value_t = 4, value_parser = in_range(0usize, 32))]
    cpca_pcs: usize,
}

/// Relative RMS `‖x − r‖ / ‖r‖` of row-major rows against the exact f64 rows.
fn rows_error(x: &[Vec4], exact: &[[f64; 3]]) -> f64 {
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
fn to_row_major(x: &[Vec4], n: usize) -> Vec<Vec4> {
    let mut out = vec![Vec4::ZERO; x.len()];
    for j in 0..prt_allfreq::N_LOCAL {
        for p in 0..n {
            out[p * prt_allfreq::N_LOCAL + j] = x[j * n + p];
        }
    }
    out
}

fn median(mut v: Vec<f64>) -> f64 {
    v.sort_by(f64::total_cmp);
    v[v.len() / 2]
}

fn time_it(repeats: usize, mut f: impl FnMut(usize)) -> f64 {
    f(0); // warm-up
    median(
        (0..repeats)
            .map(|i| {
                let t = Instant::now();
                f(i);
                t.elapsed().as_secs_f64()
            })
            .collect(),
    )
}

/// Runs `prt bench allfreq`.
pub fn run(args: &Args) -> anyhow::Result<()> {
    let (mesh, accel) = super::allfreq::load_mesh_bvh(&args.mesh)?;
    let env = super::common::load_environment(&args.env, prt_io::Layout::Auto)
        .context("loading the environment map")?;
    let mut material = Material::default();
    let mut btf_path = match &args.material {
        MaterialSpec::Btf(p) => Some(p.clone()),
        _ => None,
    };
    let (bake, bake_s) = match &args.transfer {
        Some(p) => {
            let t = super::allfreq::read_transfer(p, &mesh)?;
            material = t.material;
            btf_path = btf_path.or(t.btf);
            match t.data {
                LoadedTransfer::Matrix(b) => (b, f64::NAN),
                LoadedTransfer::Biclustered(..) => {
                    bail!("{}: give the uncompressed bake (T, not T.bic)", p.display())
                }
            }
        }
        None => {
            if let MaterialSpec::Phong(n) = args.material {
                material.kind = MaterialKind::Phong {
                    exponent: n,
                    ks: 0.3,
                };
            }
            let t0 = Instant::now();
            let b = super::allfreq::bake_with_progress(
                &mesh,
                &accel,
                prt_allfreq::DEFAULT_FACE_SIZE,
                mesh.ray_offset(),
                Shard::WHOLE,
            );
            (b, t0.elapsed().as_secs_f64())
        }
    };
    let threads = rayon::current_num_threads();
    let t0 = Instant::now();
    let (m, b, report) = super::allfreq::compress_bake(&bake, &BiclusterConfig::default())?;
    let compress_s = t0.elapsed().as_secs_f64();
    println!("{report}");
    let s = b.stats();
    let n_cols = 6 * (m.face_size as usize).pow(2);
    let basis = CubeBasis::new(m.face_size);
    let scales = basis.column_scales();
    let t_rot = Instant::now();
    let lightings: Vec<CubeLighting> = (0..args.lightings)
        .map(|i| {
            let a = std::f32::consts::TAU * i as f32 / args.lightings as f32;
            CubeLighting::from_latlong(&env, m.face_size, Mat3::from_rotation_y(a), 4)
        })
        .collect();
    let rotate_ms = t_rot.elapsed().as_secs_f64() * 1e3 / args.lightings as f64;
    let scaled: Vec<Vec<Vec4>> = lightings.iter().map(|l| l.scaled(&scales)).collect();
    let rgb: Vec<Vec<Rgb>> = lightings
        .iter()
        .map(|l| {
            l.texels
                .iter()
                .map(|t| Rgb(Vec4::new(t[0], t[1], t[2], 0.0)))
                .collect()
        })
        .collect();
    let bounds = mesh.bounding_box().unwrap_or((Vec3::ZERO, Vec3::ONE));
    let eye = prt_render::frame_bounds(bounds, 40.0, 1.0).eye;
    let btf = match &btf_path {
        Some(p) => {
            let btf = super::allfreq::load_btf(p)?;
            let texels = prt_allfreq::vertex_texels(
                &btf,
                &mesh.positions,
                &mesh.normals,
                mesh.uvs.as_deref(),
                8.0,
            );
            Some((btf, texels))
        }
        None => None,
    };
    let material_name = match (&btf_path, &material.kind) {
        (Some(p), _) => format!("BTF {}", p.display()),
        (None, MaterialKind::Phong { exponent, .. }) => format!("Phong n = {exponent}"),
        (None, _) => "Lambert".to_owned(),
    };
    let resp = super::allfreq::material_responses(
        &material,
        btf.as_ref(),
        &bake.frames,
        &mesh.positions,
        eye,
    )?;
    let csr = prt_allfreq::CsrBaseline::new(&m, &scales);
    let t_plan0 = Instant::now();
    let plan = prt_allfreq::RelightPlan::new(&b)
        .context("the decomposition is not bin-contiguous (not from prt allfreq compress)")?;
    let plan_s = t_plan0.elapsed().as_secs_f64();
    let n = args.lightings;
    let nv = m.n_vertices;
    let exact = prt_allfreq::relight_reference(&m, &scaled[0]);
    let mut rows = Vec::new();
    let mut scratch = RelightScratch::default();
    let mut sink = 0.0f32;
    // (name, storage bytes, lighting-change seconds, error vs exact M·L)
    let mut table: Vec<(String, usize, f64, f64)> = Vec::new();
    let bytes_csr = s.bytes_csr(m.n_rows());
    let t_plan = time_it(args.repeats, |i| {
        plan.relight(&scaled[i % n], &mut scratch, &mut rows);
        sink += prt_allfreq::shade_bin_major(&rows, nv, &resp)[0][0];
    });
    plan.relight(&scaled[0], &mut scratch, &mut rows);
    let plan_rows = to_row_major(&rows, nv);
    table.push((
        "biclustered, Algorithm 4 (bin-major plan)".into(),
        plan.bytes(),
        t_plan,
        rows_error(&plan_rows, &exact),
    ));
    let t_bic = time_it(args.repeats, |i| {
        prt_allfreq::relight_biclustered(&b, &scaled[i % n], &mut scratch, &mut rows);
        sink += prt_allfreq::shade(&rows, &resp)[0][0];
    });
    prt_allfreq::relight_biclustered(&b, &scaled[0], &mut scratch, &mut rows);
    if rows != plan_rows {
        bail!("internal error: the bin-major plan differs from Algorithm 4 row by row");
    }
    table.push((
        "biclustered, Algorithm 4 (row-major)".into(),
        s.bytes(m.n_rows(), n_cols),
        t_bic,
        rows_error(&rows, &exact),
    ));
    let t_own = time_it(args.repeats, |i| {
        prt_allfreq::relight_matrix(&m, &scaled[i % n], &mut rows);
        sink += prt_allfreq::shade(&rows, &resp)[0][0];
    });
    prt_allfreq::relight_matrix(&m, &scaled[0], &mut rows);
    table.push((
        "CSR, our kernel (u16 col + u8 level)".into(),
        3 * m.nnz() + 8 * (m.n_rows() + 1),
        t_own,
        rows_error(&rows, &exact),
    ));
    let mut sp = Vec::new();
    let t_sprs = time_it(args.repeats, |i| {
        csr.relight(&rgb[i % n], &mut sp);
        let rows: Vec<Vec4> = sp.iter().map(|r| r.0).collect();
        sink += prt_allfreq::shade(&rows, &resp)[0][0];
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
    let haar_terms: Vec<usize> = args
        .haar_terms
        .split(',')
        .filter(|t| !t.trim().is_empty())
        .map(|t| {
            t.trim()
                .parse::<usize>()
                .ok()
                .filter(|&k| (1..=n_cols).contains(&k))
                .with_context(|| format!("--haar-terms: {t:?} is not a count in 1..={n_cols}"))
        })
        .collect::<anyhow::Result<_>>()?;
    let mut haar_s = f64::NAN;
    if !haar_terms.is_empty() {
        let t0 = Instant::now();
        let haar = prt_allfreq::HaarTransfer::new(&m)
            .context("the Haar baseline needs a power-of-two cube face")?;
        haar_s = t0.elapsed().as_secs_f64();
        for &k in &haar_terms {
            let t = time_it(args.repeats, |i| {
                haar.relight(&scaled[i % n], k, &mut rows);
                sink += prt_allfreq::shade(&rows, &resp)[0][0];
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
    if args.cpca_pcs > 0 {
        let t0 = Instant::now();
        let target = plan.bytes();
        let first = prt_allfreq::CpcaConfig {
            clusters_per_bin: 16,
            n_pc: args.cpca_pcs,
            ..prt_allfreq::CpcaConfig::default()
        };
        let c1 = prt_allfreq::Cpca::new(&m, &first);
        // Per-row weights are fixed; the bases scale with the cluster count.
        let row_bytes = 4 * (1 + args.cpca_pcs) * m.n_rows();
        let basis1 = c1.bytes().saturating_sub(row_bytes).max(1);
        let want = target.saturating_sub(row_bytes).max(1);
        let per_bin = ((16.0 * want as f64 / basis1 as f64).round() as usize).clamp(1, nv.max(1));
        let cpca = prt_allfreq::Cpca::new(
            &m,
            &prt_allfreq::CpcaConfig {
                clusters_per_bin: per_bin,
                ..first
            },
        );
        cpca_s = t0.elapsed().as_secs_f64();
        let t = time_it(args.repeats, |i| {
            cpca.relight(&scaled[i % n], &mut rows);
            sink += prt_allfreq::shade(&rows, &resp)[0][0];
        });
        cpca.relight(&scaled[0], &mut rows);
        table.push((
            format!(
                "CPCA, {} clusters ({per_bin} per bin) x {} PCs",
                cpca.n_clusters(),
                args.cpca_pcs
            ),
            cpca.bytes(),
            t,
            rows_error(&rows, &exact),
        ));
    }
    // View change: new responses for a moved eye, then the 64-D dot products only.
    plan.relight(&scaled[0], &mut scratch, &mut rows);
    let t_view = time_it(args.repeats, |i| {
        let a = 0.2 * i as f32;
        let e = Mat3::from_rotation_y(a) * eye;
        let r = super::allfreq::material_responses(
            &material,
            btf.as_ref(),
            &bake.frames,
            &mesh.positions,
            e,
        )
        .unwrap_or_else(|_| prt_allfreq::Responses::Shared(Box::new([Vec3::ZERO; 64])));
        sink += prt_allfreq::shade_bin_major(&rows, nv, &r)[0][0];
    });
    let t_view_dot = time_it(args.repeats, |_| {
        sink += prt_allfreq::shade_bin_major(&rows, nv, &resp)[0][0];
    });
    std::hint::black_box(sink);
    println!();
    println!(
        "Table 4.1 row ({} threads{}):",
        threads,
        if args.transfer.is_some() {
            ", bake from file"
        } else {
            ""
        }
    );
    println!(
        "| vertices | nnz(M) | flops before | flops after | ratio | storage before | storage after (model / plan) | ratio (model / plan) | bake | matrix + biclustering |"
    );
    println!("|---|---|---|---|---|---|---|---|---|---|");
    println!(
        "| {} | {:.2}M | {:.2}M | {:.2}M | {:.1} % | {:.1} MB | {:.1} / {:.1} MB | {:.1} / {:.1} % | {:.1} s | {:.1} s |",
        m.n_vertices,
        m.nnz() as f64 / 1e6,
        s.flops_csr as f64 / 1e6,
        s.flops as f64 / 1e6,
        100.0 * s.flops_ratio(),
        bytes_csr as f64 / 1e6,
        s.bytes(m.n_rows(), n_cols) as f64 / 1e6,
        plan.bytes() as f64 / 1e6,
        100.0 * s.bytes(m.n_rows(), n_cols) as f64 / bytes_csr as f64,
        100.0 * plan.bytes() as f64 / bytes_csr as f64,
        bake_s,
        compress_s,
    );
    println!(
        "biclusters {}, mean r {:.1}, mean l {:.1}, nnz(D) {:.1} % of nnz(M); plan built in {:.2} s; Haar matrix built in {:.1} s; CPCA built in {:.1} s",
        s.n_clusters,
        s.sum_rows as f64 / s.n_clusters.max(1) as f64,
        s.sum_cols as f64 / s.n_clusters.max(1) as f64,
        100.0 * s.nnz_residual as f64 / m.nnz().max(1) as f64,
        plan_s,
        haar_s,
        cpca_s
    );
    println!();
    println!(
        "Table 4.2 row (median of {}, relight + 64-D shading of every vertex; material {}; storage vs CSR as the dissertation counts it, u16 column + f32 value = {:.1} MB):",
        args.repeats,
        material_name,
        bytes_csr as f64 / 1e6
    );
    println!(
        "| method | storage MB | vs CSR | lighting change ms | per s | speed vs sprs CSR | error vs exact M·L |"
    );
    println!("|---|---|---|---|---|---|---|");
    for (name, bytes, t, err) in &table {
        println!(
            "| {name} | {:.1} | {:.1} % | {:.2} | {:.1} | {:.2}x | {:.2e} |",
            *bytes as f64 / 1e6,
            100.0 * *bytes as f64 / bytes_csr as f64,
            t * 1e3,
            1.0 / t,
            t_sprs / t,
            err
        );
    }
    println!(
        "view change: {:.2} ms ({:.1}/s) with new responses (BTF lookup, or Phong 2x2 per bin), {:.2} ms ({:.1}/s) for the 64-D dot products alone",
        t_view * 1e3,
        1.0 / t_view,
        t_view_dot * 1e3,
        1.0 / t_view_dot
    );
    println!(
        "lighting rotation (cube resampling, 4x4 per texel): {rotate_ms:.1} ms per lighting, not included above"
    );
    Ok(())
}
