//! First-hit query throughput of the intersection field against `prt-accel`'s obvhs (and,
//! with the `embree` feature, Embree) backends on the same rays of the Cornell box (or the
//! bunny room), one
//! process, medians of repeats, with the mismatch rate against obvhs. The CLI's
//! `prt bench ifield` is the user-facing twin; this one builds only this crate, for quick
//! profiling: `cargo bench -p prt-ifield --bench query [--features embree] -- [RES...]
//! [room] [cells]` (`room`: the bunny room of `prt_ifield::room` instead of the Cornell
//! box; `cells`: that mode alone).

use std::time::Instant;

use glam::Vec3;
use prt_accel::{Backend, Bvh, Geometry, workload};
use prt_geom::{Ray, Rng};
use prt_ifield::{IFieldConfig, IntersectionField, QueryStage, Refine, Route, bake, cornell};

const N_RAYS: usize = 1 << 18;
const REPEATS: usize = 7;
/// Relative t tolerance of an agreeing hit (a ray through a shared edge may name either
/// triangle).
const TOL_T: f32 = 1e-4;

fn median<F: FnMut()>(mut f: F) -> f64 {
    f();
    let mut v: Vec<f64> = (0..REPEATS)
        .map(|_| {
            let t = Instant::now();
            f();
            t.elapsed().as_secs_f64()
        })
        .collect();
    v.sort_by(f64::total_cmp);
    v[v.len() / 2]
}

fn mismatch(a: &[Option<f32>], b: &[Option<f32>]) -> f64 {
    let bad = a
        .iter()
        .zip(b)
        .filter(|(a, b)| match (a, b) {
            (None, None) => false,
            (Some(a), Some(b)) => (a - b).abs() > TOL_T * (1.0 + b),
            _ => true,
        })
        .count();
    100.0 * bad as f64 / a.len() as f64
}

fn main() {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let res: Vec<u32> = args.iter().filter_map(|a| a.parse().ok()).collect();
    let res = if res.is_empty() { vec![16, 32] } else { res };
    let room = args.iter().any(|a| a == "room");
    let cells_only = args.iter().any(|a| a == "cells");
    let s = if room {
        prt_ifield::room::room_with(&bunny(), 8)
    } else {
        cornell::cornell_box()
    };
    let m = prt_scene::TriangleMesh::concat(s.objects.iter().map(|o| &o.mesh));
    let (p, t) = (&m.positions, &m.triangles);
    let (lo, hi) = m.bounding_box().unwrap();
    let geo = Geometry {
        positions: p,
        triangles: t,
        spheres: &[],
    };
    let box_rays: Vec<Ray> = (0..N_RAYS)
        .map(|i| {
            let mut r = Rng::for_item(1, i as u64);
            let u = Vec3::new(r.uniform_f32(), r.uniform_f32(), r.uniform_f32());
            let o = (lo + hi) * 0.5 + (u - Vec3::splat(0.5)) * (hi - lo) * 0.98;
            Ray::new(
                o,
                prt_geom::sampling::sample_uniform_sphere(r.uniform_vec2()),
            )
        })
        .collect();
    let surface = workload::surface_hemisphere_rays(
        p,
        t,
        &workload::SurfaceRays {
            n_points: N_RAYS / 16,
            rays_per_point: 16,
            offset_rel: prt_scene::RAY_OFFSET_REL,
            seed: 1,
        },
    );
    let obvhs = Bvh::build(&geo, Backend::Obvhs).unwrap();
    let embree = Bvh::build(&geo, Backend::Embree).ok();
    let fields: Vec<(u32, IntersectionField)> = res
        .iter()
        .map(|&r| {
            let b = bake(
                p,
                t,
                &IFieldConfig {
                    res: r,
                    slices: None,
                },
                &|_, _| {},
            )
            .unwrap();
            let t0 = Instant::now();
            let f = IntersectionField::new(&b, p, t).unwrap();
            let c = f.cell_stats();
            let m = b.memory();
            println!(
                "res {r}: raw {:.2} MB, compressed {:.2} MB, cells {:.2} MB ({} cells, {} dense, {} lists, longest {}), index built in {:.2} s",
                m.raw_bytes as f64 / 1e6,
                m.compressed_bytes as f64 / 1e6,
                c.bytes as f64 / 1e6,
                c.n_cells,
                c.n_dense,
                c.n_lists,
                c.max_len,
                t0.elapsed().as_secs_f64()
            );
            (r, f)
        })
        .collect();
    println!(
        "{}, {} triangles, {} threads",
        if room { "room" } else { "cornell" },
        t.len(),
        rayon::current_num_threads()
    );
    for (name, rays) in [("box", &box_rays), ("surface", &surface)] {
        let mut hits = vec![None; rays.len()];
        let t_o = median(|| obvhs.intersect_batch(rays, &mut hits));
        let truth: Vec<Option<f32>> = hits.iter().map(|h| h.map(|h| h.t)).collect();
        let mr = |t: f64| rays.len() as f64 / t / 1e6;
        println!("\n{name}: {} rays", rays.len());
        println!("obvhs {:.2} Mrays/s", mr(t_o));
        let t_e = embree.as_ref().map(|e| {
            let t = median(|| e.intersect_batch(rays, &mut hits));
            let got: Vec<Option<f32>> = hits.iter().map(|h| h.map(|h| h.t)).collect();
            println!(
                "embree {:.2} Mrays/s ({:.2}x obvhs, mismatch {:.3} %)",
                mr(t),
                t_o / t,
                mismatch(&got, &truth)
            );
            t
        });
        for (r, f) in &fields {
            for refine in Refine::ALL
                .into_iter()
                .filter(|&r| !cells_only || r == Refine::Cells)
            {
                let mut out = vec![None; rays.len()];
                let t = median(|| f.first_hit_batch(rays, f32::INFINITY, refine, &mut out));
                let got: Vec<Option<f32>> = out.iter().map(|h| h.map(|h| h.t)).collect();
                let share = |route| {
                    let n = rays
                        .iter()
                        .filter(|r| f.route(r, f32::INFINITY, refine) == route)
                        .count();
                    100.0 * n as f64 / rays.len() as f64
                };
                if refine == Refine::Cells {
                    // Where the time of a cells query goes: its first stages alone.
                    let mut stage_out = vec![0u32; rays.len()];
                    for (stage, label) in [
                        (QueryStage::Locate, "locate only"),
                        (QueryStage::CellList, "locate + cell list"),
                    ] {
                        let ts = median(|| f.stage_batch(rays, stage, &mut stage_out));
                        println!(
                            "ifield res {r} stage {label:18} {:.2} Mrays/s  {:.2}x obvhs",
                            mr(ts),
                            t_o / ts
                        );
                    }
                    let (mut listed, mut tested, mut n) = (0, 0, 0);
                    for r in rays.iter() {
                        if let Some((l, t)) = f.cell_work(r, f32::INFINITY) {
                            listed += l;
                            tested += t;
                            n += 1;
                        }
                    }
                    println!(
                        "cells: {:.1} listed, {:.1} tested exactly per query",
                        listed as f64 / n.max(1) as f64,
                        tested as f64 / n.max(1) as f64
                    );
                }
                println!(
                    "ifield res {r} {:8} {:.2} Mrays/s  {:.2}x obvhs  {}x embree  mismatch {:.3} %  bvh fallback {:.2} %",
                    refine.name(),
                    mr(t),
                    t_o / t,
                    t_e.map_or("-".into(), |e| format!("{:.2}", e / t)),
                    mismatch(&got, &truth),
                    share(Route::Fallback)
                );
            }
        }
    }
}

/// The room's bunny, `assets/meshes/bunny_1839v.obj`, loaded as the CLI's `room` loads it.
fn bunny() -> prt_scene::TriangleMesh {
    let path = concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/../../assets/meshes/bunny_1839v.obj"
    );
    prt_io::load_mesh(path).expect("the bunny mesh")
}
