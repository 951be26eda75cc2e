//! prt's Cornell box against the numbers Mitsuba 3.9.1 prints for its own `cornell_box()`
//! (`validation/.venv/bin/python validation/cornell.py geometry`), so both renderers see the
//! same scene; and the per-object light grouping of the GI.

use glam::Vec3;
use prt_ifield::cornell;
use prt_ifield::gi::GiScene;

/// Mitsuba prints bounds rounded to 6 decimals; f32 transforms of prt agree to ~1e-6.
const TOL_BOUNDS: f32 = 2e-6;

/// (name, bbox min, bbox max, area, vertices, faces) from `cornell.py geometry`.
#[allow(clippy::type_complexity)]
const MITSUBA: [(&str, [f32; 3], [f32; 3], f32, usize, usize); 8] = [
    ("floor", [-1.0, -1.0, -1.0], [1.0, -1.0, 1.0], 4.0, 4, 2),
    ("ceiling", [-1.0, 1.0, -1.0], [1.0, 1.0, 1.0], 4.0, 4, 2),
    ("back", [-1.0, -1.0, -1.0], [1.0, 1.0, -1.0], 4.0, 4, 2),
    ("green-wall", [1.0, -1.0, -1.0], [1.0, 1.0, 1.0], 4.0, 4, 2),
    ("red-wall", [-1.0, -1.0, -1.0], [-1.0, 1.0, 1.0], 4.0, 4, 2),
    (
        "small-box",
        [-0.039603, -1.0, 0.005397],
        [0.709603, -0.4, 0.754603],
        2.16,
        24,
        12,
    ),
    (
        "large-box",
        [-0.708859, -1.01, -0.658859],
        [0.048859, 0.21, 0.098859],
        3.648,
        24,
        12,
    ),
    (
        "light",
        [-0.23, 0.99, -0.18],
        [0.23, 0.99, 0.2],
        0.1748,
        4,
        2,
    ),
];

#[test]
fn cornell_box_matches_mitsubas_objects() {
    let s = cornell::cornell_box();
    assert_eq!(s.objects.len(), MITSUBA.len());
    for (o, (name, lo, hi, area, nv, nf)) in s.objects.iter().zip(MITSUBA) {
        assert_eq!(o.name, name);
        assert_eq!(o.mesh.positions.len(), nv, "{name}");
        assert_eq!(o.mesh.triangles.len(), nf, "{name}");
        let (a, b) = o.mesh.bounding_box().unwrap();
        assert!(
            (a - Vec3::from(lo)).abs().max_element() <= TOL_BOUNDS
                && (b - Vec3::from(hi)).abs().max_element() <= TOL_BOUNDS,
            "{name}: {a} {b}"
        );
        let got: f32 = o
            .mesh
            .triangles
            .iter()
            .map(|t| {
                let [p, q, r] = t.map(|i| o.mesh.positions[i as usize]);
                0.5 * (q - p).cross(r - p).length()
            })
            .sum();
        assert!((got - area).abs() <= 1e-5 * area, "{name}: area {got}");
    }
    // Face orientation as Mitsuba's: walls face the inside, boxes outwards, the light down.
    let normal = |k: usize| {
        let m = &s.objects[k].mesh;
        let [p, q, r] = m.triangles[0].map(|i| m.positions[i as usize]);
        (q - p).cross(r - p).normalize()
    };
    for (k, n) in [
        (0, Vec3::Y),
        (1, -Vec3::Y),
        (2, Vec3::Z),
        (3, -Vec3::X),
        (4, Vec3::X),
        (7, -Vec3::Y),
    ] {
        assert!(normal(k).dot(n) > 0.9999, "{}", s.objects[k].name);
    }
    for k in [5, 6] {
        let m = &s.objects[k].mesh;
        let c = m.positions.iter().copied().sum::<Vec3>() / m.positions.len() as f32;
        for t in &m.triangles {
            let [p, q, r] = t.map(|i| m.positions[i as usize]);
            assert!((q - p).cross(r - p).dot((p + q + r) / 3.0 - c) > 0.0);
        }
    }
    assert_eq!(s.objects[7].material.emission, cornell::LIGHT_RADIANCE);
    assert_eq!(cornell::LIGHT_RADIANCE, Vec3::new(18.387, 13.9873, 6.75357));
    assert_eq!(s.objects[0].material.albedo, cornell::WHITE);
    assert_eq!(s.objects[3].material.albedo, cornell::GREEN);
    assert_eq!(s.objects[4].material.albedo, cornell::RED);
}

#[test]
fn subdivided_box_keeps_the_surfaces_and_one_light_group() {
    let s = cornell::cornell_box_subdivided(4);
    for (o, m) in s.objects.iter().zip(MITSUBA) {
        let (a, b) = o.mesh.bounding_box().unwrap();
        assert!(
            (a - Vec3::from(m.1)).abs().max_element() <= TOL_BOUNDS,
            "{}",
            m.0
        );
        assert!(
            (b - Vec3::from(m.2)).abs().max_element() <= TOL_BOUNDS,
            "{}",
            m.0
        );
    }
    let g = GiScene::from_animated(&s);
    let groups = g.light_groups();
    assert_eq!(groups.len(), 1);
    assert_eq!(groups[0].len(), 2);
    let p = g.light_power();
    let want = cornell::LIGHT_RADIANCE * 0.1748 * std::f32::consts::PI;
    assert!((p - want).abs().max_element() <= 1e-4 * want.max_element());
}
