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
    let env = studio_env();
    let light = prt_envmap::project_sh(&env, prt_sh::MAX_BANDS);
    (scene, env, light)
}

/// The built-in studio map (`assets/env/studio_512x256.exr`).
pub fn studio_env() -> prt_scene::EnvironmentMap {
    prt_io::load_environment(
        assets().join("env/studio_512x256.exr"),
        prt_io::Layout::Auto,
    )
    .expect("demo environment")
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

/// A small bi-scale view: a 21×21 waving cloth under its sphere, two materials synthesised
/// small (weave / Lambert and bricks / Phong, 8×8 texels, 2×4 views, 4×4 lights), projected
/// on 4 bands and fitted with 3 lobes, under the built-in studio map.
pub fn biscale_view_quick() -> prt_viewer::BiscaleView {
    use prt_biscale::btf::{DirSampling, MicroBrdf, Pattern, SynthConfig, synthesize};
    let env = studio_env();
    let materials: Vec<_> = [
        (Pattern::Weave, MicroBrdf::Lambertian),
        (
            Pattern::Bricks,
            MicroBrdf::Phong {
                kd: 0.6,
                ks: 0.3,
                exponent: 15.0,
            },
        ),
    ]
    .into_iter()
    .map(|(pattern, brdf)| {
        let btf = synthesize(&SynthConfig {
            pattern,
            brdf,
            grid: 16,
            res: 8,
            view: DirSampling::EqualArea {
                n_theta: 2,
                n_phi: 4,
            },
            light: DirSampling::EqualArea {
                n_theta: 4,
                n_phi: 4,
            },
            spp: 1,
            ..SynthConfig::default()
        });
        let rtt = prt_biscale::rtt::project_rtt(&btf, 4);
        let (lobes, _) = prt_biscale::lobes::fit_lobes(
            &rtt,
            &prt_biscale::lobes::FitConfig {
                n_lobes: 3,
                coherence: true,
            },
        );
        prt_biscale::frame::Material::new(rtt, lobes).expect("material")
    })
    .collect();
    let scene = prt_biscale::scenes::BiscaleScene::Cloth(prt_biscale::scenes::ClothConfig {
        n: 21,
        ..Default::default()
    });
    prt_viewer::BiscaleView {
        pipeline: prt_biscale::pipeline::Pipeline::new(scene, materials, env).expect("pipeline"),
        material_labels: vec!["weave / lambert".into(), "bricks / phong".into()],
        label: "cloth 21x21 (test)".into(),
    }
}
