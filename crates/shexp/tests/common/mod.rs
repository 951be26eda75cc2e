//! Setup shared by the real-mesh SHEXP tests: a shipped mesh lit by a shipped map.

use prt_scene::TriangleMesh;
use prt_sh::{ShLight, Window};
use prt_shexp::FrameContext;

/// A file of the repository's `assets/` folder.
pub fn repo_file(rel: &str) -> std::path::PathBuf {
    std::path::Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("../..")
        .join(rel)
}

/// `assets/meshes/MESH` under `assets/env/MAP` (lat-long) projected on `n_bands` with the
/// SHEXP window: the mesh, the lighting and its frame context.
pub fn lit_asset(mesh: &str, map: &str, n_bands: usize) -> (TriangleMesh, ShLight, FrameContext) {
    let mesh = prt_io::load_mesh(repo_file(&format!("assets/meshes/{mesh}")))
        .unwrap_or_else(|e| panic!("{mesh} ships in assets/: {e}"));
    let env = prt_io::load_environment(
        repo_file(&format!("assets/env/{map}")),
        prt_io::Layout::LatLong,
    )
    .unwrap_or_else(|e| panic!("{map} ships in assets/: {e}"));
    let lighting = prt_envmap::project_sh(&env, n_bands).windowed(Window::shexp_default(n_bands));
    let ctx = FrameContext::new(lighting.clone());
    (mesh, lighting, ctx)
}

/// Receivers: positions and unit normals.
#[allow(dead_code)] // each test binary compiles its own copy of this module
pub struct Receivers {
    /// Positions.
    pub positions: Vec<glam::Vec3>,
    /// Unit normals.
    pub normals: Vec<glam::Vec3>,
}

/// The elephant's setup of the absolute-accuracy tests: the shipped elephant under
/// `sky_512x256` on 4 bands with 40 octree spheres; receivers are every 9th vertex of the
/// elephant (`object`) and a 24 × 24 grid on the plane under its feet, 1.5× the footprint
/// (`ground`).
#[allow(dead_code)] // each test binary compiles its own copy of this module
pub fn elephant_cases() -> (
    ShLight,
    FrameContext,
    Vec<prt_geom::Sphere>,
    Receivers,
    Receivers,
) {
    use glam::Vec3;
    let (mesh, lighting, ctx) = lit_asset("elephant.off", "sky_512x256.exr", 4);
    let set = prt_sphereset::fit_octree(
        &mesh,
        &prt_sphereset::OctreeConfig {
            n_spheres: 40,
            ..Default::default()
        },
    )
    .expect("octree fit");
    let object = Receivers {
        positions: mesh.positions.iter().step_by(9).copied().collect(),
        normals: mesh
            .normals
            .iter()
            .step_by(9)
            .map(|n| n.normalize())
            .collect(),
    };
    let (lo, hi) = mesh.positions.iter().fold(
        (Vec3::splat(f32::MAX), Vec3::splat(f32::MIN)),
        |(a, b), &p| (a.min(p), b.max(p)),
    );
    let (mid, ext) = (0.5 * (lo + hi), 0.75 * (hi - lo));
    let ground = Receivers {
        positions: (0..24 * 24)
            .map(|i| {
                let (u, v) = ((i % 24) as f32 / 23.0, (i / 24) as f32 / 23.0);
                Vec3::new(
                    mid.x + ext.x * (2.0 * u - 1.0),
                    lo.y,
                    mid.z + ext.z * (2.0 * v - 1.0),
                )
            })
            .collect(),
        normals: vec![Vec3::Y; 24 * 24],
    };
    (lighting, ctx, set.spheres, object, ground)
}
