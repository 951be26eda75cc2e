//! `prt bake spheres`: fit a bounding sphere set to a closed mesh and write it as a bake
//! archive (and, with `--json F`, as JSON).
//!
//! `prt bake spheres --mesh M --count N [--method variational|octree] [--iterations K]
//! [--seed S] [--grid G] [--eval-grid G] --out S.prt [--json S.json]` prints the error
//! E = Vol((∪S) \ O) / Vol(O), the summed per-sphere outside volume, the coverage and the bake
//! time on stdout. The archive holds tensor `spheres` (`[n, 4]`: x, y, z, r) and the fit's
//! parameters and errors; `prt shade-vertices --spheres S.prt` reads it back.
//!
//! Refusals before any work: `--grid` / `--eval-grid` outside 4..=1024 or needing more than
//! [`MAX_GRID_BYTES`] for the mesh's box, a mesh that encloses no volume, `--shard` other
//! than `0/1` (a fit is global). A fit whose E is not finite is never written.

use std::path::{Path, PathBuf};
use std::time::Instant;

use anyhow::{Context, bail};
use prt_bake::Shard;
use prt_io::{Archive, ArchiveHeader, ArchiveKind, Tensor};
use prt_scene::TriangleMesh;
use prt_sphereset::{
    EvalConfig, OctreeConfig, SphereTree, VariationalConfig, evaluate, fit_octree, fit_variational,
};

use super::common::{in_range, progress_bar};

/// Most memory a voxel grid of the fit or of the evaluation may take (about 17 bytes per
/// cell: the inside flags, the row prefix sums and the inside cell centres).
pub const MAX_GRID_BYTES: u64 = 4 << 30;
/// Bytes per grid cell in the estimate checked against [`MAX_GRID_BYTES`].
const BYTES_PER_CELL: u64 = 17;

/// Sphere-set construction method.
#[derive(Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
enum Method {
    /// Wang et al. 2006: Lloyd-style clustering minimising outside volume, with teleports.
    Variational,
    /// Circumscribed spheres of occupied octree cells (baseline).
    Octree,
}

/// Arguments of `prt bake spheres`.
#[derive(clap::Args)]
pub struct Args {
    /// Closed triangle mesh (OBJ, PLY, OFF, glTF).
    #[arg(long)]
    mesh: PathBuf,
    /// Number of spheres, 1..=65536 (the octree gives at most this many).
    #[arg(long, value_parser = in_range(1usize, 1 << 16))]
    count: usize,
    /// Construction method.
    #[arg(long, value_enum, default_value = "variational")]
    method: Method,
    /// Most Lloyd / teleport iterations (variational).
    #[arg(long, default_value_t = 30, value_parser = in_range(0usize, 10_000))]
    iterations: usize,
    /// Seed of samples and initial centres.
    #[arg(long, default_value_t = 1)]
    seed: u64,
    /// Fitting grid cells along the longest axis (variational); more is tighter and slower.
    #[arg(long, default_value_t = VariationalConfig::default().grid_resolution, value_parser = in_range(4usize, 1024))]
    grid: usize,
    /// Surface samples among the fitting points (variational).
    #[arg(long, default_value_t = VariationalConfig::default().n_surface_samples, value_parser = in_range(1usize, 10_000_000))]
    surface_samples: usize,
    /// Grid cells along the longest axis for measuring E.
    #[arg(long, default_value_t = 160, value_parser = in_range(4usize, 1024))]
    eval_grid: usize,
    /// Accepted for symmetry with the other bakes; a fit is global, so only `0/1` works.
    #[arg(long, default_value = "0/1", value_parser = super::bake::parse_shard)]
    shard: Shard,
    /// Output bake archive.
    #[arg(long)]
    out: PathBuf,
    /// Also export the set as JSON (`{"spheres": [[x, y, z, r], ...], "method": ..., ...}`).
    #[arg(long)]
    json: Option<PathBuf>,
}

/// Refuses a grid of `resolution` cells along the longest axis of `mesh`'s box that would
/// need more than [`MAX_GRID_BYTES`].
fn check_grid(flag: &str, mesh: &TriangleMesh, resolution: usize) -> anyhow::Result<()> {
    let (lo, hi) = mesh.bounding_box().context("the mesh has no vertices")?;
    let grid = prt_sphereset::solid::Grid::covering(lo, hi, resolution);
    let bytes = (grid.n_cells() as u64).saturating_mul(BYTES_PER_CELL);
    if bytes > MAX_GRID_BYTES {
        bail!(
            "{flag} {resolution} needs a grid of {} cells (about {:.1} GiB), more than the limit of {} GiB: lower {flag}",
            grid.n_cells(),
            bytes as f64 / f64::from(1u32 << 30),
            MAX_GRID_BYTES >> 30
        );
    }
    Ok(())
}

/// Runs `prt bake spheres`.
pub fn run(args: &Args) -> anyhow::Result<()> {
    if !args.shard.is_whole() {
        bail!(
            "--shard {}: a sphere fit is global (every sphere sees every point) and cannot be sharded; use --shard 0/1",
            args.shard
        );
    }
    super::render::check_out_path(&args.out)?;
    if let Some(j) = &args.json {
        super::render::check_out_path(j)?;
    }
    let mesh = super::common::load_mesh(&args.mesh)?;
    let volume = prt_sphereset::solid::mesh_volume(&mesh);
    if !volume.is_finite() || volume.abs() <= 0.0 {
        bail!(
            "{}: the mesh encloses no volume (all triangles degenerate, or flat): a sphere set needs a closed solid",
            args.mesh.display()
        );
    }
    if args.method == Method::Variational {
        check_grid("--grid", &mesh, args.grid)?;
    }
    check_grid("--eval-grid", &mesh, args.eval_grid)?;
    let start = Instant::now();
    let (set, method) = match args.method {
        Method::Variational => {
            let config = VariationalConfig {
                n_spheres: args.count,
                iterations: args.iterations,
                seed: args.seed,
                grid_resolution: args.grid,
                n_surface_samples: args.surface_samples,
                ..VariationalConfig::default()
            };
            let bar = progress_bar("spheres", args.iterations as u64);
            let set = fit_variational(&mesh, &config, &|done, _| bar.set_position(done as u64));
            bar.finish_and_clear();
            (set, "variational")
        }
        Method::Octree => {
            let config = OctreeConfig {
                n_spheres: args.count,
                seed: args.seed,
                ..OctreeConfig::default()
            };
            let bar = progress_bar("spheres", 1);
            let set = fit_octree(&mesh, &config);
            bar.finish_and_clear();
            (set, "octree")
        }
    };
    let set = set.with_context(|| format!("fitting spheres to {}", args.mesh.display()))?;
    let bake_s = start.elapsed().as_secs_f64();
    if set.len() < args.count {
        eprintln!(
            "warning: the {method} fit gave {} of the {} spheres asked for{}",
            set.len(),
            args.count,
            if args.method == Method::Variational {
                " (the grid is too coarse for that many: raise --grid)"
            } else {
                ""
            }
        );
    }
    let bar = progress_bar("evaluate", 1);
    let quality = evaluate(
        &mesh,
        &set,
        &EvalConfig {
            resolution: args.eval_grid,
            ..EvalConfig::default()
        },
    );
    bar.finish_and_clear();
    for (name, v) in [
        ("E", quality.error_union),
        ("summed outside volume", quality.error_summed),
        ("surface coverage", quality.surface_coverage),
    ] {
        if !v.is_finite() {
            bail!(
                "{}: the fit's {name} is {v} (the mesh is not a closed solid at this grid): nothing written",
                args.mesh.display()
            );
        }
    }
    let tree = SphereTree::build(&set);
    let spheres = set.to_arrays();
    let mut header = ArchiveHeader {
        n_items: spheres.len() as u64,
        n_items_total: spheres.len() as u64,
        seed: args.seed,
        n_samples: args.surface_samples.min(u32::MAX as usize) as u32,
        mesh_hash: prt_io::mesh_hash(&mesh),
        tool_version: super::bake::tool_version(),
        ..ArchiveHeader::new(ArchiveKind::SphereSet)
    };
    header.params = vec![
        ("method".into(), method.into()),
        ("count_requested".into(), args.count.to_string()),
        ("iterations".into(), args.iterations.to_string()),
        ("grid".into(), args.grid.to_string()),
        (
            "error_outside_volume".into(),
            quality.error_union.to_string(),
        ),
        (
            "error_summed_outside_volume".into(),
            quality.error_summed.to_string(),
        ),
        (
            "surface_coverage".into(),
            quality.surface_coverage.to_string(),
        ),
    ];
    let archive = Archive {
        header,
        tensors: vec![Tensor::f32_rows(
            "spheres",
            4,
            spheres.iter().flatten().copied().collect(),
        )],
    };
    prt_io::write_archive(&args.out, &archive)?;
    if let Some(j) = &args.json {
        prt_io::write_sphere_json(
            j,
            &spheres,
            method,
            &[
                ("error_outside_volume", quality.error_union),
                ("error_summed_outside_volume", quality.error_summed),
                ("surface_coverage", quality.surface_coverage),
                ("seed", args.seed as f64),
            ],
        )?;
    }
    println!(
        "{method}: {} spheres for {} ({} triangles), tree of {} nodes",
        set.len(),
        args.mesh.display(),
        mesh.n_triangles(),
        tree.nodes.len()
    );
    println!(
        "E (union outside volume / object volume) = {:.4}, summed per-sphere = {:.4}",
        quality.error_union, quality.error_summed
    );
    println!(
        "coverage: surface {:.6}, interior {:.6} (eval cell {:.4})",
        quality.surface_coverage, quality.interior_coverage, quality.cell
    );
    println!("bake time {bake_s:.2} s; wrote {}", args.out.display());
    Ok(())
}

/// Reads the sphere set of a `prt bake spheres` archive, checking it was fitted to the mesh
/// of hash `mesh_hash` (when given).
pub fn read_sphere_set(
    path: &Path,
    mesh_hash: Option<u64>,
) -> anyhow::Result<prt_sphereset::SphereSet> {
    let a = prt_io::read_archive(
        path,
        &prt_io::ArchiveExpect {
            kind: Some(ArchiveKind::SphereSet),
            mesh_hash,
        },
    )?;
    let rows = a.f32_rows(path, "spheres", 4)?;
    let arrays: Vec<[f32; 4]> = rows
        .chunks_exact(4)
        .map(|c| [c[0], c[1], c[2], c[3]])
        .collect();
    prt_sphereset::SphereSet::from_arrays(&arrays)
        .map_err(|e| anyhow::anyhow!("{}: {e}", path.display()))
}
