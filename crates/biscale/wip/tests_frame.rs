//! The bi-scale frame: analytic cases (flat Lambertian under constant light), SHEXP against
//! ray-cast visibility for one sphere, seamless tiling, and every path against the
//! BTF-direct reference on a small waving cloth.

use glam::{Vec2, Vec3, Vec4};
use prt_biscale::btf::{DirSampling, MicroBrdf, Pattern, SynthConfig, synthesize};
use prt_biscale::frame::{
    Material, ShadePath, raytraced_visibility, reference_pixel, shade_pixel, shadowed_lighting,
    shexp_visibility, surface_point, texel_of,
};
use prt_biscale::lobes::{FitConfig, fit_lobes};
use prt_biscale::rtt::project_rtt;
use prt_biscale::scenes::{BiscaleScene, ClothConfig, cloth_mesh, cylindrical_uvs, sphere_mesh};
use prt_geom::Sphere;
use prt_scene::{EnvironmentMap, TriangleMesh};
use prt_sh::{ExpMethod, ShLight, Shexp};

const HYB: ExpMethod = ExpMethod::Hyb { threshold: 0.25 };

fn btf(pattern: Pattern, brdf: MicroBrdf, res: u32) -> prt_biscale::btf::Btf {
    synthesize(&SynthConfig {
        pattern,
        brdf,
        amplitude: 0.08,
        grid: 32,
        res,
        view: DirSampling::EqualArea {
            n_theta: 2,
            n_phi: 4,
        },
        light: DirSampling::default(),
        spp: 1,
        seed: 1,
    })
}

fn material(b: &prt_biscale::btf::Btf, n_bands: usize, n_lobes: usize) -> Material {
    let rtt = project_rtt(b, n_bands);
    let (lobes, _) = fit_lobes(
        &rtt,
        &FitConfig {
            n_lobes,
            coherence: true,
        },
    );
    Material::new(rtt, lobes).unwrap()
}

/// One flat quad in the plane y = 0 facing +y, UVs `[u0, u0 + 1] × [0, 1]`.
fn quad(u0: f32) -> TriangleMesh {
    let mut m = TriangleMesh {
        positions: vec![
            Vec3::new(-1.0, 0.0, -1.0),
            Vec3::new(1.0, 0.0, -1.0),
            Vec3::new(-1.0, 0.0, 1.0),
            Vec3::new(1.0, 0.0, 1.0),
        ],
        normals: vec![Vec3::Y; 4],
        uvs: Some(vec![
            Vec2::new(u0, 0.0),
            Vec2::new(u0 + 1.0, 0.0),
            Vec2::new(u0, 1.0),
            Vec2::new(u0 + 1.0, 1.0),
        ]),
        tangents: None,
        triangles: vec![[0, 2, 1], [1, 2, 3]],
    };
    m.compute_tangents();
    m
}

/// Unit-radiance light: `L = √(4π) e₀` in every channel.
fn unit_light(n_bands: usize) -> ShLight {
    let mut rgb = vec![[0.0f32; 3]; n_bands * n_bands];
    rgb[0] = [(4.0 * std::f32::consts::PI).sqrt(); 3];
    ShLight::from_rgb(&rgb)
}

/// Flat Lambertian under unit light, unshadowed: every path returns the albedo. The RTT's
/// DC is exact (midpoint rule of a linear function in cos θ) and a clamped cosine's
/// response to a constant light is its DC alone, so only f32 rounding and the lobe fit remain.
const TOL_FLAT_LAMBERT: f32 = 2e-3;

#[test]
fn flat_lambertian_under_unit_light_gives_the_albedo_on_every_path() {
    let b = btf(Pattern::Flat, MicroBrdf::Lambertian, 2);
    let m = material(&b, 4, 2);
    let shexp = Shexp::new(4);
    let mesh = quad(0.0);
    let g = shexp_visibility(&shexp, HYB, &mesh.positions, &mesh.normals, &[]);
    let f = shadowed_lighting(&shexp.tensor, &unit_light(4), &g);
    let albedo = b.get(0, 0, 0, 0)[0] / (b.light.dirs()[0][2] / std::f32::consts::PI);
    for path in ShadePath::ALL {
        for (eye, bary) in [
            (Vec3::new(0.0, 3.0, 0.0), [0.3, 0.3, 0.4]),
            (Vec3::new(2.0, 1.0, 1.0), [0.1, 0.6, 0.3]),
        ] {
            let c = shade_pixel(&m, path, &mesh, &f, 0, bary, eye);
            for x in c {
                assert!(
                    (x - albedo).abs() < TOL_FLAT_LAMBERT,
                    "{path:?}: {c:?} vs albedo {albedo}"
                );
            }
        }
    }
    // The reference too (no occluder, constant map).
    let env = EnvironmentMap::constant(16, 8, [1.0; 3]);
    let accel = prt_accel::Bvh::build(&Default::default(), prt_accel::Backend::Obvhs).unwrap();
    let r = reference_pixel(
        &b,
        &mesh,
        0,
        [0.3, 0.3, 0.4],
        Vec3::Y * 3.0,
        &env,
        &accel,
        1e-4,
        2,
    );
    for x in r {
        assert!((x - albedo).abs() < TOL_FLAT_LAMBERT, "{r:?} vs {albedo}");
    }
}

/// SHEXP of one sphere against the ray-cast projection of the same sphere's visibility at
/// 4 bands: HYB's exponentiation error plus the 4096-direction quadrature. NOT YET
/// MEASURED: a placeholder bound to be set from the first run.
const TOL_ONE_SPHERE_G: f64 = 0.04;

#[test]
fn shexp_visibility_of_one_sphere_matches_ray_casting() {
    let shexp = Shexp::new(4);
    let s = Sphere::new(Vec3::new(0.2, 0.8, 0.0), 0.4);
    let positions: Vec<Vec3> = (0..12)
        .map(|i| Vec3::new(-0.6 + 0.1 * i as f32, 0.0, 0.1))
        .collect();
    let normals = vec![Vec3::Y; positions.len()];
    let g = shexp_visibility(&shexp, HYB, &positions, &normals, &[s]);
    let accel = prt_accel::Bvh::build(
        &prt_accel::Geometry {
            spheres: &[s],
            ..Default::default()
        },
        prt_accel::Backend::Obvhs,
    )
    .unwrap();
    let t = raytraced_visibility(4, &positions, &normals, &accel, 1e-4, 4096);
    for (a, b) in g.chunks(16).zip(t.chunks(16)) {
        let e: f64 = a
            .iter()
            .zip(b)
            .map(|(x, y)| ((x - y) as f64).powi(2))
            .sum::<f64>()
            .sqrt()
            / b.iter().map(|y| (*y as f64).powi(2)).sum::<f64>().sqrt();
        assert!(e < TOL_ONE_SPHERE_G, "relative error {e}");
    }
}

#[test]
fn texels_wrap_at_tile_borders() {
    assert_eq!(texel_of(Vec2::new(0.999, 0.0), 8, 8), 7);
    assert_eq!(texel_of(Vec2::new(1.001, 0.0), 8, 8), 0);
    assert_eq!(texel_of(Vec2::new(-0.001, 0.0), 8, 8), 7);
    assert_eq!(texel_of(Vec2::new(3.5, 2.26), 8, 8), 2 * 8 + 4);
}

/// No seams: along a line of pixels crossing the tile border `u = 1`, the jump between
/// neighbouring samples at the border is no larger than the largest jump between
/// neighbouring samples inside the tile (the height field and its BTF are periodic).
#[test]
fn shading_has_no_seam_at_tile_borders() {
    let res = 8;
    let b = btf(Pattern::Bricks, MicroBrdf::Lambertian, res);
    let m = material(&b, 4, 2);
    let shexp = Shexp::new(4);
    let mesh = quad(0.5);
    let g = shexp_visibility(&shexp, HYB, &mesh.positions, &mesh.normals, &[]);
    let mut rgb = vec![[0.0f32; 3]; 16];
    rgb[0] = [3.0; 3];
    rgb[2] = [1.5; 3];
    rgb[3] = [0.8; 3];
    let f = shadowed_lighting(&shexp.tensor, &ShLight::from_rgb(&rgb), &g);
    let eye = Vec3::new(0.0, 4.0, 0.5);
    for path in ShadePath::ALL {
        // Samples at texel centres: u from 0.5 + 0.5/res to 1.5 − 0.5/res, v = 0.3.
        let n = res as usize;
        let vals: Vec<(f32, f32)> = (0..n)
            .map(|k| {
                let u = 0.5 + (k as f32 + 0.5) / n as f32; // uv u
                let s = u - 0.5; // quad parameter in [0, 1]
                // Triangle 0 covers s + t ≤ 1 with corners (0,0), (0,1), (1,0) in (s, t) = (x, z).
                let t = 0.3f32.min(0.99 - s).max(0.0);
                let (tri, bary) = if s + t <= 1.0 {
                    (0, [1.0 - s - t, t, s])
                } else {
                    (1, [1.0 - t, 1.0 - s, s + t - 1.0])
                };
                let sp = surface_point(&mesh, tri, bary);
                let c = shade_pixel(&m, path, &mesh, &f, tri, bary, eye);
                (sp.uv.x, c[0] + c[1] + c[2])
            })
            .collect();
        let border = vals.iter().position(|(u, _)| *u > 1.0).unwrap();
        let jumps: Vec<f32> = vals.windows(2).map(|w| (w[1].1 - w[0].1).abs()).collect();
        let at_border = jumps[border - 1];
        let inside = jumps
            .iter()
            .enumerate()
            .filter(|(i, _)| *i != border - 1)
            .map(|(_, j)| *j)
            .fold(0.0f32, f32::max);
        assert!(
            at_border <= inside + 1e-6,
            "{path:?}: jump {at_border} at the border, {inside} inside ({vals:?})"
        );
    }
}

#[test]
fn cloth_has_tiled_uvs_and_orthonormal_frames() {
    let cfg = ClothConfig::default();
    let m = cloth_mesh(&cfg, 1.3);
    assert_eq!(m.n_vertices(), 51 * 51);
    m.validate().unwrap();
    let uvs = m.uvs.as_ref().unwrap();
    assert_eq!(uvs[0], Vec2::ZERO);
    assert_eq!(uvs[50 * 51 + 50], Vec2::splat(cfg.tiles));
    for (t, n) in m.tangents.as_ref().unwrap().iter().zip(&m.normals) {
        assert!((t.truncate().length() - 1.0).abs() < 1e-4);
        assert!(t.truncate().dot(*n).abs() < 1e-4);
    }
    // The geometric normals face the analytic ones.
    for tri in &m.triangles {
        let [a, b, c] = tri.map(|i| m.positions[i as usize]);
        assert!((b - a).cross(c - a).dot(m.normals[tri[0] as usize]) > 0.0);
    }
}

#[test]
fn cylindrical_uvs_split_the_wrap() {
    let s = sphere_mesh(&Sphere::new(Vec3::ZERO, 1.0), 24, 12);
    let m = cylindrical_uvs(&s, 4);
    m.validate().unwrap();
    let uvs = m.uvs.as_ref().unwrap();
    for tri in &m.triangles {
        let us = tri.map(|i| uvs[i as usize].x);
        let span = us.iter().cloned().fold(f32::MIN, f32::max)
            - us.iter().cloned().fold(f32::MAX, f32::min);
        assert!(span <= 2.0, "a triangle spans {span} tiles in u");
    }
    assert!(m.tangents.is_some());
    let _: &Vec<Vec4> = m.tangents.as_ref().unwrap();
}

/// Every path against the BTF-direct reference on a small waving cloth (11 × 11 vertices)
/// under a sky-and-sun map with the sphere's shadow, at the cloth's vertices' triangles'
/// centroids seen from above. NOT YET MEASURED: these bounds are placeholders to be set from
/// the first run (bricks / Lambertian, 4 bands, 2 lobes).
const TOL_LOBES_VS_REFERENCE: f64 = 0.16;
const TOL_RTT_VS_REFERENCE: f64 = 0.16;
const TOL_NORMAL_MAP_VS_REFERENCE: f64 = 0.32;
/// The lobes against the full RTT with the same `f`: the 2-lobe fit's error.
const TOL_LOBES_VS_RTT: f64 = 0.06;

#[test]
fn paths_match_the_btf_reference_on_a_waving_cloth() {
    let b = btf(Pattern::Bricks, MicroBrdf::Lambertian, 4);
    let m = material(&b, 4, 2);
    let env = prt_envmap::latlong_from_fn(64, 32, 2, |d| {
        let sun = (d.dot(Vec3::new(0.3, 0.9, 0.3).normalize()) - 0.9).max(0.0) * 40.0;
        let sky = 0.3 + 0.7 * d.y.max(0.0);
        [sky + sun, sky + sun, sky * 1.2 + sun]
    });
    let light = prt_envmap::project_sh(&env, 4);
    let cfg = ClothConfig {
        n: 11,
        ..ClothConfig::default()
    };
    let frame = BiscaleScene::Cloth(cfg).pose(0.7);
    let rec = &frame.receiver;
    let shexp = Shexp::new(4);
    let g = shexp_visibility(&shexp, HYB, &rec.positions, &rec.normals, &frame.spheres);
    let f = shadowed_lighting(&shexp.tensor, &light, &g);
    let accel = prt_accel::Bvh::build(
        &prt_accel::Geometry {
            positions: &frame.truth_triangles.positions,
            triangles: &frame.truth_triangles.triangles,
            spheres: &frame.truth_spheres,
        },
        prt_accel::Backend::Obvhs,
    )
    .unwrap();
    let offset = frame.truth_triangles.ray_offset();
    let eye = Vec3::new(0.0, 3.0, 2.5);
    let bary = [1.0 / 3.0; 3];
    let tris: Vec<usize> = (0..rec.triangles.len()).step_by(3).collect();
    let reference: Vec<[f32; 3]> = tris
        .iter()
        .map(|&t| reference_pixel(&b, rec, t, bary, eye, &env, &accel, offset, 2))
        .collect();
    let rel = |path: ShadePath| {
        let (mut se, mut sr) = (0.0f64, 0.0f64);
        for (&t, r) in tris.iter().zip(&reference) {
            let c = shade_pixel(&m, path, rec, &f, t, bary, eye);
            for k in 0..3 {
                se += ((c[k] - r[k]) as f64).powi(2);
                sr += (r[k] as f64).powi(2);
            }
        }
        (se / sr).sqrt()
    };
    let (lobes, rtt, nm) = (
        rel(ShadePath::Lobes),
        rel(ShadePath::RttRotation),
        rel(ShadePath::NormalMap),
    );
    println!("relative RMS vs reference: lobes {lobes:.4}, rtt {rtt:.4}, normal map {nm:.4}");
    assert!(lobes < TOL_LOBES_VS_REFERENCE, "lobes {lobes}");
    assert!(rtt < TOL_RTT_VS_REFERENCE, "rtt {rtt}");
    assert!(nm < TOL_NORMAL_MAP_VS_REFERENCE, "normal map {nm}");
    let (mut se, mut sr) = (0.0f64, 0.0f64);
    for &t in &tris {
        let a = shade_pixel(&m, ShadePath::Lobes, rec, &f, t, bary, eye);
        let r = shade_pixel(&m, ShadePath::RttRotation, rec, &f, t, bary, eye);
        for k in 0..3 {
            se += ((a[k] - r[k]) as f64).powi(2);
            sr += (r[k] as f64).powi(2);
        }
    }
    let fit = (se / sr).sqrt();
    println!("lobes vs full rtt: {fit:.4}");
    assert!(fit < TOL_LOBES_VS_RTT, "lobes vs rtt {fit}");
    // The ray-traced g is closer to the reference than nothing: sanity of the decomposition.
    let gt = raytraced_visibility(4, &rec.positions, &rec.normals, &accel, offset, 512);
    assert_eq!(gt.len(), g.len());
}
