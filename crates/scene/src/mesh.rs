//! Indexed triangle meshes.

use std::collections::HashMap;

use glam::{Vec2, Vec3, Vec4};

/// An indexed triangle mesh with per-vertex attributes.
///
/// Invariants checked by [`TriangleMesh::validate`]: every attribute array has one entry
/// per position, every index is in range, positions are finite and normals are finite
/// unit vectors. Triangles are counter-clockwise seen from the side the normal points to
/// (the OBJ / glTF convention).
#[derive(Clone, Debug, Default, PartialEq)]
pub struct TriangleMesh {
    /// Vertex positions.
    pub positions: Vec<Vec3>,
    /// Unit vertex normals, always filled (area-weighted when a file has none).
    pub normals: Vec<Vec3>,
    /// Texture coordinates, if the source had them.
    pub uvs: Option<Vec<Vec2>>,
    /// Tangent frames where UVs exist: `xyz` is the unit tangent (direction of increasing
    /// `u`, orthogonal to the normal), `w = ±1` the handedness, so that the bitangent is
    /// `w · cross(normal, tangent)` (the glTF convention).
    pub tangents: Option<Vec<Vec4>>,
    /// Vertex indices of each triangle, counter-clockwise.
    pub triangles: Vec<[u32; 3]>,
}

/// Relative tolerance on `|normal| = 1` used by [`TriangleMesh::validate`]: loose enough for
/// normals stored as 8-bit or half floats in files, tight enough to catch unnormalised data.
const TOL_UNIT_NORMAL: f32 = 1e-2;

impl TriangleMesh {
    /// A mesh from positions and triangles, with area-weighted normals and no UVs.
    pub fn from_positions_and_triangles(positions: Vec<Vec3>, triangles: Vec<[u32; 3]>) -> Self {
        let normals = area_weighted_normals(&positions, &triangles);
        Self {
            positions,
            normals,
            uvs: None,
            tangents: None,
            triangles,
        }
    }

    /// Number of vertices.
    pub fn n_vertices(&self) -> usize {
        self.positions.len()
    }

    /// Number of triangles.
    pub fn n_triangles(&self) -> usize {
        self.triangles.len()
    }

    /// Checks the invariants listed on the type; the message names the first offending
    /// field and index.
    pub fn validate(&self) -> Result<(), String> {
        let n = self.positions.len();
        if n > u32::MAX as usize {
            return Err(format!("{n} vertices do not fit 32-bit indices"));
        }
        if self.normals.len() != n {
            return Err(format!("{} normals for {n} positions", self.normals.len()));
        }
        if let Some(uvs) = &self.uvs
            && uvs.len() != n
        {
            return Err(format!("{} uvs for {n} positions", uvs.len()));
        }
        if let Some(t) = &self.tangents
            && t.len() != n
        {
            return Err(format!("{} tangents for {n} positions", t.len()));
        }
        if let Some(i) = self.positions.iter().position(|p| !p.is_finite()) {
            return Err(format!(
                "vertex {i} has a non-finite position {:?}",
                self.positions[i]
            ));
        }
        if let Some(i) = self
            .normals
            .iter()
            .position(|v| !v.is_finite() || (v.length() - 1.0).abs() > TOL_UNIT_NORMAL)
        {
            return Err(format!(
                "vertex {i} has a non-unit normal {:?}",
                self.normals[i]
            ));
        }
        if let Some(uvs) = &self.uvs
            && let Some(i) = uvs.iter().position(|v| !v.is_finite())
        {
            return Err(format!("vertex {i} has a non-finite uv {:?}", uvs[i]));
        }
        if let Some(t) = &self.tangents
            && let Some(i) = t
                .iter()
                .position(|v| !v.is_finite() || (v.w.abs() - 1.0).abs() > 1e-3)
        {
            return Err(format!("vertex {i} has an invalid tangent {:?}", t[i]));
        }
        for (f, tri) in self.triangles.iter().enumerate() {
            if let Some(&i) = tri.iter().find(|&&i| i as usize >= n) {
                return Err(format!(
                    "triangle {f} uses vertex {i} but there are only {n} vertices"
                ));
            }
        }
        Ok(())
    }

    /// Axis-aligned bounding box `(min, max)` of the positions, `None` for an empty mesh.
    pub fn bounding_box(&self) -> Option<(Vec3, Vec3)> {
        let first = *self.positions.first()?;
        Some(
            self.positions
                .iter()
                .fold((first, first), |(lo, hi), &p| (lo.min(p), hi.max(p))),
        )
    }

    /// The ray offset of this mesh: [`crate::ray_offset_for_bounds`] of its bounding box
    /// (`RAY_OFFSET_MIN` for an empty mesh).
    pub fn ray_offset(&self) -> f32 {
        self.bounding_box()
            .map_or(crate::RAY_OFFSET_MIN, crate::ray_offset_for_bounds)
    }

    /// Appends `other` (its indices shifted past this mesh's vertices). UVs and tangents are
    /// kept only when both meshes have them (or this mesh is empty and takes `other`'s).
    pub fn append(&mut self, other: &TriangleMesh) {
        if self.positions.is_empty() && self.triangles.is_empty() {
            *self = other.clone();
            return;
        }
        let off = self.positions.len() as u32;
        self.positions.extend_from_slice(&other.positions);
        self.normals.extend_from_slice(&other.normals);
        self.triangles
            .extend(other.triangles.iter().map(|t| t.map(|i| i + off)));
        match (&mut self.uvs, &other.uvs) {
            (Some(x), Some(y)) => x.extend_from_slice(y),
            _ => self.uvs = None,
        }
        match (&mut self.tangents, &other.tangents) {
            (Some(x), Some(y)) => x.extend_from_slice(y),
            _ => self.tangents = None,
        }
    }

    /// All `meshes` in one, in order (see [`TriangleMesh::append`]).
    pub fn concat<'a>(meshes: impl IntoIterator<Item = &'a TriangleMesh>) -> TriangleMesh {
        let mut out = TriangleMesh::default();
        for m in meshes {
            out.append(m);
        }
        out
    }

    /// Total surface area.
    pub fn surface_area(&self) -> f64 {
        self.triangles
            .iter()
            .map(|t| {
                let [a, b, c] = t.map(|i| self.positions[i as usize]);
                0.5 * f64::from((b - a).cross(c - a).length())
            })
            .sum()
    }

    /// Replaces the normals by area-weighted vertex normals (see [`area_weighted_normals`]).
    pub fn compute_area_weighted_normals(&mut self) {
        self.normals = area_weighted_normals(&self.positions, &self.triangles);
    }

    /// Computes per-vertex tangent frames from the UVs (Lengyel 2001, "Computing tangent
    /// space basis vectors for an arbitrary mesh"): per-triangle `∂p/∂u` and `∂p/∂v`
    /// weighted by triangle area, accumulated per vertex, Gram–Schmidt orthogonalised
    /// against the normal; `w` is the sign of `dot(cross(n, t), ∂p/∂v)`.
    ///
    /// Where the UV mapping is degenerate a tangent orthogonal to the normal is chosen
    /// with `w = 1`. Returns `false` (and leaves `tangents` as it was) when there are no UVs.
    pub fn compute_tangents(&mut self) -> bool {
        let Some(uvs) = &self.uvs else { return false };
        let n = self.positions.len();
        let mut tan = vec![Vec3::ZERO; n];
        let mut bit = vec![Vec3::ZERO; n];
        for tri in &self.triangles {
            let [i0, i1, i2] = tri.map(|i| i as usize);
            let (p0, p1, p2) = (self.positions[i0], self.positions[i1], self.positions[i2]);
            let (w0, w1, w2) = (uvs[i0], uvs[i1], uvs[i2]);
            let (e1, e2) = (p1 - p0, p2 - p0);
            let (d1, d2) = (w1 - w0, w2 - w0);
            let det = d1.x * d2.y - d2.x * d1.y;
            if det.abs() < 1e-20 || !det.is_finite() {
                continue;
            }
            // Lengyel's solve; the 1/det scaling makes the sum area-weighted in UV space,
            // so rescale by the 3-D area over the UV area for an area-weighted sum.
            let r = 1.0 / det;
            let t = (e1 * d2.y - e2 * d1.y) * r;
            let b = (e2 * d1.x - e1 * d2.x) * r;
            let area = 0.5 * e1.cross(e2).length();
            let (t, b) = (t.normalize_or_zero() * area, b.normalize_or_zero() * area);
            for i in [i0, i1, i2] {
                tan[i] += t;
                bit[i] += b;
            }
        }
        let tangents = (0..n)
            .map(|i| {
                let nrm = self.normals[i];
                let t = (tan[i] - nrm * nrm.dot(tan[i])).try_normalize();
                match t {
                    Some(t) => {
                        let w = if nrm.cross(t).dot(bit[i]) < 0.0 {
                            -1.0
                        } else {
                            1.0
                        };
                        t.extend(w)
                    }
                    None => nrm.any_orthonormal_vector().extend(1.0),
                }
            })
            .collect();
        self.tangents = Some(tangents);
        true
    }

    /// Merges vertices whose positions lie within `tolerance` of each other (Euclidean
    /// distance; `0` merges exact duplicates only) and, when UVs exist, whose UVs are equal
    /// to within `1e-6`, so UV seams survive.
    ///
    /// The first vertex of each group (in index order) is kept. Triangles that become
    /// degenerate (two corners merged) are removed. Normals are recomputed area-weighted
    /// and tangents recomputed if they were present, because the normals of split vertices
    /// in a file usually belong to one face only. Returns the number of vertices removed.
    pub fn weld_vertices(&mut self, tolerance: f32) -> usize {
        let n = self.positions.len();
        let tol = if tolerance.is_finite() {
            tolerance.max(0.0)
        } else {
            0.0
        };
        let cell = if tol > 0.0 { tol } else { 1.0 };
        let key = |p: Vec3| -> [i64; 3] {
            if tol > 0.0 {
                (p / cell).floor().to_array().map(|x| x as i64)
            } else {
                p.to_array().map(|x| i64::from(x.to_bits()))
            }
        };
        let uv_ok = |a: usize, b: usize| match &self.uvs {
            Some(uv) => (uv[a] - uv[b]).abs().max_element() <= 1e-6,
            None => true,
        };
        let mut grid: HashMap<[i64; 3], Vec<u32>> = HashMap::new();
        let mut remap = vec![0u32; n];
        let mut kept: Vec<u32> = Vec::new();
        for i in 0..n {
            let p = self.positions[i];
            let k = key(p);
            let mut found = None;
            let span: &[i64] = if tol > 0.0 { &[-1, 0, 1] } else { &[0] };
            'search: for &dx in span {
                for &dy in span {
                    for &dz in span {
                        if let Some(list) = grid.get(&[k[0] + dx, k[1] + dy, k[2] + dz]) {
                            for &r in list {
                                let q = self.positions[kept[r as usize] as usize];
                                if q.distance(p) <= tol && uv_ok(kept[r as usize] as usize, i) {
                                    found = Some(r);
                                    break 'search;
                                }
                            }
                        }
                    }
                }
            }
            remap[i] = match found {
                Some(r) => r,
                None => {
                    let r = kept.len() as u32;
                    kept.push(i as u32);
                    grid.entry(k).or_default().push(r);
                    r
                }
            };
        }
        let removed = n - kept.len();
        let had_tangents = self.tangents.is_some();
        self.positions = kept.iter().map(|&i| self.positions[i as usize]).collect();
        if let Some(uv) = &self.uvs {
            self.uvs = Some(kept.iter().map(|&i| uv[i as usize]).collect());
        }
        self.triangles = self
            .triangles
            .iter()
            .map(|t| t.map(|i| remap[i as usize]))
            .filter(|t| t[0] != t[1] && t[1] != t[2] && t[0] != t[2])
            .collect();
        self.compute_area_weighted_normals();
        self.tangents = None;
        if had_tangents {
            self.compute_tangents();
        }
        removed
    }
}

/// Area-weighted vertex normals: the sum of the (unnormalised) cross products
/// `(b − a) × (c − a)` of the incident triangles, normalised; each face counts with twice
/// its area. Vertices with no non-degenerate incident triangle get `+Y`.
pub fn area_weighted_normals(positions: &[Vec3], triangles: &[[u32; 3]]) -> Vec<Vec3> {
    let mut acc = vec![Vec3::ZERO; positions.len()];
    for t in triangles {
        let [a, b, c] = t.map(|i| positions[i as usize]);
        let n = (b - a).cross(c - a);
        if n.is_finite() {
            for &i in t {
                acc[i as usize] += n;
            }
        }
    }
    acc.into_iter()
        .map(|n| n.try_normalize().unwrap_or(Vec3::Y))
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Float tolerance for exact-arithmetic-like results on small coordinates.
    const TOL: f32 = 1e-5;

    #[test]
    fn append_shifts_indices_and_keeps_shared_attributes() {
        let a = quad();
        let mut m = a.clone();
        m.append(&a);
        assert_eq!(m.n_vertices(), 2 * a.n_vertices());
        assert_eq!(m.triangles[a.n_triangles()], a.triangles[0].map(|i| i + 4));
        assert!(m.validate().is_ok());
        let mut no_uv = a.clone();
        no_uv.uvs = Some(vec![Vec2::ZERO; 4]);
        let mut c = no_uv.clone();
        c.append(&a);
        assert_eq!(c.uvs.is_some(), a.uvs.is_some());
        let all = TriangleMesh::concat([&no_uv, &no_uv, &no_uv]);
        assert_eq!(all.uvs.as_ref().map(|u| u.len()), Some(12));
        assert_eq!(all.n_triangles(), 3 * a.n_triangles());
        assert!((m.ray_offset() - 1e-4 * 2f32.sqrt()).abs() < 1e-9);
    }

    fn quad() -> TriangleMesh {
        // Unit square in the XY plane, facing +Z, as two triangles sharing an edge.
        let p = vec![
            Vec3::new(0.0, 0.0, 0.0),
            Vec3::new(1.0, 0.0, 0.0),
            Vec3::new(1.0, 1.0, 0.0),
            Vec3::new(0.0, 1.0, 0.0),
        ];
        TriangleMesh::from_positions_and_triangles(p, vec![[0, 1, 2], [0, 2, 3]])
    }

    #[test]
    fn normals_of_planar_quad_face_plus_z() {
        let m = quad();
        for n in &m.normals {
            assert!((*n - Vec3::Z).length() < TOL);
        }
        m.validate().unwrap();
        assert!((m.surface_area() - 1.0).abs() < 1e-6);
    }

    #[test]
    fn normals_are_area_weighted() {
        // Vertex 0 is shared by a big triangle facing +Z (area 2) and a small one facing
        // +X (area 0.5): the normal is (0.5·X + 2·Z) normalised.
        let p = vec![
            Vec3::ZERO,
            Vec3::new(2.0, 0.0, 0.0),
            Vec3::new(0.0, 2.0, 0.0),
            Vec3::new(0.0, 1.0, 0.0),
            Vec3::new(0.0, 0.0, -1.0),
        ];
        let m = TriangleMesh::from_positions_and_triangles(p, vec![[0, 1, 2], [0, 4, 3]]);
        let want = Vec3::new(0.5, 0.0, 2.0).normalize();
        assert!((m.normals[0] - want).length() < TOL, "{:?}", m.normals[0]);
    }

    #[test]
    fn validate_rejects_out_of_range_and_nan() {
        let mut m = quad();
        m.triangles.push([0, 1, 7]);
        assert!(m.validate().unwrap_err().contains("vertex 7"));
        let mut m = quad();
        m.positions[2].x = f32::NAN;
        assert!(m.validate().unwrap_err().contains("non-finite"));
        let mut m = quad();
        m.normals.pop();
        assert!(m.validate().is_err());
    }

    #[test]
    fn bounding_box_of_quad() {
        let (lo, hi) = quad().bounding_box().unwrap();
        assert_eq!(lo, Vec3::ZERO);
        assert_eq!(hi, Vec3::new(1.0, 1.0, 0.0));
        assert!(TriangleMesh::default().bounding_box().is_none());
    }

    #[test]
    fn tangents_follow_u_and_handedness() {
        let mut m = quad();
        assert!(!m.compute_tangents());
        m.uvs = Some(vec![
            Vec2::new(0.0, 0.0),
            Vec2::new(1.0, 0.0),
            Vec2::new(1.0, 1.0),
            Vec2::new(0.0, 1.0),
        ]);
        assert!(m.compute_tangents());
        for t in m.tangents.as_ref().unwrap() {
            assert!((t.truncate() - Vec3::X).length() < TOL);
            assert_eq!(t.w, 1.0); // cross(Z, X) = Y = dp/dv
        }
        // Mirror v: the bitangent flips, so w flips.
        m.uvs
            .as_mut()
            .unwrap()
            .iter_mut()
            .for_each(|uv| uv.y = 1.0 - uv.y);
        m.compute_tangents();
        assert!(m.tangents.as_ref().unwrap().iter().all(|t| t.w == -1.0));
        m.validate().unwrap();
    }

    #[test]
    fn weld_merges_split_vertices_and_keeps_uv_seams() {
        // The quad as two triangles with their own copies of the shared edge.
        let p = vec![
            Vec3::new(0.0, 0.0, 0.0),
            Vec3::new(1.0, 0.0, 0.0),
            Vec3::new(1.0, 1.0, 0.0),
            Vec3::new(0.0, 0.0, 0.0),
            Vec3::new(1.0, 1.0, 1e-7),
            Vec3::new(0.0, 1.0, 0.0),
        ];
        let mut m =
            TriangleMesh::from_positions_and_triangles(p.clone(), vec![[0, 1, 2], [3, 4, 5]]);
        assert_eq!(m.clone().weld_vertices(0.0), 1); // only the exact duplicate
        assert_eq!(m.weld_vertices(1e-5), 2);
        assert_eq!(m.n_vertices(), 4);
        assert_eq!(m.triangles, vec![[0, 1, 2], [0, 2, 3]]);
        m.validate().unwrap();

        let mut m = TriangleMesh::from_positions_and_triangles(p, vec![[0, 1, 2], [3, 4, 5]]);
        let mut uvs = vec![Vec2::ZERO; 6];
        uvs[4] = Vec2::new(0.5, 0.5); // a seam at vertex 2/4
        m.uvs = Some(uvs);
        assert_eq!(m.weld_vertices(1e-5), 1);
    }

    #[test]
    fn weld_drops_collapsed_triangles() {
        let p = vec![Vec3::ZERO, Vec3::new(1e-4, 0.0, 0.0), Vec3::Y, Vec3::X];
        let mut m = TriangleMesh::from_positions_and_triangles(p, vec![[0, 1, 2], [0, 3, 2]]);
        assert_eq!(m.weld_vertices(1e-3), 1);
        assert_eq!(m.n_triangles(), 1);
        m.validate().unwrap();
    }
}
