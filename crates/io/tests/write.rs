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
