//! Area lights in the reference path tracer against closed forms: irradiance from a uniform
//! emissive rectangle (Lambert's polygon formula), and a furnace of emissive walls
//! (`L = L_e / (1 − ρ)`).

use glam::Vec3;
use prt_accel::{Backend, Bvh, Geometry};
use prt_render::*;
use prt_scene::{Camera, EnvironmentMap, Material, TriangleMesh};

fn accel_of(mesh: &TriangleMesh) -> Bvh {
    Bvh::build(
        &Geometry {
            positions: &mesh.positions,
            triangles: &mesh.triangles,
            spheres: &[],
        },
        Backend::Obvhs,
    )
    .expect("accel")
}

/// A quad `c + s·(±u ± v)`, front face along `u × v`.
fn quad(c: Vec3, u: Vec3, v: Vec3) -> TriangleMesh {
    let p = vec![c - u - v, c + u - v, c + u + v, c - u + v];
    TriangleMesh::from_positions_and_triangles(p, vec![[0, 1, 2], [2, 3, 0]])
}

/// Lambert's formula: irradiance per unit radiance at `p` (normal `n`) of a convex polygon
/// entirely above p's horizon: `½ Σ Θ_i n·ĝ_i`.
fn lambert(p: Vec3, n: Vec3, poly: &[Vec3]) -> f64 {
    let mut s = 0.0f64;
    for i in 0..poly.len() {
        let a = (poly[i] - p).as_dvec3().normalize();
        let b = (poly[(i + 1) % poly.len()] - p).as_dvec3().normalize();
        let c = a.cross(b);
        s += a.dot(b).clamp(-1.0, 1.0).acos() * n.as_dvec3().dot(c.normalize());
    }
    0.5 * s.abs()
}

const LE: Vec3 = Vec3::new(4.0, 2.0, 1.0);

/// A 10 × 10 floor at y = 0 (albedo 0.5) under a 1 × 0.6 light at height 1 facing down, the
/// light's corner near the axis so that the floor point sees it off-centre.
fn floor_and_light() -> (TriangleMesh, Vec<Material>, Vec<u32>, [Vec3; 4]) {
    let floor = quad(Vec3::ZERO, Vec3::Z * 5.0, Vec3::X * 5.0);
    let lc = Vec3::new(0.3, 1.0, -0.2);
    let (lu, lv) = (Vec3::X * 0.5, Vec3::Z * 0.3);
    let light = quad(lc, lu, lv); // X × Z = −Y: faces down
    let corners = [lc - lu - lv, lc + lu - lv, lc + lu + lv, lc - lu + lv];
    let mesh = TriangleMesh::concat(&[floor, light]);
    let materials = vec![
        Material::diffuse(Vec3::splat(0.5)),
        Material {
            emission: LE,
            ..Material::diffuse(Vec3::splat(0.5))
        },
    ];
    (mesh, materials, vec![0, 0, 1, 1], corners)
}

/// Relative error of means of ≥ 4096 light samples of one rectangle: the relative standard
/// error measured is below 0.3 %; 1.5 % is five of them.
const TOL_DIRECT_REL: f64 = 1.5e-2;

#[test]
fn direct_irradiance_from_a_rectangle_matches_lamberts_formula() {
    let (mesh, materials, tm, corners) = floor_and_light();
    let accel = accel_of(&mesh);
    let env = EnvLight::new(&EnvironmentMap::constant(4, 2, [0.0; 3]));
    let scene = PathTracerInputs {
        mesh: &mesh,
        accel: &accel,
        materials: &materials,
        triangle_materials: &tm,
        env: &env,
    };
    let area = AreaLights::from_mesh(&mesh, &materials, &tm);
    assert_eq!(area.len(), 2);
    // A ray travelling down meets the back face: nothing; one travelling up, the radiance.
    assert_eq!(area.emitted(2, -Vec3::Y), Vec3::ZERO);
    assert_eq!(area.emitted(2, Vec3::Y), LE);
    let points = [
        Vec3::ZERO,
        Vec3::new(0.8, 0.0, 0.4),
        Vec3::new(-1.5, 0.0, 1.0),
    ];
    let normals = [Vec3::Y; 3];
    let cfg = AreaIrradianceConfig {
        direct_samples: 8192,
        indirect_samples: 0,
        ray_offset: Some(1e-4),
        ..AreaIrradianceConfig::default()
    };
    let e = point_irradiance_area(&scene, &area, &points, &normals, &cfg);
    for (p, e) in points.iter().zip(&e) {
        let f = lambert(*p, Vec3::Y, &corners);
        for c in 0..3 {
            let want = f * f64::from(LE[c]);
            let got = f64::from(e.direct[c]);
            assert!(
                (got - want).abs() <= TOL_DIRECT_REL * want,
                "{p}: channel {c}: {got} vs {want}"
            );
        }
        assert_eq!(e.indirect, Vec3::ZERO);
    }
    // The path tracer's pixel at the origin (direct light only) is ρ/π · E.
    let cam = Camera {
        eye: Vec3::new(3.0, 0.3, 0.0),
        target: Vec3::ZERO,
        up: Vec3::Y,
        vfov_deg: 0.05,
    };
    let pc = PathConfig {
        width: 2,
        height: 2,
        camera: cam,
        spp: 2048,
        max_depth: 1,
        ray_offset: Some(1e-4),
        ..PathConfig::default()
    };
    let img = render_reference_area(&scene, &area, &pc, &|_, _| {});
    let f = lambert(Vec3::ZERO, Vec3::Y, &corners);
    for c in 0..3 {
        let got: f64 = img.texels.iter().map(|t| f64::from(t[c])).sum::<f64>() / 4.0;
        let want = 0.5 / std::f64::consts::PI * f * f64::from(LE[c]);
        assert!(
            (got - want).abs() <= TOL_DIRECT_REL * want,
            "pixel channel {c}: {got} vs {want}"
        );
    }
}

/// The inside of the cube `[-1, 1]³`, every face emitting `LE` inwards and reflecting ρ.
fn emissive_box(rho: f32) -> (TriangleMesh, Vec<Material>) {
    let mut quads = Vec::new();
    for axis in 0..3 {
        for s in [-1.0f32, 1.0] {
            let mut c = Vec3::ZERO;
            c[axis] = s;
            let mut u = Vec3::ZERO;
            u[(axis + 1) % 3] = 1.0;
            let mut v = Vec3::ZERO;
            v[(axis + 2) % 3] = 1.0;
            // u × v = +axis; the inward normal is −s·axis.
            quads.push(if s > 0.0 {
                quad(c, v, u)
            } else {
                quad(c, u, v)
            });
        }
    }
    let mesh = TriangleMesh::concat(&quads);
    let m = Material {
        emission: LE,
        ..Material::diffuse(Vec3::splat(rho))
    };
    (mesh, vec![m])
}

/// Mean of 64 pixels × 256 paths in a furnace of albedo 0.5: relative standard error measured
/// about 0.4 %; 2 % is five of them.
const TOL_FURNACE_REL: f32 = 2e-2;

#[test]
fn emissive_furnace_has_radiance_le_over_one_minus_albedo() {
    let rho = 0.5f32;
    let (mesh, materials) = emissive_box(rho);
    let accel = accel_of(&mesh);
    let env = EnvLight::new(&EnvironmentMap::constant(4, 2, [0.0; 3]));
    let scene = PathTracerInputs {
        mesh: &mesh,
        accel: &accel,
        materials: &materials,
        triangle_materials: &[],
        env: &env,
    };
    let area = AreaLights::from_mesh(&mesh, &materials, &[]);
    assert_eq!(area.len(), 12);
    let pc = PathConfig {
        width: 8,
        height: 8,
        camera: Camera {
            eye: Vec3::new(0.2, -0.1, 0.3),
            target: Vec3::new(1.0, 0.5, -0.7),
            up: Vec3::Y,
            vfov_deg: 70.0,
        },
        spp: 256,
        max_depth: 64,
        ..PathConfig::default()
    };
    let img = render_reference_area(&scene, &area, &pc, &|_, _| {});
    let want = LE / (1.0 - rho);
    for c in 0..3 {
        let got = img.texels.iter().map(|t| t[c]).sum::<f32>() / 64.0;
        assert!(
            (got - want[c]).abs() <= TOL_FURNACE_REL * want[c],
            "channel {c}: {got} vs {}",
            want[c]
        );
    }
    // Per point: direct π·L_e, indirect π·L_e·ρ/(1 − ρ).
    let points = [Vec3::new(0.3, -1.0, 0.2), Vec3::new(1.0, 0.1, -0.5)];
    let normals = [Vec3::Y, -Vec3::X];
    let cfg = AreaIrradianceConfig {
        direct_samples: 2048,
        // 16,384: at 2,048 one of the two points was 2.4 % off, within its noise.
        indirect_samples: 16384,
        ray_offset: Some(1e-4),
        ..AreaIrradianceConfig::default()
    };
    let e = point_irradiance_area(&scene, &area, &points, &normals, &cfg);
    let pi = std::f32::consts::PI;
    for s in &e {
        for c in 0..3 {
            let d = pi * LE[c];
            let i = pi * LE[c] * rho / (1.0 - rho);
            assert!(
                (s.direct[c] - d).abs() <= TOL_FURNACE_REL * d,
                "{s:?} direct"
            );
            assert!(
                (s.indirect[c] - i).abs() <= TOL_FURNACE_REL * i,
                "{s:?} indirect"
            );
        }
    }
}
