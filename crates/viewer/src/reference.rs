//! The CPU reference of the viewport: the same frame drawn by `prt_render`'s z-buffer
//! rasterizer, without the GPU, so the screenshot test can compare the two.
//!
//! Same inputs as the GPU pipeline ([`crate::gpu`]): the frame's positions, triangles and
//! per-vertex linear colours (interpolated perspective-correctly, one sample at each pixel
//! centre), the environment seen through each uncovered pixel centre's camera ray rotated
//! by `Rᵀ` (bilinear, `prt_envmap::sample_bilinear`), then the extended Reinhard curve
//! ([`prt_render::tone_map`], white point [`WHITE`]) after the exposure, then sRGB.

use glam::{Vec2, Vec3};
use prt_render::{Background, CameraRig, RasterConfig, rasterize, shade, tone_map};
use prt_scene::{Camera, EnvironmentMap, RgbImage, TriangleMesh};

use crate::state::{Frame, env_rotation};

/// White point of the tone curve (the radiance that maps to 1 after the exposure), as in
/// `prt shexp`.
pub const WHITE: f32 = 4.0;

/// Near clipping distance of both renderers, relative to the camera's distance to its
/// target.
pub const NEAR_REL: f32 = 1e-3;

/// The tone-mapped linear image (values in `[0, 1]`) of `frame` seen by `camera` in a
/// `width × height` viewport, environment rotated by `env_rotation_deg` behind.
pub fn render_reference(
    frame: &Frame,
    env: &EnvironmentMap,
    camera: &Camera,
    width: u32,
    height: u32,
    env_rotation_deg: f32,
    exposure: f32,
) -> RgbImage {
    let mesh = TriangleMesh {
        positions: frame.positions.clone(),
        normals: frame.normals.clone(),
        triangles: frame.triangles.as_ref().clone(),
        ..TriangleMesh::default()
    };
    let config = RasterConfig {
        width,
        height,
        camera: *camera,
        near: NEAR_REL * (camera.eye - camera.target).length(),
        cull_backfaces: false,
        supersample: 1,
    };
    let g = rasterize(&mesh, &config);
    let mut image = shade(
        &g,
        &mesh,
        Some(&frame.colors),
        &config,
        &Background::Constant([0.0; 3]),
        &|f| f.color.to_array(),
    );
    let rig = CameraRig::new(camera, width, height);
    let inv = env_rotation(env_rotation_deg).transpose();
    for (k, s) in g.samples.iter().enumerate() {
        if s.is_none() {
            let (i, j) = (k as u32 % width, k as u32 / width);
            let d = rig.ray_dir(Vec2::new(i as f32 + 0.5, j as f32 + 0.5));
            image.texels[k] = prt_envmap::sample_bilinear(env, inv * d);
        }
    }
    tone_map(&image, exposure, WHITE)
}

/// 8-bit sRGB RGB bytes of a tone-mapped image (what the window shows).
pub fn to_srgb8(image: &RgbImage) -> Vec<u8> {
    prt_render::to_srgb8(image, 0.0)
}

/// The unit camera ray of pixel centre `(i, j)`, for tests.
pub fn pixel_ray(camera: &Camera, width: u32, height: u32, i: u32, j: u32) -> Vec3 {
    CameraRig::new(camera, width, height).ray_dir(Vec2::new(i as f32 + 0.5, j as f32 + 0.5))
}
