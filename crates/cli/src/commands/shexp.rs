//! `prt shexp`: the SHEXP demo on a dynamic scene. Per frame it poses the meshes and
//! their sphere sets, shades every vertex with SHEXP (or a baseline), rasterizes the
//! result into a PNG, and records timings; at a few frames it measures every method
//! against ray-cast ground truth.
//!
//! Outputs in `--out DIR`: `frame_NNNN.png`, `timings.csv` (one row per frame),
//! `accuracy.csv` (one row per method and truth frame) and `summary.md`.

use anyhow::{Context, bail};
use glam::Vec3;
use prt_deform::scenes::{BendConfig, MovingObjectsConfig, bending, moving_objects, mvc_deform};
use prt_deform::{PointBinding, bind_points, pose_points, pose_scene, radius_scale};
use prt_geom::Sphere;
use prt_render::{Background, RasterConfig, frame_bounds, render_raster};
use prt_scene::TriangleMesh;
use prt_scene::{AnimatedScene as DemoScene, Motion};
use prt_sh::{ExpMethod, Window};
use prt_shexp::{
    FrameContext, ShLighting, ShadeMethod, VisibilityMethod,
    frame::shade_frame_with_logs,
    selfvis::{SelfVisibilityBake, SelfVisibilityConfig, bake_self_visibility},
    shade_frame,
    truth::{TruthConfig, projected_visibility, raytrace_mesh, raytrace_spheres},
};
use prt_sphereset::{OctreeConfig, SphereSet, VariationalConfig, fit_octree, fit_variational};
use std::io::Write;
use std::path::{Path, PathBuf};
use std::time::Instant;

/// The scenes `prt shexp` knows by name.
#[derive(Clone, Copy, Debug, PartialEq, Eq, clap::ValueEnum)]
pub enum SceneName {
    /// Bunny, teapot and elephant moving rigidly over a ground plane.
    MovingObjects,
    /// The elephant skinned to a 3-bone chain, swaying (linear blend skinning).
    Bending,
    /// The elephant deformed by a twist-and-wave field, spheres bound by mean value coordinates.
    MvcDeform,
}

/// Shading method of `prt shexp`.
#[derive(Clone, Copy, Debug, PartialEq, Eq, clap::ValueEnum)]
pub enum MethodArg {
    /// SHEXP with the optimal linear exponentiation (OL).
    Ol,
    /// SHEXP with OL plus scaling and squaring (HYB, T = 0.25).
    Hyb,
    /// SHEXP with OL where ‖f̂‖ ≤ 1.5 and squaring beyond it (HYB, T = 1.5): OL with its fallback.
    OlFallback,
    /// SHEXP with a 4-term product series and as many squarings as keep ‖f̂‖/2^s ≤ 1 (PS*).
    Ps,
    /// SHEXP with a 4-term product series and always 2 squarings (the paper's PS*-2;
    /// diverges on heavily occluded receivers).
    Ps2,
    /// SHEXP with the exact (eigen) exponentiation: slow reference.
    Exact,
    /// One SH product per blocker sphere (shadow-fields baseline).
    Products,
    /// Unshadowed irradiance times sphere ambient occlusion.
    Ao,
    /// No shadows.
    Unshadowed,
}

impl MethodArg {
    fn shade_method(self) -> ShadeMethod {
        use VisibilityMethod::*;
        match self {
            MethodArg::Ol => ShadeMethod::Visibility(Shexp(ExpMethod::Ol)),
            MethodArg::Hyb => ShadeMethod::Visibility(Shexp(ExpMethod::Hyb { threshold: 0.25 })),
            MethodArg::OlFallback => {
                ShadeMethod::Visibility(Shexp(ExpMethod::Hyb { threshold: 1.5 }))
            }
            MethodArg::Ps => ShadeMethod::Visibility(Shexp(ExpMethod::PsAdaptive {
                terms: 4,
                threshold: 1.0,
            })),
            MethodArg::Ps2 => ShadeMethod::Visibility(Shexp(ExpMethod::PsStar {
                terms: 4,
                squarings: 2,
            })),
            MethodArg::Exact => ShadeMethod::Visibility(Shexp(ExpMethod::Exact)),
            MethodArg::Products => ShadeMethod::Visibility(Products),
            MethodArg::Ao => ShadeMethod::AmbientOcclusion,
            MethodArg::Unshadowed => ShadeMethod::Visibility(Unshadowed),
        }
    }
}

/// Arguments of `prt shexp`.
#[derive(clap::Args, Debug)]
#[command(
    long_about = "Runs SHEXP soft shadows (Ren et al. 2006) on a built-in dynamic scene: sphere \
sets are fitted to each moving object in its rest pose, carried by its motion (rigid, skinned, or mean \
value coordinates), and every vertex of every object and of the ground is shaded each frame under the \
environment's windowed SH lighting. Writes PNG frames, per-frame timings and an accuracy summary against \
ray-cast ground truth (against the culled spheres and against the true meshes)."
)]
pub struct Args {
    /// Built-in scene.
    #[arg(long, value_enum, default_value = "moving-objects")]
    pub scene: SceneName,
    /// Environment map (lat-long EXR or HDR).
    #[arg(long, default_value = "assets/env/studio_512x256.exr")]
    pub env: PathBuf,
    /// SH band count n (n² coefficients), 2 to 8.
    #[arg(long, default_value_t = 4)]
    pub bands: usize,
    /// Shading method of the frames.
    #[arg(long, value_enum, default_value = "hyb")]
    pub method: MethodArg,
    /// Number of frames, evenly spaced over one period of the scene's motion.
    #[arg(long, default_value_t = 24)]
    pub frames: usize,
    /// Spheres fitted to each moving object (variational; octree if that fails).
    #[arg(long, default_value_t = 32)]
    pub spheres: usize,
    /// Frames at which every method is measured against ray-cast ground truth (0 = none).
    #[arg(long, default_value_t = 2)]
    pub truth_frames: usize,
    /// Receivers sampled for the ground truth (every k-th vertex).
    #[arg(long, default_value_t = 1500)]
    pub truth_receivers: usize,
    /// Rays per receiver for the ground truth.
    #[arg(long, default_value_t = 1024)]
    pub truth_samples: usize,
    /// Image width in pixels.
    #[arg(long, default_value_t = 480)]
    pub width: u32,
    /// Image height in pixels.
    #[arg(long, default_value_t = 320)]
    pub height: u32,
    /// Diffuse albedo of every surface.
    #[arg(long, default_value_t = 0.7)]
    pub albedo: f32,
    /// Exposure in stops applied before sRGB encoding; by default chosen on the first frame so
    /// that the 95th percentile of the vertex radiance maps to 0.9.
    #[arg(long)]
    pub exposure: Option<f32>,
    /// Hierarchical culling: cut a sphere tree per receiver cluster with per-band ratio
    /// vectors (SHEXP methods only; rebuilt every frame).
    #[arg(long)]
    pub hierarchy: bool,
    /// Bake the exact self-visibility of rigid objects (as SH logs) and use it instead of
    /// their own spheres for their own receivers.
    #[arg(long)]
    pub self_visibility: bool,
    /// Rays per vertex of the self-visibility bake.
    #[arg(long, default_value_t = 1024)]
    pub self_visibility_samples: usize,
    /// Output folder (created if missing).
    #[arg(long)]
    pub out: PathBuf,
}

/// A scene object with its sphere set (none for the static ground).
struct Blocker {
    object: usize,
    rest_centres: Vec<Vec3>,
    radii: Vec<f32>,
    binding: PointBinding,
}

fn load_demo_mesh(path: &str) -> anyhow::Result<TriangleMesh> {
    prt_io::load_mesh(path)
        .with_context(|| format!("loading the demo mesh {path} (run prt from the repository root)"))
}

fn build_scene(name: SceneName) -> anyhow::Result<DemoScene> {
    let elephant = || load_demo_mesh("assets/meshes/elephant.off");
    let mut scene = match name {
        SceneName::MovingObjects => {
            let meshes = prt_deform::scenes::DEMO_MESHES
                .iter()
                .map(|p| {
                    Ok((
                        Path::new(p)
                            .file_stem()
                            .unwrap_or_default()
                            .to_string_lossy()
                            .into_owned(),
                        load_demo_mesh(p)?,
                    ))
                })
                .collect::<anyhow::Result<Vec<_>>>()?;
            // Closer orbits than the default, so that the objects shadow each other.
            let config = MovingObjectsConfig {
                object_size: 0.75,
                orbit_step: 1.1,
                ground_cells: 96,
                ..MovingObjectsConfig::default()
            };
            moving_objects(&meshes, &config)
        }
        SceneName::Bending => bending("elephant", &elephant()?, &BendConfig::default()),
        SceneName::MvcDeform => mvc_deform("elephant", &elephant()?, &BendConfig::default()),
    };
    // Scenes of one object get a ground to receive its shadow.
    if !scene
        .objects
        .iter()
        .any(|o| matches!(o.motion, Motion::Static))
    {
        let (lo, hi) = scene.objects[0]
            .mesh
            .bounding_box()
            .unwrap_or((Vec3::splat(-1.0), Vec3::ONE));
        let half = 1.5 * (hi - lo).max_element();
        scene.objects.push(prt_scene::SceneObject {
            name: "ground".into(),
            mesh: prt_scene::ground_grid(glam::Vec3::ZERO, half, 128),
            material: prt_scene::Material::default(),
            motion: Motion::Static,
        });
    }
    Ok(scene)
}

fn fit_spheres(mesh: &TriangleMesh, n: usize, name: &str) -> anyhow::Result<SphereSet> {
    let config = VariationalConfig {
        n_spheres: n,
        ..VariationalConfig::default()
    };
    match fit_variational(mesh, &config, &|_, _| {}) {
        Ok(s) => Ok(s),
        Err(e) => {
            eprintln!("  {name}: variational fit failed ({e}); using the octree sphere set");
            fit_octree(
                mesh,
                &OctreeConfig {
                    n_spheres: n,
                    ..OctreeConfig::default()
                },
            )
            .map_err(|e| anyhow::anyhow!("fitting spheres to {name}: {e}"))
        }
    }
}

/// Runs `prt shexp`.
pub fn run(args: &Args) -> anyhow::Result<()> {
    if !(2..=prt_sh::MAX_BANDS).contains(&args.bands) {
        bail!(
            "--bands must be between 2 and {}, got {}",
            prt_sh::MAX_BANDS,
            args.bands
        );
    }
    if args.frames == 0 || args.spheres == 0 || args.width == 0 || args.height == 0 {
        bail!("--frames, --spheres, --width and --height must be positive");
    }
    if args.truth_frames > 0 && (args.truth_samples == 0 || args.truth_receivers == 0) {
        bail!("--truth-samples and --truth-receivers must be positive (or --truth-frames 0)");
    }
    if args.self_visibility && args.self_visibility_samples == 0 {
        bail!("--self-visibility-samples must be positive");
    }
    if args.frames > 100_000 || args.spheres > 4096 || args.truth_samples > 1 << 20 {
        bail!("--frames (≤ 100000), --spheres (≤ 4096) or --truth-samples (≤ 2^20) is too large");
    }
    if u64::from(args.width) * u64::from(args.height) * 4 > super::render::MAX_RASTER_SAMPLES {
        bail!(
            "{}x{} is too large for the rasterizer (2× supersampling)",
            args.width,
            args.height
        );
    }
    if !(args.albedo.is_finite() && (0.0..=1.0).contains(&args.albedo)) {
        bail!("--albedo must be in 0..=1, got {}", args.albedo);
    }
    std::fs::create_dir_all(&args.out)
        .with_context(|| format!("creating {}", args.out.display()))?;
    let t_setup = Instant::now();
    let env = prt_io::load_environment(&args.env, prt_io::Layout::Auto)
        .with_context(|| format!("loading {}", args.env.display()))?;
    let lighting = ShLighting::from_rgb(
        &prt_envmap::project_sh(&env, args.bands).to_rgb(),
        Window::shexp_default(args.bands),
    );
    let ctx = FrameContext::new(lighting.clone());
    let scene = build_scene(args.scene)?;
    eprintln!(
        "scene {:?}: {} objects, fitting {} spheres per moving object",
        args.scene,
        scene.objects.len(),
        args.spheres
    );
    let mut blockers = Vec::new();
    for (i, o) in scene.objects.iter().enumerate() {
        if matches!(o.motion, Motion::Static) {
            continue;
        }
        let t = Instant::now();
        let set = fit_spheres(&o.mesh, args.spheres, &o.name)?;
        let rest_centres: Vec<Vec3> = set.spheres.iter().map(|s| s.center).collect();
        let radii: Vec<f32> = set.spheres.iter().map(|s| s.radius).collect();
        let binding = bind_points(o, &rest_centres, Some(&radii));
        eprintln!(
            "  {}: {} spheres in {:.2} s",
            o.name,
            set.len(),
            t.elapsed().as_secs_f64()
        );
        blockers.push(Blocker {
            object: i,
            rest_centres,
            radii,
            binding,
        });
    }
    if args.self_visibility && args.hierarchy {
        bail!("--self-visibility and --hierarchy cannot be combined yet");
    }
    let selfvis = if args.self_visibility {
        Some(SelfVis::bake(&scene, &ctx, args.self_visibility_samples)?)
    } else {
        None
    };
    let n_vertices: usize = scene.objects.iter().map(|o| o.mesh.positions.len()).sum();
    let all_members = members_of(&scene, &(0..n_vertices).collect::<Vec<_>>());
    let setup_s = t_setup.elapsed().as_secs_f64();
    let n_spheres: usize = blockers.iter().map(|b| b.radii.len()).sum();

    let truth_at: Vec<usize> = if args.truth_frames == 0 {
        Vec::new()
    } else {
        (0..args.truth_frames.min(args.frames))
            .map(|k| k * args.frames / args.truth_frames.min(args.frames))
            .collect()
    };
    let method = args.method.shade_method();
    let mut timings = String::from("frame,t_s,n_receivers,n_spheres,pose_ms,shade_ms,raster_ms\n");
    let mut accuracy =
        String::from("frame,method,rel_rms_vs_mesh,rel_rms_vs_spheres,mean_ratio_vs_mesh\n");
    let mut shade_times = Vec::new();
    let mut camera = None;
    let bar = super::render::progress_bar("frames", args.frames as u64);
    for frame in 0..args.frames {
        let t = scene.period * frame as f32 / args.frames as f32;
        let t0 = Instant::now();
        let posed = pose_scene(&scene, t);
        let (spheres, owners) = pose_spheres(&scene, &blockers, &posed, t);
        let merged = merge(&scene, &posed);
        let pose_ms = t0.elapsed().as_secs_f64() * 1e3;
        let t1 = Instant::now();
        let mut radiance = vec![[0.0f32; 3]; merged.positions.len()];
        match method {
            ShadeMethod::Visibility(VisibilityMethod::Shexp(exp)) if args.hierarchy => {
                prt_shexp::hierarchy::shade_frame_hierarchical(
                    &ctx,
                    exp,
                    &merged.positions,
                    &merged.normals,
                    &spheres,
                    &prt_shexp::hierarchy::HierarchyConfig::default(),
                    &mut radiance,
                );
            }
            _ => match &selfvis {
                Some(sv) => shade_with_self_visibility(
                    &ctx,
                    method,
                    &scene,
                    sv,
                    t,
                    &merged.positions,
                    &merged.normals,
                    &all_members,
                    &spheres,
                    &owners,
                    &mut radiance,
                ),
                None => shade_frame(
                    &ctx,
                    method,
                    &merged.positions,
                    &merged.normals,
                    &spheres,
                    &mut radiance,
                ),
            },
        }
        let shade_ms = t1.elapsed().as_secs_f64() * 1e3;
        shade_times.push(shade_ms);
        let t2 = Instant::now();
        let colors: Vec<[f32; 3]> = radiance
            .iter()
            .map(|c| c.map(|x| (x * args.albedo).max(0.0)))
            .collect();
        let (cam, exposure) = *camera.get_or_insert_with(|| {
            let bounds = merged
                .bounding_box()
                .unwrap_or((Vec3::splat(-1.0), Vec3::ONE));
            // Frame the moving objects (not the whole ground), seen from the front and above.
            let (lo, hi) = objects_bounds(&scene, &posed).unwrap_or(bounds);
            let (lo, hi) = (lo - 0.1 * (hi - lo), hi + 0.1 * (hi - lo));
            let mut c = frame_bounds((lo, hi), 40.0, args.width as f32 / args.height as f32);
            let dist = (c.eye - c.target).length();
            c.eye = c.target + Vec3::new(0.0, 0.75, 1.0).normalize() * dist;
            let exposure = args.exposure.unwrap_or_else(|| {
                let mut lum: Vec<f32> = colors.iter().map(|c| prt_render::luminance(*c)).collect();
                lum.sort_by(f32::total_cmp);
                let p95 = lum
                    .get(lum.len() * 95 / 100)
                    .copied()
                    .unwrap_or(1.0)
                    .max(1e-6);
                (0.9 / p95).log2()
            });
            (c, exposure)
        });
        let config = RasterConfig {
            width: args.width,
            height: args.height,
            camera: cam,
            supersample: 2,
            ..RasterConfig::default()
        };
        let image = render_raster(
            &merged,
            Some(&colors),
            &config,
            &Background::Environment(&env),
            &|f| f.color.to_array(),
        );
        let image = prt_render::expose(&image, exposure);
        let path = args.out.join(format!("frame_{frame:04}.png"));
        prt_io::write_png_srgb(&path, &image)
            .with_context(|| format!("writing {}", path.display()))?;
        let raster_ms = t2.elapsed().as_secs_f64() * 1e3;
        timings.push_str(&format!(
            "{frame},{t:.4},{},{},{pose_ms:.3},{shade_ms:.3},{raster_ms:.3}\n",
            merged.positions.len(),
            spheres.len()
        ));
        if truth_at.contains(&frame) {
            bar.suspend(|| {
                eprintln!(
                    "  frame {frame}: ground truth ({} receivers × {} rays)",
                    args.truth_receivers, args.truth_samples
                )
            });
            let frame_state = FrameState {
                t,
                posed: &posed,
                merged: &merged,
                spheres: &spheres,
                owners: &owners,
            };
            measure_accuracy(
                args,
                &ctx,
                &lighting,
                &scene,
                selfvis.as_ref(),
                &frame_state,
                frame,
                &mut accuracy,
            )?;
        }
        bar.inc(1);
    }
    bar.finish_and_clear();
    write_text(&args.out.join("timings.csv"), &timings)?;
    write_text(&args.out.join("accuracy.csv"), &accuracy)?;
    shade_times.sort_by(f64::total_cmp);
    let median = shade_times[shade_times.len() / 2];
    let summary = format!(
        "# prt shexp: {:?}, {} bands, method {}\n\n\
         - environment: {}\n- receivers (vertices): {}\n- blocker spheres: {n_spheres} ({} per moving object)\n\
         - setup (load, SH projection, sphere fitting and binding): {setup_s:.2} s\n\
         - shading: median {median:.2} ms per frame ({:.1} frames/s, {} threads)\n\n\
         ## Accuracy against ray-cast ground truth\n\n\
         Relative RMS error of the per-vertex luminance (√mean((a−b)²) / mean(b)) over {} receivers, \
         {} rays each, same windowed SH lighting; `vs mesh` casts rays against the true triangles of the \
         moving objects (ground excluded, as it is not a blocker), `vs spheres` against each receiver's culled \
         and shrunk spheres, so their gap is the sphere approximation and the rest is SH truncation and \
         exponentiation (`sh-truncation` shades the ray-cast sphere visibility projected on {} bands).\n\n\
         | frame | method | rel. RMS vs mesh | rel. RMS vs spheres | mean ratio vs mesh |\n|---|---|---|---|---|\n{}",
        args.scene,
        args.bands,
        method.label(),
        args.env.display(),
        scene
            .objects
            .iter()
            .map(|o| o.mesh.positions.len())
            .sum::<usize>(),
        args.spheres,
        1e3 / median,
        rayon::current_num_threads(),
        args.truth_receivers,
        args.truth_samples,
        args.bands,
        accuracy
            .lines()
            .skip(1)
            .map(|l| format!("| {} |\n", l.split(',').collect::<Vec<_>>().join(" | ")))
            .collect::<String>()
    );
    write_text(&args.out.join("summary.md"), &summary)?;
    println!("{summary}");
    eprintln!(
        "wrote {} frames, timings.csv, accuracy.csv and summary.md to {}",
        args.frames,
        args.out.display()
    );
    Ok(())
}

fn write_text(path: &Path, text: &str) -> anyhow::Result<()> {
    prt_io::write_atomically(path, |w| {
        w.write_all(text.as_bytes())
            .map_err(|e| prt_io::IoError::Io {
                path: path.to_path_buf(),
                source: e,
            })
    })
    .with_context(|| format!("writing {}", path.display()))
}

/// The posed spheres of every blocker and the object each belongs to.
fn pose_spheres(
    scene: &DemoScene,
    blockers: &[Blocker],
    posed: &[prt_deform::PosedMesh],
    t: f32,
) -> (Vec<Sphere>, Vec<usize>) {
    let mut out = Vec::new();
    let mut owners = Vec::new();
    for b in blockers {
        let o = &scene.objects[b.object];
        let centres = pose_points(o, t, &b.rest_centres, &b.binding, Some(&posed[b.object]));
        let s = radius_scale(o, t);
        out.extend(centres.iter().zip(&b.radii).map(|(&c, &r)| Sphere {
            center: c,
            radius: r * s,
        }));
        owners.extend(std::iter::repeat_n(b.object, b.radii.len()));
    }
    (out, owners)
}

/// Baked self-visibility of the rigid objects (`None` for the others).
struct SelfVis {
    bakes: Vec<Option<SelfVisibilityBake>>,
}

impl SelfVis {
    fn bake(scene: &DemoScene, ctx: &FrameContext, samples: usize) -> anyhow::Result<Self> {
        let bakes = scene
            .objects
            .iter()
            .map(|o| {
                if !matches!(o.motion, Motion::Rigid(_)) {
                    return Ok(None);
                }
                let t = Instant::now();
                let accel = prt_accel::Bvh::build(
                    &prt_accel::Geometry {
                        positions: &o.mesh.positions,
                        triangles: &o.mesh.triangles,
                        spheres: &[],
                    },
                    prt_accel::Backend::Obvhs,
                )
                .map_err(|e| {
                    anyhow::anyhow!("building the ray-casting scene of {}: {e}", o.name)
                })?;
                let normals: Vec<Vec3> = o
                    .mesh
                    .normals
                    .iter()
                    .map(|n| n.normalize_or(Vec3::Y))
                    .collect();
                let config = SelfVisibilityConfig {
                    n_samples: samples,
                    seed: 11,
                    offset: o.mesh.ray_offset(),
                };
                let bake = bake_self_visibility(
                    &ctx.shexp,
                    &o.mesh.positions,
                    &normals,
                    &accel,
                    &config,
                    &|_, _| {},
                );
                eprintln!(
                    "  {}: self-visibility of {} vertices baked in {:.2} s",
                    o.name,
                    normals.len(),
                    t.elapsed().as_secs_f64()
                );
                Ok(Some(bake))
            })
            .collect::<anyhow::Result<Vec<_>>>()?;
        Ok(SelfVis { bakes })
    }

    /// The bake of object `i` rotated to its pose at time `t`.
    fn logs_at(&self, scene: &DemoScene, i: usize, t: f32) -> Option<Vec<f32>> {
        let bake = self.bakes[i].as_ref()?;
        let Motion::Rigid(track) = &scene.objects[i].motion else {
            return None;
        };
        let mut out = Vec::new();
        bake.rotated(glam::Mat3::from(track.sample(t).matrix3), &mut out);
        Some(out)
    }
}

/// Shades receivers object by object: a rigid object with a self-visibility bake sees the
/// other objects' spheres plus its own baked log, every other receiver sees all spheres.
/// `which[i]` lists, per object, `(index into positions, vertex index within the object)`.
#[allow(clippy::too_many_arguments)]
fn shade_with_self_visibility(
    ctx: &FrameContext,
    method: ShadeMethod,
    scene: &DemoScene,
    selfvis: &SelfVis,
    t: f32,
    positions: &[Vec3],
    normals: &[Vec3],
    which: &[Vec<(usize, usize)>],
    spheres: &[Sphere],
    owners: &[usize],
    out: &mut [[f32; 3]],
) {
    let nc = prt_sh::n_coeffs(ctx.shexp.n_bands());
    for (i, members) in which.iter().enumerate() {
        if members.is_empty() {
            continue;
        }
        let p: Vec<Vec3> = members.iter().map(|&(k, _)| positions[k]).collect();
        let n: Vec<Vec3> = members.iter().map(|&(k, _)| normals[k]).collect();
        let mut shaded = vec![[0.0f32; 3]; members.len()];
        match selfvis.logs_at(scene, i, t) {
            Some(all_logs) => {
                let logs: Vec<f32> = members
                    .iter()
                    .flat_map(|&(_, v)| all_logs[v * nc..(v + 1) * nc].iter().copied())
                    .collect();
                let others: Vec<Sphere> = spheres
                    .iter()
                    .zip(owners)
                    .filter(|(_, o)| **o != i)
                    .map(|(s, _)| *s)
                    .collect();
                shade_frame_with_logs(ctx, method, &p, &n, &others, Some(&logs), &mut shaded);
            }
            None => shade_frame(ctx, method, &p, &n, spheres, &mut shaded),
        }
        for (&(k, _), c) in members.iter().zip(shaded) {
            out[k] = c;
        }
    }
}

/// Per object, `(merged vertex index, vertex index within the object)` of its vertices
/// among `subset` (indices into the merged mesh).
fn members_of(scene: &DemoScene, subset: &[usize]) -> Vec<Vec<(usize, usize)>> {
    let mut offsets = Vec::with_capacity(scene.objects.len() + 1);
    offsets.push(0usize);
    for o in &scene.objects {
        offsets.push(offsets.last().unwrap() + o.mesh.positions.len());
    }
    let mut which = vec![Vec::new(); scene.objects.len()];
    for (k, &v) in subset.iter().enumerate() {
        let i = offsets.partition_point(|&o| o <= v) - 1;
        which[i].push((k, v - offsets[i]));
    }
    which
}

/// All posed objects as one mesh (for the rasterizer and the receivers).
fn merge(scene: &DemoScene, posed: &[prt_deform::PosedMesh]) -> TriangleMesh {
    let mut positions = Vec::new();
    let mut normals = Vec::new();
    let mut triangles = Vec::new();
    for (o, p) in scene.objects.iter().zip(posed) {
        let base = positions.len() as u32;
        positions.extend_from_slice(&p.positions);
        normals.extend(p.normals.iter().map(|n| n.normalize_or(Vec3::Y)));
        triangles.extend(o.mesh.triangles.iter().map(|t| t.map(|i| i + base)));
    }
    let mut mesh = TriangleMesh::from_positions_and_triangles(positions, triangles);
    mesh.normals = normals;
    mesh
}

fn objects_bounds(scene: &DemoScene, posed: &[prt_deform::PosedMesh]) -> Option<(Vec3, Vec3)> {
    let mut lo = Vec3::splat(f32::INFINITY);
    let mut hi = Vec3::splat(f32::NEG_INFINITY);
    for (o, p) in scene.objects.iter().zip(posed) {
        if matches!(o.motion, Motion::Static) {
            continue;
        }
        for &v in &p.positions {
            lo = lo.min(v);
            hi = hi.max(v);
        }
    }
    lo.is_finite().then_some((lo, hi))
}

/// One posed frame, as `measure_accuracy` needs it.
struct FrameState<'a> {
    t: f32,
    posed: &'a [prt_deform::PosedMesh],
    merged: &'a TriangleMesh,
    spheres: &'a [Sphere],
    owners: &'a [usize],
}

#[allow(clippy::too_many_arguments)]
fn measure_accuracy(
    args: &Args,
    ctx: &FrameContext,
    lighting: &ShLighting,
    scene: &DemoScene,
    selfvis: Option<&SelfVis>,
    state: &FrameState<'_>,
    frame: usize,
    out: &mut String,
) -> anyhow::Result<()> {
    let (posed, merged, spheres) = (state.posed, state.merged, state.spheres);
    let n = merged.positions.len();
    let stride = (n / args.truth_receivers.max(1)).max(1);
    let idx: Vec<usize> = (0..n).step_by(stride).collect();
    let sampled_members = members_of(scene, &idx);
    let positions: Vec<Vec3> = idx.iter().map(|&i| merged.positions[i]).collect();
    let normals: Vec<Vec3> = idx.iter().map(|&i| merged.normals[i]).collect();
    // Blocker triangles: the moving objects only.
    let mut bp = Vec::new();
    let mut bt = Vec::new();
    for (o, p) in scene.objects.iter().zip(posed) {
        if matches!(o.motion, Motion::Static) {
            continue;
        }
        let base = bp.len() as u32;
        bp.extend_from_slice(&p.positions);
        bt.extend(o.mesh.triangles.iter().map(|t| t.map(|i| i + base)));
    }
    let accel = prt_accel::Bvh::build(
        &prt_accel::Geometry {
            positions: &bp,
            triangles: &bt,
            spheres: &[],
        },
        prt_accel::Backend::Obvhs,
    )
    .map_err(|e| anyhow::anyhow!("building the ray-casting scene: {e}"))?;
    let config = TruthConfig {
        n_samples: args.truth_samples,
        seed: frame as u64 + 1,
        offset: merged.ray_offset(),
    };
    let truth_mesh = raytrace_mesh(lighting, &accel, &positions, &normals, &config);
    let truth_spheres = raytrace_spheres(lighting, &positions, &normals, spheres, &config);
    let lum = |c: [f32; 3]| prt_scene::luminance(c) as f64;
    let stats = |a: &[[f32; 3]], b: &[[f32; 3]]| -> (f64, f64) {
        let mean_b = b.iter().map(|&x| lum(x)).sum::<f64>() / b.len() as f64;
        let mean_a = a.iter().map(|&x| lum(x)).sum::<f64>() / a.len() as f64;
        let mse = a
            .iter()
            .zip(b)
            .map(|(&x, &y)| (lum(x) - lum(y)).powi(2))
            .sum::<f64>()
            / b.len() as f64;
        (mse.sqrt() / mean_b, mean_a / mean_b)
    };
    let mut row = |label: &str, values: &[[f32; 3]]| {
        let (vs_mesh, ratio) = stats(values, &truth_mesh);
        let (vs_spheres, _) = stats(values, &truth_spheres);
        out.push_str(&format!(
            "{frame},{label},{vs_mesh:.4},{vs_spheres:.4},{ratio:.4}\n"
        ));
    };
    row("raytrace-spheres", &truth_spheres);
    let projected = projected_visibility(args.bands, &positions, &normals, spheres, &config);
    let truncated: Vec<[f32; 3]> = (0..positions.len())
        .map(|i| ctx.lh.shade(normals[i], &projected[i]))
        .collect();
    row("sh-truncation", &truncated);
    for m in [
        MethodArg::Products,
        MethodArg::Exact,
        MethodArg::Ps2,
        MethodArg::Ps,
        MethodArg::Hyb,
        MethodArg::OlFallback,
        MethodArg::Ol,
        MethodArg::Ao,
        MethodArg::Unshadowed,
    ] {
        let mut v = vec![[0.0f32; 3]; positions.len()];
        shade_frame(ctx, m.shade_method(), &positions, &normals, spheres, &mut v);
        row(&m.shade_method().label(), &v);
        if m == MethodArg::Hyb {
            // The same with hierarchical culling (clusters of the sampled receivers).
            prt_shexp::hierarchy::shade_frame_hierarchical(
                ctx,
                ExpMethod::Hyb { threshold: 0.25 },
                &positions,
                &normals,
                spheres,
                &prt_shexp::hierarchy::HierarchyConfig::default(),
                &mut v,
            );
            row("shexp-hyb(t=0.25)+tree", &v);
            if let Some(sv) = selfvis {
                shade_with_self_visibility(
                    ctx,
                    m.shade_method(),
                    scene,
                    sv,
                    state.t,
                    &positions,
                    &normals,
                    &sampled_members,
                    spheres,
                    state.owners,
                    &mut v,
                );
                row("shexp-hyb(t=0.25)+selfvis", &v);
            }
        }
    }
    Ok(())
}
