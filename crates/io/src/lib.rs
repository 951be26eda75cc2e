//! File formats for the `prt` toolkit; the only library crate that touches files.
//!
//! # Entry points
//!
//! | need | function | formats |
//! |---|---|---|
//! | a triangle mesh | [`load_mesh`], [`load_mesh_with`] ([`MeshLoadOptions`]: limits, welding, tangents) | `.obj` (`tobj`), `.ply` / `.ply.gz` ASCII and binary LE/BE (`ply-rs-bw`, `flate2`), `.off` (by hand), `.gltf` / `.glb` (`gltf`) |
//! | a glTF scene with skins and animations | [`load_gltf_scene`] | `.gltf`, `.glb` |
//! | an animated scene (objects, materials, motions) | [`load_gltf_animated`] | `.gltf`, `.glb` |
//! | an environment map, as lat-long | [`load_environment`], [`load_environment_with`] ([`EnvLoadOptions`], [`Layout`]), [`load_environment_cube_faces`] | OpenEXR (DWAA/DWAB included, `exr` ≥ 1.74) and Radiance `.hdr` (`image`), in lat-long, angular probe, vertical cross, cube strip or six files |
//! | a raw float image | [`load_rgb_image`] | OpenEXR, Radiance `.hdr` |
//! | output | [`write_png_srgb`], [`write_apng_srgb`] (animated), [`write_exr`], [`write_hdr`], [`write_obj`], [`write_atomically`] | all atomic: temporary file, then rename; symlinks written through, devices and FIFOs refused; [`remove_temporary_files`] for signal handlers |
//! | a bake archive | [`write_archive`], [`read_archive`], [`merge_archives`], [`mesh_hash`], [`write_sphere_json`] | safetensors + a checksummed, versioned header ([`archive`](crate::archive) module docs) |
//!
//! Every loader also has a `*_from_bytes` form, used by the fuzz tests.
//!
//! # What writers guarantee
//!
//! Everything goes through [`write_atomically`]: a temporary `.NAME.tmp-PID-K` beside the
//! target, synced and renamed onto it, removed on error. Outputs are regular files only: a
//! symbolic link is written through (its target replaced, the link kept); an existing
//! device (`/dev/full`), FIFO, socket or folder is refused (`Unsupported`), never streamed
//! to nor replaced. Live temporaries are registered so that a signal handler can delete
//! them ([`remove_temporary_files`]; the `prt` binary does on SIGINT / SIGTERM), and
//! stale ones of processes that no longer run are removed on the next write to the same
//! target.
//!
//! # What loaders guarantee
//!
//! - Meshes come back validated ([`prt_scene::TriangleMesh::validate`]): finite
//!   positions, indices in range, polygons fan-triangulated, unit normals in every case
//!   (the file's, normalised, else area-weighted), tangents where UVs exist. A mesh with
//!   no faces is an error (a PLY declaring `element face 0` is refused from its header,
//!   before its vertex data is read, gzipped or not), and so is one whose triangles all
//!   have zero area, or with a coordinate beyond [`prt_geom::MAX_ABS_COORDINATE`] (10¹²,
//!   where ray casting still works in `f32`). Degenerate triangles are kept and counted,
//!   OBJ polylines (`l`) are skipped and counted: [`MeshLoadReport`] from
//!   [`load_mesh_with_report`]. OBJ parse errors name their line. glTF meshes are placed by their node transforms (skinned ones
//!   by their joints' rest pose) and merged.
//! - Environment maps come back lat-long in the OpenEXR / Mitsuba 3 orientation (see
//!   [`prt_scene::EnvironmentMap`]); other layouts are resampled by `prt-envmap`
//!   (conventions in its crate docs). [`Layout::Auto`] guesses from the aspect ratio:
//!   2:1 lat-long, 1:1 probe, 3:4 vertical cross, 6:1 / 1:6 cube strip.
//! - **Negative, NaN and infinite pixel values are set to zero on load** and counted in
//!   [`EnvLoadReport::clamped`]: lossy DWAB compression leaves negative ringing (down to
//!   about −0.003 in typical maps and −3,894 beside the sun in some), which is not
//!   radiance. Radiance `.hdr` `EXPOSURE` headers are not applied (values are read as
//!   stored, as Mitsuba 3 does).
//! - Bad input gives an [`IoError`] naming the file and saying what is wrong and where,
//!   split by [`ErrorKind`]: `Io`, `Invalid` (truncated, unparsable, NaN / ∞
//!   coordinates, indices out of range, counts larger than the file can hold),
//!   `Unsupported` (OFF variants such as `COFF` / `NOFF` / binary, PLY triangle strips,
//!   sparse glTF accessors, required glTF extensions, EXR without R, G, B) and `Limit`
//!   ([`Limits`]). Header counts are checked against the file length and the limits
//!   before anything is allocated from them. Third-party decoders run under a panic
//!   guard that turns a panic into an `Invalid` error ("decoder panicked"); the fuzz
//!   tests assert it never fires.
//!
//! # What this crate does not do
//!
//! No materials or textures from OBJ / glTF, no morph targets, no PLY triangle strips,
//! no OFF variants beyond plain `OFF`, no LDR environment maps.

pub mod archive;
pub mod btf;
mod env;
mod error;
mod image;
mod mesh;
mod write;

pub use archive::{
    ARCHIVE_FORMAT_VERSION, Archive, ArchiveExpect, ArchiveHeader, ArchiveKind, Tensor, TensorData,
    archive_bytes, archive_from_bytes, merge_archives, mesh_hash, read_archive, read_archive_with,
    write_archive, write_sphere_json,
};
pub use env::{
    EnvLoadOptions, EnvLoadReport, Layout, load_environment, load_environment_cube_faces,
    load_environment_from_bytes, load_environment_with,
};
pub use error::{ErrorKind, IoError, Limits};
pub use image::{
    ClampReport, ImageFormat, clamp_texels, load_rgb_image, load_rgb_image_from_bytes,
};
pub use mesh::gltf::{
    load_gltf_animated, load_gltf_animated_from_bytes, load_gltf_scene, load_gltf_scene_from_bytes,
    load_gltf_scene_with,
};
pub use mesh::{
    MeshFormat, MeshLoadOptions, MeshLoadReport, load_mesh, load_mesh_from_bytes,
    load_mesh_from_bytes_with_report, load_mesh_with, load_mesh_with_report,
};
pub use write::{
    ImageView, PAUSE_ENV, linear_to_srgb, live_temporary_files, remove_stale_temporaries,
    remove_temporary_files, write_apng_srgb, write_atomically, write_exr, write_hdr, write_obj,
    write_png_srgb,
};

pub(crate) use error::guard;

use std::io::Read;
use std::path::Path;

/// Reads a whole file, refusing files over `limits.max_file_bytes`.
pub(crate) fn read_file(path: &Path, limits: &Limits) -> Result<Vec<u8>, IoError> {
    let file = std::fs::File::open(path).map_err(|e| IoError::io(path, e))?;
    let len = file.metadata().map_err(|e| IoError::io(path, e))?.len();
    if len > limits.max_file_bytes {
        return Err(IoError::limit(
            path,
            format!("file has {len} bytes, limit {}", limits.max_file_bytes),
        ));
    }
    let mut bytes = Vec::with_capacity(len as usize);
    file.take(limits.max_file_bytes + 1)
        .read_to_end(&mut bytes)
        .map_err(|e| IoError::io(path, e))?;
    Ok(bytes)
}

/// The first (up to) `n` bytes of gzip data, decompressed; errors give a shorter prefix.
pub(crate) fn gunzip_prefix(bytes: &[u8], n: u64) -> Vec<u8> {
    let mut out = Vec::new();
    let _ = flate2::read::MultiGzDecoder::new(bytes)
        .take(n)
        .read_to_end(&mut out);
    out
}

/// Decompresses gzip data, refusing more than `limits.max_file_bytes` of output.
pub(crate) fn gunzip(bytes: &[u8], path: &Path, limits: &Limits) -> Result<Vec<u8>, IoError> {
    let mut out = Vec::new();
    flate2::read::MultiGzDecoder::new(bytes)
        .take(limits.max_file_bytes + 1)
        .read_to_end(&mut out)
        .map_err(|e| IoError::invalid(path, format!("gzip: {}", e.to_string().to_lowercase())))?;
    if out.len() as u64 > limits.max_file_bytes {
        return Err(IoError::limit(
            path,
            format!("gzip data inflates past {} bytes", limits.max_file_bytes),
        ));
    }
    Ok(out)
}
