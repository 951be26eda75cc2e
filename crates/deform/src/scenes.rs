//! Built-in dynamic demo scenes: plain data plus per-frame pose functions.
//!
//! - [`moving_objects`]: several meshes moving rigidly over a ground grid on smooth
//!   periodic paths (one hops and spins in the centre, the others orbit).
//! - [`bending`]: a mesh skinned procedurally to a bone chain along its longest axis
//!   (smooth falloff weights), swaying back and forth.
//! - [`mvc_deform`]: a mesh deformed without a skeleton by an analytic twist-and-wave field;
//!   points (sphere centres) are carried by mean value coordinates bound to the mesh.
//!
//! The scenes take already loaded meshes (this crate does no IO); [`DEMO_MESHES`] names
//! the shipped assets. Every scene is periodic with period [`DemoScene::period`].

use std::f32::consts::TAU;

use glam::{Mat3A, Mat4, Quat, Vec3, Vec3A};
use prt_scene::{
    Animation, AnimationChannel, ChannelValues, Interpolation, Node, Scene, Skin, SkinWeights,
    TriangleMesh,
};
use rayon::prelude::*;

use crate::PosedMesh;
use crate::mvc::{MvcBinding, MvcStorage, bind_mvc};
use crate::rigid::{
    CHUNK, PathInterpolation, RigidKey, RigidTrack, max_stretch, transform_mesh, transform_normal,
};
use crate::skin::{
    Neighbourhood, SkinnedPoints, animated_joint_matrices, bind_points_to_skin, skin_mesh,
};

/// The meshes the demo scenes are built from, relative to the repository root
/// (`assets/LICENSES.md` gives their origins): bunny, teapot (open surface), elephant.
pub const DEMO_MESHES: [&str; 3] = [
    "assets/meshes/bunny_1839v.obj",
    "assets/meshes/teapot_792v.obj",
    "assets/meshes/elephant.off",
];

/// A dynamic scene: objects with their rest meshes and motions, periodic in time.
#[derive(Clone, Debug)]
pub struct DemoScene {
    /// Scene name (`moving_objects`, `bending`, `mvc_deform`).
    pub name: String,
    /// The objects; their rest meshes are in world space at `t = 0`'s reference pose.
    pub objects: Vec<DemoObject>,
    /// Period in seconds: every pose at `t + period` equals the pose at `t`.
    pub period: f32,
}

/// One object of a [`DemoScene`].
#[derive(Clone, Debug)]
pub struct DemoObject {
    /// Object name.
    pub name: String,
    /// The mesh in its rest pose (for rigid objects: in the object's local frame).
    pub rest: TriangleMesh,
    /// How it moves.
    pub motion: Motion,
}

/// How a [`DemoObject`] moves.
#[derive(Clone, Debug)]
pub enum Motion {
    /// Never moves (the ground).
    Static,
    /// Rigid motion `world_from_local(t)`.
    Rigid(RigidTrack),
    /// Linear blend skinning by an animated skeleton.
    Skinned(SkinnedRig),
    /// Skeleton-free deformation by an analytic field.
    Field(WaveField),
}

/// A skeleton in the glTF model (joint nodes, a skin, a looping animation) and the skin
/// weights of the object's mesh.
#[derive(Clone, Debug)]
pub struct SkinnedRig {
    /// Joint nodes, skin and animation.
    pub skeleton: Scene,
    /// Skin index in `skeleton.skins`.
    pub skin: usize,
    /// Animation index in `skeleton.animations`.
    pub animation: usize,
    /// Per-vertex weights of the object's rest mesh.
    pub weights: SkinWeights,
}

/// A smooth, periodic, skeleton-free deformation along an axis: a twist about the axis and
/// a travelling sideways wave, both growing from the axis' start (which stays fixed).
///
/// With `s = (p − origin)·axis / length ∈ [0, 1]` and phase `φ = 2π t / period`:
/// `p' = origin + R_axis(twist · sin φ · s) (p − origin) + side · wave · length · s² · sin(φ − π s)`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct WaveField {
    /// A point on the axis at `s = 0`.
    pub origin: Vec3,
    /// Unit axis direction.
    pub axis: Vec3,
    /// Extent along the axis.
    pub length: f32,
    /// Unit direction of the sideways wave (orthogonal to `axis`).
    pub side: Vec3,
    /// Twist amplitude at `s = 1`, radians.
    pub twist: f32,
    /// Wave amplitude at `s = 1`, as a fraction of `length`.
    pub wave: f32,
    /// Period in seconds.
    pub period: f32,
}

impl WaveField {
    /// The deformed position of rest point `p` at time `t`.
    pub fn apply(&self, p: Vec3, t: f32) -> Vec3 {
        let phase = TAU * t / self.period;
        let e = p - self.origin;
        let s = e.dot(self.axis) / self.length;
        let rot = Quat::from_axis_angle(self.axis, self.twist * phase.sin() * s);
        self.origin
            + rot * e
            + self.side
                * (self.wave * self.length * s * s * (phase - std::f32::consts::PI * s).sin())
    }

    /// Positions and normals of the deformed mesh: normals by the inverse transpose of the
    /// field's Jacobian (central differences), so sharp creases of the rest mesh are kept.
    pub fn apply_mesh(&self, positions: &[Vec3], normals: &[Vec3], t: f32) -> PosedMesh {
        // Central-difference step: 1e-3 of the length balances truncation (∝ h²) against
        // f32 cancellation (∝ ε/h) to about 1e-5 relative.
        let h = 1e-3 * self.length;
        let (p, n): (Vec<Vec3>, Vec<Vec3>) = positions
            .par_iter()
            .zip(normals)
            .with_min_len(CHUNK)
            .map(|(&p, &n)| {
                let col = |d: Vec3| {
                    Vec3A::from((self.apply(p + d, t) - self.apply(p - d, t)) / (2.0 * h))
                };
                let jac = Mat3A::from_cols(col(Vec3::X * h), col(Vec3::Y * h), col(Vec3::Z * h));
                (
                    self.apply(p, t),
                    Vec3::from(transform_normal(jac, n.into())),
                )
            })
            .unzip();
        PosedMesh {
            positions: p,
            normals: n,
        }
    }
}

/// How points (sphere centres) are attached to an object; from [`DemoObject::bind_points`].
#[derive(Clone, Debug)]
pub enum PointBinding {
    /// Carried by the object's rigid transform.
    Rigid,
    /// Carried by the skin weights of their rest-pose neighbourhood.
    Skinned(SkinnedPoints),
    /// Carried by mean value coordinates bound to the object's mesh.
    Mvc(MvcBinding),
}

impl DemoObject {
    /// The posed mesh (positions, normals) at time `t` seconds.
    pub fn pose(&self, t: f32) -> PosedMesh {
        let m = &self.rest;
        match &self.motion {
            Motion::Static => PosedMesh {
                positions: m.positions.clone(),
                normals: m.normals.clone(),
            },
            Motion::Rigid(track) => transform_mesh(&track.sample(t), &m.positions, &m.normals),
            Motion::Skinned(rig) => {
                let joints =
                    animated_joint_matrices(&rig.skeleton, rig.skin, Some(rig.animation), t);
                skin_mesh(&m.positions, &m.normals, &rig.weights, &joints)
            }
            Motion::Field(field) => field.apply_mesh(&m.positions, &m.normals, t),
        }
    }

    /// Binds rest-pose points (e.g. sphere centres of a set fitted to `rest`) to the object:
    /// rigid objects need nothing; skinned objects average the skin weights of the vertices
    /// within `radii` (the spheres' radii; nearest 8 vertices without radii or where none is
    /// within); field-deformed objects bind by dense mean value coordinates to the mesh.
    pub fn bind_points(&self, rest_points: &[Vec3], radii: Option<&[f32]>) -> PointBinding {
        match &self.motion {
            Motion::Static | Motion::Rigid(_) => PointBinding::Rigid,
            Motion::Skinned(rig) => {
                let nb = match radii {
                    Some(r) => Neighbourhood::Within {
                        radii: r.to_vec(),
                        fallback_k: 8,
                    },
                    None => Neighbourhood::Nearest(8),
                };
                let n_joints = rig.skeleton.skins[rig.skin].joints.len();
                PointBinding::Skinned(bind_points_to_skin(
                    rest_points,
                    &self.rest.positions,
                    &rig.weights,
                    n_joints,
                    &nb,
                ))
            }
            Motion::Field(_) => PointBinding::Mvc(bind_mvc(
                rest_points,
                &self.rest.positions,
                &self.rest.triangles,
                MvcStorage::Dense,
            )),
        }
    }

    /// The points at time `t`. `posed` is this object's [`DemoObject::pose`] at `t` if the
    /// caller has it (MVC evaluation needs the deformed vertices; without it the mesh is
    /// posed here). `rest_points` must be the points `binding` was made from.
    pub fn pose_points_with(
        &self,
        t: f32,
        rest_points: &[Vec3],
        binding: &PointBinding,
        posed: Option<&PosedMesh>,
    ) -> Vec<Vec3> {
        match (binding, &self.motion) {
            (PointBinding::Rigid, Motion::Rigid(track)) => {
                let xf = track.sample(t);
                rest_points
                    .iter()
                    .map(|&p| xf.transform_point3(p))
                    .collect()
            }
            (PointBinding::Rigid, _) => rest_points.to_vec(),
            (PointBinding::Skinned(b), Motion::Skinned(rig)) => b.eval(&animated_joint_matrices(
                &rig.skeleton,
                rig.skin,
                Some(rig.animation),
                t,
            )),
            (PointBinding::Mvc(b), _) => match posed {
                Some(p) => b.eval(&p.positions),
                None => b.eval(&self.pose(t).positions),
            },
            (PointBinding::Skinned(_), _) => panic!("a skin binding needs a skinned object"),
        }
    }

    /// The points at time `t`; see [`DemoObject::pose_points_with`].
    pub fn pose_points(&self, t: f32, rest_points: &[Vec3], binding: &PointBinding) -> Vec<Vec3> {
        self.pose_points_with(t, rest_points, binding, None)
    }

    /// Radius scale at time `t`: [`max_stretch`] of the rigid transform (1 for the demo
    /// tracks, which do not scale); 1 for skinned and field-deformed objects, whose sphere
    /// radii are kept unchanged.
    pub fn radius_scale(&self, t: f32) -> f32 {
        match &self.motion {
            Motion::Rigid(track) => max_stretch(track.sample(t).matrix3.into()),
            _ => 1.0,
        }
    }
}

impl DemoScene {
    /// All objects posed at time `t` seconds, in the order of [`DemoScene::objects`].
    pub fn pose(&self, t: f32) -> Vec<PosedMesh> {
        self.objects.iter().map(|o| o.pose(t)).collect()
    }
}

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
pub fn moving_objects(meshes: &[(String, TriangleMesh)], cfg: &MovingObjectsConfig) -> DemoScene {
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
        objects.push(DemoObject {
            name: name.clone(),
            rest,
            motion: Motion::Rigid(RigidTrack {
                keys,
                period: Some(period),
                interpolation: PathInterpolation::CatmullRom,
                scale: 1.0,
            }),
        });
    }
    let reach = (meshes.len().max(1) - 1) as f32 * cfg.orbit_step + cfg.object_size * 1.5;
    objects.push(DemoObject {
        name: "ground".into(),
        rest: prt_scene::ground_grid(Vec3::ZERO, reach.max(2.0), cfg.ground_cells),
        motion: Motion::Static,
    });
    DemoScene {
        name: "moving_objects".into(),
        objects,
        period,
    }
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
/// glTF-model [`Scene`] with a looping animation, posed by
/// [`animated_joint_matrices`] like a loaded glTF skin.
pub fn bending(name: &str, mesh: &TriangleMesh, cfg: &BendConfig) -> DemoScene {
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
    let skeleton = Scene {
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
        ..Scene::default()
    };
    debug_assert!(skeleton.validate().is_ok());
    DemoScene {
        name: "bending".into(),
        objects: vec![DemoObject {
            name: name.into(),
            rest,
            motion: Motion::Skinned(SkinnedRig {
                skeleton,
                skin: 0,
                animation: 0,
                weights,
            }),
        }],
        period: cfg.period,
    }
}

/// The mesh deformed without a skeleton by a [`WaveField`] along its longest axis (twist of
/// `max_angle` and a sideways wave of amplitude 0.15 of its length along its second axis);
/// points are carried by mean value coordinates ([`DemoObject::bind_points`]).
pub fn mvc_deform(name: &str, mesh: &TriangleMesh, cfg: &BendConfig) -> DemoScene {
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
    DemoScene {
        name: "mvc_deform".into(),
        objects: vec![DemoObject {
            name: name.into(),
            rest,
            motion: Motion::Field(field),
        }],
        period: cfg.period,
    }
}
