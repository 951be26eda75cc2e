//! GI parts: the polygon formula against quadrature, the photon tracer's furnace, and the
//! direct term against ray-cast visibility.

use glam::{Vec2, Vec3};
use prt_accel::{Backend, Bvh, Geometry};
use prt_geom::Rng;
use prt_ifield::gi::{GiConfig, GiScene, direct_at, polygon_irradiance, trace_photons};
use prt_ifield::{IFieldConfig, IntersectionField, Refine, bake, cornell};

/// Irradiance per unit radiance of triangle q at (p, n) by a 400×400 midpoint rule over the
/// triangle (the slow, obvious reference).
fn quadrature(p: Vec3, n: Vec3, q: [Vec3; 3]) -> f64 {
    let k = 400;
    let nq = (q[1] - q[0]).cross(q[2] - q[0]);
    let area = 0.5 * nq.length() as f64;
    let nq = nq.normalize();
    let mut sum = 0.0f64;
    let mut count = 0usize;
    for j in 0..k {
        for i in 0..k - j {
            // Midpoints of the sub-triangles of a k-grid (upward ones only: equal areas).
            let (a, b) = (
                (i as f32 + 1.0 / 3.0) / k as f32,
                (j as f32 + 1.0 / 3.0) / k as f32,
            );
            let x = q[0] + (q[1] - q[0]) * a + (q[2] - q[0]) * b;
            let d = x - p;
            let r2 = d.length_squared() as f64;
            let c = (n.dot(d).max(0.0) as f64) * (nq.dot(-d).abs() as f64) / (r2 * r2);
            sum += c;
            count += 1;
        }
    }
    sum * area / count as f64
}

/// Midpoint-rule error on these configurations (receiver ≥ 0.3 from the triangle): below 0.5 %.
const TOL_QUADRATURE_REL: f64 = 5e-3;

#[test]
fn polygon_formula_matches_quadrature_including_horizon_clipping() {
    let q = [
        Vec3::new(-0.5, 1.0, -0.4),
        Vec3::new(0.6, 1.2, -0.3),
        Vec3::new(0.1, 0.9, 0.7),
    ];
    for (p, n) in [
        (Vec3::ZERO, Vec3::Y),
        (
            Vec3::new(0.3, 0.2, 0.1),
            Vec3::new(0.3, 1.0, -0.2).normalize(),
        ),
        // Straddles the horizon: the plane of n cuts the triangle.
        (
            Vec3::new(0.0, 1.0, -1.0),
            Vec3::new(0.0, 0.3, 1.0).normalize(),
        ),
        (Vec3::new(0.0, 0.5, 0.0), Vec3::X),
    ] {
        let e = polygon_irradiance(p, n, q);
        let r = quadrature(p, n, q);
        assert!(
            (e - r).abs() <= TOL_QUADRATURE_REL * r.max(1e-3),
            "{p} {n}: {e} vs {r}"
        );
    }
    // A huge triangle above the point fills the hemisphere: E → π.
    let big = [
        Vec3::new(-1e4, 1.0, -1e4),
        Vec3::new(1e4, 1.0, -1e4),
        Vec3::new(0.0, 1.0, 2e4),
    ];
    let e = polygon_irradiance(Vec3::ZERO, Vec3::Y, big);
    assert!((e - std::f64::consts::PI).abs() < 1e-3, "{e}");
    // Behind the receiver: nothing.
    assert_eq!(
        polygon_irradiance(Vec3::new(0.0, 2.0, 0.0), Vec3::Y, q),
        0.0
    );
}

/// An inward-facing cube whose walls all emit radiance 1 and reflect ρ.
fn furnace(rho: f32) -> GiScene {
    let s = cornell::cornell_box_subdivided(2);
    let m = &s.objects[5].mesh; // small box: closed
    let c = m.positions.iter().copied().sum::<Vec3>() / m.positions.len() as f32;
    let positions: Vec<Vec3> = m.positions.iter().map(|&p| (p - c) * 3.0).collect();
    let triangles: Vec<[u32; 3]> = m.triangles.iter().map(|t| [t[0], t[2], t[1]]).collect();
    let normals = prt_scene::area_weighted_normals(&positions, &triangles);
    let n = triangles.len();
    GiScene {
        positions,
        normals,
        triangles,
        albedo: vec![Vec3::splat(rho); n],
        emission: vec![Vec3::ONE; n],
        object: Vec::new(),
    }
}

#[test]
fn photon_tracer_passes_the_furnace_test() {
    for rho in [0.3f32, 0.6] {
        let s = furnace(rho);
        let b = bake(
            &s.positions,
            &s.triangles,
            &IFieldConfig {
                res: 24,
                slices: None,
            },
            &|_, _| {},
        )
        .unwrap();
        let f = IntersectionField::new(&b, &s.positions, &s.triangles).unwrap();
        let cfg = GiConfig {
            photons: 40_000,
            ..GiConfig::default()
        };
        let lights = s.lights();
        let (e, bal) = trace_photons(&s, &lights, &cfg, &|r| {
            f.first_hit(r, f32::INFINITY, Refine::Corners)
                .map(|h| (h.triangle, h.t))
        });
        let emitted = bal.emitted.x;
        // Every first hit is on a wall: nothing escapes the closed box but the field's rare
        // misses (measured 0.03 % of the flux at res 24 with corner refinement).
        assert!(bal.escaped.x <= 1e-3 * emitted, "{bal:?}");
        assert!(
            (bal.first_hit.x - emitted).abs() <= 1e-3 * emitted,
            "{bal:?}"
        );
        // Later hits carry Φ·ρ/(1−ρ) in expectation; per-photon variance ρ/(1−ρ)² gives a
        // standard error below 1 % at 40k photons: 4 % is > 4 sigma.
        let expect = f64::from(rho / (1.0 - rho));
        let got = bal.deposited.x / emitted;
        assert!(
            (got - expect).abs() <= 0.04 * expect,
            "rho {rho}: {got} vs {expect}"
        );
        // Uniform enclosure: the irradiance is Φρ/(1−ρ)/A everywhere; the mean vertex value agrees.
        let area: f64 = (0..s.triangles.len())
            .map(|t| {
                let [a, b2, c] = s.triangles[t].map(|i| s.positions[i as usize]);
                0.5 * (b2 - a).cross(c - a).length() as f64
            })
            .sum();
        let mean = e.iter().map(|v| f64::from(v.x)).sum::<f64>() / e.len() as f64;
        let expect_e = emitted * expect / area;
        assert!(
            (mean - expect_e).abs() <= 0.06 * expect_e,
            "mean E {mean} vs {expect_e}"
        );
    }
}

#[test]
fn direct_light_through_the_field_matches_ray_cast_visibility() {
    let scene = GiScene::from_animated(&cornell::cornell_box_subdivided(4));
    let b = bake(
        &scene.positions,
        &scene.triangles,
        &IFieldConfig {
            res: 32,
            slices: None,
        },
        &|_, _| {},
    )
    .unwrap();
    let f = IntersectionField::new(&b, &scene.positions, &scene.triangles).unwrap();
    let bvh = Bvh::build(
        &Geometry {
            positions: &scene.positions,
            triangles: &scene.triangles,
            spheres: &[],
        },
        Backend::Obvhs,
    )
    .unwrap();
    let cfg = GiConfig {
        light_samples: 64,
        ..GiConfig::default()
    };
    let lights = scene.lights();
    let eps = cfg.eps;
    let (mut num, mut den) = (0.0f64, 0.0f64);
    for v in (0..scene.positions.len()).step_by(3) {
        let n = scene.normals[v];
        let p = scene.positions[v] + n * eps;
        let a = direct_at(
            &scene,
            &lights,
            p,
            n,
            &cfg,
            &mut Rng::for_item(5, v as u64),
            &|x, y| f.visible(x, y, eps),
        );
        let r = direct_at(
            &scene,
            &lights,
            p,
            n,
            &cfg,
            &mut Rng::for_item(5, v as u64),
            &|x, y| {
                let d = y - x;
                let len = d.length();
                !prt_accel::Occluder::occluded(
                    &bvh,
                    &prt_geom::Ray::new(x + d / len * eps, d / len),
                    len - 2.0 * eps,
                )
            },
        );
        assert!(
            a.1.cmple(a.0 + Vec3::splat(1e-4)).all(),
            "H·V above H at vertex {v}"
        );
        num += f64::from((a.1 - r.1).abs().element_sum());
        den += f64::from(r.1.element_sum());
    }
    let rel = num / den;
    println!(
        "direct: relative L1 difference i-field vs BVH visibility {:.4} %",
        100.0 * rel
    );
    // Measured ≈ 0.1 %: the same light samples, only visibility answers differ.
    assert!(rel < 0.01, "{rel}");
    let _ = Vec2::ZERO;
}

/// Photon tracing in waves gives bit-identical sums whether each wave is queried in the
/// field's line order or in photon order, and on one thread or several (every photon has
/// its own stream, and the sums are formed in photon order).
#[test]
fn photon_tracing_does_not_depend_on_ray_order_or_thread_count() {
    let s = GiScene::from_animated(&cornell::cornell_box_subdivided(2));
    let b = bake(
        &s.positions,
        &s.triangles,
        &IFieldConfig {
            res: 16,
            slices: None,
        },
        &|_, _| {},
    )
    .unwrap();
    let f = IntersectionField::new(&b, &s.positions, &s.triangles).unwrap();
    let cfg = GiConfig {
        photons: 3_000,
        ..GiConfig::default()
    };
    let lights = s.lights();
    let hit = |r: &prt_geom::Ray| {
        f.first_hit(r, f32::INFINITY, Refine::Corners)
            .map(|h| (h.triangle, h.t))
    };
    let key = |r: &prt_geom::Ray| f.line_key(r);
    let plain = trace_photons(&s, &lights, &cfg, &hit);
    let ordered = prt_ifield::gi::trace_photons_ordered(&s, &lights, &cfg, &hit, Some(&key));
    let one = rayon::ThreadPoolBuilder::new()
        .num_threads(1)
        .build()
        .unwrap()
        .install(|| prt_ifield::gi::trace_photons_ordered(&s, &lights, &cfg, &hit, Some(&key)));
    assert!(plain.1.deposited.x > 0.0);
    assert_eq!(plain, ordered);
    assert_eq!(plain, one);
}

#[test]
fn boundary_vertices_are_evaluated_just_inside_their_own_face() {
    // The floor of the box split 2×: a 3×3 grid of vertices on the plane y = −1, x and z in
    // [−1, 1]; the centre vertex is interior, the other eight lie on the floor's boundary.
    let s = GiScene::from_animated(&cornell::cornell_box_subdivided(2));
    let points = s.eval_points();
    let (lo, hi) = s.positions.iter().fold(
        (Vec3::splat(f32::INFINITY), Vec3::splat(f32::NEG_INFINITY)),
        |(lo, hi), &p| (lo.min(p), hi.max(p)),
    );
    let step = prt_ifield::gi::NUDGE_REL * (hi - lo).length();
    let floor = s.object_vertices(0);
    assert_eq!(floor.len(), 9);
    for v in floor {
        let (p, q) = (s.positions[v], points[v]);
        if p.x.abs() < 1e-6 && p.z.abs() < 1e-6 {
            assert_eq!(q, p, "the interior vertex stays");
            continue;
        }
        let moved = q - p;
        assert!((moved.length() - step).abs() <= 1e-3 * step, "{p} → {q}");
        assert!(moved.y.abs() <= 1e-6, "within the floor's plane: {p} → {q}");
        // Strictly inside the floor: off every edge the vertex lies on.
        for c in [q.x, q.z] {
            assert!(c.abs() < 1.0 - 0.5 * step, "{p} → {q}");
        }
    }
}
