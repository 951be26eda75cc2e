//! Writers. Each writes to a temporary file beside the target and renames it into place,
//! so a failed or interrupted write never leaves a partial file under the final name.

use std::fs::File;
use std::io::{BufWriter, Write};
use std::path::{Path, PathBuf};
use std::sync::Mutex;
use std::sync::atomic::{AtomicU64, Ordering};

use prt_scene::{EnvironmentMap, RgbImage, TriangleMesh};

use crate::IoError;

/// A borrowed linear RGB image, row-major, top row first.
#[derive(Clone, Copy, Debug)]
pub struct ImageView<'a> {
    /// Width in pixels.
    pub width: u32,
    /// Height in pixels.
    pub height: u32,
    /// `width × height` texels.
    pub texels: &'a [[f32; 3]],
}

impl<'a> From<&'a RgbImage> for ImageView<'a> {
    fn from(i: &'a RgbImage) -> Self {
        Self {
            width: i.width,
            height: i.height,
            texels: &i.texels,
        }
    }
}

impl<'a> From<&'a EnvironmentMap> for ImageView<'a> {
    fn from(m: &'a EnvironmentMap) -> Self {
        Self {
            width: m.width,
            height: m.height,
            texels: &m.texels,
        }
    }
}

impl ImageView<'_> {
    fn check(&self, path: &Path) -> Result<(), IoError> {
        if self.width == 0
            || self.height == 0
            || self.texels.len() != self.width as usize * self.height as usize
        {
            return Err(IoError::invalid(
                path,
                format!(
                    "cannot write {} texels as a {}×{} image",
                    self.texels.len(),
                    self.width,
                    self.height
                ),
            ));
        }
        Ok(())
    }
}

static TEMP_COUNTER: AtomicU64 = AtomicU64::new(0);

/// Temporary files being written by this process, removed by [`remove_temporary_files`].
static LIVE_TEMPORARIES: Mutex<Vec<PathBuf>> = Mutex::new(Vec::new());

/// Environment variable that makes [`write_atomically`] sleep this many milliseconds after
/// creating its temporary file, so that tests can interrupt a write deterministically.
/// Not for users.
pub const PAUSE_ENV: &str = "PRT_TEST_PAUSE_WRITE_MS";

/// Most symbolic links followed from an output path to its target (as Linux's `ELOOP`).
const MAX_LINK_DEPTH: usize = 40;

fn live() -> std::sync::MutexGuard<'static, Vec<PathBuf>> {
    LIVE_TEMPORARIES
        .lock()
        .unwrap_or_else(std::sync::PoisonError::into_inner)
}

/// Removes every temporary file that a [`write_atomically`] of this process has created and
/// not yet renamed into place; returns how many were removed. Called by the `prt` binary's
/// SIGINT / SIGTERM handler before it exits, so that an interrupted write leaves nothing.
pub fn remove_temporary_files() -> usize {
    live()
        .drain(..)
        .filter(|p| std::fs::remove_file(p).is_ok())
        .count()
}

/// How many temporary files are being written now (for tests).
pub fn live_temporary_files() -> usize {
    live().len()
}

/// The name of a temporary file of ours for the target file name `name`:
/// `.NAME.tmp-PID-K`, and the PID of such a name.
fn temp_name(name: &str, pid: u32, k: u64) -> String {
    format!(".{name}.tmp-{pid}-{k}")
}

fn temp_pid(file_name: &str, name: &str) -> Option<u32> {
    let rest = file_name.strip_prefix(&format!(".{name}.tmp-"))?;
    let (pid, k) = rest.split_once('-')?;
    k.parse::<u64>().ok()?;
    pid.parse().ok()
}

/// Whether a process with this id is running (Linux: `/proc/PID` exists). Elsewhere every
/// process counts as alive, so that no other process's temporary file is ever removed.
fn process_alive(pid: u32) -> bool {
    if cfg!(target_os = "linux") {
        Path::new("/proc").join(pid.to_string()).exists()
    } else {
        true
    }
}

/// Removes stale temporary files of ours beside `target`: names `.NAME.tmp-PID-K` whose
/// process is gone (a write killed before it could clean up). Returns how many.
pub fn remove_stale_temporaries(target: &Path) -> usize {
    let Some(name) = target.file_name().map(|n| n.to_string_lossy().into_owned()) else {
        return 0;
    };
    let dir = match target.parent() {
        Some(d) if !d.as_os_str().is_empty() => d,
        _ => Path::new("."),
    };
    let Ok(entries) = std::fs::read_dir(dir) else {
        return 0;
    };
    let me = std::process::id();
    entries
        .flatten()
        .filter(|e| {
            let f = e.file_name().to_string_lossy().into_owned();
            temp_pid(&f, &name).is_some_and(|pid| pid != me && !process_alive(pid))
                && e.file_type().is_ok_and(|t| t.is_file())
        })
        .filter(|e| std::fs::remove_file(e.path()).is_ok())
        .count()
}

/// The file an output path really names: symbolic links followed (relative links against
/// the link's folder), up to [`MAX_LINK_DEPTH`]. A dangling link gives the missing target,
/// which is then created.
fn resolve_output(path: &Path) -> Result<PathBuf, IoError> {
    let mut p = path.to_path_buf();
    for _ in 0..MAX_LINK_DEPTH {
        match std::fs::symlink_metadata(&p) {
            Ok(m) if m.file_type().is_symlink() => {
                let link = std::fs::read_link(&p).map_err(|e| IoError::io(path, e))?;
                p = match p.parent() {
                    Some(dir) if link.is_relative() => dir.join(link),
                    _ => link,
                };
            }
            _ => return Ok(p),
        }
    }
    Err(IoError::invalid(
        path,
        format!("more than {MAX_LINK_DEPTH} symbolic links to follow"),
    ))
}

/// Refuses an existing output that is not a regular file: a folder, a device, a FIFO or
/// a socket is never replaced by a file, nor streamed to.
fn check_regular(path: &Path, target: &Path) -> Result<(), IoError> {
    let Ok(m) = std::fs::metadata(target) else {
        return Ok(());
    };
    let t = m.file_type();
    if t.is_file() {
        return Ok(());
    }
    let what = if t.is_dir() {
        "a folder"
    } else {
        special_kind(&t)
    };
    let via = if target != path {
        format!(" (through a link to {})", target.display())
    } else {
        String::new()
    };
    Err(IoError::unsupported(
        path,
        format!(
            "the output is {what}{via}, not a regular file: outputs are written only to regular files (atomically, by renaming a temporary file)"
        ),
    ))
}

#[cfg(unix)]
fn special_kind(t: &std::fs::FileType) -> &'static str {
    use std::os::unix::fs::FileTypeExt;
    if t.is_char_device() {
        "a character device"
    } else if t.is_block_device() {
        "a block device"
    } else if t.is_fifo() {
        "a fifo (named pipe)"
    } else if t.is_socket() {
        "a socket"
    } else {
        "a special file"
    }
}

#[cfg(not(unix))]
fn special_kind(_: &std::fs::FileType) -> &'static str {
    "a special file"
}

/// Runs `write` on a buffered temporary file beside the target, then flushes, syncs and
/// renames it onto the target; on any error the temporary file is removed.
///
/// - The target is `path` with symbolic links followed: a link is written *through*
///   (its target is replaced atomically, the link is kept).
/// - An existing target that is not a regular file (folder, device such as `/dev/full`,
///   FIFO, socket) is refused with [`ErrorKind::Unsupported`](crate::ErrorKind): nothing is
///   streamed to it and it is never replaced.
/// - An existing target's permissions are kept.
/// - The temporary file `.NAME.tmp-PID-K` is registered until renamed, so that a signal
///   handler can remove it ([`remove_temporary_files`]); stale ones left by processes that
///   no longer run are removed first ([`remove_stale_temporaries`]).
pub fn write_atomically(
    path: &Path,
    write: impl FnOnce(&mut BufWriter<File>) -> Result<(), IoError>,
) -> Result<(), IoError> {
    let target = resolve_output(path)?;
    check_regular(path, &target)?;
    remove_stale_temporaries(&target);
    let name = target
        .file_name()
        .map(|n| n.to_string_lossy().into_owned())
        .ok_or_else(|| IoError::invalid(path, "the output path has no file name"))?;
    let k = TEMP_COUNTER.fetch_add(1, Ordering::Relaxed);
    let tmp = target.with_file_name(temp_name(&name, std::process::id(), k));
    let file = {
        let mut live = live();
        let file = File::create(&tmp).map_err(|e| IoError::io(path, e))?;
        live.push(tmp.clone());
        file
    };
    let result = (|| {
        if let Ok(m) = std::fs::metadata(&target) {
            let _ = std::fs::set_permissions(&tmp, m.permissions());
        }
        if let Some(ms) = std::env::var(PAUSE_ENV)
            .ok()
            .and_then(|v| v.parse::<u64>().ok())
        {
            std::thread::sleep(std::time::Duration::from_millis(ms));
        }
        let mut w = BufWriter::new(file);
        write(&mut w)?;
        let file = w
            .into_inner()
            .map_err(|e| IoError::io(path, e.into_error()))?;
        file.sync_all().map_err(|e| IoError::io(path, e))?;
        std::fs::rename(&tmp, &target).map_err(|e| IoError::io(path, e))
    })();
    let mut live = live();
    if result.is_err() {
        let _ = std::fs::remove_file(&tmp);
    }
    live.retain(|p| p != &tmp);
    result
}

/// The sRGB transfer function (IEC 61966-2-1) of a linear value, clamped to `[0, 1]`
/// (NaN gives 0).
pub fn linear_to_srgb(x: f32) -> f32 {
    let x = if x.is_nan() { 0.0 } else { x.clamp(0.0, 1.0) };
    if x <= 0.003_130_8 {
        12.92 * x
    } else {
        1.055 * x.powf(1.0 / 2.4) - 0.055
    }
}

/// Writes an 8-bit sRGB PNG: each linear channel is clamped to `[0, 1]`, encoded with the
/// sRGB transfer function and rounded. No exposure or tone mapping is applied here.
pub fn write_png_srgb<'a>(
    path: impl AsRef<Path>,
    image: impl Into<ImageView<'a>>,
) -> Result<(), IoError> {
    use image::ImageEncoder;
    let path = path.as_ref();
    let img = image.into();
    img.check(path)?;
    let bytes: Vec<u8> = img
        .texels
        .iter()
        .flat_map(|t| t.map(|c| (linear_to_srgb(c) * 255.0 + 0.5) as u8))
        .collect();
    write_atomically(path, |w| {
        image::codecs::png::PngEncoder::new(w)
            .write_image(
                &bytes,
                img.width,
                img.height,
                image::ExtendedColorType::Rgb8,
            )
            .map_err(|e| IoError::invalid(path, format!("png encoding: {e}")))
    })
}

/// Writes an animated 8-bit sRGB PNG (APNG, looping forever) of `frames`, each shown for
/// `1 / fps` seconds, encoded as [`write_png_srgb`] encodes one image; viewers without APNG
/// support show the first frame. All frames must have the first one's size; at least one
/// frame, `fps` in `1..=1000`.
pub fn write_apng_srgb(
    path: impl AsRef<Path>,
    frames: &[ImageView<'_>],
    fps: u16,
) -> Result<(), IoError> {
    let path = path.as_ref();
    let first = frames
        .first()
        .ok_or_else(|| IoError::invalid(path, "an animation needs at least one frame"))?;
    if !(1..=1000).contains(&fps) {
        return Err(IoError::invalid(
            path,
            format!("frame rate {fps} is outside 1..=1000"),
        ));
    }
    for (k, f) in frames.iter().enumerate() {
        f.check(path)?;
        if (f.width, f.height) != (first.width, first.height) {
            return Err(IoError::invalid(
                path,
                format!(
                    "frame {k} is {}x{}, frame 0 is {}x{}",
                    f.width, f.height, first.width, first.height
                ),
            ));
        }
    }
    let n = u32::try_from(frames.len())
        .map_err(|_| IoError::invalid(path, "too many frames for an APNG"))?;
    let png_err = |e: png::EncodingError| IoError::invalid(path, format!("apng encoding: {e}"));
    write_atomically(path, |w| {
        let mut enc = png::Encoder::new(w, first.width, first.height);
        enc.set_color(png::ColorType::Rgb);
        enc.set_depth(png::BitDepth::Eight);
        enc.set_animated(n, 0).map_err(png_err)?;
        enc.set_frame_delay(1, fps).map_err(png_err)?;
        let mut writer = enc.write_header().map_err(png_err)?;
        for f in frames {
            let bytes: Vec<u8> = f
                .texels
                .iter()
                .flat_map(|t| t.map(|c| (linear_to_srgb(c) * 255.0 + 0.5) as u8))
                .collect();
            writer.write_image_data(&bytes).map_err(png_err)?;
        }
        writer.finish().map_err(png_err)
    })
}

/// Writes a float32 RGB OpenEXR file with lossless ZIP compression.
pub fn write_exr<'a>(
    path: impl AsRef<Path>,
    image: impl Into<ImageView<'a>>,
) -> Result<(), IoError> {
    use exr::prelude::*;
    let path = path.as_ref();
    let img = image.into();
    img.check(path)?;
    let w = img.width as usize;
    let channels = SpecificChannels::rgb(|p: Vec2<usize>| {
        let t = img.texels[p.y() * w + p.x()];
        (t[0], t[1], t[2])
    });
    let image =
        Image::from_encoded_channels((w, img.height as usize), Encoding::SMALL_LOSSLESS, channels);
    write_atomically(path, |out| {
        image
            .write()
            .to_buffered(out)
            .map_err(|e| IoError::invalid(path, format!("openexr encoding: {e}")))
    })
}

/// Writes a Radiance RGBE (`.hdr`) file. RGBE cannot hold negative values: they are
/// written as zero.
pub fn write_hdr<'a>(
    path: impl AsRef<Path>,
    image: impl Into<ImageView<'a>>,
) -> Result<(), IoError> {
    let path = path.as_ref();
    let img = image.into();
    img.check(path)?;
    let px: Vec<image::Rgb<f32>> = img
        .texels
        .iter()
        .map(|t| image::Rgb(t.map(|c| if c.is_finite() { c.max(0.0) } else { 0.0 })))
        .collect();
    write_atomically(path, |w| {
        image::codecs::hdr::HdrEncoder::new(w)
            .encode(&px, img.width as usize, img.height as usize)
            .map_err(|e| IoError::invalid(path, format!("radiance hdr encoding: {e}")))
    })
}

/// Writes a mesh as Wavefront OBJ with positions, normals, UVs when present, and
/// 1-based `f v/vt/vn` faces. Floats are written in Rust's shortest round-trip form, so
/// loading the file gives back the same `f32` values.
pub fn write_obj(path: impl AsRef<Path>, mesh: &TriangleMesh) -> Result<(), IoError> {
    let path = path.as_ref();
    mesh.validate()
        .map_err(|e| IoError::invalid(path, format!("cannot write an invalid mesh: {e}")))?;
    write_atomically(path, |w| {
        let io = |e| IoError::io(path, e);
        writeln!(
            w,
            "# written by prt-io: {} vertices, {} triangles",
            mesh.n_vertices(),
            mesh.n_triangles()
        )
        .map_err(io)?;
        for p in &mesh.positions {
            writeln!(w, "v {} {} {}", p.x, p.y, p.z).map_err(io)?;
        }
        if let Some(uvs) = &mesh.uvs {
            for t in uvs {
                writeln!(w, "vt {} {}", t.x, t.y).map_err(io)?;
            }
        }
        for n in &mesh.normals {
            writeln!(w, "vn {} {} {}", n.x, n.y, n.z).map_err(io)?;
        }
        for t in &mesh.triangles {
            let [a, b, c] = t.map(|i| i + 1);
            if mesh.uvs.is_some() {
                writeln!(w, "f {a}/{a}/{a} {b}/{b}/{b} {c}/{c}/{c}").map_err(io)?;
            } else {
                writeln!(w, "f {a}//{a} {b}//{b} {c}//{c}").map_err(io)?;
            }
        }
        Ok(())
    })
}
