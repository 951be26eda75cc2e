//! The Cornell box of Mitsuba 3's `mitsuba.cornell_box()` as triangles, so that Mitsuba can
//! render the very same scene.
//!
//! Mitsuba's dictionary (Mitsuba 3.x, `python/mitsuba/python/util.py`): rectangles are the
//! square `[-1, 1]²` at `z = 0` facing +z, cubes `[-1, 1]³`; transforms are applied right to
//! left. Objects, in this order (the triangle order of the built-in scene):
//! - `floor`: translate(0, −1, 0) · rotate(x, −90°), white
//! - `ceiling`: translate(0, 1, 0) · rotate(x, 90°), white
//! - `back`: translate(0, 0, −1), white
//! - `green-wall`: translate(1, 0, 0) · rotate(y, −90°), green
//! - `red-wall`: translate(−1, 0, 0) · rotate(y, 90°), red
//! - `small-box`: translate(0.335, −0.7, 0.38) · rotate(y, −17°) · scale(0.3), white
//! - `large-box`: translate(−0.33, −0.4, −0.28) · rotate(y, 18.25°) · scale(0.3, 0.61, 0.3), white
//! - `light`: translate(0, 0.99, 0.01) · rotate(x, 90°) · scale(0.23, 0.19, 0.19), white,
//!   area emitter of radiance (18.387, 13.9873, 6.75357)
//!
//! Checked against the package (mitsuba 3.9.1, `validation/cornell.py geometry`): every
//! object's bounding box, area, vertex and face counts, the face orientations and the values
//! below are the package's (`crates/ifield/tests/gi_cornell.rs`).
//!
//! Reflectances: white (0.885809, 0.698859, 0.666422), green (0.105421, 0.37798, 0.076425),
//! red (0.570068, 0.0430135, 0.0443706). Camera: eye (0, 0, 3.9) looking at the origin, +y
//! up, 39.3077° field of view along the smaller image side.

use glam::{Affine3A, Vec3};
use prt_scene::{AnimatedScene, Camera, Material, Motion, SceneObject, TriangleMesh};

/// Mitsuba's `white` reflectance.
pub const WHITE: Vec3 = Vec3::new(0.885809, 0.698859, 0.666422);
/// Mitsuba's `green` reflectance.
pub const GREEN: Vec3 = Vec3::new(0.105421, 0.37798, 0.076425);
/// Mitsuba's `red` reflectance.
pub const RED: Vec3 = Vec3::new(0.570068, 0.0430135, 0.0443706);
/// Radiance of the ceiling light.
pub const LIGHT_RADIANCE: Vec3 = Vec3::new(18.387, 13.9873, 6.75357);

/// The square `[-1, 1]²` at z = 0 (facing +z) under `m`, split into `n × n` quads of two
/// triangles each (`n = 1`: Mitsuba's own two triangles).
pub(crate) fn rectangle(m: Affine3A, n: u32) -> TriangleMesh {
    let n = n.max(1);
    let mut p = Vec::new();
    for j in 0..=n {
        for i in 0..=n {
            let (x, y) = (
                -1.0 + 2.0 * i as f32 / n as f32,
                -1.0 + 2.0 * j as f32 / n as f32,
            );
            p.push(m.transform_point3(Vec3::new(x, y, 0.0)));
        }
    }
    let mut t = Vec::new();
    let at = |i: u32, j: u32| j * (n + 1) + i;
    for j in 0..n {
        for i in 0..n {
            let (a, b, c, d) = (at(i, j), at(i + 1, j), at(i + 1, j + 1), at(i, j + 1));
            t.extend([[a, b, c], [c, d, a]]);
        }
    }
    TriangleMesh::from_positions_and_triangles(p, t)
}

fn cube(m: Affine3A, n: u32) -> TriangleMesh {
    // Six faces as rectangles of the unit cube, outward (as Mitsuba's cube: 24 vertices).
    let faces = [
        Affine3A::from_translation(Vec3::Z),
        Affine3A::from_translation(-Vec3::Z) * Affine3A::from_rotation_x(std::f32::consts::PI),
        Affine3A::from_translation(Vec3::X)
            * Affine3A::from_rotation_y(std::f32::consts::FRAC_PI_2),
        Affine3A::from_translation(-Vec3::X)
            * Affine3A::from_rotation_y(-std::f32::consts::FRAC_PI_2),
        Affine3A::from_translation(Vec3::Y)
            * Affine3A::from_rotation_x(-std::f32::consts::FRAC_PI_2),
        Affine3A::from_translation(-Vec3::Y)
            * Affine3A::from_rotation_x(std::f32::consts::FRAC_PI_2),
    ];
    TriangleMesh::concat(&faces.map(|f| rectangle(m * f, n)))
}

fn rot_x(deg: f32) -> Affine3A {
    Affine3A::from_rotation_x(deg.to_radians())
}

fn rot_y(deg: f32) -> Affine3A {
    Affine3A::from_rotation_y(deg.to_radians())
}

fn tr(x: f32, y: f32, z: f32) -> Affine3A {
    Affine3A::from_translation(Vec3::new(x, y, z))
}

/// The scene: eight objects in the order of the module docs, all static, 36 triangles
/// (Mitsuba's own tessellation).
pub fn cornell_box() -> AnimatedScene {
    cornell_box_subdivided(1)
}

/// [`cornell_box`] with every rectangle of the walls and boxes split into `n × n` quads: the
/// same surfaces, with vertices for per-vertex global illumination to land on. The light
/// keeps Mitsuba's two triangles (its radiance is its emission; more triangles would only
/// add polygon-formula terms).
pub fn cornell_box_subdivided(n: u32) -> AnimatedScene {
    let white = Material::diffuse(WHITE);
    let obj = |name: &str, mesh: TriangleMesh, material: Material| SceneObject {
        name: name.to_owned(),
        mesh,
        material,
        motion: Motion::Static,
    };
    let small = tr(0.335, -0.7, 0.38) * rot_y(-17.0) * Affine3A::from_scale(Vec3::splat(0.3));
    let large =
        tr(-0.33, -0.4, -0.28) * rot_y(18.25) * Affine3A::from_scale(Vec3::new(0.3, 0.61, 0.3));
    let light =
        tr(0.0, 0.99, 0.01) * rot_x(90.0) * Affine3A::from_scale(Vec3::new(0.23, 0.19, 0.19));
    AnimatedScene {
        name: "cornell".into(),
        objects: vec![
            obj(
                "floor",
                rectangle(tr(0.0, -1.0, 0.0) * rot_x(-90.0), n),
                white,
            ),
            obj(
                "ceiling",
                rectangle(tr(0.0, 1.0, 0.0) * rot_x(90.0), n),
                white,
            ),
            obj("back", rectangle(tr(0.0, 0.0, -1.0), n), white),
            obj(
                "green-wall",
                rectangle(tr(1.0, 0.0, 0.0) * rot_y(-90.0), n),
                Material::diffuse(GREEN),
            ),
            obj(
                "red-wall",
                rectangle(tr(-1.0, 0.0, 0.0) * rot_y(90.0), n),
                Material::diffuse(RED),
            ),
            obj("small-box", cube(small, n), white),
            obj("large-box", cube(large, n), white),
            obj(
                "light",
                rectangle(light, 1),
                Material {
                    emission: LIGHT_RADIANCE,
                    ..white
                },
            ),
        ],
        period: 0.0,
        textures: Vec::new(),
    }
}

/// Mitsuba's camera of the scene.
pub fn cornell_camera() -> Camera {
    Camera {
        eye: Vec3::new(0.0, 0.0, 3.9),
        target: Vec3::ZERO,
        up: Vec3::Y,
        vfov_deg: 39.3077,
    }
}
