//! `prt shade-vertices`: per-vertex outgoing radiance for albedo 1 (irradiance / π) of a
//! mesh under an environment map, by Monte Carlo ground truth or by classic PRT, as CSV.

use std::io::Write;
use std::path::PathBuf;
use std::time::Instant;

use anyhow::{Context, bail};
use glam::Vec3;
use prt_render::{EnvLight, PathTracerInputs, VertexConfig, VertexLighting, vertex_radiance};
use prt_scene::{Material, MaterialKind};
use prt_transfer::TransferKind;

use super::render::{SceneArgs, bake, load_scene, progress_bar, ray_offset};

/// How `prt shade-vertices` computes each vertex.
#[derive(Clone, Copy, Debug, PartialEq, Eq, clap::ValueEnum)]
pub enum VertexMethod {
    /// Monte Carlo irradiance, no visibility.
    ReferenceUnshadowed,
    /// Monte Carlo irradiance with ray-cast visibility.
    ReferenceShadowed,
    /// Monte Carlo irradiance with visibility and `--bounces` path-traced bounces (albedo `--albedo`).
    ReferenceInterreflected,
    /// PRT, unshadowed transfer (exact clamped cosine).
    PrtUnshadowed,
    /// PRT, shadowed transfer.
    PrtShadowed,
    /// PRT, shadowed transfer plus `--bounces` bounces.
    PrtInterreflected,
    /// SHEXP (sphere-set blockers, `--spheres`), optimal linear exponentiation.
    ShexpOl,
    /// SHEXP, OL with scaling and squaring (HYB, T = 0.25).
    ShexpHyb,
    /// SHEXP, 4-term product series with adaptive squarings (ours; not the dissertation's PS*-2).
    ShexpPs,
    /// Sphere-set blockers, one SH product per sphere (shadow-fields baseline).
    ShexpProduct,
    /// SHEXP with the exact (eigen) exponentiation.
    ShexpExact,
    /// Ray casting against each vertex's culled sphere set, windowed SH lighting.
    RaytraceSpheres,
    /// Ray casting against the mesh (and ground plane), windowed SH lighting.
    RaytraceMesh,
}

/// Where `prt shade-vertices` runs the SHEXP methods.
#[derive(Clone, Copy, Debug, PartialEq, Eq, clap::ValueEnum)]
pub enum Backend {
    /// The CPU runtime (`prt_shexp`: SIMD lanes over receivers, all threads).
    Cpu,
    /// The wgpu compute runtime (`prt_gpu`) on the first adapter found (Vulkan, Metal, DX12,
    /// GL, or Mesa's lavapipe in software).
    Gpu,
}

/// Arguments of `prt shade-vertices`.
#[derive(clap::Args, Debug)]
pub struct Args {
    #[command(flatten)]
    pub scene: SceneArgs,
    /// How to compute each vertex.
    #[arg(long, value_enum)]
    pub method: VertexMethod,
    /// Samples per vertex: Monte Carlo samples (half cosine, half environment) for
    /// reference-*, ray samples of the transfer bake for prt-* (1 to 2²⁰).
    #[arg(long, default_value_t = 256, value_parser = super::common::in_range(1u32, 1 << 20))]
    pub samples: u32,
    /// Output CSV: header `index,r,g,b`, then one row per mesh vertex (ground plane excluded).
    #[arg(long)]
    pub out: PathBuf,
    /// Sphere set of the mesh for shexp-* and raytrace-spheres (archive from
    /// `prt bake spheres`, fitted to the same mesh); fitted here (variational) when absent.
    #[arg(long)]
    pub spheres: Option<PathBuf>,
    /// Number of spheres to fit when `--spheres` is absent.
    #[arg(long, default_value_t = 32)]
    pub sphere_count: usize,
    /// A stored transfer bake of the same mesh (`prt bake transfer`, merged if sharded) to
    /// relight with prt-* instead of baking here; its kind must match `--method` and its
    /// band count is used.
    #[arg(long)]
    pub transfer: Option<PathBuf>,
    /// Where shexp-ol, shexp-hyb, shexp-ps, shexp-product and the prt-* relighting run:
    /// `cpu` or `gpu` (same CSV; the prt-* bakes run on the CPU either way); every other
    /// method runs on the CPU only.
    #[arg(long, value_enum, default_value = "cpu")]
    pub backend: Backend,
}

/// Runs `prt shade-vertices`.
pub fn run(args: &Args) -> anyhow::Result<()> {
    super::render::check_out_path(&args.out)?;
    let prt = matches!(
        args.method,
        VertexMethod::PrtUnshadowed | VertexMethod::PrtShadowed | VertexMethod::PrtInterreflected
    );
    if args.transfer.is_some() && !prt {
        bail!("--transfer relights a stored bake: use it with a prt-* --method");
    }
    if args.backend == Backend::Gpu
        && !matches!(
            args.method,
            VertexMethod::ShexpOl
                | VertexMethod::ShexpHyb
                | VertexMethod::ShexpPs
                | VertexMethod::ShexpProduct
                | VertexMethod::PrtUnshadowed
                | VertexMethod::PrtShadowed
                | VertexMethod::PrtInterreflected
        )
    {
        bail!(
            "--backend gpu runs shexp-ol, shexp-hyb, shexp-ps, shexp-product and prt-* only (use --backend cpu)"
        );
    }
    let scene = load_scene(&args.scene)?;
    let n = scene.n_mesh_vertices;
    let t0 = Instant::now();
    let values: Vec<[f32; 3]> = match args.method {
        VertexMethod::ReferenceUnshadowed
        | VertexMethod::ReferenceShadowed
        | VertexMethod::ReferenceInterreflected => {
            let lighting = match args.method {
                VertexMethod::ReferenceUnshadowed => VertexLighting::Unshadowed,
                VertexMethod::ReferenceShadowed => VertexLighting::Shadowed,
                _ => VertexLighting::Interreflected {
                    n_bounces: args.scene.bounces,
                },
            };
            let env = EnvLight::new(&scene.env);
            let materials = [Material {
                albedo: Vec3::splat(args.scene.albedo),
                kind: MaterialKind::Diffuse,
                ..Material::default()
            }];
            let rs = PathTracerInputs {
                mesh: &scene.mesh,
                accel: &scene.accel,
                materials: &materials,
                triangle_materials: &[],
                env: &env,
            };
            let config = VertexConfig {
                lighting,
                n_samples: args.samples,
                seed: args.scene.seed,
                ray_offset: Some(ray_offset(&scene, args.scene.ray_offset)),
            };
            let bar = progress_bar("vertices", n as u64);
            let v = vertex_radiance(&rs, n, &config, &|d, _| bar.set_position(d as u64));
            bar.finish_and_clear();
            v
        }
        VertexMethod::ShexpOl
        | VertexMethod::ShexpHyb
        | VertexMethod::ShexpPs
        | VertexMethod::ShexpProduct
        | VertexMethod::ShexpExact
        | VertexMethod::RaytraceSpheres
        | VertexMethod::RaytraceMesh => shexp_vertices(args, &scene)?,
        method => {
            let kind = match method {
                VertexMethod::PrtUnshadowed => TransferKind::Unshadowed,
                VertexMethod::PrtShadowed => TransferKind::Shadowed,
                _ => TransferKind::Interreflected {
                    n_bounces: args.scene.bounces,
                },
            };
            let bake = match &args.transfer {
                Some(path) => read_transfer(path, &scene.mesh, kind)?,
                None => bake(&scene, &args.scene, kind, args.samples),
            };
            let light = super::common::project_sh(&scene.env, bake.n_bands, &args.scene.env)?;
            let mut v = if args.backend == Backend::Gpu {
                super::bench_gpu::relight_gpu(&bake, &light)?
            } else {
                prt_transfer::relight(&bake, &light)
            };
            v.truncate(n);
            v
        }
    };
    eprintln!("{} vertices in {:.2} s", n, t0.elapsed().as_secs_f64());
    let out = &args.out;
    prt_io::write_atomically(out, |w| {
        let io = |e| prt_io::IoError::Io {
            path: out.clone(),
            source: e,
        };
        writeln!(w, "index,r,g,b").map_err(io)?;
        for (i, c) in values.iter().enumerate() {
            writeln!(w, "{i},{},{},{}", c[0], c[1], c[2]).map_err(io)?;
        }
        Ok(())
    })
    .with_context(|| format!("writing {}", out.display()))?;
    eprintln!("wrote {}", out.display());
    Ok(())
}

/// The SHEXP family of `prt shade-vertices`: sphere-set blockers of the mesh itself.
fn shexp_vertices(
    args: &Args,
    scene: &super::render::LoadedInputs,
) -> anyhow::Result<Vec<[f32; 3]>> {
    use prt_sh::ExpMethod;
    use prt_shexp::{FrameContext, ShadeMethod, VisibilityMethod};
    let n = scene.n_mesh_vertices;
    let bands = args.scene.bands as usize;
    if !(2..=prt_sh::MAX_BANDS).contains(&bands) {
        bail!(
            "--bands must be between 2 and {} for SHEXP methods",
            prt_sh::MAX_BANDS
        );
    }
    let lighting = super::common::project_sh(&scene.env, bands, &args.scene.env)?
        .windowed(prt_sh::Window::shexp_default(bands));
    let positions = &scene.mesh.positions[..n];
    let normals: Vec<Vec3> = scene.mesh.normals[..n]
        .iter()
        .map(|v| v.normalize_or(Vec3::Y))
        .collect();
    let truth = prt_shexp::truth::TruthConfig {
        n_samples: args.samples as usize,
        seed: args.scene.seed,
        offset: ray_offset(scene, args.scene.ray_offset),
    };
    if args.method == VertexMethod::RaytraceMesh {
        return Ok(prt_shexp::truth::raytrace_mesh(
            &lighting,
            &scene.accel,
            positions,
            &normals,
            &truth,
        ));
    }
    let spheres = match &args.spheres {
        Some(path) => super::spheres::read_sphere_set(path, Some(object_hash(scene)))?,
        None => {
            let mut mesh = scene.mesh.clone();
            mesh.positions.truncate(n);
            mesh.normals.truncate(n);
            mesh.triangles
                .retain(|t| t.iter().all(|&i| (i as usize) < n));
            let config = prt_sphereset::VariationalConfig {
                n_spheres: args.sphere_count,
                ..Default::default()
            };
            eprintln!(
                "fitting {} spheres (variational; pass --spheres to reuse a set)",
                args.sphere_count
            );
            let bar = progress_bar("spheres", 1);
            let set = prt_sphereset::fit_variational(&mesh, &config, &|d, t| {
                bar.set_length(t as u64);
                bar.set_position(d as u64)
            })
            .map_err(|e| {
                anyhow::anyhow!("fitting spheres to {}: {e}", args.scene.mesh.display())
            })?;
            bar.finish_and_clear();
            set
        }
    };
    if args.method == VertexMethod::RaytraceSpheres {
        return Ok(prt_shexp::truth::raytrace_spheres(
            &lighting,
            positions,
            &normals,
            &spheres.spheres,
            &truth,
        ));
    }
    let method = match args.method {
        VertexMethod::ShexpOl => VisibilityMethod::Shexp(ExpMethod::Ol),
        VertexMethod::ShexpHyb => VisibilityMethod::Shexp(ExpMethod::Hyb { threshold: 0.25 }),
        VertexMethod::ShexpPs => VisibilityMethod::Shexp(ExpMethod::PsAdaptive {
            terms: 4,
            threshold: 1.0,
        }),
        VertexMethod::ShexpExact => VisibilityMethod::Shexp(ExpMethod::Exact),
        _ => VisibilityMethod::Products,
    };
    let ctx = FrameContext::new(lighting);
    if args.backend == Backend::Gpu {
        return super::bench_gpu::shade_vertices_gpu(
            &ctx,
            method,
            positions,
            &normals,
            &spheres.spheres,
        );
    }
    let mut out = vec![[0.0f32; 3]; n];
    prt_shexp::shade(
        &ctx,
        &ShadeMethod::Visibility(method).into(),
        positions,
        &normals,
        &spheres.spheres,
        None,
        &mut out,
    );
    Ok(out)
}

/// The mesh hash of the loaded mesh without the ground plane `--ground-plane` appends (its
/// vertices and triangles come after the mesh's own).
fn object_hash(scene: &super::render::LoadedInputs) -> u64 {
    let n = scene.n_mesh_vertices;
    let mut mesh = scene.mesh.clone();
    mesh.positions.truncate(n);
    mesh.normals.truncate(n);
    mesh.triangles
        .retain(|t| t.iter().all(|&i| (i as usize) < n));
    prt_io::mesh_hash(&mesh)
}

/// Reads a stored transfer bake for `mesh` (whole, same mesh hash, kind `kind`).
fn read_transfer(
    path: &std::path::Path,
    mesh: &prt_scene::TriangleMesh,
    kind: TransferKind,
) -> anyhow::Result<prt_transfer::TransferBake> {
    let a = prt_io::read_archive(
        path,
        &prt_io::ArchiveExpect {
            kind: Some(prt_io::ArchiveKind::TransferVectors),
            mesh_hash: Some(prt_io::mesh_hash(mesh)),
        },
    )
    .context(
        "reading the transfer bake (baked with --ground-plane? bakes are of the mesh file alone)",
    )?;
    let h = &a.header;
    if h.shard_count != 1 {
        bail!(
            "{}: is shard {}/{} of a bake: join the shards with `prt merge` first",
            path.display(),
            h.shard_index,
            h.shard_count
        );
    }
    let stored = h.param("transfer_kind").unwrap_or("");
    if stored != kind.name() {
        bail!(
            "{}: holds a {stored} transfer, but --method asks for {}",
            path.display(),
            kind.name()
        );
    }
    let n_bands = h.n_bands as usize;
    if !(1..=prt_sh::MAX_BANDS).contains(&n_bands) {
        bail!(
            "{}: band count {n_bands} is not in 1..={}",
            path.display(),
            prt_sh::MAX_BANDS
        );
    }
    let vectors = a.f32_rows(path, "vectors", n_bands * n_bands)?.to_vec();
    let albedo: f32 = h
        .param("albedo")
        .and_then(|v| v.parse().ok())
        .filter(|a: &f32| a.is_finite())
        .with_context(|| format!("{}: no valid albedo parameter", path.display()))?;
    let bounces: u32 = h.param("bounces").and_then(|v| v.parse().ok()).unwrap_or(0);
    eprintln!(
        "relighting the stored {stored} bake {} ({n_bands} bands, {} samples)",
        path.display(),
        h.n_samples
    );
    Ok(prt_transfer::TransferBake {
        n_bands,
        kind: match kind {
            TransferKind::Interreflected { .. } => {
                TransferKind::Interreflected { n_bounces: bounces }
            }
            k => k,
        },
        albedo,
        vectors,
        first_vertex: 0,
    })
}
