//! `prt ifield gi` (diffuse GI through an intersection field, per vertex) and
//! `prt ifield pathtrace` (the reference path tracer with area lights, for the Mitsuba
//! comparison in `validation/`), plus the built-in GI scenes and the GI rows of
//! `prt bench ifield` ([`bench_gi_updates`]).
//!
//! Built-in scenes ([`builtin_scene`], recognised by every `prt ifield` command):
//! `cornell` (Mitsuba 3's box, 36 triangles), `cornell:N` (walls and boxes split into N×N
//! quads, for per-vertex GI), `room` / `room:N` / `room:N:MESH` (a real mesh in a room; default
//! the bunny of `assets/meshes/bunny_1839v.obj`, built into the binary).

use std::io::Write;
use std::path::{Path, PathBuf};
use std::time::Instant;

use super::common::median;

use anyhow::{Context, bail};
use glam::Vec3;
use prt_accel::{Backend, Bvh, Geometry};
use prt_ifield::gi::{FieldRays, GiConfig, GiRays, GiScene, GiSolution, solve_timed};
use prt_ifield::lightmap::{Lightmap, check_lightmap, lightmap_points, solve_lightmap};
use prt_ifield::{IntersectionField, Refine};
use prt_render::{
    AreaIrradianceConfig, AreaLights, Background, EnvLight, PathConfig, PathTracerInputs,
    RasterConfig, frame_bounds, point_irradiance_area, render_raster, render_reference_area,
};
use prt_scene::{AnimatedScene, Camera, EnvironmentMap, Material, RgbImage, TriangleMesh};

/// The bunny of the `room` scene (public domain, see assets/LICENSES.md).
const ROOM_BUNNY: &[u8] = include_bytes!("../../../../assets/meshes/bunny_1839v.obj");

/// Largest subdivision of a built-in scene.
const MAX_SUBDIVIDE: u32 = 64;

/// A built-in scene by name (`None`: not a built-in name, e.g. a glTF path).
pub fn builtin_scene(name: &str) -> anyhow::Result<Option<AnimatedScene>> {
    let mut parts = name.splitn(3, ':');
    let head = parts.next().unwrap_or("");
    let n = match parts.next() {
        None => None,
        Some(t) => {
            let n: u32 = t
                .parse()
                .with_context(|| format!("scene {name}: `{t}` is not a subdivision count"))?;
            super::common::check_range("scene subdivision", n, 1..=MAX_SUBDIVIDE)
                .with_context(|| format!("scene {name}"))?;
            Some(n)
        }
    };
    let rest = parts.next();
    Ok(match head {
        "cornell" if rest.is_none() => {
            Some(prt_ifield::cornell::cornell_box_subdivided(n.unwrap_or(1)))
        }
        "room" => {
            let mesh = match rest {
                None => prt_io::load_mesh_from_bytes(
                    ROOM_BUNNY,
                    prt_io::MeshFormat::Obj,
                    Path::new("assets/meshes/bunny_1839v.obj"),
                    &prt_io::MeshLoadOptions::default(),
                )
                .context("the built-in bunny")?,
                Some(p) => super::common::load_mesh(Path::new(p))?,
            };
            Some(prt_ifield::room::room_with(&mesh, n.unwrap_or(8)))
        }
        _ => None,
    })
}

/// The camera of a scene: Mitsuba's for the Cornell box, the room's own, else framing the
/// bounding box.
pub fn scene_camera(name: &str, mesh: &TriangleMesh) -> Camera {
    if name.starts_with("cornell") {
        prt_ifield::cornell::cornell_camera()
    } else if name.starts_with("room") {
        prt_ifield::room::room_camera()
    } else {
        let b = mesh
            .bounding_box()
            .unwrap_or((Vec3::splat(-1.0), Vec3::ONE));
        frame_bounds(b, 40.0, 1.0)
    }
}

/// Arguments of `prt ifield gi`.
#[derive(clap::Args)]
pub struct GiArgs {
    /// Scene: a glTF 2.0 file (emissive materials are the lights), `cornell`, `cornell:N`,
    /// `room`, `room:N` or `room:N:MESH` (see `prt ifield --help`).
    #[arg(long)]
    scene: String,
    /// Field baked from the same scene (`prt ifield bake --scene S`).
    #[arg(long)]
    field: PathBuf,
    /// Output CSV: `index,r,g,b`, the outgoing radiance of every vertex in the scene file's
    /// order (glTF: nodes depth first, primitives in order, their vertices in order). A
    /// vertex on its surface's boundary (a floor vertex at the foot of a wall) is evaluated
    /// 1e-3 of the scene's diagonal inside its own face, where its irradiance is defined;
    /// so is the reference of --reference-samples.
    #[arg(long)]
    out: PathBuf,
    /// Also write the GI rasterised beside the path-traced reference and the error image
    /// (|GI − reference| × 4), one PNG, 8-bit sRGB, no tone mapping.
    #[arg(long)]
    image: Option<PathBuf>,
    /// Image width and height in pixels (16 to 2048).
    #[arg(long, default_value_t = 256, value_parser = super::common::in_range(16u32, 2048))]
    size: u32,
    /// Samples per pixel of the path-traced reference image (1 to 65536).
    #[arg(long, default_value_t = 64, value_parser = super::common::in_range(1u32, 65536))]
    reference_spp: u32,
    /// Photons traced (0 to 10⁷, about 440 bytes each while they are traced; the paper
    /// used about 35,000).
    #[arg(long, default_value_t = 200_000, value_parser = super::common::in_range(0u32, MAX_PHOTONS))]
    photons: u32,
    /// Visibility samples per light (stratified over its area; 1 to 4096).
    #[arg(long, default_value_t = 16, value_parser = super::common::in_range(1u32, 4096))]
    light_samples: u32,
    /// Final-gather rays per vertex (a square is used; 0: the vertices' photon deposits are
    /// the indirect term, which on a coarse mesh is a triangle-wide average; at most 65536).
    #[arg(long, default_value_t = 64, value_parser = super::common::in_range(0u32, 65536))]
    gather: u32,
    /// Texels per triangle edge of the photon map the final gather reads (photons deposit
    /// into texels, as the paper's slides do; coarsened on meshes too large for it; 0 to
    /// 64; 0: into the vertices).
    #[arg(long, default_value_t = 4, value_parser = super::common::in_range(0u32, 64))]
    photon_res: u32,
    /// Query refinement: none, nearest, corners or cells (see `prt ifield query --help`).
    #[arg(long, default_value = "cells", value_parser = parse_refine)]
    refine: Refine,
    /// Seed.
    #[arg(long, default_value_t = 1)]
    seed: u64,
    /// Also compute the per-vertex path-traced reference with this many direct and indirect
    /// samples per vertex (0: none; at most 65536) and print the error table (direct,
    /// indirect, total), the same estimator on ray-cast visibility, and the reference's noise.
    #[arg(long, default_value_t = 0, value_parser = super::common::in_range(0u32, 65536))]
    reference_samples: u32,
    /// With --reference-samples: photon counts for the convergence table, comma separated
    /// (each 1 to 10⁷).
    #[arg(long, value_delimiter = ',')]
    convergence: Vec<u32>,
    /// Also solve the GI per texel on a lightmap with this many texels per triangle edge
    /// (each triangle its own chart of (S+1)(S+2)/2 texels, interpolated linearly; 1 to 64,
    /// at most 2²⁴ texels in all; 0: off). The --image then shows the lightmap, and
    /// --reference-samples adds the lightmap's error at up to 1024 of its texels.
    #[arg(long, default_value_t = 0, value_parser = super::common::in_range(0u32, 64))]
    lightmap_res: u32,
    /// With --lightmap-res: write the lightmap's charts as one image (`.exr` linear float or
    /// `.png` 8-bit sRGB; one (S+1)×(S+1) cell per triangle, row-major).
    #[arg(long)]
    lightmap: Option<PathBuf>,
}

/// Arguments of `prt ifield pathtrace`.
#[derive(clap::Args)]
pub struct PathtraceArgs {
    /// Scene (as `prt ifield gi --scene`).
    #[arg(long)]
    scene: String,
    /// Output image: `.exr` (linear float) or `.png` (8-bit sRGB).
    #[arg(long)]
    out: PathBuf,
    /// Width in pixels (1 to 4096).
    #[arg(long, default_value_t = 128, value_parser = super::common::in_range(1u32, 4096))]
    width: u32,
    /// Height in pixels (1 to 4096).
    #[arg(long, default_value_t = 128, value_parser = super::common::in_range(1u32, 4096))]
    height: u32,
    /// Samples per pixel (1 to 65536).
    #[arg(long, default_value_t = 256, value_parser = super::common::in_range(1u32, 65536))]
    spp: u32,
    /// Surface interactions per path (1: direct light only = Mitsuba's max_depth 2; the
    /// default 7 is Mitsuba's `cornell_box()` max_depth 8; at most 1024).
    #[arg(long, default_value_t = 7, value_parser = super::common::in_range(1u32, 1024))]
    max_depth: u32,
    /// Seed.
    #[arg(long, default_value_t = 1)]
    seed: u64,
}

fn parse_refine(s: &str) -> Result<Refine, String> {
    Refine::ALL
        .into_iter()
        .find(|r| r.name() == s)
        .ok_or_else(|| format!("unknown refinement `{s}` (none, nearest, corners or cells)"))
}

/// Everything the path tracer needs for a scene, owned.
struct Traced {
    mesh: TriangleMesh,
    bvh: Bvh,
    materials: Vec<Material>,
    triangle_materials: Vec<u32>,
    env: EnvLight,
    area: AreaLights,
}

impl Traced {
    fn new(scene: &AnimatedScene, mesh: TriangleMesh) -> anyhow::Result<Traced> {
        let bvh = Bvh::build(
            &Geometry {
                positions: &mesh.positions,
                triangles: &mesh.triangles,
                spheres: &[],
            },
            Backend::Obvhs,
        )
        .context("building the BVH")?;
        let materials: Vec<Material> = scene.objects.iter().map(|o| o.material).collect();
        let triangle_materials: Vec<u32> = scene
            .objects
            .iter()
            .enumerate()
            .flat_map(|(k, o)| std::iter::repeat_n(k as u32, o.mesh.triangles.len()))
            .collect();
        let area = AreaLights::from_mesh(&mesh, &materials, &triangle_materials);
        if area.is_empty() {
            bail!("the scene has no emissive surface (no light)");
        }
        Ok(Traced {
            env: EnvLight::new(&EnvironmentMap::constant(4, 2, [0.0; 3])),
            mesh,
            bvh,
            materials,
            triangle_materials,
            area,
        })
    }

    fn inputs(&self) -> PathTracerInputs<'_> {
        PathTracerInputs {
            mesh: &self.mesh,
            accel: &self.bvh,
            materials: &self.materials,
            triangle_materials: &self.triangle_materials,
            env: &self.env,
        }
    }
}

/// Runs `prt ifield pathtrace`.
pub fn run_pathtrace(a: &PathtraceArgs) -> anyhow::Result<()> {
    super::render::check_out_extension(&a.out, &["exr", "png"])?;
    super::render::check_out_path(&a.out)?;
    let (scene, mesh) = super::ifield::load_scene(&a.scene)?;
    let camera = scene_camera(&a.scene, &mesh);
    let t = Traced::new(&scene, mesh)?;
    let cfg = PathConfig {
        width: a.width,
        height: a.height,
        camera,
        spp: a.spp,
        max_depth: a.max_depth,
        seed: a.seed,
        ..PathConfig::default()
    };
    let bar = super::common::progress_bar("rows", u64::from(a.height));
    let t0 = Instant::now();
    let img = render_reference_area(&t.inputs(), &t.area, &cfg, &|d, _| {
        bar.set_position(d as u64)
    });
    bar.finish_and_clear();
    write_image(&a.out, &img)?;
    let mean = mean_rgb(&img);
    println!(
        "path traced {}x{} at {} spp, max depth {} in {:.2} s, mean ({:.5}, {:.5}, {:.5}); wrote {}",
        a.width,
        a.height,
        a.spp,
        a.max_depth,
        t0.elapsed().as_secs_f64(),
        mean[0],
        mean[1],
        mean[2],
        a.out.display()
    );
    Ok(())
}

fn write_image(path: &Path, img: &RgbImage) -> anyhow::Result<()> {
    let ext = path
        .extension()
        .and_then(|e| e.to_str())
        .map(str::to_ascii_lowercase);
    match ext.as_deref() {
        Some("exr") => prt_io::write_exr(path, img)?,
        Some("png") => prt_io::write_png_srgb(path, img)?,
        _ => bail!("{}: the image must be .exr or .png", path.display()),
    }
    Ok(())
}

fn mean_rgb(img: &RgbImage) -> [f64; 3] {
    let mut m = [0.0f64; 3];
    for t in &img.texels {
        for c in 0..3 {
            m[c] += f64::from(t[c]);
        }
    }
    m.map(|x| x / img.texels.len().max(1) as f64)
}

/// Most photons of one solve: tracing holds about 440 bytes per photon (measured: 10⁷
/// photons, 4.4 GB), so 10⁸ would need some 44 GB.
pub const MAX_PHOTONS: u32 = 10_000_000;

/// Runs `prt ifield gi`.
pub fn run_gi(a: &GiArgs) -> anyhow::Result<()> {
    super::render::check_out_path(&a.out)?;
    let outputs: Vec<&std::path::Path> = [
        Some(a.out.as_path()),
        a.image.as_deref(),
        a.lightmap.as_deref(),
    ]
    .into_iter()
    .flatten()
    .collect();
    // Where a path writes: its folder resolved (`..`, links) and its file name.
    let target = |p: &std::path::Path| {
        let dir = match p.parent() {
            Some(d) if !d.as_os_str().is_empty() => d,
            _ => std::path::Path::new("."),
        };
        (
            std::fs::canonicalize(dir)
                .ok()
                .or_else(|| std::path::absolute(dir).ok()),
            p.file_name().map(ToOwned::to_owned),
        )
    };
    for (i, p) in outputs.iter().enumerate() {
        let same = |q: &&std::path::Path| target(q) == target(p);
        if outputs[..i].iter().any(same) {
            bail!(
                "{}: named as two outputs (--out, --image, --lightmap must differ)",
                p.display()
            );
        }
    }
    if let Some(p) = &a.image {
        super::render::check_out_extension(p, &["png"])?;
        super::render::check_out_path(p)?;
    }
    for &p in &a.convergence {
        super::common::check_range("--convergence", p, 1..=MAX_PHOTONS)?;
    }
    if let Some(p) = &a.lightmap {
        if a.lightmap_res == 0 {
            bail!("--lightmap {} needs --lightmap-res (1 to 64)", p.display());
        }
        super::render::check_out_extension(p, &["exr", "png"])?;
        super::render::check_out_path(p)?;
    }
    let (scene, mesh, field) = super::ifield::load_field(&a.field, &a.scene)?;
    let gs = GiScene::from_animated(&scene);
    if gs.lights().is_empty() {
        bail!("{}: the scene has no emissive surface (no light)", a.scene);
    }
    if a.lightmap_res > 0 {
        check_lightmap(a.lightmap_res, gs.triangles.len())
            .with_context(|| format!("--lightmap-res on {}", a.scene))?;
    }
    let cfg = GiConfig {
        light_samples: a.light_samples,
        photons: a.photons,
        gather: a.gather,
        photon_res: a.photon_res,
        seed: a.seed,
        ..GiConfig::default()
    };
    let rays = FieldRays {
        field: &field,
        refine: a.refine,
    };
    let (sol, tm) = solve_timed(&gs, &rays, &cfg);
    write_vertex_csv(&a.out, &sol.radiance)?;
    println!(
        "{} vertices, {} photons, {} light samples, {} gather rays (refine {}): direct {:.3} s, photons {:.3} s, gather {:.3} s; flux escaped {:.3} %; wrote {}",
        gs.positions.len(),
        a.photons,
        a.light_samples,
        a.gather,
        a.refine.name(),
        tm.direct_s,
        tm.photons_s,
        tm.gather_s,
        100.0 * sol.flux.escaped.element_sum() / sol.flux.emitted.element_sum().max(1e-300),
        a.out.display()
    );
    let lightmap = if a.lightmap_res > 0 {
        let (map, tm) = solve_lightmap(&gs, &rays, &cfg, a.lightmap_res)?;
        println!(
            "lightmap: {} texels per edge, {} texels on {} triangles: direct {:.3} s, photons {:.3} s, gather {:.3} s",
            a.lightmap_res,
            map.radiance.len(),
            map.n_triangles(),
            tm.direct_s,
            tm.photons_s,
            tm.gather_s
        );
        if let Some(p) = &a.lightmap {
            let (width, height, texels) = map.atlas();
            write_image(
                p,
                &RgbImage {
                    width,
                    height,
                    texels,
                },
            )?;
            println!("lightmap: wrote {} ({width} x {height})", p.display());
        }
        Some(map)
    } else {
        None
    };
    if a.reference_samples > 0 || a.image.is_some() {
        let t = Traced::new(&scene, mesh.clone())?;
        if a.reference_samples > 0 {
            error_table(a, &gs, &t, &field, &cfg, &sol)?;
            if let Some(map) = &lightmap {
                lightmap_error_table(a, &gs, &t, map)?;
            }
        }
        if let Some(p) = &a.image {
            let camera = scene_camera(&a.scene, &mesh);
            write_comparison(p, a, &t, &mesh, camera, &sol, lightmap.as_ref())?;
        }
    }
    Ok(())
}

/// The lightmap's error against the path tracer at up to 1024 texels (every k-th texel of
/// the triangles that do not emit), with the same reference settings as the vertices'.
fn lightmap_error_table(
    a: &GiArgs,
    gs: &GiScene,
    t: &Traced,
    map: &Lightmap,
) -> anyhow::Result<()> {
    let (points, normals) = lightmap_points(gs, map.res);
    let per = points.len() / map.n_triangles().max(1);
    let receivers: Vec<usize> = (0..points.len())
        .filter(|&x| gs.emission[x / per].max_element() <= 0.0)
        .collect();
    let step = receivers.len().div_ceil(1024).max(1);
    let pick: Vec<usize> = receivers.into_iter().step_by(step).collect();
    let (p, n): (Vec<Vec3>, Vec<Vec3>) = pick.iter().map(|&x| (points[x], normals[x])).unzip();
    let t0 = Instant::now();
    let [ra, rb] = half_runs(
        t,
        &p,
        &n,
        a.reference_samples,
        a.seed,
        [0x5eed_0003, 0x5eed_0004],
    );
    let t_ref = t0.elapsed().as_secs_f64();
    let (rd, ri) = average_halves(&ra, &rb);
    let rad: Vec<Vec3> = pick
        .iter()
        .enumerate()
        .map(|(k, &x)| {
            let tri = x / per;
            gs.emission[tri] + gs.albedo[tri] / std::f32::consts::PI * (rd[k] + ri[k])
        })
        .collect();
    let keep = vec![true; pick.len()];
    let of = |v: &[Vec3]| -> Vec<Vec3> { pick.iter().map(|&x| v[x]).collect() };
    println!(
        "
lightmap error vs the path-traced reference ({} of its texels, every {step}th receiver texel; reference {} samples/texel in {:.1} s)",
        pick.len(),
        a.reference_samples,
        t_ref
    );
    println!("| term | lightmap mean ratio | lightmap rel. RMSE |");
    println!("|---|---|---|");
    for (name, est, reference) in [
        ("direct", of(&map.direct), rd),
        ("indirect", of(&map.indirect), ri),
        ("total radiance", of(&map.radiance), rad),
    ] {
        let e = term_error(&est, &reference, &keep);
        println!(
            "| {name} | {:.4} | {:.2} % |",
            e.mean_ratio,
            100.0 * e.rel_rmse
        );
    }
    Ok(())
}

fn write_vertex_csv(path: &Path, v: &[Vec3]) -> anyhow::Result<()> {
    let mut body = String::with_capacity(v.len() * 40 + 16);
    body.push_str("index,r,g,b\n");
    for (i, c) in v.iter().enumerate() {
        body.push_str(&format!("{i},{},{},{}\n", c.x, c.y, c.z));
    }
    prt_io::write_atomically(path, |w| {
        w.write_all(body.as_bytes())
            .map_err(|e| prt_io::IoError::Io {
                path: path.to_path_buf(),
                source: e,
            })
    })?;
    Ok(())
}

/// Errors of one term over the receivers (non-emitting vertices), luminance.
#[derive(Clone, Copy, Debug, Default)]
pub struct TermError {
    /// Mean of the estimate over the mean of the reference.
    pub mean_ratio: f64,
    /// RMS difference over the mean of the reference.
    pub rel_rmse: f64,
}

fn lum(v: Vec3) -> f64 {
    f64::from(prt_scene::luminance(v.to_array()))
}

/// Relative RMSE and mean ratio of `est` against `reference` over `keep`.
pub fn term_error(est: &[Vec3], reference: &[Vec3], keep: &[bool]) -> TermError {
    let (mut se, mut sr, mut sd2, mut n) = (0.0f64, 0.0f64, 0.0f64, 0usize);
    for i in 0..est.len() {
        if !keep[i] {
            continue;
        }
        let (e, r) = (lum(est[i]), lum(reference[i]));
        se += e;
        sr += r;
        sd2 += (e - r) * (e - r);
        n += 1;
    }
    if n == 0 || sr <= 0.0 {
        return TermError::default();
    }
    let mean_r = sr / n as f64;
    TermError {
        mean_ratio: se / sr,
        rel_rmse: (sd2 / n as f64).sqrt() / mean_r,
    }
}

/// The per-vertex reference: direct and indirect irradiance (two half runs with different
/// seeds, averaged; their difference is the reference's own noise).
pub struct VertexReference {
    /// Direct irradiance.
    pub direct: Vec<Vec3>,
    /// Indirect irradiance.
    pub indirect: Vec<Vec3>,
    /// Outgoing radiance `L_e + ρ/π (direct + indirect)`.
    pub radiance: Vec<Vec3>,
    /// The two half runs' (direct, indirect) difference / 2, as a relative RMSE of the average.
    pub noise: [f64; 2],
}

/// The path tracer's irradiance at `points` in two independent half runs of `samples / 2`
/// direct and indirect samples each (seeds `seed ^ streams[0]`, `seed ^ streams[1]`).
fn half_runs(
    t: &Traced,
    points: &[Vec3],
    normals: &[Vec3],
    samples: u32,
    seed: u64,
    streams: [u64; 2],
) -> [Vec<prt_render::IrradianceSplit>; 2] {
    let half = (samples / 2).max(1);
    streams.map(|stream| {
        point_irradiance_area(
            &t.inputs(),
            &t.area,
            points,
            normals,
            &AreaIrradianceConfig {
                direct_samples: half,
                indirect_samples: half,
                seed: seed ^ stream,
                ray_offset: Some(GiConfig::default().eps),
                ..AreaIrradianceConfig::default()
            },
        )
    })
}

/// The mean of two half runs of [`half_runs`]: `(direct, indirect)` per point.
fn average_halves(
    a: &[prt_render::IrradianceSplit],
    b: &[prt_render::IrradianceSplit],
) -> (Vec<Vec3>, Vec<Vec3>) {
    a.iter()
        .zip(b)
        .map(|(x, y)| ((x.direct + y.direct) * 0.5, (x.indirect + y.indirect) * 0.5))
        .unzip()
}

fn vertex_reference(gs: &GiScene, t: &Traced, samples: u32, seed: u64) -> VertexReference {
    let [a, b] = half_runs(
        t,
        &gs.eval_points(),
        &gs.normals,
        samples,
        seed,
        [0x5eed_0001, 0x5eed_0002],
    );
    let (direct, indirect) = average_halves(&a, &b);
    let keep = receivers(gs);
    let half_a: Vec<Vec3> = a.iter().map(|s| s.direct).collect();
    let half_b: Vec<Vec3> = b.iter().map(|s| s.direct).collect();
    let nd = term_error(&half_a, &half_b, &keep).rel_rmse / 2.0;
    let half_a: Vec<Vec3> = a.iter().map(|s| s.indirect).collect();
    let half_b: Vec<Vec3> = b.iter().map(|s| s.indirect).collect();
    let ni = term_error(&half_a, &half_b, &keep).rel_rmse / 2.0;
    let radiance = synthesise(gs, &direct, &indirect);
    VertexReference {
        direct,
        indirect,
        radiance,
        noise: [nd, ni],
    }
}

/// `L_e + ρ/π (direct + indirect)` per vertex (a vertex takes the material of the last
/// triangle using it, as `prt_ifield::gi` does).
fn synthesise(gs: &GiScene, direct: &[Vec3], indirect: &[Vec3]) -> Vec<Vec3> {
    let nv = gs.positions.len();
    let (mut rho, mut le) = (vec![Vec3::ZERO; nv], vec![Vec3::ZERO; nv]);
    for (t, tri) in gs.triangles.iter().enumerate() {
        for &v in tri {
            rho[v as usize] = gs.albedo[t];
            le[v as usize] = gs.emission[t];
        }
    }
    (0..nv)
        .map(|v| le[v] + rho[v] / std::f32::consts::PI * (direct[v] + indirect[v]))
        .collect()
}

/// Vertices that do not emit.
fn receivers(gs: &GiScene) -> Vec<bool> {
    let mut keep = vec![true; gs.positions.len()];
    for (t, tri) in gs.triangles.iter().enumerate() {
        if gs.emission[t].max_element() > 0.0 {
            for &v in tri {
                keep[v as usize] = false;
            }
        }
    }
    keep
}

fn error_table(
    a: &GiArgs,
    gs: &GiScene,
    t: &Traced,
    field: &IntersectionField,
    cfg: &GiConfig,
    sol: &GiSolution,
) -> anyhow::Result<()> {
    let t0 = Instant::now();
    let r = vertex_reference(gs, t, a.reference_samples, a.seed);
    let t_ref = t0.elapsed().as_secs_f64();
    let (bvh_sol, _) = solve_timed(gs, &t.bvh, cfg);
    let keep = receivers(gs);
    println!(
        "\nGI error vs the path-traced reference ({} vertices, {} receivers; reference {} samples/vertex in {:.1} s)",
        gs.positions.len(),
        keep.iter().filter(|&&k| k).count(),
        a.reference_samples,
        t_ref
    );
    println!(
        "| term | i-field mean ratio | i-field rel. RMSE | same estimator, ray-cast: ratio | rel. RMSE | reference noise |"
    );
    println!("|---|---|---|---|---|---|");
    // (term, i-field, same estimator on ray casting, reference, reference noise)
    type Row<'a> = (&'a str, &'a [Vec3], &'a [Vec3], &'a [Vec3], f64);
    let rows: [Row; 3] = [
        (
            "direct",
            &sol.direct,
            &bvh_sol.direct,
            &r.direct,
            r.noise[0],
        ),
        (
            "indirect",
            &sol.indirect,
            &bvh_sol.indirect,
            &r.indirect,
            r.noise[1],
        ),
        (
            "total radiance",
            &sol.radiance,
            &bvh_sol.radiance,
            &r.radiance,
            f64::NAN,
        ),
    ];
    for (name, f, b, rf, noise) in rows {
        let (ef, eb) = (term_error(f, rf, &keep), term_error(b, rf, &keep));
        let noise = if noise.is_nan() {
            "–".to_owned()
        } else {
            format!("{:.2} %", 100.0 * noise)
        };
        println!(
            "| {name} | {:.4} | {:.2} % | {:.4} | {:.2} % | {noise} |",
            ef.mean_ratio,
            100.0 * ef.rel_rmse,
            eb.mean_ratio,
            100.0 * eb.rel_rmse
        );
    }
    if !a.convergence.is_empty() {
        println!("\nconvergence of the indirect term with photon count (i-field queries)");
        println!(
            "| photons | indirect mean ratio | indirect rel. RMSE | photon + gather time (s) |"
        );
        println!("|---|---|---|---|");
        let rays = FieldRays {
            field,
            refine: a.refine,
        };
        for &p in &a.convergence {
            let c = GiConfig { photons: p, ..*cfg };
            let (s, tm) = solve_timed(gs, &rays, &c);
            let e = term_error(&s.indirect, &r.indirect, &keep);
            println!(
                "| {p} | {:.4} | {:.2} % | {:.3} |",
                e.mean_ratio,
                100.0 * e.rel_rmse,
                tm.photons_s + tm.gather_s
            );
        }
    }
    Ok(())
}

fn write_comparison(
    path: &Path,
    a: &GiArgs,
    t: &Traced,
    mesh: &TriangleMesh,
    camera: Camera,
    sol: &GiSolution,
    lightmap: Option<&Lightmap>,
) -> anyhow::Result<()> {
    let n = a.size;
    let colors: Vec<[f32; 3]> = sol.radiance.iter().map(|c| c.to_array()).collect();
    let rc = RasterConfig {
        width: n,
        height: n,
        camera,
        supersample: 2,
        ..RasterConfig::default()
    };
    let raster = |shade: &(dyn Fn(&prt_render::Fragment) -> [f32; 3] + Sync)| {
        render_raster(
            mesh,
            Some(colors.as_slice()),
            &rc,
            &Background::Constant([0.0; 3]),
            shade,
        )
    };
    let per_vertex = raster(&|f| f.color.to_array());
    let lightmapped = match lightmap {
        Some(map) if map.n_triangles() == mesh.triangles.len() => Some(raster(&|f| {
            map.sample(f.triangle_idx as usize, f.bary).to_array()
        })),
        Some(_) => bail!("the lightmap and the rasterised mesh have different triangles"),
        None => None,
    };
    let gi = lightmapped.as_ref().unwrap_or(&per_vertex);
    let pc = PathConfig {
        width: n,
        height: n,
        camera,
        spp: a.reference_spp,
        max_depth: 64,
        seed: a.seed,
        ..PathConfig::default()
    };
    let bar = super::common::progress_bar("reference rows", u64::from(n));
    let reference = render_reference_area(&t.inputs(), &t.area, &pc, &|d, _| {
        bar.set_position(d as u64)
    });
    bar.finish_and_clear();
    let w = n as usize;
    let mut strip = RgbImage {
        width: 3 * n,
        height: n,
        texels: vec![[0.0; 3]; 3 * w * w],
    };
    let (mut sd, mut sv, mut sr) = (0.0f64, 0.0f64, 0.0f64);
    for j in 0..w {
        for i in 0..w {
            let (g, r) = (gi.texels[j * w + i], reference.texels[j * w + i]);
            let row = j * 3 * w;
            strip.texels[row + i] = g;
            strip.texels[row + w + i] = r;
            strip.texels[row + 2 * w + i] = std::array::from_fn(|c| 4.0 * (g[c] - r[c]).abs());
            sd += (lum(Vec3::from(g)) - lum(Vec3::from(r))).abs();
            sv += (lum(Vec3::from(per_vertex.texels[j * w + i])) - lum(Vec3::from(r))).abs();
            sr += lum(Vec3::from(r));
        }
    }
    prt_io::write_png_srgb(path, &strip)?;
    let shown = match lightmap {
        Some(map) => format!("GI (lightmap, {} texels per edge)", map.res),
        None => "GI (per vertex)".to_owned(),
    };
    println!(
        "image: {shown} | path-traced reference ({} spp) | |difference| x 4; mean |difference| / mean reference = {:.2} %; wrote {}",
        a.reference_spp,
        100.0 * sd / sr.max(1e-300),
        path.display()
    );
    if lightmap.is_some() {
        println!(
            "image: the per-vertex GI (Gouraud) against the same reference: {:.2} %",
            100.0 * sv / sr.max(1e-300)
        );
    }
    Ok(())
}

/// The GI rows of `prt bench ifield`: update time of the GI solution on `scene_name` when
/// the light moves and when an object moves (medians of `repeats`), with the ratio to the
/// target of 10 updates per second. Light moves: the field is kept (it holds the light's
/// stale records, which only ever lie in the ceiling's plane for a sideways move); object
/// moves: through a [`prt_ifield::DynamicField`] (global field at rest, a local field of the
/// object under its transform, exact fallback for the lines its rest box invalidated), and
/// for comparison by re-baking the whole field.
pub fn bench_gi_updates(
    scene_name: &str,
    res: u32,
    photons: u32,
    repeats: usize,
) -> anyhow::Result<()> {
    let (scene, mesh) = super::ifield::load_scene(scene_name)?;
    let mut gs = GiScene::from_animated(&scene);
    let cfg = GiConfig {
        photons,
        ..GiConfig::default()
    };
    let bake = |gs: &GiScene| -> anyhow::Result<IntersectionField> {
        let b = prt_ifield::bake(
            &gs.positions,
            &gs.triangles,
            &prt_ifield::IFieldConfig { res, slices: None },
            &|_, _| {},
        )?;
        Ok(IntersectionField::new(&b, &gs.positions, &gs.triangles)?)
    };
    let field = bake(&gs)?;
    let light = scene
        .objects
        .iter()
        .position(|o| o.material.emission.max_element() > 0.0)
        .context("no light")? as u32;
    let movable = scene
        .objects
        .iter()
        .position(|o| o.name.ends_with("box") || o.name == "mesh")
        .unwrap_or(0) as u32;
    let rays = FieldRays {
        field: &field,
        refine: Refine::Cells,
    };
    // The previous query path (corner search), interleaved with the cells as a baseline.
    let corner_rays = FieldRays {
        field: &field,
        refine: Refine::Corners,
    };
    let mut light_times = Vec::new();
    let mut corner_times = Vec::new();
    let (mut direct_s, mut photon_s, mut gather_s) = (Vec::new(), Vec::new(), Vec::new());
    for k in 0..repeats.max(1) + 1 {
        let d = if k % 2 == 0 { 0.05 } else { -0.05 };
        prt_ifield::gi::move_object(
            &mut gs,
            light,
            glam::Affine3A::from_translation(Vec3::new(d, 0.0, 0.0)),
        );
        let t0 = Instant::now();
        let _ = solve_timed(&gs, &corner_rays as &dyn GiRays, &cfg);
        if k > 0 {
            corner_times.push(t0.elapsed().as_secs_f64());
        }
        let t0 = Instant::now();
        let (_, tm) = solve_timed(&gs, &rays as &dyn GiRays, &cfg);
        if k > 0 {
            light_times.push(t0.elapsed().as_secs_f64());
            direct_s.push(tm.direct_s);
            photon_s.push(tm.photons_s);
            gather_s.push(tm.gather_s);
        }
    }
    // Object moves through local fields: the global field of the scene at rest (the light
    // as the light loop left it, back at rest after an even number of moves) and a local
    // field of the object; each move sets the object's accumulated transform and re-solves.
    let tri_range = |o: u32| -> std::ops::Range<u32> {
        let first = gs.object.iter().position(|&x| x == o).unwrap_or(0) as u32;
        let n = gs.object.iter().filter(|&&x| x == o).count() as u32;
        first..first + n
    };
    // The object's own vertices (contiguous), so that its field and box are its own.
    let objs = tri_range(movable);
    let verts = gs.object_vertices(movable);
    let local_pos = gs.positions[verts.clone()].to_vec();
    let local_tris: Vec<[u32; 3]> = gs.triangles[objs.start as usize..objs.end as usize]
        .iter()
        .map(|t| t.map(|v| v - verts.start as u32))
        .collect();
    let lb = prt_ifield::bake(
        &local_pos,
        &local_tris,
        &prt_ifield::IFieldConfig { res, slices: None },
        &|_, _| {},
    )?;
    let local = prt_ifield::LocalField::new(&lb, &local_pos, &local_tris, objs.start)?;
    let mut dynamic =
        prt_ifield::DynamicField::new(bake(&gs)?, &gs.positions, &gs.triangles, vec![local])?;
    let mut placed = glam::Affine3A::IDENTITY;
    let (mut local_times, mut local_solve_s, mut first_move_s) = (Vec::new(), Vec::new(), 0.0);
    let mut fallback = 0.0;
    for k in 0..repeats.max(1) + 1 {
        let d = if k % 2 == 0 { 0.05 } else { -0.05 };
        let step = glam::Affine3A::from_translation(Vec3::new(0.0, 0.0, d));
        prt_ifield::gi::move_object(&mut gs, movable, step);
        placed = step * placed;
        let t0 = Instant::now();
        dynamic.set_transform(0, placed)?;
        let moved = t0.elapsed().as_secs_f64();
        let (_, tm) = solve_timed(&gs, &dynamic as &dyn GiRays, &cfg);
        if k == 0 {
            // The first move scan-converts the object's rest box (invalid lines) once.
            first_move_s = moved;
            let lights = gs.lights();
            let (n, fb) = (
                std::sync::atomic::AtomicU64::new(0),
                std::sync::atomic::AtomicU64::new(0),
            );
            let small = GiConfig {
                photons: cfg.photons.min(4096),
                ..cfg
            };
            let _ = prt_ifield::gi::trace_photons(&gs, &lights, &small, &|r| {
                let (h, f) = dynamic.first_hit_traced(r, f32::INFINITY);
                n.fetch_add(1, std::sync::atomic::Ordering::Relaxed);
                fb.fetch_add(u64::from(f), std::sync::atomic::Ordering::Relaxed);
                h.map(|h| (h.triangle, h.t))
            });
            fallback = fb.into_inner() as f64 / n.into_inner().max(1) as f64;
        } else {
            local_times.push(t0.elapsed().as_secs_f64());
            local_solve_s.push(tm.total_s());
        }
    }
    let mut object_times = Vec::new();
    let mut bake_s = Vec::new();
    for k in 0..repeats.max(1) {
        let d = if k % 2 == 0 { 0.05 } else { -0.05 };
        prt_ifield::gi::move_object(
            &mut gs,
            movable,
            glam::Affine3A::from_translation(Vec3::new(0.0, 0.0, d)),
        );
        let t0 = Instant::now();
        let f = bake(&gs)?;
        bake_s.push(t0.elapsed().as_secs_f64());
        let r = FieldRays {
            field: &f,
            refine: Refine::Cells,
        };
        let _ = solve_timed(&gs, &r, &cfg);
        object_times.push(t0.elapsed().as_secs_f64());
    }
    let (tl, to, tlo) = (
        median(light_times),
        median(object_times),
        median(local_times),
    );
    println!(
        "\nGI updates on {scene_name} ({} vertices, {photons} photons, {} light samples, {} gather rays per vertex, field res {res}; medians of {repeats}; target >= 10 updates/s)",
        gs.positions.len(),
        cfg.light_samples,
        cfg.gather
    );
    println!("| update | time (ms) | updates/s | ratio to target | parts |");
    println!("|---|---|---|---|---|");
    println!(
        "| light moves | {:.1} | {:.2} | {:.2}x | direct {:.1} ms, photons {:.1} ms, gather {:.1} ms |",
        1e3 * tl,
        1.0 / tl,
        0.1 / tl,
        1e3 * median(direct_s),
        1e3 * median(photon_s),
        1e3 * median(gather_s)
    );
    let tc = median(corner_times);
    println!(
        "| light moves (corner search, the previous path; interleaved) | {:.1} | {:.2} | {:.2}x | cells are {:.2}x faster |",
        1e3 * tc,
        1.0 / tc,
        0.1 / tc,
        tc / tl
    );
    println!(
        "| object moves (local field + solve) | {:.1} | {:.2} | {:.2}x | solve {:.1} ms; first move {:.1} ms (invalid lines {} of {}); photon rays falling back {:.1} % |",
        1e3 * tlo,
        1.0 / tlo,
        0.1 / tlo,
        1e3 * median(local_solve_s),
        1e3 * first_move_s,
        dynamic.n_invalid(),
        dynamic.global().space().n_lines(),
        100.0 * fallback
    );
    println!(
        "| object moves (re-bake + solve) | {:.1} | {:.2} | {:.2}x | bake {:.1} ms |",
        1e3 * to,
        1.0 / to,
        0.1 / to,
        1e3 * median(bake_s)
    );
    let _ = mesh;
    Ok(())
}
