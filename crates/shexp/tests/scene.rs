//! `ShexpScene` on a small analytic scene: a ground grid under a ball that moves rigidly.

use glam::{Quat, Vec3};
use prt_geom::Sphere;
use prt_scene::{
    AnimatedScene, Material, Motion, PathInterpolation, RigidKey, RigidTrack, SceneObject,
    TriangleMesh,
};
use prt_sh::{ExpMethod, ShLight, n_coeffs};
use prt_shexp::{
    ShadeMethod, ShadeOptions, ShexpScene, TruthSettings, VisibilityMethod,
    selfvis::SelfVisibilityBake,
};

/// A unit-radius octahedron subdivided once onto the sphere (closed, outward normals).
fn ball(radius: f32) -> TriangleMesh {
    let v = [Vec3::X, -Vec3::X, Vec3::Y, -Vec3::Y, Vec3::Z, -Vec3::Z];
    let faces = [
        [0, 2, 4],
        [4, 2, 1],
        [1, 2, 5],
        [5, 2, 0],
        [4, 3, 0],
        [1, 3, 4],
        [5, 3, 1],
        [0, 3, 5],
    ];
    let mut p = Vec::new();
    let mut t = Vec::new();
    for f in faces {
        let [a, b, c] = f.map(|i: usize| v[i]);
        let (ab, bc, ca) = (
            (a + b).normalize(),
            (b + c).normalize(),
            (c + a).normalize(),
        );
        for tri in [[a, ab, ca], [ab, b, bc], [ca, bc, c], [ab, bc, ca]] {
            let base = p.len() as u32;
            p.extend(tri.map(|x| x * radius));
            t.push([base, base + 1, base + 2]);
        }
    }
    TriangleMesh::from_positions_and_triangles(p, t)
}

/// A sky light: constant plus a bright +Y lobe.
fn light() -> ShLight {
    let mut rgb = vec![[0.0f32; 3]; n_coeffs(4)];
    rgb[0] = [3.0; 3];
    rgb[2] = [1.5; 3];
    ShLight::from_rgb(&rgb)
}

fn scene() -> AnimatedScene {
    let keys = (0..4)
        .map(|k| RigidKey {
            time: k as f32,
            translation: Vec3::new(0.3 * k as f32, 0.5, 0.0),
            rotation: Quat::from_rotation_y(0.5 * k as f32),
        })
        .collect();
    AnimatedScene {
        name: "ball".into(),
        objects: vec![
            SceneObject {
                name: "ball".into(),
                mesh: ball(0.3),
                material: Material::default(),
                motion: Motion::Rigid(RigidTrack {
                    keys,
                    period: Some(4.0),
                    interpolation: PathInterpolation::Linear,
                    scale: 1.0,
                }),
            },
            SceneObject {
                name: "ground".into(),
                mesh: prt_scene::ground_grid(Vec3::ZERO, 2.0, 16),
                material: Material::default(),
                motion: Motion::Static,
            },
        ],
        period: 4.0,
        textures: Vec::new(),
    }
}

const HYB: ShadeMethod =
    ShadeMethod::Visibility(VisibilityMethod::Shexp(ExpMethod::Hyb { threshold: 0.25 }));

#[test]
fn the_ball_shadows_the_ground_below_it_as_it_moves() {
    let mut s = ShexpScene::new(scene(), light());
    s.bind_spheres(
        0,
        &[Sphere {
            center: Vec3::ZERO,
            radius: 0.3,
        }],
    )
    .unwrap();
    assert_eq!(s.n_spheres(), 1);
    assert_eq!(s.n_receivers(), 96 + 17 * 17);
    let unshadowed = ShadeOptions::new(ShadeMethod::Visibility(VisibilityMethod::Unshadowed), 4);
    for t in [0.0, 1.0, 2.5] {
        let f = s.shade(t, &ShadeOptions::new(HYB, 4)).unwrap();
        let u = s.shade(t, &unshadowed).unwrap();
        assert_eq!(f.radiance.len(), 2);
        assert_eq!(f.radiance[1].len(), 17 * 17);
        assert_eq!(f.spheres.len(), 1);
        let c = f.spheres[0].center;
        // The ground vertex nearest below the ball is darker than unshadowed; a far corner is not.
        let ground = &f.meshes[1].positions;
        let near = (0..ground.len())
            .min_by(|&a, &b| {
                let d = |i: usize| (ground[i] - Vec3::new(c.x, 0.0, c.z)).length();
                d(a).total_cmp(&d(b))
            })
            .unwrap();
        let ratio = f.radiance[1][near][0] / u.radiance[1][near][0];
        assert!(ratio < 0.9, "t = {t}: ratio {ratio}");
        let corner = f.radiance[1][0][0] / u.radiance[1][0][0];
        assert!(corner > 0.97, "t = {t}: corner {corner}");
        // The sphere follows the track.
        let want = Vec3::new(0.3 * t.min(3.0), 0.5, 0.0);
        if t <= 3.0 {
            assert!((c - want).length() < 1e-5, "{c} vs {want}");
        }
    }
}

#[test]
fn options_that_contradict_are_refused() {
    let s = ShexpScene::new(scene(), light());
    let products = ShadeMethod::Visibility(VisibilityMethod::Products);
    let bad = [
        ShadeOptions {
            hierarchy: true,
            ..ShadeOptions::new(products, 4)
        },
        ShadeOptions {
            self_visibility: true,
            ..ShadeOptions::new(ShadeMethod::AmbientOcclusion, 4)
        },
        ShadeOptions {
            hierarchy: true,
            self_visibility: true,
            ..ShadeOptions::new(HYB, 4)
        },
        ShadeOptions::new(HYB, 1),
        ShadeOptions::new(HYB, 5), // the light has 4 bands
    ];
    for o in bad {
        assert!(s.shade(0.0, &o).is_err(), "{o:?} accepted");
    }
    assert!(
        s.shade(
            0.0,
            &ShadeOptions {
                hierarchy: true,
                ..ShadeOptions::new(HYB, 3)
            }
        )
        .is_ok()
    );
}

#[test]
fn self_visibility_bakes_are_checked_and_used() {
    let mut s = ShexpScene::new(scene(), light());
    s.bind_spheres(
        0,
        &[Sphere {
            center: Vec3::ZERO,
            radius: 0.3,
        }],
    )
    .unwrap();
    let nc = n_coeffs(4);
    let short = SelfVisibilityBake {
        n_bands: 4,
        logs: vec![0.0; nc],
        first_vertex: 0,
    };
    assert!(s.bind_self_visibility(0, short).is_err());
    assert!(
        s.bind_self_visibility(
            7,
            SelfVisibilityBake {
                n_bands: 4,
                logs: vec![],
                first_vertex: 0
            }
        )
        .is_err()
    );
    // A zero log is "no self-occlusion": the ball's receivers then see no sphere at all and
    // shade as unshadowed; the ground still sees the ball's sphere.
    let zero = SelfVisibilityBake {
        n_bands: 4,
        logs: vec![0.0; 96 * nc],
        first_vertex: 0,
    };
    s.bind_self_visibility(0, zero).unwrap();
    assert!(s.has_self_visibility(0));
    let with = s
        .shade(
            1.0,
            &ShadeOptions {
                self_visibility: true,
                ..ShadeOptions::new(HYB, 4)
            },
        )
        .unwrap();
    let flat = s.shade(1.0, &ShadeOptions::new(HYB, 4)).unwrap();
    let unshadowed = s
        .shade(
            1.0,
            &ShadeOptions::new(ShadeMethod::Visibility(VisibilityMethod::Unshadowed), 4),
        )
        .unwrap();
    for (a, u) in with.radiance[0].iter().zip(&unshadowed.radiance[0]) {
        assert!(
            (a[1] - u[1]).abs() <= 2e-3 * u[1].abs().max(1e-3),
            "{a:?} vs {u:?}"
        );
    }
    assert_eq!(with.radiance[1], flat.radiance[1]);
    let rows = s
        .accuracy(
            &flat,
            4,
            &TruthSettings {
                receivers: 64,
                samples: 16,
                seed: 3,
            },
        )
        .unwrap();
    let labels: Vec<&str> = rows.iter().map(|r| r.method.as_str()).collect();
    assert_eq!(labels[0], "raytrace-spheres");
    assert!(
        labels.contains(&"shexp-hyb(t=0.25)+tree") && labels.contains(&"shexp-hyb(t=0.25)+selfvis")
    );
    assert!(
        rows.iter()
            .all(|r| r.rel_rms_vs_mesh.is_finite() && r.mean_ratio_vs_mesh > 0.0)
    );
}

#[test]
fn every_method_name_maps_to_a_method_with_a_distinct_label() {
    let labels: Vec<String> = prt_shexp::METHOD_NAMES
        .iter()
        .map(|(n, _)| prt_shexp::method_by_name(n).expect(n).label())
        .collect();
    let mut unique = labels.clone();
    unique.sort();
    unique.dedup();
    assert_eq!(unique.len(), labels.len(), "{labels:?}");
    assert!(prt_shexp::method_by_name("fast").is_none());
}

#[test]
fn the_camera_frames_the_moving_objects() {
    let mut s = ShexpScene::new(scene(), light());
    s.bind_spheres(
        0,
        &[Sphere {
            center: Vec3::ZERO,
            radius: 0.3,
        }],
    )
    .unwrap();
    let f = s.shade(0.0, &ShadeOptions::new(HYB, 4)).unwrap();
    let (lo, hi) = f.moving_bounds(s.scene()).unwrap();
    // The ball of radius 0.3 at (0, 0.5, 0), not the 4 × 4 ground.
    assert!(
        (hi - lo).max_element() <= 0.6 + 1e-5 && lo.y > 0.19,
        "{lo} {hi}"
    );
    assert_eq!(f.merged_mesh(s.scene()).n_vertices(), s.n_receivers());
    assert_eq!(f.merged_radiance().len(), s.n_receivers());
}
