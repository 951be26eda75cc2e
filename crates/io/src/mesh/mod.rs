//! Mesh loaders: OBJ, PLY (ASCII / binary, optionally gzipped), OFF and glTF 2.0.

pub(crate) mod gltf;
mod obj;
mod off;
mod ply;

use std::path::Path;

use glam::{Vec2, Vec3};
use prt_scene::TriangleMesh;

use crate::{IoError, Limits, read_file};

/// A mesh file format.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum MeshFormat {
    /// Wavefront OBJ (`.obj`).
    Obj,
    /// Stanford PLY, ASCII or binary, optionally gzipped (`.ply`, `.ply.gz`).
    Ply,
    /// Object File Format, plain ASCII `OFF` only (`.off`).
    Off,
    /// glTF 2.0, JSON or binary (`.gltf`, `.glb`).
    Gltf,
}

impl MeshFormat {
    /// The format implied by a file name's extension (case-insensitive), if any.
    pub fn from_path(path: &Path) -> Option<Self> {
        let name = path.file_name()?.to_string_lossy().to_ascii_lowercase();
        let name = name.strip_suffix(".gz").unwrap_or(&name);
        let ext = name.rsplit_once('.')?.1;
        Some(match ext {
            "obj" => MeshFormat::Obj,
            "ply" => MeshFormat::Ply,
            "off" => MeshFormat::Off,
            "gltf" | "glb" => MeshFormat::Gltf,
            _ => return None,
        })
    }
}

/// How meshes are loaded.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct MeshLoadOptions {
    /// Size limits checked before allocating.
    pub limits: Limits,
    /// Merge vertices closer than this distance (see [`TriangleMesh::weld_vertices`]);
    /// `None` keeps the file's vertices as they are.
    pub weld_tolerance: Option<f32>,
    /// Compute tangent frames when the mesh has UVs (default `true`).
    pub compute_tangents: bool,
}

impl Default for MeshLoadOptions {
    fn default() -> Self {
        Self {
            limits: Limits::default(),
            weld_tolerance: None,
            compute_tangents: true,
        }
    }
}

/// What loading a mesh skipped or found suspicious, for the caller to report (the CLI
/// prints it on stderr). A mesh whose triangles are *all* degenerate is an error instead.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct MeshLoadReport {
    /// Triangles of zero area (repeated index, or collinear corners), kept in the mesh:
    /// they receive no rays and block none.
    pub degenerate_triangles: usize,
    /// OBJ polyline elements (`l` lines) ignored: they are not surfaces.
    pub ignored_lines: usize,
}

impl MeshLoadReport {
    /// Whether there is anything to warn about.
    pub fn is_clean(&self) -> bool {
        *self == Self::default()
    }
}

/// Loads a triangle mesh, choosing the format from the extension (`.obj`, `.ply`,
/// `.ply.gz`, `.off`, `.gltf`, `.glb`), with default options.
pub fn load_mesh(path: impl AsRef<Path>) -> Result<TriangleMesh, IoError> {
    load_mesh_with(path, &MeshLoadOptions::default())
}

/// Loads a triangle mesh with explicit options.
pub fn load_mesh_with(
    path: impl AsRef<Path>,
    options: &MeshLoadOptions,
) -> Result<TriangleMesh, IoError> {
    load_mesh_with_report(path, options).map(|(m, _)| m)
}

/// [`load_mesh_with`], also returning what was skipped or degenerate.
pub fn load_mesh_with_report(
    path: impl AsRef<Path>,
    options: &MeshLoadOptions,
) -> Result<(TriangleMesh, MeshLoadReport), IoError> {
    let path = path.as_ref();
    let format = MeshFormat::from_path(path).ok_or_else(|| {
        IoError::unsupported(
            path,
            "unknown mesh extension (expected .obj, .ply, .ply.gz, .off, .gltf or .glb)",
        )
    })?;
    if format == MeshFormat::Gltf {
        let scene = gltf::load_scene_file(path, &options.limits)?;
        let (mesh, degenerate) = finish(path, gltf::flatten(path, &scene)?, options)?;
        let report = MeshLoadReport {
            degenerate_triangles: degenerate,
            ..MeshLoadReport::default()
        };
        return Ok((mesh, report));
    }
    let bytes = read_file(path, &options.limits)?;
    load_mesh_from_bytes_with_report(&bytes, format, path, options)
}

/// Parses a mesh held in memory; `path` only names the source in error messages (and,
/// for glTF, is where relative buffer URIs would be resolved: from bytes they are
/// rejected). Gzipped PLY is recognised by its magic bytes.
pub fn load_mesh_from_bytes(
    bytes: &[u8],
    format: MeshFormat,
    path: &Path,
    options: &MeshLoadOptions,
) -> Result<TriangleMesh, IoError> {
    load_mesh_from_bytes_with_report(bytes, format, path, options).map(|(m, _)| m)
}

/// [`load_mesh_from_bytes`], also returning what was skipped or degenerate.
pub fn load_mesh_from_bytes_with_report(
    bytes: &[u8],
    format: MeshFormat,
    path: &Path,
    options: &MeshLoadOptions,
) -> Result<(TriangleMesh, MeshLoadReport), IoError> {
    let mut report = MeshLoadReport::default();
    let raw = match format {
        MeshFormat::Off => off::parse(bytes, path, &options.limits)?,
        MeshFormat::Obj => {
            let (raw, ignored_lines) = obj::parse(bytes, path, &options.limits)?;
            report.ignored_lines = ignored_lines;
            raw
        }
        MeshFormat::Ply => {
            if bytes.starts_with(&[0x1f, 0x8b]) {
                ply::precheck_header(&crate::gunzip_prefix(bytes, 1 << 16), path)?;
                let data = crate::gunzip(bytes, path, &options.limits)?;
                ply::parse(&data, path, &options.limits)?
            } else {
                ply::parse(bytes, path, &options.limits)?
            }
        }
        MeshFormat::Gltf => {
            let scene = gltf::load_scene_bytes(bytes, None, path, &options.limits)?;
            gltf::flatten(path, &scene)?
        }
    };
    let (mesh, degenerate) = finish(path, raw, options)?;
    report.degenerate_triangles = degenerate;
    Ok((mesh, report))
}

/// What a format parser produces before normals, tangents and validation.
pub(crate) struct RawMesh {
    pub positions: Vec<Vec3>,
    /// Per-vertex normals from the file, if complete.
    pub normals: Option<Vec<Vec3>>,
    pub uvs: Option<Vec<Vec2>>,
    pub triangles: Vec<[u32; 3]>,
}

/// Fan-triangulates a polygon `(v0, v1, v2), (v0, v2, v3), …`.
pub(crate) fn fan(poly: &[u32], out: &mut Vec<[u32; 3]>) {
    for k in 1..poly.len().saturating_sub(1) {
        out.push([poly[0], poly[k], poly[k + 1]]);
    }
}

/// Whether the triangle `t` has zero area, computed in f64 (exact zero only: a repeated
/// index or exactly collinear corners).
fn is_degenerate(p: &[Vec3], t: [u32; 3]) -> bool {
    let [a, b, c] = t.map(|i| p[i as usize].as_dvec3());
    (b - a).cross(c - a).length_squared() == 0.0
}

/// Checks finiteness, extents and index ranges, counts degenerate triangles (refusing a
/// mesh made only of them), fills normals (area-weighted where the file has none or a
/// zero-length one), tangents and welding, and validates. Returns the mesh and the
/// number of degenerate triangles.
pub(crate) fn finish(
    path: &Path,
    raw: RawMesh,
    options: &MeshLoadOptions,
) -> Result<(TriangleMesh, usize), IoError> {
    let n = raw.positions.len();
    if let Some(i) = raw.positions.iter().position(|p| !p.is_finite()) {
        return Err(IoError::invalid(
            path,
            format!(
                "vertex {i} has a non-finite coordinate {:?}",
                raw.positions[i]
            ),
        ));
    }
    if let Some(i) = prt_geom::first_out_of_range(&raw.positions) {
        return Err(IoError::invalid(
            path,
            format!(
                "vertex {i} has a coordinate of magnitude above {:e}: {:?} (areas and ray \
                 casting would overflow; rescale the mesh)",
                prt_geom::MAX_ABS_COORDINATE,
                raw.positions[i]
            ),
        ));
    }
    for (f, t) in raw.triangles.iter().enumerate() {
        if let Some(&i) = t.iter().find(|&&i| i as usize >= n) {
            return Err(IoError::invalid(
                path,
                format!("triangle {f} uses vertex {i} but there are {n} vertices"),
            ));
        }
    }
    if raw.triangles.is_empty() {
        return Err(IoError::invalid(path, "the file contains no faces"));
    }
    let degenerate = raw
        .triangles
        .iter()
        .filter(|&&t| is_degenerate(&raw.positions, t))
        .count();
    if degenerate == raw.triangles.len() {
        return Err(IoError::invalid(
            path,
            format!(
                "all {degenerate} triangles have zero area (repeated or collinear corners): \
                 nothing to shade or to cast rays against"
            ),
        ));
    }
    let computed = prt_scene::area_weighted_normals(&raw.positions, &raw.triangles);
    let normals = match raw.normals {
        Some(file) if file.len() == n => {
            if let Some(i) = file.iter().position(|v| !v.is_finite()) {
                return Err(IoError::invalid(
                    path,
                    format!("vertex {i} has a non-finite normal {:?}", file[i]),
                ));
            }
            file.iter()
                .zip(&computed)
                .map(|(f, c)| f.try_normalize().unwrap_or(*c))
                .collect()
        }
        _ => computed,
    };
    let uvs = match raw.uvs {
        Some(uv) if uv.len() == n => {
            if let Some(i) = uv.iter().position(|v| !v.is_finite()) {
                return Err(IoError::invalid(
                    path,
                    format!("vertex {i} has a non-finite texture coordinate {:?}", uv[i]),
                ));
            }
            Some(uv)
        }
        _ => None,
    };
    let mut mesh = TriangleMesh {
        positions: raw.positions,
        normals,
        uvs,
        tangents: None,
        triangles: raw.triangles,
    };
    if let Some(tol) = options.weld_tolerance {
        mesh.weld_vertices(tol);
    }
    if options.compute_tangents {
        mesh.compute_tangents();
    }
    mesh.validate().map_err(|e| IoError::invalid(path, e))?;
    Ok((mesh, degenerate))
}
