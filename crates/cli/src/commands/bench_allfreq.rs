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
use glam::{Mat3, Vec3};
use prt_allfreq::{BiclusterConfig, CubeBasis, CubeLighting};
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

/// Parses `--haar-terms` (each in 1..=n_cols).
fn parse_terms(s: &str, n_cols: usize) -> anyhow::Result<Vec<usize>> {
    s.split(',')
        .filter(|t| !t.trim().is_empty())
        .map(|t| {
            t.trim()
                .parse::<usize>()
                .ok()
                .filter(|&k| (1..=n_cols).contains(&k))
                .with_context(|| format!("--haar-terms: {t:?} is not a count in 1..={n_cols}"))
        })
        .collect()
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
    let bcfg = prt_allfreq::bench::BenchConfig {
        repeats: args.repeats,
        haar_terms: parse_terms(&args.haar_terms, n_cols)?,
        cpca_pcs: args.cpca_pcs,
    };
    let lights: Vec<Vec<[f32; 3]>> = lightings.iter().map(|l| l.texels.clone()).collect();
    let view = |i: usize| {
        let e = Mat3::from_rotation_y(0.2 * i as f32) * eye;
        super::allfreq::material_responses(
            &material,
            btf.as_ref(),
            &bake.frames,
            &mesh.positions,
            e,
        )
        .unwrap_or_else(|_| prt_allfreq::Responses::Shared(Box::new([Vec3::ZERO; 64])))
    };
    let r = prt_allfreq::bench::bench_relight(&m, &b, &lights, &scales, &resp, &view, &bcfg)
        .map_err(|e| anyhow::anyhow!("{e}"))?;
    let plan_bytes = r.rows[0].bytes;
    let bytes_csr = r.bytes_csr;
    let (plan_s, haar_s, cpca_s) = (r.plan_s, r.haar_s, r.cpca_s);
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
        plan_bytes as f64 / 1e6,
        100.0 * s.bytes(m.n_rows(), n_cols) as f64 / bytes_csr as f64,
        100.0 * plan_bytes as f64 / bytes_csr as f64,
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
    for row in &r.rows {
        println!(
            "| {} | {:.1} | {:.1} % | {:.2} | {:.1} | {:.2}x | {:.2e} |",
            row.name,
            row.bytes as f64 / 1e6,
            100.0 * row.bytes as f64 / bytes_csr as f64,
            row.lighting_s * 1e3,
            1.0 / row.lighting_s,
            r.sprs_s / row.lighting_s,
            row.error
        );
    }
    println!(
        "view change: {:.2} ms ({:.1}/s) with new responses (BTF lookup, or Phong 2x2 per bin), {:.2} ms ({:.1}/s) for the 64-D dot products alone",
        r.view_s * 1e3,
        1.0 / r.view_s,
        r.view_dot_s * 1e3,
        1.0 / r.view_dot_s
    );
    println!(
        "lighting rotation (cube resampling, 4x4 per texel): {rotate_ms:.1} ms per lighting, not included above"
    );
    Ok(())
}
