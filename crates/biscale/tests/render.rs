//! The fast frame path (`prt_biscale::render`) against the general-purpose one it replaces,
//! bit for bit: the per-vertex pass against `shexp_visibility` + `shadowed_lighting`, the
//! rasteriser against `prt_render::rasterize` (near-plane clipping, odd sizes, sphere
//! meshes), the SIMD lobe shading against `shade_pixel`.

mod common;

use glam::{Vec2, Vec3};
use prt_biscale::frame::{ShadePath, shade_pixel, shadowed_lighting, shexp_visibility};
use prt_biscale::render::{
    NONE, RasterTarget, rasterize, shade_into, shade_lobes_into, vertex_lighting,
};
use prt_biscale::scenes::{ClothConfig, cloth_mesh, sphere_mesh};
use prt_geom::Sphere;
use prt_render::{RasterConfig, frame_bounds_from};
use prt_scene::{Camera, TriangleMesh};
use prt_sh::{ExpMethod, ShLight, Shexp};

use common::{hash, material};

fn light(nb: usize) -> ShLight {
    ShLight::from_rgb(
        &(0..nb * nb)
            .map(|i| {
                [0, 1, 2].map(|c| {
                    if i == 0 {
                        3.0
                    } else {
                        hash(900 + (i * 3 + c) as u64) - 0.5
                    }
                })
            })
            .collect::<Vec<_>>(),
    )
}

fn cloth(n: usize, t: f32) -> TriangleMesh {
    cloth_mesh(
        &ClothConfig {
            n,
            ..ClothConfig::default()
        },
        t,
    )
}

/// Blockers over and near the cloth: some cover many receivers, one intersects the grid.
fn spheres() -> Vec<Sphere> {
    (0..6)
        .map(|i| {
            let s = 100 + 10 * i as u64;
            Sphere::new(
                Vec3::new(
                    2.0 * hash(s) - 1.0,
                    0.5 * hash(s + 1) - 0.05,
                    2.0 * hash(s + 2) - 1.0,
                ),
                0.1 + 0.3 * hash(s + 3),
            )
        })
        .collect()
}

#[test]
fn vertex_lighting_equals_the_general_kernels_in_any_order() {
    let mesh = cloth(21, 0.7);
    let sph = spheres();
    let order = prt_shexp::receiver_order(&mesh.positions, &mesh.normals);
    for nb in [3, 4, 7] {
        let shexp = Shexp::new(nb);
        let l = light(nb);
        for method in [ExpMethod::Hyb { threshold: 0.25 }, ExpMethod::Ol] {
            let g = shexp_visibility(&shexp, method, &mesh.positions, &mesh.normals, &sph);
            let want = shadowed_lighting(&shexp.tensor, &l, &g);
            for o in [None, Some(order.as_slice())] {
                let got =
                    vertex_lighting(&shexp, method, &l, &mesh.positions, &mesh.normals, &sph, o);
                assert_eq!(got, want, "{nb} bands, {method:?}, ordered {}", o.is_some());
            }
        }
    }
}

/// The receiver and a drawn sphere, as `prt biscale` draws them.
fn scene_mesh() -> TriangleMesh {
    let mut mesh = cloth(17, 0.3);
    let sm = sphere_mesh(&Sphere::new(Vec3::new(0.2, 0.5, 0.1), 0.3), 12, 6);
    let (uvs, tangents) = (mesh.uvs.take(), mesh.tangents.take());
    mesh.append(&sm);
    let n = mesh.positions.len();
    mesh.uvs = uvs.map(|mut u| {
        u.resize(n, Vec2::ZERO);
        u
    });
    mesh.tangents = tangents.map(|mut t| {
        t.resize(n, glam::Vec4::X);
        t
    });
    mesh
}

fn cameras(mesh: &TriangleMesh, w: u32, h: u32) -> Vec<Camera> {
    let b = mesh.bounding_box().unwrap();
    let aspect = w as f32 / h as f32;
    vec![
        frame_bounds_from(b, 40.0, aspect, Vec3::new(0.0, 1.0, 1.1)),
        frame_bounds_from(b, 40.0, aspect, Vec3::new(0.35, 0.35, 1.0)),
        // Close and low: triangles cross the near plane and lie behind the eye.
        Camera {
            eye: Vec3::new(0.1, 0.08, 0.4),
            target: Vec3::new(-0.3, 0.0, -0.5),
            up: Vec3::Y,
            vfov_deg: 70.0,
        },
    ]
}

#[test]
fn rasterize_equals_prt_render() {
    let mesh = scene_mesh();
    let mut target = RasterTarget::default();
    for (w, h) in [(97, 61), (160, 120)] {
        for camera in cameras(&mesh, w, h) {
            rasterize(&mesh, &camera, w, h, &mut target);
            let config = RasterConfig {
                width: w,
                height: h,
                camera,
                ..RasterConfig::default()
            };
            let want = prt_render::rasterize(&mesh, &config);
            let mut covered = 0;
            for (k, s) in want.samples.iter().enumerate() {
                match s {
                    None => assert_eq!(target.tri[k], NONE, "pixel {k} of {w}x{h}"),
                    Some(c) => {
                        covered += 1;
                        assert_eq!(target.tri[k], c.triangle_idx, "pixel {k} of {w}x{h}");
                        assert_eq!(target.bary[k], c.bary, "pixel {k} of {w}x{h}");
                    }
                }
            }
            assert!(
                covered > 100,
                "{covered} covered pixels: the camera misses the mesh"
            );
        }
    }
}

#[test]
fn simd_lobe_shading_equals_shade_pixel() {
    let mesh = scene_mesh();
    let n_rec = cloth(17, 0.3).triangles.len();
    for (nb, nl) in [(4, 4), (3, 2), (6, 3)] {
        let mats = [material(nb, nl, 1), material(nb, nl, 77)];
        let shexp = Shexp::new(nb);
        let nv = cloth(17, 0.3).positions.len();
        let sph = spheres();
        let lighting = vertex_lighting(
            &shexp,
            ExpMethod::Hyb { threshold: 0.25 },
            &light(nb),
            &mesh.positions[..nv],
            &mesh.normals[..nv],
            &sph,
            None,
        );
        let (w, h) = (97, 61);
        let camera = cameras(&mesh, w, h)[0];
        let mut target = RasterTarget::default();
        rasterize(&mesh, &camera, w, h, &mut target);
        let m = |tri: usize| &mats[tri % 2];
        let other = |tri: usize, b: [f32; 3]| [tri as f32, b[0], b[1]];
        let mut want = vec![[-1.0f32; 3]; (w * h) as usize];
        shade_into(&target, &mut want, &|tri, b| {
            if tri < n_rec {
                shade_pixel(
                    m(tri),
                    ShadePath::Lobes,
                    &mesh,
                    &lighting,
                    tri,
                    b,
                    camera.eye,
                )
            } else {
                other(tri, b)
            }
        });
        let mut got = vec![[-1.0f32; 3]; (w * h) as usize];
        shade_lobes_into(
            &target, &mut got, &m, &mesh, &lighting, camera.eye, n_rec, &other,
        );
        assert!(want.iter().any(|p| p[0] > 0.0 && p[0] != -1.0));
        assert_eq!(got, want, "{nb} bands, {nl} lobes");
    }
}
