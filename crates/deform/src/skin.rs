//! Linear blend skinning of meshes and of points bound to a skin.
//!
//! Linear blend skinning (Magnenat-Thalmann et al. 1988; glTF 2.0 §3.7.3):
//! `M(v) = Σ_k w_k J_k`, `p' = M(v) p`, `n' = normalize(M(v)⁻ᵀ n)`, where `J_k` are the
//! joint matrices `world[joint] · inverse_bind` ([`prt_scene::Skin::joint_matrices`]).

use glam::{Affine3A, Mat3A, Mat4, Vec3, Vec3A};
use prt_scene::{SceneGraph, SkinWeights};
use rayon::prelude::*;

use crate::PosedMesh;
use crate::rigid::{CHUNK, transform_normal};

/// Joint matrices as affine maps (the projective row of a skinning matrix is `0 0 0 1`).
pub fn joints_to_affine(joint_matrices: &[Mat4]) -> Vec<Affine3A> {
    joint_matrices
        .iter()
        .map(|m| Affine3A::from_mat4(*m))
        .collect()
}

/// The joint matrices of `scene.skins[skin]` with the nodes posed by animation `animation`
/// at time `t` seconds (the rest pose for `None`). Time wraps modulo the animation's
/// duration so a looping animation can be sampled at any `t`.
///
/// Panics if `skin` or `animation` is out of range (validate the scene first).
pub fn animated_joint_matrices(
    scene: &SceneGraph,
    skin: usize,
    animation: Option<usize>,
    t: f32,
) -> Vec<Mat4> {
    let nodes = match animation {
        Some(a) => {
            let d = scene.animations[a].duration();
            let t = if d > 0.0 { t.rem_euclid(d) } else { 0.0 };
            scene.posed_nodes(a, t)
        }
        None => scene.nodes.clone(),
    };
    let world = scene.world_matrices_of(&nodes);
    scene.skins[skin].joint_matrices(&world)
}

/// The blended matrix `Σ_k w_k J_k` of one vertex.
#[inline]
fn blend(joints: &[Affine3A], j: [u16; 4], w: [f32; 4]) -> (Mat3A, Vec3A) {
    let mut m = Mat3A::ZERO;
    let mut t = Vec3A::ZERO;
    for k in 0..4 {
        if w[k] != 0.0 {
            let a = &joints[j[k] as usize];
            m += a.matrix3 * w[k];
            t += a.translation * w[k];
        }
    }
    (m, t)
}

/// Linear blend skinning of a mesh's positions and normals into `out` (resized to fit).
///
/// Normals go through the inverse transpose of each vertex's blended matrix (via its
/// cofactor matrix) and are renormalised, so they stay unit and, where the blend is a
/// rotation, orthogonal to the skinned surface. Work is split over vertices with rayon.
///
/// Preconditions: `weights` has one entry per vertex, every joint index is below
/// `joint_matrices.len()`, weights sum to 1 (not checked: a sum `s ≠ 1` scales the point).
pub fn skin_mesh_into(
    positions: &[Vec3],
    normals: &[Vec3],
    weights: &SkinWeights,
    joint_matrices: &[Mat4],
    out: &mut PosedMesh,
) {
    let n = positions.len();
    assert_eq!(normals.len(), n, "one normal per position");
    assert!(
        weights.joints.len() == n && weights.weights.len() == n,
        "skin weights must have one entry per vertex"
    );
    let joints = joints_to_affine(joint_matrices);
    out.positions.resize(n, Vec3::ZERO);
    out.normals.resize(n, Vec3::ZERO);
    out.positions
        .par_chunks_mut(CHUNK)
        .zip(out.normals.par_chunks_mut(CHUNK))
        .enumerate()
        .for_each(|(c, (op, on))| {
            let base = c * CHUNK;
            for i in 0..op.len() {
                let v = base + i;
                let (m, t) = blend(&joints, weights.joints[v], weights.weights[v]);
                op[i] = Vec3::from(m * Vec3A::from(positions[v]) + t);
                on[i] = Vec3::from(transform_normal(m, normals[v].into()));
            }
        });
}

/// Linear blend skinning of a mesh's positions and normals; see [`skin_mesh_into`].
pub fn skin_mesh(
    positions: &[Vec3],
    normals: &[Vec3],
    weights: &SkinWeights,
    joint_matrices: &[Mat4],
) -> PosedMesh {
    let mut out = PosedMesh::default();
    skin_mesh_into(positions, normals, weights, joint_matrices, &mut out);
    out
}

/// Which rest-pose vertices a point takes its skin weights from.
#[derive(Clone, Debug, PartialEq)]
pub enum Neighbourhood {
    /// The `k` nearest vertices (k ≥ 1).
    Nearest(usize),
    /// The vertices within the given radius of each point (one radius per point, e.g. the
    /// sphere radii); a point with no vertex within its radius falls back to its nearest
    /// `fallback_k` vertices.
    Within {
        /// One radius per point.
        radii: Vec<f32>,
        /// Neighbours used where none lies within the radius (k ≥ 1).
        fallback_k: usize,
    },
}

/// Points (e.g. sphere centres) bound to a skin: each has its own sparse joint weights,
/// the normalised average of the skin weights of its rest-pose neighbourhood.
///
/// Storage is compressed rows: the weights of point `i` are
/// `joints[offsets[i]..offsets[i+1]]` / `weights[..]` (any number of joints, summing to 1).
/// Radii of spheres carried this way are left unchanged: skinning is close to rigid away
/// from joints, and near a joint the blend shrinks volume only slightly for the moderate
/// angles of the demo scenes (a conservative caller may grow radii by a margin).
#[derive(Clone, Debug, Default, PartialEq)]
pub struct SkinnedPoints {
    /// Rest-pose positions of the points.
    pub rest: Vec<Vec3>,
    /// Row starts, `rest.len() + 1` entries.
    pub offsets: Vec<u32>,
    /// Joint indices.
    pub joints: Vec<u16>,
    /// Weights, summing to 1 per point.
    pub weights: Vec<f32>,
}

/// Weights below this fraction of a point's total are dropped before renormalising: they
/// move the point by less than a micrometre per metre of joint motion.
const MIN_POINT_WEIGHT: f64 = 1e-6;

/// Indices of the `k` nearest of `positions` to `p` (brute force, ties by index).
fn k_nearest(p: Vec3, positions: &[Vec3], k: usize) -> Vec<usize> {
    let k = k.clamp(1, positions.len().max(1));
    let mut best: Vec<(f32, usize)> = Vec::with_capacity(k + 1);
    for (i, &v) in positions.iter().enumerate() {
        let d = (v - p).length_squared();
        if best.len() < k || d < best[best.len() - 1].0 {
            let at = best.partition_point(|&(bd, _)| bd <= d);
            best.insert(at, (d, i));
            best.truncate(k);
        }
    }
    best.into_iter().map(|(_, i)| i).collect()
}

/// Binds points to a skin by averaging the skin weights of their rest-pose neighbourhood
/// (in `f64`), dropping negligible weights and renormalising.
///
/// `rest_positions` and `weights` describe the skinned mesh in its bind pose; `n_joints`
/// is the skin's joint count. Brute-force neighbour search, parallel over points: fine for
/// hundreds of points on meshes of tens of thousands of vertices.
pub fn bind_points_to_skin(
    points: &[Vec3],
    rest_positions: &[Vec3],
    weights: &SkinWeights,
    n_joints: usize,
    neighbourhood: &Neighbourhood,
) -> SkinnedPoints {
    assert!(
        !rest_positions.is_empty(),
        "cannot bind points to an empty mesh"
    );
    if let Neighbourhood::Within { radii, .. } = neighbourhood {
        assert_eq!(radii.len(), points.len(), "one radius per point");
    }
    let rows: Vec<Vec<(u16, f32)>> = points
        .par_iter()
        .enumerate()
        .map(|(i, &p)| {
            let verts = match neighbourhood {
                Neighbourhood::Nearest(k) => k_nearest(p, rest_positions, *k),
                Neighbourhood::Within { radii, fallback_k } => {
                    let r2 = radii[i] * radii[i];
                    let inside: Vec<usize> = rest_positions
                        .iter()
                        .enumerate()
                        .filter(|(_, v)| (**v - p).length_squared() <= r2)
                        .map(|(j, _)| j)
                        .collect();
                    if inside.is_empty() {
                        k_nearest(p, rest_positions, *fallback_k)
                    } else {
                        inside
                    }
                }
            };
            let mut acc = vec![0.0f64; n_joints];
            for &v in &verts {
                for k in 0..4 {
                    acc[weights.joints[v][k] as usize] += weights.weights[v][k] as f64;
                }
            }
            let total: f64 = acc.iter().sum();
            let kept: f64 = acc.iter().filter(|&&w| w > MIN_POINT_WEIGHT * total).sum();
            acc.iter()
                .enumerate()
                .filter(|&(_, &w)| w > MIN_POINT_WEIGHT * total)
                .map(|(j, &w)| (j as u16, (w / kept) as f32))
                .collect()
        })
        .collect();
    let mut out = SkinnedPoints {
        rest: points.to_vec(),
        offsets: Vec::with_capacity(points.len() + 1),
        ..Default::default()
    };
    out.offsets.push(0);
    for row in rows {
        for (j, w) in row {
            out.joints.push(j);
            out.weights.push(w);
        }
        out.offsets.push(out.joints.len() as u32);
    }
    out
}

impl SkinnedPoints {
    /// The points skinned by `joint_matrices` (their radii, if spheres, are unchanged).
    pub fn eval(&self, joint_matrices: &[Mat4]) -> Vec<Vec3> {
        let joints = joints_to_affine(joint_matrices);
        (0..self.rest.len())
            .into_par_iter()
            .with_min_len(64)
            .map(|i| {
                let (a, b) = (self.offsets[i] as usize, self.offsets[i + 1] as usize);
                let mut m = Mat3A::ZERO;
                let mut t = Vec3A::ZERO;
                for k in a..b {
                    let j = &joints[self.joints[k] as usize];
                    m += j.matrix3 * self.weights[k];
                    t += j.translation * self.weights[k];
                }
                Vec3::from(m * Vec3A::from(self.rest[i]) + t)
            })
            .collect()
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use glam::Quat;
    use prt_scene::TriangleMesh;

    /// Single-precision round-off of a blend of a few unit-size matrices.
    const TOL: f32 = 1e-5;

    /// A unit cube subdivided into a `n×n×n` point grid's surface, as an indexed mesh.
    fn box_mesh() -> TriangleMesh {
        let p: Vec<Vec3> = (0..8)
            .map(|i| Vec3::new((i & 1) as f32, ((i >> 1) & 1) as f32, ((i >> 2) & 1) as f32))
            .collect();
        let t = vec![
            [0, 2, 1],
            [1, 2, 3],
            [4, 5, 6],
            [5, 7, 6],
            [0, 1, 4],
            [1, 5, 4],
            [2, 6, 3],
            [3, 6, 7],
            [0, 4, 2],
            [2, 4, 6],
            [1, 3, 5],
            [3, 7, 5],
        ];
        TriangleMesh::from_positions_and_triangles(p, t)
    }

    fn two_joint_weights(n: usize, f: impl Fn(usize) -> f32) -> SkinWeights {
        SkinWeights {
            joints: vec![[0, 1, 0, 0]; n],
            weights: (0..n).map(|i| [1.0 - f(i), f(i), 0.0, 0.0]).collect(),
        }
    }

    #[test]
    fn identity_joints_leave_mesh_unchanged() {
        let m = box_mesh();
        let w = two_joint_weights(8, |i| i as f32 / 7.0);
        let out = skin_mesh(&m.positions, &m.normals, &w, &[Mat4::IDENTITY; 2]);
        for i in 0..8 {
            assert!((out.positions[i] - m.positions[i]).length() < TOL);
            assert!((out.normals[i] - m.normals[i]).length() < TOL);
        }
    }

    #[test]
    fn single_bone_rotation_rotates_mesh_and_keeps_normals_orthogonal() {
        let m = box_mesh();
        // Every vertex fully on joint 1, rotated about an arbitrary axis through (1,2,3).
        let w = two_joint_weights(8, |_| 1.0);
        let c = Vec3::new(1.0, 2.0, 3.0);
        let q = Quat::from_axis_angle(Vec3::new(0.3, -1.0, 0.5).normalize(), 1.1);
        let j1 = Mat4::from_translation(c) * Mat4::from_quat(q) * Mat4::from_translation(-c);
        let out = skin_mesh(&m.positions, &m.normals, &w, &[Mat4::IDENTITY, j1]);
        for i in 0..8 {
            let want = c + q * (m.positions[i] - c);
            assert!((out.positions[i] - want).length() < TOL);
            assert!((out.normals[i] - q * m.normals[i]).length() < TOL);
            assert!((out.normals[i].length() - 1.0).abs() < TOL);
        }
        // Rigid part: normals stay orthogonal to the rotated faces' edges.
        let face_normals = prt_scene::area_weighted_normals(&out.positions, &m.triangles);
        for i in 0..8 {
            assert!((face_normals[i] - out.normals[i]).length() < TOL);
        }
    }

    #[test]
    fn blended_normals_are_unit_and_rigid_regions_orthogonal_to_edges() {
        // A strip along x: vertices with x < 1 on joint 0 (identity), x > 2 on joint 1
        // (rotation by 60° about z through x = 1.5), blended in between.
        let mut pos = Vec::new();
        let mut tri = Vec::new();
        let nx = 31;
        for i in 0..nx {
            let x = 3.0 * i as f32 / (nx - 1) as f32;
            pos.push(Vec3::new(x, 0.0, 0.0));
            pos.push(Vec3::new(x, 0.0, 1.0));
            if i + 1 < nx {
                let a = 2 * i as u32;
                tri.push([a, a + 1, a + 2]);
                tri.push([a + 1, a + 3, a + 2]);
            }
        }
        let m = TriangleMesh::from_positions_and_triangles(pos, tri);
        let w = two_joint_weights(m.n_vertices(), |i| {
            ((m.positions[i].x - 1.0).clamp(0.0, 1.0)).powi(2)
                * (3.0 - 2.0 * (m.positions[i].x - 1.0).clamp(0.0, 1.0))
        });
        let c = Vec3::new(1.5, 0.0, 0.0);
        let q = Quat::from_rotation_z(std::f32::consts::FRAC_PI_3);
        let j1 = Mat4::from_translation(c) * Mat4::from_quat(q) * Mat4::from_translation(-c);
        let out = skin_mesh(&m.positions, &m.normals, &w, &[Mat4::IDENTITY, j1]);
        for t in &m.triangles {
            for &v in t {
                let v = v as usize;
                assert!((out.normals[v].length() - 1.0).abs() < TOL);
                let rigid = m.positions[v].x < 1.0 || m.positions[v].x > 2.0;
                if rigid
                    && t.iter().all(|&u| {
                        (m.positions[u as usize].x < 1.0) == (m.positions[v].x < 1.0)
                            && (m.positions[u as usize].x > 2.0) == (m.positions[v].x > 2.0)
                    })
                {
                    for &u in t {
                        let e = out.positions[u as usize] - out.positions[v];
                        assert!(
                            e.dot(out.normals[v]).abs() < 1e-4,
                            "edge not orthogonal at {v}"
                        );
                    }
                }
            }
        }
    }

    #[test]
    fn points_carried_by_skin_follow_their_bone() {
        let m = box_mesh();
        // Vertices with x = 1 belong to joint 1, x = 0 to joint 0.
        let w = two_joint_weights(8, |i| m.positions[i].x);
        let pts = [
            Vec3::new(1.1, 0.5, 0.5),
            Vec3::new(-0.1, 0.5, 0.5),
            Vec3::new(0.5, 0.5, 0.5),
        ];
        let b = bind_points_to_skin(&pts, &m.positions, &w, 2, &Neighbourhood::Nearest(4));
        assert_eq!(b.offsets, vec![0, 1, 2, 4]);
        let j1 = Mat4::from_translation(Vec3::new(0.0, 3.0, 0.0));
        let moved = b.eval(&[Mat4::IDENTITY, j1]);
        assert!((moved[0] - (pts[0] + Vec3::new(0.0, 3.0, 0.0))).length() < TOL);
        assert!((moved[1] - pts[1]).length() < TOL);
        // The centre averages all eight: half on each joint.
        assert!((moved[2] - (pts[2] + Vec3::new(0.0, 1.5, 0.0))).length() < TOL);
        // Within a radius: only the four x = 1 corners lie within 0.9 of (1.1, .5, .5).
        let b = bind_points_to_skin(
            &pts[..1],
            &m.positions,
            &w,
            2,
            &Neighbourhood::Within {
                radii: vec![0.9],
                fallback_k: 1,
            },
        );
        assert_eq!(
            (b.joints.as_slice(), b.weights.as_slice()),
            (&[1u16][..], &[1.0f32][..])
        );
    }

    #[test]
    fn animated_gltf_style_skeleton_rotates_about_its_joint_and_loops() {
        use prt_scene::{Animation, AnimationChannel, ChannelValues, Interpolation, Node, Skin};
        // Root at (0,1,0); child joint 2 units up; the child's rotation about z is animated
        // from 0 to 90° over 2 s, and the animation loops.
        let nodes = vec![
            Node {
                translation: Vec3::new(0.0, 1.0, 0.0),
                children: vec![1],
                ..Node::default()
            },
            Node {
                translation: Vec3::new(0.0, 2.0, 0.0),
                ..Node::default()
            },
        ];
        let scene = SceneGraph {
            nodes,
            roots: vec![0],
            skins: vec![Skin {
                name: None,
                joints: vec![0, 1],
                inverse_bind_matrices: vec![
                    Mat4::from_translation(-Vec3::new(0.0, 1.0, 0.0)),
                    Mat4::from_translation(-Vec3::new(0.0, 3.0, 0.0)),
                ],
            }],
            animations: vec![Animation {
                name: None,
                channels: vec![AnimationChannel {
                    node: 1,
                    interpolation: Interpolation::Linear,
                    times: vec![0.0, 2.0],
                    values: ChannelValues::Rotation(vec![
                        Quat::IDENTITY,
                        Quat::from_rotation_z(std::f32::consts::FRAC_PI_2),
                    ]),
                }],
            }],
            ..SceneGraph::default()
        };
        scene.validate().unwrap();
        for m in animated_joint_matrices(&scene, 0, None, 0.0) {
            assert!(m.abs_diff_eq(Mat4::IDENTITY, TOL));
        }
        let w = SkinWeights {
            joints: vec![[1, 0, 0, 0]],
            weights: vec![[1.0, 0.0, 0.0, 0.0]],
        };
        let p = [Vec3::new(0.0, 4.0, 0.0)];
        for t in [1.0f32, 3.0, -1.0] {
            // t = 3 and −1 wrap to 1 s: 45° about z through the joint at (0, 3, 0).
            let j = animated_joint_matrices(&scene, 0, Some(0), t);
            let out = skin_mesh(&p, &[Vec3::Y], &w, &j);
            let c = std::f32::consts::FRAC_1_SQRT_2;
            assert!(
                (out.positions[0] - Vec3::new(-c, 3.0 + c, 0.0)).length() < TOL,
                "t = {t}"
            );
            assert!((out.normals[0] - Vec3::new(-c, c, 0.0)).length() < TOL);
        }
    }
}
