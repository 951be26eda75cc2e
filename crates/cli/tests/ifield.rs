//! `prt ifield bake|stats|query` as a new user runs them on the Cornell box: answers in the
//! scene's triangle order, and corrupted or mismatched fields refused with a clear error.

mod common;

use common::{bake_ifield, prt, scratch, stderr, stdout};

fn ok(o: &std::process::Output, what: &str) {
    assert!(
        o.status.success(),
        "{what} failed:\n{}\n{}",
        stdout(o),
        stderr(o)
    );
}

fn refused(o: &std::process::Output, what: &str, needle: &str) {
    assert!(!o.status.success(), "{what} must be refused");
    let e = stderr(o);
    assert!(e.contains(needle), "{what}: `{needle}` not in:\n{e}");
    assert!(!e.contains("panicked"), "{what} panicked:\n{e}");
}

#[test]
fn query_answers_in_the_scene_triangle_order() {
    let dir = scratch("ifield", "query");
    bake_ifield(&dir, "cornell", 12);
    let s = prt(&dir, &["ifield", "stats", "c.ifield"]);
    ok(&s, "stats");
    assert!(stdout(&s).contains("compressed"), "{}", stdout(&s));
    // Axis rays from inside the box to each wall of Mitsuba's Cornell box (objects in
    // order floor, ceiling, back, green, red: two triangles each), and one out of the open
    // front.
    std::fs::write(
        dir.join("rays.csv"),
        "ox,oy,oz,dx,dy,dz\n\
         0,0,0,0,-1,0\n\
         0.5,0,0.5,0,1,0\n\
         0,0.5,0,0,0,-1\n\
         0,0.5,0,1,0,0\n\
         0,0.5,0,-1,0,0\n\
         0,0.5,0,0,0,1\n",
    )
    .unwrap();
    ok(
        &prt(
            &dir,
            &[
                "ifield", "query", "--field", "c.ifield", "--scene", "cornell", "--rays",
                "rays.csv", "--out", "h.csv",
            ],
        ),
        "query",
    );
    let out = std::fs::read_to_string(dir.join("h.csv")).unwrap();
    let rows: Vec<Vec<&str>> = out.lines().map(|l| l.split(',').collect()).collect();
    assert_eq!(rows[0], ["index", "hit", "t", "triangle"]);
    let expect_tri = [[0, 1], [2, 3], [4, 5], [6, 7], [8, 9]];
    for (i, tris) in expect_tri.iter().enumerate() {
        let r = &rows[i + 1];
        assert_eq!(r[0], i.to_string());
        assert_eq!(r[1], "1", "ray {i} must hit: {r:?}");
        let t: f32 = r[2].parse().unwrap();
        // The walls are 1 away (floor: y = −1 from y = 0, ceiling at +1, ...).
        assert!((t - 1.0).abs() < 1e-5, "ray {i}: t {t}");
        let tri: u32 = r[3].parse().unwrap();
        assert!(
            tris.contains(&tri),
            "ray {i}: triangle {tri}, expected {tris:?}"
        );
    }
    assert_eq!(rows[6], ["5", "0", "", ""], "out of the open front");
}

#[test]
fn corrupted_or_mismatched_fields_are_refused() {
    let dir = scratch("ifield", "refuse");
    bake_ifield(&dir, "cornell", 8);
    ok(
        &prt(
            &dir,
            &[
                "ifield", "bake", "--scene", "cornell", "--res", "8", "--out", "s.ifield",
                "--shard", "0/2",
            ],
        ),
        "shard bake",
    );
    std::fs::write(dir.join("rays.csv"), "0,0,0,0,-1,0\n").unwrap();
    let query = |field: &str, scene: &str| {
        prt(
            &dir,
            &[
                "ifield", "query", "--field", field, "--scene", scene, "--rays", "rays.csv",
                "--out", "h.csv",
            ],
        )
    };
    ok(&query("c.ifield", "cornell"), "query");
    let bytes = std::fs::read(dir.join("c.ifield")).unwrap();
    // One flipped byte in the tensor data: the archive's checksum.
    let mut flipped = bytes.clone();
    let at = flipped.len() - 17;
    flipped[at] ^= 0x40;
    std::fs::write(dir.join("flipped.ifield"), &flipped).unwrap();
    refused(
        &query("flipped.ifield", "cornell"),
        "flipped byte",
        "flipped.ifield",
    );
    std::fs::write(dir.join("short.ifield"), &bytes[..bytes.len() / 2]).unwrap();
    refused(
        &query("short.ifield", "cornell"),
        "truncated",
        "short.ifield",
    );
    // The field of another scene (the subdivided box has other triangles).
    refused(&query("c.ifield", "cornell:2"), "other scene", "c.ifield");
    refused(&query("s.ifield", "cornell"), "shard", "merge the shards");
    // Not a field at all.
    std::fs::write(dir.join("junk.ifield"), b"not an archive\n").unwrap();
    refused(&query("junk.ifield", "cornell"), "junk", "junk.ifield");
    std::fs::write(dir.join("bad.csv"), "0,0,0,0,-1\n").unwrap();
    let o = prt(
        &dir,
        &[
            "ifield", "query", "--field", "c.ifield", "--scene", "cornell", "--rays", "bad.csv",
            "--out", "h.csv",
        ],
    );
    refused(&o, "short ray row", "bad.csv: line 1");
}

/// `prt bench ifield` on a tiny run: every ray set's table, the GI's visibility rays among
/// them, with the exact cells query agreeing with obvhs on (almost) every ray: first hits
/// exactly, occlusion up to the rounding at a segment's end (below 1 %).
#[test]
fn bench_reports_every_ray_set_with_the_cells_query_agreeing() {
    let dir = scratch("ifield", "bench");
    let o = prt(
        &dir,
        &[
            "bench",
            "ifield",
            "--res",
            "6",
            "--rays",
            "3000",
            "--repeats",
            "1",
            "--gi-scene",
            "",
        ],
    );
    ok(&o, "bench ifield");
    let out = stdout(&o);
    for set in ["box", "surface", "photon", "visibility"] {
        let head = format!("ray set {set} (");
        let table = out
            .split(&head)
            .nth(1)
            .unwrap_or_else(|| panic!("no `{head}` table in:\n{out}"));
        let cells = table
            .lines()
            .find(|l| l.starts_with("ifield res 6 cells |"))
            .unwrap_or_else(|| panic!("no cells row for {set}:\n{table}"));
        let mismatch: f64 = cells.split('|').nth(4).unwrap().trim().parse().unwrap();
        let limit = if set == "visibility" { 1.0 } else { 0.0 };
        assert!(mismatch <= limit, "{set}: {cells}");
    }
}

/// Rays files a user may write: a first line that is neither a header nor six numbers is
/// refused (it was skipped as a header), a UTF-8 byte-order mark before the header is
/// skipped, and a direction of huge components keeps its direction (its squared length
/// overflowed f32, and the ray missed).
#[test]
fn rays_files_refuse_a_bad_first_line_and_keep_huge_directions() {
    let dir = scratch("ifield", "rays-files");
    bake_ifield(&dir, "cornell", 8);
    let query = |rays: &str| {
        prt(
            &dir,
            &[
                "ifield", "query", "--field", "c.ifield", "--scene", "cornell", "--rays", rays,
                "--out", "h.csv",
            ],
        )
    };
    for (name, text) in [
        ("semi.csv", "0;0;0;0;1;0\n"),
        ("spaces.csv", "0 0 0 0 1 0\n"),
        ("trailing.csv", "0,0,0,0,1,0,\n"),
        ("half.csv", "0,0,0,0,1,x\n0,0,0,1,0,0\n"),
    ] {
        std::fs::write(dir.join(name), text).unwrap();
        refused(&query(name), name, &format!("{name}: line 1"));
    }
    std::fs::write(
        dir.join("big.csv"),
        "\u{feff}ox,oy,oz,dx,dy,dz\n0,0.5,0,1e20,1e20,0\n0,0.5,0,1,1,0\n0,0.5,0,3e38,0,0\n0,0.5,0,1,0,0\n",
    )
    .unwrap();
    // Blank lines before the header, CRLF ends, and a row padded to the 1024-byte limit.
    let padded = format!("0,0.5,0,1,0,{}0\r\n", " ".repeat(1024 - 13));
    assert_eq!(padded.len(), 1026);
    std::fs::write(
        dir.join("crlf.csv"),
        format!("\r\n\nox,oy,oz,dx,dy,dz\r\n{padded}"),
    )
    .unwrap();
    ok(&query("crlf.csv"), "query crlf.csv");
    assert_eq!(
        std::fs::read_to_string(dir.join("h.csv"))
            .unwrap()
            .lines()
            .count(),
        2
    );
    std::fs::write(dir.join("long.csv"), format!(" {padded}")).unwrap();
    refused(
        &query("long.csv"),
        "long.csv",
        "long.csv: line 1 is longer than 1024 bytes",
    );
    ok(&query("big.csv"), "query big.csv");
    let out = std::fs::read_to_string(dir.join("h.csv")).unwrap();
    let rows: Vec<&str> = out.lines().skip(1).collect();
    assert_eq!(rows.len(), 4, "{out}");
    let tail = |r: &str| r.split_once(',').unwrap().1.to_string();
    assert_eq!(tail(rows[0]), tail(rows[1]), "{out}");
    assert_eq!(tail(rows[2]), tail(rows[3]), "{out}");
    assert!(rows[0].contains(",1,"), "{out}");
}

/// `prt ifield gi` refuses two outputs on one path before any work (the image silently
/// replaced the vertex CSV), and standard output on a full device ends `prt ifield stats`
/// with a one-line error instead of a panic.
#[test]
fn gi_refuses_one_path_for_two_outputs_and_a_full_stdout_is_an_error() {
    let dir = scratch("ifield", "outputs");
    bake_ifield(&dir, "cornell", 8);
    refused(
        &prt(
            &dir,
            &[
                "ifield", "gi", "--scene", "cornell", "--field", "c.ifield", "--out", "same.png",
                "--image", "same.png",
            ],
        ),
        "gi with one path twice",
        "same.png: named as two outputs",
    );
    assert!(!dir.join("same.png").exists());
    if let Ok(full) = std::fs::File::create("/dev/full") {
        let o = std::process::Command::new(env!("CARGO_BIN_EXE_prt"))
            .args(["ifield", "stats", "c.ifield"])
            .current_dir(&dir)
            .stdout(full)
            .output()
            .unwrap();
        assert_eq!(o.status.code(), Some(1));
        let e = stderr(&o);
        assert!(e.contains("error: writing to standard output"), "{e}");
        assert!(!e.contains("panicked"), "{e}");
    }
}

/// Merging names the shard files: two copies of one shard overlap, a lone shard leaves
/// slices in no shard, shards of two resolutions are of different bakes. A glTF node
/// whose scale takes a sane mesh past the coordinate bound is refused by the bake,
/// naming the scene (it baked, and then every other command refused the field).
#[test]
fn merge_names_the_shards_and_bake_refuses_out_of_range_world_coordinates() {
    let dir = scratch("ifield", "merge-names");
    for (shard, res, out) in [
        ("0/2", "8", "a.ifield"),
        ("1/2", "8", "b.ifield"),
        ("1/2", "10", "c.ifield"),
    ] {
        ok(
            &prt(
                &dir,
                &[
                    "ifield", "bake", "--scene", "cornell", "--res", res, "--shard", shard,
                    "--out", out,
                ],
            ),
            out,
        );
    }
    let merge = |a: &[&str]| {
        let mut args = vec!["ifield", "merge"];
        args.extend_from_slice(a);
        args.extend_from_slice(&["--out", "m.ifield"]);
        prt(&dir, &args)
    };
    refused(
        &merge(&["a.ifield", "a.ifield"]),
        "a twice",
        "a.ifield (slices 0..96) and a.ifield (slices 0..96) overlap",
    );
    refused(
        &merge(&["b.ifield"]),
        "b alone",
        "slices 0..96 are in no shard given",
    );
    refused(
        &merge(&["a.ifield", "c.ifield"]),
        "a and c",
        "a.ifield and c.ifield are shards of different bakes",
    );
    ok(&merge(&["b.ifield", "a.ifield"]), "merge b a");
    let scene = |scale: &str| BODY.replace("SCALE", scale);
    std::fs::write(dir.join("huge.gltf"), scene("1e+30")).unwrap();
    refused(
        &prt(
            &dir,
            &[
                "ifield",
                "bake",
                "--scene",
                "huge.gltf",
                "--res",
                "8",
                "--out",
                "h.ifield",
            ],
        ),
        "bake of a 1e30-scaled node",
        "huge.gltf: vertex 0 has a world-space coordinate of magnitude above 1e12",
    );
    assert!(!dir.join("h.ifield").exists());
    std::fs::write(dir.join("sane.gltf"), scene("2")).unwrap();
    ok(
        &prt(
            &dir,
            &[
                "ifield",
                "bake",
                "--scene",
                "sane.gltf",
                "--res",
                "8",
                "--out",
                "h.ifield",
            ],
        ),
        "bake of a 2-scaled node",
    );
}

/// A floor, a ceiling light and a wall as the three primitives of one glTF mesh (two
/// materials), for the merge test's bake checks.
const BODY: &str = r#"{"asset": {"version": "2.0"}, "scene": 0, "scenes": [{"nodes": [0]}], "nodes": [{"mesh": 0, "scale": [SCALE, SCALE, SCALE]}], "meshes": [{"primitives": [{"attributes": {"POSITION": 0}, "indices": 1, "material": 0}, {"attributes": {"POSITION": 2}, "indices": 3, "material": 1}, {"attributes": {"POSITION": 4}, "indices": 5, "material": 0}]}], "materials": [{"pbrMetallicRoughness": {"baseColorFactor": [0.8, 0.8, 0.8, 1]}}, {"emissiveFactor": [1, 1, 1]}], "buffers": [{"byteLength": 180, "uri": "data:application/octet-stream;base64,AACAvwAAAAAAAIC/AACAPwAAAAAAAIC/AACAPwAAAAAAAIA/AACAvwAAAAAAAIA/AAABAAIAAAACAAMAmpmZvgAAgD+amZm+mpmZPgAAgD+amZm+mpmZPgAAgD+amZk+mpmZvgAAgD+amZk+AAACAAEAAAADAAIAAACAvwAAAAAAAIC/AACAPwAAAAAAAIC/AACAPwAAgD8AAIC/AACAvwAAgD8AAIC/AAABAAIAAAACAAMA"}], "bufferViews": [{"buffer": 0, "byteOffset": 0, "byteLength": 48}, {"buffer": 0, "byteOffset": 48, "byteLength": 12}, {"buffer": 0, "byteOffset": 60, "byteLength": 48}, {"buffer": 0, "byteOffset": 108, "byteLength": 12}, {"buffer": 0, "byteOffset": 120, "byteLength": 48}, {"buffer": 0, "byteOffset": 168, "byteLength": 12}], "accessors": [{"bufferView": 0, "componentType": 5126, "count": 4, "type": "VEC3", "min": [-1, 0, -1], "max": [1, 0, 1]}, {"bufferView": 1, "componentType": 5123, "count": 6, "type": "SCALAR"}, {"bufferView": 2, "componentType": 5126, "count": 4, "type": "VEC3", "min": [-0.3, 1, -0.3], "max": [0.3, 1, 0.3]}, {"bufferView": 3, "componentType": 5123, "count": 6, "type": "SCALAR"}, {"bufferView": 4, "componentType": 5126, "count": 4, "type": "VEC3", "min": [-1, 0, -1], "max": [1, 1, -1]}, {"bufferView": 5, "componentType": 5123, "count": 6, "type": "SCALAR"}]}"#;
