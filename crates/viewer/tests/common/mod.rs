//! Scenes for the viewer's tests, from the shipped assets (`<repo>/assets`).

#![allow(dead_code)]

use std::path::PathBuf;

use prt_deform::scenes::DemoScene;
use prt_geom::Sphere;
use prt_viewer::{ViewerScene, ViewerState};

/// `<repo>/assets`.
pub fn assets() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../assets")
}

fn demo_parts() -> (
    prt_scene::AnimatedScene,
    prt_scene::EnvironmentMap,
    prt_sh::ShLight,
) {
    let kind = DemoScene::MovingObjects;
    let meshes: Vec<(String, prt_scene::TriangleMesh)> = kind
        .mesh_files()
        .iter()
        .map(|n| {
            let mesh = prt_io::load_mesh(assets().join("meshes").join(n)).expect("demo mesh");
            (n.split('.').next().unwrap_or(n).to_string(), mesh)
        })
        .collect();
    let scene = kind.build(&meshes);
    let env = prt_io::load_environment(
        assets().join("env/studio_512x256.exr"),
        prt_io::Layout::Auto,
    )
    .expect("demo environment");
    let light = prt_envmap::project_sh(&env, prt_sh::MAX_BANDS);
    (scene, env, light)
}

/// The `moving-objects` demo scene with the demo's blockers (`n_spheres` fitted per
/// moving object, the ground's proxy sphere), as `prt view` builds it.
pub fn demo_scene_fitted(n_spheres: usize) -> ViewerScene {
    let (scene, env, light) = demo_parts();
    ViewerScene::with_demo_blockers(scene, env, light, n_spheres, 0.7, "test".into())
        .expect("demo blockers")
}

/// The `moving-objects` demo scene with one bounding sphere (shrunk to 80 %) per moving
/// object and the ground's proxy: quick to build, still casting shadows.
pub fn demo_scene_quick() -> ViewerScene {
    let (scene, env, light) = demo_parts();
    let spheres = scene
        .objects
        .iter()
        .map(|o| {
            if o.motion.is_static() {
                prt_shexp::demo::ground_proxy(&o.mesh, prt_shexp::demo::GROUND_PROXY_RADIUS_REL)
                    .map(|s| vec![s])
            } else {
                let (lo, hi) = o.mesh.bounding_box()?;
                Some(vec![Sphere::new(0.5 * (lo + hi), 0.4 * (hi - lo).length())])
            }
        })
        .collect();
    ViewerScene {
        scene,
        env,
        light,
        spheres,
        albedo: 0.7,
        label: "test".into(),
    }
}

/// A paused viewer state on [`demo_scene_quick`].
pub fn quick_state() -> ViewerState {
    ViewerState::new(demo_scene_quick(), false).expect("viewer state")
}
