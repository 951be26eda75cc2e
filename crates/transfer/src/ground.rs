//! An optional ground plane, baked and rendered as part of the same mesh.

use glam::{Vec2, Vec3};
use prt_scene::TriangleMesh;

/// A square grid in the plane `y = height`, centred at `(center.x, center.z)` with half
/// side `half_size`, `n_cells × n_cells` quads, normals +Y, counter-clockwise seen from above.
pub fn ground_plane(center: Vec3, height: f32, half_size: f32, n_cells: u32) -> TriangleMesh {
    let n = n_cells.max(1);
    let mut positions = Vec::with_capacity(((n + 1) * (n + 1)) as usize);
    let mut uvs = Vec::with_capacity(positions.capacity());
    for j in 0..=n {
        for i in 0..=n {
            let s = i as f32 / n as f32;
            let t = j as f32 / n as f32;
            positions.push(Vec3::new(
                center.x + half_size * (2.0 * s - 1.0),
                height,
                center.z + half_size * (2.0 * t - 1.0),
            ));
            uvs.push(Vec2::new(s, t));
        }
    }
    let idx = |i: u32, j: u32| j * (n + 1) + i;
    let mut triangles = Vec::with_capacity((2 * n * n) as usize);
    for j in 0..n {
        for i in 0..n {
            let (a, b, c, d) = (idx(i, j), idx(i + 1, j), idx(i, j + 1), idx(i + 1, j + 1));
            // (x, z) → (x+1, z) → (x, z+1) winds towards −Y; swap to face +Y.
            triangles.push([a, c, b]);
            triangles.push([b, c, d]);
        }
    }
    TriangleMesh {
        normals: vec![Vec3::Y; positions.len()],
        positions,
        uvs: Some(uvs),
        tangents: None,
        triangles,
    }
}

/// The ground plane the CLI adds under a mesh with bounding box `(lo, hi)`: at `y = lo.y`,
/// centred under the box, half side `2 ×` the box diagonal, `n_cells × n_cells` quads.
pub fn ground_plane_for(bounds: (Vec3, Vec3), n_cells: u32) -> TriangleMesh {
    let (lo, hi) = bounds;
    let c = 0.5 * (lo + hi);
    let diag = (hi - lo).length().max(1e-6);
    ground_plane(c, lo.y, 2.0 * diag, n_cells)
}

/// `a` followed by `b` in one mesh (`b`'s indices shifted); UVs and tangents are kept only
/// when both have them.
pub fn append_mesh(a: &TriangleMesh, b: &TriangleMesh) -> TriangleMesh {
    let off = a.positions.len() as u32;
    let mut out = a.clone();
    out.positions.extend_from_slice(&b.positions);
    out.normals.extend_from_slice(&b.normals);
    out.triangles
        .extend(b.triangles.iter().map(|t| t.map(|i| i + off)));
    out.uvs = match (&a.uvs, &b.uvs) {
        (Some(x), Some(y)) => Some([x.as_slice(), y.as_slice()].concat()),
        _ => None,
    };
    out.tangents = match (&a.tangents, &b.tangents) {
        (Some(x), Some(y)) => Some([x.as_slice(), y.as_slice()].concat()),
        _ => None,
    };
    out
}
