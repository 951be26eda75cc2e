//! Analytic cases with known answers, run against every compiled backend.

mod common;

use glam::{Vec2, Vec3};
use prt_accel::{AccelError, Backend, Bvh, Geometry, PrimKind, reference};
use prt_geom::{Ray, Rng, Sphere, sampling};

/// f32 rounding of a quadratic solve or a Möller–Trumbore test at distances of order 1–10.
const TOL_T: f32 = 1e-5;

fn unit_sphere_scene(backend: Backend) -> Bvh {
    let spheres = [Sphere::new(Vec3::ZERO, 1.0)];
    Bvh::build(
        &Geometry {
            spheres: &spheres,
            ..Default::default()
        },
        backend,
    )
    .unwrap()
}

#[test]
fn ray_into_unit_sphere_from_outside_hits_at_distance_minus_one() {
    for backend in common::backends() {
        let scene = unit_sphere_scene(backend);
        let mut rng = Rng::new(1);
        for _ in 0..200 {
            let d = 1.5 + 10.0 * rng.uniform_f32();
            let w = sampling::sample_uniform_sphere(rng.uniform_vec2());
            let ray = Ray::new(d * w, -w);
            let h = scene.intersect(&ray, f32::INFINITY).expect("must hit");
            assert!(
                (h.t - (d - 1.0)).abs() < TOL_T * d,
                "{backend}: d = {d}, t = {}",
                h.t
            );
            assert_eq!((h.kind, h.prim_idx), (PrimKind::Sphere, 0));
            assert!(
                (h.normal - w).length() < 1e-3,
                "{backend}: normal {} vs {w}",
                h.normal
            );
            assert!(scene.occluded(&ray, d - 1.0 + 1e-3), "{backend}");
            assert!(
                !scene.occluded(&ray, d - 1.0 - 1e-3),
                "{backend}: t_max must clip"
            );
            let away = Ray::new(d * w, w);
            assert!(scene.intersect(&away, f32::INFINITY).is_none(), "{backend}");
            assert!(!scene.occluded(&away, f32::INFINITY), "{backend}");
        }
    }
}

fn right_triangle() -> (Vec<Vec3>, Vec<[u32; 3]>) {
    (
        vec![
            Vec3::ZERO,
            Vec3::new(2.0, 0.0, 0.0),
            Vec3::new(0.0, 2.0, 0.0),
        ],
        vec![[0, 1, 2]],
    )
}

#[test]
fn triangle_hits_at_known_barycentrics_and_axis_rays_work() {
    let (positions, triangles) = right_triangle();
    let g = Geometry {
        positions: &positions,
        triangles: &triangles,
        spheres: &[],
    };
    for backend in common::backends() {
        let scene = Bvh::build(&g, backend).unwrap();
        for (u, v) in [(0.25f32, 0.5f32), (0.1, 0.1), (0.6, 0.3)] {
            let p = u * positions[1] + v * positions[2];
            // `-Vec3::Z` has −0.0 components, the case obvhs' slab test needs sanitised.
            let ray = Ray::new(p + 3.0 * Vec3::Z, -Vec3::Z);
            let h = scene.intersect(&ray, f32::INFINITY).expect("must hit");
            assert!((h.t - 3.0).abs() < TOL_T, "{backend}: t = {}", h.t);
            assert!(
                (h.uv - Vec2::new(u, v)).abs().max_element() < TOL_T,
                "{backend}: {}",
                h.uv
            );
            assert_eq!((h.kind, h.prim_idx), (PrimKind::Triangle, 0));
            assert!(
                (h.normal - Vec3::Z).length() < TOL_T,
                "{backend}: normal {}",
                h.normal
            );
            // From behind: same hit, normal not flipped.
            let back = Ray::new(p - 3.0 * Vec3::Z, Vec3::Z);
            let hb = scene
                .intersect(&back, f32::INFINITY)
                .expect("back face must hit");
            assert!((hb.normal - Vec3::Z).length() < TOL_T);
        }
        let outside = Ray::new(Vec3::new(1.5, 1.5, 3.0), -Vec3::Z);
        assert!(
            scene.intersect(&outside, f32::INFINITY).is_none(),
            "{backend}"
        );
        assert!(!scene.occluded(&outside, f32::INFINITY), "{backend}");
    }
}

#[test]
fn ray_parallel_to_a_plane_misses() {
    // A 2×2 quad in z = 0 as two triangles.
    let positions = vec![
        Vec3::new(-1.0, -1.0, 0.0),
        Vec3::new(1.0, -1.0, 0.0),
        Vec3::new(1.0, 1.0, 0.0),
        Vec3::new(-1.0, 1.0, 0.0),
    ];
    let triangles = vec![[0, 1, 2], [0, 2, 3]];
    let g = Geometry {
        positions: &positions,
        triangles: &triangles,
        spheres: &[],
    };
    for backend in common::backends() {
        let scene = Bvh::build(&g, backend).unwrap();
        for (z, dir) in [
            (0.5, Vec3::X),
            (0.01, Vec3::new(1.0, 1.0, 0.0).normalize()),
            (-0.2, -Vec3::Y),
        ] {
            let ray = Ray::new(Vec3::new(-3.0 * dir.x, -3.0 * dir.y, z), dir);
            assert!(!scene.occluded(&ray, f32::INFINITY), "{backend}: z = {z}");
            assert!(
                scene.intersect(&ray, f32::INFINITY).is_none(),
                "{backend}: z = {z}"
            );
        }
        let down = Ray::new(
            Vec3::new(0.3, -0.2, 1.0),
            Vec3::new(0.1, 0.0, -1.0).normalize(),
        );
        assert!(scene.occluded(&down, f32::INFINITY), "{backend}");
    }
}

#[test]
fn closest_hit_picks_nearer_of_sphere_and_triangle() {
    let (mut positions, triangles) = right_triangle();
    for p in &mut positions {
        p.z = -5.0;
    }
    let spheres = [
        Sphere::new(Vec3::new(0.5, 0.5, -2.0), 0.5),
        Sphere::new(Vec3::new(0.5, 0.5, -8.0), 0.5),
    ];
    let g = Geometry {
        positions: &positions,
        triangles: &triangles,
        spheres: &spheres,
    };
    for backend in common::backends() {
        let scene = Bvh::build(&g, backend).unwrap();
        let ray = Ray::new(Vec3::new(0.5, 0.5, 0.0), -Vec3::Z);
        let h = scene.intersect(&ray, f32::INFINITY).unwrap();
        assert_eq!((h.kind, h.prim_idx), (PrimKind::Sphere, 0), "{backend}");
        assert!((h.t - 1.5).abs() < TOL_T);
        let beyond = Ray::new(Vec3::new(0.5, 0.5, -3.0), -Vec3::Z);
        let h = scene.intersect(&beyond, f32::INFINITY).unwrap();
        assert_eq!((h.kind, h.prim_idx), (PrimKind::Triangle, 0), "{backend}");
        assert!((h.t - 2.0).abs() < TOL_T);
        // Inside sphere 1: the far side.
        let inside = Ray::new(Vec3::new(0.5, 0.5, -8.0), Vec3::X);
        let h = scene.intersect(&inside, f32::INFINITY).unwrap();
        assert_eq!((h.kind, h.prim_idx), (PrimKind::Sphere, 1), "{backend}");
        assert!((h.t - 0.5).abs() < TOL_T, "{backend}: t = {}", h.t);
    }
}

#[test]
fn sphere_bvh_matches_brute_force_on_random_sphere_sets() {
    let mut rng = Rng::new(4);
    let spheres: Vec<Sphere> = (0..2000)
        .map(|_| {
            let c =
                Vec3::new(rng.uniform_f32(), rng.uniform_f32(), rng.uniform_f32()) * 20.0 - 10.0;
            Sphere::new(c, 0.05 + 0.3 * rng.uniform_f32())
        })
        .collect();
    let g = Geometry {
        spheres: &spheres,
        ..Default::default()
    };
    let rays: Vec<Ray> = (0..5000)
        .map(|_| {
            let o =
                Vec3::new(rng.uniform_f32(), rng.uniform_f32(), rng.uniform_f32()) * 24.0 - 12.0;
            Ray::new(o, sampling::sample_uniform_sphere(rng.uniform_vec2()))
        })
        .collect();
    for backend in common::backends() {
        let scene = Bvh::build(&g, backend).unwrap();
        let mut n_hit = 0;
        for ray in &rays {
            let r = reference::intersect(&g, ray, f32::INFINITY);
            let s = scene.intersect(ray, f32::INFINITY);
            assert_eq!(r.is_some(), s.is_some(), "{backend}: {ray:?}");
            if let (Some(r), Some(s)) = (r, s) {
                n_hit += 1;
                assert_eq!(r.prim_idx, s.prim_idx, "{backend}");
                assert!(
                    (r.t - s.t).abs() <= 1e-4 * r.t.max(1.0),
                    "{backend}: {} vs {}",
                    r.t,
                    s.t
                );
            }
            for t_max in [1.0, 5.0] {
                assert_eq!(
                    reference::occluded(&g, ray, t_max),
                    scene.occluded(ray, t_max)
                );
            }
        }
        assert!(n_hit > 500, "workload too easy: {n_hit} hits");
    }
}

#[test]
fn empty_scene_misses_everything() {
    for backend in common::backends() {
        let scene = Bvh::build(&Geometry::default(), backend).unwrap();
        let ray = Ray::new(Vec3::ZERO, Vec3::Y);
        assert!(!scene.occluded(&ray, f32::INFINITY));
        assert!(scene.intersect(&ray, f32::INFINITY).is_none());
    }
}

#[test]
fn invalid_geometry_and_missing_backend_are_errors() {
    let (positions, _) = right_triangle();
    let bad = [[0, 1, 3]];
    let g = Geometry {
        positions: &positions,
        triangles: &bad,
        spheres: &[],
    };
    let e = Bvh::build(&g, Backend::Obvhs)
        .err()
        .expect("index out of range");
    assert!(
        matches!(e, AccelError::Invalid(_)) && e.to_string().contains("triangle 0"),
        "{e}"
    );
    let nan = [Vec3::new(f32::NAN, 0.0, 0.0)];
    let e = Bvh::build(
        &Geometry {
            positions: &nan,
            ..Default::default()
        },
        Backend::Obvhs,
    );
    assert!(matches!(e, Err(AccelError::Invalid(_))));
    let zero = [Sphere::new(Vec3::ZERO, 0.0)];
    let e = Bvh::build(
        &Geometry {
            spheres: &zero,
            ..Default::default()
        },
        Backend::Obvhs,
    );
    assert!(matches!(e, Err(AccelError::Invalid(_))));
    if !Backend::Embree.is_available() {
        let e = Bvh::build(&Geometry::default(), Backend::Embree)
            .err()
            .unwrap();
        assert!(matches!(e, AccelError::Unsupported(_)), "{e}");
    }
    assert_eq!("embree".parse::<Backend>().unwrap(), Backend::Embree);
    assert!("optix".parse::<Backend>().is_err());
}
