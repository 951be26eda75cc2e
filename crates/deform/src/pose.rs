//! Posing the objects of a [`prt_scene::AnimatedScene`] at time `t`, and carrying points
//! (sphere centres) with them.

use glam::{Mat3A, Vec3, Vec3A};
use prt_scene::{AnimatedScene, Motion, SceneObject, WaveField};
use rayon::prelude::*;

use crate::PosedMesh;
use crate::mvc::{MvcBinding, MvcStorage, bind_mvc};
use crate::rigid::{CHUNK, max_stretch, transform_mesh, transform_normal};
use crate::skin::{
    Neighbourhood, SkinnedPoints, animated_joint_matrices, bind_points_to_skin, skin_mesh,
};

/// How points (sphere centres) are attached to an object; from [`bind_points`].
#[derive(Clone, Debug)]
pub enum PointBinding {
    /// Carried by the object's rigid transform (or not moved, for a static object).
    Rigid,
    /// Carried by the skin weights of their rest-pose neighbourhood.
    Skinned(SkinnedPoints),
    /// Carried by mean value coordinates bound to the object's mesh.
    Mvc(MvcBinding),
}

/// The posed mesh (positions, normals) of `object` at time `t` seconds.
pub fn pose(object: &SceneObject, t: f32) -> PosedMesh {
    let m = &object.mesh;
    match &object.motion {
        Motion::Static => PosedMesh {
            positions: m.positions.clone(),
            normals: m.normals.clone(),
        },
        Motion::Rigid(track) => transform_mesh(&track.sample(t), &m.positions, &m.normals),
        Motion::Skinned(rig) => {
            let joints = animated_joint_matrices(&rig.skeleton, rig.skin, rig.animation, t);
            skin_mesh(&m.positions, &m.normals, &rig.weights, &joints)
        }
        Motion::Field(field) => deform_by_field(field, &m.positions, &m.normals, t),
    }
}

/// Every object of `scene` posed at time `t`, in the order of its objects.
pub fn pose_scene(scene: &AnimatedScene, t: f32) -> Vec<PosedMesh> {
    scene.objects.iter().map(|o| pose(o, t)).collect()
}

/// Positions and normals deformed by a [`WaveField`]: normals by the inverse transpose of
/// the field's Jacobian (central differences), so sharp creases of the rest mesh are kept.
pub fn deform_by_field(
    field: &WaveField,
    positions: &[Vec3],
    normals: &[Vec3],
    t: f32,
) -> PosedMesh {
    // Central-difference step: 1e-3 of the length balances truncation (∝ h²) against
    // f32 cancellation (∝ ε/h) to about 1e-5 relative.
    let h = 1e-3 * field.length;
    let (p, n): (Vec<Vec3>, Vec<Vec3>) = positions
        .par_iter()
        .zip(normals)
        .with_min_len(CHUNK)
        .map(|(&p, &n)| {
            let col =
                |d: Vec3| Vec3A::from((field.apply(p + d, t) - field.apply(p - d, t)) / (2.0 * h));
            let jac = Mat3A::from_cols(col(Vec3::X * h), col(Vec3::Y * h), col(Vec3::Z * h));
            (
                field.apply(p, t),
                Vec3::from(transform_normal(jac, n.into())),
            )
        })
        .unzip();
    PosedMesh {
        positions: p,
        normals: n,
    }
}

/// Binds rest-pose points (e.g. sphere centres of a set fitted to the object's rest mesh)
/// to `object`: rigid and static objects need nothing; skinned objects average the skin
/// weights of the vertices within `radii` (the spheres' radii; nearest 8 vertices without
/// radii or where none is within); field-deformed objects bind by dense mean value
/// coordinates to the mesh.
pub fn bind_points(
    object: &SceneObject,
    rest_points: &[Vec3],
    radii: Option<&[f32]>,
) -> PointBinding {
    match &object.motion {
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
                &object.mesh.positions,
                &rig.weights,
                n_joints,
                &nb,
            ))
        }
        Motion::Field(_) => PointBinding::Mvc(bind_mvc(
            rest_points,
            &object.mesh.positions,
            &object.mesh.triangles,
            MvcStorage::Dense,
        )),
    }
}

/// The points at time `t`. `posed` is [`pose`] of `object` at `t` if the caller has it
/// (MVC evaluation needs the deformed vertices; without it the mesh is posed here).
/// `rest_points` must be the points `binding` was made from, by [`bind_points`] on the same
/// object (a skin binding on an object that is not skinned returns the rest points).
pub fn pose_points(
    object: &SceneObject,
    t: f32,
    rest_points: &[Vec3],
    binding: &PointBinding,
    posed: Option<&PosedMesh>,
) -> Vec<Vec3> {
    match (binding, &object.motion) {
        (PointBinding::Rigid, Motion::Rigid(track)) => {
            let xf = track.sample(t);
            rest_points
                .iter()
                .map(|&p| xf.transform_point3(p))
                .collect()
        }
        (PointBinding::Skinned(b), Motion::Skinned(rig)) => b.eval(&animated_joint_matrices(
            &rig.skeleton,
            rig.skin,
            rig.animation,
            t,
        )),
        (PointBinding::Mvc(b), _) => match posed {
            Some(p) => b.eval(&p.positions),
            None => b.eval(&pose(object, t).positions),
        },
        _ => rest_points.to_vec(),
    }
}

/// Radius scale of carried spheres at time `t`: [`max_stretch`] of the rigid transform (1
/// for the demo tracks, which do not scale); 1 for static, skinned and field-deformed
/// objects, whose sphere radii are kept unchanged.
pub fn radius_scale(object: &SceneObject, t: f32) -> f32 {
    match &object.motion {
        Motion::Rigid(track) => max_stretch(track.sample(t).matrix3.into()),
        _ => 1.0,
    }
}
