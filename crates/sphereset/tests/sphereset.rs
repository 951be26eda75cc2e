//! Sphere-set fitting, the error metric and the sphere tree, on analytic solids and real meshes.

use std::path::PathBuf;

use glam::Vec3;
use prt_scene::TriangleMesh;
use prt_sphereset::solid::{Solid, mesh_bounds, mesh_volume};
use prt_sphereset::{
    EvalConfig, OctreeConfig, Sphere, SphereSet, SphereTree, VariationalConfig, evaluate,
    fit_octree, fit_variational, subtended_angle,
};

/// A unit icosphere with `levels` subdivisions, scaled and moved.
fn icosphere(levels: u32, center: Vec3, radius: f32) -> TriangleMesh {
    let t = (1.0 + 5f32.sqrt()) / 2.0;
    let mut pos: Vec<Vec3> = [
        [-1.0, t, 0.0],
        [1.0, t, 0.0],
        [-1.0, -t, 0.0],
        [1.0, -t, 0.0],
        [0.0, -1.0, t],
        [0.0, 1.0, t],
        [0.0, -1.0, -t],
        [0.0, 1.0, -t],
        [t, 0.0, -1.0],
        [t, 0.0, 1.0],
        [-t, 0.0, -1.0],
        [-t, 0.0, 1.0],
    ]
    .iter()
    .map(|p| Vec3::from_array(*p).normalize())
    .collect();
    let mut tris: Vec<[u32; 3]> = vec![
        [0, 11, 5],
        [0, 5, 1],
        [0, 1, 7],
        [0, 7, 10],
        [0, 10, 11],
        [1, 5, 9],
        [5, 11, 4],
        [11, 10, 2],
        [10, 7, 6],
        [7, 1, 8],
        [3, 9, 4],
        [3, 4, 2],
        [3, 2, 6],
        [3, 6, 8],
        [3, 8, 9],
        [4, 9, 5],
        [2, 4, 11],
        [6, 2, 10],
        [8, 6, 7],
        [9, 8, 1],
    ];
    for _ in 0..levels {
        let mut mid = std::collections::HashMap::new();
        let mut next = Vec::new();
        let mut midpoint = |a: u32, b: u32, pos: &mut Vec<Vec3>| {
            *mid.entry((a.min(b), a.max(b))).or_insert_with(|| {
                pos.push(((pos[a as usize] + pos[b as usize]) * 0.5).normalize());
                pos.len() as u32 - 1
            })
        };
        for [a, b, c] in tris {
            let ab = midpoint(a, b, &mut pos);
            let bc = midpoint(b, c, &mut pos);
            let ca = midpoint(c, a, &mut pos);
            next.extend([[a, ab, ca], [b, bc, ab], [c, ca, bc], [ab, bc, ca]]);
        }
        tris = next;
    }
    let pos = pos.into_iter().map(|p| center + p * radius).collect();
    TriangleMesh::from_positions_and_triangles(pos, tris)
}

/// An axis-aligned box `[lo, hi]` as 12 outward-facing triangles.
fn box_mesh(lo: Vec3, hi: Vec3) -> TriangleMesh {
    let p: Vec<Vec3> = (0..8)
        .map(|i| {
            Vec3::new(
                if i & 1 == 0 { lo.x } else { hi.x },
                if i & 2 == 0 { lo.y } else { hi.y },
                if i & 4 == 0 { lo.z } else { hi.z },
            )
        })
        .collect();
    let quads = [
        [0, 2, 3, 1],
        [4, 5, 7, 6],
        [0, 1, 5, 4],
        [2, 6, 7, 3],
        [0, 4, 6, 2],
        [1, 3, 7, 5],
    ];
    let tris = quads
        .iter()
        .flat_map(|q| [[q[0], q[1], q[2]], [q[0], q[2], q[3]]])
        .collect();
    TriangleMesh::from_positions_and_triangles(p, tris)
}

fn repo_root() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../..")
}

fn asset_mesh(name: &str) -> TriangleMesh {
    prt_io::load_mesh(repo_root().join("assets/meshes").join(name)).expect("asset mesh loads")
}

fn shared_mesh(name: &str) -> Option<TriangleMesh> {
    let root = std::env::var_os("PRT_SHARED_DATA")
        .map(PathBuf::from)
        .unwrap_or_else(|| repo_root().join("../shared/data"));
    let path = root.join("meshes").join(name);
    if !path.exists() {
        println!(
            "skipped: {} not found (set PRT_SHARED_DATA)",
            path.display()
        );
        return None;
    }
    Some(prt_io::load_mesh(&path).expect("shared mesh loads"))
}

fn quick_config(n: usize) -> VariationalConfig {
    VariationalConfig {
        n_spheres: n,
        iterations: 12,
        n_surface_samples: 3000,
        grid_resolution: 40,
        cover_resolution: 64,
        ..VariationalConfig::default()
    }
}

/// A 4-subdivision icosphere (5,120 faces) is inscribed in its sphere: its volume is about
/// 0.2 % below 4/3 π r³, and the 160-cell midpoint rule adds about 0.5 % noise.
const TOL_SPHERE_E: f64 = 0.02;
/// Centre and radius of the one-sphere fit, relative to the radius: one 40-cell fitting grid
/// cell is 5 % of the diameter, Nelder–Mead lands well inside that.
const TOL_SPHERE_FIT: f32 = 0.02;

#[test]
fn voxel_volume_matches_mesh_volume() {
    let mesh = icosphere(4, Vec3::new(0.1, 0.2, -0.3), 0.8);
    let (lo, hi) = mesh_bounds(&mesh).unwrap();
    let solid = Solid::new(&mesh, lo, hi, 96);
    let v_grid = solid.n_inside() as f64 * solid.grid.cell_volume();
    let v_mesh = mesh_volume(&mesh);
    // Midpoint rule at 96 cells across: the boundary shell is ~3 % of the cells and errs both ways.
    assert!((v_grid / v_mesh - 1.0).abs() < 0.01, "{v_grid} vs {v_mesh}");
    let exact = 4.0 / 3.0 * std::f64::consts::PI * 0.8f64.powi(3);
    assert!((v_mesh / exact - 1.0).abs() < 0.005);
    // The smoothed volume of a concentric sphere equal to the object is the object volume.
    let v = solid.volume_in_sphere(Vec3::new(0.1, 0.2, -0.3), 0.8);
    assert!((v / v_mesh - 1.0).abs() < 0.02, "{v} vs {v_mesh}");
}

#[test]
fn one_sphere_fits_a_sphere_mesh() {
    let center = Vec3::new(0.3, -0.2, 0.5);
    let mesh = icosphere(4, center, 1.0);
    let set = fit_variational(&mesh, &quick_config(1), &|_, _| {}).unwrap();
    assert_eq!(set.len(), 1);
    let s = set.spheres[0];
    assert!((s.center - center).length() < TOL_SPHERE_FIT, "{s:?}");
    assert!((s.radius - 1.0).abs() < TOL_SPHERE_FIT, "{s:?}");
    let q = evaluate(&mesh, &set, &EvalConfig::default());
    assert!(q.error_union < TOL_SPHERE_E, "{q:?}");
    assert_eq!(q.surface_coverage, 1.0);
    assert_eq!(q.interior_coverage, 1.0);
}

#[test]
fn box_is_covered_by_n_spheres() {
    let mesh = box_mesh(Vec3::new(-1.0, -0.5, -0.25), Vec3::new(1.0, 0.5, 0.25));
    for n in [1, 4, 9] {
        let set = fit_variational(&mesh, &quick_config(n), &|_, _| {}).unwrap();
        assert_eq!(set.len(), n);
        let q = evaluate(&mesh, &set, &EvalConfig::default());
        assert_eq!(q.surface_coverage, 1.0, "n = {n}: {q:?}");
        assert_eq!(q.interior_coverage, 1.0, "n = {n}: {q:?}");
        for p in &mesh.positions {
            assert!(set.contains(*p), "corner {p} uncovered with n = {n}");
        }
        let oct = fit_octree(
            &mesh,
            &OctreeConfig {
                n_spheres: n,
                ..Default::default()
            },
        )
        .unwrap();
        assert!(oct.len() <= n && !oct.is_empty());
        let qo = evaluate(&mesh, &oct, &EvalConfig::default());
        assert_eq!(qo.surface_coverage, 1.0, "octree n = {n}: {qo:?}");
    }
}

#[test]
fn more_spheres_fit_tighter() {
    let mesh = box_mesh(Vec3::new(-1.0, -0.5, -0.25), Vec3::new(1.0, 0.5, 0.25));
    let e = |n| {
        let set = fit_variational(&mesh, &quick_config(n), &|_, _| {}).unwrap();
        evaluate(&mesh, &set, &EvalConfig::default()).error_union
    };
    let (e1, e8) = (e(1), e(8));
    assert!(e8 < 0.6 * e1, "E(1) = {e1}, E(8) = {e8}");
}

fn compare_methods(mesh: &TriangleMesh, n: usize, name: &str) {
    let var = fit_variational(mesh, &quick_config(n), &|_, _| {}).unwrap();
    let oct = fit_octree(
        mesh,
        &OctreeConfig {
            n_spheres: n,
            ..Default::default()
        },
    )
    .unwrap();
    let qv = evaluate(mesh, &var, &EvalConfig::default());
    let qo = evaluate(mesh, &oct, &EvalConfig::default());
    println!(
        "{name}, N = {n}: variational E = {:.3} (summed {:.3}, {} spheres, coverage {}/{}), \
         octree E = {:.3} ({} spheres, coverage {})",
        qv.error_union,
        qv.error_summed,
        var.len(),
        qv.surface_coverage,
        qv.interior_coverage,
        qo.error_union,
        oct.len(),
        qo.surface_coverage
    );
    assert!(qv.error_union < qo.error_union, "{name}: {qv:?} vs {qo:?}");
    assert_eq!(var.len(), n, "{name}: exactly N spheres");
    assert!(qv.error_summed >= qv.error_union - 1e-9);
    assert_eq!(qv.surface_coverage, 1.0, "{name}: {qv:?}");
    assert!(qv.interior_coverage > 0.9999, "{name}: {qv:?}");
}

#[test]
fn variational_beats_octree_on_bunny_asset() {
    compare_methods(&asset_mesh("bunny_1839v.obj"), 32, "bunny_1839v");
}

#[test]
fn variational_beats_octree_on_elephant_asset() {
    compare_methods(&asset_mesh("elephant.off"), 32, "elephant");
}

/// E of the quick fits before collapsed spheres were re-seeded (they returned fewer spheres:
/// bunny 56 of 63, elephant 62 of 63), measured at commit c80f4d4 with the same settings; the
/// re-seeded sets must not be worse. The slack covers the printed rounding of those figures.
const E_BEFORE_RESEED: [(&str, usize, f64); 4] = [
    ("bunny_1839v.obj", 32, 0.315),
    ("bunny_1839v.obj", 63, 0.2492),
    ("elephant.off", 32, 0.985),
    ("elephant.off", 63, 0.6791),
];

#[test]
fn variational_returns_exactly_n_spheres_no_worse_than_before() {
    for (name, n, e_before) in E_BEFORE_RESEED {
        let mesh = asset_mesh(name);
        let set = fit_variational(&mesh, &quick_config(n), &|_, _| {}).unwrap();
        let q = evaluate(&mesh, &set, &EvalConfig::default());
        println!(
            "{name}, N = {n}: {} spheres, E = {:.4} (before {e_before})",
            set.len(),
            q.error_union
        );
        assert_eq!(set.len(), n, "{name}");
        assert!(set.spheres.iter().all(|s| s.radius > 0.0), "{name}");
        assert!(q.error_union <= e_before + 5e-4, "{name}, N = {n}: {q:?}");
        assert_eq!(q.surface_coverage, 1.0, "{name}: {q:?}");
        assert!(q.interior_coverage > 0.9999, "{name}: {q:?}");
    }
}

#[test]
fn variational_beats_octree_on_shared_armadillo() {
    if std::env::var_os("PRT_SLOW_TESTS").is_none() {
        println!("skipped: set PRT_SLOW_TESTS=1 for the 52k-face armadillo");
        return;
    }
    if let Some(mesh) = shared_mesh("armadillo.off") {
        compare_methods(&mesh, 48, "armadillo");
    }
}

#[test]
fn fit_is_deterministic_at_any_thread_count() {
    let mesh = asset_mesh("bunny_1839v.obj");
    let cfg = VariationalConfig {
        iterations: 4,
        ..quick_config(12)
    };
    let run = |threads| {
        rayon::ThreadPoolBuilder::new()
            .num_threads(threads)
            .build()
            .unwrap()
            .install(|| fit_variational(&mesh, &cfg, &|_, _| {}).unwrap())
    };
    let a = run(1);
    assert_eq!(a, run(3));
    let other = fit_variational(
        &mesh,
        &VariationalConfig {
            seed: 7,
            ..cfg.clone()
        },
        &|_, _| {},
    );
    assert_ne!(a, other.unwrap(), "the seed should matter");
    let oct = |threads| {
        rayon::ThreadPoolBuilder::new()
            .num_threads(threads)
            .build()
            .unwrap()
            .install(|| fit_octree(&mesh, &OctreeConfig::default()).unwrap())
    };
    assert_eq!(oct(1), oct(3));
}

#[test]
fn progress_reports_every_iteration() {
    let mesh = box_mesh(Vec3::ZERO, Vec3::ONE);
    let calls = std::cell::RefCell::new(Vec::new());
    let cfg = VariationalConfig {
        iterations: 3,
        ..quick_config(3)
    };
    fit_variational(&mesh, &cfg, &|d, t| calls.borrow_mut().push((d, t))).unwrap();
    let calls = calls.into_inner();
    assert_eq!(calls.last(), Some(&(3, 3)));
    assert!(calls.windows(2).all(|w| w[0].0 < w[1].0));
}

#[test]
fn bad_inputs_are_refused() {
    let mesh = box_mesh(Vec3::ZERO, Vec3::ONE);
    assert!(fit_variational(&mesh, &quick_config(0), &|_, _| {}).is_err());
    assert!(fit_variational(&TriangleMesh::default(), &quick_config(3), &|_, _| {}).is_err());
    assert!(fit_octree(&TriangleMesh::default(), &OctreeConfig::default()).is_err());
    // A single triangle encloses nothing.
    let flat = TriangleMesh::from_positions_and_triangles(
        vec![Vec3::ZERO, Vec3::X, Vec3::Y],
        vec![[0, 1, 2]],
    );
    assert!(fit_variational(&flat, &quick_config(3), &|_, _| {}).is_err());
}

fn random_set(n: usize, seed: u64) -> SphereSet {
    let mut rng = prt_geom::Rng::new(seed);
    let mut u = || rng.uniform_f32();
    SphereSet {
        spheres: (0..n)
            .map(|_| Sphere::new(Vec3::new(u(), u(), u()) * 4.0 - 2.0, 0.05 + 0.3 * u()))
            .collect(),
    }
}

#[test]
fn tree_nodes_bound_their_leaves() {
    for n in [1, 2, 5, 17, 63, 100] {
        let set = random_set(n, n as u64);
        let tree = SphereTree::build(&set);
        let mut leaves = tree.leaves_under(0);
        leaves.sort_unstable();
        assert_eq!(leaves, (0..n as u32).collect::<Vec<_>>());
        for (i, node) in tree.nodes.iter().enumerate() {
            assert!(node.n_children as usize <= prt_sphereset::ARITY);
            for l in tree.leaves_under(i as u32) {
                let s = set.spheres[l as usize];
                assert!(
                    (s.center - node.sphere.center).length() + s.radius <= node.sphere.radius,
                    "node {i} does not contain leaf {l}"
                );
            }
        }
    }
}

#[test]
fn tree_bounds_are_tight() {
    // Two equal spheres: the minimal bound is exact.
    let set = SphereSet {
        spheres: vec![
            Sphere::new(Vec3::new(-1.0, 0.0, 0.0), 0.5),
            Sphere::new(Vec3::X, 0.5),
        ],
    };
    let root = SphereTree::build(&set).nodes[0].sphere;
    assert!(
        root.center.length() < 1e-5 && (root.radius - 1.5).abs() < 1e-5,
        "{root:?}"
    );
    // Random sets: the bound is not much above the largest pairwise requirement.
    let set = random_set(63, 3);
    let root = SphereTree::build(&set).nodes[0].sphere;
    let lower = set
        .spheres
        .iter()
        .flat_map(|a| {
            set.spheres
                .iter()
                .map(move |b| 0.5 * ((a.center - b.center).length() + a.radius + b.radius))
        })
        .fold(0.0f32, f32::max);
    // Jung's theorem: the minimal ball is at most √(3/8)·2 ≈ 1.22 × the half diameter; allow 2 % over it.
    assert!(root.radius <= 1.25 * lower, "{} vs {lower}", root.radius);
}

#[test]
fn tree_cut_extremes_and_conservativeness() {
    let set = random_set(63, 11);
    let tree = SphereTree::build(&set);
    let p = Vec3::new(6.0, 1.0, -2.0);
    let mut all = tree.cut(p, 1e-6);
    assert!(all.iter().all(|&n| tree.nodes[n as usize].is_leaf()));
    all.sort_unstable();
    let mut expect: Vec<u32> = (0..tree.nodes.len() as u32)
        .filter(|&n| tree.nodes[n as usize].is_leaf())
        .collect();
    expect.sort_unstable();
    assert_eq!(all, expect);
    assert_eq!(tree.cut(p, std::f32::consts::FRAC_PI_2), vec![0]);
    assert_eq!(tree.cut(Vec3::ZERO, 1.0), tree.cut(Vec3::ZERO, 1.0));
    // Cut at 80°/4 bands = 20°: every returned internal node subtends at most θ_max, and the
    // cut partitions the leaves.
    let theta = 20f32.to_radians();
    for q in [p, Vec3::new(0.0, 3.0, 0.0), Vec3::new(-2.5, -2.5, 2.5)] {
        for rho in [0.0, 0.3] {
            let cluster = Sphere::new(q, rho);
            let cut = tree.cut_cluster(&cluster, theta);
            let mut leaves: Vec<u32> = cut.iter().flat_map(|&n| tree.leaves_under(n)).collect();
            leaves.sort_unstable();
            assert_eq!(leaves, (0..63).collect::<Vec<_>>());
            for &n in &cut {
                let node = &tree.nodes[n as usize];
                if !node.is_leaf() {
                    assert!(subtended_angle(&node.sphere, q, rho) <= theta);
                }
            }
        }
    }
    assert!(
        SphereTree::build(&SphereSet::default())
            .cut(p, 0.1)
            .is_empty()
    );
}

#[test]
fn arrays_round_trip_and_bad_spheres_are_rejected() {
    let set = random_set(5, 1);
    assert_eq!(SphereSet::from_arrays(&set.to_arrays()).unwrap(), set);
    assert_eq!(
        SphereSet::from_arrays(&[[0.0, 1.0, 2.0, 0.5]])
            .unwrap()
            .spheres,
        vec![Sphere::new(Vec3::new(0.0, 1.0, 2.0), 0.5)]
    );
    assert!(SphereSet::from_arrays(&[[0.0, 1.0, 2.0, 0.0]]).is_err());
    assert!(SphereSet::from_arrays(&[[0.0, 1.0, 2.0, -1.0]]).is_err());
    assert!(SphereSet::from_arrays(&[[f32::NAN, 1.0, 2.0, 1.0]]).is_err());
}
