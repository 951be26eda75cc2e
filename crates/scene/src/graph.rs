//! A small scene graph in the glTF 2.0 model: nodes with TRS transforms, meshes,
//! skins and keyframe animations.

use glam::{Mat4, Quat, Vec3};

use crate::mesh::TriangleMesh;

/// A node of the scene graph with a local translation / rotation / scale transform
/// (`local = T · R · S`, glTF 2.0 §3.5.3).
#[derive(Clone, Debug, PartialEq)]
pub struct Node {
    /// Optional name from the file.
    pub name: Option<String>,
    /// Local translation.
    pub translation: Vec3,
    /// Local rotation (unit quaternion).
    pub rotation: Quat,
    /// Local scale.
    pub scale: Vec3,
    /// Indices of child nodes in [`SceneGraph::nodes`].
    pub children: Vec<usize>,
    /// Index into [`SceneGraph::meshes`] of the mesh this node instantiates.
    pub mesh: Option<usize>,
    /// Index into [`SceneGraph::skins`] of the skin deforming this node's mesh.
    pub skin: Option<usize>,
}

impl Default for Node {
    fn default() -> Self {
        Self {
            name: None,
            translation: Vec3::ZERO,
            rotation: Quat::IDENTITY,
            scale: Vec3::ONE,
            children: Vec::new(),
            mesh: None,
            skin: None,
        }
    }
}

impl Node {
    /// `parent_from_local = T · R · S`.
    pub fn local_matrix(&self) -> Mat4 {
        Mat4::from_scale_rotation_translation(self.scale, self.rotation, self.translation)
    }
}

/// Per-vertex skinning data: up to four joints per vertex with weights summing to 1.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct SkinWeights {
    /// Indices into [`Skin::joints`] of the joints influencing each vertex.
    pub joints: Vec<[u16; 4]>,
    /// Weights of those joints, summing to 1 per vertex.
    pub weights: Vec<[f32; 4]>,
}

/// A mesh of the scene in its own (bind-pose) local space.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct SceneMesh {
    /// Optional name from the file.
    pub name: Option<String>,
    /// Geometry, all primitives of the source mesh merged.
    pub mesh: TriangleMesh,
    /// Skinning weights, one entry per vertex of `mesh`, when the source has them.
    pub skin_weights: Option<SkinWeights>,
    /// Index into [`SceneGraph::materials`] (the first triangle primitive's material), if any.
    pub material: Option<usize>,
    /// The source primitives merged into `mesh`, in order, each with its own material:
    /// primitive `k`'s vertices start at `parts[k].first_vertex` and its triangles at
    /// `parts[k].first_triangle` (both up to the next part's). Empty for a mesh built in
    /// code (one material).
    pub parts: Vec<MeshPart>,
}

/// Consecutive parts of a [`SceneMesh`] with one material ([`SceneMesh::material_runs`]).
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct MaterialRun {
    /// Its vertices in [`SceneMesh::mesh`].
    pub vertices: std::ops::Range<usize>,
    /// Its triangles (which use only its vertices).
    pub triangles: std::ops::Range<usize>,
    /// Index into [`SceneGraph::materials`], if any.
    pub material: Option<usize>,
}

/// One source primitive of a [`SceneMesh`].
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct MeshPart {
    /// Its first vertex in [`SceneMesh::mesh`].
    pub first_vertex: usize,
    /// Its first triangle in [`SceneMesh::mesh`].
    pub first_triangle: usize,
    /// Index into [`SceneGraph::materials`], if any.
    pub material: Option<usize>,
}

impl SceneMesh {
    /// The mesh cut into runs of consecutive parts of one material, in order; one run for
    /// the whole mesh when every part shares a material (or there are no parts). A part
    /// with no triangles joins the run before it (the first run, at the start), so that it
    /// neither splits a run nor makes an object of its own.
    pub fn material_runs(&self) -> Vec<MaterialRun> {
        let (nv, nt) = (self.mesh.positions.len(), self.mesh.triangles.len());
        let mut runs: Vec<MaterialRun> = Vec::new();
        for (k, p) in self.parts.iter().enumerate() {
            let next = self.parts.get(k + 1);
            let v_end = next.map_or(nv, |q| q.first_vertex);
            let t_end = next.map_or(nt, |q| q.first_triangle);
            match runs.last_mut() {
                Some(r) if r.material == p.material || t_end == p.first_triangle => {
                    r.vertices.end = v_end;
                    r.triangles.end = t_end;
                }
                Some(r) if r.triangles.is_empty() => {
                    // Only triangle-less parts so far: they open this part's run.
                    r.vertices.end = v_end;
                    r.triangles.end = t_end;
                    r.material = p.material;
                }
                _ => runs.push(MaterialRun {
                    vertices: p.first_vertex..v_end,
                    triangles: p.first_triangle..t_end,
                    material: p.material,
                }),
            }
        }
        if runs.len() <= 1 {
            return vec![MaterialRun {
                vertices: 0..nv,
                triangles: 0..nt,
                material: self.material,
            }];
        }
        runs
    }
}

/// A skeleton binding: joint nodes and their inverse bind matrices (glTF 2.0 §3.7.3).
///
/// The skinned position of a vertex is `Σ_k w_k · world[joints[j_k]] · inverse_bind_matrices[j_k] · p`
/// (the node carrying the mesh does not add its own transform).
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Skin {
    /// Optional name from the file.
    pub name: Option<String>,
    /// Node indices of the joints; [`SkinWeights::joints`] indexes this list.
    pub joints: Vec<usize>,
    /// `joint_from_mesh` bind matrices, one per joint (identity when the file has none).
    pub inverse_bind_matrices: Vec<Mat4>,
}

impl Skin {
    /// The skinning matrices `world[joint] · inverse_bind` for node world matrices `world`.
    pub fn joint_matrices(&self, world: &[Mat4]) -> Vec<Mat4> {
        self.joints
            .iter()
            .zip(&self.inverse_bind_matrices)
            .map(|(&j, ibm)| world[j] * *ibm)
            .collect()
    }
}

/// How an animation channel interpolates between keyframes (glTF 2.0 §3.11).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Interpolation {
    /// Hold the previous keyframe's value.
    Step,
    /// Linear interpolation (spherical linear for rotations).
    Linear,
    /// Cubic Hermite spline; values are stored as (in-tangent, value, out-tangent) triples.
    CubicSpline,
}

/// The keyframe values of one channel.
#[derive(Clone, Debug, PartialEq)]
pub enum ChannelValues {
    /// Node translation keyframes.
    Translation(Vec<Vec3>),
    /// Node rotation keyframes (unit quaternions).
    Rotation(Vec<Quat>),
    /// Node scale keyframes.
    Scale(Vec<Vec3>),
}

/// One animated property of one node.
#[derive(Clone, Debug, PartialEq)]
pub struct AnimationChannel {
    /// Target node index in [`SceneGraph::nodes`].
    pub node: usize,
    /// Keyframe interpolation.
    pub interpolation: Interpolation,
    /// Keyframe times in seconds, strictly increasing.
    pub times: Vec<f32>,
    /// Values: one per time, or three per time for [`Interpolation::CubicSpline`].
    pub values: ChannelValues,
}

impl AnimationChannel {
    /// Keyframe segment `(k, s)` for time `t`: `t` lies between `times[k]` and `times[k+1]`
    /// at fraction `s ∈ [0,1]`; times outside the range clamp to the ends.
    fn segment(&self, t: f32) -> (usize, usize, f32, f32) {
        let n = self.times.len();
        if n < 2 || t <= self.times[0] {
            return (0, 0, 0.0, 0.0);
        }
        if t >= self.times[n - 1] {
            return (n - 1, n - 1, 0.0, 0.0);
        }
        let k = self.times.partition_point(|&x| x <= t) - 1;
        let dt = self.times[k + 1] - self.times[k];
        (k, k + 1, (t - self.times[k]) / dt, dt)
    }

    /// Applies the channel's value at time `t` to `node` (glTF 2.0 Appendix C).
    pub fn apply(&self, t: f32, node: &mut Node) {
        if self.times.is_empty() {
            return;
        }
        let (k0, k1, s, dt) = self.segment(t);
        let cubic = self.interpolation == Interpolation::CubicSpline;
        // For cubic splines, keyframe k stores [in-tangent, value, out-tangent] at 3k..3k+3.
        let idx = |k: usize| if cubic { 3 * k + 1 } else { k };
        fn hermite<T>(p0: T, m0: T, p1: T, m1: T, s: f32, dt: f32) -> T
        where
            T: std::ops::Mul<f32, Output = T> + std::ops::Add<Output = T>,
        {
            let (s2, s3) = (s * s, s * s * s);
            p0 * (2.0 * s3 - 3.0 * s2 + 1.0)
                + m0 * ((s3 - 2.0 * s2 + s) * dt)
                + p1 * (-2.0 * s3 + 3.0 * s2)
                + m1 * ((s3 - s2) * dt)
        }
        match &self.values {
            ChannelValues::Translation(v) | ChannelValues::Scale(v) => {
                let value = match self.interpolation {
                    Interpolation::Step => v[idx(k0)],
                    Interpolation::Linear => v[k0].lerp(v[k1], s),
                    Interpolation::CubicSpline => hermite(
                        v[3 * k0 + 1],
                        v[3 * k0 + 2],
                        v[3 * k1 + 1],
                        v[3 * k1],
                        s,
                        dt,
                    ),
                };
                if matches!(self.values, ChannelValues::Translation(_)) {
                    node.translation = value;
                } else {
                    node.scale = value;
                }
            }
            ChannelValues::Rotation(v) => {
                node.rotation = match self.interpolation {
                    Interpolation::Step => v[idx(k0)],
                    Interpolation::Linear => v[k0].slerp(v[k1], s),
                    Interpolation::CubicSpline => hermite(
                        v[3 * k0 + 1],
                        v[3 * k0 + 2],
                        v[3 * k1 + 1],
                        v[3 * k1],
                        s,
                        dt,
                    )
                    .normalize(),
                };
            }
        }
    }

    fn n_values(&self) -> usize {
        match &self.values {
            ChannelValues::Translation(v) | ChannelValues::Scale(v) => v.len(),
            ChannelValues::Rotation(v) => v.len(),
        }
    }
}

/// A named set of channels played together.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Animation {
    /// Optional name from the file.
    pub name: Option<String>,
    /// The animated properties.
    pub channels: Vec<AnimationChannel>,
}

impl Animation {
    /// The last keyframe time over all channels (0 for an empty animation).
    pub fn duration(&self) -> f32 {
        self.channels
            .iter()
            .filter_map(|c| c.times.last().copied())
            .fold(0.0, f32::max)
    }
}

/// A scene graph: nodes, the meshes they instantiate, skins and animations.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct SceneGraph {
    /// All nodes.
    pub nodes: Vec<Node>,
    /// Root nodes of the displayed scene.
    pub roots: Vec<usize>,
    /// Meshes, in their local space.
    pub meshes: Vec<SceneMesh>,
    /// Skins.
    pub skins: Vec<Skin>,
    /// Animations.
    pub animations: Vec<Animation>,
    /// Materials the meshes refer to.
    pub materials: Vec<crate::Material>,
}

impl SceneGraph {
    /// Checks indices (children, meshes, skins, joints, channel targets), that every node
    /// has at most one parent and the graph has no cycle, and that every mesh validates.
    pub fn validate(&self) -> Result<(), String> {
        let n = self.nodes.len();
        let mut parent = vec![usize::MAX; n];
        for (i, node) in self.nodes.iter().enumerate() {
            for &c in &node.children {
                if c >= n {
                    return Err(format!("node {i} has child {c} but there are {n} nodes"));
                }
                if parent[c] != usize::MAX {
                    return Err(format!("node {c} has two parents ({} and {i})", parent[c]));
                }
                parent[c] = i;
            }
            if let Some(m) = node.mesh
                && m >= self.meshes.len()
            {
                return Err(format!(
                    "node {i} uses mesh {m} but there are {}",
                    self.meshes.len()
                ));
            }
            if let Some(s) = node.skin
                && s >= self.skins.len()
            {
                return Err(format!(
                    "node {i} uses skin {s} but there are {}",
                    self.skins.len()
                ));
            }
        }
        // A cycle is a set of nodes each with a parent that never reaches a root.
        for start in 0..n {
            let mut cur = start;
            let mut steps = 0;
            while parent[cur] != usize::MAX {
                cur = parent[cur];
                steps += 1;
                if steps > n {
                    return Err(format!("node {start} is part of a cycle"));
                }
            }
        }
        if let Some(&r) = self.roots.iter().find(|&&r| r >= n) {
            return Err(format!("root {r} but there are {n} nodes"));
        }
        for (k, m) in self.meshes.iter().enumerate() {
            m.mesh.validate().map_err(|e| format!("mesh {k}: {e}"))?;
            if let Some(i) = m.material
                && i >= self.materials.len()
            {
                return Err(format!(
                    "mesh {k} uses material {i} but there are {} materials",
                    self.materials.len()
                ));
            }
            if let Some(w) = &m.skin_weights
                && (w.joints.len() != m.mesh.n_vertices() || w.weights.len() != m.mesh.n_vertices())
            {
                return Err(format!(
                    "mesh {k}: skin weights do not match {} vertices",
                    m.mesh.n_vertices()
                ));
            }
        }
        for (k, s) in self.skins.iter().enumerate() {
            if s.inverse_bind_matrices.len() != s.joints.len() {
                return Err(format!(
                    "skin {k}: {} inverse bind matrices for {} joints",
                    s.inverse_bind_matrices.len(),
                    s.joints.len()
                ));
            }
            if let Some(&j) = s.joints.iter().find(|&&j| j >= n) {
                return Err(format!("skin {k}: joint node {j} but there are {n} nodes"));
            }
        }
        for (i, node) in self.nodes.iter().enumerate() {
            if let (Some(s), Some(m)) = (node.skin, node.mesh)
                && let Some(w) = &self.meshes[m].skin_weights
            {
                let nj = self.skins[s].joints.len();
                if let Some(j) = w.joints.iter().flatten().find(|&&j| j as usize >= nj) {
                    return Err(format!(
                        "node {i}: mesh {m} uses joint {j} but skin {s} has {nj}"
                    ));
                }
            }
        }
        for (a, anim) in self.animations.iter().enumerate() {
            for (c, ch) in anim.channels.iter().enumerate() {
                if ch.node >= n {
                    return Err(format!(
                        "animation {a} channel {c} targets node {} of {n}",
                        ch.node
                    ));
                }
                let per = if ch.interpolation == Interpolation::CubicSpline {
                    3
                } else {
                    1
                };
                if ch.n_values() != per * ch.times.len() {
                    return Err(format!(
                        "animation {a} channel {c}: {} values for {} keyframes",
                        ch.n_values(),
                        ch.times.len()
                    ));
                }
                if ch
                    .times
                    .windows(2)
                    .any(|w| w[0].partial_cmp(&w[1]) != Some(std::cmp::Ordering::Less))
                    || ch.times.iter().any(|t| !t.is_finite())
                {
                    return Err(format!(
                        "animation {a} channel {c}: keyframe times not strictly increasing"
                    ));
                }
            }
        }
        Ok(())
    }

    /// World matrices (`world_from_node`) of all nodes for the given local transforms.
    /// Nodes unreachable from [`SceneGraph::roots`] are placed as if they were roots.
    /// Assumes a valid (acyclic) graph.
    pub fn world_matrices_of(&self, nodes: &[Node]) -> Vec<Mat4> {
        let n = nodes.len();
        let mut world = vec![Mat4::IDENTITY; n];
        let mut has_parent = vec![false; n];
        for node in nodes {
            for &c in &node.children {
                has_parent[c] = true;
            }
        }
        let mut stack: Vec<(usize, Mat4)> = (0..n)
            .filter(|&i| !has_parent[i])
            .map(|i| (i, Mat4::IDENTITY))
            .collect();
        while let Some((i, parent)) = stack.pop() {
            world[i] = parent * nodes[i].local_matrix();
            for &c in &nodes[i].children {
                stack.push((c, world[i]));
            }
        }
        world
    }

    /// World matrices of all nodes at rest (no animation).
    pub fn world_matrices(&self) -> Vec<Mat4> {
        self.world_matrices_of(&self.nodes)
    }

    /// The nodes posed by `animation` at time `t` (seconds).
    pub fn posed_nodes(&self, animation: usize, t: f32) -> Vec<Node> {
        let mut nodes = self.nodes.clone();
        for ch in &self.animations[animation].channels {
            ch.apply(t, &mut nodes[ch.node]);
        }
        nodes
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Parts of one material merge into one run; a part without triangles joins the run
    /// before it (or, first, the next one) instead of splitting a run or making its own.
    #[test]
    fn material_runs_merge_parts_and_absorb_empty_ones() {
        let positions = vec![Vec3::ZERO; 9];
        let mesh = crate::TriangleMesh::from_positions_and_triangles(
            positions,
            vec![[0, 1, 2], [6, 7, 8]],
        );
        let part = |v, t, m| MeshPart {
            first_vertex: v,
            first_triangle: t,
            material: Some(m),
        };
        let run = |v: std::ops::Range<usize>, t: std::ops::Range<usize>, m| MaterialRun {
            vertices: v,
            triangles: t,
            material: Some(m),
        };
        let mut sm = SceneMesh {
            mesh,
            material: Some(0),
            parts: vec![part(0, 0, 0), part(3, 1, 1), part(6, 1, 0)],
            ..SceneMesh::default()
        };
        assert_eq!(sm.material_runs(), [run(0..9, 0..2, 0)]);
        sm.parts = vec![part(0, 0, 1), part(3, 0, 0), part(6, 1, 2)];
        sm.mesh.triangles = vec![[3, 4, 5], [6, 7, 8]];
        assert_eq!(sm.material_runs(), [run(0..6, 0..1, 0), run(6..9, 1..2, 2)]);
        sm.parts = vec![part(0, 0, 0), part(3, 1, 2)];
        sm.mesh.triangles = vec![[0, 1, 2], [3, 4, 5]];
        assert_eq!(sm.material_runs(), [run(0..3, 0..1, 0), run(3..9, 1..2, 2)]);
    }

    /// Single-precision round-off for a few matrix products.
    const TOL: f32 = 1e-5;

    fn two_node_scene() -> SceneGraph {
        let parent = Node {
            translation: Vec3::new(1.0, 0.0, 0.0),
            children: vec![1],
            ..Node::default()
        };
        let child = Node {
            rotation: Quat::from_rotation_y(std::f32::consts::FRAC_PI_2),
            translation: Vec3::new(0.0, 2.0, 0.0),
            ..Node::default()
        };
        let times = vec![0.0, 1.0];
        let anim = Animation {
            name: None,
            channels: vec![AnimationChannel {
                node: 0,
                interpolation: Interpolation::Linear,
                times,
                values: ChannelValues::Translation(vec![Vec3::ZERO, Vec3::new(0.0, 0.0, 4.0)]),
            }],
        };
        SceneGraph {
            nodes: vec![parent, child],
            roots: vec![0],
            animations: vec![anim],
            ..SceneGraph::default()
        }
    }

    #[test]
    fn world_matrices_compose_parent_first() {
        let s = two_node_scene();
        s.validate().unwrap();
        let w = s.world_matrices();
        // The child's local +Z is rotated to +X, then offset by (1, 2, 0).
        let p = w[1].transform_point3(Vec3::Z);
        assert!((p - Vec3::new(2.0, 2.0, 0.0)).length() < TOL, "{p}");
    }

    #[test]
    fn linear_and_step_channels_interpolate() {
        let mut s = two_node_scene();
        let posed = s.posed_nodes(0, 0.25);
        assert!((posed[0].translation - Vec3::new(0.0, 0.0, 1.0)).length() < TOL);
        let posed = s.posed_nodes(0, 7.0); // clamps to the last keyframe
        assert!((posed[0].translation - Vec3::new(0.0, 0.0, 4.0)).length() < TOL);
        s.animations[0].channels[0].interpolation = Interpolation::Step;
        let posed = s.posed_nodes(0, 0.99);
        assert!(posed[0].translation.length() < TOL);
        assert_eq!(s.animations[0].duration(), 1.0);
    }

    #[test]
    fn rotation_channel_slerps() {
        let ch = AnimationChannel {
            node: 0,
            interpolation: Interpolation::Linear,
            times: vec![0.0, 2.0],
            values: ChannelValues::Rotation(vec![
                Quat::IDENTITY,
                Quat::from_rotation_y(std::f32::consts::PI / 2.0),
            ]),
        };
        let mut node = Node::default();
        ch.apply(1.0, &mut node);
        let want = Quat::from_rotation_y(std::f32::consts::PI / 4.0);
        assert!(node.rotation.angle_between(want) < 1e-4);
    }

    #[test]
    fn cubic_spline_with_zero_tangents_hits_keyframes() {
        let ch = AnimationChannel {
            node: 0,
            interpolation: Interpolation::CubicSpline,
            times: vec![0.0, 1.0],
            values: ChannelValues::Scale(vec![
                Vec3::ZERO,
                Vec3::ONE,
                Vec3::ZERO,
                Vec3::ZERO,
                Vec3::splat(3.0),
                Vec3::ZERO,
            ]),
        };
        let mut node = Node::default();
        ch.apply(0.5, &mut node);
        assert!((node.scale - Vec3::splat(2.0)).length() < TOL); // symmetric Hermite midpoint
    }

    #[test]
    fn validate_rejects_cycles_and_bad_indices() {
        let mut s = two_node_scene();
        s.nodes[1].children.push(0);
        assert!(
            s.validate().unwrap_err().contains("two parents")
                || s.validate().unwrap_err().contains("cycle")
        );
        let mut s = two_node_scene();
        s.nodes[1].children.push(1);
        assert!(s.validate().is_err());
        let mut s = two_node_scene();
        s.animations[0].channels[0].node = 9;
        assert!(s.validate().unwrap_err().contains("node 9"));
    }

    #[test]
    fn skin_joint_matrices_are_identity_at_bind_pose() {
        let mut s = two_node_scene();
        let w = s.world_matrices();
        s.skins.push(Skin {
            name: None,
            joints: vec![0, 1],
            inverse_bind_matrices: vec![w[0].inverse(), w[1].inverse()],
        });
        s.validate().unwrap();
        for m in s.skins[0].joint_matrices(&w) {
            assert!(m.abs_diff_eq(Mat4::IDENTITY, TOL));
        }
    }
}
