//! The one ground grid, the one ray-offset rule and the one luminance of the toolkit.

use glam::{Vec2, Vec3};

use crate::TriangleMesh;

/// Ray origins are offset by this fraction of the scene's bounding-box diagonal.
pub const RAY_OFFSET_REL: f32 = 1e-4;

/// Smallest absolute ray offset [`ray_offset_for_bounds`] returns (degenerate boxes).
pub const RAY_OFFSET_MIN: f32 = 1e-6;

/// `RAY_OFFSET_REL ×` the diagonal of the box `(lo, hi)`, at least [`RAY_OFFSET_MIN`]: far
/// enough above the surface to avoid self-intersection from f32 rounding, close enough not
/// to skip real contact shadows. This is the rule every bake, truth and renderer uses.
pub fn ray_offset_for_bounds(bounds: (Vec3, Vec3)) -> f32 {
    let (lo, hi) = bounds;
    let diag = (hi - lo).length();
    if diag.is_finite() {
        (RAY_OFFSET_REL * diag).max(RAY_OFFSET_MIN)
    } else {
        RAY_OFFSET_MIN
    }
}

/// Rec. 709 luminance `0.2126 R + 0.7152 G + 0.0722 B` of linear RGB.
#[inline]
pub fn luminance(rgb: [f32; 3]) -> f32 {
    0.2126 * rgb[0] + 0.7152 * rgb[1] + 0.0722 * rgb[2]
}

/// A square ground grid in the plane `y = center.y`, centred at `(center.x, center.z)`,
/// over `[−half_size, half_size]²` about it: `(n+1)²` vertices (`n = n_cells.max(1)`), normals
/// +Y, UVs in `[0, 1]²` (u along +X, v along +Z), counter-clockwise seen from above. A grid
/// (not one quad) so per-vertex shading of the ground has receivers where the shadows fall.
pub fn ground_grid(center: Vec3, half_size: f32, n_cells: usize) -> TriangleMesh {
    let n = n_cells.max(1);
    let mut positions = Vec::with_capacity((n + 1) * (n + 1));
    let mut uvs = Vec::with_capacity((n + 1) * (n + 1));
    for j in 0..=n {
        for i in 0..=n {
            let s = i as f32 / n as f32;
            let t = j as f32 / n as f32;
            positions.push(Vec3::new(
                center.x + half_size * (2.0 * s - 1.0),
                center.y,
                center.z + half_size * (2.0 * t - 1.0),
            ));
            uvs.push(Vec2::new(s, t));
        }
    }
    let idx = |i: usize, j: usize| (j * (n + 1) + i) as u32;
    let mut triangles = Vec::with_capacity(2 * n * n);
    for j in 0..n {
        for i in 0..n {
            // (i,j) → (i,j+1) → (i+1,j) has normal +Y: dz × dx = +Y.
            triangles.push([idx(i, j), idx(i, j + 1), idx(i + 1, j)]);
            triangles.push([idx(i + 1, j), idx(i, j + 1), idx(i + 1, j + 1)]);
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

/// The ground grid under a mesh with bounding box `(lo, hi)`: at `y = lo.y`, centred under
/// the box, half side `2 ×` the box diagonal, `n_cells × n_cells` quads.
pub fn ground_grid_under(bounds: (Vec3, Vec3), n_cells: usize) -> TriangleMesh {
    let (lo, hi) = bounds;
    let c = 0.5 * (lo + hi);
    let diag = (hi - lo).length().max(1e-6);
    ground_grid(Vec3::new(c.x, lo.y, c.z), 2.0 * diag, n_cells)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Exact-arithmetic-like results on small coordinates.
    const TOL: f32 = 1e-6;

    #[test]
    fn grid_faces_up_and_spans_its_square() {
        let g = ground_grid(Vec3::new(1.0, -0.5, 2.0), 3.0, 4);
        assert!(g.validate().is_ok());
        assert_eq!(g.n_vertices(), 25);
        assert_eq!(g.n_triangles(), 32);
        let (lo, hi) = g.bounding_box().unwrap();
        assert!((lo - Vec3::new(-2.0, -0.5, -1.0)).abs().max_element() < TOL);
        assert!((hi - Vec3::new(4.0, -0.5, 5.0)).abs().max_element() < TOL);
        for t in &g.triangles {
            let [a, b, c] = t.map(|i| g.positions[i as usize]);
            assert!((b - a).cross(c - a).normalize().dot(Vec3::Y) > 1.0 - TOL);
        }
        assert!((g.surface_area() - 36.0).abs() < 1e-4);
    }

    #[test]
    fn grid_under_a_box_sits_at_its_floor() {
        let g = ground_grid_under((Vec3::ZERO, Vec3::new(1.0, 2.0, 2.0)), 2);
        let (lo, hi) = g.bounding_box().unwrap();
        assert_eq!(lo.y, 0.0);
        assert!((hi.x - lo.x - 12.0).abs() < 1e-5); // 2 × 2 × diagonal 3
        assert!(((lo.x + hi.x) / 2.0 - 0.5).abs() < TOL);
    }

    #[test]
    fn ray_offset_rule() {
        let b = (Vec3::ZERO, Vec3::new(3.0, 4.0, 0.0));
        assert!((ray_offset_for_bounds(b) - 5e-4).abs() < 1e-9);
        assert_eq!(
            ray_offset_for_bounds((Vec3::ONE, Vec3::ONE)),
            RAY_OFFSET_MIN
        );
        assert_eq!(
            ray_offset_for_bounds((Vec3::ZERO, Vec3::splat(f32::INFINITY))),
            RAY_OFFSET_MIN
        );
    }

    #[test]
    fn luminance_of_white_is_one() {
        assert!((luminance([1.0; 3]) - 1.0).abs() < TOL);
        assert_eq!(luminance([0.0, 1.0, 0.0]), 0.7152);
    }
}
