//! Tests of the rasterizer: coverage, depth test, exact interpolation, agreement with the
//! path tracer's camera.

use glam::{Vec2, Vec3};
use prt_render::*;
use prt_scene::{Camera, RgbImage, TriangleMesh};

/// Interpolation error of f32 barycentrics on a linear attribute of magnitude ~1.
const TOL_INTERP: f32 = 1e-4;

fn cam() -> Camera {
    Camera {
        eye: Vec3::new(0.0, 0.0, 2.0),
        target: Vec3::ZERO,
        up: Vec3::Y,
        vfov_deg: 90.0,
    }
}

fn mesh(positions: Vec<Vec3>, triangles: Vec<[u32; 3]>) -> TriangleMesh {
    TriangleMesh::from_positions_and_triangles(positions, triangles)
}

fn cfg(w: u32, h: u32) -> RasterConfig {
    RasterConfig {
        width: w,
        height: h,
        camera: cam(),
        ..RasterConfig::default()
    }
}

#[test]
fn triangle_covers_the_pixels_whose_centres_are_inside() {
    // At z = 0 with the eye at distance 2 and a 90° fov, the visible square is [-2, 2]²:
    // a 32×32 image maps x ∈ [-2, 2] to [0, 32), 8 pixels per unit.
    let m = mesh(
        vec![
            Vec3::new(-1.0, -1.0, 0.0),
            Vec3::new(1.0, -1.0, 0.0),
            Vec3::new(-1.0, 1.0, 0.0),
        ],
        vec![[0, 1, 2]],
    );
    let c = cfg(32, 32);
    let g = rasterize(&m, &c);
    let rig = CameraRig::new(&c.camera, 32, 32);
    for j in 0..32u32 {
        for i in 0..32u32 {
            // The pixel centre back-projected to z = 0.
            let d = rig.ray_dir(Vec2::new(i as f32 + 0.5, j as f32 + 0.5));
            let p = rig.eye + d * (2.0 / -d.z);
            let inside = p.x > -1.0 && p.y > -1.0 && p.x + p.y < 0.0;
            let on_edge =
                (p.x + 1.0).abs() < 1e-4 || (p.y + 1.0).abs() < 1e-4 || (p.x + p.y).abs() < 1e-4;
            let covered = g.samples[(j * 32 + i) as usize].is_some();
            if !on_edge {
                assert_eq!(covered, inside, "pixel ({i},{j}) at {p}");
            }
        }
    }
    let n = g.samples.iter().filter(|s| s.is_some()).count();
    assert!(
        (120..=136).contains(&n),
        "{n} pixels covered, about 128 expected"
    );
}

#[test]
fn shared_edges_cover_each_pixel_once() {
    // Two triangles of a quad: the top-left rule gives every pixel to exactly one of them, and
    // together they cover the quad.
    let m = mesh(
        vec![
            Vec3::new(-1.0, -1.0, 0.0),
            Vec3::new(1.0, -1.0, 0.0),
            Vec3::new(1.0, 1.0, 0.0),
            Vec3::new(-1.0, 1.0, 0.0),
        ],
        vec![[0, 1, 2], [0, 2, 3]],
    );
    let g = rasterize(&m, &cfg(32, 32));
    let n = g.samples.iter().filter(|s| s.is_some()).count();
    assert_eq!(n, 16 * 16);
}

#[test]
fn depth_test_keeps_the_nearer_triangle() {
    let far = [
        Vec3::new(-1.0, -1.0, -1.0),
        Vec3::new(1.0, -1.0, -1.0),
        Vec3::new(0.0, 1.0, -1.0),
    ];
    let near = far.map(|p| p + Vec3::new(0.0, 0.0, 1.5));
    for order in [[far, near], [near, far]] {
        let m = mesh(order.concat(), vec![[0, 1, 2], [3, 4, 5]]);
        let g = rasterize(&m, &cfg(16, 16));
        let c = g.samples[8 * 16 + 8].expect("centre covered");
        let near_idx = if order[0][0].z > -0.5 { 0 } else { 1 };
        assert_eq!(c.triangle_idx, near_idx);
        assert!((c.depth - 1.5).abs() < 1e-5, "depth {}", c.depth);
    }
}

#[test]
fn linear_attribute_is_interpolated_exactly_at_pixel_centres() {
    // A tilted triangle spanning a range of depths: the interpolated world position must equal
    // the exact intersection of the pixel-centre ray with the triangle's plane, and a linear
    // function of position (colour = affine map of position) is then exact too.
    let p = [
        Vec3::new(-1.5, -1.0, -0.5),
        Vec3::new(1.5, -1.2, -3.0),
        Vec3::new(0.0, 1.5, 0.5),
    ];
    let m = mesh(p.to_vec(), vec![[0, 1, 2]]);
    let f = |q: Vec3| {
        [
            0.3 + 0.2 * q.x - 0.1 * q.z,
            0.5 * q.y + 0.7,
            q.x + q.y + q.z,
        ]
    };
    let colors: Vec<[f32; 3]> = p.iter().map(|&q| f(q)).collect();
    let c = cfg(40, 30);
    let rig = CameraRig::new(&c.camera, 40, 30);
    let n_plane = (p[1] - p[0]).cross(p[2] - p[0]).normalize();
    let hook = |fr: &Fragment| {
        let d = rig.ray_dir(Vec2::new(
            fr.pixel[0] as f32 + 0.5,
            fr.pixel[1] as f32 + 0.5,
        ));
        let t = (p[0] - rig.eye).dot(n_plane) / d.dot(n_plane);
        let exact = rig.eye + t * d;
        assert!(
            (fr.position - exact).length() < TOL_INTERP * 4.0,
            "{} vs {exact}",
            fr.position
        );
        let e = f(exact);
        for k in 0..3 {
            assert!(
                (fr.color[k] - e[k]).abs() < TOL_INTERP * 4.0,
                "colour {:?} vs {e:?}",
                fr.color
            );
        }
        let via = fr.interpolate(&m.positions);
        assert!((via - fr.position).length() < 1e-6);
        [1.0, 1.0, 1.0]
    };
    let img = render_raster(
        &m,
        Some(&colors),
        &c,
        &Background::Constant([0.0; 3]),
        &hook,
    );
    assert!(img.texels.iter().filter(|t| t[0] == 1.0).count() > 100);
}

#[test]
fn near_plane_clipping_keeps_the_visible_part() {
    // A floor passing under and behind the eye: clipped, not dropped, and never projected
    // from behind the camera.
    let m = mesh(
        vec![
            Vec3::new(-5.0, -1.0, 10.0),
            Vec3::new(5.0, -1.0, 10.0),
            Vec3::new(0.0, -1.0, -20.0),
        ],
        vec![[0, 1, 2]],
    );
    let c = cfg(32, 32);
    let g = rasterize(&m, &c);
    // Lower half covered, upper half (above the horizon) not.
    assert!(g.samples[(30 * 32 + 16) as usize].is_some());
    assert!(g.samples[(4 * 32 + 16) as usize].is_none());
}

#[test]
fn background_environment_and_tonemap() {
    let env =
        prt_scene::EnvironmentMap::from_fn(64, 32, |d| [d.x.max(0.0), d.y.max(0.0), d.z.max(0.0)]);
    let m = mesh(vec![], vec![]);
    let c = RasterConfig {
        camera: Camera {
            eye: Vec3::ZERO,
            target: Vec3::new(0.0, 0.0, 1.0),
            up: Vec3::Y,
            vfov_deg: 30.0,
        },
        ..cfg(8, 8)
    };
    let img: RgbImage = render_raster(&m, None, &c, &Background::Environment(&env), &|_| [0.0; 3]);
    // Looking along +Z: the blue channel dominates.
    let t = img.texels[4 * 8 + 4];
    assert!(t[2] > 0.9 && t[0] < 0.2, "{t:?}");
    let bytes = to_srgb8(
        &RgbImage {
            width: 2,
            height: 1,
            texels: vec![[0.5, 0.0, 1.0], [0.25; 3]],
        },
        1.0,
    );
    assert_eq!(bytes, vec![255, 0, 255, 188, 188, 188]);
}

#[test]
fn raster_and_path_tracer_agree_on_silhouette() {
    // The same camera in both renderers: the sphere's covered pixels coincide.
    let mut positions = Vec::new();
    let (rings, segs) = (24u32, 48u32);
    for i in 0..=rings {
        let t = std::f32::consts::PI * i as f32 / rings as f32;
        for j in 0..segs {
            let p = 2.0 * std::f32::consts::PI * j as f32 / segs as f32;
            positions.push(Vec3::new(t.sin() * p.cos(), t.cos(), t.sin() * p.sin()));
        }
    }
    let idx = |i: u32, j: u32| i * segs + (j % segs);
    let mut tris = Vec::new();
    for i in 0..rings {
        for j in 0..segs {
            tris.push([idx(i, j), idx(i, j + 1), idx(i + 1, j)]);
            tris.push([idx(i, j + 1), idx(i + 1, j + 1), idx(i + 1, j)]);
        }
    }
    let m = TriangleMesh::from_positions_and_triangles(positions, tris);
    let camera = Camera {
        eye: Vec3::new(0.3, 0.2, 3.0),
        target: Vec3::new(0.2, 0.0, 0.0),
        up: Vec3::Y,
        vfov_deg: 45.0,
    };
    let (w, h) = (32u32, 24u32);
    let c = RasterConfig {
        width: w,
        height: h,
        camera,
        ..RasterConfig::default()
    };
    let g = rasterize(&m, &c);
    let accel = prt_accel::Bvh::build(
        &prt_accel::Geometry {
            positions: &m.positions,
            triangles: &m.triangles,
            spheres: &[],
        },
        prt_accel::Backend::Obvhs,
    )
    .expect("accel");
    let rig = CameraRig::new(&camera, w, h);
    let mut mismatch = 0;
    for j in 0..h {
        for i in 0..w {
            let d = rig.ray_dir(Vec2::new(i as f32 + 0.5, j as f32 + 0.5));
            let hit = accel.intersect(&prt_geom::Ray::new(rig.eye, d), f32::INFINITY);
            if hit.is_some() != g.samples[(j * w + i) as usize].is_some() {
                mismatch += 1;
            }
            if let (Some(hh), Some(cv)) = (hit, g.samples[(j * w + i) as usize]) {
                assert!((hh.t * d.dot(rig.forward) - cv.depth).abs() < 1e-4);
            }
        }
    }
    assert_eq!(mismatch, 0);
}
