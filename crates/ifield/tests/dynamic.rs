//! Dynamic objects: global ⊕ local field queries against exact ray casting of the moved
//! scene, and the invalid-line mask against brute force.

use glam::{Affine3A, Quat, Vec3};
use prt_accel::{Backend, Bvh, Geometry};
use prt_geom::sampling::sample_uniform_sphere;
use prt_geom::{Ray, Rng};
use prt_ifield::{
    DynamicField, IFieldConfig, IntersectionField, LocalField, Refine, bake, cornell,
    quantised_triangles, reference,
};

/// The Cornell box with the small box (object 5) as the moving object: positions,
/// triangles, and the object's triangle range.
fn scene() -> (Vec<Vec3>, Vec<[u32; 3]>, std::ops::Range<u32>) {
    let s = cornell::cornell_box();
    let mut first = 0u32;
    let mut range = 0..0;
    for (i, o) in s.objects.iter().enumerate() {
        let n = o.mesh.triangles.len() as u32;
        if i == 5 {
            range = first..first + n;
        }
        first += n;
    }
    let m = prt_scene::TriangleMesh::concat(s.objects.iter().map(|o| &o.mesh));
    (m.positions, m.triangles, range)
}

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

/// Both miss, or both hit at the same t (a ray through a shared edge may name either).
const TOL_T: f32 = 1e-4;

fn dynamic(
    res: u32,
    refine: Refine,
) -> (DynamicField, Vec<Vec3>, Vec<[u32; 3]>, std::ops::Range<u32>) {
    let (p, t, r) = scene();
    let cfg = |res| IFieldConfig { res, slices: None };
    let g = bake(&p, &t, &cfg(res), &|_, _| {}).unwrap();
    let mut global = IntersectionField::new(&g, &p, &t).unwrap();
    global.occluder_refine = refine;
    // The object's own mesh, in a frame equal to the world at rest.
    let ot: Vec<[u32; 3]> = t[r.start as usize..r.end as usize].to_vec();
    let lb = bake(&p, &ot, &cfg(res), &|_, _| {}).unwrap();
    let mut local = LocalField::new(&lb, &p, &ot, r.start).unwrap();
    local.refine = refine;
    let d = DynamicField::new(global, &p, &t, vec![local]).unwrap();
    (d, p, t, r)
}

/// Both query paths: the corner search (invalid lines and the exact fallback) and the
/// conservative cells (moved objects' rest triangles skipped, no fallback).
#[test]
fn moved_object_queries_equal_ray_casting_the_moved_scene() {
    for refine in [Refine::Corners, Refine::Cells] {
        moved_object_queries(refine);
    }
}

fn moved_object_queries(refine: Refine) {
    let (mut d, p, t, _) = dynamic(24, refine);
    let rays = rays(20_000, 11);
    let truth_of = |pos: &[Vec3]| {
        let bvh = Bvh::build(
            &Geometry {
                positions: pos,
                triangles: &t,
                spheres: &[],
            },
            Backend::Obvhs,
        )
        .unwrap();
        rays.iter()
            .map(|r| bvh.intersect(r, f32::INFINITY).map(|h| h.t))
            .collect::<Vec<_>>()
    };
    let disagree = |d: &DynamicField, truth: &[Option<f32>]| {
        let mut out = vec![None; rays.len()];
        let stats = d.first_hit_batch(&rays, f32::INFINITY, &mut out);
        let bad = out
            .iter()
            .zip(truth)
            .filter(|(a, b)| match (a.map(|h| h.t), b) {
                (None, None) => false,
                (Some(a), Some(b)) => (a - b).abs() > TOL_T * (1.0 + b),
                _ => true,
            })
            .count();
        (100.0 * bad as f64 / rays.len() as f64, stats)
    };
    let (at_rest, s0) = disagree(&d, &truth_of(&p));
    assert_eq!(s0.fallback, 0, "nothing moved: no fallback");
    // Move the small box: turn it about its centre and slide it towards the back left.
    let c = Vec3::new(0.335, -0.7, 0.38);
    let tr = Affine3A::from_translation(c + Vec3::new(-0.3, 0.25, -0.35))
        * Affine3A::from_quat(Quat::from_euler(glam::EulerRot::YXZ, 0.7, 0.3, -0.2))
        * Affine3A::from_translation(-c);
    d.set_transform(0, tr).unwrap();
    assert!(d.n_invalid() > 0);
    let moved = d.moved_positions();
    let (after, s1) = disagree(&d, &truth_of(&moved));
    println!(
        "{}: mismatch at rest {at_rest:.3} %, moved {after:.3} % ({} of {} rays fell back, {} invalid lines)",
        refine.name(),
        s1.fallback,
        rays.len(),
        d.n_invalid()
    );
    if refine == Refine::Cells {
        // No Cornell cell is dense: every ray is answered by the cells, exactly (measured
        // 0.000 %; the bound leaves room for a ray through a shared edge that f32 tests
        // decide differently).
        assert_eq!(s1.fallback, 0, "{s1:?}");
        assert!(at_rest <= 0.01 && after <= 0.01, "{at_rest} {after}");
    } else {
        assert!(
            s1.fallback > 0 && s1.fallback < rays.len() as u64 / 2,
            "{s1:?}"
        );
        // The field's own refinement misses (silhouettes, see tests/query.rs) stay below
        // 1 %; measured 0.3-0.5 % at res 24.
        assert!(at_rest <= 1.0 && after <= 1.0, "{at_rest} {after}");
    }
    // Moving it back and again: the result depends only on the current transforms.
    d.set_transform(0, Affine3A::IDENTITY).unwrap();
    let (back, _) = disagree(&d, &truth_of(&p));
    assert!(back <= 1.0, "{back}");
    assert!(
        d.set_transform(0, Affine3A::from_scale(Vec3::splat(1.01)))
            .is_err()
    );
}

#[test]
fn invalid_lines_hold_every_line_crossing_the_moved_object() {
    let (mut d, p, t, r) = dynamic(8, Refine::Corners);
    d.set_transform(0, Affine3A::from_translation(Vec3::new(0.0, 0.5, 0.0)))
        .unwrap();
    let space = *d.global().space();
    let q = quantised_triangles(&space, &p, &t).unwrap();
    let mut crossing = 0;
    for s in &space.slabs {
        for j in 0..s.n[1] {
            for i in 0..s.n[0] {
                for m in 0..s.n[1] {
                    for k in 0..s.n[0] {
                        let l = prt_ifield::LineCoord {
                            family: s.axis,
                            i,
                            j,
                            k,
                            m,
                        };
                        let hits_object = reference::line_crossings(&space, &q, &l)
                            .iter()
                            .any(|c| r.contains(&c.triangle));
                        if hits_object {
                            crossing += 1;
                            assert!(d.is_invalid(&l), "line {l:?} crosses the object");
                        }
                    }
                }
            }
        }
    }
    assert!(crossing > 100, "only {crossing} lines cross the object");
    assert!(d.n_invalid() >= crossing);
}
