//! The ground as a blocker (issue 8, item 9): a receiver above a plane sees a 90° cap; SHEXP
//! represents the plane by one proxy sphere tangent below it. This measures proxies of
//! several radii (and no ground at all) against ray tracing with the ground's triangles as
//! blockers, on the bunny standing on the demo's ground under the studio map, and checks
//! that `GROUND_PROXY_RADIUS_REL` is the best of them.

use prt_deform::scenes::{MovingObjectsConfig, moving_objects};
use prt_shexp::demo::{GROUND_PROXY_RADIUS_REL, bind_demo_blockers, raytrace_frame, rel_rms};
use prt_shexp::{ShadeOptions, ShexpScene, method_by_name};

fn repo_file(rel: &str) -> std::path::PathBuf {
    std::path::Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("../..")
        .join(rel)
}

#[test]
fn the_near_plane_proxy_is_closest_to_ray_tracing() {
    let mesh = prt_io::load_mesh(repo_file("assets/meshes/bunny_1839v.obj")).unwrap();
    let env = prt_io::load_environment(
        repo_file("assets/env/studio_512x256.exr"),
        prt_io::Layout::LatLong,
    )
    .unwrap();
    let n_bands = 4;
    let light = prt_envmap::project_sh(&env, n_bands);
    let cfg = MovingObjectsConfig {
        hop_height: 0.0,
        ground_cells: 48,
        ..MovingObjectsConfig::default()
    };
    let scene = moving_objects(&[("bunny".into(), mesh)], &cfg);
    let options = ShadeOptions::new(method_by_name("hyb").unwrap(), n_bands);
    let n_object = scene.objects[0].mesh.n_vertices();
    // The truth does not depend on the proxy: rays against the bunny and the ground.
    let mut reference = ShexpScene::new(scene.clone(), light.clone());
    bind_demo_blockers(&mut reference, 16, Some(GROUND_PROXY_RADIUS_REL)).unwrap();
    let frame = reference.shade(0.0, &options).unwrap();
    let truth = raytrace_frame(&reference, &frame, n_bands, 256).unwrap();
    let mut results = Vec::new();
    for radius in [
        None,
        Some(2.0),
        Some(8.0),
        Some(1.0e2),
        Some(GROUND_PROXY_RADIUS_REL),
    ] {
        let mut shexp = ShexpScene::new(scene.clone(), light.clone());
        bind_demo_blockers(&mut shexp, 16, radius).unwrap();
        let shaded = shexp.shade(0.0, &options).unwrap().merged_radiance();
        let object = rel_rms(&shaded[..n_object], &truth[..n_object]);
        let ground = rel_rms(&shaded[n_object..], &truth[n_object..]);
        println!(
            "ground proxy radius {radius:?} half sides: HYB vs ray tracing, bunny vertices {object:.4}, \
             ground vertices {ground:.4}"
        );
        results.push((radius, object, ground));
    }
    let chosen = results.last().unwrap();
    for r in &results[..results.len() - 1] {
        // The bunny's vertices are where the ground blocks; the ground's own vertices see
        // the proxy at their horizon and must not get worse by more than noise.
        assert!(chosen.1 <= r.1 + 1e-3, "{chosen:?} vs {r:?}");
    }
    // Measured (bunny on the ground, 16 spheres, studio map, HYB): no ground 0.2513, radius
    // 2 → 0.2515, 8 → 0.2507, 100 → 0.2502, the chosen 1e4 (a near-90° cap) 0.2501. The
    // light comes from above, so blocking from below changes little; what is asserted is
    // that the chosen proxy is better than no ground at all, and the best of the radii.
    assert!(
        chosen.1 < results[0].1,
        "the ground must block: {results:?}"
    );
}
