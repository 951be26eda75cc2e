//! The bi-scale frame: analytic cases (flat Lambertian under constant light), SHEXP against
//! ray-cast visibility for one sphere, seamless tiling, and every path against the
//! BTF-direct reference on a small waving cloth.

use glam::{Vec2, Vec3, Vec4};
use prt_biscale::btf::{DirSampling, MicroBrdf, Pattern, SynthConfig, synthesize};
use prt_biscale::frame::{
    Material, ShadePath, env_quadrature, raytraced_visibility, reference_pixel,
    reference_pixel_quadrature, shade_pixel, shadowed_lighting, shexp_visibility, surface_point,
    texel_of,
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

/// One flat quad in the plane y = 0 facing +y, UVs `[u0, u0 + span] × [0, 1]`.
fn quad(u0: f32, span: f32) -> TriangleMesh {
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
            Vec2::new(u0 + span, 0.0),
            Vec2::new(u0, 1.0),
            Vec2::new(u0 + span, 1.0),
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
    let mesh = quad(0.0, 1.0);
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
    // And the quadrature reference: a constant map at 256 × 128 cells.
    let big = EnvironmentMap::constant(256, 128, [1.0; 3]);
    let q = env_quadrature(&big, 256);
    let r = reference_pixel_quadrature(
        &b,
        &mesh,
        0,
        [0.3, 0.3, 0.4],
        Vec3::Y * 3.0,
        &q,
        &accel,
        1e-4,
    );
    println!("flat Lambertian, quadrature reference: {r:?} vs albedo {albedo}");
    for x in r {
        assert!(
            (x - albedo).abs() < TOL_FLAT_QUADRATURE,
            "{r:?} vs {albedo}"
        );
    }
}

/// The quadrature reference assigns each environment cell wholly to the BTF light bin of its
/// centre; at 256 × 128 cells against 8 × 8 bins the misassigned cells along bin borders
/// leave 4.7e-4 of the albedo 0.7 (measured 2026-12-12); bound 2× that.
const TOL_FLAT_QUADRATURE: f32 = 1e-3;

/// SHEXP of one sphere against the ray-cast projection of the same sphere's visibility at
/// 4 bands: HYB's exponentiation error plus the 4096-direction quadrature. Measured worst
/// 0.0032 over the 12 receivers (2026-12-12); the bound leaves 3× for changes of SHEXP's
/// tables (the lead is tuning them) while still failing on a wrong sign or band.
const TOL_ONE_SPHERE_G: f64 = 0.01;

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
    let mut worst = 0.0f64;
    for (a, b) in g.chunks(16).zip(t.chunks(16)) {
        let e: f64 = a
            .iter()
            .zip(b)
            .map(|(x, y)| ((x - y) as f64).powi(2))
            .sum::<f64>()
            .sqrt()
            / b.iter().map(|y| (*y as f64).powi(2)).sum::<f64>().sqrt();
        assert!(e < TOL_ONE_SPHERE_G, "relative error {e}");
        worst = worst.max(e);
    }
    println!("SHEXP g vs ray-cast g, one sphere, 12 receivers: worst relative error {worst:.4}");
}

#[test]
fn texels_wrap_at_tile_borders() {
    assert_eq!(texel_of(Vec2::new(0.999, 0.0), 8, 8), 7);
    assert_eq!(texel_of(Vec2::new(1.001, 0.0), 8, 8), 0);
    assert_eq!(texel_of(Vec2::new(-0.001, 0.0), 8, 8), 7);
    assert_eq!(texel_of(Vec2::new(3.5, 2.26), 8, 8), 2 * 8 + 4);
}

/// No seams: on a flat quad whose UVs run over two tiles, [0.5, 2.5], seen from far away
/// (one view bin everywhere) under one lighting, every path gives the same value at `u` and
/// at `u + 1` (one tile on, across the tile borders at 1 and 2): shading depends on the
/// texture coordinate only modulo the tile, and the synthesised height field is periodic,
/// so texel `res − 1` of one tile meets texel 0 of the next as it meets it inside a tile.
/// Values at texel centres; only f32 rounding of the interpolated `f` remains.
const TOL_SEAM: f32 = 1e-4;

#[test]
fn shading_has_no_seam_at_tile_borders() {
    let res = 8;
    let b = btf(Pattern::Bricks, MicroBrdf::Lambertian, res);
    let m = material(&b, 4, 2);
    let shexp = Shexp::new(4);
    let mesh = quad(0.5, 2.0);
    let g = shexp_visibility(&shexp, HYB, &mesh.positions, &mesh.normals, &[]);
    let mut rgb = vec![[0.0f32; 3]; 16];
    rgb[0] = [3.0; 3];
    rgb[2] = [1.5; 3];
    rgb[3] = [0.8; 3];
    let f = shadowed_lighting(&shexp.tensor, &ShLight::from_rgb(&rgb), &g);
    // Far away and 20° off the normal, inside one view bin (head-on would sit on the corner
    // of the first ring's φ bins, where a 1e-5 rad change of direction changes the bin).
    let eye = Vec3::new(0.3, 1.0, 0.2) * 1.0e5;
    // The point of the quad (triangle, barycentrics) with UV (u, 0.3).
    let at = |u: f32| {
        let s = (u - 0.5) / 2.0; // quad parameter along x in [0, 1]
        let t = 0.3f32;
        if s + t <= 1.0 {
            (0, [1.0 - s - t, t, s])
        } else {
            (1, [1.0 - t, 1.0 - s, s + t - 1.0])
        }
    };
    for path in ShadePath::ALL {
        let n = res as usize;
        let mut distinct = 0.0f32;
        for k in 0..n {
            let u = 0.5 + (k as f32 + 0.5) / n as f32;
            let (ta, ba) = at(u);
            let (tb, bb) = at(u + 1.0);
            assert!((surface_point(&mesh, ta, ba).uv.x - u).abs() < 1e-4);
            let ca = shade_pixel(&m, path, &mesh, &f, ta, ba, eye);
            let cb = shade_pixel(&m, path, &mesh, &f, tb, bb, eye);
            for c in 0..3 {
                assert!(
                    (ca[c] - cb[c]).abs() <= TOL_SEAM * ca[c].abs().max(1.0),
                    "{path:?}: u = {u}: {ca:?} vs u + 1: {cb:?}"
                );
            }
            let (t0, b0) = at(0.5 + 0.5 / n as f32);
            let c0 = shade_pixel(&m, path, &mesh, &f, t0, b0, eye);
            distinct = distinct.max((ca[0] - c0[0]).abs());
        }
        // The pattern is not constant (the check above would hold trivially).
        if path != ShadePath::NormalMap || distinct > 0.0 {
            assert!(distinct > 1e-3, "{path:?}: the texture is constant");
        }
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
    // 24 segments around, 4 tiles: a segment spans 1/6 tile. Triangles touching a pole (a
    // vertex on the axis, where the angle is undefined) are skipped: they are distorted by
    // any cylindrical map, not split.
    let on_axis = |i: u32| {
        let p = m.positions[i as usize];
        p.x.abs() < 1e-5 && p.z.abs() < 1e-5
    };
    let mut n_wrapped = 0;
    for tri in &m.triangles {
        if tri.iter().any(|&i| on_axis(i)) {
            continue;
        }
        let us = tri.map(|i| uvs[i as usize].x);
        let span = us.iter().cloned().fold(f32::MIN, f32::max)
            - us.iter().cloned().fold(f32::MAX, f32::min);
        assert!(
            span <= 1.0 / 6.0 + 1e-4,
            "a triangle spans {span} tiles in u"
        );
        n_wrapped += us.iter().any(|&u| u > 4.0) as usize;
    }
    assert!(n_wrapped > 0, "no triangle was moved across the wrap");
    assert!(m.tangents.is_some());
    let _: &Vec<Vec4> = m.tangents.as_ref().unwrap();
}

/// Every path against the BTF-direct reference on a small waving cloth (11 × 11 vertices)
/// under a sky-and-sun map with the sphere's shadow, at the cloth's vertices' triangles'
/// centroids seen from above (bricks / Lambertian, 4 bands, 2 lobes). Measured relative RMS
/// (2026-12-12): lobes 0.0464, full RTT 0.0461, normal map 0.260, lobes vs full RTT 0.0033.
/// All deterministic; the bounds are 1.5× the measurement. What remains against the
/// reference is SH truncation at 4 bands of the BTF's light response, of `g` and of the
/// sun, plus SHEXP's sphere-only shadowing (the cloth's self-shadowing is in the reference
/// only); the normal map also loses the meso-scale masking and self-shadowing altogether,
/// hence its larger error.
const TOL_LOBES_VS_REFERENCE: f64 = 0.07;
const TOL_RTT_VS_REFERENCE: f64 = 0.07;
const TOL_NORMAL_MAP_VS_REFERENCE: f64 = 0.39;
/// The two BTF-direct references against each other (stratified 4 × 4 per light bin and the
/// 128 × 64 quadrature) on a broad sun: measured 0.0058 relative RMS (bin-border
/// assignment of the cells, the 16 strata); bound 2× that.
const TOL_REFERENCES: f64 = 0.012;
/// The lobes against the full RTT with the same `f`: the 2-lobe fit's error (measured 0.0033).
const TOL_LOBES_VS_RTT: f64 = 0.005;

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
    // The two references against each other: stratified samples per bin (4 × 4) and the
    // box-filtered quadrature (128 × 64 cells).
    let quad = env_quadrature(&env, 128);
    let (mut se, mut sr) = (0.0f64, 0.0f64);
    for (&t, r) in tris.iter().zip(&reference) {
        let a = reference_pixel(&b, rec, t, bary, eye, &env, &accel, offset, 4);
        let q = reference_pixel_quadrature(&b, rec, t, bary, eye, &quad, &accel, offset);
        for k in 0..3 {
            se += ((q[k] - a[k]) as f64).powi(2);
            sr += (r[k] as f64).powi(2);
        }
    }
    let refs = (se / sr).sqrt();
    println!("stratified (4x4 per bin) vs quadrature (128x64) reference: {refs:.4}");
    assert!(refs < TOL_REFERENCES, "references differ by {refs}");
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
    // The same full RTT with ray-traced g (the true geometry: sphere and cloth): what is
    // left against the reference is the SH truncation alone.
    let gt = raytraced_visibility(4, &rec.positions, &rec.normals, &accel, offset, 512);
    let ft = shadowed_lighting(&shexp.tensor, &light, &gt);
    let (mut se, mut sr) = (0.0f64, 0.0f64);
    for (&t, r) in tris.iter().zip(&reference) {
        let c = shade_pixel(&m, ShadePath::RttRotation, rec, &ft, t, bary, eye);
        for k in 0..3 {
            se += ((c[k] - r[k]) as f64).powi(2);
            sr += (r[k] as f64).powi(2);
        }
    }
    let trunc = (se / sr).sqrt();
    println!("full rtt with ray-traced g vs reference (SH truncation): {trunc:.4}");
    assert!(trunc < TOL_RTT_VS_REFERENCE, "ray-traced g {trunc}");
}
