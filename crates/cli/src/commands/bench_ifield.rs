//! `prt bench ifield`: first-hit query throughput of the intersection field against the
//! obvhs and Embree backends of `prt-accel`, on the same rays, in one process, with the
//! mismatch rate against obvhs; bake time and memory per resolution.
//!
//! Ray sets: `box` (uniform origins inside the scene box, uniform directions), `surface`
//! (cosine-distributed rays leaving area-sampled surface points, like the GI's gather
//! rays) and, for a scene with lights, `photon` (the rays of the GI's photon tracing,
//! 20 000 photons, recorded from a ray-cast run), all timed as first hits; and, for a
//! scene with lights, `visibility` (the GI's occlusion queries, each with its own `t_max`:
//! the direct light's segments to the lights and the final gather's, recorded from
//! ray-cast solves), timed as occlusion queries. The last column is the share of queries
//! answered by the field's exact fallback (ray casting): for `cells` the rays of a dense
//! cell, for `corners` those no corner candidate hit although one was in range. `cells` is
//! the default query path (exact by construction, see `prt_ifield::cells`); `corners` is the
//! previous one, kept as a row. Hits agree when both miss or both hit at the same t
//! (relative 1e-4; a ray through a shared edge may name either triangle). Below each
//! `cells` row, its first stages alone (finding the ray's line; also reading its cell's
//! list), with no triangle test and no answer: how fast the field could be at best.

use std::time::Instant;

use super::common::median;

use anyhow::Context;
use glam::Vec3;
use prt_accel::{Backend, Bvh, Geometry, workload};
use prt_geom::{Ray, Rng};
use prt_ifield::{IFieldConfig, IntersectionField, QueryStage, Refine, Route};

/// Arguments of `prt bench ifield`.
#[derive(clap::Args)]
pub struct Args {
    /// Scene: a glTF file or `cornell`.
    #[arg(long, default_value = "cornell")]
    scene: String,
    /// Resolutions to bake and measure, comma separated (each 1 to 1024).
    #[arg(long, value_delimiter = ',', default_values_t = vec![16u32, 32, 48])]
    res: Vec<u32>,
    /// Rays per ray set (1 to 2²²).
    #[arg(long, default_value_t = 1 << 18, value_parser = super::common::in_range(1usize, 1 << 22))]
    rays: usize,
    /// Timed repeats; the median is reported (1 to 100).
    #[arg(long, default_value_t = 5, value_parser = super::common::in_range(1usize, 100))]
    repeats: usize,
    /// Worker threads (default: all cores; at most 1024).
    #[arg(long, value_parser = super::common::in_range(1usize, 1024))]
    threads: Option<usize>,
    /// Seed of the rays.
    #[arg(long, default_value_t = 1)]
    seed: u64,
    /// Scene of the GI-update table (a light moves, an object moves); empty: no table.
    #[arg(long, default_value = "cornell:4")]
    gi_scene: String,
    /// Photons per GI update (1 to 10⁷).
    #[arg(long, default_value_t = 20_000, value_parser = super::common::in_range(1u32, super::ifield_gi::MAX_PHOTONS))]
    gi_photons: u32,
    /// Field resolution of the GI-update table (1 to 1024).
    #[arg(long, default_value_t = 24, value_parser = super::common::in_range(1u32, 1024))]
    gi_res: u32,
}

/// Relative t tolerance of an agreeing hit.
const TOL_T: f32 = 1e-4;

/// Runs `prt bench ifield`.
pub fn run(a: &Args) -> anyhow::Result<()> {
    for &r in &a.res {
        super::common::check_range("--res", r, 1..=prt_ifield::space::MAX_RES)?;
    }
    let mut pool = rayon::ThreadPoolBuilder::new();
    if let Some(t) = a.threads {
        pool = pool.num_threads(t);
    }
    let pool = pool.build().context("building the thread pool")?;
    pool.install(|| run_in_pool(a))
}

fn time<F: FnMut()>(repeats: usize, mut f: F) -> f64 {
    f(); // warm-up
    median(
        (0..repeats)
            .map(|_| {
                let t = Instant::now();
                f();
                t.elapsed().as_secs_f64()
            })
            .collect(),
    )
}

fn run_in_pool(a: &Args) -> anyhow::Result<()> {
    let (_, mesh) = super::ifield::load_scene(&a.scene)?;
    let (lo, hi) = mesh.bounding_box().context("the scene has no vertices")?;
    let geo = Geometry {
        positions: &mesh.positions,
        triangles: &mesh.triangles,
        spheres: &[],
    };
    println!(
        "scene {}: {} triangles, {} threads",
        a.scene,
        mesh.triangles.len(),
        rayon::current_num_threads()
    );
    let box_rays: Vec<Ray> = (0..a.rays)
        .map(|i| {
            let mut r = Rng::for_item(a.seed, i as u64);
            let u = Vec3::new(r.uniform_f32(), r.uniform_f32(), r.uniform_f32());
            let c = (lo + hi) * 0.5;
            let o = c + (u - Vec3::splat(0.5)) * (hi - lo) * 0.98;
            Ray::new(
                o,
                prt_geom::sampling::sample_uniform_sphere(r.uniform_vec2()),
            )
        })
        .collect();
    let surface_rays = workload::surface_hemisphere_rays(
        &mesh.positions,
        &mesh.triangles,
        &workload::SurfaceRays {
            n_points: a.rays.div_ceil(16),
            rays_per_point: 16,
            offset_rel: prt_scene::RAY_OFFSET_REL,
            seed: a.seed,
        },
    );
    let t0 = Instant::now();
    let obvhs = Bvh::build(&geo, Backend::Obvhs)?;
    let obvhs_build = t0.elapsed().as_secs_f64();
    let t0 = Instant::now();
    let embree = Bvh::build(&geo, Backend::Embree).ok();
    let embree_build = t0.elapsed().as_secs_f64();
    println!(
        "build: obvhs {:.1} ms, embree {}",
        obvhs_build * 1e3,
        if embree.is_some() {
            format!("{:.1} ms", embree_build * 1e3)
        } else {
            "not compiled in (build with --features embree)".into()
        }
    );
    let mut fields = Vec::new();
    println!(
        "\nres | lines | bake s | raw MB | compressed MB | compressed/raw | index s | cells MB (dense cells, lists, longest) | runtime MB"
    );
    for &res in &a.res {
        let t0 = Instant::now();
        let b = prt_ifield::bake(
            &mesh.positions,
            &mesh.triangles,
            &IFieldConfig { res, slices: None },
            &|_, _| {},
        )?;
        let secs = t0.elapsed().as_secs_f64();
        let m = b.memory();
        let t0 = Instant::now();
        let f = IntersectionField::new(&b, &mesh.positions, &mesh.triangles)?;
        let index_s = t0.elapsed().as_secs_f64();
        let c = f.cell_stats();
        println!(
            "{res} | {} | {secs:.2} | {:.2} | {:.2} | {:.1} % | {index_s:.2} | {:.2} ({}, {}, {}) | {:.2}",
            m.n_lines,
            m.raw_bytes as f64 / 1e6,
            m.compressed_bytes as f64 / 1e6,
            100.0 * m.ratio(),
            c.bytes as f64 / 1e6,
            c.n_dense,
            c.n_lists,
            c.max_len,
            f.runtime_bytes() as f64 / 1e6
        );
        fields.push((res, f));
    }
    let photon_rays = photon_rays(&a.scene, &obvhs)?;
    let mut sets = vec![("box", &box_rays), ("surface", &surface_rays)];
    if !photon_rays.is_empty() {
        sets.push(("photon", &photon_rays));
    }
    for (name, rays) in sets {
        println!(
            "\nray set {name} ({} rays): first hit, Mrays/s (median of {})",
            rays.len(),
            a.repeats
        );
        let mut truth = vec![None; rays.len()];
        let t_obvhs = time(a.repeats, || obvhs.intersect_batch(rays, &mut truth));
        let mrays = |t: f64| rays.len() as f64 / t / 1e6;
        println!("method | Mrays/s | × obvhs | × embree | mismatch vs obvhs % | exact fallback %");
        let t_embree = embree.as_ref().map(|e| {
            let mut out = vec![None; rays.len()];
            let t = time(a.repeats, || e.intersect_batch(rays, &mut out));
            let mm = mismatch(
                &out.iter().map(|h| h.map(|h| h.t)).collect::<Vec<_>>(),
                &truth,
            );
            (t, mm)
        });
        print_baselines(rays.len(), t_obvhs, t_embree.map(|(t, mm)| (t, 100.0 * mm)));
        for (res, f) in &fields {
            for refine in Refine::ALL {
                let mut out = vec![None; rays.len()];
                let t = time(a.repeats, || {
                    f.first_hit_batch(rays, f32::INFINITY, refine, &mut out)
                });
                let got: Vec<Option<f32>> = out.iter().map(|h| h.map(|h| h.t)).collect();
                let fallback = matches!(refine, Refine::Corners | Refine::Cells)
                    .then(|| fallback_share(f, refine, rays.iter().map(|r| (r, f32::INFINITY))));
                print_field_row(
                    (*res, refine, rays.len()),
                    (t, t_obvhs, t_embree.map(|e| e.0)),
                    100.0 * mismatch(&got, &truth),
                    fallback,
                );
                if refine == Refine::Cells {
                    // Where a cells query's time goes: its first stages alone (no answer).
                    let mut stage_out = vec![0u32; rays.len()];
                    for (stage, label) in [
                        (QueryStage::Locate, "locate only"),
                        (QueryStage::CellList, "locate + cell list"),
                    ] {
                        let ts = time(a.repeats, || f.stage_batch(rays, stage, &mut stage_out));
                        println!(
                            "ifield res {res} cells, stage: {label} | {:.2} | {:.2} | {} | - | -",
                            mrays(ts),
                            t_obvhs / ts,
                            ratio(t_embree.map(|e| e.0), ts)
                        );
                    }
                }
            }
        }
    }
    let vis_rays = visibility_rays(&a.scene, &obvhs, a.rays)?;
    if !vis_rays.is_empty() {
        bench_visibility(a, &vis_rays, (&obvhs, embree.as_ref()), &fields);
    }
    if a.scene == "cornell" {
        bench_dynamic(a, &box_rays)?;
    }
    if !a.gi_scene.is_empty() {
        super::ifield_gi::bench_gi_updates(&a.gi_scene, a.gi_res, a.gi_photons, a.repeats)?;
    }
    println!("\n(timings on a shared machine are noisy: compare the ratios within this run)");
    Ok(())
}

/// The Cornell box with its small box moving: global field of the scene at rest, local
/// field of the box, invalidation time, and first-hit speed and mismatch against obvhs on
/// the moved scene.
fn bench_dynamic(a: &Args, rays: &[Ray]) -> anyhow::Result<()> {
    use glam::{Affine3A, Quat};
    let s = prt_ifield::cornell::cornell_box();
    let mesh = prt_scene::TriangleMesh::concat(s.objects.iter().map(|o| &o.mesh));
    let first: usize = s.objects[..5].iter().map(|o| o.mesh.triangles.len()).sum();
    let obj = &mesh.triangles[first..first + s.objects[5].mesh.triangles.len()];
    let res = a.res.iter().copied().max().unwrap_or(32);
    let cfg = |res| IFieldConfig { res, slices: None };
    let g = prt_ifield::bake(&mesh.positions, &mesh.triangles, &cfg(res), &|_, _| {})?;
    let global = IntersectionField::new(&g, &mesh.positions, &mesh.triangles)?;
    let lb = prt_ifield::bake(&mesh.positions, obj, &cfg(res), &|_, _| {})?;
    let local = prt_ifield::LocalField::new(&lb, &mesh.positions, obj, first as u32)?;
    let mut d =
        prt_ifield::DynamicField::new(global, &mesh.positions, &mesh.triangles, vec![local])?;
    let c = Vec3::new(0.335, -0.7, 0.38);
    let tr = Affine3A::from_translation(c + Vec3::new(-0.3, 0.25, -0.35))
        * Affine3A::from_quat(Quat::from_euler(glam::EulerRot::YXZ, 0.7, 0.3, -0.2))
        * Affine3A::from_translation(-c);
    let t0 = Instant::now();
    d.set_transform(0, tr)?;
    let first_move = t0.elapsed().as_secs_f64();
    let t0 = Instant::now();
    d.set_transform(0, tr * Affine3A::from_rotation_y(0.1))?;
    let next_move = t0.elapsed().as_secs_f64();
    let moved = d.moved_positions();
    let bvh = Bvh::build(
        &Geometry {
            positions: &moved,
            triangles: &mesh.triangles,
            spheres: &[],
        },
        Backend::Obvhs,
    )?;
    let mut truth = vec![None; rays.len()];
    let t_obvhs = time(a.repeats, || bvh.intersect_batch(rays, &mut truth));
    let mut out = vec![None; rays.len()];
    let mut stats = prt_ifield::DynamicStats::default();
    let t = time(a.repeats, || {
        stats = d.first_hit_batch(rays, f32::INFINITY, &mut out)
    });
    let got: Vec<Option<f32>> = out.iter().map(|h| h.map(|h| h.t)).collect();
    println!(
        "\ndynamic (small box moved; global + local fields at res {res}, box rays): first move {:.1} ms ({} invalid lines of {}), later moves {:.3} ms",
        first_move * 1e3,
        d.n_invalid(),
        d.global().space().n_lines(),
        next_move * 1e3
    );
    println!("method | Mrays/s | × obvhs | fallback % | mismatch vs obvhs %");
    println!(
        "obvhs (moved scene, rebuilt) | {:.2} | 1.00 | - | 0",
        rays.len() as f64 / t_obvhs / 1e6
    );
    println!(
        "ifield global ⊕ local | {:.2} | {:.2} | {:.2} | {:.3}",
        rays.len() as f64 / t / 1e6,
        t_obvhs / t,
        100.0 * stats.fallback as f64 / rays.len() as f64,
        100.0 * mismatch(&got, &truth)
    );
    Ok(())
}

/// The photon rays of the GI on `scene` (20 000 photons, traced by `bvh`, which must hold
/// the scene's triangles in order): the GI's own first-hit workload. Empty without lights.
fn photon_rays(scene: &str, bvh: &Bvh) -> anyhow::Result<Vec<Ray>> {
    let (s, _) = super::ifield::load_scene(scene)?;
    let gs = prt_ifield::gi::GiScene::from_animated(&s);
    let lights = gs.lights();
    if lights.is_empty() {
        return Ok(Vec::new());
    }
    let cfg = prt_ifield::gi::GiConfig {
        photons: 20_000,
        ..Default::default()
    };
    let rec = std::sync::Mutex::new(Vec::new());
    let _ = prt_ifield::gi::trace_photons(&gs, &lights, &cfg, &|r: &Ray| {
        rec.lock().map(|mut v| v.push(*r)).ok();
        bvh.intersect(r, f32::INFINITY).map(|h| (h.prim_idx, h.t))
    });
    let mut rays = rec.into_inner().unwrap_or_default();
    fixed_shuffle(&mut rays, |r| ray_bits(r, f32::INFINITY), 0);
    Ok(rays)
}

/// Most ray-cast solves whose occlusion queries make up the `visibility` ray set.
const MAX_VISIBILITY_SOLVES: u64 = 256;

/// The visibility rays of the GI on `scene`: every occlusion query of ray-cast solves
/// with seeds 1, 2, … (the direct light's segments from the vertices to stratified points
/// on the lights, and the final gather's from its hit points), each with its own `t_max`,
/// in a fixed shuffled order, `max` of them (fewer after [`MAX_VISIBILITY_SOLVES`]
/// solves). Empty without lights.
fn visibility_rays(scene: &str, bvh: &Bvh, max: usize) -> anyhow::Result<Vec<(Ray, f32)>> {
    /// Ray casting by `bvh` that records the occlusion queries.
    struct Recorder<'a> {
        bvh: &'a Bvh,
        rays: std::sync::Mutex<Vec<(Ray, f32)>>,
    }
    impl prt_ifield::gi::GiRays for Recorder<'_> {
        fn first_hit(&self, ray: &Ray, t_max: f32) -> Option<(u32, f32)> {
            self.bvh.intersect(ray, t_max).map(|h| (h.prim_idx, h.t))
        }
        fn occluded(&self, ray: &Ray, t_max: f32) -> bool {
            if let Ok(mut v) = self.rays.lock() {
                v.push((*ray, t_max));
            }
            self.bvh.occluded(ray, t_max)
        }
    }
    let (s, _) = super::ifield::load_scene(scene)?;
    let gs = prt_ifield::gi::GiScene::from_animated(&s);
    if gs.lights().is_empty() {
        return Ok(Vec::new());
    }
    let rec = Recorder {
        bvh,
        rays: std::sync::Mutex::new(Vec::new()),
    };
    // Solves with new seeds until there are `max` rays (a few photons each: photon tracing
    // makes no occlusion query).
    for seed in 1..=MAX_VISIBILITY_SOLVES {
        let cfg = prt_ifield::gi::GiConfig {
            photons: 1000,
            seed,
            ..Default::default()
        };
        prt_ifield::gi::solve_with(&gs, &rec, &cfg);
        if rec.rays.lock().map_or(true, |v| v.len() >= max) {
            break;
        }
    }
    let mut rays = rec.rays.into_inner().unwrap_or_default();
    fixed_shuffle(&mut rays, |(r, t)| ray_bits(r, *t), 1);
    rays.truncate(max);
    Ok(rays)
}

/// Occlusion queries on the GI's visibility rays (each with its own `t_max`): obvhs,
/// Embree and every field mode, one ray per call in the same parallel loop, with the share
/// of rays whose answer differs from obvhs's.
fn bench_visibility(
    a: &Args,
    rays: &[(Ray, f32)],
    (obvhs, embree): (&Bvh, Option<&Bvh>),
    fields: &[(u32, IntersectionField)],
) {
    use rayon::prelude::*;
    println!(
        "\nray set visibility ({} rays): occlusion, Mrays/s (median of {})",
        rays.len(),
        a.repeats
    );
    println!("method | Mrays/s | × obvhs | × embree | mismatch vs obvhs % | exact fallback %");
    let run = |out: &mut Vec<bool>, q: &(dyn Fn(&Ray, f32) -> bool + Sync)| {
        time(a.repeats, || {
            out.par_chunks_mut(256)
                .zip(rays.par_chunks(256))
                .for_each(|(o, r)| {
                    for (x, (ray, t)) in o.iter_mut().zip(r) {
                        *x = q(ray, *t);
                    }
                })
        })
    };
    let mut truth = vec![false; rays.len()];
    let t_obvhs = run(&mut truth, &|r, t| obvhs.occluded(r, t));
    let differ = |got: &[bool]| {
        let n = got.iter().zip(&truth).filter(|(a, b)| a != b).count();
        100.0 * n as f64 / rays.len() as f64
    };
    let t_embree = embree.map(|e| {
        let mut out = vec![false; rays.len()];
        let t = run(&mut out, &|r, t| e.occluded(r, t));
        (t, differ(&out))
    });
    print_baselines(rays.len(), t_obvhs, t_embree);
    for (res, f) in fields {
        for refine in Refine::ALL {
            let mut out = vec![false; rays.len()];
            let t = run(&mut out, &|r, t| f.occluded_with(r, t, refine));
            // Occlusion falls back only in a dense cell of `cells`.
            let fallback = (refine == Refine::Cells)
                .then(|| fallback_share(f, refine, rays.iter().map(|(r, t)| (r, *t))));
            print_field_row(
                (*res, refine, rays.len()),
                (t, t_obvhs, t_embree.map(|e| e.0)),
                differ(&out),
                fallback,
            );
        }
    }
}

/// The share of `rays` (each with its `t_max`) that `f` answers with `refine` by its
/// exact fallback, in percent, as a table cell.
fn fallback_share<'a>(
    f: &IntersectionField,
    refine: Refine,
    rays: impl ExactSizeIterator<Item = (&'a Ray, f32)>,
) -> String {
    let n = rays.len();
    let fell = rays
        .filter(|&(r, t)| f.route(r, t, refine) == Route::Fallback)
        .count();
    format!("{:.2}", 100.0 * fell as f64 / n as f64)
}

/// One field row of a ray set's table: `(res, refine, rays)`, the times `(field, obvhs,
/// Embree)`, the mismatch against obvhs in percent and the fallback share (`-` where the
/// mode has none).
fn print_field_row(
    (res, refine, n): (u32, Refine, usize),
    (t, t_obvhs, t_embree): (f64, f64, Option<f64>),
    mismatch_pct: f64,
    fallback: Option<String>,
) {
    println!(
        "ifield res {res} {} | {:.2} | {:.2} | {} | {mismatch_pct:.3} | {}",
        refine.name(),
        n as f64 / t / 1e6,
        t_obvhs / t,
        ratio(t_embree, t),
        fallback.as_deref().unwrap_or("-")
    );
}

/// Rays recorded in thread order put in a fixed order (sorted by `key`), then shuffled by
/// the fixed random stream `stream`, so that the set does not depend on the thread count
/// and neither method gets the recording's coherent order.
fn fixed_shuffle<T>(v: &mut [T], key: impl FnMut(&T) -> [u32; 7], stream: u64) {
    v.sort_by_cached_key(key);
    let mut rng = Rng::for_item(0x5eed, stream);
    for i in (1..v.len()).rev() {
        let j = ((rng.uniform_f64() * (i + 1) as f64) as usize).min(i);
        v.swap(i, j);
    }
}

/// The bits of a ray and its `t_max`, a total order key for [`fixed_shuffle`].
fn ray_bits(r: &Ray, t_max: f32) -> [u32; 7] {
    let (o, d) = (r.origin, r.dir);
    [o.x, o.y, o.z, d.x, d.y, d.z, t_max].map(f32::to_bits)
}

/// The obvhs and Embree rows of a ray set's table: `n` rays, obvhs's time, and Embree's
/// time with its mismatch against obvhs in percent.
fn print_baselines(n: usize, t_obvhs: f64, embree: Option<(f64, f64)>) {
    let mrays = |t: f64| n as f64 / t / 1e6;
    println!(
        "obvhs | {:.2} | 1.00 | {} | 0 | -",
        mrays(t_obvhs),
        ratio(embree.map(|e| e.0), t_obvhs)
    );
    if let Some((t, mm)) = embree {
        println!(
            "embree | {:.2} | {:.2} | 1.00 | {mm:.3} | -",
            mrays(t),
            t_obvhs / t
        );
    }
}

fn ratio(baseline: Option<f64>, t: f64) -> String {
    baseline.map_or("-".into(), |b| format!("{:.2}", b / t))
}

fn mismatch(got: &[Option<f32>], truth: &[Option<prt_accel::Hit>]) -> f64 {
    let bad = got
        .iter()
        .zip(truth)
        .filter(|(a, b)| match (a, b) {
            (None, None) => false,
            (Some(a), Some(b)) => (a - b.t).abs() > TOL_T * (1.0 + b.t),
            _ => true,
        })
        .count();
    bad as f64 / got.len().max(1) as f64
}
