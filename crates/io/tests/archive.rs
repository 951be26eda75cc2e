//! Bake archives: round trips, merges that reproduce the whole bake's bytes, and a clear
//! refusal of every kind of damage (wrong kind, newer version, other mesh, truncation, bit
//! flips, bad shard sets).

use std::path::{Path, PathBuf};

use prt_io::{
    ARCHIVE_FORMAT_VERSION, Archive, ArchiveExpect, ArchiveHeader, ArchiveKind, ErrorKind, IoError,
    Tensor, archive_bytes, archive_from_bytes, merge_archives, read_archive, write_archive,
    write_sphere_json,
};

fn scratch(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("prt-io-archive-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

/// A transfer-like archive of items `range` of `total`, split as shard `index/count`.
fn transfer(range: std::ops::Range<usize>, total: usize, index: u32, count: u32) -> Archive {
    let nc = 4;
    let mut h = ArchiveHeader::new(ArchiveKind::TransferVectors);
    h.n_bands = 2;
    h.n_items = range.len() as u64;
    h.first_item = range.start as u64;
    h.n_items_total = total as u64;
    h.seed = 7;
    h.n_samples = 16;
    h.shard_index = index;
    h.shard_count = count;
    h.mesh_hash = 0xdead_beef_0123_4567;
    h.tool_version = "prt test".into();
    h.params = vec![("transfer_kind".into(), "shadowed".into())];
    let vectors: Vec<f32> = range
        .flat_map(|i| (0..nc).map(move |c| i as f32 + 0.25 * c as f32))
        .collect();
    Archive {
        header: h,
        tensors: vec![Tensor::f32_rows("vectors", nc, vectors)],
    }
}

fn err_of(r: Result<Archive, IoError>) -> IoError {
    match r {
        Ok(_) => panic!("expected an error"),
        Err(e) => e,
    }
}

#[test]
fn archive_round_trips_through_a_file() {
    let d = scratch("roundtrip");
    let p = d.join("t.prt");
    let a = transfer(0..5, 5, 0, 1);
    write_archive(&p, &a).unwrap();
    let b = read_archive(
        &p,
        &ArchiveExpect {
            kind: Some(ArchiveKind::TransferVectors),
            mesh_hash: Some(0xdead_beef_0123_4567),
        },
    )
    .unwrap();
    assert_eq!(a, b);
    assert_eq!(b.header.param("transfer_kind"), Some("shadowed"));
    assert_eq!(b.f32_rows(&p, "vectors", 4).unwrap().len(), 20);
    assert!(b.f32_rows(&p, "vectors", 5).is_err());
    // The file is plain safetensors with the header as its only metadata entry.
    let bytes = std::fs::read(&p).unwrap();
    let st = safetensors_header(&bytes);
    assert!(st.contains("\"__metadata__\""), "{st}");
    assert!(st.contains("magic=prt-bake-archive"), "{st}");
    // Writing is deterministic.
    assert_eq!(bytes, archive_bytes(&p, &a).unwrap());
}

fn safetensors_header(bytes: &[u8]) -> String {
    let n = u64::from_le_bytes(bytes[..8].try_into().unwrap()) as usize;
    String::from_utf8_lossy(&bytes[8..8 + n]).into_owned()
}

#[test]
fn reader_refuses_a_wrong_kind_naming_the_file() {
    let d = scratch("kind");
    let p = d.join("t.prt");
    write_archive(&p, &transfer(0..3, 3, 0, 1)).unwrap();
    let e = err_of(read_archive(
        &p,
        &ArchiveExpect {
            kind: Some(ArchiveKind::SphereSet),
            ..Default::default()
        },
    ));
    let m = e.to_string();
    assert!(
        m.contains("t.prt") && m.contains("expected a sphere set"),
        "{m}"
    );
}

#[test]
fn reader_refuses_a_newer_version() {
    let p = Path::new("new.prt");
    let mut a = transfer(0..3, 3, 0, 1);
    a.header.format_version = ARCHIVE_FORMAT_VERSION + 1;
    let bytes = archive_bytes(p, &a).unwrap();
    let e = err_of(archive_from_bytes(p, &bytes, &ArchiveExpect::default()));
    assert_eq!(e.kind(), ErrorKind::Unsupported);
    assert!(e.to_string().contains("newer prt"), "{e}");
}

#[test]
fn reader_refuses_another_mesh() {
    let p = Path::new("m.prt");
    let bytes = archive_bytes(p, &transfer(0..3, 3, 0, 1)).unwrap();
    let e = err_of(archive_from_bytes(
        p,
        &bytes,
        &ArchiveExpect {
            mesh_hash: Some(1),
            ..Default::default()
        },
    ));
    assert!(e.to_string().contains("another mesh"), "{e}");
}

#[test]
fn reader_refuses_every_truncation() {
    let p = Path::new("trunc.prt");
    let bytes = archive_bytes(p, &transfer(0..3, 3, 0, 1)).unwrap();
    for len in 0..bytes.len() {
        let e = err_of(archive_from_bytes(
            p,
            &bytes[..len],
            &ArchiveExpect::default(),
        ));
        assert!(e.to_string().starts_with("trunc.prt: "), "{len}: {e}");
    }
    // And from a file: the empty file too.
    let d = scratch("trunc");
    let f = d.join("short.prt");
    std::fs::write(&f, &bytes[..bytes.len() - 1]).unwrap();
    let e = err_of(read_archive(&f, &ArchiveExpect::default()));
    assert!(e.to_string().contains("truncated or corrupt"), "{e}");
    std::fs::write(&f, b"").unwrap();
    assert!(
        err_of(read_archive(&f, &ArchiveExpect::default()))
            .to_string()
            .contains("empty")
    );
}

#[test]
fn reader_refuses_every_single_bit_flip() {
    let p = Path::new("flip.prt");
    let bytes = archive_bytes(p, &transfer(0..2, 2, 0, 1)).unwrap();
    let mut copy = bytes.clone();
    for i in 0..bytes.len() {
        for bit in 0..8 {
            copy[i] ^= 1 << bit;
            let r = archive_from_bytes(p, &copy, &ArchiveExpect::default());
            assert!(r.is_err(), "flip of bit {bit} of byte {i} was not caught");
            copy[i] ^= 1 << bit;
        }
    }
    let e = {
        let mut c = bytes.clone();
        let n = c.len();
        c[n - 1] ^= 1;
        err_of(archive_from_bytes(p, &c, &ArchiveExpect::default()))
    };
    assert!(e.to_string().contains("checksum mismatch"), "{e}");
}

#[test]
fn writer_refuses_non_finite_values_and_bad_shapes() {
    let p = Path::new("nan.prt");
    let mut a = transfer(0..2, 2, 0, 1);
    a.tensors[0] = Tensor::f32_rows("vectors", 4, vec![f32::NAN; 8]);
    assert!(
        archive_bytes(p, &a)
            .unwrap_err()
            .to_string()
            .contains("finite")
    );
    let mut a = transfer(0..2, 2, 0, 1);
    a.header.n_items = 3;
    a.header.n_items_total = 3;
    assert!(archive_bytes(p, &a).is_err());
}

fn write_shards(d: &Path, total: usize, count: u32) -> Vec<PathBuf> {
    (0..count)
        .map(|i| {
            let lo = total * i as usize / count as usize;
            let hi = total * (i as usize + 1) / count as usize;
            let p = d.join(format!("s{i}.prt"));
            write_archive(&p, &transfer(lo..hi, total, i, count)).unwrap();
            p
        })
        .collect()
}

#[test]
fn merged_shards_have_the_bytes_of_the_whole_archive() {
    let d = scratch("merge");
    let mut shards = write_shards(&d, 11, 4);
    shards.reverse(); // any order
    let merged = merge_archives(&shards, &ArchiveExpect::default()).unwrap();
    let whole = transfer(0..11, 11, 0, 1);
    assert_eq!(merged, whole);
    assert_eq!(
        archive_bytes(Path::new("a"), &merged).unwrap(),
        archive_bytes(Path::new("a"), &whole).unwrap()
    );
    // A single whole archive merges to itself.
    let p = d.join("whole.prt");
    write_archive(&p, &whole).unwrap();
    assert_eq!(
        merge_archives(&[p], &ArchiveExpect::default()).unwrap(),
        whole
    );
}

#[test]
fn merge_refuses_missing_duplicate_and_mismatched_shards() {
    let d = scratch("merge-bad");
    let shards = write_shards(&d, 11, 4);
    let msg =
        |paths: &[PathBuf]| err_of(merge_archives(paths, &ArchiveExpect::default())).to_string();
    let m = msg(&shards[..3]);
    assert!(m.contains("shard 3/4 is missing"), "{m}");
    let m = msg(&[
        shards[0].clone(),
        shards[1].clone(),
        shards[1].clone(),
        shards[2].clone(),
    ]);
    assert!(m.contains("again"), "{m}");
    let m = msg(&[]);
    assert!(m.contains("no shard archives"), "{m}");
    // Another bake: a different seed.
    let other = d.join("other.prt");
    let mut a = transfer(8..11, 11, 3, 4);
    a.header.seed = 8;
    write_archive(&other, &a).unwrap();
    let m = msg(&[
        shards[0].clone(),
        shards[1].clone(),
        shards[2].clone(),
        other.clone(),
    ]);
    assert!(m.contains("another bake") && m.contains("other.prt"), "{m}");
    // Another split.
    let split = d.join("split.prt");
    write_archive(&split, &transfer(0..5, 11, 0, 2)).unwrap();
    let m = msg(&[shards[0].clone(), split]);
    assert!(m.contains("different splits"), "{m}");
    // Another kind.
    let kind = d.join("kind.prt");
    let mut a = transfer(8..11, 11, 3, 4);
    a.header.kind = ArchiveKind::SelfVisibilityLogs;
    write_archive(&kind, &a).unwrap();
    let m = msg(&[shards[0].clone(), kind]);
    assert!(m.contains("cannot merge"), "{m}");
    // A missing file.
    let m = msg(&[d.join("absent.prt")]);
    assert!(m.contains("absent.prt"), "{m}");
}

#[test]
fn sphere_json_refuses_nan() {
    let d = scratch("json");
    let p = d.join("s.json");
    write_sphere_json(
        &p,
        &[[0.0, 1.0, 2.0, 0.5]],
        "octree",
        &[("error_outside_volume", 0.25)],
    )
    .unwrap();
    let text = std::fs::read_to_string(&p).unwrap();
    assert!(
        text.contains("[0.0, 1.0, 2.0, 0.5]") && text.contains("\"error_outside_volume\": 0.25"),
        "{text}"
    );
    let q = d.join("nan.json");
    assert!(write_sphere_json(&q, &[[0.0; 4]], "x", &[("e", f64::NAN)]).is_err());
    assert!(write_sphere_json(&q, &[[f32::NAN; 4]], "x", &[]).is_err());
    assert!(!q.exists());
}
