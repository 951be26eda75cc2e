//! `prt ifield ...`: intersection fields (see the `prt-ifield` crate).
//!
//! - `bake --scene S [--res N] --out F.ifield [--shard i/N]`
//! - `merge SHARD... --out F.ifield` (byte-identical to the single-process bake)
//! - `stats F.ifield`
//! - `query --field F.ifield --scene S --rays R.csv --out H.csv`
//!
//! The file is a bake archive of kind `ifield` whose items are line-space slices. Its
//! arrays are ragged (runs and ids per slice vary), which `prt merge` cannot concatenate, so
//! they are stored padded to `[n_items, w]` with their true lengths in the header and shards
//! are joined by `prt ifield merge`.

use std::io::Write;
use std::path::{Path, PathBuf};

use anyhow::{Context, bail};
use glam::{DVec3, Vec3};
use prt_ifield::{IFieldBake, IFieldConfig, IntersectionField, LineSpace, Refine, Slab};
use prt_io::{Archive, ArchiveExpect, ArchiveHeader, ArchiveKind, Tensor, TensorData};
use prt_scene::{AnimatedScene, TriangleMesh};

/// Arguments of `prt ifield`.
#[derive(clap::Args)]
#[command(after_long_help = SCENES_HELP)]
pub struct Args {
    #[command(subcommand)]
    what: What,
}

/// The `--scene` forms, in `prt ifield --help`.
const SCENES_HELP: &str = "Scenes (--scene): a glTF 2.0 file (.gltf/.glb; emissive materials are the lights); \
`cornell` (Mitsuba 3's Cornell box) or `cornell:N` (its faces split N x N, N from 1 to 64); \
`room` (a 4 x 2.5 x 4 room with a ceiling light around the built-in bunny), `room:N` (its walls \
split N x N, default 8) or `room:N:MESH` (another mesh file in the room, scaled to height 1).";

#[derive(clap::Subcommand)]
enum What {
    /// Bake the intersection field of a scene (shardable by slices with --shard i/N).
    Bake(BakeArgs),
    /// Join the shard fields of one bake into the field of the whole bake.
    Merge(MergeArgs),
    /// Print the line space, sizes (raw and compressed) and provenance of a field.
    Stats(StatsArgs),
    /// First hits of rays from a CSV file (`ox,oy,oz,dx,dy,dz` rows).
    Query(QueryArgs),
    /// Diffuse GI through the field: per-vertex radiance CSV, optional image beside the path-traced reference.
    Gi(super::ifield_gi::GiArgs),
    /// The reference path tracer with the scene's area lights (EXR or PNG).
    Pathtrace(super::ifield_gi::PathtraceArgs),
}

/// Arguments of `prt ifield bake`.
#[derive(clap::Args)]
struct BakeArgs {
    /// Scene: a glTF 2.0 file (`.gltf`/`.glb`; emissive materials are lights), `cornell`,
    /// `cornell:N`, `room`, `room:N` or `room:N:MESH` (see `prt ifield --help`).
    #[arg(long)]
    scene: String,
    /// Samples along the largest plane side (1 to 1024); default from the scene's extent
    /// (the largest resolution with at most 2²² lines, so the planes' grids follow the
    /// scene's aspect like the published 76×127; 34 for the Cornell box).
    #[arg(long, value_parser = super::common::in_range(1u32, prt_ifield::space::MAX_RES))]
    res: Option<u32>,
    /// Output field.
    #[arg(long)]
    out: PathBuf,
    /// Bake only shard i of N (`i/N`, slices split in N contiguous parts); join with
    /// `prt ifield merge`.
    #[arg(long, default_value = "0/1")]
    shard: prt_bake::Shard,
}

/// Arguments of `prt ifield merge`.
#[derive(clap::Args)]
struct MergeArgs {
    /// Shard fields of one bake, any order.
    #[arg(required = true, num_args = 1..=usize::from(u16::MAX))]
    shards: Vec<PathBuf>,
    /// Output field.
    #[arg(long)]
    out: PathBuf,
}

/// Arguments of `prt ifield stats`.
#[derive(clap::Args)]
struct StatsArgs {
    /// Field file.
    field: PathBuf,
}

/// Arguments of `prt ifield query`.
#[derive(clap::Args)]
struct QueryArgs {
    /// Field file (of this scene: its mesh hash is checked).
    #[arg(long)]
    field: PathBuf,
    /// The scene the field was baked from (as `prt ifield bake --scene`).
    #[arg(long)]
    scene: String,
    /// Rays, one `ox,oy,oz,dx,dy,dz` row each (an optional header line of six names; at
    /// most 2²⁴ rows, lines of at most 1024 bytes).
    #[arg(long)]
    rays: PathBuf,
    /// Output CSV: `index,hit,t,triangle` (hit 0/1; t and triangle empty for a miss;
    /// triangles numbered in the scene file's order).
    #[arg(long)]
    out: PathBuf,
    /// Refinement: none (table lookup), nearest (exact tests on the nearest line), corners
    /// (exact tests on the 16 lines around the ray) or cells (exact tests on the
    /// conservative list of the ray's cell: exact).
    #[arg(long, default_value = "cells", value_parser = parse_refine)]
    refine: Refine,
}

fn parse_refine(s: &str) -> Result<Refine, String> {
    Refine::ALL
        .into_iter()
        .find(|r| r.name() == s)
        .ok_or_else(|| format!("unknown refinement `{s}` (none, nearest, corners or cells)"))
}

/// Most rays of one `prt ifield query`.
const MAX_QUERY_RAYS: usize = 1 << 24;

/// Runs `prt ifield ...`.
pub fn run(args: &Args) -> anyhow::Result<()> {
    match &args.what {
        What::Bake(a) => run_bake(a),
        What::Merge(a) => run_merge(a),
        What::Stats(a) => run_stats(a),
        What::Query(a) => run_query(a),
        What::Gi(a) => super::ifield_gi::run_gi(a),
        What::Pathtrace(a) => super::ifield_gi::run_pathtrace(a),
    }
}

/// A scene by name: `cornell` or a glTF file; its meshes joined in object (file) order.
pub fn load_scene(scene: &str) -> anyhow::Result<(AnimatedScene, TriangleMesh)> {
    let s = if let Some(s) = super::ifield_gi::builtin_scene(scene)? {
        s
    } else {
        prt_io::load_gltf_animated(scene).with_context(|| format!("loading scene {scene}"))?
    };
    let mesh = TriangleMesh::concat(s.objects.iter().map(|o| &o.mesh));
    if mesh.triangles.is_empty() {
        bail!("{scene}: the scene has no triangles");
    }
    // In world space (a node's transform can take a sane file out of range), the bound
    // every command's ray casting and field index enforce, checked once for all of them.
    if let Some(i) = mesh.positions.iter().position(|p| !p.is_finite()) {
        bail!("{scene}: vertex {i} is not finite in world space");
    }
    if let Some(i) = prt_geom::first_out_of_range(&mesh.positions) {
        bail!(
            "{scene}: vertex {i} has a world-space coordinate of magnitude above {:e}: {} \
             (rescale the scene)",
            prt_geom::MAX_ABS_COORDINATE,
            mesh.positions[i]
        );
    }
    Ok((s, mesh))
}

fn run_bake(a: &BakeArgs) -> anyhow::Result<()> {
    super::render::check_out_path(&a.out)?;
    let (_, mesh) = load_scene(&a.scene)?;
    let (lo, hi) = mesh.bounding_box().context("the scene has no vertices")?;
    let res = a.res.unwrap_or_else(|| prt_ifield::default_res(lo, hi));
    let space = prt_ifield::space_for(&mesh.positions, res)?;
    let slices = a.shard.range(space.n_slices() as usize);
    let cfg = IFieldConfig {
        res,
        slices: Some(slices.start as u64..slices.end as u64),
    };
    let bar = super::common::progress_bar("slices", (slices.end - slices.start) as u64);
    let t0 = std::time::Instant::now();
    let bake = prt_ifield::bake(&mesh.positions, &mesh.triangles, &cfg, &|d, _| {
        bar.set_position(d)
    })?;
    bar.finish_and_clear();
    let secs = t0.elapsed().as_secs_f64();
    let archive = to_archive(&bake, &mesh, a.shard)?;
    prt_io::write_archive(&a.out, &archive)?;
    let m = bake.memory();
    println!(
        "baked slices {}..{} of {} (res {res}, {} lines) in {secs:.2} s: raw {:.2} MB, compressed {:.2} MB ({:.1} %); wrote {}",
        slices.start,
        slices.end,
        space.n_slices(),
        m.n_lines,
        m.raw_bytes as f64 / 1e6,
        m.compressed_bytes as f64 / 1e6,
        100.0 * m.ratio(),
        a.out.display()
    );
    Ok(())
}

fn space_text(s: &LineSpace) -> String {
    let mut t = format!(
        "{:?} {:?} {:?} {:?}",
        s.origin.x, s.origin.y, s.origin.z, s.quantum
    );
    for sl in &s.slabs {
        t.push_str(&format!(
            " {} {} {} {} {} {} {} {}",
            sl.axis, sl.planes[0], sl.planes[1], sl.lo[0], sl.lo[1], sl.step, sl.n[0], sl.n[1]
        ));
    }
    t
}

fn parse_space(path: &Path, t: &str) -> anyhow::Result<LineSpace> {
    let w: Vec<&str> = t.split(' ').collect();
    if w.len() != 4 + 3 * 8 {
        bail!(
            "{}: param.space has {} fields, expected 28",
            path.display(),
            w.len()
        );
    }
    let f = |i: usize| -> anyhow::Result<f64> {
        w[i].parse::<f64>()
            .ok()
            .filter(|x| x.is_finite())
            .with_context(|| format!("{}: param.space field {i} is not a number", path.display()))
    };
    let n = |i: usize| -> anyhow::Result<i64> {
        w[i].parse::<i64>().with_context(|| {
            format!(
                "{}: param.space field {i} is not an integer",
                path.display()
            )
        })
    };
    let mut slabs = [Slab {
        axis: 0,
        planes: [0; 2],
        lo: [0; 2],
        step: 2,
        n: [1; 2],
    }; 3];
    for (a, s) in slabs.iter_mut().enumerate() {
        let b = 4 + 8 * a;
        let dim = |i: usize| -> anyhow::Result<u32> {
            u32::try_from(n(i)?)
                .ok()
                .filter(|&x| (1..=4 * prt_ifield::space::MAX_RES).contains(&x))
                .with_context(|| format!("{}: param.space grid size out of range", path.display()))
        };
        *s = Slab {
            axis: a as u8,
            planes: [n(b + 1)?, n(b + 2)?],
            lo: [n(b + 3)?, n(b + 4)?],
            step: n(b + 5)?,
            n: [dim(b + 6)?, dim(b + 7)?],
        };
        if n(b)? != a as i64 || s.step <= 0 || s.planes[0] >= s.planes[1] {
            bail!("{}: param.space slab {a} is malformed", path.display());
        }
    }
    let space = LineSpace {
        origin: DVec3::new(f(0)?, f(1)?, f(2)?),
        quantum: f(3)?,
        slabs,
    };
    if space.quantum.is_nan()
        || space.quantum <= 0.0
        || space.n_lines() > prt_ifield::space::MAX_LINES
    {
        bail!("{}: param.space is out of range", path.display());
    }
    Ok(space)
}

/// `v` padded with zeros to `[rows, w]`, `w = ⌈len/rows⌉` (at least 1).
fn padded(name: &str, v: &[u32], rows: usize) -> Tensor {
    let w = v.len().div_ceil(rows.max(1)).max(1);
    let mut data = v.to_vec();
    data.resize(rows * w, 0);
    Tensor {
        name: name.to_owned(),
        shape: vec![rows, w],
        data: TensorData::U32(data),
    }
}

fn to_archive(
    b: &IFieldBake,
    mesh: &TriangleMesh,
    shard: prt_bake::Shard,
) -> anyhow::Result<Archive> {
    let rows = b.n_slices as usize;
    let header = ArchiveHeader {
        n_items: b.n_slices,
        first_item: b.first_slice,
        n_items_total: b.space.n_slices(),
        shard_index: shard.index,
        shard_count: shard.count,
        mesh_hash: prt_io::mesh_hash(mesh),
        tool_version: format!("prt {}", env!("CARGO_PKG_VERSION")),
        params: vec![
            ("res".into(), b.res.to_string()),
            ("n_triangles".into(), b.n_triangles.to_string()),
            ("space".into(), space_text(&b.space)),
            ("len_page_runs".into(), b.page_runs.len().to_string()),
            ("len_runs".into(), b.runs.len().to_string()),
            ("len_ids".into(), b.ids.len().to_string()),
        ],
        ..ArchiveHeader::new(ArchiveKind::IntersectionField)
    };
    Ok(Archive {
        header,
        tensors: vec![
            padded("page_runs", &b.page_runs, rows),
            padded("runs", &b.runs, rows),
            padded("ids", &b.ids, rows),
        ],
    })
}

fn from_archive(path: &Path, a: &Archive) -> anyhow::Result<IFieldBake> {
    let h = &a.header;
    let param = |k: &str| {
        h.param(k)
            .with_context(|| format!("{}: the field has no param.{k}", path.display()))
    };
    let num = |k: &str| -> anyhow::Result<u64> {
        param(k)?
            .parse::<u64>()
            .with_context(|| format!("{}: param.{k} is not an integer", path.display()))
    };
    let space = parse_space(path, param("space")?)?;
    let tensor = |name: &str, len: u64| -> anyhow::Result<Vec<u32>> {
        match a.tensors.iter().find(|t| t.name == name) {
            Some(Tensor {
                data: TensorData::U32(v),
                ..
            }) if len as usize <= v.len() => Ok(v[..len as usize].to_vec()),
            Some(_) => bail!(
                "{}: tensor {name:?} is not u32 or shorter than param.len_{name} = {len}",
                path.display()
            ),
            None => bail!("{}: the field has no tensor {name:?}", path.display()),
        }
    };
    let res = u32::try_from(num("res")?).context("param.res out of range")?;
    let bake = IFieldBake {
        space,
        res,
        n_triangles: u32::try_from(num("n_triangles")?)
            .context("param.n_triangles out of range")?,
        first_slice: h.first_item,
        n_slices: h.n_items,
        page_runs: tensor("page_runs", num("len_page_runs")?)?,
        runs: tensor("runs", num("len_runs")?)?,
        ids: tensor("ids", num("len_ids")?)?,
    };
    if h.n_items_total != space.n_slices() {
        bail!(
            "{}: the header counts {} slices, the line space has {}",
            path.display(),
            h.n_items_total,
            space.n_slices()
        );
    }
    bake.validate()
        .with_context(|| format!("{}: corrupted field", path.display()))?;
    Ok(bake)
}

/// Reads a field, checking its kind and (when given) the mesh it was baked from.
pub fn read_field(path: &Path, mesh: Option<&TriangleMesh>) -> anyhow::Result<IFieldBake> {
    let expect = ArchiveExpect {
        kind: Some(ArchiveKind::IntersectionField),
        mesh_hash: mesh.map(prt_io::mesh_hash),
    };
    let a = prt_io::read_archive(path, &expect)?;
    let b = from_archive(path, &a)?;
    if let Some(m) = mesh {
        let space = prt_ifield::space_for(&m.positions, b.res)?;
        if space != b.space {
            bail!(
                "{}: the field's line space differs from the one this scene gives at res {} (baked by another build?)",
                path.display(),
                b.res
            );
        }
    }
    Ok(b)
}

/// Loads a scene and its whole field, indexed for queries.
pub fn load_field(
    field: &Path,
    scene: &str,
) -> anyhow::Result<(AnimatedScene, TriangleMesh, IntersectionField)> {
    let (s, mesh) = load_scene(scene)?;
    let b = read_field(field, Some(&mesh))?;
    let f = IntersectionField::new(&b, &mesh.positions, &mesh.triangles)
        .with_context(|| format!("{}: cannot index the field", field.display()))?;
    Ok((s, mesh, f))
}

fn run_merge(a: &MergeArgs) -> anyhow::Result<()> {
    super::render::check_out_path(&a.out)?;
    let mut shards = Vec::new();
    let mut hash = None;
    for p in &a.shards {
        let arch = prt_io::read_archive(
            p,
            &ArchiveExpect {
                kind: Some(ArchiveKind::IntersectionField),
                mesh_hash: hash,
            },
        )?;
        hash = Some(arch.header.mesh_hash);
        shards.push(from_archive(p, &arch)?);
    }
    let whole = prt_ifield::merge_shards(shards).map_err(|e| match e {
        prt_ifield::StoreError::Merge(m) => anyhow::anyhow!(
            "shards do not merge: {}",
            m.describe(|k| a.shards[k].display().to_string())
        ),
        e => e.into(),
    })?;
    // The header of a single-process bake: same fields, shard 0/1.
    let first = prt_io::read_archive(&a.shards[0], &ArchiveExpect::default())?;
    let mut archive = to_archive_with_hash(&whole, first.header.mesh_hash)?;
    archive.header.tool_version = first.header.tool_version.clone();
    prt_io::write_archive(&a.out, &archive)?;
    println!(
        "merged {} shards: {} slices; wrote {}",
        a.shards.len(),
        whole.n_slices,
        a.out.display()
    );
    Ok(())
}

fn to_archive_with_hash(b: &IFieldBake, hash: u64) -> anyhow::Result<Archive> {
    let mut a = to_archive(b, &TriangleMesh::default(), prt_bake::Shard::WHOLE)?;
    a.header.mesh_hash = hash;
    Ok(a)
}

fn run_stats(a: &StatsArgs) -> anyhow::Result<()> {
    let b = read_field(&a.field, None)?;
    let arch = prt_io::read_archive(&a.field, &ArchiveExpect::default())?;
    let m = b.memory();
    println!("field      {}", a.field.display());
    println!(
        "shard      {}/{} (slices {}..{} of {})",
        arch.header.shard_index,
        arch.header.shard_count,
        b.first_slice,
        b.first_slice + b.n_slices,
        b.space.n_slices()
    );
    println!(
        "mesh hash  xxh3:{:016x}, {} triangles",
        arch.header.mesh_hash, b.n_triangles
    );
    println!("res        {}", b.res);
    for s in &b.space.slabs {
        println!(
            "family {}   {}×{} samples per plane, {} lines",
            ["x", "y", "z"][s.axis as usize],
            s.n[0],
            s.n[1],
            s.n_samples() * s.n_samples()
        );
    }
    println!("lines      {}", m.n_lines);
    println!(
        "records    {} (crossings; {:.2} per line)",
        m.n_records,
        m.n_records as f64 / m.n_lines.max(1) as f64
    );
    println!(
        "runs       {} ({:.2} lines per run)",
        m.n_runs,
        m.n_lines as f64 / m.n_runs.max(1) as f64
    );
    println!(
        "raw        {:.3} MB ({:.3} MB without T)",
        m.raw_bytes as f64 / 1e6,
        m.raw_no_t_bytes as f64 / 1e6
    );
    println!(
        "compressed {:.3} MB ({:.1} % of raw)",
        m.compressed_bytes as f64 / 1e6,
        100.0 * m.ratio()
    );
    Ok(())
}

/// Longest line of a rays file, its line end left out: six f32 written out without an
/// exponent (Rust's `{}`) take at most about 300 bytes (`f32::MIN_POSITIVE` alone is 47).
const MAX_RAY_LINE_BYTES: u64 = 1024;

/// Largest rays file: [`MAX_QUERY_RAYS`] rows of 320 bytes (blank lines included). The
/// rows are read one at a time, so this bounds the reading time, not the memory.
const MAX_RAYS_FILE_BYTES: u64 = MAX_QUERY_RAYS as u64 * 320;

/// Reads `ox,oy,oz,dx,dy,dz` rows, streamed (memory is bounded by the ray count, not the
/// file). The first line that is not blank may be a header: six comma-separated names,
/// none a number (a UTF-8 byte-order mark at the file's start is skipped); any other line
/// that is not six finite
/// numbers is refused with its line number. A direction is scaled by its largest component
/// before it is normalised, so any finite non-zero direction keeps its direction (1e20
/// components would overflow the squared length).
pub fn read_rays(path: &Path) -> anyhow::Result<Vec<prt_geom::Ray>> {
    use std::io::{BufRead, Read};
    let name = path.display();
    let file = std::fs::File::open(path).with_context(|| format!("reading {name}"))?;
    if let Ok(m) = file.metadata()
        && m.is_file()
        && m.len() > MAX_RAYS_FILE_BYTES
    {
        bail!(
            "{name}: {} bytes, more than the {MAX_RAYS_FILE_BYTES} bytes of {MAX_QUERY_RAYS} rays",
            m.len()
        );
    }
    let mut reader = std::io::BufReader::new(file.take(MAX_RAYS_FILE_BYTES + 1));
    let (mut rays, mut line, mut read) = (Vec::new(), Vec::new(), 0u64);
    let mut first_row = true;
    for n in 1usize.. {
        line.clear();
        // The line and its end (`\r\n` at most).
        let got = (&mut reader)
            .take(MAX_RAY_LINE_BYTES + 2)
            .read_until(b'\n', &mut line)
            .with_context(|| format!("reading {name}"))?;
        if got == 0 {
            break;
        }
        read += got as u64;
        if read > MAX_RAYS_FILE_BYTES {
            bail!("{name}: more than the {MAX_RAYS_FILE_BYTES} bytes of {MAX_QUERY_RAYS} rays");
        }
        let body = line.strip_suffix(b"\n").unwrap_or(&line);
        let body = body.strip_suffix(b"\r").unwrap_or(body);
        if body.len() as u64 > MAX_RAY_LINE_BYTES {
            bail!("{name}: line {n} is longer than {MAX_RAY_LINE_BYTES} bytes");
        }
        let text = std::str::from_utf8(body)
            .with_context(|| format!("{name}: line {n} is not UTF-8 text"))?;
        let text = if n == 1 {
            text.trim_start_matches('\u{feff}')
        } else {
            text
        };
        let text = text.trim();
        if text.is_empty() {
            continue;
        }
        let fields: Vec<&str> = text.split(',').map(str::trim).collect();
        let v: Vec<Option<f32>> = fields.iter().map(|x| x.parse::<f32>().ok()).collect();
        if std::mem::take(&mut first_row) && fields.len() == 6 && v.iter().all(Option::is_none) {
            continue;
        }
        if v.len() != 6 || v.iter().any(|x| !x.is_some_and(f32::is_finite)) {
            bail!("{name}: line {n}: expected six finite numbers ox,oy,oz,dx,dy,dz");
        }
        let v: Vec<f32> = v.into_iter().flatten().collect();
        let d = Vec3::new(v[3], v[4], v[5]);
        let scale = d.abs().max_element();
        if scale == 0.0 {
            bail!("{name}: line {n}: zero direction");
        }
        rays.push(prt_geom::Ray::new(
            Vec3::new(v[0], v[1], v[2]),
            (d / scale).normalize(),
        ));
        if rays.len() > MAX_QUERY_RAYS {
            bail!("{name}: more than {MAX_QUERY_RAYS} rays");
        }
    }
    Ok(rays)
}

fn run_query(a: &QueryArgs) -> anyhow::Result<()> {
    super::render::check_out_path(&a.out)?;
    let (_, _, field) = load_field(&a.field, &a.scene)?;
    let rays = read_rays(&a.rays)?;
    use rayon::prelude::*;
    let hits: Vec<_> = rays
        .par_iter()
        .map(|r| field.first_hit(r, f32::INFINITY, a.refine))
        .collect();
    prt_io::write_atomically(&a.out, |w| {
        let mut body = String::from("index,hit,t,triangle\n");
        for (i, h) in hits.iter().enumerate() {
            match h {
                Some(h) => body.push_str(&format!("{i},1,{},{}\n", h.t, h.triangle)),
                None => body.push_str(&format!("{i},0,,\n")),
            }
        }
        w.write_all(body.as_bytes())
            .map_err(|e| prt_io::IoError::Io {
                path: a.out.clone(),
                source: e,
            })
    })?;
    let n_hit = hits.iter().filter(|h| h.is_some()).count();
    println!(
        "{} rays, {n_hit} hits (refine {}); wrote {}",
        rays.len(),
        a.refine.name(),
        a.out.display()
    );
    Ok(())
}
