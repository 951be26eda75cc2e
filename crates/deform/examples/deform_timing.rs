//! Per-frame timings of the deformation paths (run with `--release`):
//! linear blend skinning of a 37k-vertex mesh (the Stanford bunny from `PRT_SHARED_DATA`,
//! default `<repo>/../shared/data`, or a procedural capsule of the same size when absent),
//! rigid transform of it, and mean value coordinate binding and evaluation of 100 points on
//! a 5k-vertex capsule and on the 37k-vertex mesh.
//!
//! `cargo run --release -p prt-deform --example deform_timing [-- --dump DIR]` (with `--dump`,
//! writes OBJ frames of the demo scenes for a visual check).

use std::path::PathBuf;
use std::time::Instant;

use glam::{Affine3A, Quat, Vec3};
use prt_deform::{
    BendConfig, DEMO_MESHES, MovingObjectsConfig, MvcStorage, PosedMesh, animated_joint_matrices,
    bending, bind_mvc, capsule_mesh, moving_objects, mvc_deform, skin_mesh_into, transform_mesh,
};
use prt_scene::Motion;
use prt_scene::TriangleMesh;

fn median_ms(mut f: impl FnMut(), n: usize) -> (f64, f64) {
    f(); // warm up
    let mut t: Vec<f64> = (0..n)
        .map(|_| {
            let s = Instant::now();
            f();
            s.elapsed().as_secs_f64() * 1e3
        })
        .collect();
    t.sort_by(f64::total_cmp);
    (t[n / 2], t.iter().sum::<f64>() / n as f64)
}

fn repo_root() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../..")
}

fn big_mesh() -> (String, TriangleMesh) {
    let shared = std::env::var_os("PRT_SHARED_DATA")
        .map(PathBuf::from)
        .unwrap_or_else(|| repo_root().join("../shared/data"));
    let path = shared.join("meshes/bunny00.off");
    match prt_io::load_mesh(&path) {
        Ok(m) => ("bunny00".into(), m),
        Err(e) => {
            println!(
                "skipped: {} ({e}); using a procedural capsule instead",
                path.display()
            );
            ("capsule37k".into(), capsule_mesh(0.25, 1.5, 128, 280, 8))
        }
    }
}

/// Points inside a capsule of radius 0.25 along y ∈ [0, 2]: a helix of radius 0.15.
fn capsule_points(n: usize) -> Vec<Vec3> {
    (0..n)
        .map(|i| {
            let f = i as f32 / n as f32;
            let a = 17.0 * f;
            Vec3::new(0.15 * a.cos(), 0.2 + 1.6 * f, 0.15 * a.sin())
        })
        .collect()
}

fn main() {
    let dump = std::env::args()
        .skip_while(|a| a != "--dump")
        .nth(1)
        .map(PathBuf::from);
    println!("rayon threads: {}", rayon::current_num_threads());

    // Skinning of the big mesh by a 3-bone chain.
    let (name, big) = big_mesh();
    let scene = bending(&name, &big, &BendConfig::default());
    let o = &scene.objects[0];
    let Motion::Skinned(rig) = &o.motion else {
        unreachable!()
    };
    let mut out = PosedMesh::default();
    let mut t = 0.0f32;
    let (med, mean) = median_ms(
        || {
            t += 1.0 / 60.0;
            let j = animated_joint_matrices(&rig.skeleton, rig.skin, rig.animation, t);
            skin_mesh_into(
                &o.mesh.positions,
                &o.mesh.normals,
                &rig.weights,
                &j,
                &mut out,
            );
        },
        100,
    );
    println!(
        "lbs {name} ({} vertices, 3 bones): median {med:.3} ms, mean {mean:.3} ms per frame",
        o.mesh.n_vertices()
    );
    let xf = Affine3A::from_rotation_translation(Quat::from_rotation_y(0.3), Vec3::X);
    let (med, _) = median_ms(
        || drop(transform_mesh(&xf, &o.mesh.positions, &o.mesh.normals)),
        100,
    );
    println!("rigid transform {name}: median {med:.3} ms per frame");

    // MVC on a 5k-vertex capsule and on the big mesh.
    let capsule = capsule_mesh(0.25, 1.5, 64, 60, 12);
    let pts = capsule_points(100);
    for (label, mesh, points) in [
        ("capsule", &capsule, pts.clone()),
        (
            name.as_str(),
            &o.mesh,
            o.mesh
                .positions
                .iter()
                .step_by(o.mesh.n_vertices() / 100)
                .take(100)
                .map(|&p| p * 0.98)
                .collect(),
        ),
    ] {
        for storage in [
            MvcStorage::Dense,
            MvcStorage::Sparse {
                rel_threshold: 1e-3,
            },
        ] {
            let s = Instant::now();
            let b = bind_mvc(&points, &mesh.positions, &mesh.triangles, storage);
            let bind_ms = s.elapsed().as_secs_f64() * 1e3;
            let moved: Vec<Vec3> = mesh
                .positions
                .iter()
                .map(|&p| p * 1.01 + Vec3::Y * 0.1)
                .collect();
            let mut res = vec![Vec3::ZERO; points.len()];
            let (med, _) = median_ms(|| b.eval_into(&moved, &mut res), 200);
            let rest_err = b
                .eval(&mesh.positions)
                .iter()
                .zip(&points)
                .map(|(a, b)| (*a - *b).length())
                .fold(0.0f32, f32::max);
            println!(
                "mvc {label} ({} vertices, {} triangles), {} points, {storage:?}: bind {bind_ms:.1} ms, \
                 {} weights, eval median {med:.4} ms per frame, rest error {rest_err:.2e}",
                mesh.n_vertices(),
                mesh.n_triangles(),
                points.len(),
                b.n_weights()
            );
        }
    }

    if let Some(dir) = dump {
        std::fs::create_dir_all(&dir).expect("create dump dir");
        let load = |p: &str| prt_io::load_mesh(repo_root().join(p)).expect("demo mesh");
        let meshes: Vec<(String, TriangleMesh)> = DEMO_MESHES
            .iter()
            .map(|p| (p.rsplit('/').next().unwrap().to_string(), load(p)))
            .collect();
        let cfg = BendConfig::default();
        let scenes = [
            moving_objects(&meshes, &MovingObjectsConfig::default()),
            bending("elephant", &meshes[2].1, &cfg),
            bending("capsule", &capsule_mesh(0.25, 1.5, 48, 40, 12), &cfg),
            mvc_deform("elephant", &meshes[2].1, &cfg),
        ];
        for (si, scene) in scenes.iter().enumerate() {
            for f in 0..4 {
                let t = scene.period * f as f32 / 4.0 + 0.25;
                for (o, p) in scene.objects.iter().zip(prt_deform::pose_scene(scene, t)) {
                    let path = dir.join(format!("{si}_{}_{}_f{f}.obj", scene.name, o.name));
                    prt_io::write_obj(&path, &p.to_mesh(&o.mesh)).expect("write obj");
                }
            }
        }
        println!("wrote frames to {}", dir.display());
    }
}
