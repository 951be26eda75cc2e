//! `prt bench biscale [--rtt F.rtt] [--mesh M]`: frames per second of `prt biscale`'s CPU
//! pipeline at 640×480 for each shading path (RTT lobes = eq. 4.5, full RTT rotation,
//! normal map = eq. 4.6) on the 51×51 cloth and on a skinned mesh (the armadillo from
//! `PRT_SHARED_DATA` by default), beside the dissertation's figures (2006 hardware) and this
//! project's targets. Medians of whole frames: pose + tangents, per-vertex SHEXP `g` and
//! `f = g ⋆ L`, rasterisation and per-pixel shading (the PNG encoding is not timed).

use std::path::PathBuf;
use std::time::Instant;

use anyhow::Context;
use prt_biscale::frame::{Material, ShadePath};

use super::biscale::{Pipeline, StageMs, build_scene, load_env, load_material, shared_data};
use super::common::in_range;

/// Arguments of `prt bench biscale`.
#[derive(clap::Args)]
pub struct Args {
    /// RTT archive with lobes (`prt btf fit`); default: a weave / Ashikhmin–Shirley BTF
    /// (16×16 texels, 4×4 views, 8×8 lights) synthesised and fitted here (4 bands).
    #[arg(long)]
    rtt: Option<PathBuf>,
    /// Lobes per texel (1..=4).
    #[arg(long, default_value_t = 4, value_parser = in_range(1usize, 4))]
    lobes: usize,
    /// The second scene's mesh (default: `$PRT_SHARED_DATA/meshes/armadillo.off`, with
    /// `PRT_SHARED_DATA` defaulting to `../shared/data`; skipped if absent).
    #[arg(long)]
    mesh: Option<PathBuf>,
    /// Environment map (default: the built-in studio map).
    #[arg(long)]
    env: Option<PathBuf>,
    /// Timed frames per path (the full RTT rotation gets a third of them, at least 2).
    #[arg(long, default_value_t = 12, value_parser = in_range(1usize, 1000))]
    frames: usize,
    /// Image width (16..=4096).
    #[arg(long, default_value_t = 640, value_parser = in_range(16u32, 4096))]
    width: u32,
    /// Image height (16..=4096).
    #[arg(long, default_value_t = 480, value_parser = in_range(16u32, 4096))]
    height: u32,
    /// Blocker spheres fitted to the mesh (1..=256).
    #[arg(long, default_value_t = 32, value_parser = in_range(1usize, 256))]
    spheres: usize,
}

fn median(mut v: Vec<f64>) -> f64 {
    v.sort_by(f64::total_cmp);
    v[v.len() / 2]
}

/// The default material: the first built-in one (weave / Ashikhmin–Shirley), synthesised
/// and fitted in memory at 4 bands.
fn default_material(n_lobes: usize) -> Material {
    super::biscale::builtin_materials(n_lobes, 4, 1)
        .swap_remove(0)
        .material
}

/// Median stage times and whole-frame milliseconds of each path in `paths`, frames
/// interleaved across the paths (frame k of every path before frame k + 1), so that load from
/// other processes falls on all paths alike; path `i` runs `frames[i]` frames.
fn measure(
    pipe: &Pipeline,
    paths: &[ShadePath],
    frames: &[usize],
    w: u32,
    h: u32,
) -> Vec<(StageMs, f64)> {
    let period = pipe.scene.period();
    let first = pipe.light_frame(0.0);
    let camera = pipe.camera(&first, w, h);
    let mut warm = first;
    for &path in paths {
        pipe.render(&mut warm, path, &camera, w, h);
    }
    let n = frames.iter().copied().max().unwrap_or(0);
    let mut all = vec![Vec::new(); paths.len()];
    let mut wall = vec![Vec::new(); paths.len()];
    for k in 0..n {
        for (i, &path) in paths.iter().enumerate() {
            if k >= frames[i] {
                continue;
            }
            let t0 = Instant::now();
            let t = period * k as f32 / frames[i] as f32;
            let mut f = pipe.light_frame(t);
            let img = pipe.render(&mut f, path, &camera, w, h);
            std::hint::black_box(&img);
            wall[i].push(t0.elapsed().as_secs_f64() * 1e3);
            all[i].push(f.ms);
        }
    }
    all.iter()
        .zip(wall)
        .map(|(all, wall)| {
            let med = |g: fn(&StageMs) -> f64| median(all.iter().map(g).collect());
            (
                StageMs {
                    pose: med(|m| m.pose),
                    vertex: med(|m| m.vertex),
                    raster: med(|m| m.raster),
                    shade: med(|m| m.shade),
                },
                median(wall),
            )
        })
        .collect()
}

/// The dissertation's frame rates (640×480, 3.2 GHz CPU + GeForce 7800 GTX, 2006) and our
/// targets for each (scene, path).
fn published(scene: &str, path: ShadePath) -> (&'static str, Option<f64>) {
    match (scene, path) {
        ("cloth", ShadePath::Lobes) => ("40–46 (SHEXP+LDPRT)", Some(30.0)),
        ("cloth", ShadePath::NormalMap) => ("118–134", None),
        ("mesh", ShadePath::Lobes) => ("17–24 (armadillo)", Some(15.0)),
        _ => ("—", None),
    }
}

/// Runs `prt bench biscale`.
pub fn run(args: &Args) -> anyhow::Result<()> {
    let t0 = Instant::now();
    let material = match &args.rtt {
        Some(p) => load_material(p, Some(args.lobes))?.0,
        None => default_material(args.lobes),
    };
    eprintln!(
        "material: {}x{} texels, {} views, {} bands, {} lobes ({:.1} s)",
        material.rtt.res_u,
        material.rtt.res_v,
        material.rtt.view.len(),
        material.n_bands(),
        material.lobes.n_lobes,
        t0.elapsed().as_secs_f64()
    );
    let (env_path, env) = load_env(args.env.as_deref())?;
    let mesh = args
        .mesh
        .clone()
        .unwrap_or_else(|| shared_data().join("meshes/armadillo.off"));
    let mut scenes = vec![("cloth", "cloth".to_string())];
    if mesh.exists() {
        scenes.push(("mesh", mesh.display().to_string()));
    } else {
        println!("skipped: the mesh scene ({} not found)", mesh.display());
    }
    let load = std::fs::read_to_string("/proc/loadavg")
        .ok()
        .and_then(|l| l.split_whitespace().next().map(str::to_owned))
        .unwrap_or_else(|| "?".into());
    println!(
        "prt bench biscale: {}x{}, {} threads, load average {load} at the start (other processes \
         share the cores); median of {} frames (full RTT rotation: {})",
        args.width,
        args.height,
        rayon::current_num_threads(),
        args.frames,
        (args.frames / 3).max(2)
    );
    println!(
        "| scene | vertices | path | pose ms | vertex ms | raster ms | shade ms | frame ms | frames/s | dissertation (2006) | target | ratio to target |"
    );
    println!("|---|---|---|---|---|---|---|---|---|---|---|---|");
    for (kind, name) in scenes {
        let (label, scene) = build_scene(&name, args.spheres)
            .with_context(|| format!("building the {kind} scene"))?;
        let n_vertices = scene.n_vertices();
        let pipe = Pipeline::new(scene, vec![material.clone()], env.clone(), &env_path)?;
        let counts: Vec<usize> = ShadePath::ALL
            .iter()
            .map(|&p| {
                if p == ShadePath::RttRotation {
                    (args.frames / 3).max(2)
                } else {
                    args.frames
                }
            })
            .collect();
        let results = measure(&pipe, &ShadePath::ALL, &counts, args.width, args.height);
        for (path, (ms, wall)) in ShadePath::ALL.into_iter().zip(results) {
            let fps = 1e3 / wall.max(1e-9);
            let (paper, target) = published(kind, path);
            println!(
                "| {label} | {n_vertices} | {} | {:.2} | {:.2} | {:.2} | {:.2} | {wall:.2} | {fps:.1} | {paper} | {} | {} |",
                path.name(),
                ms.pose,
                ms.vertex,
                ms.raster,
                ms.shade,
                target.map_or("—".into(), |t| format!("≥ {t}")),
                target.map_or("—".into(), |t| format!("{:.2}", fps / t)),
            );
        }
    }
    Ok(())
}
