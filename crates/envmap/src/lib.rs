//! Algorithms on environment maps: lookup, resampling between layouts, rotation and
//! spherical-harmonic projection.
//!
//! Every map here uses the conventions of `prt-scene`: [`EnvironmentMap`] is lat-long
//! (OpenEXR / Mitsuba 3: top row +Y, +Z at the image centre, +X at `u = 0.25`) and
//! [`CubeMap`] follows the OpenGL / Vulkan cube-map convention. The two other layouts
//! that files come in are defined here:
//!
//! - **Angular light probe** (Debevec's "angular map" of a mirror-ball photograph), a
//!   square image; with `(u, v) ∈ [−1,1]²` (u right, v up) and `r = √(u² + v²) ≤ 1`,
//!   the direction is `θ = π r`, `d = (u/r · sin θ, v/r · sin θ, cos θ)`: the centre is
//!   +Z, the rim is −Z, +X is to the right and +Y up. Pixels with `r > 1` are unused.
//!   Inverse: `r = acos(d_z) / (π √(d_x² + d_y²))`, `(u, v) = r (d_x, d_y)`
//!   (Debevec, "Light probe image gallery", angular map formula).
//! - **Vertical cross**, a `3N × 4N` image: the cube unfolded and seen from the inside,
//!   centre face +Z (the lat-long image centre), +Y above it, −Y below it, −Z at the
//!   bottom (so it appears upside down), +X to the left and −X to the right. With face
//!   coordinates `a` (right) and `b` (down) in `[−1, 1]` the directions are
//!   +Z `(−a, −b, 1)`, +Y `(−a, 1, b)`, −Y `(−a, −1, −b)`, −Z `(−a, b, −1)`,
//!   +X `(1, −b, a)`, −X `(−1, −b, −a)`; neighbouring faces meet without seams, as in a
//!   lat-long image. The six unused `N × N` corners are ignored.
//! - **Cube strip**, six faces in [`CubeMap`] order and orientation side by side
//!   (`6N × N`) or stacked (`N × 6N`).
//!
//! Entry points: [`sample_bilinear`], [`sample_cube_bilinear`], [`cube_from_latlong`],
//! [`latlong_from_cube`], [`latlong_from_probe`], [`probe_from_latlong`],
//! [`latlong_from_cross`], [`cross_from_latlong`], [`cube_from_strip`],
//! [`strip_from_cube`], [`rotate`], [`project_sh`] (the one SH projection of a map, to a
//! [`prt_sh::ShLight`]), [`eval_sh_map`].
//!
//! Resampling takes `supersample²` stratified samples per output texel, weighted by
//! their solid angle, each read by bilinear interpolation; this is a box filter of the
//! output footprint, not an exact area integral of the input.
//!
//! What this crate does not do: no file IO (see `prt-io`), no importance sampling
//! (see `prt-render`), no filtering for glossy prefiltering.

mod layout;
mod sample;
mod shproj;

pub use layout::{
    cross_from_latlong, cube_from_latlong, cube_from_strip, latlong_from_cross, latlong_from_cube,
    latlong_from_probe, probe_direction, probe_from_latlong, probe_uv, strip_from_cube,
};
pub use sample::{rotate, sample_bilinear, sample_cube_bilinear};
pub use shproj::{eval_sh_map, project_sh};

pub use prt_scene::{CubeFace, CubeMap, EnvironmentMap, RgbImage};

use glam::Vec3;
use rayon::prelude::*;

/// Builds a lat-long map whose texel is the solid-angle-weighted mean of `f` over
/// `supersample²` stratified directions inside the texel (`supersample ≥ 1`).
pub fn latlong_from_fn(
    width: u32,
    height: u32,
    supersample: u32,
    f: impl Fn(Vec3) -> [f32; 3] + Sync,
) -> EnvironmentMap {
    let ss = supersample.max(1);
    let rows: Vec<Vec<[f32; 3]>> = (0..height)
        .into_par_iter()
        .map(|j| {
            (0..width)
                .map(|i| {
                    let mut acc = [0.0f64; 3];
                    let mut wsum = 0.0f64;
                    for b in 0..ss {
                        let v = (j as f32 + (b as f32 + 0.5) / ss as f32) / height as f32;
                        // Solid angle of a sub-cell is proportional to sin θ.
                        let w = f64::from((std::f32::consts::PI * v).sin()).max(1e-12);
                        for a in 0..ss {
                            let u = (i as f32 + (a as f32 + 0.5) / ss as f32) / width as f32;
                            let c = f(prt_scene::latlong_direction(u, v));
                            for k in 0..3 {
                                acc[k] += w * f64::from(c[k]);
                            }
                            wsum += w;
                        }
                    }
                    acc.map(|x| (x / wsum) as f32)
                })
                .collect()
        })
        .collect();
    EnvironmentMap {
        width,
        height,
        texels: rows.concat(),
    }
}

/// Builds a cube map whose texel is the solid-angle-weighted mean of `f` over
/// `supersample²` stratified directions inside the texel (`supersample ≥ 1`).
pub fn cube_from_fn(
    face_size: u32,
    supersample: u32,
    f: impl Fn(Vec3) -> [f32; 3] + Sync,
) -> CubeMap {
    let ss = supersample.max(1);
    let n = face_size;
    let faces: Vec<Vec<[f32; 3]>> = CubeFace::ALL
        .par_iter()
        .map(|&face| {
            let mut out = Vec::with_capacity(n as usize * n as usize);
            for j in 0..n {
                for i in 0..n {
                    let mut acc = [0.0f64; 3];
                    let mut wsum = 0.0f64;
                    for b in 0..ss {
                        let t = (j as f32 + (b as f32 + 0.5) / ss as f32) / n as f32;
                        for a in 0..ss {
                            let s = (i as f32 + (a as f32 + 0.5) / ss as f32) / n as f32;
                            let (x, y) = (2.0 * s - 1.0, 2.0 * t - 1.0);
                            // dω ∝ (1 + x² + y²)^(-3/2) on a cube face.
                            let w = f64::from((1.0 + x * x + y * y).powf(-1.5));
                            let c = f(prt_scene::cube_direction(face, s, t));
                            for k in 0..3 {
                                acc[k] += w * f64::from(c[k]);
                            }
                            wsum += w;
                        }
                    }
                    out.push(acc.map(|x| (x / wsum) as f32));
                }
            }
            out
        })
        .collect();
    let mut it = faces.into_iter();
    CubeMap {
        face_size,
        faces: std::array::from_fn(|_| it.next().unwrap_or_default()),
    }
}

/// Builds a plain image whose pixel is the mean of `f(x, y)` over `supersample²` stratified
/// positions inside the pixel, in continuous pixel coordinates (`(0,0)` is the top-left
/// corner). `f` returns `None` for positions outside the layout (those samples are
/// dropped; a pixel with no valid sample is black).
pub(crate) fn image_from_fn(
    width: u32,
    height: u32,
    supersample: u32,
    f: impl Fn(f32, f32) -> Option<[f32; 3]> + Sync,
) -> RgbImage {
    let ss = supersample.max(1);
    let rows: Vec<Vec<[f32; 3]>> = (0..height)
        .into_par_iter()
        .map(|j| {
            (0..width)
                .map(|i| {
                    let mut acc = [0.0f64; 3];
                    let mut n = 0u32;
                    for b in 0..ss {
                        for a in 0..ss {
                            let x = i as f32 + (a as f32 + 0.5) / ss as f32;
                            let y = j as f32 + (b as f32 + 0.5) / ss as f32;
                            if let Some(c) = f(x, y) {
                                for k in 0..3 {
                                    acc[k] += f64::from(c[k]);
                                }
                                n += 1;
                            }
                        }
                    }
                    if n == 0 {
                        [0.0; 3]
                    } else {
                        acc.map(|x| (x / f64::from(n)) as f32)
                    }
                })
                .collect()
        })
        .collect();
    RgbImage {
        width,
        height,
        texels: rows.concat(),
    }
}
