//! `prt bench biscale [--rtt F.rtt] [--mesh M]`: frames per second of `prt biscale`'s CPU
//! pipeline at 640×480 for each shading path (RTT lobes = eq. 4.5, full RTT rotation,
//! normal map = eq. 4.6) on the 51×51 cloth and on a skinned mesh (the armadillo from
//! `PRT_SHARED_DATA` by default), beside the dissertation's figures (2006 hardware) and this
//! project's targets. Medians of whole frames: pose + tangents, per-vertex SHEXP `g` and
//! `f = g ⋆ L`, rasterisation and per-pixel shading (the PNG encoding is not timed). Each
//! scene also times the RTT-lobes path by the general-purpose reference path it replaced
//! (`prt_render` rasteriser and shading hook, scalar `shade_pixel`, scalar per-vertex
//! kernels in mesh order), interleaved with the rest, and checks both give the same bits.
//! Where a GPU adapter exists, a `gpu` row runs the same frame with the per-pixel eq. 4.5 on
//! the GPU (`prt_gpu::GpuBiscale`: the CPU poses, lights the vertices and rasterises; the
//! shade time includes the upload of mesh, `f` and pixels and the readback), and its image
//! is compared with the CPU's; a `gpu raster` row lets the GPU rasterise the receiver too
//! (`GpuBiscale::render`: eq. 4.5 in the fragment shader, read back; the drawn spheres are
//! not drawn there). On lavapipe (a software adapter) both rows measure the CPU.

use std::path::PathBuf;
use std::time::Instant;

use anyhow::Context;
use prt_biscale::frame::{Material, ShadePath};
use prt_biscale::pipeline::{LitFrame, Pipeline, StageMs, builtin_materials};

use super::biscale::{build_scene, load_env, load_material, shared_data};
use super::common::{in_range, median};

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

/// The default material: the first built-in one (weave / Ashikhmin–Shirley), synthesised
/// and fitted in memory at 4 bands.
fn default_material(n_lobes: usize) -> Material {
    builtin_materials(n_lobes, 4, 1).swap_remove(0).material
}

/// One timed row: a shading path, by the fast frame path or by the general-purpose
/// reference path (`Pipeline::light_frame_with(t, true)` + `Pipeline::render_reference`).
#[derive(Clone, Copy)]
struct Row {
    path: ShadePath,
    reference: bool,
    gpu: bool,
    gpu_raster: bool,
}

/// Right-handed look-at with `prt_render::CameraRig`'s basis and a perspective projection
/// with wgpu's depth range 0..1.
fn view_proj(cam: &prt_scene::Camera, aspect: f32) -> glam::Mat4 {
    use glam::Vec4;
    let f = (cam.target - cam.eye).normalize();
    let s = f.cross(cam.up).normalize();
    let u = s.cross(f);
    let e = cam.eye;
    let view = glam::Mat4::from_cols(
        Vec4::new(s.x, u.x, -f.x, 0.0),
        Vec4::new(s.y, u.y, -f.y, 0.0),
        Vec4::new(s.z, u.z, -f.z, 0.0),
        Vec4::new(-s.dot(e), -u.dot(e), f.dot(e), 1.0),
    );
    let d = (cam.target - cam.eye).length();
    let (near, far) = (0.01 * d, 20.0 * d);
    let h = 1.0 / (0.5 * cam.vfov_deg.to_radians()).tan();
    let r = far / (near - far);
    let proj = glam::Mat4::from_cols(
        Vec4::new(h / aspect, 0.0, 0.0, 0.0),
        Vec4::new(0.0, h, 0.0, 0.0),
        Vec4::new(0.0, 0.0, r, -1.0),
        Vec4::new(0.0, 0.0, r * near, 0.0),
    );
    proj * view
}

/// The GPU side of the `gpu` rows: the device, the material's lobes on it, its normal map
/// as one lobe per texel (`Material::normal_map_lobes`, eq. 4.6 through the same pass),
/// and the rows' own raster target.
struct GpuRow {
    gpu: prt_gpu::GpuContext,
    pass: prt_gpu::GpuBiscale,
    normal_map: prt_gpu::GpuBiscale,
    target: std::sync::Mutex<prt_biscale::render::RasterTarget>,
}

/// The lobes of `l` as the GPU pass takes them.
fn gpu_lobes(l: &prt_biscale::lobes::LobeRtt) -> Result<prt_gpu::GpuLobes<'_>, String> {
    let prt_biscale::btf::DirSampling::EqualArea { n_theta, n_phi } = l.view else {
        return Err("the GPU pass takes equal-area view bins only".into());
    };
    Ok(prt_gpu::GpuLobes {
        res_u: l.res_u,
        res_v: l.res_v,
        n_theta,
        n_phi,
        n_bands: l.n_bands,
        n_lobes: l.n_lobes,
        axes: &l.axes,
        zh: &l.zh,
    })
}

impl GpuRow {
    /// A device and the lobes uploaded, or why not (printed as a skip).
    fn new(material: &Material) -> Result<GpuRow, String> {
        let gpu = prt_gpu::GpuContext::new_headless().map_err(|e| e.to_string())?;
        let pass = prt_gpu::GpuBiscale::new(&gpu, &gpu_lobes(&material.lobes)?)
            .map_err(|e| e.to_string())?;
        let nm = material.normal_map_lobes();
        let normal_map =
            prt_gpu::GpuBiscale::new(&gpu, &gpu_lobes(&nm)?).map_err(|e| e.to_string())?;
        Ok(GpuRow {
            gpu,
            pass,
            normal_map,
            target: Default::default(),
        })
    }

    /// The pass of `path` (lobes or normal map; the full-RTT rotation has none).
    fn pass(&self, path: ShadePath) -> anyhow::Result<&prt_gpu::GpuBiscale> {
        match path {
            ShadePath::Lobes => Ok(&self.pass),
            ShadePath::NormalMap => Ok(&self.normal_map),
            ShadePath::RttRotation => anyhow::bail!("the full-RTT rotation has no GPU pass"),
        }
    }

    /// The receiver rasterised and shaded on the GPU (eq. 4.5 per fragment, with the lobes
    /// of `path`); the raster stage times nothing (it is part of the one render pass, timed
    /// as shade).
    fn render_raster(
        &self,
        path: ShadePath,
        f: &mut LitFrame,
        camera: &prt_scene::Camera,
        w: u32,
        h: u32,
    ) -> anyhow::Result<prt_scene::RgbImage> {
        let t1 = Instant::now();
        f.ms.raster = 0.0;
        let rec = &f.posed.receiver;
        let (Some(tangents), Some(uvs)) = (&rec.tangents, &rec.uvs) else {
            anyhow::bail!("the receiver has no tangents or UVs");
        };
        let out = self.pass(path)?.render(
            &self.gpu,
            &prt_gpu::BiscaleFrame {
                positions: &rec.positions,
                normals: &rec.normals,
                tangents,
                uvs,
                triangles: &rec.triangles,
                f: &f.lighting.f,
                pixels: &[],
                eye: camera.eye,
            },
            view_proj(camera, w as f32 / h as f32),
            w,
            h,
        )?;
        f.ms.shade = t1.elapsed().as_secs_f64() * 1e3;
        Ok(prt_scene::RgbImage {
            width: w,
            height: h,
            texels: out.radiance,
        })
    }

    /// The receiver's pixels of `f` shaded on the GPU (eq. 4.5 with the lobes of `path`),
    /// everything else black.
    fn render(
        &self,
        path: ShadePath,
        f: &mut LitFrame,
        camera: &prt_scene::Camera,
        w: u32,
        h: u32,
    ) -> anyhow::Result<prt_scene::RgbImage> {
        let t0 = Instant::now();
        let mut target = self.target.lock().unwrap_or_else(|e| e.into_inner());
        prt_biscale::render::rasterize(&f.mesh, camera, w, h, &mut target);
        f.ms.raster = t0.elapsed().as_secs_f64() * 1e3;
        let t1 = Instant::now();
        let rec = &f.posed.receiver;
        let n_rec = rec.triangles.len() as u32;
        let pixels: Vec<prt_gpu::GpuPixel> = target
            .tri
            .iter()
            .zip(&target.bary)
            .map(|(&t, &b)| {
                if t < n_rec {
                    prt_gpu::GpuPixel::new(t, b)
                } else {
                    prt_gpu::GpuPixel::default()
                }
            })
            .collect();
        let (Some(tangents), Some(uvs)) = (&rec.tangents, &rec.uvs) else {
            anyhow::bail!("the receiver has no tangents or UVs");
        };
        let texels = self.pass(path)?.shade(
            &self.gpu,
            &prt_gpu::BiscaleFrame {
                positions: &rec.positions,
                normals: &rec.normals,
                tangents,
                uvs,
                triangles: &rec.triangles,
                f: &f.lighting.f,
                pixels: &pixels,
                eye: camera.eye,
            },
        )?;
        f.ms.shade = t1.elapsed().as_secs_f64() * 1e3;
        Ok(prt_scene::RgbImage {
            width: w,
            height: h,
            texels,
        })
    }
}

/// One frame of `row` at time `t`.
fn frame(
    pipe: &Pipeline,
    gpu: Option<&GpuRow>,
    row: Row,
    t: f32,
    camera: &prt_scene::Camera,
    w: u32,
    h: u32,
) -> anyhow::Result<(StageMs, prt_scene::RgbImage, Vec<f32>)> {
    let mut f = pipe.light_frame_with(t, row.reference);
    let img = if row.gpu_raster {
        gpu.context("a gpu row without a device")?
            .render_raster(row.path, &mut f, camera, w, h)?
    } else if row.gpu {
        gpu.context("a gpu row without a device")?
            .render(row.path, &mut f, camera, w, h)?
    } else if row.reference {
        pipe.render_reference(&mut f, row.path, camera, w, h)
    } else {
        pipe.render(&mut f, row.path, camera, w, h)
    };
    Ok((f.ms, img, f.lighting.f))
}

/// `|gpu − cpu|` per covered receiver pixel (largest channel) over the mean CPU pixel:
/// median and maximum; pixels the GPU did not shade (spheres, background) are skipped.
fn gpu_parity(gpu: &prt_scene::RgbImage, cpu: &prt_scene::RgbImage) -> (f64, f64, usize) {
    let covered: Vec<usize> = (0..gpu.texels.len())
        .filter(|&i| gpu.texels[i] != [0.0; 3])
        .collect();
    let mean = covered
        .iter()
        .map(|&i| cpu.texels[i].iter().map(|&x| x as f64).sum::<f64>() / 3.0)
        .sum::<f64>()
        / covered.len().max(1) as f64;
    let mut d: Vec<f64> = covered
        .iter()
        .map(|&i| {
            (0..3)
                .map(|k| (gpu.texels[i][k] as f64 - cpu.texels[i][k] as f64).abs())
                .fold(0.0, f64::max)
                / mean.max(1e-12)
        })
        .collect();
    d.sort_by(f64::total_cmp);
    let med = d.get(d.len() / 2).copied().unwrap_or(0.0);
    (med, d.last().copied().unwrap_or(0.0), covered.len())
}

/// Median stage times and whole-frame milliseconds of each row, frames interleaved across
/// the rows (frame k of every row before frame k + 1), so that load from other processes
/// falls on all rows alike; row `i` runs `frames[i]` frames. Also whether each reference
/// row's first frame (image and per-vertex lighting) equals the fast row's of its path bit
/// for bit, and each GPU row's parity with the CPU row of its path on frame 0
/// ([`gpu_parity`]; `None` for CPU rows).
type Measured = (
    Vec<(StageMs, f64)>,
    Vec<bool>,
    Vec<Option<(f64, f64, usize)>>,
);

fn measure(
    pipe: &Pipeline,
    gpu: Option<&GpuRow>,
    rows: &[Row],
    frames: &[usize],
    w: u32,
    h: u32,
) -> anyhow::Result<Measured> {
    let period = pipe.scene.period();
    let first = pipe.light_frame(0.0);
    let camera = pipe.camera(&first, w, h);
    let warm = rows
        .iter()
        .map(|&r| frame(pipe, gpu, r, 0.0, &camera, w, h))
        .collect::<anyhow::Result<Vec<_>>>()?;
    let parity = rows
        .iter()
        .enumerate()
        .map(|(g, row)| {
            if !row.gpu {
                return None;
            }
            let c = rows
                .iter()
                .position(|r| !r.gpu && !r.reference && r.path == row.path)?;
            Some(gpu_parity(&warm[g].1, &warm[c].1))
        })
        .collect();
    let same = rows
        .iter()
        .zip(&warm)
        .filter(|(r, _)| r.reference)
        .map(|(r, (_, img, f))| {
            rows.iter().zip(&warm).any(|(q, (_, qi, qf))| {
                !q.reference && !q.gpu && q.path == r.path && qi.texels == img.texels && qf == f
            })
        })
        .collect();
    let n = frames.iter().copied().max().unwrap_or(0);
    let mut all = vec![Vec::new(); rows.len()];
    let mut wall = vec![Vec::new(); rows.len()];
    for k in 0..n {
        for (i, &row) in rows.iter().enumerate() {
            if k >= frames[i] {
                continue;
            }
            let t0 = Instant::now();
            let t = period * k as f32 / frames[i] as f32;
            let (ms, img, _) = frame(pipe, gpu, row, t, &camera, w, h)?;
            std::hint::black_box(&img);
            wall[i].push(t0.elapsed().as_secs_f64() * 1e3);
            all[i].push(ms);
        }
    }
    let rows = all
        .iter()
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
        .collect();
    Ok((rows, same, parity))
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
    let gpu = match GpuRow::new(&material) {
        Ok(g) => {
            println!("gpu row: {}", g.gpu.describe());
            Some(g)
        }
        Err(e) => {
            println!("skipped: the gpu row ({e})");
            None
        }
    };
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
        let pipe = Pipeline::new(scene, vec![material.clone()], env.clone())
            .with_context(|| format!("lighting from {}", env_path.display()))?;
        let mut rows: Vec<Row> = ShadePath::ALL
            .iter()
            .map(|&path| Row {
                path,
                reference: false,
                gpu: false,
                gpu_raster: false,
            })
            .collect();
        rows.push(Row {
            path: ShadePath::Lobes,
            reference: true,
            gpu: false,
            gpu_raster: false,
        });
        if gpu.is_some() {
            for path in [ShadePath::Lobes, ShadePath::NormalMap] {
                for gpu_raster in [false, true] {
                    rows.push(Row {
                        path,
                        reference: false,
                        gpu: true,
                        gpu_raster,
                    });
                }
            }
        }
        let counts: Vec<usize> = rows
            .iter()
            .map(|r| {
                if r.path == ShadePath::RttRotation {
                    (args.frames / 3).max(2)
                } else {
                    args.frames
                }
            })
            .collect();
        let (results, same, parity) =
            measure(&pipe, gpu.as_ref(), &rows, &counts, args.width, args.height)?;
        let fast_lobes = 1e3 / results[0].1.max(1e-9);
        for (row, (ms, wall)) in rows.iter().zip(results) {
            let fps = 1e3 / wall.max(1e-9);
            let (paper, target) = if row.reference || row.gpu {
                ("—", None)
            } else {
                published(kind, row.path)
            };
            let name = if row.gpu {
                format!(
                    "{} on the GPU ({}; {})",
                    row.path.name(),
                    gpu.as_ref().map_or("", |g| if g.gpu.is_software() {
                        "software adapter: CPU numbers"
                    } else {
                        "hardware adapter"
                    }),
                    if row.gpu_raster {
                        "GPU raster of the receiver only, upload, render and readback timed as shade"
                    } else {
                        "host raster, upload and readback timed as shade"
                    }
                )
            } else if row.reference {
                format!(
                    "{} (reference path: prt_render + scalar; fast path {:.2}x)",
                    row.path.name(),
                    fast_lobes / fps
                )
            } else {
                row.path.name().to_string()
            };
            println!(
                "| {label} | {n_vertices} | {name} | {:.2} | {:.2} | {:.2} | {:.2} | {wall:.2} | {fps:.1} | {paper} | {} | {} |",
                ms.pose,
                ms.vertex,
                ms.raster,
                ms.shade,
                target.map_or("—".into(), |t| format!("≥ {t}")),
                target.map_or("—".into(), |t| format!("{:.2}", fps / t)),
            );
        }
        println!(
            "{label}: fast path and reference path give the same bits (image and per-vertex f of frame 0): {}",
            if same.iter().all(|&s| s) { "yes" } else { "NO" }
        );
        let raster_note = " (the max includes edge pixels and pixels where the CPU frame shows a sphere or the background: the GPU raster draws the receiver only)";
        for (row, p) in rows.iter().zip(&parity) {
            if let Some((med, max, n)) = p {
                let (what, note) = if row.gpu_raster {
                    ("gpu raster", raster_note)
                } else {
                    ("gpu", "")
                };
                let path = row.path.name();
                println!(
                    "{label}: {path} {what} vs cpu {path} image of frame 0, {n} receiver pixels: |gpu - cpu| / mean pixel median {med:.2e}, max {max:.2e}{note}"
                );
            }
        }
    }
    Ok(())
}
