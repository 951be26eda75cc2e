//! One animated scene model: objects (mesh, material, motion) as plain data, produced by
//! the demo builders of `prt-deform` and by `prt_io::load_gltf_animated` alike, and posed
//! by `prt-deform` (`prt_deform::pose`). Sampling a keyframe track or evaluating the analytic
//! wave field at a point lives here with the data (as glTF animation sampling does in
//! [`crate::graph`]); posing whole meshes, skinning and binding points live in `prt-deform`.

use std::f32::consts::TAU;

use glam::{Affine3A, Quat, Vec3};

use crate::{Material, SceneGraph, SkinWeights, TriangleMesh};

/// A dynamic scene: objects with their rest meshes, materials and motions.
#[derive(Clone, Debug, Default)]
pub struct AnimatedScene {
    /// Scene name (a demo's name, or the glTF file stem).
    pub name: String,
    /// The objects, in a fixed order (per-object results are indexed the same way).
    pub objects: Vec<SceneObject>,
    /// Length of the animation in seconds. For the demo scenes it is a period: every pose at
    /// `t + period` equals the pose at `t`. For a loaded glTF it is the longest animation's
    /// duration (poses clamp beyond it); 0 for a scene that does not move.
    pub period: f32,
    /// Names or paths of the BTF / radiance transfer textures that [`Material::texture`]
    /// indexes (for the bi-scale methods); empty when no material refers to one.
    pub textures: Vec<String>,
}

impl AnimatedScene {
    /// Total vertex count of the rest meshes.
    pub fn n_vertices(&self) -> usize {
        self.objects.iter().map(|o| o.mesh.n_vertices()).sum()
    }

    /// Whether any object is [`Motion::Static`].
    pub fn has_static_object(&self) -> bool {
        self.objects.iter().any(|o| o.motion.is_static())
    }

    /// Checks each object's mesh ([`TriangleMesh::validate`]), motion (tracks have keys,
    /// skins index the skeleton, weights match the vertex count) and texture indices.
    pub fn validate(&self) -> Result<(), String> {
        for (i, o) in self.objects.iter().enumerate() {
            let what = |e: String| format!("object {i} ({}): {e}", o.name);
            o.mesh.validate().map_err(what)?;
            match &o.motion {
                Motion::Static | Motion::Field(_) => {}
                Motion::Rigid(track) => {
                    if track.keys.is_empty() {
                        return Err(what("rigid track has no keys".into()));
                    }
                    if track.keys.windows(2).any(|w| {
                        w[0].time.partial_cmp(&w[1].time) != Some(std::cmp::Ordering::Less)
                    }) {
                        return Err(what("rigid track keys are not increasing in time".into()));
                    }
                }
                Motion::Skinned(rig) => {
                    if rig.skin >= rig.skeleton.skins.len() {
                        return Err(what(format!("skin {} out of range", rig.skin)));
                    }
                    if rig
                        .animation
                        .is_some_and(|a| a >= rig.skeleton.animations.len())
                    {
                        return Err(what("animation index out of range".into()));
                    }
                    if rig.weights.joints.len() != o.mesh.n_vertices()
                        || rig.weights.weights.len() != o.mesh.n_vertices()
                    {
                        return Err(what("skin weights do not match the vertices".into()));
                    }
                    rig.skeleton.validate().map_err(what)?;
                }
            }
            if let Some(t) = o.material.texture
                && t.0 as usize >= self.textures.len()
            {
                return Err(what(format!("texture {} out of range", t.0)));
            }
        }
        Ok(())
    }
}

/// One object of an [`AnimatedScene`].
#[derive(Clone, Debug)]
pub struct SceneObject {
    /// Object name.
    pub name: String,
    /// The mesh in its rest pose: for rigid motion in the object's local frame, for skinned
    /// motion in the skin's bind space, otherwise in world space.
    pub mesh: TriangleMesh,
    /// Its material.
    pub material: Material,
    /// How it moves.
    pub motion: Motion,
}

/// How a [`SceneObject`] moves.
#[derive(Clone, Debug)]
pub enum Motion {
    /// Never moves (a ground, or an unanimated glTF node, baked into world space).
    Static,
    /// Rigid motion `world_from_local(t)`.
    Rigid(RigidTrack),
    /// Linear blend skinning by an animated skeleton.
    Skinned(SkinnedRig),
    /// Skeleton-free deformation by an analytic field.
    Field(WaveField),
}

impl Motion {
    /// Whether this is [`Motion::Static`].
    pub fn is_static(&self) -> bool {
        matches!(self, Motion::Static)
    }

    /// The rigid transform at time `t` for [`Motion::Rigid`] (identity for `Static`);
    /// `None` for deforming motions.
    pub fn rigid_transform(&self, t: f32) -> Option<Affine3A> {
        match self {
            Motion::Static => Some(Affine3A::IDENTITY),
            Motion::Rigid(track) => Some(track.sample(t)),
            _ => None,
        }
    }
}

/// A skeleton in the glTF model (joint nodes, a skin, an animation) and the skin weights of
/// the object's mesh.
#[derive(Clone, Debug)]
pub struct SkinnedRig {
    /// Joint nodes, skins and animations (meshes need not be kept).
    pub skeleton: SceneGraph,
    /// Skin index in `skeleton.skins`.
    pub skin: usize,
    /// Animation index in `skeleton.animations`; `None` holds the rest pose.
    pub animation: Option<usize>,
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
}

/// How a [`RigidTrack`] interpolates translations between keys. Rotations always slerp.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum PathInterpolation {
    /// Piecewise linear.
    Linear,
    /// Cubic Hermite with Catmull–Rom tangents (finite differences of the neighbouring
    /// keys over their time span): C¹ through every key.
    CatmullRom,
}

/// One key of a [`RigidTrack`].
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct RigidKey {
    /// Time in seconds.
    pub time: f32,
    /// Translation at that time.
    pub translation: Vec3,
    /// Rotation (unit quaternion) at that time.
    pub rotation: Quat,
}

/// A keyframed rigid motion `world_from_local(t) = T(t) · R(t) · scale`.
///
/// Keys are in strictly increasing time. With `period = Some(p)` the track loops: time is
/// wrapped into `[t₀, t₀ + p)` and the span after the last key interpolates back to the
/// first key at `t₀ + p`, so the motion is continuous and periodic (`p` must exceed the
/// last key time minus `t₀`). Without a period, times outside the keys clamp to the ends.
#[derive(Clone, Debug, PartialEq)]
pub struct RigidTrack {
    /// The keys, strictly increasing in time; at least one.
    pub keys: Vec<RigidKey>,
    /// Loop period in seconds, or `None` to clamp.
    pub period: Option<f32>,
    /// Translation interpolation.
    pub interpolation: PathInterpolation,
    /// Constant uniform scale applied before the rotation.
    pub scale: f32,
}

impl RigidTrack {
    /// A track standing still at `world_from_local = T · R · scale`.
    pub fn fixed(translation: Vec3, rotation: Quat, scale: f32) -> Self {
        Self {
            keys: vec![RigidKey {
                time: 0.0,
                translation,
                rotation,
            }],
            period: None,
            interpolation: PathInterpolation::Linear,
            scale,
        }
    }

    /// Key `k` of the looped or clamped sequence, extended beyond `0..n` (index may be
    /// negative or ≥ n); returns (time, translation, rotation).
    fn key_ext(&self, k: isize) -> (f32, Vec3, Quat) {
        let n = self.keys.len() as isize;
        match self.period {
            Some(p) => {
                let wraps = k.div_euclid(n);
                let key = &self.keys[k.rem_euclid(n) as usize];
                (key.time + wraps as f32 * p, key.translation, key.rotation)
            }
            None => {
                let key = &self.keys[k.clamp(0, n - 1) as usize];
                // Clamped ends repeat the end key one second further out, which gives a
                // one-sided difference for the Catmull–Rom tangent.
                let dt = (k - k.clamp(0, n - 1)) as f32;
                (key.time + dt, key.translation, key.rotation)
            }
        }
    }

    /// `world_from_local` at time `t` seconds.
    pub fn sample(&self, t: f32) -> Affine3A {
        let (tr, rot) = self.sample_translation_rotation(t);
        Affine3A::from_scale_rotation_translation(Vec3::splat(self.scale), rot, tr)
    }

    /// Translation and rotation at time `t` seconds.
    pub fn sample_translation_rotation(&self, t: f32) -> (Vec3, Quat) {
        let n = self.keys.len();
        assert!(n > 0, "a rigid track needs at least one key");
        let t0 = self.keys[0].time;
        let t = match self.period {
            Some(p) => t0 + (t - t0).rem_euclid(p),
            None => t,
        };
        if n == 1 {
            return (self.keys[0].translation, self.keys[0].rotation);
        }
        if self.period.is_none() {
            if t <= t0 {
                return (self.keys[0].translation, self.keys[0].rotation);
            }
            if t >= self.keys[n - 1].time {
                return (self.keys[n - 1].translation, self.keys[n - 1].rotation);
            }
        }
        // Segment [k, k+1] in the extended sequence.
        let k = (self.keys.partition_point(|key| key.time <= t) as isize - 1).max(0);
        let (ta, pa, qa) = self.key_ext(k);
        let (tb, pb, qb) = self.key_ext(k + 1);
        let dt = (tb - ta).max(f32::MIN_POSITIVE);
        let s = ((t - ta) / dt).clamp(0.0, 1.0);
        // Shortest-arc slerp: q and −q are the same rotation.
        let qb = if qa.dot(qb) < 0.0 { -qb } else { qb };
        let rot = qa.slerp(qb, s).normalize();
        let tr = match self.interpolation {
            PathInterpolation::Linear => pa.lerp(pb, s),
            PathInterpolation::CatmullRom => {
                let (tp, pp, _) = self.key_ext(k - 1);
                let (tn, pn, _) = self.key_ext(k + 2);
                // Tangents in units per second, then scaled to the segment's length.
                let ma = (pb - pp) / (tb - tp).max(f32::MIN_POSITIVE) * dt;
                let mb = (pn - pa) / (tn - ta).max(f32::MIN_POSITIVE) * dt;
                let (s2, s3) = (s * s, s * s * s);
                pa * (2.0 * s3 - 3.0 * s2 + 1.0)
                    + ma * (s3 - 2.0 * s2 + s)
                    + pb * (-2.0 * s3 + 3.0 * s2)
                    + mb * (s3 - s2)
            }
        };
        (tr, rot)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::f32::consts::{FRAC_PI_2, TAU};

    /// Single-precision round-off of a few matrix products on unit-size values.
    const TOL: f32 = 1e-5;

    fn circle_track(interp: PathInterpolation) -> RigidTrack {
        let n = 16;
        let period = 4.0;
        RigidTrack {
            keys: (0..n)
                .map(|k| {
                    let a = TAU * k as f32 / n as f32;
                    RigidKey {
                        time: period * k as f32 / n as f32,
                        translation: Vec3::new(a.cos(), 0.0, a.sin()),
                        rotation: Quat::from_rotation_y(-a),
                    }
                })
                .collect(),
            period: Some(period),
            interpolation: interp,
            scale: 1.0,
        }
    }

    #[test]
    fn looped_track_hits_keys_and_is_periodic_and_continuous() {
        for interp in [PathInterpolation::Linear, PathInterpolation::CatmullRom] {
            let tr = circle_track(interp);
            for key in &tr.keys {
                let (p, q) = tr.sample_translation_rotation(key.time);
                assert!((p - key.translation).length() < TOL);
                assert!(q.angle_between(key.rotation) < 1e-3);
            }
            let mut prev = tr.sample(-0.3);
            for i in 1..=2000 {
                let t = -0.3 + 9.0 * i as f32 / 2000.0;
                let a = tr.sample(t);
                // Speed ≈ 2π/4 per second on the unit circle: a step of 4.5 ms moves ≈ 7e-3.
                assert!(
                    (a.translation - prev.translation).length() < 1e-2,
                    "jump at t = {t}"
                );
                prev = a;
                let b = tr.sample(t + 4.0);
                assert!(
                    (a.translation - b.translation).length() < 1e-4,
                    "not periodic at {t}"
                );
            }
        }
        // Catmull–Rom on evenly spaced circle keys stays close to the circle.
        let tr = circle_track(PathInterpolation::CatmullRom);
        for i in 0..100 {
            let p = tr.sample(i as f32 * 0.0371).translation;
            assert!((Vec3::from(p).length() - 1.0).abs() < 2e-3, "{p}");
        }
    }

    #[test]
    fn clamped_track_holds_its_ends_and_slerps() {
        let tr = RigidTrack {
            keys: vec![
                RigidKey {
                    time: 1.0,
                    translation: Vec3::ZERO,
                    rotation: Quat::IDENTITY,
                },
                RigidKey {
                    time: 3.0,
                    translation: Vec3::new(2.0, 0.0, 0.0),
                    rotation: Quat::from_rotation_z(FRAC_PI_2),
                },
            ],
            period: None,
            interpolation: PathInterpolation::Linear,
            scale: 2.0,
        };
        assert!(tr.sample(-5.0).translation.length() < TOL);
        let (p, q) = tr.sample_translation_rotation(2.0);
        assert!((p - Vec3::X).length() < TOL);
        assert!(q.angle_between(Quat::from_rotation_z(FRAC_PI_2 / 2.0)) < 1e-4);
        let xf = tr.sample(10.0);
        let v = xf.transform_vector3(Vec3::X);
        assert!((v - Vec3::new(0.0, 2.0, 0.0)).length() < TOL, "{v}");
    }
}
