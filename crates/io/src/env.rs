//! Environment maps in any supported layout, always returned as lat-long.

use std::path::Path;

use prt_scene::{CubeMap, EnvironmentMap, RgbImage};

use crate::image::{ClampReport, load_rgb_image, load_rgb_image_from_bytes};
use crate::{IoError, Limits, read_file};

/// How the pixels of an environment image are laid out (conventions in `prt-envmap`'s
/// crate docs).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Layout {
    /// Guess from the aspect ratio: 2:1 lat-long, 1:1 angular probe, 3:4 vertical cross,
    /// 6:1 or 1:6 cube strip; anything else is an error asking for an explicit layout.
    Auto,
    /// Equirectangular, OpenEXR / Mitsuba 3 orientation (any size).
    LatLong,
    /// Debevec's angular light probe (square).
    Probe,
    /// Vertical cross, `3N × 4N`.
    VerticalCross,
    /// Six faces in `CubeMap` order and orientation, `6N × N` or `N × 6N`.
    CubeStrip,
}

/// How environment maps are loaded.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct EnvLoadOptions {
    /// Pixel layout of the file.
    pub layout: Layout,
    /// Size limits checked before decoding.
    pub limits: Limits,
    /// Width of the lat-long result when the file is in another layout (height is half);
    /// `None` picks `2 × probe size` for probes and `4 N` for cube layouts.
    pub output_width: Option<u32>,
    /// Stratified samples per axis and output texel when resampling (default 2).
    pub supersample: u32,
}

impl Default for EnvLoadOptions {
    fn default() -> Self {
        Self {
            layout: Layout::Auto,
            limits: Limits::default(),
            output_width: None,
            supersample: 2,
        }
    }
}

/// What loading an environment map did.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct EnvLoadReport {
    /// The layout used ([`Layout::Auto`] resolved).
    pub layout: Layout,
    /// Size of the image in the file (of one face for six separate files).
    pub source_width: u32,
    /// Height of the image in the file.
    pub source_height: u32,
    /// Negative and non-finite values clamped to zero.
    pub clamped: ClampReport,
}

/// Loads an environment map (OpenEXR or Radiance HDR) in `layout` and returns it as
/// lat-long, resampling other layouts. Negative, NaN and infinite channel values are
/// clamped to zero (use [`load_environment_with`] to see how many).
pub fn load_environment(path: impl AsRef<Path>, layout: Layout) -> Result<EnvironmentMap, IoError> {
    let options = EnvLoadOptions {
        layout,
        ..EnvLoadOptions::default()
    };
    load_environment_with(path, &options).map(|(m, _)| m)
}

/// [`load_environment`] with explicit options, also returning what was clamped.
pub fn load_environment_with(
    path: impl AsRef<Path>,
    options: &EnvLoadOptions,
) -> Result<(EnvironmentMap, EnvLoadReport), IoError> {
    let path = path.as_ref();
    let bytes = read_file(path, &options.limits)?;
    load_environment_from_bytes(&bytes, path, options)
}

/// [`load_environment_with`] from memory; `path` names the source in messages.
pub fn load_environment_from_bytes(
    bytes: &[u8],
    path: &Path,
    options: &EnvLoadOptions,
) -> Result<(EnvironmentMap, EnvLoadReport), IoError> {
    let (image, clamped) = load_rgb_image_from_bytes(bytes, path, &options.limits)?;
    let (w, h) = (image.width, image.height);
    let layout = resolve_layout(options.layout, w, h, path)?;
    let map = to_latlong(image, layout, options, path)?;
    Ok((
        map,
        EnvLoadReport {
            layout,
            source_width: w,
            source_height: h,
            clamped,
        },
    ))
}

/// Loads a cube map from six square images in the order +X, −X, +Y, −Y, +Z, −Z, each in
/// the `CubeMap` (OpenGL) orientation, and returns it as lat-long. The report gives the
/// layout as [`Layout::CubeStrip`] and the size of one face.
pub fn load_environment_cube_faces<P: AsRef<Path>>(
    paths: &[P; 6],
    options: &EnvLoadOptions,
) -> Result<(EnvironmentMap, EnvLoadReport), IoError> {
    let mut faces: Vec<Vec<[f32; 3]>> = Vec::with_capacity(6);
    let mut clamped = ClampReport::default();
    let mut size = None;
    for p in paths {
        let p = p.as_ref();
        let (img, c) = load_rgb_image(p, &options.limits)?;
        if img.width != img.height {
            return Err(IoError::invalid(
                p,
                format!("cube face is {}×{}, not square", img.width, img.height),
            ));
        }
        if *size.get_or_insert(img.width) != img.width {
            return Err(IoError::invalid(
                p,
                format!(
                    "cube face is {0}×{0}, other faces are {1}×{1}",
                    img.width,
                    size.unwrap_or(0)
                ),
            ));
        }
        clamped.n_negative += c.n_negative;
        clamped.n_non_finite += c.n_non_finite;
        clamped.most_negative = clamped.most_negative.min(c.most_negative);
        faces.push(img.texels);
    }
    let n = size.unwrap_or(0);
    let mut it = faces.into_iter();
    let cube = CubeMap {
        face_size: n,
        faces: std::array::from_fn(|_| it.next().unwrap_or_default()),
    };
    let width = options.output_width.unwrap_or(4 * n).max(2);
    let map = prt_envmap::latlong_from_cube(&cube, width, (width / 2).max(1), options.supersample);
    Ok((
        map,
        EnvLoadReport {
            layout: Layout::CubeStrip,
            source_width: n,
            source_height: n,
            clamped,
        },
    ))
}

fn resolve_layout(layout: Layout, w: u32, h: u32, path: &Path) -> Result<Layout, IoError> {
    let (w64, h64) = (u64::from(w), u64::from(h));
    let guessed = match layout {
        Layout::Auto if w64 == 2 * h64 => Layout::LatLong,
        Layout::Auto if w64 == h64 => Layout::Probe,
        Layout::Auto if 4 * w64 == 3 * h64 => Layout::VerticalCross,
        Layout::Auto if w64 == 6 * h64 || h64 == 6 * w64 => Layout::CubeStrip,
        Layout::Auto => {
            return Err(IoError::unsupported(
                path,
                format!(
                    "cannot guess the layout of a {w}×{h} image (2:1 lat-long, 1:1 probe, 3:4 cross, 6:1 strip); give one explicitly"
                ),
            ));
        }
        other => other,
    };
    let ok = match guessed {
        Layout::VerticalCross => w.is_multiple_of(3) && 4 * w64 == 3 * h64,
        Layout::CubeStrip => w64 == 6 * h64 || h64 == 6 * w64,
        Layout::Probe => w == h,
        _ => true,
    };
    if !ok || w == 0 || h == 0 {
        return Err(IoError::invalid(
            path,
            format!(
                "a {w}×{h} image cannot be a {guessed:?} map (probe is square, cross 3N×4N, strip 6N×N or N×6N)"
            ),
        ));
    }
    Ok(guessed)
}

fn to_latlong(
    image: RgbImage,
    layout: Layout,
    o: &EnvLoadOptions,
    path: &Path,
) -> Result<EnvironmentMap, IoError> {
    let out = |default: u32| {
        let w = o.output_width.unwrap_or(default).max(2);
        (w, (w / 2).max(1))
    };
    let ss = o.supersample.max(1);
    let map = match layout {
        Layout::LatLong | Layout::Auto => EnvironmentMap::from_image(image),
        Layout::Probe => {
            let (w, h) = out(2 * image.width);
            o.limits.check_pixels(path, u64::from(w), u64::from(h))?;
            prt_envmap::latlong_from_probe(&image, w, h, ss)
        }
        Layout::VerticalCross => {
            let (w, h) = out(4 * (image.width / 3));
            o.limits.check_pixels(path, u64::from(w), u64::from(h))?;
            prt_envmap::latlong_from_cross(&image, w, h, ss)
        }
        Layout::CubeStrip => {
            let cube = prt_envmap::cube_from_strip(&image);
            let (w, h) = out(4 * cube.face_size);
            o.limits.check_pixels(path, u64::from(w), u64::from(h))?;
            prt_envmap::latlong_from_cube(&cube, w, h, ss)
        }
    };
    map.validate().map_err(|e| IoError::invalid(path, e))?;
    Ok(map)
}
