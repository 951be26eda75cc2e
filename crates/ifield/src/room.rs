//! A real mesh inside a room, the second GI scene (the Cornell box is the first): a closed
//! 4 × 2.5 × 4 room (floor, ceiling, four walls facing inwards, one wall blue, one orange),
//! a 0.8 × 0.8 ceiling light, and the mesh scaled to height 1 standing on the floor centre.
//!
//! The mesh is any `TriangleMesh` (the CLI's `room` scene uses `assets/meshes/bunny_1839v.obj`,
//! from /work/shared/data, public domain); this module does no IO.

use glam::{Affine3A, Vec3};
use prt_scene::{AnimatedScene, Camera, Material, Motion, SceneObject, TriangleMesh};

/// Half extents of the room (x, z) and its height.
pub const ROOM_HALF: f32 = 2.0;
/// Room height.
pub const ROOM_HEIGHT: f32 = 2.5;
/// Radiance of the ceiling light.
pub const ROOM_LIGHT_RADIANCE: Vec3 = Vec3::new(12.0, 11.0, 9.0);
/// Albedo of the floor, ceiling and back walls.
pub const ROOM_GREY: Vec3 = Vec3::new(0.7, 0.7, 0.7);
/// Albedo of the left wall.
pub const ROOM_BLUE: Vec3 = Vec3::new(0.15, 0.3, 0.6);
/// Albedo of the right wall.
pub const ROOM_ORANGE: Vec3 = Vec3::new(0.7, 0.4, 0.15);
/// Albedo of the mesh.
pub const ROOM_MESH_ALBEDO: Vec3 = Vec3::new(0.75, 0.72, 0.65);

use crate::cornell::rectangle;

/// The room around `mesh` (its walls split into `n × n` quads for per-vertex GI).
/// Objects: floor, ceiling, back, front, blue (−x), orange (+x), the mesh, the light.
pub fn room_with(mesh: &TriangleMesh, n: u32) -> AnimatedScene {
    let (h, hh) = (ROOM_HALF, ROOM_HEIGHT / 2.0);
    let rx = |d: f32| Affine3A::from_rotation_x(d.to_radians());
    let ry = |d: f32| Affine3A::from_rotation_y(d.to_radians());
    let tr = |x, y, z| Affine3A::from_translation(Vec3::new(x, y, z));
    let sc = |x, y| Affine3A::from_scale(Vec3::new(x, y, 1.0));
    let obj = |name: &str, mesh: TriangleMesh, albedo: Vec3| SceneObject {
        name: name.into(),
        mesh,
        material: Material::diffuse(albedo),
        motion: Motion::Static,
    };
    // The mesh scaled to height 1, centred on the floor.
    let mut m = mesh.clone();
    if let Some((lo, hi)) = m.bounding_box() {
        let s = 1.0 / (hi.y - lo.y).max(1e-12);
        let c = Vec3::new((lo.x + hi.x) / 2.0, lo.y, (lo.z + hi.z) / 2.0);
        for p in &mut m.positions {
            *p = (*p - c) * s;
        }
    }
    let mut light = obj(
        "light",
        rectangle(tr(0.0, 2.0 * hh - 1e-3, 0.0) * rx(90.0) * sc(0.4, 0.4), 1),
        ROOM_GREY,
    );
    light.material.emission = ROOM_LIGHT_RADIANCE;
    AnimatedScene {
        name: "room".into(),
        objects: vec![
            obj("floor", rectangle(rx(-90.0) * sc(h, h), n), ROOM_GREY),
            obj(
                "ceiling",
                rectangle(tr(0.0, 2.0 * hh, 0.0) * rx(90.0) * sc(h, h), n),
                ROOM_GREY,
            ),
            obj("back", rectangle(tr(0.0, hh, -h) * sc(h, hh), n), ROOM_GREY),
            obj(
                "front",
                rectangle(tr(0.0, hh, h) * ry(180.0) * sc(h, hh), n),
                ROOM_GREY,
            ),
            obj(
                "blue-wall",
                rectangle(tr(-h, hh, 0.0) * ry(90.0) * sc(h, hh), n),
                ROOM_BLUE,
            ),
            obj(
                "orange-wall",
                rectangle(tr(h, hh, 0.0) * ry(-90.0) * sc(h, hh), n),
                ROOM_ORANGE,
            ),
            obj("mesh", m, ROOM_MESH_ALBEDO),
            light,
        ],
        period: 0.0,
        textures: Vec::new(),
    }
}

/// A camera inside the room looking at the mesh.
pub fn room_camera() -> Camera {
    Camera {
        eye: Vec3::new(0.9, 1.3, 1.9),
        target: Vec3::new(0.0, 0.45, 0.0),
        up: Vec3::Y,
        vfov_deg: 55.0,
    }
}
