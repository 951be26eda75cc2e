//! Geometry beyond the coordinate range is refused (it used to panic inside obvhs), the
//! largest allowed scale still traces correctly, and the brute-force `Occluder` agrees
//! with the `Bvh` through the trait.

mod common;

use glam::Vec3;
use prt_accel::{AccelError, Backend, Bvh, Geometry, Occluder, reference::BruteForce, workload};
use prt_geom::{MAX_ABS_COORDINATE, Ray, Sphere};

fn scaled_tetrahedron(scale: f32) -> (Vec<Vec3>, Vec<[u32; 3]>) {
    let p = vec![
        Vec3::new(0.0, 0.0, 0.0),
        Vec3::new(1.0, 0.0, 0.0),
        Vec3::new(0.0, 1.0, 0.0),
        Vec3::new(0.0, 0.0, 1.0),
    ]
    .into_iter()
    .map(|v| v * scale)
    .collect();
    (p, vec![[0, 2, 1], [0, 1, 3], [0, 3, 2], [1, 2, 3]])
}

#[test]
fn coordinates_beyond_the_range_are_an_error_not_a_panic() {
    for scale in [2e12f32, 1e20, -1e25, 3e38] {
        let (positions, triangles) = scaled_tetrahedron(scale);
        let g = Geometry {
            positions: &positions,
            triangles: &triangles,
            spheres: &[],
        };
        for backend in common::backends() {
            match Bvh::build(&g, backend) {
                Err(AccelError::Invalid(m)) => assert!(m.contains("rescale"), "{m}"),
                Err(e) => panic!("scale {scale}: unexpected error {e}"),
                Ok(_) => panic!("scale {scale}: built a BVH over out-of-range geometry"),
            }
        }
    }
    let spheres = [Sphere {
        center: Vec3::new(MAX_ABS_COORDINATE, 0.0, 0.0),
        radius: MAX_ABS_COORDINATE,
    }];
    let g = Geometry {
        spheres: &spheres,
        ..Geometry::default()
    };
    assert!(matches!(
        Bvh::build(&g, Backend::Obvhs),
        Err(AccelError::Invalid(_))
    ));
}

#[test]
fn the_largest_allowed_scale_still_traces_like_the_reference() {
    let (positions, triangles) = scaled_tetrahedron(0.9 * MAX_ABS_COORDINATE);
    let g = Geometry {
        positions: &positions,
        triangles: &triangles,
        spheres: &[],
    };
    let bvh = Bvh::build(&g, Backend::Obvhs).unwrap();
    let c = 0.2 * MAX_ABS_COORDINATE;
    // From inside, every direction hits; from outside pointing away, none.
    for d in [Vec3::X, Vec3::Y, Vec3::Z, -Vec3::ONE.normalize()] {
        let inside = Ray::new(Vec3::splat(c), d);
        assert!(bvh.occluded(&inside, f32::INFINITY));
        let hit = bvh.intersect(&inside, f32::INFINITY).unwrap();
        let reference = prt_accel::reference::intersect(&g, &inside, f32::INFINITY).unwrap();
        assert_eq!(hit.prim_idx, reference.prim_idx);
        let outside = Ray::new(Vec3::splat(-c), -Vec3::ONE.normalize());
        assert!(!bvh.occluded(&outside, f32::INFINITY));
    }
}

#[test]
fn brute_force_occluder_agrees_with_the_bvh_through_the_trait() {
    let m = common::asset_mesh("bunny_1839v.obj");
    let spheres = [Sphere {
        center: Vec3::new(0.0, 0.1, 0.0),
        radius: 0.02,
    }];
    let g = Geometry {
        positions: &m.positions,
        triangles: &m.triangles,
        spheres: &spheres,
    };
    let cfg = workload::SurfaceRays {
        n_points: 300,
        rays_per_point: 8,
        ..Default::default()
    };
    let rays = workload::surface_hemisphere_rays(&m.positions, &m.triangles, &cfg);
    assert_eq!(rays.len(), 2400);
    let bvh = Bvh::build(&g, Backend::Obvhs).unwrap();
    let brute = BruteForce { geometry: g };
    let occluders: [&dyn Occluder; 2] = [&bvh, &brute];
    let mut answers = Vec::new();
    for (k, o) in occluders.iter().enumerate() {
        let mut batch = vec![false; rays.len()];
        o.occluded_batch(&rays, f32::INFINITY, &mut batch);
        let single: Vec<bool> = rays.iter().map(|r| o.occluded(r, f32::INFINITY)).collect();
        assert_eq!(batch, single, "occluder {k}: batch and single calls differ");
        // A short t_max never blocks more than an infinite one.
        let mut short = vec![false; rays.len()];
        o.occluded_batch(&rays, 1e-3, &mut short);
        assert!(short.iter().zip(&batch).all(|(s, b)| !s || *b));
        answers.push(batch);
    }
    let differ = answers[0]
        .iter()
        .zip(&answers[1])
        .filter(|(a, b)| a != b)
        .count();
    // Both run the same Möller–Trumbore test on the same f32 data; only rays grazing a
    // shared edge may differ between traversal orders.
    const TOL_GRAZING_RAYS: usize = 3;
    assert!(
        differ <= TOL_GRAZING_RAYS,
        "{differ} of {} rays differ",
        rays.len()
    );
    let n_occluded = answers[1].iter().filter(|&&o| o).count();
    assert!(n_occluded > 100 && n_occluded < rays.len(), "{n_occluded}");
}
