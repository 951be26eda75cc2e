//! CPU rendering for the `prt` toolkit: an independent-quality reference path tracer,
//! per-vertex Monte Carlo ground truth, and a z-buffer rasterizer that shows every method
//! as an image on a machine without a GPU.
//!
//! Entry points:
//! - [`EnvLight`]: an environment map as a light: bilinear radiance, importance sampling by
//!   a piecewise-constant distribution over texels with exact per-texel solid angles
//!   (pbrt-v4 §12.5), [`EnvLight::sample`] / [`EnvLight::pdf`].
//! - [`render_reference`] over a [`PathTracerInputs`] with a [`PathConfig`]: unidirectional path
//!   tracing with Lambertian and modified-Phong materials (`prt_scene::Material`), next-event
//!   estimation of the environment with multiple importance sampling against BSDF sampling
//!   (power heuristic, Veach 1997 §9.2), Russian roulette, `max_depth` (1 = direct light
//!   only, Mitsuba's `max_depth = 2`), a per-pixel RNG stream so images are bit-identical at
//!   any thread count.
//! - [`vertex_radiance`]: irradiance / π at mesh vertices, unshadowed, shadowed or
//!   interreflected, by the balance heuristic over cosine and environment samples: the
//!   ground truth that PRT bakes are compared with.
//! - [`rasterize`], [`shade`], [`render_raster`]: z-buffer, near-plane clipping,
//!   perspective-correct barycentrics, a per-pixel shading hook receiving a [`Fragment`],
//!   environment background, supersampling; [`expose`], [`tone_map`] and [`to_srgb8`] for display.
//! - [`CameraRig`] (the one camera model of both renderers) and [`frame_bounds`] (a default
//!   camera for a bounding box).
//!
//! - [`AreaLights`]: emissive triangles (glTF emissive materials, the Cornell box's light) as
//!   one-sided area lights, sampled by power; [`render_reference_area`] adds them to the path
//!   tracer (emitters hit by camera and BSDF rays, next-event estimation on the emitters, MIS
//!   of both with the power heuristic), and [`point_irradiance_area`] gives direct and
//!   indirect irradiance at points (the ground truth of `prt-ifield`'s GI).
//!
//! What this crate does not do: no file IO (the CLI writes images with `prt-io`), no
//! textures, no spectral rendering, no GPU; `vertex_radiance` gathers the environment only.

mod arealight;
mod bsdf;
mod camera;
mod envlight;
mod pathtrace;
mod raster;
mod tonemap;
mod vertex;
mod vertex_area;

pub use arealight::{AreaLights, AreaSample};
pub use camera::{CameraRig, frame_bounds, frame_bounds_from};
pub use envlight::{EnvLight, EnvSample, luminance};
pub use pathtrace::{PathConfig, PathTracerInputs, render_reference, render_reference_area};
pub use raster::{
    Background, Coverage, Fragment, GBuffer, RasterConfig, rasterize, render_raster, shade,
};
pub use tonemap::{expose, linear_to_srgb, to_srgb8, tone_map};
pub use vertex::{VertexConfig, VertexLighting, vertex_radiance};
pub use vertex_area::{AreaIrradianceConfig, IrradianceSplit, point_irradiance_area};

/// BSDF evaluation and sampling (exposed for tests and other renderers).
pub mod brdf {
    pub use crate::bsdf::{eval, pdf, sample};
}
