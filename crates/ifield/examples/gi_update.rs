//! The GI light-move update of `prt bench ifield` (Cornell box split N×, field res R,
//! P photons), for profiling and for checksums: each repeat moves the light by ±0.05 in x
//! and re-solves against the kept field; prints the medians of the parts and an FNV-1a
//! checksum of the last solution's bits (radiance, direct, indirect), so an optimisation can
//! be checked to leave the output unchanged.
//!
//! Then the photon rays of one solve are recorded and timed through the field and obvhs:
//! all, those that hit, the same in a coherent order (how much of a query is cache misses)
//! and those that miss. `PROFILE_HITS=K` instead runs the hit rays K times, for `perf`.
//!
//! `REFINE=corners` (or `none`, `nearest`; default `cells`) picks the query refinement.
//!
//! `cargo run --release -p prt-ifield --example gi_update -- [N] [RES] [PHOTONS] [REPEATS]`

use std::time::Instant;

use glam::{Affine3A, Vec3};
use prt_ifield::gi::{FieldRays, GiConfig, GiScene, GiSolution, move_object, solve_timed};
use prt_ifield::{IFieldConfig, IntersectionField, Refine, bake, cornell};

fn checksum(s: &GiSolution) -> u64 {
    let mut h = 0xcbf2_9ce4_8422_2325u64;
    for v in s.radiance.iter().chain(&s.direct).chain(&s.indirect) {
        for x in v.to_array() {
            for b in x.to_bits().to_le_bytes() {
                h = (h ^ u64::from(b)).wrapping_mul(0x0100_0000_01b3);
            }
        }
    }
    h
}

/// The refinement named by `REFINE` (default [`Refine::Cells`]).
fn refine() -> Refine {
    let name = std::env::var("REFINE").unwrap_or_else(|_| "cells".into());
    Refine::ALL
        .into_iter()
        .find(|r| r.name() == name)
        .unwrap_or(Refine::Cells)
}

fn median(mut v: Vec<f64>) -> f64 {
    v.sort_by(f64::total_cmp);
    v[v.len() / 2]
}

fn main() {
    let a: Vec<u64> = std::env::args()
        .skip(1)
        .filter_map(|a| a.parse().ok())
        .collect();
    let arg = |i: usize, d: u64| a.get(i).copied().unwrap_or(d);
    let (n, res, photons, repeats) = (arg(0, 4), arg(1, 24), arg(2, 20_000), arg(3, 9));
    let mut s = GiScene::from_animated(&cornell::cornell_box_subdivided(n as u32));
    let t0 = Instant::now();
    let b = bake(
        &s.positions,
        &s.triangles,
        &IFieldConfig {
            res: res as u32,
            slices: None,
        },
        &|_, _| {},
    )
    .unwrap();
    let f = IntersectionField::new(&b, &s.positions, &s.triangles).unwrap();
    println!(
        "cornell:{n}: {} vertices, {} triangles, res {res}, bake + index {:.1} ms, {} threads, refine {}",
        s.positions.len(),
        s.triangles.len(),
        1e3 * t0.elapsed().as_secs_f64(),
        rayon::current_num_threads(),
        refine().name()
    );
    let cfg = GiConfig {
        photons: photons as u32,
        ..GiConfig::default()
    };
    let light = s
        .object
        .iter()
        .zip(&s.emission)
        .find(|(_, e)| e.max_element() > 0.0)
        .map(|(&o, _)| o)
        .unwrap();
    let rays = FieldRays {
        field: &f,
        refine: refine(),
    };
    let geo = prt_accel::Geometry {
        positions: &s.positions,
        triangles: &s.triangles,
        spheres: &[],
    };
    let bvh = prt_accel::Bvh::build(&geo, prt_accel::Backend::Obvhs).unwrap();
    let mut bvh_total = Vec::new();
    let (mut total, mut direct, mut phot, mut gath) =
        (Vec::new(), Vec::new(), Vec::new(), Vec::new());
    let mut last = None;
    let mut last_bvh: Option<GiSolution> = None;
    for k in 0..repeats + 1 {
        let d = if k % 2 == 0 { 0.05 } else { -0.05 };
        move_object(
            &mut s,
            light,
            Affine3A::from_translation(Vec3::new(d, 0.0, 0.0)),
        );
        // The same solve by ray casting (the light's triangles at rest, as in the field),
        // interleaved, as the in-process baseline.
        let t = Instant::now();
        let (bsol, _) = solve_timed(&s, &bvh, &cfg);
        last_bvh = Some(bsol);
        if k > 0 {
            bvh_total.push(t.elapsed().as_secs_f64());
        }
        let t = Instant::now();
        let (sol, tm) = solve_timed(&s, &rays, &cfg);
        if k > 0 {
            total.push(t.elapsed().as_secs_f64());
            direct.push(tm.direct_s);
            phot.push(tm.photons_s);
            gath.push(tm.gather_s);
        }
        last = Some(sol);
    }
    let sol = last.unwrap();
    println!(
        "light move by obvhs ray casting (same estimator, interleaved): {:.2} ms, field / obvhs time {:.2}",
        1e3 * median(bvh_total.clone()),
        median(total.clone()) / median(bvh_total)
    );
    println!(
        "light move: {:.2} ms median of {repeats} (direct {:.2} ms, photons {:.2} ms, gather {:.2} ms), {:.2} updates/s",
        1e3 * median(total.clone()),
        1e3 * median(direct),
        1e3 * median(phot),
        1e3 * median(gath),
        1.0 / median(total)
    );
    println!(
        "flux: emitted {:.6} first {:.6} deposited {:.6} escaped {:.6}",
        sol.flux.emitted.x, sol.flux.first_hit.x, sol.flux.deposited.x, sol.flux.escaped.x
    );
    println!("checksum {:016x}", checksum(&sol));
    // The same estimator by ray casting, same seed: how far the field's answers move it.
    let b = last_bvh.unwrap();
    let rel = |x: &[Vec3], y: &[Vec3]| {
        let (mut num, mut den) = (0f64, 0f64);
        for (a, b) in x.iter().zip(y) {
            num += f64::from((*a - *b).length_squared());
            den += f64::from(b.length_squared());
        }
        100.0 * (num / den.max(1e-30)).sqrt()
    };
    println!(
        "field vs ray casting (same estimator and seed): direct {:.4} %, indirect {:.4} % relative RMS",
        rel(&sol.direct, &b.direct),
        rel(&sol.indirect, &b.indirect)
    );
    object_moves(&mut s, res as u32, &cfg, repeats as usize);
    photon_rays(&s, &f, &cfg);
}

/// The object-move update of `prt bench ifield`: the small box moves by ±0.05 in z through
/// a local field (a [`DynamicField`] of the scene at rest), and the GI is re-solved.
fn object_moves(s: &mut GiScene, res: u32, cfg: &GiConfig, repeats: usize) {
    use prt_ifield::{DynamicField, LocalField};
    let cfg_f = IFieldConfig { res, slices: None };
    // The Cornell box's objects: floor, ceiling, back, right, left, small box, tall box, light.
    let movable = 5u32;
    let first = s.object.iter().position(|&x| x == movable).unwrap() as u32;
    let n = s.object.iter().filter(|&&x| x == movable).count() as u32;
    let verts = s.object_vertices(movable);
    let local_pos = s.positions[verts.clone()].to_vec();
    let local_tris: Vec<[u32; 3]> = s.triangles[first as usize..(first + n) as usize]
        .iter()
        .map(|t| t.map(|v| v - verts.start as u32))
        .collect();
    let lb = bake(&local_pos, &local_tris, &cfg_f, &|_, _| {}).unwrap();
    let mut local = LocalField::new(&lb, &local_pos, &local_tris, first).unwrap();
    local.refine = refine();
    let gb = bake(&s.positions, &s.triangles, &cfg_f, &|_, _| {}).unwrap();
    let mut global = IntersectionField::new(&gb, &s.positions, &s.triangles).unwrap();
    global.occluder_refine = refine();
    let mut dynamic = DynamicField::new(global, &s.positions, &s.triangles, vec![local]).unwrap();
    let mut placed = Affine3A::IDENTITY;
    let mut times = Vec::new();
    let mut last = None;
    for k in 0..repeats + 1 {
        let d = if k % 2 == 0 { 0.05 } else { -0.05 };
        let step = Affine3A::from_translation(Vec3::new(0.0, 0.0, d));
        move_object(s, movable, step);
        placed = step * placed;
        let t0 = Instant::now();
        dynamic.set_transform(0, placed).unwrap();
        let (sol, _) = solve_timed(s, &dynamic, cfg);
        if k > 0 {
            times.push(t0.elapsed().as_secs_f64());
        }
        last = Some(sol);
    }
    let t = median(times);
    println!(
        "object move (local field, refine {}): {:.2} ms median of {repeats}, {:.2} updates/s, checksum {:016x}",
        refine().name(),
        1e3 * t,
        1.0 / t,
        checksum(&last.unwrap())
    );
}

/// The photon rays of one solve, recorded, then timed by kind (hits, misses) through the
/// field and through obvhs.
fn photon_rays(s: &GiScene, f: &IntersectionField, cfg: &GiConfig) {
    use prt_geom::Ray;
    let rec = std::sync::Mutex::new(Vec::new());
    let _ = prt_ifield::gi::trace_photons(s, &s.lights(), cfg, &|r: &Ray| {
        rec.lock().unwrap().push(*r);
        f.first_hit(r, f32::INFINITY, refine())
            .map(|h| (h.triangle, h.t))
    });
    let rays = rec.into_inner().unwrap();
    let geo = prt_accel::Geometry {
        positions: &s.positions,
        triangles: &s.triangles,
        spheres: &[],
    };
    let bvh = prt_accel::Bvh::build(&geo, prt_accel::Backend::Obvhs).unwrap();
    let mut truth = vec![None; rays.len()];
    bvh.intersect_batch(&rays, &mut truth);
    let pick = |want: bool| -> Vec<Ray> {
        rays.iter()
            .zip(&truth)
            .filter(|(_, h)| h.is_some() == want)
            .map(|(r, _)| *r)
            .collect()
    };
    let (hit, miss) = (pick(true), pick(false));
    // The hit rays in a coherent order (dominant axis, then a coarse origin and direction
    // key): how much of the query cost is cache misses.
    let mut sorted = hit.clone();
    sorted.sort_by_key(|r| {
        let a = r.dir.abs();
        let ax = if a.x >= a.y && a.x >= a.z {
            0
        } else if a.y >= a.z {
            1
        } else {
            2
        };
        let q = |x: f32| ((x + 2.0) * 4.0) as u32;
        (
            ax,
            r.dir[ax] > 0.0,
            q(r.origin.x),
            q(r.origin.y),
            q(r.origin.z),
            q(r.dir.x * 2.0),
            q(r.dir.y * 2.0),
            q(r.dir.z * 2.0),
        )
    });
    let time = |f: &mut dyn FnMut()| {
        f();
        let v: Vec<f64> = (0..7)
            .map(|_| {
                let t = Instant::now();
                f();
                t.elapsed().as_secs_f64()
            })
            .collect();
        median(v)
    };
    let fallback = rays
        .iter()
        .filter(|r| f.route(r, f32::INFINITY, refine()) == prt_ifield::Route::Fallback)
        .count();
    let c = f.cell_stats();
    println!(
        "cells: {:.2} MB, {} cells, {} dense, {} lists, longest {}",
        c.bytes as f64 / 1e6,
        c.n_cells,
        c.n_dense,
        c.n_lists,
        c.max_len
    );
    println!(
        "photon rays: {} ({:.1} per photon), {} miss, {:.1} % answered by the exact fallback (with cells: a dense cell)",
        rays.len(),
        rays.len() as f64 / f64::from(cfg.photons),
        miss.len(),
        100.0 * fallback as f64 / rays.len() as f64
    );
    if let Ok(n) = std::env::var("PROFILE_HITS") {
        let mut o = vec![None; hit.len()];
        for _ in 0..n.parse::<u32>().unwrap_or(10) {
            f.first_hit_batch(&hit, f32::INFINITY, refine(), &mut o);
        }
        return;
    }
    for (name, set) in [
        ("all", &rays),
        ("hits", &hit),
        ("hits sorted", &sorted),
        ("misses", &miss),
    ] {
        let mut o = vec![None; set.len()];
        let tb = time(&mut || bvh.intersect_batch(set, &mut o));
        let mut o = vec![None; set.len()];
        let tf = time(&mut || f.first_hit_batch(set, f32::INFINITY, refine(), &mut o));
        let mr = |t: f64| set.len() as f64 / t / 1e6;
        let mut t = vec![None; set.len()];
        bvh.intersect_batch(set, &mut t);
        let bad = o
            .iter()
            .zip(&t)
            .filter(|(a, b)| match (a, b) {
                (None, None) => false,
                (Some(a), Some(b)) => (a.t - b.t).abs() > 1e-4 * (1.0 + b.t),
                _ => true,
            })
            .count();
        println!(
            "  {name}: obvhs {:.2} Mrays/s, field {:.2} Mrays/s ({:.2}x obvhs), mismatch {:.3} %",
            mr(tb),
            mr(tf),
            tb / tf,
            100.0 * bad as f64 / set.len().max(1) as f64
        );
    }
}
