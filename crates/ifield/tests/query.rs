//! Queries against exact ray casting (obvhs BVH): the mismatch table by resolution and
//! refinement, occlusion, visibility and all hits.

use glam::Vec3;
use prt_accel::{Backend, Bvh, Geometry, Occluder};
use prt_geom::sampling::sample_uniform_sphere;
use prt_geom::{Ray, Rng};
use prt_ifield::{IFieldConfig, IntersectionField, Refine, Route, bake, cornell};

fn cornell_mesh() -> (Vec<Vec3>, Vec<[u32; 3]>) {
    let s = cornell::cornell_box();
    let m = prt_scene::TriangleMesh::concat(s.objects.iter().map(|o| &o.mesh));
    (m.positions, m.triangles)
}

/// The field of the Cornell box at `res`, indexed for queries.
fn cornell_field(p: &[Vec3], t: &[[u32; 3]], res: u32) -> IntersectionField {
    let b = bake(p, t, &IFieldConfig { res, slices: None }, &|_, _| {}).unwrap();
    IntersectionField::new(&b, p, t).unwrap()
}

/// Rays from uniform points of the box interior in uniform directions.
fn rays(n: usize, seed: u64) -> Vec<Ray> {
    (0..n)
        .map(|i| {
            let mut r = Rng::for_item(seed, i as u64);
            let o = Vec3::new(r.uniform_f32(), r.uniform_f32(), r.uniform_f32()) * 1.96
                - Vec3::splat(0.98);
            Ray::new(o, sample_uniform_sphere(r.uniform_vec2()))
        })
        .collect()
}

/// Hits agree when both miss, or both hit at the same `t` (a ray through a shared edge may
/// name either triangle). The t tolerance is far below any distance between distinct
/// surfaces of the scene and far above f32 rounding of t ≈ 1.
const TOL_T: f32 = 1e-4;

fn mismatch(field: &IntersectionField, bvh: &Bvh, rays: &[Ray], refine: Refine) -> f64 {
    let bad = rays
        .iter()
        .filter(|r| {
            let a = field.first_hit(r, f32::INFINITY, refine).map(|h| h.t);
            let b = bvh.intersect(r, f32::INFINITY).map(|h| h.t);
            match (a, b) {
                (None, None) => false,
                (Some(a), Some(b)) => (a - b).abs() > TOL_T * (1.0 + b),
                _ => true,
            }
        })
        .count();
    bad as f64 / rays.len() as f64
}

#[test]
fn mismatch_falls_with_resolution_and_refinement() {
    let (p, t) = cornell_mesh();
    let bvh = Bvh::build(
        &Geometry {
            positions: &p,
            triangles: &t,
            spheres: &[],
        },
        Backend::Obvhs,
    )
    .unwrap();
    let rays = rays(20_000, 7);
    println!("res | none % | nearest % | corners % | cells % | cells answered by corners %");
    let mut rows = Vec::new();
    for res in [8, 16, 32] {
        let f = cornell_field(&p, &t, res);
        let mut row: Vec<f64> = Refine::ALL
            .iter()
            .map(|&r| 100.0 * mismatch(&f, &bvh, &rays, r))
            .collect();
        let dense = rays
            .iter()
            .filter(|r| f.route(r, f32::INFINITY, Refine::Cells) != Route::Field)
            .count();
        row.push(100.0 * dense as f64 / rays.len() as f64);
        println!(
            "{res} | {:.2} | {:.2} | {:.2} | {:.3} | {:.2}",
            row[0], row[1], row[2], row[3], row[4]
        );
        rows.push(row);
    }
    for row in &rows {
        // The nearest line alone does not help: its list misses the coplanar twin of a
        // split quad as often as it corrects the table's answer (8.3 vs 8.5 % at res 32).
        assert!(
            row[2] < row[0] && row[2] < row[1],
            "corner lines must help: {rows:?}"
        );
    }
    assert!(
        rows[2][0] < rows[0][0],
        "unrefined mismatch must fall with resolution: {rows:?}"
    );
    // Measured 1.00 / 0.06 / 0.03 % at res 8 / 16 / 32 with the mesh walk (0.39 % at res 32
    // before it; see the printed table). The target is 1 %; 0.1 % at res 32 keeps
    // what the walk bought (the rays are seeded, so the table does not move between runs).
    const TOL_CORNERS_RES32_PERCENT: f64 = 0.1;
    assert!(
        rows[2][2] <= TOL_CORNERS_RES32_PERCENT,
        "corners mismatch at res 32: {rows:?}"
    );
    // Cells are exact by construction (conservative lists, tested against brute force in
    // the crate's unit tests): measured 0.000 % at every resolution, and no Cornell cell is
    // dense (no ray goes to the corner search). The bound leaves room for a ray through a
    // shared edge that f32 Möller–Trumbore and obvhs decide differently.
    const TOL_CELLS_PERCENT: f64 = 0.01;
    for row in &rows {
        assert!(row[3] <= TOL_CELLS_PERCENT, "cells mismatch: {rows:?}");
        assert!(row[4] == 0.0, "dense Cornell cells: {rows:?}");
    }
}

#[test]
fn occlusion_and_visibility_agree_with_ray_casting() {
    let (p, t) = cornell_mesh();
    let bvh = Bvh::build(
        &Geometry {
            positions: &p,
            triangles: &t,
            spheres: &[],
        },
        Backend::Obvhs,
    )
    .unwrap();
    let f = cornell_field(&p, &t, 32);
    let rays = rays(10_000, 3);
    let mut bad = 0;
    for (i, r) in rays.iter().enumerate() {
        let t_max = 0.2 + (i % 7) as f32 * 0.3;
        bad += usize::from(f.occluded(r, t_max) != bvh.occluded(r, t_max));
    }
    // Measured 0.0x %: rays whose blocker is not a candidate of any corner line.
    assert!(
        bad * 100 <= rays.len(),
        "{bad} of {} occlusion answers differ",
        rays.len()
    );
    // A light sample seen from the floor centre: the boxes do not block the straight-up
    // segment, the large box blocks a segment through it.
    assert!(f.visible(Vec3::new(0.0, -1.0, 0.0), Vec3::new(0.0, 0.99, 0.0), 1e-4));
    assert!(!f.visible(
        Vec3::new(-0.33, -1.0, -0.28),
        Vec3::new(-0.33, 0.99, -0.28),
        1e-4
    ));
}

#[test]
fn all_hits_list_every_crossing_in_order() {
    let (p, t) = cornell_mesh();
    let f = cornell_field(&p, &t, 24);
    // Straight down through the large box: ceiling... light? no: x = -0.33 misses the light.
    let r = Ray::new(Vec3::new(-0.33, 0.95, -0.28), -Vec3::Y);
    let hits = f.all_hits(&r);
    let ts: Vec<f32> = hits.iter().map(|h| h.t).collect();
    // Box top at y = −0.4 + 0.61 = 0.21, bottom at −1.01 (below the floor), floor at −1.
    assert_eq!(hits.len(), 3, "{hits:?}");
    assert!((ts[0] - (0.95 - 0.21)).abs() < 1e-4, "{ts:?}");
    assert!((ts[1] - 1.95).abs() < 1e-4, "{ts:?}");
    assert!((ts[2] - 1.96).abs() < 1e-4, "{ts:?}");
    assert!(ts.windows(2).all(|w| w[0] <= w[1]));
}

#[test]
fn query_stages_report_the_family_and_the_cell_list() {
    let (p, t) = cornell_mesh();
    let f = cornell_field(&p, &t, 16);
    let rays = rays(2_000, 3);
    let (mut fam, mut len) = (vec![0u32; rays.len()], vec![0u32; rays.len()]);
    f.stage_batch(&rays, prt_ifield::QueryStage::Locate, &mut fam);
    f.stage_batch(&rays, prt_ifield::QueryStage::CellList, &mut len);
    for (i, r) in rays.iter().enumerate() {
        // The family is the direction's major axis (ties go to the lower axis).
        let d = r.dir.abs();
        let axis = if d.x >= d.y && d.x >= d.z {
            0
        } else if d.y >= d.z {
            1
        } else {
            2
        };
        assert_eq!(fam[i], axis, "{r:?}");
        let listed = f.cell_work(r, f32::INFINITY).map(|w| w.0 as u32);
        assert_eq!(Some(len[i]), listed, "{r:?}");
    }
}
