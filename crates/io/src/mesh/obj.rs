//! Wavefront OBJ through `tobj`: all objects and groups merged into one mesh, polygons
//! fan-triangulated, one index per vertex (positions split where their normals or UVs
//! differ), materials ignored. Polylines (`l` elements) are not surfaces: they are
//! skipped and counted (tobj would otherwise read `l 1 2 3` as a triangle). Parse errors
//! name the first offending line, found by a re-scan after tobj fails.

use std::borrow::Cow;
use std::path::Path;

use glam::{Vec2, Vec3};

use super::RawMesh;
use crate::{IoError, Limits, guard};

/// The first word of an OBJ line and the rest, if the line is not blank.
fn keyword(line: &[u8]) -> Option<(&[u8], &[u8])> {
    let start = line.iter().position(|b| !b.is_ascii_whitespace())?;
    let line = &line[start..];
    let end = line
        .iter()
        .position(|b| b.is_ascii_whitespace())
        .unwrap_or(line.len());
    Some((&line[..end], &line[end..]))
}

/// Turns polyline (`l`) lines into comments, keeping line numbers, and counts them.
fn strip_polylines(bytes: &[u8]) -> (Cow<'_, [u8]>, usize) {
    let is_polyline = |line: &[u8]| keyword(line).is_some_and(|(k, _)| k == b"l");
    let n = bytes
        .split(|&b| b == b'\n')
        .filter(|l| is_polyline(l))
        .count();
    if n == 0 {
        return (Cow::Borrowed(bytes), 0);
    }
    let mut out = Vec::with_capacity(bytes.len());
    for (i, line) in bytes.split(|&b| b == b'\n').enumerate() {
        if i > 0 {
            out.push(b'\n');
        }
        if is_polyline(line) {
            out.push(b'#');
        }
        out.extend_from_slice(line);
    }
    (Cow::Owned(out), n)
}

/// The 1-based number and text of the first line that explains tobj's `error`, if found.
fn locate_error(bytes: &[u8], error: &tobj::LoadError) -> Option<(usize, String)> {
    use tobj::LoadError as E;
    let lines = || bytes.split(|&b| b == b'\n').enumerate();
    let floats_ok = |rest: &[u8], n: usize| {
        let text = String::from_utf8_lossy(rest);
        let words: Vec<&str> = text.split_whitespace().collect();
        words.len() >= n && words[..n].iter().all(|w| w.parse::<f32>().is_ok())
    };
    let n_v = lines()
        .filter(|(_, l)| keyword(l).is_some_and(|(k, _)| k == b"v"))
        .count() as i64;
    let index_ok = |w: &str, seen: i64| {
        let Some(v) = w.split('/').next() else {
            return false;
        };
        match v.parse::<i64>() {
            Ok(i) if i > 0 => i <= n_v,
            Ok(i) if i < 0 => -i <= seen,
            _ => false,
        }
    };
    let mut seen_v = 0i64;
    for (i, line) in lines() {
        let Some((k, rest)) = keyword(line) else {
            continue;
        };
        let bad = match (k, error) {
            (b"v", _) => {
                seen_v += 1;
                matches!(error, E::PositionParseError) && !floats_ok(rest, 3)
            }
            (b"vn", E::NormalParseError) => !floats_ok(rest, 3),
            (b"vt", E::TexcoordParseError) => !floats_ok(rest, 2),
            (b"f", E::FaceParseError) => {
                let text = String::from_utf8_lossy(rest);
                text.split_whitespace().any(|w| {
                    w.split('/')
                        .enumerate()
                        .any(|(j, x)| !(x.is_empty() && j > 0) && x.parse::<i64>().is_err())
                })
            }
            (b"f", E::FaceVertexOutOfBounds) => {
                let text = String::from_utf8_lossy(rest);
                text.split_whitespace().any(|w| !index_ok(w, seen_v))
            }
            _ => false,
        };
        if bad {
            let text = String::from_utf8_lossy(line).trim().to_string();
            let text: String = text.chars().take(60).collect();
            return Some((i + 1, text));
        }
    }
    None
}

/// Parses an OBJ file; also returns the number of polyline elements skipped.
pub(crate) fn parse(
    bytes: &[u8],
    path: &Path,
    limits: &Limits,
) -> Result<(RawMesh, usize), IoError> {
    let original = bytes;
    let (bytes, ignored_lines) = strip_polylines(bytes);
    let bytes: &[u8] = &bytes;
    // Every OBJ vertex line is at least "v 0 0 0\n" (8 bytes) and every face "f 1 1 1\n"
    // (8 bytes), so the file size bounds the counts; tobj allocates only as it parses.
    let max_lines = bytes.len() as u64 / 8;
    if max_lines > limits.max_vertices as u64 {
        let n_v = bytes
            .split(|&b| b == b'\n')
            .filter(|l| l.starts_with(b"v "))
            .count();
        limits.check_vertices(path, n_v as u64)?;
    }
    let options = tobj::LoadOptions {
        single_index: true,
        triangulate: true,
        ignore_points: true,
        ignore_lines: true,
    };
    let models = guard(path, "obj", || {
        let mut reader = std::io::Cursor::new(bytes);
        tobj::load_obj_buf(&mut reader, &options, |_| {
            Err(tobj::LoadError::OpenFileFailed)
        })
        .map(|(models, _materials)| models)
        .map_err(|e| {
            let kind = match e {
                tobj::LoadError::FaceVertexOutOfBounds
                | tobj::LoadError::FaceNormalOutOfBounds
                | tobj::LoadError::FaceTexCoordOutOfBounds
                | tobj::LoadError::FaceColorOutOfBounds => "a face index is out of range",
                _ => "",
            };
            let detail = if kind.is_empty() {
                e.to_string()
            } else {
                format!("{kind} ({e})")
            };
            let place = match locate_error(original, &e) {
                Some((line, text)) => format!("line {line} (`{text}`): "),
                None => String::new(),
            };
            IoError::invalid(
                path,
                format!("{place}obj parse error: {}", detail.to_lowercase()),
            )
        })
    })?;

    let mut raw = RawMesh {
        positions: Vec::new(),
        normals: Some(Vec::new()),
        uvs: Some(Vec::new()),
        triangles: Vec::new(),
    };
    for model in &models {
        let m = &model.mesh;
        let base = raw.positions.len() as u64;
        let n = m.positions.len() / 3;
        limits.check_vertices(path, base + n as u64)?;
        raw.positions.extend(
            m.positions
                .chunks_exact(3)
                .map(|c| Vec3::new(c[0], c[1], c[2])),
        );
        match &mut raw.normals {
            Some(normals) if m.normals.len() == 3 * n => {
                normals.extend(
                    m.normals
                        .chunks_exact(3)
                        .map(|c| Vec3::new(c[0], c[1], c[2])),
                );
            }
            _ => raw.normals = None,
        }
        match &mut raw.uvs {
            Some(uvs) if m.texcoords.len() == 2 * n => {
                uvs.extend(m.texcoords.chunks_exact(2).map(|c| Vec2::new(c[0], c[1])));
            }
            _ => raw.uvs = None,
        }
        if m.indices.len() % 3 != 0 {
            return Err(IoError::invalid(
                path,
                format!(
                    "object '{}': index count is not a multiple of 3",
                    model.name
                ),
            ));
        }
        for t in m.indices.chunks_exact(3) {
            let tri = [t[0], t[1], t[2]].map(|i| u64::from(i) + base);
            if let Some(&i) = tri.iter().find(|&&i| i >= base + n as u64) {
                return Err(IoError::invalid(
                    path,
                    format!("object '{}': face uses vertex {i} out of range", model.name),
                ));
            }
            raw.triangles.push(tri.map(|i| i as u32));
        }
        limits.check_faces(path, raw.triangles.len() as u64)?;
    }
    if raw.positions.is_empty() {
        raw.normals = None;
        raw.uvs = None;
    }
    Ok((raw, ignored_lines))
}
