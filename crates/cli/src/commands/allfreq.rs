//! `prt allfreq bake | compress | shade-vertices | render`: all-frequency bi-scale transfer
//! (`prt-allfreq`, dissertation §4.3).
//!
//! - `bake --mesh M [--material lambert|phong:N|FILE.btf] --out T [--shard i/N]`: per-vertex frames
//!   and visibility bits of every 2×2 sub-direction of a 6×32×32 cube map, as a bake archive
//!   of kind `allfreq` (`param.content=matrix`); shards join with `prt merge`.
//! - `compress T --out T.bic`: lossless biclustering; checks Σ B_i + D = M entry for entry and
//!   prints the cost model W against 2 nnz(M), the flop and storage ratios and the time.
//! - `shade-vertices --mesh M --env E --transfer T|T.bic --out F.csv`: per-vertex outgoing
//!   radiance, `index,r,g,b` (as `prt shade-vertices`).
//! - `render --mesh M --env E --transfer T.bic --out img.png`: the relit mesh rasterised.

use std::path::{Path, PathBuf};
use std::time::Instant;

use anyhow::{Context, bail};
use glam::{Mat3, Vec3, Vec4};
use prt_accel::{Backend, Bvh, Geometry};
use prt_allfreq::{
    AllFreqBake, AllFreqConfig, BiclusterConfig, BiclusterSearch, BiclusteredTransfer, CubeBasis,
    CubeLighting, N_LOCAL, RelightScratch, TransferMatrix,
};
use prt_bake::{Receivers, Shard};
use prt_io::{Archive, ArchiveExpect, ArchiveHeader, ArchiveKind, Tensor, TensorData};
use prt_scene::{Material, MaterialKind, TriangleMesh};

use super::common::{finite, in_range, progress_bar};

/// Arguments of `prt allfreq`.
#[derive(clap::Args)]
pub struct Args {
    #[command(subcommand)]
    what: What,
}

#[derive(clap::Subcommand)]
enum What {
    /// Bake per-vertex transfer (visibility of 6·N²·4 sub-directions) as an archive.
    Bake(BakeArgs),
    /// Bicluster a (whole) transfer archive losslessly into T.bic.
    Compress(CompressArgs),
    /// Per-vertex outgoing radiance under an environment map as CSV (index,r,g,b).
    ShadeVertices(ShadeArgs),
    /// Render the relit mesh to an image.
    Render(RenderArgs),
    /// Error of all-frequency relighting and of shadowed SH-PRT against the path tracer
    /// (white Lambertian receiver), as a table.
    Compare(CompareArgs),
}

/// Arguments of `prt allfreq compare`.
#[derive(clap::Args)]
struct CompareArgs {
    /// Triangle mesh.
    #[arg(long)]
    mesh: PathBuf,
    /// Environment map (lat-long EXR/HDR).
    #[arg(long)]
    env: PathBuf,
    /// Samples per vertex of the path-traced reference (16 to 65536).
    #[arg(long, default_value_t = 8192, value_parser = in_range(16u32, 1 << 16))]
    samples: u32,
    /// Ray samples per vertex of the SH-PRT bakes (16 to 65536).
    #[arg(long, default_value_t = 2048, value_parser = in_range(16u32, 1 << 16))]
    sh_samples: u32,
    /// SH band counts of the SH-PRT baselines, comma separated (each 1 to 8).
    #[arg(long, default_value = "4,6")]
    sh_bands: String,
    /// Compare the first 1/K of the vertices only (1 to 1024; the whole mesh still occludes).
    #[arg(long, default_value_t = 1, value_parser = in_range(1u32, 1024))]
    fraction: u32,
    /// Skip the second reference that estimates the reference's own noise.
    #[arg(long)]
    no_noise: bool,
}

/// Arguments of `prt allfreq bake`.
#[derive(clap::Args)]
struct BakeArgs {
    /// Triangle mesh (OBJ, PLY, OFF, glTF) with a normal per vertex.
    #[arg(long)]
    mesh: PathBuf,
    /// Material stored with the bake and used when shading: `lambert`, `phong:N`
    /// (exponent N, 1 to 10000), or a BTF archive `FILE.btf` (`prt btf synth`, 8x8 light
    /// bins; its path is stored, made absolute, and read when shading).
    #[arg(long, default_value = "lambert", value_parser = parse_material_spec)]
    material: MaterialSpec,
    /// Diffuse albedo, 0 to 1.
    #[arg(long, default_value_t = 0.7, value_parser = in_range(0.0f32, 1.0))]
    albedo: f32,
    /// Specular reflectance of `phong:N`, 0 to 1.
    #[arg(long, default_value_t = 0.3, value_parser = in_range(0.0f32, 1.0))]
    ks: f32,
    /// Cube-map edge N (6·N² global directions), 2 to 64; the dissertation uses 32.
    #[arg(long, default_value_t = prt_allfreq::DEFAULT_FACE_SIZE, value_parser = in_range(2u32, prt_allfreq::MAX_FACE_SIZE))]
    face_size: u32,
    /// Ray origin offset along the normal, relative to the bounding-box diagonal
    /// (default: the mesh's rule, 1e-4).
    #[arg(long, value_parser = finite)]
    ray_offset: Option<f32>,
    /// Bake only shard i of N (contiguous vertex ranges; `prt merge` joins them).
    #[arg(long, default_value = "0/1", value_parser = super::bake::parse_shard)]
    shard: Shard,
    /// Output bake archive.
    #[arg(long)]
    out: PathBuf,
}

/// Arguments of `prt allfreq compress`.
#[derive(clap::Args)]
struct CompressArgs {
    /// A whole transfer archive (`prt allfreq bake`, merged if sharded).
    transfer: PathBuf,
    /// Output biclustered archive.
    #[arg(long)]
    out: PathBuf,
    /// Seeds of the greedy search (Algorithm 3): `tiles`, a row's entries in a block of
    /// neighbouring texels, coarse blocks first, rows of all 64 local bins together (W 11-23 %
    /// of 2 nnz(M) on the four meshes measured); `bin-tiles`, the same within each bin
    /// (16-43 %, the layout of the bin-major relight plans); `rows`, whole rows with
    /// candidates from an index, within each bin (the design note's reading, 20-48 %)
    #[arg(long, value_enum, default_value_t = Search::Tiles)]
    search: Search,
    /// With `--search rows`: entries of a seed row probed for candidate rows (1 to 64).
    #[arg(long, default_value_t = 4, value_parser = in_range(1usize, 64))]
    probe_columns: usize,
    /// With `--search rows`: most candidate rows tried per bicluster growth (1 to 65536).
    #[arg(long, default_value_t = 4096, value_parser = in_range(1usize, 1 << 16))]
    max_candidates: usize,
}

/// `--search` of `prt allfreq compress` and `prt bench allfreq`.
#[derive(Clone, Copy, Debug, PartialEq, Eq, clap::ValueEnum)]
pub(crate) enum Search {
    /// Blocks of neighbouring texels, coarse to fine, all bins together.
    Tiles,
    /// Blocks of neighbouring texels within each local bin.
    BinTiles,
    /// Whole rows within each local bin.
    Rows,
}

impl From<Search> for BiclusterSearch {
    fn from(s: Search) -> Self {
        match s {
            Search::Tiles => BiclusterSearch::Tiles,
            Search::BinTiles => BiclusterSearch::BinTiles,
            Search::Rows => BiclusterSearch::Rows,
        }
    }
}

/// Lighting flags shared by shading and rendering.
#[derive(clap::Args)]
struct LightArgs {
    /// Triangle mesh the transfer was baked for.
    #[arg(long)]
    mesh: PathBuf,
    /// Environment map (OpenEXR or Radiance .hdr, lat-long).
    #[arg(long)]
    env: PathBuf,
    /// Transfer: an archive from `prt allfreq bake` (T) or `prt allfreq compress` (T.bic).
    #[arg(long)]
    transfer: PathBuf,
    /// Rotation of the environment about +Y, degrees.
    #[arg(long, default_value_t = 0.0, allow_hyphen_values = true, value_parser = finite)]
    rotate_y_deg: f32,
    /// Bilinear samples per cube texel axis when resampling the map (1 to 16).
    #[arg(long, default_value_t = 8, value_parser = in_range(1u32, 16))]
    env_supersample: u32,
    /// BTF archive to shade with instead of the bake's material (8x8 light bins).
    #[arg(long)]
    btf: Option<PathBuf>,
    /// BTF tiles across the mesh's UV square, or across its bounding box when it has no
    /// UVs (0.01 to 10000).
    #[arg(long, default_value_t = 8.0, value_parser = in_range(0.01f32, 10000.0))]
    btf_tiles: f32,
    /// Eye position `x,y,z` for a view-dependent (Phong) material (default: the default
    /// camera framing the mesh from +Z).
    #[arg(long, allow_hyphen_values = true)]
    eye: Option<String>,
}

/// Arguments of `prt allfreq shade-vertices`.
#[derive(clap::Args)]
struct ShadeArgs {
    #[command(flatten)]
    light: LightArgs,
    /// Output CSV: header `index,r,g,b`, one row per vertex.
    #[arg(long)]
    out: PathBuf,
}

/// Arguments of `prt allfreq render`.
#[derive(clap::Args)]
struct RenderArgs {
    #[command(flatten)]
    light: LightArgs,
    /// Point looked at `x,y,z` (default: the mesh's box centre).
    #[arg(long, allow_hyphen_values = true)]
    target: Option<String>,
    /// Full vertical field of view in degrees (1 to 179).
    #[arg(long, default_value_t = 40.0, value_parser = in_range(1.0f32, 179.0))]
    fov: f32,
    /// Image width in pixels (1 to 8192).
    #[arg(long, default_value_t = 512, value_parser = in_range(1u32, 8192))]
    width: u32,
    /// Image height in pixels (1 to 8192).
    #[arg(long, default_value_t = 512, value_parser = in_range(1u32, 8192))]
    height: u32,
    /// Rasterizer samples per pixel axis (box filter), 1 to 8.
    #[arg(long, default_value_t = 3, value_parser = in_range(1u32, 8))]
    supersample: u32,
    /// Exposure in stops applied before writing (2^ev scale).
    #[arg(long, default_value_t = 0.0, allow_hyphen_values = true, value_parser = finite)]
    exposure: f32,
    /// Output image: .png (8-bit sRGB), .exr or .hdr.
    #[arg(long)]
    out: PathBuf,
}

/// `lambert`, `phong:N` or a BTF file.
#[derive(Clone, Debug, PartialEq)]
pub enum MaterialSpec {
    /// Lambertian.
    Lambert,
    /// Modified Phong with exponent N.
    Phong(f32),
    /// A BTF archive (`prt btf synth`).
    Btf(PathBuf),
}

impl std::fmt::Display for MaterialSpec {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            MaterialSpec::Lambert => write!(f, "lambert"),
            MaterialSpec::Phong(n) => write!(f, "phong:{n}"),
            MaterialSpec::Btf(p) => write!(f, "btf:{}", p.display()),
        }
    }
}

/// Parses `lambert`, `phong:N` (N in 1..=10000), `btf:PATH` or a path ending in `.btf`.
pub fn parse_material_spec(s: &str) -> Result<MaterialSpec, String> {
    match s.trim() {
        "lambert" => Ok(MaterialSpec::Lambert),
        t if t.starts_with("btf:") => Ok(MaterialSpec::Btf(PathBuf::from(&t[4..]))),
        t if t.ends_with(".btf") => Ok(MaterialSpec::Btf(PathBuf::from(t))),
        t => {
            let n = t
                .strip_prefix("phong:")
                .and_then(|n| n.parse::<f32>().ok())
                .filter(|n| (1.0..=10000.0).contains(n))
                .ok_or_else(|| {
                    format!(
                        "material {s:?}: expected lambert, phong:N with N in 1..=10000, or FILE.btf"
                    )
                })?;
            Ok(MaterialSpec::Phong(n))
        }
    }
}

/// Runs `prt allfreq ...`.
pub fn run(args: &Args) -> anyhow::Result<()> {
    match &args.what {
        What::Bake(a) => bake(a),
        What::Compress(a) => compress(a),
        What::ShadeVertices(a) => shade_vertices(a),
        What::Render(a) => render(a),
        What::Compare(a) => compare(a),
    }
}

fn compare(args: &CompareArgs) -> anyhow::Result<()> {
    let sh_bands: Vec<usize> = args
        .sh_bands
        .split(',')
        .filter(|t| !t.trim().is_empty())
        .map(|t| {
            t.trim()
                .parse::<usize>()
                .ok()
                .filter(|b| (1..=8).contains(b))
                .with_context(|| format!("--sh-bands: {t:?} is not a band count in 1..=8"))
        })
        .collect::<anyhow::Result<_>>()?;
    let (mesh, accel) = load_mesh_bvh(&args.mesh)?;
    let map = super::common::load_environment(&args.env, prt_io::Layout::Auto)
        .context("loading the environment map")?;
    let config = prt_allfreq::CompareConfig {
        reference_samples: args.samples,
        estimate_noise: !args.no_noise,
        sh_bands,
        sh_samples: args.sh_samples,
        vertex_fraction: args.fraction,
        ..prt_allfreq::CompareConfig::default()
    };
    let r = prt_allfreq::compare_lambert(&mesh, &accel, &map, &config, &|s| eprintln!("{s}"));
    println!(
        "White Lambertian receiver (irradiance / pi), {} vertices of {}, under {}; reference: path tracer, {} samples (noise {:.2} % of its norm), mean {:.4}",
        r.n_vertices,
        args.mesh.display(),
        args.env.display(),
        args.samples,
        100.0 * r.reference_noise,
        r.reference_mean
    );
    println!();
    println!(
        "| method | relative RMS (norm) | per-vertex relative RMS | mean abs error | precompute s | relight ms |"
    );
    println!("|---|---|---|---|---|---|");
    for m in &r.methods {
        println!(
            "| {} | {:.2} % | {:.2} % | {:.4} | {:.1} | {:.2} |",
            m.name,
            100.0 * m.rel_rms,
            100.0 * m.rel_rms_vertex,
            m.mean_abs,
            m.precompute_s,
            1e3 * m.relight_s
        );
    }
    if let Some(sh6) = r.methods.iter().find(|m| m.name == "SH-PRT 6 bands") {
        let af = &r.methods[0];
        println!();
        println!(
            "allfreq / SH-PRT 6 bands: {:.2} (norm), {:.2} (per vertex); target <= 0.33",
            af.rel_rms / sh6.rel_rms,
            af.rel_rms_vertex / sh6.rel_rms_vertex
        );
    }
    Ok(())
}

/// The 64 responses per vertex of the material seen from `eye`: a BTF's values at each
/// vertex's texel and view bin, or the bin means of Lambert / Phong BRDF × cosine.
pub fn material_responses(
    material: &Material,
    btf: Option<&(prt_biscale::btf::Btf, Vec<u32>)>,
    frames: &[[f32; 9]],
    positions: &[Vec3],
    eye: Vec3,
) -> anyhow::Result<prt_allfreq::Responses> {
    Ok(match btf {
        Some((btf, texels)) => prt_allfreq::btf_responses(btf, frames, positions, texels, eye)
            .map_err(|e| anyhow::anyhow!("BTF material: {e}"))?,
        None => prt_allfreq::responses(
            material,
            frames,
            positions,
            Some(eye),
            prt_allfreq::local::RESPONSE_Q,
        ),
    })
}

/// The mesh and its BVH.
pub fn load_mesh_bvh(path: &Path) -> anyhow::Result<(TriangleMesh, Bvh)> {
    let mesh = super::common::load_mesh(path)?;
    let accel = Bvh::build(
        &Geometry {
            positions: &mesh.positions,
            triangles: &mesh.triangles,
            spheres: &[],
        },
        Backend::Obvhs,
    )
    .with_context(|| format!("building the ray-casting scene of {}", path.display()))?;
    Ok((mesh, accel))
}

/// Bakes `mesh` with a progress bar (used by `bake` and `prt bench allfreq`).
pub fn bake_with_progress(
    mesh: &TriangleMesh,
    accel: &Bvh,
    face_size: u32,
    ray_offset: f32,
    shard: Shard,
) -> AllFreqBake {
    let bar = progress_bar("allfreq", 1);
    let cb = |done: usize, total: usize| {
        bar.set_length(total as u64);
        bar.set_position(done as u64);
    };
    let config = AllFreqConfig {
        face_size,
        ray_offset,
        shard,
    };
    let bake = prt_allfreq::bake_transfer(&Receivers::from_mesh(mesh), accel, &config, &cb);
    bar.finish_and_clear();
    bake
}

fn bake(args: &BakeArgs) -> anyhow::Result<()> {
    super::render::check_out_path(&args.out)?;
    let (mesh, accel) = load_mesh_bvh(&args.mesh)?;
    let offset = match args.ray_offset {
        None => mesh.ray_offset(),
        Some(r) if (0.0..=1.0).contains(&r) => {
            let (lo, hi) = mesh.bounding_box().unwrap_or((Vec3::ZERO, Vec3::ZERO));
            r * (hi - lo).length()
        }
        Some(r) => bail!("--ray-offset must be in 0..=1 (relative to the box diagonal), got {r}"),
    };
    let material = match &args.material {
        MaterialSpec::Btf(p) => {
            load_btf(p)?;
            MaterialSpec::Btf(
                std::fs::canonicalize(p)
                    .with_context(|| format!("resolving the BTF path {}", p.display()))?,
            )
        }
        m => m.clone(),
    };
    let t0 = Instant::now();
    let bake = bake_with_progress(&mesh, &accel, args.face_size, offset, args.shard);
    let secs = t0.elapsed().as_secs_f64();
    let nv = mesh.n_vertices();
    let range = args.shard.range(nv);
    let words = prt_allfreq::words_per_vertex(args.face_size);
    let header = ArchiveHeader {
        n_items: range.len() as u64,
        first_item: range.start as u64,
        n_items_total: nv as u64,
        n_samples: (24 * args.face_size * args.face_size),
        shard_index: args.shard.index,
        shard_count: args.shard.count,
        mesh_hash: prt_io::mesh_hash(&mesh),
        tool_version: super::bake::tool_version(),
        params: vec![
            ("content".into(), "matrix".into()),
            ("face_size".into(), args.face_size.to_string()),
            ("material".into(), material.to_string()),
            ("albedo".into(), args.albedo.to_string()),
            ("ks".into(), args.ks.to_string()),
            ("ray_offset".into(), offset.to_string()),
        ],
        ..ArchiveHeader::new(ArchiveKind::AllFreqTransfer)
    };
    let archive = Archive {
        header,
        tensors: vec![
            Tensor::f32_rows("frames", 9, bake.frames.concat()),
            Tensor {
                name: "visibility".into(),
                shape: vec![range.len(), words],
                data: TensorData::U32(bake.visibility),
            },
        ],
    };
    prt_io::write_archive(&args.out, &archive)?;
    println!(
        "allfreq bake: 6x{n}x{n} cube ({} texels, 2x2 sub-directions), vertices {}..{} of {nv} (shard {}) in {secs:.2} s; wrote {}",
        6 * args.face_size * args.face_size,
        range.start,
        range.end,
        args.shard,
        args.out.display(),
        n = args.face_size,
    );
    Ok(())
}

/// What a transfer archive held.
pub enum LoadedTransfer {
    /// The bake (`content=matrix`).
    Matrix(AllFreqBake),
    /// The biclustered matrix and the frames (`content=biclustered`).
    Biclustered(Box<BiclusteredTransfer>, Vec<[f32; 9]>),
}

/// A loaded transfer with its material.
pub struct Transfer {
    /// The data.
    pub data: LoadedTransfer,
    /// The material of the bake (a placeholder when `btf` is set).
    pub material: Material,
    /// The BTF file of a BTF material.
    pub btf: Option<PathBuf>,
}

/// Reads a BTF archive and checks that its light sampling is the allfreq layout.
pub fn load_btf(path: &Path) -> anyhow::Result<prt_biscale::btf::Btf> {
    let (btf, _) = prt_io::btf::read_btf(path).context("reading the BTF")?;
    prt_allfreq::check_btf(&btf).map_err(|e| anyhow::anyhow!("{}: {e}", path.display()))?;
    Ok(btf)
}

fn param<'a>(h: &'a ArchiveHeader, path: &Path, key: &str) -> anyhow::Result<&'a str> {
    h.param(key)
        .with_context(|| format!("{}: archive has no parameter {key:?}", path.display()))
}

fn material_of(h: &ArchiveHeader, path: &Path) -> anyhow::Result<(Material, Option<PathBuf>)> {
    let spec = parse_material_spec(param(h, path, "material")?)
        .map_err(|e| anyhow::anyhow!("{}: {e}", path.display()))?;
    if let MaterialSpec::Btf(p) = spec {
        return Ok((Material::default(), Some(p)));
    }
    let num = |k: &str| -> anyhow::Result<f32> {
        param(h, path, k)?
            .parse::<f32>()
            .ok()
            .filter(|x| (0.0..=1.0).contains(x))
            .with_context(|| {
                format!(
                    "{}: parameter {k:?} is not a number in 0..=1",
                    path.display()
                )
            })
    };
    let albedo = Vec3::splat(num("albedo")?);
    let m = match spec {
        MaterialSpec::Phong(n) => Material {
            albedo,
            kind: MaterialKind::Phong {
                exponent: n,
                ks: num("ks")?,
            },
            ..Material::default()
        },
        _ => Material {
            albedo,
            ..Material::default()
        },
    };
    Ok((m, None))
}

fn u32_tensor<'a>(a: &'a Archive, path: &Path, name: &str) -> anyhow::Result<&'a [u32]> {
    match a.tensors.iter().find(|t| t.name == name) {
        Some(Tensor {
            data: TensorData::U32(v),
            ..
        }) => Ok(v),
        _ => bail!("{}: archive has no u32 tensor {name:?}", path.display()),
    }
}

/// Reads a transfer archive (bake or biclustered) for `mesh`.
pub fn read_transfer(path: &Path, mesh: &TriangleMesh) -> anyhow::Result<Transfer> {
    let a = prt_io::read_archive(
        path,
        &ArchiveExpect {
            kind: Some(ArchiveKind::AllFreqTransfer),
            mesh_hash: Some(prt_io::mesh_hash(mesh)),
        },
    )
    .context("reading the all-frequency transfer")?;
    read_transfer_archive(path, &a, Some(mesh.n_vertices()))
}

fn read_transfer_archive(
    path: &Path,
    a: &Archive,
    n_vertices: Option<usize>,
) -> anyhow::Result<Transfer> {
    let h = &a.header;
    let (material, btf) = material_of(h, path)?;
    let face_size: u32 = param(h, path, "face_size")?
        .parse()
        .ok()
        .filter(|n| (1..=prt_allfreq::MAX_FACE_SIZE).contains(n))
        .with_context(|| format!("{}: face_size is not in 1..=64", path.display()))?;
    let invalid = |e: String| anyhow::anyhow!("{}: {e}", path.display());
    let data = match param(h, path, "content")? {
        "matrix" => {
            if h.shard_count != 1 {
                bail!(
                    "{}: is shard {}/{} of a bake: join the shards with `prt merge` first",
                    path.display(),
                    h.shard_index,
                    h.shard_count
                );
            }
            let frames = a.f32_rows(path, "frames", 9)?;
            let bake = AllFreqBake {
                face_size,
                first_vertex: 0,
                frames: frames
                    .chunks_exact(9)
                    .map(|c| c.try_into().unwrap_or([0.0; 9]))
                    .collect(),
                visibility: u32_tensor(a, path, "visibility")?.to_vec(),
            };
            bake.validate().map_err(invalid)?;
            if let Some(n) = n_vertices
                && bake.frames.len() != n
            {
                bail!(
                    "{}: {} vertices, the mesh has {n}",
                    path.display(),
                    bake.frames.len()
                );
            }
            LoadedTransfer::Matrix(bake)
        }
        "biclustered" => {
            let n: usize = param(h, path, "n_vertices")?
                .parse()
                .with_context(|| format!("{}: n_vertices is not a count", path.display()))?;
            if let Some(m) = n_vertices
                && m != n
            {
                bail!("{}: {n} vertices, the mesh has {m}", path.display());
            }
            let ptr = |name: &str| -> anyhow::Result<Vec<u64>> {
                Ok(u32_tensor(a, path, name)?
                    .iter()
                    .map(|&x| u64::from(x))
                    .collect())
            };
            let entries = |name: &str| -> anyhow::Result<(Vec<u16>, Vec<u8>)> {
                let v = u32_tensor(a, path, name)?;
                Ok((
                    v.iter().map(|&x| (x & 0xFFFF) as u16).collect(),
                    v.iter().map(|&x| (x >> 16) as u8).collect(),
                ))
            };
            let (cluster_cols, cluster_levels) = entries("cluster_entries")?;
            let (residual_cols, residual_levels) = entries("residual_entries")?;
            let b = BiclusteredTransfer {
                n_vertices: n,
                face_size,
                cluster_ptr: ptr("cluster_ptr")?,
                cluster_cols,
                cluster_levels,
                row_ptr: ptr("row_ptr")?,
                row_clusters: u32_tensor(a, path, "row_clusters")?.to_vec(),
                residual_ptr: ptr("residual_ptr")?,
                residual_cols,
                residual_levels,
            };
            b.validate().map_err(invalid)?;
            let (frames, _) = a.f32_tensor(path, "frames")?;
            if frames.len() != 9 * n {
                bail!(
                    "{}: {} frame values for {n} vertices",
                    path.display(),
                    frames.len()
                );
            }
            let frames = frames
                .chunks_exact(9)
                .map(|c| c.try_into().unwrap_or([0.0; 9]))
                .collect();
            LoadedTransfer::Biclustered(Box::new(b), frames)
        }
        other => bail!("{}: unknown content {other:?}", path.display()),
    };
    Ok(Transfer {
        data,
        material,
        btf,
    })
}

fn one_row_u32(name: &str, v: Vec<u32>) -> Tensor {
    Tensor {
        name: name.into(),
        shape: vec![1, v.len()],
        data: TensorData::U32(v),
    }
}

fn to_u32(what: &str, v: &[u64]) -> anyhow::Result<Vec<u32>> {
    v.iter()
        .map(|&x| u32::try_from(x).with_context(|| format!("{what}: offset {x} exceeds u32")))
        .collect()
}

fn compress(args: &CompressArgs) -> anyhow::Result<()> {
    super::render::check_out_path(&args.out)?;
    let a = prt_io::read_archive(
        &args.transfer,
        &ArchiveExpect {
            kind: Some(ArchiveKind::AllFreqTransfer),
            mesh_hash: None,
        },
    )
    .context("reading the all-frequency transfer")?;
    let t = read_transfer_archive(&args.transfer, &a, None)?;
    let LoadedTransfer::Matrix(bake) = t.data else {
        bail!("{}: is already biclustered", args.transfer.display());
    };
    let config = BiclusterConfig {
        search: args.search.into(),
        probe_columns: args.probe_columns,
        max_candidates: args.max_candidates,
        ..BiclusterConfig::default()
    };
    let (m, b, report) = compress_bake(&bake, &config)?;
    println!("{report}");
    let pack = |cols: &[u16], levels: &[u8]| -> Vec<u32> {
        cols.iter()
            .zip(levels)
            .map(|(&c, &l)| u32::from(c) | (u32::from(l) << 16))
            .collect()
    };
    let mut params = vec![
        ("content".to_owned(), "biclustered".to_owned()),
        ("n_vertices".to_owned(), m.n_vertices.to_string()),
    ];
    params.extend(
        a.header
            .params
            .iter()
            .filter(|(k, _)| k != "content")
            .cloned(),
    );
    let header = ArchiveHeader {
        n_items: 1,
        first_item: 0,
        n_items_total: 1,
        params,
        tool_version: super::bake::tool_version(),
        ..a.header.clone()
    };
    let frames: Vec<f32> = bake.frames.concat();
    let archive = Archive {
        header,
        tensors: vec![
            one_row_u32("cluster_ptr", to_u32("biclusters", &b.cluster_ptr)?),
            one_row_u32("cluster_entries", pack(&b.cluster_cols, &b.cluster_levels)),
            one_row_u32("row_ptr", to_u32("row lists", &b.row_ptr)?),
            one_row_u32("row_clusters", b.row_clusters.clone()),
            one_row_u32("residual_ptr", to_u32("residual", &b.residual_ptr)?),
            one_row_u32(
                "residual_entries",
                pack(&b.residual_cols, &b.residual_levels),
            ),
            Tensor {
                name: "frames".into(),
                shape: vec![1, frames.len()],
                data: TensorData::F32(frames),
            },
        ],
    };
    prt_io::write_archive(&args.out, &archive)?;
    println!("wrote {}", args.out.display());
    Ok(())
}

/// Assembles `M`, biclusters it, checks `Σ B_i + D = M` exactly, and reports the cost model.
pub fn compress_bake(
    bake: &AllFreqBake,
    config: &BiclusterConfig,
) -> anyhow::Result<(TransferMatrix, BiclusteredTransfer, String)> {
    let t0 = Instant::now();
    let m = prt_allfreq::transfer_matrix(bake);
    let t_matrix = t0.elapsed().as_secs_f64();
    let t1 = Instant::now();
    let b = prt_allfreq::bicluster(&m, config);
    let t_bic = t1.elapsed().as_secs_f64();
    if prt_allfreq::reconstruct(&b) != m {
        bail!("internal error: the biclustering is not lossless (Σ B_i + D ≠ M)");
    }
    let s = b.stats();
    let n_cols = 6 * (m.face_size as usize).pow(2);
    let bytes = s.bytes(m.n_rows(), n_cols);
    let bytes_csr = s.bytes_csr(m.n_rows());
    let report = format!(
        "allfreq compress: {} vertices, M {} x {}, nnz(M) {} ({:.1} per vertex)\n\
         matrix assembly {t_matrix:.2} s, biclustering ({} seeds) {t_bic:.2} s; lossless: sum B_i + D = M entry for entry\n\
         biclusters {}, sum r_i {}, sum l_i {}, nnz(D) {} ({:.1} % of nnz(M))\n\
         flops per channel: W = sum(r_i + 2 l_i - 1) + 2 nnz(D) = {} vs 2 nnz(M) = {} ({:.1} %)\n\
         storage: {:.2} MB vs CSR (u16 column + f32 value) {:.2} MB ({:.1} %)",
        m.n_vertices,
        m.n_rows(),
        n_cols,
        m.nnz(),
        m.nnz() as f64 / m.n_vertices.max(1) as f64,
        config.search.effective(&m).name(),
        s.n_clusters,
        s.sum_rows,
        s.sum_cols,
        s.nnz_residual,
        100.0 * s.nnz_residual as f64 / m.nnz().max(1) as f64,
        s.flops,
        s.flops_csr,
        100.0 * s.flops_ratio(),
        bytes as f64 / 1e6,
        bytes_csr as f64 / 1e6,
        100.0 * bytes as f64 / bytes_csr.max(1) as f64,
    );
    Ok((m, b, report))
}

fn parse_vec3(s: &str, what: &str) -> anyhow::Result<Vec3> {
    let v: Vec<f32> = s
        .split(',')
        .map(|x| x.trim().parse::<f32>())
        .collect::<Result<_, _>>()
        .with_context(|| format!("{what}: expected x,y,z, got `{s}`"))?;
    if v.len() != 3 || v.iter().any(|x| !x.is_finite()) {
        bail!("{what}: expected three finite numbers x,y,z, got `{s}`");
    }
    Ok(Vec3::new(v[0], v[1], v[2]))
}

/// Per-vertex radiance and what it took.
struct Shaded {
    colors: Vec<[f32; 3]>,
    relight_ms: f64,
    eye: Vec3,
    bounds: (Vec3, Vec3),
    mesh: TriangleMesh,
    env: prt_scene::EnvironmentMap,
}

fn shade_common(args: &LightArgs) -> anyhow::Result<Shaded> {
    let mesh = super::common::load_mesh(&args.mesh)?;
    let bounds = mesh
        .bounding_box()
        .with_context(|| format!("mesh {} has no vertices", args.mesh.display()))?;
    let env = super::common::load_environment(&args.env, prt_io::Layout::Auto)
        .context("loading the environment map")?;
    let t = read_transfer(&args.transfer, &mesh)?;
    let face_size = match &t.data {
        LoadedTransfer::Matrix(b) => b.face_size,
        LoadedTransfer::Biclustered(b, _) => b.face_size,
    };
    let rotation = Mat3::from_rotation_y(args.rotate_y_deg.to_radians());
    let light = CubeLighting::from_latlong(&env, face_size, rotation, args.env_supersample);
    if light.texels.iter().flatten().any(|x| !x.is_finite()) {
        bail!(
            "{}: the environment has non-finite values",
            args.env.display()
        );
    }
    let scaled = light.scaled(&CubeBasis::new(face_size).column_scales());
    let eye = match &args.eye {
        Some(e) => parse_vec3(e, "--eye")?,
        None => prt_render::frame_bounds(bounds, 40.0, 1.0).eye,
    };
    let t0 = Instant::now();
    let mut rows: Vec<Vec4> = Vec::new();
    let frames = match &t.data {
        LoadedTransfer::Matrix(bake) => {
            let m = prt_allfreq::transfer_matrix(bake);
            prt_allfreq::relight_matrix(&m, &scaled, &mut rows);
            &bake.frames
        }
        LoadedTransfer::Biclustered(b, frames) => {
            prt_allfreq::relight_biclustered(b, &scaled, &mut RelightScratch::default(), &mut rows);
            frames
        }
    };
    let btf = match args.btf.as_ref().or(t.btf.as_ref()) {
        Some(p) => {
            let btf = load_btf(p)?;
            let texels = prt_allfreq::vertex_texels(
                &btf,
                &mesh.positions,
                &mesh.normals,
                mesh.uvs.as_deref(),
                args.btf_tiles,
            );
            Some((btf, texels))
        }
        None => None,
    };
    let resp = material_responses(&t.material, btf.as_ref(), frames, &mesh.positions, eye)?;
    let colors = prt_allfreq::shade(&rows, &resp);
    debug_assert_eq!(rows.len(), N_LOCAL * colors.len());
    let relight_ms = t0.elapsed().as_secs_f64() * 1e3;
    Ok(Shaded {
        colors,
        relight_ms,
        eye,
        bounds,
        mesh,
        env,
    })
}

fn shade_vertices(args: &ShadeArgs) -> anyhow::Result<()> {
    super::render::check_out_path(&args.out)?;
    let s = shade_common(&args.light)?;
    eprintln!(
        "{} vertices relit and shaded in {:.1} ms",
        s.colors.len(),
        s.relight_ms
    );
    let out = &args.out;
    prt_io::write_atomically(out, |w| {
        use std::io::Write;
        let io = |e| prt_io::IoError::Io {
            path: out.clone(),
            source: e,
        };
        writeln!(w, "index,r,g,b").map_err(io)?;
        for (i, c) in s.colors.iter().enumerate() {
            writeln!(w, "{i},{},{},{}", c[0], c[1], c[2]).map_err(io)?;
        }
        Ok(())
    })
    .with_context(|| format!("writing {}", out.display()))?;
    eprintln!("wrote {}", out.display());
    Ok(())
}

fn render(args: &RenderArgs) -> anyhow::Result<()> {
    super::render::check_out_path(&args.out)?;
    let samples =
        u64::from(args.width) * u64::from(args.height) * u64::from(args.supersample).pow(2);
    if samples > super::render::MAX_RASTER_SAMPLES {
        bail!(
            "{}x{} with --supersample {} is too many raster samples",
            args.width,
            args.height,
            args.supersample
        );
    }
    let s = shade_common(&args.light)?;
    let target = match &args.target {
        Some(t) => parse_vec3(t, "--target")?,
        None => 0.5 * (s.bounds.0 + s.bounds.1),
    };
    let camera = prt_scene::Camera {
        eye: s.eye,
        target,
        up: Vec3::Y,
        vfov_deg: args.fov,
    };
    if (camera.target - camera.eye).length() < 1e-9 {
        bail!("camera eye and target coincide");
    }
    let config = prt_render::RasterConfig {
        width: args.width,
        height: args.height,
        camera,
        near: 1e-4 * (s.bounds.1 - s.bounds.0).length().max(1e-6),
        supersample: args.supersample,
        ..prt_render::RasterConfig::default()
    };
    let t0 = Instant::now();
    let image = prt_render::render_raster(
        &s.mesh,
        Some(&s.colors),
        &config,
        &prt_render::Background::Environment(&s.env),
        &|f| f.color.max(Vec3::ZERO).to_array(),
    );
    eprintln!(
        "allfreq: relit {} vertices in {:.1} ms, rasterized {}x{} in {:.1} ms",
        s.colors.len(),
        s.relight_ms,
        args.width,
        args.height,
        t0.elapsed().as_secs_f64() * 1e3
    );
    super::render::write_image(&args.out, &image, args.exposure)?;
    eprintln!("wrote {}", args.out.display());
    Ok(())
}
