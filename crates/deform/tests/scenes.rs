//! The demo scenes on the shipped meshes: continuity and periodicity of every pose, unit
//! normals, and points carried by skinning and by mean value coordinates.

use std::path::PathBuf;

use glam::Vec3;
use prt_deform::{
    BendConfig, DEMO_MESHES, MovingObjectsConfig, PointBinding, PosedMesh, add_ground, bending,
    bind_points, capsule_mesh, moving_objects, mvc_deform, mvc_weights, pose, pose_points,
    pose_scene, radius_scale,
};
use prt_scene::{AnimatedScene, Motion, TriangleMesh};

/// f32 round-off of positions of unit-size meshes after a few transforms.
const TOL_POS: f32 = 1e-4;
/// Normals renormalised in f32.
const TOL_UNIT: f32 = 1e-4;

fn asset(rel: &str) -> TriangleMesh {
    let path = PathBuf::from(env!("CARGO_MANIFEST_DIR"))
        .join("../..")
        .join(rel);
    prt_io::load_mesh(&path).unwrap_or_else(|e| panic!("{}: {e}", path.display()))
}

fn demo_meshes() -> Vec<(String, TriangleMesh)> {
    DEMO_MESHES
        .iter()
        .map(|p| (p.rsplit('/').next().unwrap().to_string(), asset(p)))
        .collect()
}

fn max_dist(a: &[Vec3], b: &[Vec3]) -> f32 {
    a.iter()
        .zip(b)
        .map(|(x, y)| (*x - *y).length())
        .fold(0.0, f32::max)
}

/// Checks, for every object: unit normals, periodicity, and continuity in t (a step of
/// `dt` moves no vertex by more than `max_speed · dt`, with headroom).
fn check_scene(scene: &AnimatedScene, max_speed: f32) {
    let dt = 1e-3 * scene.period;
    for k in 0..20 {
        let t = scene.period * (k as f32 / 20.0) - 0.37;
        let a = pose_scene(scene, t);
        let b = pose_scene(scene, t + dt);
        let c = pose_scene(scene, t + scene.period);
        for (o, ((pa, pb), pc)) in scene.objects.iter().zip(a.iter().zip(&b).zip(&c)) {
            assert_eq!(pa.positions.len(), o.mesh.n_vertices());
            assert!(
                pa.normals
                    .iter()
                    .all(|n| (n.length() - 1.0).abs() < TOL_UNIT),
                "{}: non-unit normal at t = {t}",
                o.name
            );
            let step = max_dist(&pa.positions, &pb.positions);
            assert!(
                step <= max_speed * dt + TOL_POS,
                "{}: jump {step} at t = {t}",
                o.name
            );
            let per = max_dist(&pa.positions, &pc.positions);
            assert!(
                per < 10.0 * TOL_POS,
                "{}: not periodic ({per}) at t = {t}",
                o.name
            );
        }
    }
}

/// Points slightly inside a closed mesh: every `stride`-th vertex moved inward along its
/// normal by `inset`.
fn inset_points(m: &TriangleMesh, stride: usize, inset: f32) -> Vec<Vec3> {
    (0..m.n_vertices())
        .step_by(stride)
        .map(|i| m.positions[i] - m.normals[i] * inset)
        .collect()
}

#[test]
fn moving_objects_scene_is_continuous_periodic_and_above_ground() {
    let scene = moving_objects(&demo_meshes(), &MovingObjectsConfig::default());
    assert_eq!(scene.objects.len(), 4);
    assert!(matches!(scene.objects[3].motion, Motion::Static));
    // Outer orbit radius 3.2 plus half an object, 2π per 8 s, plus spin: < 4 units/s.
    check_scene(&scene, 4.0);
    for k in 0..40 {
        let t = scene.period * k as f32 / 40.0;
        let posed = pose_scene(&scene, t);
        for p in &posed[..3] {
            let ymin = p
                .positions
                .iter()
                .map(|p| p.y)
                .fold(f32::INFINITY, f32::min);
            assert!(
                ymin > -TOL_POS,
                "object below the ground at t = {t}: {ymin}"
            );
        }
        // The orbits keep the objects' footprints apart.
        let centre =
            |p: &PosedMesh| p.positions.iter().copied().sum::<Vec3>() / p.positions.len() as f32;
        let xz = |v: Vec3| Vec3::new(v.x, 0.0, v.z);
        for i in 0..3 {
            for j in i + 1..3 {
                assert!((xz(centre(&posed[i])) - xz(centre(&posed[j]))).length() > 1.0);
            }
        }
    }
    // Rigid points follow the object exactly, with unit radius scale.
    let o = &scene.objects[1];
    let pts = vec![o.mesh.positions[0], o.mesh.positions[100]];
    let b = bind_points(o, &pts, None);
    assert!(matches!(b, PointBinding::Rigid));
    let posed = pose(o, 1.3);
    let moved = pose_points(o, 1.3, &pts, &b, None);
    assert!((moved[0] - posed.positions[0]).length() < TOL_POS);
    assert!((moved[1] - posed.positions[100]).length() < TOL_POS);
    assert!((radius_scale(o, 1.3) - 1.0).abs() < 1e-5);
}

#[test]
fn bending_scene_sways_with_a_fixed_base_and_carries_points() {
    let elephant = asset(DEMO_MESHES[2]);
    let capsule = capsule_mesh(0.25, 1.5, 48, 40, 12);
    for (name, mesh) in [("elephant", &elephant), ("capsule", &capsule)] {
        let cfg = BendConfig::default();
        let scene = bending(name, mesh, &cfg);
        let o = &scene.objects[0];
        // Two joints of ±20° at up to 2π/4 rad/s over a unit-size chain: < 2 units/s.
        check_scene(&scene, 2.0);
        let Motion::Skinned(rig) = &o.motion else {
            panic!("not skinned")
        };
        // Vertices fully on the root bone never move.
        let root: Vec<usize> = (0..o.mesh.n_vertices())
            .filter(|&i| rig.weights.joints[i][0] == 0 && rig.weights.weights[i][0] == 1.0)
            .collect();
        assert!(
            root.len() > o.mesh.n_vertices() / 10,
            "{name}: root bone too small"
        );
        let mut moved_top = 0.0f32;
        for k in 0..8 {
            let t = scene.period * k as f32 / 8.0;
            let p = pose(o, t);
            for &i in &root {
                assert!((p.positions[i] - o.mesh.positions[i]).length() < TOL_POS);
            }
            moved_top = moved_top.max(max_dist(&p.positions, &o.mesh.positions));
        }
        assert!(
            moved_top > 0.1,
            "{name}: the chain barely moves ({moved_top})"
        );
        // Points carried by the skin: a point at a rigid vertex follows that vertex exactly;
        // points inside follow their neighbourhood closely.
        let pts = inset_points(&o.mesh, 29, 0.01);
        let radii = vec![0.05; pts.len()];
        let b = bind_points(o, &pts, Some(&radii));
        let t = 1.1;
        let posed = pose(o, t);
        let moved = pose_points(o, t, &pts, &b, None);
        for (j, i) in (0..o.mesh.n_vertices()).step_by(29).enumerate() {
            // The inset point moves with a blend of weights near vertex i: within the
            // motion difference across its 5 cm neighbourhood.
            let d = (moved[j] - (posed.positions[i] - (o.mesh.positions[i] - pts[j]))).length();
            assert!(d < 0.03, "{name}: point {j} drifted {d} from its vertex");
        }
    }
}

#[test]
fn mvc_has_linear_precision_on_the_elephant() {
    let m = asset(DEMO_MESHES[2]);
    let (lo, hi) = m.bounding_box().unwrap();
    let size = (hi - lo).length();
    let pts = inset_points(&m, 97, 0.01 * size);
    for x in pts
        .iter()
        .copied()
        .chain([(lo + hi) / 2.0, hi + Vec3::splat(0.3)])
    {
        let w = mvc_weights(x, &m.positions, &m.triangles);
        let y: Vec3 = w.iter().zip(&m.positions).map(|(&w, &v)| w * v).sum();
        let sum: f32 = w.iter().sum();
        // The brief's bar: 1e-5 of the mesh size.
        assert!((y - x).length() < 1e-5 * size, "{x} -> {y}");
        assert!((sum - 1.0).abs() < 1e-5, "{sum}");
    }
}

#[test]
fn mvc_deform_scene_carries_points_close_to_the_field() {
    let m = asset(DEMO_MESHES[2]);
    let scene = mvc_deform("elephant", &m, &BendConfig::default());
    // Twist of 20° and a wave of 0.15 length at 2π/4 rad/s: < 1.5 units/s.
    check_scene(&scene, 1.5);
    let o = &scene.objects[0];
    let Motion::Field(field) = &o.motion else {
        panic!("not a field")
    };
    let pts = inset_points(&o.mesh, 28, 0.01);
    let b = bind_points(o, &pts, None);
    let PointBinding::Mvc(mvc) = &b else {
        panic!("not mvc")
    };
    assert_eq!(mvc.n_weights(), pts.len() * o.mesh.n_vertices());
    // The rest pose is reproduced (linear precision).
    let rest = mvc.eval(&o.mesh.positions);
    assert!(max_dist(&rest, &pts) < 1e-5 * 1.5);
    let mut worst = 0.0f32;
    for k in 0..8 {
        let t = scene.period * k as f32 / 8.0 + 0.1;
        let posed = pose(o, t);
        let moved = pose_points(o, t, &pts, &b, Some(&posed));
        let truth: Vec<Vec3> = pts.iter().map(|&p| field.apply(p, t)).collect();
        worst = worst.max(max_dist(&moved, &truth));
    }
    // MVC is not the field, but for a smooth field it is close: within 2% of the size.
    assert!(worst < 0.02, "mvc points drift {worst} from the field");
    eprintln!("mvc_deform: max distance of MVC-carried points from the field: {worst:.2e}");
}

#[test]
fn a_ground_is_added_once_under_a_single_object() {
    let mut scene = bending(
        "capsule",
        &capsule_mesh(0.25, 1.5, 16, 8, 4),
        &BendConfig::default(),
    );
    assert!(add_ground(&mut scene, 8));
    assert!(!add_ground(&mut scene, 8));
    let g = &scene.objects[1];
    assert!(g.motion.is_static() && g.mesh.n_vertices() == 81);
    let (lo, hi) = g.mesh.bounding_box().unwrap();
    assert!(lo.y == 0.0 && hi.y == 0.0 && hi.x > 1.0);
}
