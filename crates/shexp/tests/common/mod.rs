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
