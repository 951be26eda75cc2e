//! The whole GI solve: through the field against the same estimator on ray-cast (BVH)
//! queries, the light-move update against a re-baked field, and the room scene.

use glam::{Affine3A, Vec3};
use prt_ifield::gi::{FieldRays, GiConfig, GiScene, GiSolution, move_object, solve_with};
use prt_ifield::{IFieldConfig, IntersectionField, Refine, bake, cornell, room};

fn field_of(s: &GiScene, res: u32) -> IntersectionField {
    let b = bake(
        &s.positions,
        &s.triangles,
        &IFieldConfig { res, slices: None },
        &|_, _| {},
    )
    .unwrap();
    IntersectionField::new(&b, &s.positions, &s.triangles).unwrap()
}

/// Luminance-free relative RMSE of `a` against `b` (sum of channels).
fn rel_rmse(a: &[Vec3], b: &[Vec3]) -> f64 {
    let n = a.len() as f64;
    let mean = b.iter().map(|v| f64::from(v.element_sum())).sum::<f64>() / n;
    let se = a
        .iter()
        .zip(b)
        .map(|(x, y)| f64::from((*x - *y).element_sum()).powi(2))
        .sum::<f64>()
        / n;
    se.sqrt() / mean
}

fn solve_field(s: &GiScene, f: &IntersectionField, cfg: &GiConfig) -> GiSolution {
    solve_refined(s, f, cfg, Refine::Corners)
}

fn solve_refined(s: &GiScene, f: &IntersectionField, cfg: &GiConfig, refine: Refine) -> GiSolution {
    solve_with(s, &FieldRays { field: f, refine }, cfg)
}

/// With [`Refine::Cells`] every query is exact, so no photon path diverges from ray
/// casting: measured 0.0000 % indirect relative RMSE at res 16 and 24 (every vertex equal
/// to print precision). The bound leaves room for a ray through a shared edge that f32
/// tests decide differently.
const TOL_INDIRECT_CELLS: f64 = 1e-3;

/// Direct light through the field against the same estimator (same light samples, same
/// seeds) on exact ray casting: the shadow rays' answers agree, so the direct terms do.
/// Measured 0.0000 % relative RMSE (every vertex equal) on the box split 2, 4 and 8 times
/// at res 16, 24 and 32. It was 8.7 % at res 24 before the refinement's mesh walk, which
/// finds the triangle a grazing shadow ray meets when the corner lines cross only its
/// neighbours (a floor vertex 1.5 cm inside the small box, whose rays leave through a side
/// face at 4° incidence), and before shadow rays stepped `eps` off their origin (a floor
/// vertex at the foot of a wall lies in the wall's plane). 0.1 % leaves room for a shadow
/// ray through a shared edge answered differently by f32 rounding.
const TOL_DIRECT_FIELD_VS_BVH: f64 = 1e-3;

/// Photon paths diverge after the first differing hit (0.02 % of the photon rays at res 24,
/// e.g. rays grazing the open front's edge where no corner line crosses the floor), and a
/// diverged photon deposits elsewhere. Measured at 20 000 photons on the box split 4 times:
/// indirect relative RMSE 5.6 % at res 16 and 1.9 % at res 24, against 25 % between two
/// seeds of the ray-cast run, i.e. 0.22× and 0.07× the estimator's own noise. Bound: 0.35×
/// (the field must change far fewer photon paths than another seed does).
const TOL_INDIRECT_VS_SEED_NOISE: f64 = 0.35;

#[test]
fn gi_through_the_field_matches_the_same_estimator_on_ray_casting() {
    let s = GiScene::from_animated(&cornell::cornell_box_subdivided(4));
    let bvh = prt_accel::Bvh::build(
        &prt_accel::Geometry {
            positions: &s.positions,
            triangles: &s.triangles,
            spheres: &[],
        },
        prt_accel::Backend::Obvhs,
    )
    .unwrap();
    let cfg = GiConfig {
        photons: 20_000,
        ..GiConfig::default()
    };
    let reference = solve_with(&s, &bvh, &cfg);
    let other_seed = solve_with(&s, &bvh, &GiConfig { seed: 2, ..cfg });
    let noise = rel_rmse(&other_seed.indirect, &reference.indirect);
    println!("ray-cast indirect, seed 1 vs 2: rel. RMSE {noise:.5}");
    for res in [16, 24] {
        let sol = solve_field(&s, &field_of(&s, res), &cfg);
        let e_dir = rel_rmse(&sol.direct, &reference.direct);
        let e_ind = rel_rmse(&sol.indirect, &reference.indirect);
        println!("res {res}: direct rel. RMSE {e_dir:.5}, indirect {e_ind:.5}");
        assert!(
            e_dir <= TOL_DIRECT_FIELD_VS_BVH,
            "res {res}: direct {e_dir}"
        );
        assert!(
            e_ind <= TOL_INDIRECT_VS_SEED_NOISE * noise,
            "res {res}: indirect {e_ind}, seed noise {noise}"
        );
        let f = field_of(&s, res);
        let cells = solve_refined(&s, &f, &cfg, Refine::Cells);
        let (c_dir, c_ind) = (
            rel_rmse(&cells.direct, &reference.direct),
            rel_rmse(&cells.indirect, &reference.indirect),
        );
        println!("res {res}, cells: direct rel. RMSE {c_dir:.5}, indirect {c_ind:.5}");
        assert!(
            c_dir <= TOL_DIRECT_FIELD_VS_BVH,
            "res {res}: cells direct {c_dir}"
        );
        assert!(
            c_ind <= TOL_INDIRECT_CELLS,
            "res {res}: cells indirect {c_ind}"
        );
    }
}

/// The stale light records in the kept field lie in the light's plane, which no shadow ray
/// to the moved light crosses: the direct terms agree with a re-baked field to the field's
/// own mismatch level (below 1 %).
const TOL_LIGHT_MOVE: f64 = 1e-2;

#[test]
fn light_move_update_on_the_kept_field_matches_a_rebaked_field() {
    let mut s = GiScene::from_animated(&cornell::cornell_box_subdivided(3));
    let f = field_of(&s, 24);
    let light = 7; // the Cornell box's light object
    move_object(
        &mut s,
        light,
        Affine3A::from_translation(Vec3::new(0.3, 0.0, -0.2)),
    );
    let cfg = GiConfig {
        photons: 2_000,
        ..GiConfig::default()
    };
    let kept = solve_field(&s, &f, &cfg);
    let rebaked = solve_field(&s, &field_of(&s, 24), &cfg);
    let e = rel_rmse(&kept.direct, &rebaked.direct);
    assert!(e <= TOL_LIGHT_MOVE, "direct rel. RMSE {e}");
}

#[test]
fn room_scene_is_closed_and_lit() {
    let bunny = prt_scene::TriangleMesh::from_positions_and_triangles(
        vec![
            Vec3::new(0.0, 0.0, 0.0),
            Vec3::new(1.0, 0.0, 0.0),
            Vec3::new(0.0, 2.0, 0.0),
            Vec3::new(0.0, 0.0, 1.0),
        ],
        vec![[0, 2, 1], [0, 1, 3], [0, 3, 2], [1, 2, 3]],
    );
    let sc = room::room_with(&bunny, 2);
    let s = GiScene::from_animated(&sc);
    let m = &sc.objects[6].mesh;
    let (lo, hi) = m.bounding_box().unwrap();
    assert!((hi.y - lo.y - 1.0).abs() < 1e-6 && lo.y.abs() < 1e-6);
    assert_eq!(s.light_groups().len(), 1);
    let f = field_of(&s, 16);
    let cfg = GiConfig {
        photons: 4_000,
        ..GiConfig::default()
    };
    let sol = solve_field(&s, &f, &cfg);
    // Closed: (almost) nothing escapes; lit: every wall vertex receives light.
    let esc = sol.flux.escaped.element_sum() / sol.flux.emitted.element_sum();
    assert!(esc <= 1e-2, "escaped {esc}");
    // (Vertex 4, the floor's centre, lies under the tetrahedron's base edge.)
    for v in [0, 1, 2, 3, 5, 6, 7, 8] {
        assert!(
            sol.direct[v].x > 0.0 || sol.indirect[v].x > 0.0,
            "floor vertex {v}"
        );
    }
}

/// An object move through local fields ([`DynamicField`] as the GI's rays: the global field
/// at rest, the small box's own field under its rigid map, exact fallback for the lines its
/// rest box invalidated) against the same estimator on ray casting of the moved scene. The
/// direct terms agree exactly (measured 0.0000 %; bound as for the static field); the
/// photon paths differ where a query differs: measured indirect relative RMSE 1.4 % at
/// 20 000 photons on the box split 3 times at res 24, against 22 % between two seeds of
/// the ray-cast run (0.06×); bound 0.35× the seed noise, as for the static field.
#[test]
fn object_move_through_local_fields_matches_ray_casting_the_moved_scene() {
    use prt_ifield::{DynamicField, LocalField};
    let mut s = GiScene::from_animated(&cornell::cornell_box_subdivided(3));
    let object = 5; // the small box
    let verts = s.object_vertices(object);
    let first = s.object.iter().position(|&o| o == object).unwrap();
    let n = s.object.iter().filter(|&&o| o == object).count();
    let local_pos = s.positions[verts.clone()].to_vec();
    let local_tris: Vec<[u32; 3]> = s.triangles[first..first + n]
        .iter()
        .map(|t| t.map(|v| v - verts.start as u32))
        .collect();
    let lb = bake(
        &local_pos,
        &local_tris,
        &IFieldConfig {
            res: 24,
            slices: None,
        },
        &|_, _| {},
    )
    .unwrap();
    let local = LocalField::new(&lb, &local_pos, &local_tris, first as u32).unwrap();
    let mut d =
        DynamicField::new(field_of(&s, 24), &s.positions, &s.triangles, vec![local]).unwrap();
    let c = local_pos.iter().copied().sum::<Vec3>() / local_pos.len() as f32;
    let t = Affine3A::from_translation(c + Vec3::new(0.1, 0.0, 0.15))
        * Affine3A::from_rotation_y(0.3)
        * Affine3A::from_translation(-c);
    d.set_transform(0, t).unwrap();
    move_object(&mut s, object, t);
    let bvh = prt_accel::Bvh::build(
        &prt_accel::Geometry {
            positions: &s.positions,
            triangles: &s.triangles,
            spheres: &[],
        },
        prt_accel::Backend::Obvhs,
    )
    .unwrap();
    let cfg = GiConfig {
        photons: 20_000,
        ..GiConfig::default()
    };
    let reference = solve_with(&s, &bvh, &cfg);
    let noise = rel_rmse(
        &solve_with(&s, &bvh, &GiConfig { seed: 2, ..cfg }).indirect,
        &reference.indirect,
    );
    let sol = solve_with(&s, &d, &cfg);
    let e_dir = rel_rmse(&sol.direct, &reference.direct);
    let e_ind = rel_rmse(&sol.indirect, &reference.indirect);
    println!(
        "moved small box: direct rel. RMSE {e_dir:.5}, indirect {e_ind:.5}, seed noise {noise:.5}"
    );
    assert!(e_dir <= TOL_DIRECT_FIELD_VS_BVH, "direct {e_dir}");
    assert!(
        e_ind <= TOL_INDIRECT_VS_SEED_NOISE * noise,
        "indirect {e_ind}, seed noise {noise}"
    );
}
