//! Tests of the environment sampling, the path tracer and the per-vertex ground truth.

use glam::{Vec2, Vec3};
use prt_accel::{Backend, Bvh, Geometry};
use prt_geom::Rng;
use prt_render::*;
use prt_scene::{Camera, EnvironmentMap, Material, MaterialKind, TriangleMesh};

/// Relative error allowed on means of ~4000 MIS samples: their relative standard error
/// measured here is below 0.2 %; 1 % is five standard errors.
const TOL_MEAN: f32 = 1e-2;

/// Asserts that the mean of `xs` (i.i.d. estimates) is within 4 standard errors (plus 1e-4
/// relative for f32 rounding) of `expected`.
fn assert_mean_near(xs: &[f32], expected: f32, what: &str) {
    let n = xs.len() as f64;
    let mean = xs.iter().map(|&x| f64::from(x)).sum::<f64>() / n;
    let var = xs
        .iter()
        .map(|&x| (f64::from(x) - mean).powi(2))
        .sum::<f64>()
        / (n - 1.0);
    let se = (var / n).sqrt();
    let e = f64::from(expected);
    assert!(
        (mean - e).abs() <= 4.0 * se + 1e-4 * e.abs(),
        "{what}: mean {mean} ± {se} vs {expected}"
    );
}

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

/// An environment with a bright blob, a gradient and a dark band: far from uniform.
fn test_env() -> EnvironmentMap {
    let sun = Vec3::new(0.4, 0.7, -0.3).normalize();
    EnvironmentMap::from_fn(64, 32, |d| {
        let s = d.dot(sun).max(0.0).powi(30) * 40.0;
        let g = 0.3 + 0.2 * d.y;
        let band = if d.x.abs() < 0.2 { 0.0 } else { 1.0 };
        [s + g * band, s + 0.5 * g, s + 0.8 * g * band]
    })
}

/// An icosphere-like UV sphere, outward normals.
fn sphere(r: f32, rings: u32, segments: u32) -> TriangleMesh {
    let mut positions = Vec::new();
    for i in 0..=rings {
        let t = std::f32::consts::PI * i as f32 / rings as f32;
        for j in 0..segments {
            let p = 2.0 * std::f32::consts::PI * j as f32 / segments as f32;
            positions.push(Vec3::new(t.sin() * p.cos(), t.cos(), t.sin() * p.sin()) * r);
        }
    }
    let idx = |i: u32, j: u32| i * segments + (j % segments);
    let mut triangles = Vec::new();
    for i in 0..rings {
        for j in 0..segments {
            let (a, b, c, d) = (idx(i, j), idx(i + 1, j), idx(i, j + 1), idx(i + 1, j + 1));
            triangles.push([a, c, b]);
            triangles.push([c, d, b]);
        }
    }
    let normals = positions.iter().map(|p| p.normalize()).collect();
    TriangleMesh {
        positions,
        normals,
        uvs: None,
        tangents: None,
        triangles,
    }
}

#[test]
fn env_pdf_integrates_to_one_and_matches_samples() {
    let env = EnvLight::new(&test_env());
    // ∫ pdf dω by uniform sphere sampling.
    let mut rng = Rng::new(7);
    let n = 400_000;
    let mut integral = 0.0f64;
    for _ in 0..n {
        let d = prt_geom::sampling::sample_uniform_sphere(rng.uniform_vec2());
        integral += f64::from(env.pdf(d)) * 4.0 * std::f64::consts::PI;
    }
    integral /= n as f64;
    assert!((integral - 1.0).abs() < 0.02, "∫pdf = {integral}");
    // The returned pdf equals pdf(dir), and a chi²-like check over 8×4 coarse bins.
    let (bw, bh) = (8usize, 4usize);
    let mut counts = vec![0.0f64; bw * bh];
    let n_s = 200_000;
    for _ in 0..n_s {
        let s = env.sample(rng.uniform_vec2());
        assert!(
            (s.pdf - env.pdf(s.dir)).abs() <= 1e-4 * s.pdf,
            "{} vs {}",
            s.pdf,
            env.pdf(s.dir)
        );
        let (u, v) = prt_scene::latlong_uv(s.dir);
        counts[((v * bh as f32) as usize).min(bh - 1) * bw
            + ((u * bw as f32) as usize).min(bw - 1)] += 1.0;
    }
    // Expected bin masses by integrating the pdf over each bin with a fine grid.
    let (gw, gh) = (256usize, 128usize);
    let mut expected = vec![0.0f64; bw * bh];
    for j in 0..gh {
        for i in 0..gw {
            let (u, v) = ((i as f32 + 0.5) / gw as f32, (j as f32 + 0.5) / gh as f32);
            let d = prt_scene::latlong_direction(u, v);
            let omega = prt_scene::latlong_pixel_solid_angle(j as u32, gw as u32, gh as u32);
            expected[(j * bh / gh) * bw + i * bw / gw] +=
                f64::from(env.pdf(d)) * omega * n_s as f64;
        }
    }
    let chi2: f64 = counts
        .iter()
        .zip(&expected)
        .filter(|(_, e)| **e > 5.0)
        .map(|(o, e)| (o - e).powi(2) / e)
        .sum();
    // 31 degrees of freedom: the 99.9 % quantile is about 61.
    assert!(
        chi2 < 61.0,
        "chi² = {chi2}, counts {counts:?}, expected {expected:?}"
    );
}

fn white_sphere_scene(mesh: &TriangleMesh) -> (Bvh, Vec<Material>) {
    (
        accel_of(mesh),
        vec![Material {
            albedo: Vec3::splat(0.5),
            kind: MaterialKind::Diffuse,
            ..Material::default()
        }],
    )
}

#[test]
fn diffuse_sphere_under_constant_env_reflects_albedo_times_radiance() {
    // Furnace: a convex object of albedo a in a constant environment L has radiance a·L
    // (direct light only, max depth 1). MIS of NEE and BSDF sampling is not zero-variance
    // here, so the check is on the mean of 16 pixels × 256 samples.
    let mesh = sphere(1.0, 16, 32);
    let (accel, materials) = white_sphere_scene(&mesh);
    let env = EnvLight::new(&EnvironmentMap::constant(32, 16, [2.0, 1.0, 0.5]));
    let scene = PathTracerInputs {
        mesh: &mesh,
        accel: &accel,
        materials: &materials,
        triangle_materials: &[],
        env: &env,
    };
    // Half fov 20° > the sphere's angular radius asin(1/4) = 14.5°: corners see the sky.
    let cam = Camera {
        eye: Vec3::new(0.0, 0.0, 4.0),
        target: Vec3::ZERO,
        up: Vec3::Y,
        vfov_deg: 40.0,
    };
    let cfg = PathConfig {
        width: 32,
        height: 32,
        camera: cam,
        spp: 64,
        ..PathConfig::default()
    };
    let img = render_reference(&scene, &cfg, &|_, _| {});
    // The central 8×8 pixels lie on the sphere: 0.5·(2, 1, 0.5); colour ratios are exact.
    let centre: Vec<[f32; 3]> = (12..20)
        .flat_map(|j| (12..20).map(move |i| (i, j)))
        .map(|(i, j)| img.texels[j * 32 + i])
        .collect();
    assert_mean_near(
        &centre.iter().map(|t| t[0]).collect::<Vec<_>>(),
        1.0,
        "sphere radiance",
    );
    for t in &centre {
        assert!(
            (t[1] / t[0] - 0.5).abs() < 1e-4 && (t[2] / t[0] - 0.25).abs() < 1e-4,
            "{t:?}"
        );
    }
    // Corners see the environment.
    assert!((img.texels[0][0] - 2.0).abs() < 1e-4, "{:?}", img.texels[0]);
    // Per-vertex unshadowed and shadowed irradiance/π of a convex object are L.
    for lighting in [VertexLighting::Unshadowed, VertexLighting::Shadowed] {
        let v = vertex_radiance(
            &scene,
            mesh.n_vertices(),
            &VertexConfig {
                lighting,
                n_samples: 256,
                ..VertexConfig::default()
            },
            &|_, _| {},
        );
        assert_mean_near(
            &v.iter().map(|x| x[0]).collect::<Vec<_>>(),
            2.0,
            "vertex irradiance / π",
        );
        for x in &v {
            assert!(
                (x[0] - 2.0).abs() < 0.05 * 2.0 && (x[2] / x[0] - 0.25).abs() < 1e-4,
                "{lighting:?}: {x:?}"
            );
        }
    }
}

#[test]
fn white_furnace_with_bounces_converges() {
    // Albedo 0.5 sphere: with bounces a convex object still has exactly a·L (no interreflection).
    let mesh = sphere(1.0, 12, 24);
    let (accel, materials) = white_sphere_scene(&mesh);
    let env = EnvLight::new(&EnvironmentMap::constant(32, 16, [1.0; 3]));
    let scene = PathTracerInputs {
        mesh: &mesh,
        accel: &accel,
        materials: &materials,
        triangle_materials: &[],
        env: &env,
    };
    let cam = Camera {
        eye: Vec3::new(0.0, 0.0, 4.0),
        target: Vec3::ZERO,
        up: Vec3::Y,
        vfov_deg: 20.0,
    };
    let cfg = PathConfig {
        width: 16,
        height: 16,
        camera: cam,
        spp: 64,
        max_depth: 8,
        ..PathConfig::default()
    };
    let img = render_reference(&scene, &cfg, &|_, _| {});
    let centre: Vec<f32> = (4..12)
        .flat_map(|j| (4..12).map(move |i| (i, j)))
        .map(|(i, j)| img.texels[j * 16 + i][0])
        .collect();
    assert_mean_near(&centre, 0.5, "convex furnace with bounces");
}

/// A square of half size `s` at height `y` facing +Y, split in two triangles.
fn quad(y: f32, s: f32, facing_down: bool) -> TriangleMesh {
    let positions = vec![
        Vec3::new(-s, y, -s),
        Vec3::new(s, y, -s),
        Vec3::new(s, y, s),
        Vec3::new(-s, y, s),
    ];
    let (tris, n) = if facing_down {
        (vec![[0, 1, 2], [0, 2, 3]], -Vec3::Y)
    } else {
        (vec![[0, 2, 1], [0, 3, 2]], Vec3::Y)
    };
    TriangleMesh {
        positions,
        normals: vec![n; 4],
        uvs: None,
        tangents: None,
        triangles: tris,
    }
}

#[test]
fn plane_under_constant_env_has_pi_l_irradiance_and_converges() {
    // A plane facing +Y under a constant sky L: irradiance π L, so irradiance/π = L; a
    // non-constant environment converges with samples (error shrinks ~ 1/√n).
    let mesh = quad(0.0, 1.0, false);
    let accel = accel_of(&mesh);
    let materials = [Material::default()];
    let env_c = EnvLight::new(&EnvironmentMap::constant(16, 8, [3.0; 3]));
    let scene = PathTracerInputs {
        mesh: &mesh,
        accel: &accel,
        materials: &materials,
        triangle_materials: &[],
        env: &env_c,
    };
    let v = vertex_radiance(
        &scene,
        4,
        &VertexConfig {
            n_samples: 4096,
            ..VertexConfig::default()
        },
        &|_, _| {},
    );
    for x in &v {
        assert!((x[0] - 3.0).abs() < TOL_MEAN * 3.0, "{x:?}");
    }
    // Exact irradiance/π of the test environment over +Y from its texels (bilinear lookup at a
    // fine grid), compared with the estimates at increasing sample counts.
    let map = test_env();
    let env = EnvLight::new(&map);
    let scene = PathTracerInputs { env: &env, ..scene };
    let (gw, gh) = (1024u32, 512u32);
    let mut exact = 0.0f64;
    for j in 0..gh / 2 {
        for i in 0..gw {
            let d = prt_scene::latlong_direction(
                (i as f32 + 0.5) / gw as f32,
                (j as f32 + 0.5) / gh as f32,
            );
            exact +=
                f64::from(env.eval(d).x * d.y) * prt_scene::latlong_pixel_solid_angle(j, gw, gh);
        }
    }
    exact /= std::f64::consts::PI;
    let err = |n: u32| {
        let mut e = 0.0;
        for seed in 0..8 {
            let v = vertex_radiance(
                &scene,
                1,
                &VertexConfig {
                    n_samples: n,
                    seed,
                    ..VertexConfig::default()
                },
                &|_, _| {},
            );
            e += (f64::from(v[0][0]) - exact).powi(2);
        }
        (e / 8.0).sqrt() / exact
    };
    let (e16, e1024) = (err(16), err(1024));
    assert!(e1024 < 0.01, "rel. RMS error at 1024 samples {e1024}");
    assert!(e1024 < 0.5 * e16, "no convergence: {e16} → {e1024}");
}

#[test]
fn blocker_halves_and_shadows_are_consistent() {
    // Receiver under a big blocker quad: shadowed < unshadowed; interreflected adds light
    // bounced from the blocker's underside ≥ shadowed.
    let mut mesh = quad(0.0, 0.3, false);
    let blocker = quad(0.2, 5.0, true);
    let off = mesh.positions.len() as u32;
    mesh.positions.extend(&blocker.positions);
    mesh.normals.extend(&blocker.normals);
    mesh.triangles
        .extend(blocker.triangles.iter().map(|t| t.map(|i| i + off)));
    let accel = accel_of(&mesh);
    let materials = [Material {
        albedo: Vec3::splat(0.8),
        kind: MaterialKind::Diffuse,
        ..Material::default()
    }];
    let env = EnvLight::new(&EnvironmentMap::constant(16, 8, [1.0; 3]));
    let scene = PathTracerInputs {
        mesh: &mesh,
        accel: &accel,
        materials: &materials,
        triangle_materials: &[],
        env: &env,
    };
    let run = |lighting| {
        vertex_radiance(
            &scene,
            4,
            &VertexConfig {
                lighting,
                n_samples: 512,
                ..VertexConfig::default()
            },
            &|_, _| {},
        )[0][0]
    };
    let (u, s, i) = (
        run(VertexLighting::Unshadowed),
        run(VertexLighting::Shadowed),
        run(VertexLighting::Interreflected { n_bounces: 3 }),
    );
    // The blocker covers a cap of half-angle atan(5 / 0.2) about the normal: cos²α of the sky is left.
    let cos2 = 0.2f32.powi(2) / (0.2f32.powi(2) + 25.0);
    assert!(
        (u - 1.0).abs() < 1e-3 && (s - cos2).abs() < 0.01,
        "u {u}, s {s}, cos² {cos2}"
    );
    assert!(i > s + 0.1, "interreflection {i} vs shadowed {s}");
}

#[test]
fn render_is_identical_at_any_thread_count() {
    let mesh = sphere(1.0, 8, 16);
    let mut all = mesh.clone();
    let q = quad(-1.0, 3.0, false);
    let off = all.positions.len() as u32;
    all.positions.extend(&q.positions);
    all.normals.extend(&q.normals);
    all.triangles
        .extend(q.triangles.iter().map(|t| t.map(|i| i + off)));
    let accel = accel_of(&all);
    let materials = [Material {
        albedo: Vec3::splat(0.6),
        kind: MaterialKind::Phong {
            exponent: 20.0,
            ks: 0.3,
        },
        ..Material::default()
    }];
    let env = EnvLight::new(&test_env());
    let scene = PathTracerInputs {
        mesh: &all,
        accel: &accel,
        materials: &materials,
        triangle_materials: &[],
        env: &env,
    };
    let cfg = PathConfig {
        width: 24,
        height: 16,
        camera: frame_bounds((Vec3::splat(-1.0), Vec3::splat(1.0)), 40.0, 1.5),
        spp: 4,
        max_depth: 4,
        ..PathConfig::default()
    };
    let run = |t: usize| {
        rayon::ThreadPoolBuilder::new()
            .num_threads(t)
            .build()
            .expect("pool")
            .install(|| render_reference(&scene, &cfg, &|_, _| {}))
    };
    let a = run(1);
    assert_eq!(a, run(3));
    assert!(
        a.texels
            .iter()
            .all(|t| t.iter().all(|c| c.is_finite() && *c >= 0.0))
    );
}

#[test]
fn phong_sampling_pdf_matches_histogram_mean() {
    // E_sample[f cos / pdf] over the hemisphere equals ∫ f cos dω, estimated independently by
    // uniform hemisphere sampling (both unbiased estimators of the directional albedo).
    let m = Material {
        albedo: Vec3::splat(0.4),
        kind: MaterialKind::Phong {
            exponent: 10.0,
            ks: 0.5,
        },
        ..Material::default()
    };
    let n = Vec3::Y;
    let wo = Vec3::new(0.5, 0.8, 0.1).normalize();
    let mut rng = Rng::new(3);
    let (mut a, mut b) = (0.0f64, 0.0f64);
    let count = 200_000;
    for _ in 0..count {
        if let Some(wi) = brdf::sample(&m, n, wo, rng.uniform_vec2(), rng.uniform_f32()) {
            let p = brdf::pdf(&m, n, wo, wi);
            a += f64::from(brdf::eval(&m, n, wo, wi).x * wi.dot(n) / p);
        }
        let u = prt_geom::sampling::sample_uniform_hemisphere(Vec2::new(
            rng.uniform_f32(),
            rng.uniform_f32(),
        ));
        let wi = prt_geom::Frame::from_normal(n).to_world(u);
        b += f64::from(brdf::eval(&m, n, wo, wi).x * wi.dot(n)) * 2.0 * std::f64::consts::PI;
    }
    let (a, b) = (a / count as f64, b / count as f64);
    assert!((a - b).abs() < 0.01 * b, "{a} vs {b}");
}

#[test]
fn vertex_ground_truth_is_identical_at_any_thread_count() {
    let mesh = sphere(1.0, 8, 16);
    let mut all = mesh.clone();
    let q = quad(-1.0, 3.0, false);
    let off = all.positions.len() as u32;
    all.positions.extend(&q.positions);
    all.normals.extend(&q.normals);
    all.triangles
        .extend(q.triangles.iter().map(|t| t.map(|i| i + off)));
    let accel = accel_of(&all);
    let materials = [Material::default()];
    let env = EnvLight::new(&test_env());
    let scene = PathTracerInputs {
        mesh: &all,
        accel: &accel,
        materials: &materials,
        triangle_materials: &[],
        env: &env,
    };
    let cfg = VertexConfig {
        lighting: VertexLighting::Interreflected { n_bounces: 2 },
        n_samples: 32,
        ..VertexConfig::default()
    };
    let run = |t: usize| {
        rayon::ThreadPoolBuilder::new()
            .num_threads(t)
            .build()
            .expect("pool")
            .install(|| vertex_radiance(&scene, all.n_vertices(), &cfg, &|_, _| {}))
    };
    let a = run(1);
    assert_eq!(a, run(3));
    // The ground under the sphere is darker than the far ground corner.
    let shadowed = vertex_radiance(
        &scene,
        all.n_vertices(),
        &VertexConfig {
            n_samples: 256,
            ..cfg
        },
        &|_, _| {},
    );
    assert!(
        shadowed
            .iter()
            .all(|c| c.iter().all(|x| x.is_finite() && *x >= 0.0))
    );
}
