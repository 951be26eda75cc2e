//! Plain scene data for the `prt` toolkit: what a bake or a renderer consumes.
//!
//! Entry points:
//! - [`TriangleMesh`]: indexed triangles with per-vertex normals (always present),
//!   optional UVs and tangent frames, plus [`TriangleMesh::validate`],
//!   [`TriangleMesh::compute_area_weighted_normals`], [`TriangleMesh::compute_tangents`]
//!   and [`TriangleMesh::weld_vertices`].
//! - [`EnvironmentMap`]: linear RGB radiance in the lat-long (equirectangular) layout,
//!   with its direction convention in [`latlong_direction`] / [`latlong_uv`] and exact
//!   per-row solid angles in [`latlong_pixel_solid_angle`].
//! - [`CubeMap`]: six square faces in the OpenGL / Vulkan cube-map convention,
//!   [`cube_direction`] / [`cube_face_st`].
//! - Shared rules: [`ground_grid`] / [`ground_grid_under`] (the one ground),
//!   [`TriangleMesh::append`] (the one concatenation), [`TriangleMesh::ray_offset`] /
//!   [`ray_offset_for_bounds`] (the one ray-offset rule, `1e-4 ×` the box diagonal) and
//!   [`luminance`] (Rec. 709).
//! - [`RgbImage`]: a plain linear RGB picture (render output, or an environment map in
//!   a layout other than lat-long before resampling).
//! - Scene graph for glTF: [`Scene`], [`Node`], [`SceneMesh`], [`SkinWeights`], [`Skin`],
//!   [`Animation`]; plus [`Camera`] and [`Material`].
//!
//! Conventions (fixed for the whole project): world space is right-handed with +Y up,
//! as in OBJ, glTF and Mitsuba 3. Radiance is linear RGB `f32`.
//!
//! What this crate deliberately does not do: no file IO (that is `prt-io`), no
//! resampling or filtering of environment maps (that is `prt-envmap`), no ray casting.
//! The few helpers here (normals, tangents, welding, animation sampling) exist because
//! they define what a valid value of these types is.

mod envmap;
mod graph;
mod ground;
mod mesh;

pub use envmap::{
    CubeFace, CubeMap, EnvironmentMap, RgbImage, cube_direction, cube_face_st, latlong_direction,
    latlong_pixel_solid_angle, latlong_uv,
};
pub use graph::{
    Animation, AnimationChannel, ChannelValues, Interpolation, Node, Scene, SceneMesh, Skin,
    SkinWeights,
};
pub use ground::{
    RAY_OFFSET_MIN, RAY_OFFSET_REL, ground_grid, ground_grid_under, luminance,
    ray_offset_for_bounds,
};
pub use mesh::{TriangleMesh, area_weighted_normals};

pub use glam;
use glam::Vec3;

/// A pinhole look-at camera.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Camera {
    /// Camera position in world space.
    pub eye: Vec3,
    /// Point the camera looks at.
    pub target: Vec3,
    /// Approximate up direction (need not be orthogonal to the view direction).
    pub up: Vec3,
    /// Full vertical field of view in degrees.
    pub vfov_deg: f32,
}

impl Default for Camera {
    fn default() -> Self {
        Self {
            eye: Vec3::new(0.0, 0.0, 3.0),
            target: Vec3::ZERO,
            up: Vec3::Y,
            vfov_deg: 40.0,
        }
    }
}

/// The reflectance model of a [`Material`].
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum MaterialKind {
    /// Lambertian: BRDF `albedo / π`.
    Diffuse,
    /// Diffuse plus a normalised Phong lobe `ks · (n+2)/(2π) · cos^n α` about the mirror direction.
    Phong {
        /// Phong exponent `n`.
        exponent: f32,
        /// Specular reflectance in `[0, 1]`.
        ks: f32,
    },
}

/// A surface material.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Material {
    /// Diffuse albedo, linear RGB in `[0, 1]`.
    pub albedo: Vec3,
    /// Reflectance model.
    pub kind: MaterialKind,
}

impl Default for Material {
    fn default() -> Self {
        Self {
            albedo: Vec3::splat(0.7),
            kind: MaterialKind::Diffuse,
        }
    }
}
