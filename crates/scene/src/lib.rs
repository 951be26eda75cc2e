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
//! - One animated scene model: [`AnimatedScene`] of [`SceneObject`]s (name, rest mesh,
//!   [`Material`], [`Motion`]: static, rigid [`RigidTrack`], skinned [`SkinnedRig`] or an
//!   analytic [`WaveField`]); built by `prt-deform`'s demo scenes and
//!   `prt_io::load_gltf_animated`, posed by `prt_deform::pose`.
//! - Scene graph for glTF (the skeleton container of [`SkinnedRig`]): [`SceneGraph`], [`Node`], [`SceneMesh`], [`SkinWeights`], [`Skin`],
//!   [`Animation`]; plus [`Camera`] and [`Material`].
//!
//! Conventions (fixed for the whole project): world space is right-handed with +Y up,
//! as in OBJ, glTF and Mitsuba 3. Radiance is linear RGB `f32`.
//!
//! What this crate deliberately does not do: no file IO (that is `prt-io`), no
//! resampling or filtering of environment maps (that is `prt-envmap`), no ray casting.
//! The few helpers here (normals, tangents, welding, animation sampling) exist because
//! they define what a valid value of these types is.

mod animated;
mod envmap;
mod graph;
mod ground;
mod mesh;

pub use animated::{
    AnimatedScene, Motion, PathInterpolation, RigidKey, RigidTrack, SceneObject, SkinnedRig,
    WaveField,
};
pub use envmap::{
    CubeFace, CubeMap, EnvironmentMap, RgbImage, cube_direction, cube_face_st, latlong_direction,
    latlong_pixel_solid_angle, latlong_uv,
};
pub use graph::{
    Animation, AnimationChannel, ChannelValues, Interpolation, MaterialRun, MeshPart, Node,
    SceneGraph, SceneMesh, Skin, SkinWeights,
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

/// The reflectance model of a [`Material`]: diffuse, or diffuse plus one glossy lobe.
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

/// Index into [`AnimatedScene::textures`]: a BTF or radiance transfer texture for the
/// bi-scale methods.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub struct TextureRef(pub u32);

/// A surface material: what every method of the toolkit reads from a surface.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Material {
    /// Diffuse albedo, linear RGB in `[0, 1]`.
    pub albedo: Vec3,
    /// Reflectance model: [`MaterialKind::Phong`] is the optional glossy lobe.
    pub kind: MaterialKind,
    /// Emitted radiance, linear RGB (area lights; glTF `emissiveFactor` ×
    /// `KHR_materials_emissive_strength`). Zero for a surface that does not emit.
    pub emission: Vec3,
    /// An optional BTF / radiance transfer texture (bi-scale methods).
    pub texture: Option<TextureRef>,
}

impl Material {
    /// A Lambertian material of albedo `albedo`.
    pub fn diffuse(albedo: Vec3) -> Self {
        Self {
            albedo,
            ..Self::default()
        }
    }

    /// The glossy lobe `(exponent, ks)`, if any.
    pub fn glossy(&self) -> Option<(f32, f32)> {
        match self.kind {
            MaterialKind::Diffuse => None,
            MaterialKind::Phong { exponent, ks } => Some((exponent, ks)),
        }
    }

    /// Whether the surface emits light.
    pub fn is_emissive(&self) -> bool {
        self.emission.max_element() > 0.0
    }
}

impl Default for Material {
    fn default() -> Self {
        Self {
            albedo: Vec3::splat(0.7),
            kind: MaterialKind::Diffuse,
            emission: Vec3::ZERO,
            texture: None,
        }
    }
}
