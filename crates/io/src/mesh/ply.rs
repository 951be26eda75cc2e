//! Stanford PLY through `ply-rs-bw`: ASCII, binary little and big endian.
//!
//! Reads element `vertex` (properties `x y z`, optional `nx ny nz`, optional UVs named
//! `u v`, `s t` or `texture_u texture_v`) and element `face` (list `vertex_indices` or
//! `vertex_index`); other elements and properties are skipped. Polygons are
//! fan-triangulated. `tristrips` without `face` is rejected as unsupported.

use std::io::Cursor;
use std::path::Path;

use glam::{Vec2, Vec3};
use ply_rs_bw::parser::{Parser, Reader};
use ply_rs_bw::ply::{
    ElementDef, Encoding, Header, Property, PropertyAccess, PropertyAccessResult, PropertyType,
    ScalarType,
};

use super::{RawMesh, fan};
use crate::{IoError, Limits, guard};

/// Attribute slots a vertex property can fill.
#[derive(Default)]
struct PlyVertex {
    v: [f64; 8], // x y z nx ny nz u v
    seen: u8,
}

fn slot(name: &str) -> Option<usize> {
    Some(match name {
        "x" => 0,
        "y" => 1,
        "z" => 2,
        "nx" => 3,
        "ny" => 4,
        "nz" => 5,
        "u" | "s" | "texture_u" | "texture_s" => 6,
        "v" | "t" | "texture_v" | "texture_t" => 7,
        _ => return None,
    })
}

fn scalar(p: &Property) -> Option<f64> {
    Some(match *p {
        Property::Char(x) => f64::from(x),
        Property::UChar(x) => f64::from(x),
        Property::Short(x) => f64::from(x),
        Property::UShort(x) => f64::from(x),
        Property::Int(x) => f64::from(x),
        Property::UInt(x) => f64::from(x),
        Property::Float(x) => f64::from(x),
        Property::Double(x) => x,
        _ => return None,
    })
}

impl PropertyAccess for PlyVertex {
    fn new() -> Self {
        Self::default()
    }
    fn set_property(&mut self, name: &str, property: Property) -> PropertyAccessResult {
        if let (Some(k), Some(x)) = (slot(name), scalar(&property)) {
            self.v[k] = x;
            self.seen |= 1 << k;
        }
        PropertyAccessResult::Set
    }
}

/// A face's index list, whatever its integer type; `bad` records a negative index.
#[derive(Default)]
struct PlyFace {
    indices: Vec<u32>,
    bad: Option<i64>,
}

impl PropertyAccess for PlyFace {
    fn new() -> Self {
        Self::default()
    }
    fn set_property(&mut self, name: &str, property: Property) -> PropertyAccessResult {
        if name != "vertex_indices" && name != "vertex_index" {
            return PropertyAccessResult::Set;
        }
        let mut push = |x: i64| match u32::try_from(x) {
            Ok(i) => self.indices.push(i),
            Err(_) => self.bad = Some(x),
        };
        match property {
            Property::ListChar(l) => l.into_iter().for_each(|x| push(x.into())),
            Property::ListUChar(l) => l.into_iter().for_each(|x| push(x.into())),
            Property::ListShort(l) => l.into_iter().for_each(|x| push(x.into())),
            Property::ListUShort(l) => l.into_iter().for_each(|x| push(x.into())),
            Property::ListInt(l) => l.into_iter().for_each(|x| push(x.into())),
            Property::ListUInt(l) => l.into_iter().for_each(|x| push(x.into())),
            _ => self.bad = Some(-1),
        }
        PropertyAccessResult::Set
    }
}

/// Skips an element's properties.
struct Skip;
impl PropertyAccess for Skip {
    fn new() -> Self {
        Skip
    }
}

fn scalar_bytes(t: &ScalarType) -> u64 {
    match t {
        ScalarType::Char | ScalarType::UChar => 1,
        ScalarType::Short | ScalarType::UShort => 2,
        ScalarType::Int | ScalarType::UInt | ScalarType::Float => 4,
        ScalarType::Double => 8,
    }
}

/// Fewest bytes one element can take in the payload: binary sums scalar sizes (a list
/// takes at least its count); ASCII needs at least one digit and a separator per
/// property.
fn min_element_bytes(e: &ElementDef, encoding: Encoding) -> u64 {
    e.properties
        .values()
        .map(|p| match (encoding, &p.data_type) {
            (Encoding::Ascii, _) => 2,
            (_, PropertyType::Scalar(t)) => scalar_bytes(t),
            (_, PropertyType::List(count, _)) => scalar_bytes(count),
        })
        .sum::<u64>()
        .max(1)
}

fn read_header(bytes: &[u8], path: &Path) -> Result<(Header, u64), IoError> {
    guard(path, "ply", || {
        let mut reader = Reader::new(Cursor::new(bytes));
        let header = Parser::<Skip>::new()
            .read_header(&mut reader)
            .map_err(|e| {
                IoError::invalid(
                    path,
                    format!("ply header: {}", first_line(&e.to_string()).to_lowercase()),
                )
            })?;
        let pos = reader.get_ref().position();
        Ok((header, pos))
    })
}

pub(crate) fn parse(bytes: &[u8], path: &Path, limits: &Limits) -> Result<RawMesh, IoError> {
    if !bytes.starts_with(b"ply") {
        return Err(IoError::invalid(
            path,
            "not a ply file (missing 'ply' magic)",
        ));
    }
    let (header, body_start) = read_header(bytes, path)?;
    let body = bytes.len() as u64 - body_start.min(bytes.len() as u64);

    let vertex = header
        .elements
        .get("vertex")
        .ok_or_else(|| IoError::invalid(path, "no 'vertex' element"))?;
    let face = match header.elements.get("face") {
        Some(f) => f,
        None if header.elements.contains_key("tristrips") => {
            return Err(IoError::unsupported(
                path,
                "triangle strips ('tristrips' element) without faces",
            ));
        }
        None => {
            return Err(IoError::invalid(
                path,
                "the file contains no faces (no 'face' element)",
            ));
        }
    };
    for axis in ["x", "y", "z"] {
        match vertex.properties.get(axis).map(|p| &p.data_type) {
            Some(PropertyType::Scalar(_)) => {}
            Some(_) => {
                return Err(IoError::invalid(
                    path,
                    format!("vertex property '{axis}' is a list"),
                ));
            }
            None => {
                return Err(IoError::invalid(
                    path,
                    format!("vertex element lacks property '{axis}'"),
                ));
            }
        }
    }
    let index_prop = face
        .properties
        .get("vertex_indices")
        .or_else(|| face.properties.get("vertex_index"))
        .ok_or_else(|| {
            IoError::invalid(path, "face element lacks list property 'vertex_indices'")
        })?;
    match &index_prop.data_type {
        PropertyType::List(_, ScalarType::Float | ScalarType::Double) => {
            return Err(IoError::unsupported(path, "floating-point face indices"));
        }
        PropertyType::List(..) => {}
        PropertyType::Scalar(_) => {
            return Err(IoError::invalid(
                path,
                "face property 'vertex_indices' is not a list",
            ));
        }
    }
    check_faces_declared(face, path)?;
    let need: u64 = header
        .elements
        .values()
        .map(|e| (e.count as u64).saturating_mul(min_element_bytes(e, header.encoding)))
        .fold(0u64, u64::saturating_add);
    if need > body {
        return Err(IoError::invalid(
            path,
            format!(
                "header claims {} vertices and {} faces, which need at least {need} bytes of data, but only {body} follow the header",
                vertex.count, face.count
            ),
        ));
    }

    limits.check_vertices(path, vertex.count as u64)?;
    limits.check_faces(path, face.count as u64)?;

    let header_lines = bytes[..body_start as usize]
        .iter()
        .filter(|&&b| b == b'\n')
        .count();
    let (vertices, faces) = guard(path, "ply", || {
        let mut reader = Reader::new(Cursor::new(bytes));
        reader.get_mut().set_position(body_start);
        let mut vertices = Vec::new();
        let mut faces = Vec::new();
        let err = |e: ply_rs_bw::parser::ParseError, what: &str| {
            let line = match (header.encoding, e.line()) {
                // ply-rs counts payload lines from 1.
                (Encoding::Ascii, Some(l)) => format!("line {}: ", header_lines + l),
                _ => String::new(),
            };
            // ply-rs prefixes its own (binary: meaningless) line number; drop it.
            let msg = first_line(&e.to_string()).to_lowercase();
            let msg = match msg.strip_prefix("line ").and_then(|r| r.split_once(": ")) {
                Some((n, rest)) if n.chars().all(|c| c.is_ascii_digit()) => rest.to_string(),
                _ => msg,
            };
            IoError::invalid(path, format!("{line}reading {what}: {msg}"))
        };
        for (name, def) in &header.elements {
            match name.as_str() {
                "vertex" => {
                    vertices = Parser::<PlyVertex>::new()
                        .read_payload_for_element(&mut reader, def, &header)
                        .map_err(|e| err(e, "vertices"))?;
                }
                "face" => {
                    faces = Parser::<PlyFace>::new()
                        .read_payload_for_element(&mut reader, def, &header)
                        .map_err(|e| err(e, "faces"))?;
                }
                other => {
                    Parser::<Skip>::new()
                        .read_payload_for_element(&mut reader, def, &header)
                        .map_err(|e| err(e, &format!("element '{other}'")))?;
                }
            }
        }
        Ok((vertices, faces))
    })?;

    let has_normals = vertex.properties.contains_key("nx")
        && vertex.properties.contains_key("ny")
        && vertex.properties.contains_key("nz");
    let has_uvs = vertices
        .first()
        .is_some_and(|v| v.seen & 0b1100_0000 == 0b1100_0000);
    let mut positions = Vec::with_capacity(vertices.len());
    for (i, v) in vertices.iter().enumerate() {
        let p = Vec3::new(v.v[0] as f32, v.v[1] as f32, v.v[2] as f32);
        if !p.is_finite() {
            return Err(IoError::invalid(
                path,
                format!("vertex {i} has a non-finite coordinate {p:?}"),
            ));
        }
        positions.push(p);
    }
    let normals = has_normals.then(|| {
        vertices
            .iter()
            .map(|v| Vec3::new(v.v[3] as f32, v.v[4] as f32, v.v[5] as f32))
            .collect()
    });
    let uvs = has_uvs.then(|| {
        vertices
            .iter()
            .map(|v| Vec2::new(v.v[6] as f32, v.v[7] as f32))
            .collect()
    });
    let n = positions.len() as u64;
    let mut triangles = Vec::with_capacity(faces.len());
    for (f, face) in faces.iter().enumerate() {
        if let Some(bad) = face.bad {
            return Err(IoError::invalid(
                path,
                format!("face {f} has an invalid vertex index {bad}"),
            ));
        }
        if face.indices.len() < 3 {
            return Err(IoError::invalid(
                path,
                format!(
                    "face {f} has {} vertices, need at least 3",
                    face.indices.len()
                ),
            ));
        }
        if let Some(&i) = face.indices.iter().find(|&&i| u64::from(i) >= n) {
            return Err(IoError::invalid(
                path,
                format!("face {f} uses vertex {i} but there are {n} vertices"),
            ));
        }
        fan(&face.indices, &mut triangles);
    }
    limits.check_faces(path, triangles.len() as u64)?;
    Ok(RawMesh {
        positions,
        normals,
        uvs,
        triangles,
    })
}

/// A `face` element declaring no faces is refused from the header alone, before any
/// vertex data is read (a 240 MB vertex-only file would otherwise be decoded first).
fn check_faces_declared(face: &ElementDef, path: &Path) -> Result<(), IoError> {
    if face.count == 0 {
        return Err(IoError::invalid(
            path,
            "the file contains no faces (the header declares 'element face 0')",
        ));
    }
    Ok(())
}

/// Checks from the start of a (decompressed) PLY file alone that its header declares
/// faces, so that a gzipped file without faces is refused before it is inflated whole.
/// Says nothing (`Ok`) when the prefix does not hold the whole header.
pub(crate) fn precheck_header(prefix: &[u8], path: &Path) -> Result<(), IoError> {
    let Some(end) = prefix
        .windows(b"end_header".len())
        .position(|w| w == b"end_header")
    else {
        return Ok(());
    };
    let Some(nl) = prefix[end..].iter().position(|&b| b == b'\n') else {
        return Ok(());
    };
    let (header, _) = read_header(&prefix[..end + nl + 1], path)?;
    match header.elements.get("face") {
        Some(face) => check_faces_declared(face, path),
        None => Ok(()),
    }
}

fn first_line(s: &str) -> String {
    s.lines().next().unwrap_or("").trim().to_string()
}
