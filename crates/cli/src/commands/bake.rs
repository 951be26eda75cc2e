//! `prt bake transfer | spheres | selfvis`: per-vertex bakes written as bake archives.
//!
//! `prt bake transfer --mesh M --bands n --samples s [--kind shadowed|unshadowed|interreflected]
//! --out T [--shard i/N]` bakes SH transfer vectors (`prt-transfer`), `prt bake selfvis --mesh M
//! --bands n --samples s --out F [--shard i/N]` the SH logs of self-visibility (`prt-shexp`),
//! and `prt bake spheres` fits a sphere set (see `spheres.rs`). With `--shard i/N` a bake
//! computes the contiguous vertex range `i` of `N`; `prt merge` joins the shards into the
//! archive a single-process bake writes, byte for byte. Progress goes to stderr, the summary to
//! stdout; nothing is written when a bake fails.

use std::path::{Path, PathBuf};
use std::time::Instant;

use anyhow::{Context, bail};
use glam::Vec3;
use prt_accel::{Backend, Bvh, Geometry};
use prt_bake::Shard;
use prt_io::{Archive, ArchiveHeader, ArchiveKind, Tensor};
use prt_scene::TriangleMesh;

use super::common::{finite, in_range, progress_bar};

/// Most samples per vertex of a bake.
pub const MAX_SAMPLES: u32 = 1 << 20;
/// Most rays of one bake (vertices × samples): about a day of CPU time on two cores.
pub const MAX_RAYS: u64 = 1 << 40;

/// Arguments of `prt bake`.
#[derive(clap::Args)]
pub struct Args {
    #[command(subcommand)]
    what: What,
}

#[derive(clap::Subcommand)]
enum What {
    /// Per-vertex SH transfer vectors (classic PRT) as a bake archive.
    Transfer(TransferArgs),
    /// A bounding sphere set (variational or octree) as a bake archive (and optional JSON).
    Spheres(super::spheres::Args),
    /// Per-vertex SH logs of static self-visibility (SHEXP) as a bake archive.
    Selfvis(SelfvisArgs),
}

/// Which transfer `prt bake transfer` computes.
#[derive(Clone, Copy, Debug, PartialEq, Eq, clap::ValueEnum)]
enum Kind {
    /// The clamped cosine, no visibility (exact, no sampling).
    Unshadowed,
    /// Self-shadowing by ray casting.
    Shadowed,
    /// Self-shadowing plus `--bounces` diffuse bounces (not shardable).
    Interreflected,
}

/// Arguments of `prt bake transfer`.
#[derive(clap::Args)]
struct TransferArgs {
    /// Triangle mesh (OBJ, PLY, OFF, glTF).
    #[arg(long)]
    mesh: PathBuf,
    /// SH bands n (n² coefficients per vertex).
    #[arg(long, default_value_t = 4, value_parser = in_range(1usize, prt_sh::MAX_BANDS))]
    bands: usize,
    /// Ray samples per vertex.
    #[arg(long, default_value_t = 256, value_parser = in_range(1u32, MAX_SAMPLES))]
    samples: u32,
    /// What to bake.
    #[arg(long, value_enum, default_value = "shadowed")]
    kind: Kind,
    /// Interreflection bounces (`--kind interreflected`).
    #[arg(long, default_value_t = 2, value_parser = in_range(0u32, 64))]
    bounces: u32,
    /// Diffuse albedo (scales the bounces and relighting).
    #[arg(long, default_value_t = 0.7, value_parser = in_range(0.0f32, 1.0))]
    albedo: f32,
    /// Seed of the per-vertex sample streams.
    #[arg(long, default_value_t = 0)]
    seed: u64,
    /// Ray origin offset along the normal, relative to the bounding-box diagonal
    /// (default: the mesh's rule, 1e-4).
    #[arg(long, value_parser = finite)]
    ray_offset: Option<f32>,
    /// Bake only shard i of N (contiguous vertex ranges; `prt merge` joins them).
    #[arg(long, default_value = "0/1", value_parser = parse_shard)]
    shard: Shard,
    /// Output bake archive.
    #[arg(long)]
    out: PathBuf,
}

/// Arguments of `prt bake selfvis`.
#[derive(clap::Args)]
struct SelfvisArgs {
    /// Triangle mesh of one rigid object (OBJ, PLY, OFF, glTF).
    #[arg(long)]
    mesh: PathBuf,
    /// SH bands n (2..=8: SHEXP needs at least the linear band).
    #[arg(long, default_value_t = 4, value_parser = in_range(2usize, prt_sh::MAX_BANDS))]
    bands: usize,
    /// Stratified rays per vertex (rounded down to a square).
    #[arg(long, default_value_t = 1024, value_parser = in_range(1u32, MAX_SAMPLES))]
    samples: u32,
    /// Seed of the per-vertex streams.
    #[arg(long, default_value_t = 11)]
    seed: u64,
    /// Ray origin offset along the normal, relative to the bounding-box diagonal
    /// (default: the mesh's rule, 1e-4).
    #[arg(long, value_parser = finite)]
    ray_offset: Option<f32>,
    /// Bake only shard i of N (contiguous vertex ranges; `prt merge` joins them).
    #[arg(long, default_value = "0/1", value_parser = parse_shard)]
    shard: Shard,
    /// Output bake archive.
    #[arg(long)]
    out: PathBuf,
}

/// A clap value parser for `--shard i/N`.
pub fn parse_shard(s: &str) -> Result<Shard, String> {
    Shard::parse(s).map_err(|e| e.to_string())
}

/// The producer string stored in every archive.
pub fn tool_version() -> String {
    concat!("prt ", env!("CARGO_PKG_VERSION")).to_owned()
}

/// Runs `prt bake`.
pub fn run(args: &Args) -> anyhow::Result<()> {
    match &args.what {
        What::Transfer(a) => transfer(a),
        What::Spheres(a) => super::spheres::run(a),
        What::Selfvis(a) => selfvis(a),
    }
}

/// Loads the mesh and builds its BVH; refuses a mesh without normals for every vertex.
fn load(path: &Path) -> anyhow::Result<(TriangleMesh, Bvh)> {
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

/// The absolute ray offset: `rel ×` the box diagonal, or the mesh's rule.
fn ray_offset(mesh: &TriangleMesh, rel: Option<f32>) -> anyhow::Result<f32> {
    match rel {
        None => Ok(mesh.ray_offset()),
        Some(r) if (0.0..=1.0).contains(&r) => {
            let (lo, hi) = mesh.bounding_box().unwrap_or((Vec3::ZERO, Vec3::ZERO));
            Ok(r * (hi - lo).length())
        }
        Some(r) => bail!("--ray-offset must be in 0..=1 (relative to the box diagonal), got {r}"),
    }
}

/// The common header of a per-vertex bake of `mesh`.
fn header(
    kind: ArchiveKind,
    mesh: &TriangleMesh,
    n_bands: usize,
    n_samples: u32,
    seed: u64,
    shard: Shard,
) -> ArchiveHeader {
    let nv = mesh.n_vertices();
    let range = shard.range(nv);
    ArchiveHeader {
        n_bands: n_bands as u32,
        n_items: range.len() as u64,
        first_item: range.start as u64,
        n_items_total: nv as u64,
        seed,
        n_samples,
        shard_index: shard.index,
        shard_count: shard.count,
        mesh_hash: prt_io::mesh_hash(mesh),
        tool_version: tool_version(),
        ..ArchiveHeader::new(kind)
    }
}

fn check_rays(mesh: &TriangleMesh, samples: u32) -> anyhow::Result<()> {
    super::common::check_product(
        "vertices × --samples",
        mesh.n_vertices() as u64,
        u64::from(samples),
        MAX_RAYS,
    )?;
    Ok(())
}

fn transfer(args: &TransferArgs) -> anyhow::Result<()> {
    super::render::check_out_path(&args.out)?;
    if args.kind == Kind::Interreflected && !args.shard.is_whole() {
        bail!(
            "--kind interreflected cannot be sharded (its bounces gather from every vertex); \
             bake it whole (--shard 0/1) or shard the shadowed transfer"
        );
    }
    let (mesh, accel) = load(&args.mesh)?;
    check_rays(&mesh, args.samples)?;
    let kind = match args.kind {
        Kind::Unshadowed => prt_transfer::TransferKind::Unshadowed,
        Kind::Shadowed => prt_transfer::TransferKind::Shadowed,
        Kind::Interreflected => prt_transfer::TransferKind::Interreflected {
            n_bounces: args.bounces,
        },
    };
    let offset = ray_offset(&mesh, args.ray_offset)?;
    let config = prt_transfer::TransferConfig {
        n_bands: args.bands,
        kind,
        n_samples: args.samples,
        seed: args.seed,
        albedo: args.albedo,
        ray_offset: Some(offset),
        shard: args.shard,
        ..prt_transfer::TransferConfig::default()
    };
    let t0 = Instant::now();
    let bar = progress_bar("transfer", 1);
    let cb = |done: usize, total: usize| {
        bar.set_length(total as u64);
        bar.set_position(done as u64);
    };
    let bake = prt_transfer::bake_transfer(&mesh, &accel, &config, &cb);
    bar.finish_and_clear();
    let secs = t0.elapsed().as_secs_f64();
    let nc = bake.n_coeffs();
    let mut h = header(
        ArchiveKind::TransferVectors,
        &mesh,
        args.bands,
        args.samples,
        args.seed,
        args.shard,
    );
    h.params = vec![
        ("transfer_kind".into(), kind.name().into()),
        (
            "bounces".into(),
            match kind {
                prt_transfer::TransferKind::Interreflected { n_bounces } => n_bounces,
                _ => 0,
            }
            .to_string(),
        ),
        ("albedo".into(), args.albedo.to_string()),
        ("distribution".into(), "cosine".into()),
        ("ray_offset".into(), offset.to_string()),
    ];
    let n_items = h.n_items;
    let archive = Archive {
        header: h,
        tensors: vec![Tensor::f32_rows("vectors", nc, bake.vectors)],
    };
    prt_io::write_archive(&args.out, &archive)?;
    println!(
        "transfer: {} bake, {} bands, {} samples, vertices {}..{} of {} (shard {}) in {secs:.2} s; wrote {}",
        kind.name(),
        args.bands,
        args.samples,
        bake.first_vertex,
        bake.first_vertex as u64 + n_items,
        mesh.n_vertices(),
        args.shard,
        args.out.display()
    );
    Ok(())
}

fn selfvis(args: &SelfvisArgs) -> anyhow::Result<()> {
    super::render::check_out_path(&args.out)?;
    let (mesh, accel) = load(&args.mesh)?;
    check_rays(&mesh, args.samples)?;
    let offset = ray_offset(&mesh, args.ray_offset)?;
    let normals: Vec<Vec3> = mesh
        .normals
        .iter()
        .map(|n| n.normalize_or(Vec3::Y))
        .collect();
    let t0 = Instant::now();
    let shexp = prt_sh::Shexp::new(args.bands);
    let config = prt_shexp::selfvis::SelfVisibilityConfig {
        n_samples: args.samples as usize,
        seed: args.seed,
        offset,
        shard: args.shard,
    };
    let bar = progress_bar("selfvis", 1);
    let cb = |done: usize, total: usize| {
        bar.set_length(total as u64);
        bar.set_position(done as u64);
    };
    let bake = prt_shexp::selfvis::bake_self_visibility(
        &shexp,
        &mesh.positions,
        &normals,
        &accel,
        &config,
        &cb,
    );
    bar.finish_and_clear();
    let secs = t0.elapsed().as_secs_f64();
    let side = ((args.samples as f64).sqrt() as u32).max(1);
    let mut h = header(
        ArchiveKind::SelfVisibilityLogs,
        &mesh,
        args.bands,
        side * side,
        args.seed,
        args.shard,
    );
    h.params = vec![
        ("frame".into(), "object_local".into()),
        ("ray_offset".into(), offset.to_string()),
    ];
    let n_items = h.n_items;
    let nc = args.bands * args.bands;
    if let Some(k) = bake.logs.iter().position(|x| !x.is_finite()) {
        bail!(
            "self-visibility log of vertex {} is not finite: refusing to write it",
            bake.first_vertex + k / nc
        );
    }
    let archive = Archive {
        header: h,
        tensors: vec![Tensor::f32_rows("logs", nc, bake.logs)],
    };
    prt_io::write_archive(&args.out, &archive)?;
    println!(
        "selfvis: {} bands, {} rays, vertices {}..{} of {} (shard {}) in {secs:.2} s; wrote {}",
        args.bands,
        side * side,
        bake.first_vertex,
        bake.first_vertex as u64 + n_items,
        mesh.n_vertices(),
        args.shard,
        args.out.display()
    );
    Ok(())
}
