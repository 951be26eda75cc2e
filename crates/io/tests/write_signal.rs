//! The registry of live temporary files that the CLI's SIGINT / SIGTERM handler empties
//! (alone in its test binary: `remove_temporary_files` acts on the whole process).

mod common;

#[test]
fn live_temporaries_are_registered_and_removed_by_remove_temporary_files() {
    let dir = common::scratch("registry");
    let p = dir.join("out.bin");
    let r = prt_io::write_atomically(&p, |w| {
        use std::io::Write;
        w.write_all(b"partial").unwrap();
        w.flush().unwrap();
        assert_eq!(prt_io::live_temporary_files(), 1);
        let tmp: Vec<_> = std::fs::read_dir(&dir).unwrap().flatten().collect();
        assert_eq!(tmp.len(), 1);
        let name = tmp[0].file_name().to_string_lossy().into_owned();
        assert!(
            name.starts_with(&format!(".out.bin.tmp-{}-", std::process::id())),
            "{name}"
        );
        // What the signal handler does.
        assert_eq!(prt_io::remove_temporary_files(), 1);
        assert_eq!(prt_io::live_temporary_files(), 0);
        Ok(())
    });
    // The rename then fails: the temporary file is gone.
    assert!(r.is_err());
    assert_eq!(std::fs::read_dir(&dir).unwrap().count(), 0);
    assert_eq!(prt_io::live_temporary_files(), 0);
}
