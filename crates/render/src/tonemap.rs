//! Exposure and sRGB encoding for display.

use prt_scene::RgbImage;

/// The image scaled by `2^exposure_ev` (linear; NaN and negative values become 0).
pub fn expose(image: &RgbImage, exposure_ev: f32) -> RgbImage {
    let k = exposure_ev.exp2();
    RgbImage {
        width: image.width,
        height: image.height,
        texels: image
            .texels
            .iter()
            .map(|t| t.map(|c| if c.is_nan() { 0.0 } else { (c * k).max(0.0) }))
            .collect(),
    }
}

/// The image scaled by `2^exposure_ev`, then tone-mapped per channel by the extended
/// Reinhard curve `x (1 + x / w²) / (1 + x)` with white point `w` (maps `w` to 1; below
/// about 0.2 nearly linear), so bright regions (a lit sky in the background) roll off
/// instead of clipping. NaN and negative values become 0.
pub fn tone_map(image: &RgbImage, exposure_ev: f32, white: f32) -> RgbImage {
    let w2 = (white * white).max(1e-6);
    let mut out = expose(image, exposure_ev);
    for t in &mut out.texels {
        *t = t.map(|x| x * (1.0 + x / w2) / (1.0 + x));
    }
    out
}

/// The sRGB transfer function (IEC 61966-2-1) of a linear value clamped to `[0, 1]`.
#[inline]
pub fn linear_to_srgb(x: f32) -> f32 {
    let x = if x.is_nan() { 0.0 } else { x.clamp(0.0, 1.0) };
    if x <= 0.003_130_8 {
        12.92 * x
    } else {
        1.055 * x.powf(1.0 / 2.4) - 0.055
    }
}

/// 8-bit sRGB bytes (RGB interleaved, top row first) of the image after exposure, rounded
/// to nearest: what a PNG writer stores.
pub fn to_srgb8(image: &RgbImage, exposure_ev: f32) -> Vec<u8> {
    let k = exposure_ev.exp2();
    image
        .texels
        .iter()
        .flat_map(|t| t.map(|c| (linear_to_srgb(c * k) * 255.0 + 0.5) as u8))
        .collect()
}
