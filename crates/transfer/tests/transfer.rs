//! Analytic and consistency tests of the classic PRT bakes.

use glam::{Mat3, Vec3};
use prt_accel::{Backend, Bvh, Geometry};
use prt_scene::{EnvironmentMap, TriangleMesh};
use prt_transfer::*;

/// Hammersley + random shift with 1024 samples: the QMC error of an SH coefficient of a
/// smooth hemispherical integrand stays below ~5e-3; 1e-2 leaves margin.
const TOL_QMC_1024: f32 = 1e-2;
/// f32 accumulation of ≤ 40 bounces of weights that sum to one.
const TOL_FURNACE: f32 = 1e-4;

/// A UV sphere of radius `r` (rings × segments), normals radial; `inward` flips the normals and
/// the winding so the inside is the front.
fn uv_sphere(
    r: f32,
    rings: u32,
    segments: u32,
    inward: bool,
    lower_half_only: bool,
) -> TriangleMesh {
    let mut positions = Vec::new();
    for i in 0..=rings {
        let theta = std::f32::consts::PI * i as f32 / rings as f32;
        for j in 0..segments {
            let phi = 2.0 * std::f32::consts::PI * j as f32 / segments as f32;
            positions.push(
                Vec3::new(
                    theta.sin() * phi.cos(),
                    theta.cos(),
                    theta.sin() * phi.sin(),
                ) * r,
            );
        }
    }
    let idx = |i: u32, j: u32| i * segments + (j % segments);
    let mut triangles = Vec::new();
    let first = if lower_half_only { rings / 2 } else { 0 };
    for i in first..rings {
        for j in 0..segments {
            let (a, b, c, d) = (idx(i, j), idx(i + 1, j), idx(i, j + 1), idx(i + 1, j + 1));
            // Outward-facing winding for this parametrisation: (a, c, b) and (c, d, b).
            let (t0, t1) = ([a, c, b], [c, d, b]);
            if inward {
                triangles.push([t0[0], t0[2], t0[1]]);
                triangles.push([t1[0], t1[2], t1[1]]);
            } else {
                triangles.push(t0);
                triangles.push(t1);
            }
        }
    }
    let sign = if inward { -1.0 } else { 1.0 };
    let normals = positions.iter().map(|p| p.normalize() * sign).collect();
    TriangleMesh {
        positions,
        normals,
        uvs: None,
        tangents: None,
        triangles,
    }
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

/// [`bake_transfer`] without progress.
fn bake(mesh: &TriangleMesh, accel: &prt_accel::Bvh, config: &TransferConfig) -> TransferBake {
    bake_transfer(mesh, accel, config, &|_, _| {})
}

fn config(kind: TransferKind, n_bands: usize, n_samples: u32) -> TransferConfig {
    TransferConfig {
        n_bands,
        kind,
        n_samples,
        ..TransferConfig::default()
    }
}

#[test]
fn shadowed_transfer_of_convex_sphere_equals_unshadowed_zh() {
    let mesh = uv_sphere(1.0, 12, 24, false, false);
    let accel = accel_of(&mesh);
    for distribution in [
        SampleDistribution::Cosine,
        SampleDistribution::UniformSphere,
    ] {
        let cfg = TransferConfig {
            distribution,
            ..config(TransferKind::Shadowed, 4, 1024)
        };
        let shadowed = bake(&mesh, &accel, &cfg);
        let exact = bake(&mesh, &accel, &config(TransferKind::Unshadowed, 4, 1));
        let tol = if distribution == SampleDistribution::Cosine {
            TOL_QMC_1024
        } else {
            3.0 * TOL_QMC_1024
        };
        for v in 0..mesh.n_vertices() {
            for (a, b) in shadowed.vector(v).iter().zip(exact.vector(v)) {
                assert!(
                    (a - b).abs() < tol,
                    "{distribution:?} vertex {v}: {a} vs {b}"
                );
            }
        }
    }
}

#[test]
fn unshadowed_transfer_integrates_constant_light_to_one() {
    // T·L for L ≡ 1 is E/π = 1 for any normal: T_0 · √(4π) = 1.
    let mut t = vec![0.0; 16];
    for n in [Vec3::X, Vec3::Y, Vec3::new(0.3, -0.5, 0.8).normalize()] {
        unshadowed_transfer(4, n, &mut t);
        assert!((t[0] * prt_sh::SQRT_4PI as f32 - 1.0).abs() < 1e-5);
        // Band 1 is √(3/4π)(y,z,x) · (2/3)·... : the linear part points along n.
        let lin = Vec3::new(t[3], t[1], t[2]).normalize();
        assert!(lin.dot(n) > 0.9999, "{lin} vs {n}");
    }
}

/// A disk of radius `r` at height `h` above the origin, fan of `n` triangles, facing down.
fn disk(h: f32, r: f32, n: u32) -> TriangleMesh {
    let mut positions = vec![Vec3::new(0.0, h, 0.0)];
    for k in 0..n {
        let a = 2.0 * std::f32::consts::PI * k as f32 / n as f32;
        positions.push(Vec3::new(r * a.cos(), h, r * a.sin()));
    }
    let triangles = (0..n).map(|k| [0, 1 + k, 1 + (k + 1) % n]).collect();
    let normals = vec![-Vec3::Y; positions.len()];
    TriangleMesh {
        positions,
        normals,
        uvs: None,
        tangents: None,
        triangles,
    }
}

#[test]
fn vertex_under_disk_blocker_loses_cos_squared_of_irradiance() {
    // A receiver vertex at the origin facing +Y under a disk of angular radius α keeps
    // the fraction cos²α of its unshadowed DC transfer (the cosine-weighted solid angle of
    // the cap is π sin²α).
    let (h, r) = (1.0f32, 1.0f32);
    let receiver = TriangleMesh {
        positions: vec![
            Vec3::ZERO,
            Vec3::new(1e-3, 0.0, 0.0),
            Vec3::new(0.0, 0.0, 1e-3),
        ],
        normals: vec![Vec3::Y; 3],
        uvs: None,
        tangents: None,
        triangles: vec![],
    };
    let mesh = TriangleMesh::concat([&receiver, &disk(h, r, 256)]);
    let accel = accel_of(&mesh);
    let bake = bake(&mesh, &accel, &config(TransferKind::Shadowed, 3, 4096));
    let sin2 = r * r / (r * r + h * h);
    let y0 = 0.5 / std::f32::consts::PI.sqrt();
    let expected = y0 * (1.0 - sin2);
    let got = bake.vector(0)[0];
    assert!(
        (got - expected).abs() < 5e-3,
        "DC {got}, expected {expected}"
    );
    assert!(got < 0.6 * y0, "blocked vertex must lose transfer");
}

#[test]
fn interreflection_inside_closed_sphere_is_geometric_series() {
    // Furnace: walls of albedo a emitting 1 (direct = unshadowed transfer under L ≡ 1) inside a
    // closed sphere; k bounces give Σ_{i≤k} aⁱ → 1/(1−a).
    let mesh = uv_sphere(1.0, 16, 32, true, false);
    let accel = accel_of(&mesh);
    let a = 0.6f32;
    let direct = bake(
        &mesh,
        &accel,
        &TransferConfig {
            albedo: a,
            ..config(TransferKind::Unshadowed, 3, 1)
        },
    );
    let light = EnvironmentMap::constant(64, 32, [1.0; 3]);
    let l_sh = prt_envmap::project_sh(&light, 3);
    for k in [1u32, 3, 30] {
        let cfg = TransferConfig {
            albedo: a,
            ..config(TransferKind::Shadowed, 3, 64)
        };
        let bake = interreflect(&mesh, &accel, &direct, &cfg, k);
        let expected: f32 = (0..=k).map(|i| a.powi(i as i32)).sum();
        let bad: Vec<(usize, f32)> = relight(&bake, &l_sh)
            .iter()
            .enumerate()
            .filter(|(_, c)| (c[0] - expected).abs() >= TOL_FURNACE * expected)
            .map(|(v, c)| (v, c[0]))
            .collect();
        assert!(
            bad.is_empty(),
            "k={k}, expected {expected}: {} bad of {}: {:?}",
            bad.len(),
            mesh.n_vertices(),
            &bad[..bad.len().min(20)]
        );
    }
    assert!((((0..=30).map(|i| a.powi(i)).sum::<f32>()) - 1.0 / (1.0 - a)).abs() < 1e-5);
}

#[test]
fn white_furnace_bowl_converges_to_environment() {
    // Albedo 1 under L ≡ 1: every bounce adds what the previous left, and the fixed point is
    // exactly 1 for every vertex whatever the samples (white furnace).
    let mesh = uv_sphere(1.0, 16, 32, true, true);
    let accel = accel_of(&mesh);
    let light = prt_envmap::project_sh(&EnvironmentMap::constant(64, 32, [1.0; 3]), 2);
    let shadowed = bake(
        &mesh,
        &accel,
        &TransferConfig {
            albedo: 1.0,
            ..config(TransferKind::Shadowed, 2, 64)
        },
    );
    let inter = bake(
        &mesh,
        &accel,
        &TransferConfig {
            albedo: 1.0,
            ..config(TransferKind::Interreflected { n_bounces: 60 }, 2, 64)
        },
    );
    let s = relight(&shadowed, &light);
    let r = relight(&inter, &light);
    let bottom = mesh
        .positions
        .iter()
        .enumerate()
        .min_by(|a, b| a.1.y.total_cmp(&b.1.y))
        .map(|x| x.0)
        .unwrap_or(0);
    assert!(
        s[bottom][0] < 0.6,
        "the bowl's bottom sees little sky: {}",
        s[bottom][0]
    );
    for (v, c) in r.iter().enumerate() {
        assert!(
            (c[0] - 1.0).abs() < 2e-3,
            "vertex {v}: {} (shadowed {})",
            c[0],
            s[v][0]
        );
    }
}

#[test]
fn rotated_light_equals_relighting_with_rotated_environment() {
    let mesh = uv_sphere(1.0, 8, 16, false, false);
    let accel = accel_of(&mesh);
    let bake = bake(&mesh, &accel, &config(TransferKind::Unshadowed, 5, 1));
    let env = prt_envmap::latlong_from_fn(256, 128, 2, |d| {
        let a = d.dot(Vec3::new(0.3, 0.8, 0.5).normalize()).max(0.0);
        [0.2 + a * a, 0.1 + a, 0.3 + d.x.max(0.0)]
    });
    let rot = Mat3::from_axis_angle(Vec3::new(0.2, 1.0, -0.4).normalize(), 1.1);
    let light = prt_envmap::project_sh(&env, 5);
    let a = shade_vertices_rotated(&bake, &light, rot);
    let b = shade_vertices(
        &bake,
        &prt_envmap::project_sh(&prt_envmap::rotate(&env, rot, 2), 5),
    );
    // Bilinear resampling of a 256×128 map blurs by about a texel: ~1e-3 of the signal.
    for (x, y) in a.iter().zip(&b) {
        for c in 0..3 {
            assert!(
                (x[c] - y[c]).abs() < 5e-3 * (1.0 + y[c].abs()),
                "{x:?} vs {y:?}"
            );
        }
    }
}

#[test]
fn bake_is_identical_at_any_thread_count() {
    let mesh = TriangleMesh::concat([
        &uv_sphere(0.5, 8, 16, false, false),
        &prt_scene::ground_grid_under((Vec3::splat(-0.5), Vec3::splat(0.5)), 8),
    ]);
    let accel = accel_of(&mesh);
    let cfg = config(TransferKind::Interreflected { n_bounces: 2 }, 4, 64);
    let run = |threads: usize| {
        rayon::ThreadPoolBuilder::new()
            .num_threads(threads)
            .build()
            .expect("pool")
            .install(|| bake(&mesh, &accel, &cfg))
    };
    let one = run(1);
    assert_eq!(one, run(3));
    // The sphere on the ground is darker at its bottom than unshadowed.
    let un = bake(&mesh, &accel, &config(TransferKind::Unshadowed, 4, 1));
    let sh = bake(&mesh, &accel, &config(TransferKind::Shadowed, 4, 64));
    let ground_centre = mesh.n_vertices() - 81 + 40;
    assert!(sh.vector(ground_centre)[0] < 0.8 * un.vector(ground_centre)[0]);
}

#[test]
fn progress_reaches_total() {
    let mesh = uv_sphere(1.0, 6, 12, false, false);
    let accel = accel_of(&mesh);
    let last = std::sync::Mutex::new((0usize, 0usize));
    let cb = |d: usize, t: usize| {
        let mut l = last.lock().expect("lock");
        if d > l.0 {
            *l = (d, t);
        }
    };
    bake_transfer(
        &mesh,
        &accel,
        &config(TransferKind::Interreflected { n_bounces: 2 }, 2, 16),
        &cb,
    );
    let (d, t) = *last.lock().expect("lock");
    assert_eq!((d, t), (3 * mesh.n_vertices(), 3 * mesh.n_vertices()));
}

#[test]
fn shards_concatenate_to_the_whole_bake() {
    let mesh = TriangleMesh::concat([
        &uv_sphere(0.5, 8, 16, false, false),
        &prt_scene::ground_grid_under((Vec3::splat(-0.5), Vec3::splat(0.5)), 8),
    ]);
    let accel = accel_of(&mesh);
    for kind in [TransferKind::Unshadowed, TransferKind::Shadowed] {
        let whole = bake(&mesh, &accel, &config(kind, 3, 32));
        for count in [2u32, 3, 5] {
            let mut joined = Vec::new();
            for index in 0..count {
                let cfg = TransferConfig {
                    shard: Shard::new(index, count).unwrap(),
                    ..config(kind, 3, 32)
                };
                let part = bake(&mesh, &accel, &cfg);
                assert_eq!(part.first_vertex, cfg.shard.range(mesh.n_vertices()).start);
                joined.extend(part.vectors);
            }
            assert_eq!(joined, whole.vectors, "{count} shards of {}", kind.name());
        }
    }
}

#[test]
fn shadowed_bake_from_any_occluder_matches_the_bvh() {
    let mesh = TriangleMesh::concat([
        &uv_sphere(0.5, 6, 12, false, false),
        &prt_scene::ground_grid_under((Vec3::splat(-0.5), Vec3::splat(0.5)), 4),
    ]);
    let accel = accel_of(&mesh);
    let brute = prt_accel::reference::BruteForce {
        geometry: Geometry {
            positions: &mesh.positions,
            triangles: &mesh.triangles,
            spheres: &[],
        },
    };
    let cfg = config(TransferKind::Shadowed, 3, 32);
    let a = bake(&mesh, &accel, &cfg);
    let b = bake_shadowed(&mesh, &brute, &cfg, &|_, _| {});
    let diff = a
        .vectors
        .iter()
        .zip(&b.vectors)
        .filter(|(x, y)| x != y)
        .count();
    // Both backends must give the same visibility bits (ARCHITECTURE-PLAN); allow a handful
    // of grazing rays that f32 rounding decides differently.
    assert!(
        diff * 100 <= a.vectors.len(),
        "{diff} of {} differ",
        a.vectors.len()
    );
}
