//! Backends against the brute-force reference on real meshes, and batched calls against
//! single calls at different thread counts.

mod common;

use prt_accel::{Bvh, Geometry, reference, workload};
use prt_geom::{Ray, Rng, sampling};

/// Extra rays from outside the mesh, aimed at its bounding sphere.
fn outside_rays(positions: &[glam::Vec3], n: usize, seed: u64) -> Vec<Ray> {
    let c = positions.iter().copied().sum::<glam::Vec3>() / positions.len() as f32;
    let r = positions
        .iter()
        .map(|p| (*p - c).length())
        .fold(0.0, f32::max);
    let mut rng = Rng::new(seed);
    (0..n)
        .map(|_| {
            let o = c + 2.0 * r * sampling::sample_uniform_sphere(rng.uniform_vec2());
            let target = c + 0.8 * r * sampling::sample_uniform_sphere(rng.uniform_vec2());
            Ray::new(o, (target - o).normalize())
        })
        .collect()
}

fn check_mesh_against_brute_force(m: &common::Mesh, n_points: usize, name: &str) {
    let g = Geometry {
        positions: &m.positions,
        triangles: &m.triangles,
        spheres: &[],
    };
    let cfg = workload::SurfaceRays {
        n_points,
        rays_per_point: 16,
        ..Default::default()
    };
    let mut rays = workload::surface_hemisphere_rays(&m.positions, &m.triangles, &cfg);
    rays.extend(outside_rays(&m.positions, 2000, 9));
    let scene = Bvh::build(&g, prt_accel::Backend::Obvhs).unwrap();
    let (mut n_occ, mut n_tie) = (0, 0);
    for ray in &rays {
        // Same triangle kernel on both sides: visibility must agree bit for bit (the BVH's
        // quantised boxes are conservative).
        let occ = reference::occluded(&g, ray, f32::INFINITY);
        assert_eq!(occ, scene.occluded(ray, f32::INFINITY), "{name}: {ray:?}");
        n_occ += usize::from(occ);
        let r = reference::intersect(&g, ray, f32::INFINITY);
        let s = scene.intersect(ray, f32::INFINITY);
        assert_eq!(r.is_some(), s.is_some(), "{name}: {ray:?}");
        if let (Some(r), Some(s)) = (r, s) {
            assert_eq!(r.t, s.t, "{name}: closest t differs for {ray:?}");
            // Equal t on two triangles (a ray through a shared edge) may pick either.
            n_tie += usize::from(r.prim_idx != s.prim_idx);
        }
    }
    assert!(
        n_tie * 1000 <= rays.len(),
        "{name}: {n_tie} different triangles at equal t"
    );
    assert!(
        n_occ > rays.len() / 20 && n_occ < rays.len(),
        "{name}: odd workload, {n_occ} occluded"
    );
}

#[test]
fn obvhs_matches_brute_force_on_elephant() {
    check_mesh_against_brute_force(&common::asset_mesh("elephant.off"), 800, "elephant");
}

#[test]
fn obvhs_matches_brute_force_on_bunny() {
    check_mesh_against_brute_force(&common::asset_mesh("bunny_1839v.obj"), 800, "bunny_1839v");
}

#[test]
fn batched_calls_equal_single_calls_at_any_thread_count() {
    let m = common::asset_mesh("elephant.off");
    let g = Geometry {
        positions: &m.positions,
        triangles: &m.triangles,
        spheres: &[],
    };
    let cfg = workload::SurfaceRays {
        n_points: 500,
        rays_per_point: 32,
        ..Default::default()
    };
    let rays = workload::surface_hemisphere_rays(&m.positions, &m.triangles, &cfg);
    assert_eq!(
        rays,
        workload::surface_hemisphere_rays(&m.positions, &m.triangles, &cfg)
    );
    for backend in common::backends() {
        let scene = Bvh::build(&g, backend).unwrap();
        let single_occ: Vec<bool> = rays.iter().map(|r| scene.occluded(r, 0.1)).collect();
        let single_hit: Vec<_> = rays
            .iter()
            .map(|r| scene.intersect(r, f32::INFINITY))
            .collect();
        for threads in [1, 2, 3] {
            let pool = rayon::ThreadPoolBuilder::new()
                .num_threads(threads)
                .build()
                .unwrap();
            let mut occ = vec![false; rays.len()];
            let mut hits = vec![None; rays.len()];
            pool.install(|| {
                scene.occluded_batch(&rays, 0.1, &mut occ);
                scene.intersect_batch(&rays, &mut hits);
            });
            assert_eq!(occ, single_occ, "{backend}, {threads} threads");
            assert_eq!(hits, single_hit, "{backend}, {threads} threads");
        }
    }
}
