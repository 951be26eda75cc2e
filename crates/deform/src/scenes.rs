//! Built-in dynamic demo scenes, each an [`AnimatedScene`] (plain data, posed by
//! [`crate::pose()`]).
//!
//! - [`moving_objects`]: several meshes moving rigidly over a ground grid on smooth
//!   periodic paths (one hops and spins in the centre, the others orbit).
//! - [`bending`]: a mesh skinned procedurally to a bone chain along its longest axis
//!   (smooth falloff weights), swaying back and forth.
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
}

impl Default for BendConfig {
    fn default() -> Self {
        Self {
            size: 1.0,
            n_bones: 3,
            max_angle_deg: 20.0,
            blend: 0.6,
            period: 4.0,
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
    let blend = blend.clamp(1e-3, 1.0);
    let mut out = SkinWeights {
        joints: Vec::with_capacity(positions.len()),
        weights: Vec::with_capacity(positions.len()),
    };
    for &p in positions {
        let u = ((p - start).dot(axis) / length * n as f32).clamp(0.0, n as f32);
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

/// A mesh skinned to a chain of `cfg.n_bones` bones along its longest axis, swaying
/// back and forth about its second-longest axis (each joint rotating by
/// `max_angle · sin(2π t/T − 0.6 k)`, a slight lag up the chain). The first bone's root
/// stays fixed, so a mesh standing on the ground keeps its base there. The skeleton is a
/// glTF-model [`SceneGraph`] with a looping animation, posed by
/// [`crate::animated_joint_matrices`] like a loaded glTF skin.
pub fn bending(name: &str, mesh: &TriangleMesh, cfg: &BendConfig) -> AnimatedScene {
    let rest = normalize_on_ground(mesh, cfg.size);
    let (a, b, lo, hi) = principal_axes(&rest);
    let axis = Vec3::AXES[a];
    let bend_axis = Vec3::AXES[b];
    let length = hi[a] - lo[a];
    let mut start = (lo + hi) / 2.0;
    start[a] = lo[a];
    let n = cfg.n_bones.max(1);
    let weights = chain_weights(&rest.positions, start, axis, length, n, cfg.blend);
    let bone = axis * (length / n as f32);
    let mut nodes = Vec::new();
    for k in 0..n {
        nodes.push(Node {
            name: Some(format!("bone{k}")),
            translation: if k == 0 { start } else { bone },
            children: if k + 1 < n { vec![k + 1] } else { vec![] },
            ..Node::default()
        });
    }
    // Rest world matrices are pure translations start + k·bone.
    let inverse_bind_matrices = (0..n)
        .map(|k| Mat4::from_translation(-(start + bone * k as f32)))
        .collect();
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
                            * (TAU * t / cfg.period - 0.6 * k as f32).sin();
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
            name: Some("sway".into()),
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
