//! Deformation for dynamic PRT scenes: everything that moves blockers and receivers per
//! frame, with nothing precomputed per pose.
//!
//! Entry points:
//! - Posing ([`mod@pose`]): [`pose()`] / [`pose_scene`] turn a [`prt_scene::SceneObject`] /
//!   [`prt_scene::AnimatedScene`] (plain data: rest mesh and [`prt_scene::Motion`]) into a
//!   [`PosedMesh`] at time `t`; [`bind_points`] / [`pose_points`] / [`radius_scale`] carry
//!   sphere centres with an object.
//! - Rigid motion ([`rigid`]): [`transform_mesh`], [`transform_points`],
//!   [`transform_spheres`] (radii scaled by [`max_stretch`], the largest singular value,
//!   which is the uniform scale of a similarity). Keyframed tracks are
//!   [`prt_scene::RigidTrack`] (data and sampling live with the scene model).
//! - Linear blend skinning ([`skin`]): [`skin_mesh`] / [`skin_mesh_into`] from
//!   [`prt_scene::SkinWeights`] and joint matrices ([`prt_scene::Skin::joint_matrices`],
//!   or [`animated_joint_matrices`] for a scene's animation at time `t`); normals by the
//!   inverse transpose of the blended matrix, renormalised.
//! - Sphere centres carried by skinning: [`bind_points_to_skin`] averages the skin weights
//!   of each point's rest-pose neighbourhood ([`Neighbourhood`]: k nearest vertices, or
//!   those within the sphere) and [`SkinnedPoints::eval`] skins the points. Radii are left
//!   unchanged (LBS is near-rigid away from joints; see [`SkinnedPoints`]).
//! - Mean value coordinates ([`mvc`]; Ju, Schaefer, Warren 2005, "Mean value coordinates
//!   for closed triangular meshes"): [`mvc_weights`] for one point (`f64` inside, with the
//!   paper's robust handling of points on vertices and triangles), [`bind_mvc`] for many
//!   points (dense or sparse [`MvcBinding`]) and [`MvcBinding::eval`] per frame; the
//!   analytic field of [`prt_scene::WaveField`] poses a mesh by [`deform_by_field`].
//! - Demo scenes ([`scenes`]): [`moving_objects`], [`bending`], [`mvc_deform`], each an
//!   [`prt_scene::AnimatedScene`]; [`add_ground`] gives a scene without one a ground grid.
//!
//! What this crate does not do: no IO (scenes take loaded meshes; [`DEMO_MESHES`] names the
//! shipped files), no sphere fitting, no shading, no dual-quaternion skinning, no
//! collision handling. Runtime values are `f32`; weights are computed in `f64`.
//! Skinned sphere radii are not rescaled; MVC-carried radii are not rescaled by local
//! stretch (the design note's optional step).

pub mod mvc;
pub mod pose;
pub mod rigid;
pub mod scenes;
pub mod skin;

pub use mvc::{MvcBinding, MvcStorage, MvcWeights, bind_mvc, mvc_weights};
pub use pose::{
    PointBinding, bind_points, deform_by_field, pose, pose_points, pose_scene, radius_scale,
};
pub use rigid::{
    max_stretch, transform_mesh, transform_normals, transform_points, transform_spheres,
};
pub use scenes::{
    BendConfig, DEMO_MESHES, DemoScene, MovingObjectsConfig, add_ground, bending, capsule_mesh,
    chain_weights, moving_objects, mvc_deform, normalize_on_ground,
};
pub use skin::{
    Neighbourhood, SkinnedPoints, animated_joint_matrices, bind_points_to_skin, joints_to_affine,
    skin_mesh, skin_mesh_into,
};

use glam::Vec3;

/// A mesh's per-frame geometry: deformed positions and unit normals, one per vertex of the
/// rest mesh (whose triangles, UVs and topology are unchanged).
#[derive(Clone, Debug, Default, PartialEq)]
pub struct PosedMesh {
    /// Positions.
    pub positions: Vec<Vec3>,
    /// Unit normals.
    pub normals: Vec<Vec3>,
}

impl PosedMesh {
    /// The rest mesh with these positions and normals (tangents dropped: they would be stale).
    pub fn to_mesh(&self, rest: &prt_scene::TriangleMesh) -> prt_scene::TriangleMesh {
        prt_scene::TriangleMesh {
            positions: self.positions.clone(),
            normals: self.normals.clone(),
            uvs: rest.uvs.clone(),
            tangents: None,
            triangles: rest.triangles.clone(),
        }
    }
}
