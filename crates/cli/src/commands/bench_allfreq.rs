//! `prt bench allfreq --mesh M --env E [--transfer T|T.bic]`: the dissertation's Table 4.1 row
//! (vertices, nnz(M), flops and storage before/after biclustering, bake and biclustering
//! times) and Table 4.2 row (relights per second for a lighting change and a view change),
//! with Algorithm 4 (cache-laid-out [`prt_allfreq::RelightPlan`] and the plain row-major
//! kernel, and with run-length column sets, [`prt_allfreq::RunPlan`]) beside our CSR kernel,
//! our run-length CSR ([`prt_allfreq::RunCsr`]), `sprs`'s CSR SpMV (all multithreaded), Haar-wavelet
//! non-linear lighting approximation (Ng et al. 2003) and clustered PCA (Sloan et al. 2003)
//! at the biclustered plan's memory, each with its error against the exact `M·L`, in one
//! process.
//!
//! `prt bench allfreq --tables`: both tables for several meshes × materials (default: the
//! elephant with Lambert, the fandisk with Phong n = 15, the armadillo with a synthesised
//! weave BTF, all from `$PRT_SHARED_DATA`), each row printed (and the markdown / CSV files
//! rewritten) as soon as its case is done, with the time of every phase on stderr.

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
    /// Triangle mesh (one case; not with --tables).
    #[arg(long, required_unless_present = "tables", conflicts_with = "tables")]
    mesh: Option<PathBuf>,
    /// Environment map (lat-long EXR/HDR); rotated about +Y for each lighting change
    /// (with --tables default `DATA/env/polyhaven-1024/city.exr`).
    #[arg(long, required_unless_present = "tables")]
    env: Option<PathBuf>,
    /// Run Tables 4.1 and 4.2 over the --case list (bake, biclustering and all the
    /// baselines per case) instead of one mesh.
    #[arg(long)]
    tables: bool,
    /// A case of --tables: `MESH:MATERIAL`, MESH a file (or a name under DATA/meshes),
    /// MATERIAL `lambert`, `phong:N` or `btf-weave` (a weave BTF synthesised here,
    /// Ashikhmin–Shirley micro BRDF, 16x16 texels); repeat for several
    /// [default: elephant.off:lambert fandisk.off:phong:15 armadillo.off:btf-weave].
    #[arg(long = "case", requires = "tables")]
    cases: Vec<String>,
    /// Shared data folder of --tables [default: $PRT_SHARED_DATA, else ../shared/data].
    #[arg(long, requires = "tables")]
    data: Option<PathBuf>,
    /// Cube-map edge N of the --tables bakes (6N² directions; 2 to 64, the dissertation's 32).
    #[arg(long, default_value_t = 32, value_parser = in_range(2u32, 64), requires = "tables")]
    face_size: u32,
    /// Output prefix of --tables: PREFIX.md and PREFIX.csv, rewritten after every case.
    #[arg(long, default_value = "allfreq-tables", requires = "tables")]
    out: PathBuf,
    /// A whole transfer archive of the mesh: the bake (`prt allfreq bake`, biclustered here)
    /// or its decomposition (`prt allfreq compress`, which skips Algorithm 3); baked here when absent.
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
    /// Seeds of Algorithm 3 for the bakes biclustered here (as `prt allfreq compress
    /// --search`): `bin-tiles` or `rows` add the bin-major relight layouts to Table 4.2.
    #[arg(long, value_enum, default_value_t = super::allfreq::Search::Tiles)]
    search: super::allfreq::Search,
    /// Also time a lighting change on the GPU (`prt_gpu::GpuAllFreq`: Algorithm 4 and the
    /// shading as compute passes, the radiance read back), beside the CPU plan (one mesh).
    #[arg(long, conflicts_with = "tables")]
    gpu: bool,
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
    if args.tables {
        return run_tables(args);
    }
    let (Some(mesh_path), Some(env_path)) = (&args.mesh, &args.env) else {
        bail!("--mesh and --env are needed without --tables");
    };
    let (mesh, accel) = super::allfreq::load_mesh_bvh(mesh_path)?;
    let env = super::common::load_environment(env_path, prt_io::Layout::Auto)
        .context("loading the environment map")?;
    let mut material = Material::default();
    let mut btf_path = match &args.material {
        MaterialSpec::Btf(p) => Some(p.clone()),
        _ => None,
    };
    // The bake (then compressed here), or a decomposition read from a `.bic` archive (then
    // `M = Σ B_i + D` is rebuilt from it, which skips the slow Algorithm 3).
    let (loaded, bake_s) = match &args.transfer {
        Some(p) => {
            let t = super::allfreq::read_transfer(p, &mesh)?;
            material = t.material;
            btf_path = btf_path.or(t.btf);
            (t.data, f64::NAN)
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
            (LoadedTransfer::Matrix(b), t0.elapsed().as_secs_f64())
        }
    };
    let threads = rayon::current_num_threads();
    let t0 = Instant::now();
    let (m, b, frames) = match loaded {
        LoadedTransfer::Matrix(bake) => {
            let config = BiclusterConfig {
                search: args.search.into(),
                ..BiclusterConfig::default()
            };
            let (m, b, report) = super::allfreq::compress_bake(&bake, &config)?;
            println!("{report}");
            (m, b, bake.frames)
        }
        LoadedTransfer::Biclustered(b, frames) => {
            let m = prt_allfreq::reconstruct(&b);
            println!(
                "decomposition read from the archive; M = sum B_i + D rebuilt from it in {:.2} s",
                t0.elapsed().as_secs_f64()
            );
            (m, *b, frames)
        }
    };
    let compress_s = t0.elapsed().as_secs_f64();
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
    let resp =
        super::allfreq::material_responses(&material, btf.as_ref(), &frames, &mesh.positions, eye)?;
    let bcfg = prt_allfreq::bench::BenchConfig {
        repeats: args.repeats,
        haar_terms: parse_terms(&args.haar_terms, n_cols)?,
        cpca_pcs: args.cpca_pcs,
    };
    let lights: Vec<Vec<[f32; 3]>> = lightings.iter().map(|l| l.texels.clone()).collect();
    let view = |i: usize| {
        let e = Mat3::from_rotation_y(0.2 * i as f32) * eye;
        super::allfreq::material_responses(&material, btf.as_ref(), &frames, &mesh.positions, e)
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
            ", read from file (a decomposition read from a .bic: its time is the rebuild of M)"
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
    if args.gpu {
        bench_gpu(
            &b,
            &lightings,
            &scales,
            &resp,
            args.repeats,
            r.rows[0].lighting_s,
        )?;
    }
    Ok(())
}

/// The `--gpu` row: a lighting change on the GPU (upload of the key table, three passes,
/// read-back), its median time beside the CPU plan's, and its largest difference from the
/// CPU's Algorithm 4 rows shaded on the CPU, relative to the peak radiance.
fn bench_gpu(
    b: &prt_allfreq::BiclusteredTransfer,
    lightings: &[CubeLighting],
    scales: &[f32],
    resp: &prt_allfreq::Responses,
    repeats: usize,
    cpu_plan_s: f64,
) -> anyhow::Result<()> {
    let gpu = prt_gpu::GpuContext::new_headless()?;
    let flat = prt_allfreq::FlatAlgorithm4::new(b)
        .ok_or_else(|| anyhow::anyhow!("the decomposition exceeds u32 indices"))?;
    let mut g = prt_gpu::GpuAllFreq::new(
        &gpu,
        &prt_gpu::AllFreqLists {
            n_vertices: flat.n_vertices,
            n_keys: flat.n_keys,
            cluster_ptr: &flat.cluster_ptr,
            cluster_keys: &flat.cluster_keys,
            row_ptr: &flat.row_ptr,
            row_ids: &flat.row_ids,
        },
    )?;
    g.set_responses(&gpu, &resp.to_rgba())?;
    let scaled: Vec<_> = lightings.iter().map(|l| l.scaled(scales)).collect();
    let keys: Vec<Vec<[f32; 4]>> = scaled
        .iter()
        .map(|s| prt_allfreq::FlatAlgorithm4::key_table(s))
        .collect();
    let mut times = Vec::with_capacity(repeats);
    let first = g.relight_and_shade(&gpu, &keys[0])?;
    for i in 0..repeats {
        let t = Instant::now();
        std::hint::black_box(g.relight_and_shade(&gpu, &keys[(i + 1) % keys.len()])?);
        times.push(t.elapsed().as_secs_f64());
    }
    times.sort_by(f64::total_cmp);
    let gpu_s = times[times.len() / 2];
    let mut cpu_rows = Vec::new();
    prt_allfreq::relight_biclustered(
        b,
        &scaled[0],
        &mut prt_allfreq::RelightScratch::default(),
        &mut cpu_rows,
    );
    let cpu = prt_allfreq::shade(&cpu_rows, resp);
    let peak = cpu
        .iter()
        .flatten()
        .fold(0.0f32, |a, &x| a.max(x.abs()))
        .max(f32::MIN_POSITIVE);
    let worst = first
        .iter()
        .zip(&cpu)
        .flat_map(|(g, c)| (0..3).map(move |k| (g[k] - c[k]).abs()))
        .fold(0.0f32, f32::max);
    println!(
        "GPU ({}): lighting change (key table upload, Algorithm 4, shading, read-back) {:.2} ms ({:.1}/s), {:.2}x the CPU plan; max difference from the CPU {:.1e} of the peak",
        gpu.describe(),
        gpu_s * 1e3,
        1.0 / gpu_s,
        cpu_plan_s / gpu_s,
        worst / peak
    );
    Ok(())
}

/// The default cases of `--tables`.
const DEFAULT_CASES: [&str; 3] = [
    "elephant.off:lambert",
    "fandisk.off:phong:15",
    "armadillo.off:btf-weave",
];

/// One finished `--tables` case.
struct Done {
    mesh: String,
    material: String,
    row: prt_allfreq::bench::TableRow,
    /// Peak resident memory of the process after the case (VmHWM), bytes, when known.
    peak_rss: Option<u64>,
}

/// The process's peak resident set (Linux `VmHWM`), bytes.
fn peak_rss() -> Option<u64> {
    let s = std::fs::read_to_string("/proc/self/status").ok()?;
    let line = s.lines().find(|l| l.starts_with("VmHWM:"))?;
    let kb: u64 = line.split_whitespace().nth(1)?.parse().ok()?;
    Some(kb * 1024)
}

fn mb(x: usize) -> f64 {
    x as f64 / 1e6
}

/// Table 4.1 as markdown rows.
fn table41(done: &[Done], face: u32, threads: usize, search: &str) -> String {
    let mut t = format!(
        "Table 4.1 (6x{face}x{face} cube, {threads} threads, Algorithm 3 seeds `{search}`; storage as the dissertation counts it: CSR 6 bytes per non-zero, u16 column + f32 value):\n\n\
         | mesh | material | vertices | nnz(M) | flops before | flops after | flops ratio | storage before | storage after (model / u16 plan) | storage ratio (model / plan) | bake | matrix + biclustering | lossless check | biclusters (mean r, l), nnz(D) | M in memory | peak RSS |\n\
         |---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|\n"
    );
    for d in done {
        let r = &d.row;
        let s = &r.stats;
        let plan = r.report.rows[0].bytes;
        let csr = r.report.bytes_csr;
        t += &format!(
            "| {} | {} | {} | {:.2}M | {:.2}M | {:.2}M | {:.1} % | {:.1} MB | {:.1} / {:.1} MB | {:.1} / {:.1} % | {:.1} s | {:.1} + {:.1} s | {:.1} s | {} ({:.1}, {:.1}), {:.1} % | {:.0} MB | {} |\n",
            d.mesh,
            d.material,
            r.vertices,
            r.nnz as f64 / 1e6,
            s.flops_csr as f64 / 1e6,
            s.flops as f64 / 1e6,
            100.0 * s.flops_ratio(),
            mb(csr),
            mb(r.bytes_model),
            mb(plan),
            100.0 * r.bytes_model as f64 / csr as f64,
            100.0 * plan as f64 / csr as f64,
            r.bake_s,
            r.matrix_s,
            r.bicluster_s,
            r.check_s,
            s.n_clusters,
            s.sum_rows as f64 / s.n_clusters.max(1) as f64,
            s.sum_cols as f64 / s.n_clusters.max(1) as f64,
            100.0 * s.nnz_residual as f64 / r.nnz.max(1) as f64,
            mb(r.bytes_matrix),
            d.peak_rss
                .map_or("?".to_owned(), |b| format!("{:.0} MB", b as f64 / 1e6)),
        );
    }
    t
}

/// Table 4.2 as markdown rows.
fn table42(done: &[Done], repeats: usize) -> String {
    let mut t = format!(
        "Table 4.2 (median of {repeats}; a lighting change = relight + 64-D shading of every vertex; a view change = new responses + 64-D shading):\n\n\
         | mesh | material | method | storage | vs CSR | lighting change | per s | vs sprs CSR | error vs exact M L |\n\
         |---|---|---|---|---|---|---|---|---|\n"
    );
    for d in done {
        let r = &d.row.report;
        for m in &r.rows {
            t += &format!(
                "| {} | {} | {} | {:.1} MB | {:.1} % | {:.2} ms | {:.1} | {:.2}x | {:.2e} |\n",
                d.mesh,
                d.material,
                m.name,
                mb(m.bytes),
                100.0 * m.bytes as f64 / r.bytes_csr as f64,
                m.lighting_s * 1e3,
                1.0 / m.lighting_s,
                r.sprs_s / m.lighting_s,
                m.error
            );
        }
        t += &format!(
            "| {} | {} | view change (plan rows kept) | | | {:.2} ms | {:.1} | | (dot products alone {:.2} ms) |\n",
            d.mesh,
            d.material,
            r.view_s * 1e3,
            1.0 / r.view_s,
            r.view_dot_s * 1e3
        );
    }
    t
}

/// Every measured figure as CSV, one line per (case, method).
fn csv(done: &[Done]) -> String {
    let mut t = String::from(
        "mesh,material,vertices,nnz,flops_csr,flops_after,bytes_csr,bytes_model,bake_s,matrix_s,bicluster_s,check_s,peak_rss,method,method_bytes,lighting_s,error,view_s,view_dot_s\n",
    );
    for d in done {
        let r = &d.row;
        for m in &r.report.rows {
            t += &format!(
                "{},{},{},{},{},{},{},{},{},{},{},{},{},\"{}\",{},{},{},{},{}\n",
                d.mesh,
                d.material,
                r.vertices,
                r.nnz,
                r.stats.flops_csr,
                r.stats.flops,
                r.report.bytes_csr,
                r.bytes_model,
                r.bake_s,
                r.matrix_s,
                r.bicluster_s,
                r.check_s,
                d.peak_rss.unwrap_or(0),
                m.name,
                m.bytes,
                m.lighting_s,
                m.error,
                r.report.view_s,
                r.report.view_dot_s
            );
        }
    }
    t
}

fn write_text(path: &std::path::Path, text: &str) -> anyhow::Result<()> {
    prt_io::write_atomically(path, |w| {
        use std::io::Write;
        w.write_all(text.as_bytes())
            .map_err(|e| prt_io::IoError::Io {
                path: path.to_path_buf(),
                source: e,
            })
    })
    .with_context(|| format!("writing {}", path.display()))
}

/// A `--case` material.
fn table_material(
    spec: &str,
    mesh: &prt_scene::TriangleMesh,
) -> anyhow::Result<prt_allfreq::bench::TableMaterial> {
    use prt_allfreq::bench::TableMaterial;
    if spec == "btf-weave" {
        let t = Instant::now();
        let btf = prt_biscale::btf::synthesize(&prt_biscale::btf::SynthConfig {
            pattern: prt_biscale::btf::Pattern::Weave,
            brdf: prt_biscale::btf::MicroBrdf::parse("as").map_err(|e| anyhow::anyhow!("{e}"))?,
            res: 16,
            ..prt_biscale::btf::SynthConfig::default()
        });
        prt_allfreq::check_btf(&btf).map_err(|e| anyhow::anyhow!("{e}"))?;
        let texels = prt_allfreq::vertex_texels(
            &btf,
            &mesh.positions,
            &mesh.normals,
            mesh.uvs.as_deref(),
            8.0,
        );
        eprintln!(
            "  weave BTF synthesised in {:.1} s",
            t.elapsed().as_secs_f64()
        );
        return Ok(TableMaterial::Btf(
            Box::new(btf),
            texels,
            "BTF weave/AS 16x16".into(),
        ));
    }
    match parse_material_spec(spec).map_err(|e| anyhow::anyhow!("{e}"))? {
        MaterialSpec::Lambert => Ok(TableMaterial::Lambert),
        MaterialSpec::Phong(n) => Ok(TableMaterial::Phong(n)),
        MaterialSpec::Btf(p) => Ok({
            let btf = super::allfreq::load_btf(&p)?;
            let texels = prt_allfreq::vertex_texels(
                &btf,
                &mesh.positions,
                &mesh.normals,
                mesh.uvs.as_deref(),
                8.0,
            );
            TableMaterial::Btf(Box::new(btf), texels, format!("BTF {}", p.display()))
        }),
    }
}

/// `prt bench allfreq --tables`.
fn run_tables(args: &Args) -> anyhow::Result<()> {
    let search = prt_allfreq::BiclusterSearch::from(args.search).name();
    let data = args
        .data
        .clone()
        .or_else(|| std::env::var_os("PRT_SHARED_DATA").map(PathBuf::from))
        .unwrap_or_else(|| PathBuf::from("../shared/data"));
    let env_path = args
        .env
        .clone()
        .unwrap_or_else(|| data.join("env/polyhaven-1024/city.exr"));
    let env = super::common::load_environment(&env_path, prt_io::Layout::Auto)
        .context("loading the environment map")?;
    let specs: Vec<String> = if args.cases.is_empty() {
        DEFAULT_CASES.iter().map(|s| (*s).to_owned()).collect()
    } else {
        args.cases.clone()
    };
    // Parse every case before the first (long) one runs.
    let mut cases = Vec::new();
    for spec in &specs {
        let (mesh, material) = spec
            .split_once(':')
            .with_context(|| format!("--case {spec:?}: expected MESH:MATERIAL"))?;
        let direct = PathBuf::from(mesh);
        let path = if direct.exists() {
            direct
        } else {
            data.join("meshes").join(mesh)
        };
        if !path.exists() {
            bail!("--case {spec:?}: no mesh {}", path.display());
        }
        if material != "btf-weave" {
            parse_material_spec(material).map_err(|e| anyhow::anyhow!("--case {spec:?}: {e}"))?;
        }
        cases.push((path, material.to_owned()));
    }
    let md = args.out.with_extension("md");
    let csv_path = args.out.with_extension("csv");
    let threads = rayon::current_num_threads();
    let bench = prt_allfreq::bench::BenchConfig {
        repeats: args.repeats,
        haar_terms: parse_terms(&args.haar_terms, 6 * (args.face_size as usize).pow(2))?,
        cpca_pcs: args.cpca_pcs,
    };
    eprintln!(
        "prt bench allfreq --tables: {} cases at 6x{f}x{f}, environment {}, {threads} threads; rows are printed as cases finish and {} / {} rewritten",
        cases.len(),
        env_path.display(),
        md.display(),
        csv_path.display(),
        f = args.face_size,
    );
    let t_all = Instant::now();
    let mut done: Vec<Done> = Vec::new();
    for (path, material) in &cases {
        let t_case = Instant::now();
        let name = path.file_name().map_or_else(
            || path.display().to_string(),
            |n| n.to_string_lossy().into_owned(),
        );
        eprintln!("{name} ({material}):");
        let (mesh, accel) = super::allfreq::load_mesh_bvh(path)?;
        let mat = table_material(material, &mesh)?;
        let label = mat.label();
        let case = prt_allfreq::bench::TableCase {
            mesh: &mesh,
            occluder: &accel,
            env: &env,
            material: mat,
            face_size: args.face_size,
            lightings: args.lightings,
            search: args.search.into(),
            bench: bench.clone(),
        };
        let phase = |what: &str, s: f64| {
            let at = t_case.elapsed().as_secs_f64();
            if s.is_nan() {
                eprintln!("  {what} done (at {at:.1} s)");
            } else {
                eprintln!("  {what}: {s:.2} s (at {at:.1} s)");
            }
        };
        let row = prt_allfreq::bench::table_case(&case, &phase)
            .map_err(|e| anyhow::anyhow!("{name}: {e}"))?;
        done.push(Done {
            mesh: name,
            material: label,
            row,
            peak_rss: peak_rss(),
        });
        let last = std::slice::from_ref(done.last().expect("just pushed"));
        println!("{}", table41(last, args.face_size, threads, search));
        println!("{}", table42(last, args.repeats));
        let text = format!(
            "# prt bench allfreq --tables\n\nEnvironment {}; {} of {} cases done in {:.0} s.\n\n{}\n{}",
            env_path.display(),
            done.len(),
            cases.len(),
            t_all.elapsed().as_secs_f64(),
            table41(&done, args.face_size, threads, search),
            table42(&done, args.repeats)
        );
        write_text(&md, &text)?;
        write_text(&csv_path, &csv(&done))?;
        eprintln!(
            "  case done in {:.1} s (total {:.1} s); wrote {} and {}",
            t_case.elapsed().as_secs_f64(),
            t_all.elapsed().as_secs_f64(),
            md.display(),
            csv_path.display()
        );
    }
    println!("{}", table41(&done, args.face_size, threads, search));
    println!("{}", table42(&done, args.repeats));
    Ok(())
}
