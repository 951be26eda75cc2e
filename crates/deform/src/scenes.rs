//! Built-in dynamic demo scenes, each an [`AnimatedScene`] (plain data, posed by
//! [`crate::pose()`]).
//!
//! - [`moving_objects`]: several meshes moving rigidly over a ground grid on smooth
//!   periodic paths (one hops and spins in the centre, the others orbit).
//! - [`bending`]: a mesh skinned procedurally to a bone chain along its longest axis
//!   (smooth falloff weights): a rigid root bone (the body) and bones above it that curl
//!   about the shortest axis like a trunk.
//! - [`mvc_deform`]: a mesh deformed without a skeleton by an analytic twist-and-wave field;
//!   points (sphere centres) are carried by mean value coordinates bound to the mesh.
//!
//! The scenes take already loaded meshes (this crate does no IO); [`DEMO_MESHES`] names
//! the shipped assets. Every scene is periodic with period [`AnimatedScene::period`].

use std::f32::consts::TAU;

use glam::{Mat4, Quat, Vec3};
use prt_scene::{
    AnimatedScene, Animation, AnimationChannel, ChannelValues, Interpolation, Material, Motion,
    Node, PathInterpolation, RigidKey, RigidTrack, SceneGraph, SceneObject, Skin, SkinWeights,
    SkinnedRig, TriangleMesh, WaveField,
};

/// The meshes the demo scenes are built from, relative to the repository root
/// (`assets/LICENSES.md` gives their origins): bunny, teapot (open surface), elephant.
pub const DEMO_MESHES: [&str; 3] = [
    "assets/meshes/bunny_1839v.obj",
    "assets/meshes/teapot_792v.obj",
    "assets/meshes/elephant.off",
];

/// The mesh scaled uniformly so its largest bounding-box extent is `size`, centred in x and
/// z, resting on the plane y = 0. Normals are unchanged (uniform scale).
pub fn normalize_on_ground(mesh: &TriangleMesh, size: f32) -> TriangleMesh {
    let (lo, hi) = mesh.bounding_box().unwrap_or((Vec3::ZERO, Vec3::ONE));
    let ext = (hi - lo).max_element().max(f32::MIN_POSITIVE);
    let s = size / ext;
    let anchor = Vec3::new((lo.x + hi.x) / 2.0, lo.y, (lo.z + hi.z) / 2.0);
    let mut out = mesh.clone();
    for p in &mut out.positions {
        *p = (*p - anchor) * s;
    }
    out
}

/// A closed, outward-oriented capsule along +Y from y = 0 to y = `length` + 2·`radius`:
/// a cylinder of `n_along` segments between two hemispherical caps of `n_cap` rings,
/// `n_around` vertices per ring. `capsule_mesh(0.25, 1.5, 48, 40, 12)` has 3,074 vertices.
pub fn capsule_mesh(
    radius: f32,
    length: f32,
    n_around: usize,
    n_along: usize,
    n_cap: usize,
) -> TriangleMesh {
    let (n_around, n_along, n_cap) = (n_around.max(3), n_along.max(1), n_cap.max(1));
    // Rings from bottom to top: (height, ring radius).
    let mut rings = Vec::new();
    for k in 1..=n_cap {
        let a = std::f32::consts::FRAC_PI_2 * (1.0 - k as f32 / n_cap as f32); // below equator
        rings.push((radius - radius * a.sin(), radius * a.cos()));
    }
    for k in 1..n_along {
        rings.push((radius + length * k as f32 / n_along as f32, radius));
    }
    for k in 0..n_cap {
        let a = std::f32::consts::FRAC_PI_2 * k as f32 / n_cap as f32;
        rings.push((radius + length + radius * a.sin(), radius * a.cos()));
    }
    let top_y = length + 2.0 * radius;
    let mut p = vec![Vec3::ZERO];
    for &(y, r) in &rings {
        for i in 0..n_around {
            let ph = TAU * i as f32 / n_around as f32;
            p.push(Vec3::new(r * ph.cos(), y, -r * ph.sin()));
        }
    }
    p.push(Vec3::new(0.0, top_y, 0.0));
    let ring = |j: usize, i: usize| (1 + j * n_around + i % n_around) as u32;
    let n_rings = rings.len();
    let last = (p.len() - 1) as u32;
    let mut t = Vec::new();
    for i in 0..n_around {
        // Bottom fan seen from below (−Y): counter-clockwise there.
        t.push([0, ring(0, i + 1), ring(0, i)]);
        t.push([last, ring(n_rings - 1, i), ring(n_rings - 1, i + 1)]);
    }
    for j in 0..n_rings - 1 {
        for i in 0..n_around {
            t.push([ring(j, i), ring(j, i + 1), ring(j + 1, i + 1)]);
            t.push([ring(j, i), ring(j + 1, i + 1), ring(j + 1, i)]);
        }
    }
    TriangleMesh::from_positions_and_triangles(p, t)
}

/// Settings of [`moving_objects`].
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct MovingObjectsConfig {
    /// Largest extent of each object after normalisation.
    pub object_size: f32,
    /// Radius step between orbits (object `k` orbits at `k · orbit_step`).
    pub orbit_step: f32,
    /// Height of the centre object's hops.
    pub hop_height: f32,
    /// Scene period in seconds.
    pub period: f32,
    /// Ground grid cells per side.
    pub ground_cells: usize,
}

impl Default for MovingObjectsConfig {
    fn default() -> Self {
        Self {
            object_size: 1.0,
            orbit_step: 1.6,
            hop_height: 0.6,
            period: 8.0,
            ground_cells: 64,
        }
    }
}

/// Keys per period of the demo tracks: 64 keys put consecutive rotations 5.6° apart, and
/// Catmull–Rom translations stay within 1e-4 of the circle.
const TRACK_KEYS: usize = 64;

/// Several meshes moving over a ground grid: object 0 hops and spins in the centre,
/// object `k ≥ 1` orbits at radius `k · orbit_step` (alternating directions), facing along
/// its path. Orbits are far enough apart that objects of size `object_size ≤ orbit_step / √2`
/// never touch. The ground is the last object, `Motion::Static`, sized to hold the orbits.
pub fn moving_objects(
    meshes: &[(String, TriangleMesh)],
    cfg: &MovingObjectsConfig,
) -> AnimatedScene {
    let period = cfg.period;
    let mut objects = Vec::new();
    for (k, (name, mesh)) in meshes.iter().enumerate() {
        let rest = normalize_on_ground(mesh, cfg.object_size);
        let radius = k as f32 * cfg.orbit_step;
        let dir = if k % 2 == 0 { 1.0 } else { -1.0 };
        let keys = (0..TRACK_KEYS)
            .map(|i| {
                let f = i as f32 / TRACK_KEYS as f32;
                let a = dir * TAU * f;
                let (translation, rotation) = if k == 0 {
                    // Two hops per period, (1 − cos)/2 keeps it above the ground; one turn.
                    let y = cfg.hop_height * 0.5 * (1.0 - (2.0 * TAU * f).cos());
                    (Vec3::new(0.0, y, 0.0), Quat::from_rotation_y(a))
                } else {
                    // Counter-clockwise seen from +Y for dir = 1; heading along the tangent.
                    (
                        Vec3::new(radius * a.cos(), 0.0, -radius * a.sin()),
                        Quat::from_rotation_y(a),
                    )
                };
                RigidKey {
                    time: period * f,
                    translation,
                    rotation,
                }
            })
            .collect();
        objects.push(SceneObject {
            name: name.clone(),
            mesh: rest,
            material: Material::default(),
            motion: Motion::Rigid(RigidTrack {
                keys,
                period: Some(period),
                interpolation: PathInterpolation::CatmullRom,
                scale: 1.0,
            }),
        });
    }
    let reach = (meshes.len().max(1) - 1) as f32 * cfg.orbit_step + cfg.object_size * 1.5;
    objects.push(SceneObject {
        name: "ground".into(),
        mesh: prt_scene::ground_grid(Vec3::ZERO, reach.max(2.0), cfg.ground_cells),
        material: Material::default(),
        motion: Motion::Static,
    });
    AnimatedScene {
        name: "moving_objects".into(),
        objects,
        period,
        textures: Vec::new(),
    }
}

/// The scenes of the `prt shexp` demo.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum DemoScene {
    /// [`moving_objects`] of the three demo meshes on closer orbits (they shadow each
    /// other), the centre object spinning on the ground instead of hopping.
    MovingObjects,
    /// [`bending`] of the elephant: its raised trunk curls.
    Bending,
    /// [`mvc_deform`] of the elephant.
    MvcDeform,
}

impl DemoScene {
    /// The file names (under `assets/meshes/`) of the meshes the scene is built from.
    pub fn mesh_files(self) -> &'static [&'static str] {
        match self {
            DemoScene::MovingObjects => &["bunny_1839v.obj", "teapot_792v.obj", "elephant.off"],
            DemoScene::Bending | DemoScene::MvcDeform => &["elephant.off"],
        }
    }

    /// The scene from the loaded [`DemoScene::mesh_files`] (`(name, mesh)`, same order);
    /// scenes of one object get a 128-cell ground ([`add_ground`]).
    pub fn build(self, meshes: &[(String, TriangleMesh)]) -> AnimatedScene {
        let first = || meshes.first().map(|m| (m.0.as_str(), &m.1));
        let mut scene = match (self, first()) {
            (DemoScene::MovingObjects, _) | (_, None) => moving_objects(
                meshes,
                &MovingObjectsConfig {
                    object_size: 0.75,
                    orbit_step: 1.1,
                    hop_height: 0.0,
                    ground_cells: 96,
                    ..MovingObjectsConfig::default()
                },
            ),
            (DemoScene::Bending, Some((n, m))) => bending(n, m, &BendConfig::default()),
            (DemoScene::MvcDeform, Some((n, m))) => mvc_deform(n, m, &BendConfig::default()),
        };
        add_ground(&mut scene, 128);
        scene
    }
}

/// Adds a ground to a scene that has no static object: a [`prt_scene::ground_grid`] in the
/// plane y = 0 of half side 1.5 × the first object's largest extent, `n_cells²` quads
/// (the demos put meshes on the ground with [`normalize_on_ground`]). Returns whether it did.
pub fn add_ground(scene: &mut AnimatedScene, n_cells: usize) -> bool {
    if scene.has_static_object() {
        return false;
    }
    let (lo, hi) = scene
        .objects
        .first()
        .and_then(|o| o.mesh.bounding_box())
        .unwrap_or((-Vec3::ONE, Vec3::ONE));
    scene.objects.push(SceneObject {
        name: "ground".into(),
        mesh: prt_scene::ground_grid(Vec3::ZERO, 1.5 * (hi - lo).max_element(), n_cells),
        material: Material::default(),
        motion: Motion::Static,
    });
    true
}

/// Settings of [`bending`] and [`mvc_deform`].
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct BendConfig {
    /// Largest extent of the mesh after normalisation.
    pub size: f32,
    /// Bones in the chain (2–3 in the demo).
    pub n_bones: usize,
    /// Peak rotation of each joint, degrees.
    pub max_angle_deg: f32,
    /// Width of the blend between neighbouring bones, as a fraction of a bone's length (≤ 1).
    pub blend: f32,
    /// Period in seconds.
    pub period: f32,
    /// Fraction of the chain's length, from its base, that the rigid root bone covers in
    /// [`bending`] (the body; the bones above it curl like a trunk). [`mvc_deform`] ignores it.
    pub root_fraction: f32,
}

impl Default for BendConfig {
    fn default() -> Self {
        Self {
            size: 1.0,
            n_bones: 4,
            max_angle_deg: 20.0,
            blend: 0.6,
            period: 4.0,
            root_fraction: 0.55,
        }
    }
}

/// The longest and second-longest bounding-box axes of a mesh, and the box.
fn principal_axes(mesh: &TriangleMesh) -> (usize, usize, Vec3, Vec3) {
    let (lo, hi) = mesh.bounding_box().unwrap_or((Vec3::ZERO, Vec3::ONE));
    let e = hi - lo;
    let mut ax = [0usize, 1, 2];
    ax.sort_by(|&a, &b| e[b].total_cmp(&e[a]));
    (ax[0], ax[1], lo, hi)
}

fn smoothstep(x: f32) -> f32 {
    let x = x.clamp(0.0, 1.0);
    x * x * (3.0 - 2.0 * x)
}

/// Smooth-falloff skin weights for a chain of `n` equal bones along `axis` from `start`
/// over `length`: bone `k` covers `s ∈ [k/n, (k+1)/n]`; across each joint the weight moves
/// from one bone to the next by a smoothstep over `blend` of a bone's length. At most two
/// bones per vertex, weights ≥ 0 summing to 1.
pub fn chain_weights(
    positions: &[Vec3],
    start: Vec3,
    axis: Vec3,
    length: f32,
    n: usize,
    blend: f32,
) -> SkinWeights {
    let n = n.max(1);
    chain_weights_at(
        positions
            .iter()
            .map(|&p| (p - start).dot(axis) / length * n as f32),
        n,
        blend,
    )
}

/// [`chain_weights`] from each vertex's chain parameter `u ∈ [0, n]` (bone `k` covers
/// `[k, k + 1]`).
fn chain_weights_at(u: impl Iterator<Item = f32>, n: usize, blend: f32) -> SkinWeights {
    let n = n.max(1);
    let blend = blend.clamp(1e-3, 1.0);
    let mut out = SkinWeights {
        joints: Vec::new(),
        weights: Vec::new(),
    };
    for u in u {
        let u = u.clamp(0.0, n as f32);
        if n == 1 {
            out.joints.push([0, 0, 0, 0]);
            out.weights.push([1.0, 0.0, 0.0, 0.0]);
            continue;
        }
        // The interior joint nearest u (between bones j−1 and j) decides the blend.
        let j = (u.round() as usize).clamp(1, n - 1);
        let f = smoothstep((u - (j as f32 - blend / 2.0)) / blend);
        out.joints.push([(j - 1) as u16, j as u16, 0, 0]);
        out.weights.push([1.0 - f, f, 0.0, 0.0]);
    }
    out
}

/// The centroid of the vertices within `half_width` of the plane `s = (p − start)·axis`
/// (projected into that plane), or the point on the axis when none is that close.
fn slice_centroid(positions: &[Vec3], start: Vec3, axis: Vec3, s: f32, half_width: f32) -> Vec3 {
    let (sum, n) = positions
        .iter()
        .filter(|p| ((**p - start).dot(axis) - s).abs() <= half_width)
        .fold((Vec3::ZERO, 0u32), |(acc, n), p| (acc + *p, n + 1));
    let on_axis = start + axis * s;
    if n == 0 {
        return on_axis;
    }
    let c = sum / n as f32;
    c - axis * (c - start).dot(axis) + axis * s
}

/// A mesh skinned to a chain of `cfg.n_bones` bones along its longest axis, bending like a
/// trunk: the root bone (the first `root_fraction` of the chain from its base: the body)
/// stays fixed, so a mesh standing on the ground keeps its feet there, and the bones above
/// it curl about the mesh's shortest axis, each joint by `max_angle · (1 − cos(2π t/T −
/// 0.5 k))/2` (one way and back, a slight lag up the chain; a curl, not a sway about the
/// chain's own axis). Joints sit at the centroids of the vertex slices at their heights, so
/// the chain follows the limb (for the elephant, its raised trunk). The skeleton is a
/// glTF-model [`SceneGraph`] with a looping animation, posed by
/// [`crate::animated_joint_matrices`] like a loaded glTF skin.
pub fn bending(name: &str, mesh: &TriangleMesh, cfg: &BendConfig) -> AnimatedScene {
    let rest = normalize_on_ground(mesh, cfg.size);
    let (lo, hi) = rest.bounding_box().unwrap_or((Vec3::ZERO, Vec3::ONE));
    let e = hi - lo;
    let mut ax = [0usize, 1, 2];
    ax.sort_by(|&a, &b| e[b].total_cmp(&e[a]));
    let axis = Vec3::AXES[ax[0]];
    let bend_axis = Vec3::AXES[ax[2]];
    let length = e[ax[0]];
    let mut start = (lo + hi) / 2.0;
    start[ax[0]] = lo[ax[0]];
    let n = cfg.n_bones.max(1);
    let f = if n > 1 {
        cfg.root_fraction.clamp(0.05, 0.95)
    } else {
        1.0
    };
    // Joint k ≥ 1 at chain parameter f + (1 − f)(k − 1)/(n − 1).
    let joint_s = |k: usize| {
        if k == 0 {
            0.0
        } else {
            length * (f + (1.0 - f) * (k - 1) as f32 / (n - 1).max(1) as f32)
        }
    };
    let joints: Vec<Vec3> = (0..n)
        .map(|k| {
            if k == 0 {
                start
            } else {
                slice_centroid(&rest.positions, start, axis, joint_s(k), 0.03 * length)
            }
        })
        .collect();
    // Chain parameter u ∈ [0, n]: the root bone covers [0, f], the others share the rest.
    let u_of = |p: Vec3| {
        let s = ((p - start).dot(axis) / length).clamp(0.0, 1.0);
        if n == 1 || s <= f {
            s / f
        } else {
            1.0 + (s - f) / (1.0 - f) * (n - 1) as f32
        }
    };
    let weights = chain_weights_at(rest.positions.iter().map(|&p| u_of(p)), n, cfg.blend);
    let mut nodes = Vec::new();
    for k in 0..n {
        nodes.push(Node {
            name: Some(format!("bone{k}")),
            translation: if k == 0 {
                joints[0]
            } else {
                joints[k] - joints[k - 1]
            },
            children: if k + 1 < n { vec![k + 1] } else { vec![] },
            ..Node::default()
        });
    }
    // Rest world matrices are pure translations to the joints.
    let inverse_bind_matrices = joints.iter().map(|j| Mat4::from_translation(-*j)).collect();
    let n_keys = TRACK_KEYS;
    let times: Vec<f32> = (0..=n_keys)
        .map(|i| cfg.period * i as f32 / n_keys as f32)
        .collect();
    let channels = (1..n)
        .map(|k| AnimationChannel {
            node: k,
            interpolation: Interpolation::Linear,
            times: times.clone(),
            values: ChannelValues::Rotation(
                times
                    .iter()
                    .map(|&t| {
                        let ang = cfg.max_angle_deg.to_radians()
                            * 0.5
                            * (1.0 - (TAU * t / cfg.period - 0.5 * (k - 1) as f32).cos());
                        Quat::from_axis_angle(bend_axis, ang)
                    })
                    .collect(),
            ),
        })
        .collect();
    let skeleton = SceneGraph {
        nodes,
        roots: vec![0],
        skins: vec![Skin {
            name: Some("chain".into()),
            joints: (0..n).collect(),
            inverse_bind_matrices,
        }],
        animations: vec![Animation {
            name: Some("curl".into()),
            channels,
        }],
        ..SceneGraph::default()
    };
    debug_assert!(skeleton.validate().is_ok());
    AnimatedScene {
        name: "bending".into(),
        objects: vec![SceneObject {
            name: name.into(),
            mesh: rest,
            material: Material::default(),
            motion: Motion::Skinned(SkinnedRig {
                skeleton,
                skin: 0,
                animation: Some(0),
                weights,
            }),
        }],
        period: cfg.period,
        textures: Vec::new(),
    }
}

/// The mesh deformed without a skeleton by a [`WaveField`] along its longest axis (twist of
/// `max_angle` and a sideways wave of amplitude 0.15 of its length along its second axis);
/// points are carried by mean value coordinates ([`crate::bind_points`]).
pub fn mvc_deform(name: &str, mesh: &TriangleMesh, cfg: &BendConfig) -> AnimatedScene {
    let rest = normalize_on_ground(mesh, cfg.size);
    let (a, b, lo, hi) = principal_axes(&rest);
    let mut origin = (lo + hi) / 2.0;
    origin[a] = lo[a];
    let field = WaveField {
        origin,
        axis: Vec3::AXES[a],
        length: hi[a] - lo[a],
        side: Vec3::AXES[b],
        twist: cfg.max_angle_deg.to_radians(),
        wave: 0.15,
        period: cfg.period,
    };
    AnimatedScene {
        name: "mvc_deform".into(),
        objects: vec![SceneObject {
            name: name.into(),
            mesh: rest,
            material: Material::default(),
            motion: Motion::Field(field),
        }],
        period: cfg.period,
        textures: Vec::new(),
    }
}
