//! `write_atomically`, the one writer: outputs only to regular files (symlinks written
//! through, devices / FIFOs / folders refused and left alone), stale temporaries of dead
//! processes removed, permissions of a replaced file kept.

mod common;

use std::io::Write;
use std::path::Path;

use prt_io::{ErrorKind, write_atomically};

fn write_text(path: &Path, text: &str) -> Result<(), prt_io::IoError> {
    write_atomically(path, |w| {
        w.write_all(text.as_bytes())
            .map_err(|e| prt_io::IoError::Io {
                path: path.to_path_buf(),
                source: e,
            })
    })
}

fn names(dir: &Path) -> Vec<String> {
    let mut v: Vec<String> = std::fs::read_dir(dir)
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .collect();
    v.sort();
    v
}

#[cfg(unix)]
#[test]
fn a_symlink_is_written_through_and_kept() {
    let dir = common::scratch("symlink-through");
    std::fs::write(dir.join("target.txt"), "old").unwrap();
    std::os::unix::fs::symlink("target.txt", dir.join("link.txt")).unwrap();
    write_text(&dir.join("link.txt"), "new").unwrap();
    let m = std::fs::symlink_metadata(dir.join("link.txt")).unwrap();
    assert!(
        m.file_type().is_symlink(),
        "the link was replaced by a file"
    );
    assert_eq!(
        std::fs::read_to_string(dir.join("target.txt")).unwrap(),
        "new"
    );
    assert_eq!(names(&dir), ["link.txt", "target.txt"]);
}

#[cfg(unix)]
#[test]
fn a_dangling_symlink_creates_its_target_and_chains_are_followed() {
    let dir = common::scratch("symlink-dangling");
    std::fs::create_dir(dir.join("sub")).unwrap();
    std::os::unix::fs::symlink("sub/made.txt", dir.join("a.txt")).unwrap();
    std::os::unix::fs::symlink(dir.join("a.txt"), dir.join("b.txt")).unwrap();
    write_text(&dir.join("b.txt"), "x").unwrap();
    assert_eq!(
        std::fs::read_to_string(dir.join("sub/made.txt")).unwrap(),
        "x"
    );
    assert!(
        std::fs::symlink_metadata(dir.join("b.txt"))
            .unwrap()
            .file_type()
            .is_symlink()
    );
    assert_eq!(names(&dir.join("sub")), ["made.txt"]);
}

#[cfg(unix)]
#[test]
fn a_symlink_loop_is_an_error() {
    let dir = common::scratch("symlink-loop");
    std::os::unix::fs::symlink("b", dir.join("a")).unwrap();
    std::os::unix::fs::symlink("a", dir.join("b")).unwrap();
    let e = write_text(&dir.join("a"), "x").unwrap_err();
    assert!(e.to_string().contains("symbolic links"), "{e}");
}

#[cfg(unix)]
#[test]
fn a_device_is_refused_and_left_a_device() {
    use std::os::unix::fs::FileTypeExt;
    let dev = Path::new("/dev/full");
    if !dev.exists() {
        println!("skipped: no /dev/full");
        return;
    }
    let e = write_text(dev, "x").unwrap_err();
    assert_eq!(e.kind(), ErrorKind::Unsupported);
    let msg = e.to_string();
    assert!(
        msg.contains("/dev/full") && msg.contains("character device"),
        "{msg}"
    );
    assert!(std::fs::metadata(dev).unwrap().file_type().is_char_device());
    // Through a link too.
    let dir = common::scratch("device-link");
    std::os::unix::fs::symlink(dev, dir.join("out.png")).unwrap();
    let e = write_text(&dir.join("out.png"), "x").unwrap_err();
    assert!(e.to_string().contains("through a link"), "{e}");
    assert_eq!(names(&dir), ["out.png"]);
    assert!(std::fs::metadata(dev).unwrap().file_type().is_char_device());
}

#[cfg(unix)]
#[test]
fn a_fifo_is_refused_and_left_a_fifo() {
    use std::os::unix::fs::FileTypeExt;
    let dir = common::scratch("fifo");
    let fifo = dir.join("pipe.csv");
    match std::process::Command::new("mkfifo").arg(&fifo).status() {
        Ok(s) if s.success() => {}
        _ => {
            println!("skipped: mkfifo not available");
            return;
        }
    }
    let e = write_text(&fifo, "x").unwrap_err();
    assert_eq!(e.kind(), ErrorKind::Unsupported);
    assert!(e.to_string().contains("fifo"), "{e}");
    assert!(std::fs::metadata(&fifo).unwrap().file_type().is_fifo());
    assert_eq!(names(&dir), ["pipe.csv"]);
}

#[test]
fn a_folder_is_refused() {
    let dir = common::scratch("folder-out");
    std::fs::create_dir(dir.join("out.png")).unwrap();
    let e = write_text(&dir.join("out.png"), "x").unwrap_err();
    assert!(e.to_string().contains("a folder"), "{e}");
    assert!(dir.join("out.png").is_dir());
}

#[test]
fn stale_temporaries_of_dead_processes_are_removed_on_the_next_write() {
    let dir = common::scratch("stale");
    // Linux pids are at most 2²² (pid_max), so this process cannot be alive.
    let dead = ".out.txt.tmp-999999999-0";
    let mine = format!(".out.txt.tmp-{}-77", std::process::id());
    let other_target = ".other.txt.tmp-999999999-0";
    let not_ours = ".out.txt.tmp-abc";
    for n in [dead, &mine, other_target, not_ours] {
        std::fs::write(dir.join(n), "partial").unwrap();
    }
    write_text(&dir.join("out.txt"), "done").unwrap();
    let left = names(&dir);
    assert!(!left.contains(&dead.to_string()), "{left:?}");
    for n in [&mine, other_target, not_ours, "out.txt"] {
        assert!(left.contains(&n.to_string()), "{n} missing from {left:?}");
    }
}

#[cfg(unix)]
#[test]
fn the_permissions_of_a_replaced_file_are_kept() {
    use std::os::unix::fs::PermissionsExt;
    let dir = common::scratch("perms");
    let p = dir.join("out.txt");
    std::fs::write(&p, "old").unwrap();
    std::fs::set_permissions(&p, std::fs::Permissions::from_mode(0o640)).unwrap();
    write_text(&p, "new").unwrap();
    let mode = std::fs::metadata(&p).unwrap().permissions().mode() & 0o777;
    assert_eq!(mode, 0o640);
}

#[test]
fn a_failed_write_leaves_nothing() {
    let dir = common::scratch("failed");
    let p = dir.join("out.txt");
    let r = write_atomically(&p, |w| {
        w.write_all(b"partial").unwrap();
        Err(prt_io::IoError::Io {
            path: p.clone(),
            source: std::io::Error::other("boom"),
        })
    });
    assert!(r.is_err());
    assert!(names(&dir).is_empty(), "{:?}", names(&dir));
}

#[test]
fn apng_has_every_frame_and_refuses_mixed_sizes() {
    let dir = std::env::temp_dir().join(format!("prt-io-apng-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    let path = dir.join("anim.png");
    let frames: Vec<Vec<[f32; 3]>> = (0..3).map(|k| vec![[k as f32 / 2.0; 3]; 4 * 2]).collect();
    let views: Vec<prt_io::ImageView> = frames
        .iter()
        .map(|t| prt_io::ImageView {
            width: 4,
            height: 2,
            texels: t,
        })
        .collect();
    prt_io::write_apng_srgb(&path, &views, 12).unwrap();
    let decoder = png::Decoder::new(std::io::BufReader::new(std::fs::File::open(&path).unwrap()));
    let mut reader = decoder.read_info().unwrap();
    let actl = reader.info().animation_control.unwrap();
    assert_eq!((actl.num_frames, actl.num_plays), (3, 0));
    let mut buf = vec![0u8; reader.output_buffer_size().unwrap()];
    let mut firsts = Vec::new();
    for _ in 0..3 {
        reader.next_frame(&mut buf).unwrap();
        firsts.push(buf[0]);
    }
    // sRGB of 0, 0.5 and 1.
    assert_eq!(firsts, [0, 188, 255]);
    // A frame of another size: refused, the earlier file kept, no temporary left.
    let bad = [
        views[0],
        prt_io::ImageView {
            width: 2,
            height: 4,
            texels: &frames[1],
        },
    ];
    let err = prt_io::write_apng_srgb(&path, &bad, 12).unwrap_err();
    assert_eq!(err.kind(), ErrorKind::Invalid, "{err}");
    assert!(err.to_string().contains("frame 1"), "{err}");
    assert_eq!(names(&dir), ["anim.png"]);
    assert!(prt_io::write_apng_srgb(dir.join("none.png"), &[], 12).is_err());
    assert_eq!(names(&dir), ["anim.png"]);
    let _ = std::fs::remove_dir_all(&dir);
}
