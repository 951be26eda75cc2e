//! Loader checks added for issue 7: extents too large for ray casting, degenerate and
//! all-degenerate meshes, OBJ polylines, OBJ error lines, PLY files declaring no faces.

use std::io::Write;
use std::path::Path;

use prt_io::{ErrorKind, MeshFormat, MeshLoadOptions, load_mesh_from_bytes_with_report};

fn load(
    text: &str,
    format: MeshFormat,
    name: &str,
) -> Result<(prt_scene::TriangleMesh, prt_io::MeshLoadReport), prt_io::IoError> {
    load_mesh_from_bytes_with_report(
        text.as_bytes(),
        format,
        Path::new(name),
        &MeshLoadOptions::default(),
    )
}

const TRI: &str = "v 0 0 0\nv 1 0 0\nv 0 1 0\n";

#[test]
fn coordinates_beyond_the_ray_casting_range_are_refused_naming_the_vertex() {
    let text = format!("{TRI}v 1e20 0 0\nf 1 2 3\nf 1 2 4\n");
    let e = load(&text, MeshFormat::Obj, "huge.obj").unwrap_err();
    assert_eq!(e.kind(), ErrorKind::Invalid);
    let msg = e.to_string();
    assert!(
        msg.starts_with("huge.obj: vertex 3 ") && msg.contains("1e12"),
        "{msg}"
    );
    // Just inside the bound loads.
    let text = format!("{TRI}v 9e11 0 0\nf 1 2 3\nf 1 2 4\n");
    load(&text, MeshFormat::Obj, "big.obj").unwrap();
    // The same in OFF.
    let off = "OFF\n3 1 0\n0 0 0\n-3e20 0 0\n0 1 0\n3 0 1 2\n";
    assert!(
        load(off, MeshFormat::Off, "huge.off")
            .unwrap_err()
            .to_string()
            .contains("rescale")
    );
}

#[test]
fn degenerate_triangles_are_counted_and_an_all_degenerate_mesh_is_refused() {
    // Collinear corners and a repeated index.
    let text = format!("{TRI}v 2 0 0\nf 1 2 3\nf 1 2 4\nf 1 1 3\n");
    let (mesh, report) = load(&text, MeshFormat::Obj, "some.obj").unwrap();
    assert_eq!(mesh.n_triangles(), 3);
    assert_eq!(report.degenerate_triangles, 2);
    assert_eq!(report.ignored_lines, 0);
    let text = "v 0 0 0\nv 1 0 0\nv 2 0 0\nf 1 2 3\nf 3 2 1\n";
    let e = load(text, MeshFormat::Obj, "flat.obj").unwrap_err();
    assert!(
        e.to_string().contains("all 2 triangles have zero area"),
        "{e}"
    );
    let off = "OFF\n3 1 0\n0 0 0\n0 0 0\n0 0 0\n3 0 1 2\n";
    assert!(
        load(off, MeshFormat::Off, "p.off")
            .unwrap_err()
            .to_string()
            .contains("zero area")
    );
}

#[test]
fn obj_polylines_are_ignored_and_counted_not_read_as_triangles() {
    let text = format!("{TRI}v 0 0 1\nf 1 2 3\nl 1 2 4\n  l 2 3\n");
    let (mesh, report) = load(&text, MeshFormat::Obj, "lines.obj").unwrap();
    assert_eq!(mesh.n_triangles(), 1);
    assert_eq!(report.ignored_lines, 2);
    let e = load(&format!("{TRI}l 1 2 3\n"), MeshFormat::Obj, "only.obj").unwrap_err();
    assert!(e.to_string().contains("no faces"), "{e}");
}

#[test]
fn obj_parse_errors_name_their_line() {
    let e = load(
        "v 0 0 0\nv 1 0 0\nv 0 x 0\nf 1 2 3\n",
        MeshFormat::Obj,
        "bad.obj",
    )
    .unwrap_err();
    assert!(e.to_string().contains("line 3 (`v 0 x 0`)"), "{e}");
    let e = load(&format!("{TRI}f 1 2 q\n"), MeshFormat::Obj, "bad.obj").unwrap_err();
    assert!(e.to_string().contains("line 4"), "{e}");
    let e = load(
        &format!("{TRI}f 1 2 3\nf 1 2 9\n"),
        MeshFormat::Obj,
        "bad.obj",
    )
    .unwrap_err();
    assert!(e.to_string().contains("line 5 (`f 1 2 9`)"), "{e}");
}

/// A PLY whose header declares many vertices and `element face 0`, followed by vertex
/// lines that do not parse: "no faces" (not a vertex parse error) proves the loader
/// refused it from the header, before reading (and allocating) any vertex data.
fn faceless_ply(n: usize) -> Vec<u8> {
    let mut s = format!(
        "ply\nformat ascii 1.0\nelement vertex {n}\nproperty float x\nproperty float y\nproperty float z\nelement face 0\nproperty list uchar int vertex_indices\nend_header\n"
    )
    .into_bytes();
    for _ in 0..n {
        s.extend_from_slice(b"not a number\n");
    }
    s
}

#[test]
fn a_ply_declaring_no_faces_is_refused_before_its_vertices_are_read() {
    let bytes = faceless_ply(100_000);
    let e = load_mesh_from_bytes_with_report(
        &bytes,
        MeshFormat::Ply,
        Path::new("faceless.ply"),
        &MeshLoadOptions::default(),
    )
    .unwrap_err();
    assert!(e.to_string().contains("element face 0"), "{e}");
}

#[test]
fn a_gzipped_ply_declaring_no_faces_is_refused_before_it_is_inflated() {
    let mut gz = flate2::write::GzEncoder::new(Vec::new(), flate2::Compression::fast());
    gz.write_all(&faceless_ply(100_000)).unwrap();
    let gz = gz.finish().unwrap();
    // Limits smaller than the inflated file: inflating it whole would fail with a limit
    // error, so "no faces" shows the header was checked first.
    let options = MeshLoadOptions {
        limits: prt_io::Limits {
            max_file_bytes: 1 << 20,
            ..prt_io::Limits::default()
        },
        ..MeshLoadOptions::default()
    };
    let e = load_mesh_from_bytes_with_report(&gz, MeshFormat::Ply, Path::new("f.ply.gz"), &options)
        .unwrap_err();
    assert!(e.to_string().contains("element face 0"), "{e}");
}

#[test]
fn an_oversized_gltf_index_accessor_is_not_called_vertices() {
    use base64::Engine;
    let data = vec![0u8; 36 + 48];
    let uri = format!(
        "data:application/octet-stream;base64,{}",
        base64::engine::general_purpose::STANDARD.encode(&data)
    );
    let json = format!(
        r#"{{"asset":{{"version":"2.0"}},
        "buffers":[{{"byteLength":84,"uri":"{uri}"}}],
        "bufferViews":[{{"buffer":0,"byteOffset":0,"byteLength":36}},{{"buffer":0,"byteOffset":36,"byteLength":48}}],
        "accessors":[
          {{"bufferView":0,"componentType":5126,"count":3,"type":"VEC3","min":[0,0,0],"max":[0,0,0]}},
          {{"bufferView":1,"componentType":5125,"count":12,"type":"SCALAR"}}],
        "meshes":[{{"primitives":[{{"attributes":{{"POSITION":0}},"indices":1}}]}}],
        "nodes":[{{"mesh":0}}],"scenes":[{{"nodes":[0]}}],"scene":0}}"#
    );
    let options = MeshLoadOptions {
        limits: prt_io::Limits {
            max_vertices: 10,
            max_faces: 2,
            ..prt_io::Limits::default()
        },
        ..MeshLoadOptions::default()
    };
    let e = load_mesh_from_bytes_with_report(
        json.as_bytes(),
        MeshFormat::Gltf,
        Path::new("idx.gltf"),
        &options,
    )
    .unwrap_err();
    assert_eq!(e.kind(), ErrorKind::Limit);
    assert!(
        e.to_string()
            .contains("accessor 1 has 12 elements, limit 10"),
        "{e}"
    );
}
