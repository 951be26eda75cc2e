//! Helpers shared by the crate's integration tests.

#![allow(dead_code)] // each test binary uses a different subset

use std::path::PathBuf;

use prt_accel::{Backend, Bvh, Geometry};
use prt_scene::TriangleMesh;

/// The shared data folder: `$PRT_SHARED_DATA`, else `../shared/data` beside the checkout.
pub fn shared_data() -> PathBuf {
    std::env::var_os("PRT_SHARED_DATA")
        .map(PathBuf::from)
        .unwrap_or_else(|| PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../../shared/data"))
}

/// The obvhs BVH of `mesh`'s triangles.
pub fn bvh(mesh: &TriangleMesh) -> Bvh {
    Bvh::build(
        &Geometry {
            positions: &mesh.positions,
            triangles: &mesh.triangles,
            spheres: &[],
        },
        Backend::Obvhs,
    )
    .expect("bvh")
}

/// `meshes/NAME` of the shared data with its BVH, or `None` (after saying so) when the
/// file is not there.
pub fn shared_mesh(name: &str) -> Option<(TriangleMesh, Bvh)> {
    let path = shared_data().join("meshes").join(name);
    if !path.exists() {
        eprintln!("skipped: no {}", path.display());
        return None;
    }
    let mesh = prt_io::load_mesh(&path).expect("mesh");
    let accel = bvh(&mesh);
    Some((mesh, accel))
}
