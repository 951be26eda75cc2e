//! Decoding OpenEXR and Radiance HDR into linear RGB, with clamping of bad pixels.

use std::io::Cursor;
use std::path::Path;

use image::ImageDecoder;
use prt_scene::RgbImage;

use crate::{IoError, Limits, guard, read_file};

/// An image file format.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum ImageFormat {
    /// OpenEXR (any compression the `exr` crate decodes, DWAA/DWAB included).
    Exr,
    /// Radiance RGBE (`.hdr`).
    Hdr,
}

impl ImageFormat {
    /// The format from the file's magic bytes, else from its extension.
    pub fn detect(bytes: &[u8], path: &Path) -> Option<Self> {
        if bytes.starts_with(&[0x76, 0x2f, 0x31, 0x01]) {
            return Some(ImageFormat::Exr);
        }
        if bytes.starts_with(b"#?") {
            return Some(ImageFormat::Hdr);
        }
        let ext = path.extension()?.to_string_lossy().to_ascii_lowercase();
        match ext.as_str() {
            "exr" => Some(ImageFormat::Exr),
            "hdr" | "rgbe" | "pic" => Some(ImageFormat::Hdr),
            _ => None,
        }
    }
}

/// What clamping did to an image on load.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct ClampReport {
    /// Channel values below zero that were set to zero.
    pub n_negative: u64,
    /// NaN or infinite channel values that were set to zero.
    pub n_non_finite: u64,
    /// The most negative value seen (0 if none).
    pub most_negative: f32,
}

/// Sets negative, NaN and infinite channel values to zero and counts them.
///
/// Lossy compression (DWAA/DWAB) leaves small negative ringing around bright pixels
/// (down to −3,894 next to the sun in some Poly Haven 512 maps), which is not radiance;
/// +∞ is zeroed too because no finite bake can use it.
pub fn clamp_texels(texels: &mut [[f32; 3]]) -> ClampReport {
    let mut r = ClampReport::default();
    for t in texels.iter_mut().flat_map(|t| t.iter_mut()) {
        if !t.is_finite() {
            r.n_non_finite += 1;
            *t = 0.0;
        } else if *t < 0.0 {
            r.n_negative += 1;
            r.most_negative = r.most_negative.min(*t);
            *t = 0.0;
        }
    }
    r
}

/// Loads an EXR or HDR file as linear RGB, clamped (see [`clamp_texels`]).
pub fn load_rgb_image(
    path: impl AsRef<Path>,
    limits: &Limits,
) -> Result<(RgbImage, ClampReport), IoError> {
    let path = path.as_ref();
    let bytes = read_file(path, limits)?;
    load_rgb_image_from_bytes(&bytes, path, limits)
}

/// [`load_rgb_image`] from memory; `path` names the source in messages and its
/// extension is used when the magic bytes are not recognised.
pub fn load_rgb_image_from_bytes(
    bytes: &[u8],
    path: &Path,
    limits: &Limits,
) -> Result<(RgbImage, ClampReport), IoError> {
    let mut img = match ImageFormat::detect(bytes, path) {
        Some(ImageFormat::Exr) => decode_exr(bytes, path, limits)?,
        Some(ImageFormat::Hdr) => decode_hdr(bytes, path, limits)?,
        None => {
            return Err(IoError::unsupported(
                path,
                "unknown image format (expected openexr or radiance hdr)",
            ));
        }
    };
    let report = clamp_texels(&mut img.texels);
    Ok((img, report))
}

fn decode_exr(bytes: &[u8], path: &Path, limits: &Limits) -> Result<RgbImage, IoError> {
    use exr::prelude::*;
    let err = |e: exr::error::Error| match e {
        exr::error::Error::NotSupported(m) => {
            IoError::unsupported(path, format!("openexr: {}", m.to_lowercase()))
        }
        other => IoError::invalid(
            path,
            format!("openexr: {}", other.to_string().to_lowercase()),
        ),
    };
    guard(path, "exr", || {
        let meta = MetaData::read_from_buffered(Cursor::new(bytes), false).map_err(err)?;
        let mut has_rgb = false;
        for h in &meta.headers {
            limits.check_pixels(
                path,
                h.layer_size.width() as u64,
                h.layer_size.height() as u64,
            )?;
            let names: Vec<String> = h.channels.list.iter().map(|c| c.name.to_string()).collect();
            has_rgb |= ["R", "G", "B"].iter().all(|n| names.iter().any(|c| c == n)) && !h.deep;
        }
        if !has_rgb {
            let names: Vec<String> = meta
                .headers
                .iter()
                .flat_map(|h| h.channels.list.iter().map(|c| c.name.to_string()))
                .collect();
            return Err(IoError::unsupported(
                path,
                format!(
                    "no flat layer with r, g, b channels (channels: {})",
                    names.join(", ")
                ),
            ));
        }
        let image = read()
            .no_deep_data()
            .largest_resolution_level()
            .rgb_channels(
                |size: Vec2<usize>, _: &RgbChannels| (size.width(), vec![[0.0f32; 3]; size.area()]),
                |px: &mut (usize, Vec<[f32; 3]>), pos: Vec2<usize>, (r, g, b): (f32, f32, f32)| {
                    px.1[pos.y() * px.0 + pos.x()] = [r, g, b];
                },
            )
            .first_valid_layer()
            .all_attributes()
            .from_buffered(Cursor::new(bytes))
            .map_err(err)?;
        let size = image.layer_data.size;
        Ok(RgbImage {
            width: size.width() as u32,
            height: size.height() as u32,
            texels: image.layer_data.channel_data.pixels.1,
        })
    })
}

fn decode_hdr(bytes: &[u8], path: &Path, limits: &Limits) -> Result<RgbImage, IoError> {
    guard(path, "hdr", || {
        let err = |e: image::ImageError| {
            IoError::invalid(
                path,
                format!("radiance hdr: {}", e.to_string().to_lowercase()),
            )
        };
        let mut cursor = Cursor::new(bytes);
        let decoder = image::codecs::hdr::HdrDecoder::new(&mut cursor).map_err(err)?;
        let (w, h) = decoder.dimensions();
        if w == 0 || h == 0 {
            return Err(IoError::invalid(
                path,
                format!("radiance hdr: empty {w}×{h} image"),
            ));
        }
        limits.check_pixels(path, u64::from(w), u64::from(h))?;
        drop(decoder);
        // Every scanline takes at least one 4-byte RGBE group, whatever its encoding.
        let body = bytes.len() as u64 - cursor.position().min(bytes.len() as u64);
        if u64::from(h) * 4 > body {
            return Err(IoError::invalid(
                path,
                format!(
                    "radiance hdr: {w}×{h} image needs at least {} bytes of scanlines, the file has {body}",
                    u64::from(h) * 4
                ),
            ));
        }
        // Run-length encoding packs at most 127 pixels of a channel into 2 bytes (1/16 byte
        // per pixel); old-style repeat records can pack more, but a file claiming over 1024
        // pixels per byte of scanlines is treated as hostile rather than decoded into a
        // buffer its size cannot justify.
        let pixels = u64::from(w) * u64::from(h);
        if pixels > body.saturating_mul(1024) {
            return Err(IoError::invalid(
                path,
                format!(
                    "radiance hdr: {w}×{h} image claims {pixels} pixels from {body} bytes of scanlines (more than 1024 per byte)"
                ),
            ));
        }
        let decoder = image::codecs::hdr::HdrDecoder::new(Cursor::new(bytes)).map_err(err)?;
        let mut buf = vec![0u8; decoder.total_bytes() as usize];
        decoder.read_image(&mut buf).map_err(err)?;
        let texels = buf
            .chunks_exact(12)
            .map(|c| {
                let px: [f32; 3] = std::array::from_fn(|k| {
                    f32::from_ne_bytes([c[4 * k], c[4 * k + 1], c[4 * k + 2], c[4 * k + 3]])
                });
                rgbe_bucket_centre(px)
            })
            .collect();
        Ok(RgbImage {
            width: w,
            height: h,
            texels,
        })
    })
}

/// Moves an RGBE value decoded as `m · 2^(e−136)` (what `image` returns) to the centre of
/// its quantisation bucket, `(m + 0.5) · 2^(e−136)`, as Radiance's reference decoder
/// (`colr_color`) does. Writers (Radiance, `image`, Walter's `rgbe.c`) truncate, so
/// without this every `.hdr` map reads about 0.35 % dark (measured on the 64×32 assets
/// against their EXR twins). The exponent is recovered from the largest channel, whose
/// mantissa is in `[128, 256)` for normalised encodings.
fn rgbe_bucket_centre(px: [f32; 3]) -> [f32; 3] {
    let max = px[0].max(px[1]).max(px[2]);
    if !(max.is_normal() && max > 0.0) {
        return px;
    }
    let exp2 = ((max.to_bits() >> 23) & 0xff) as i32 - 127; // floor(log2(max))
    let half_unit = 2f32.powi(exp2 - 8); // 0.5 · 2^(floor(log2 max) − 7)
    px.map(|c| c + half_unit)
}
