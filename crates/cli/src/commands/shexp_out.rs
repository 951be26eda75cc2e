//! The output folder of `prt shexp`: a complete set of outputs or none.
//!
//! [`OutputDir::check`] decides, before anything is loaded or created, whether `--out` may
//! be written: a missing or empty folder, or an earlier `prt shexp` output (its
//! `summary.md` starts with `# prt shexp`), may; any other non-empty folder only with
//! `--force`. [`OutputDir::begin`] then creates the folder and a hidden staging folder
//! inside it (stale staging folders of interrupted runs are removed first); every output is
//! written there, and [`Staging::finish`] removes this command's earlier outputs
//! (`frame_NNNN.png`, `animation.png`, `strip.png`, `timings.csv`, `accuracy.csv`,
//! `summary.md`), moves the new ones in
//! and removes the staging folder. On an error the staging folder is removed (and the
//! output folder too if this run created it), so the folder keeps its earlier outputs.

use std::io::Write;
use std::path::{Path, PathBuf};

use anyhow::{Context, bail};

const STAGING_PREFIX: &str = ".prt-shexp-staging-";
const SUMMARY: &str = "summary.md";

/// Whether `name` is one of the files `prt shexp` writes.
fn is_own_output(name: &str) -> bool {
    let frame = name
        .strip_prefix("frame_")
        .and_then(|r| r.strip_suffix(".png"))
        .is_some_and(|d| d.len() >= 4 && d.bytes().all(|b| b.is_ascii_digit()));
    frame
        || matches!(
            name,
            "animation.png" | "strip.png" | "timings.csv" | "accuracy.csv" | SUMMARY
        )
}

/// A checked `--out` folder, not created yet.
pub struct OutputDir {
    path: PathBuf,
}

impl OutputDir {
    /// Checks that `path` may receive the outputs (see the module docs); creates nothing.
    pub fn check(path: &Path, force: bool) -> anyhow::Result<OutputDir> {
        match std::fs::metadata(path) {
            Err(e) if e.kind() == std::io::ErrorKind::NotFound => {}
            Err(e) => return Err(e).with_context(|| format!("reading {}", path.display())),
            Ok(m) if !m.is_dir() => bail!("--out {} exists and is not a folder", path.display()),
            Ok(_) => {
                let mut others = 0usize;
                for entry in std::fs::read_dir(path)
                    .with_context(|| format!("reading {}", path.display()))?
                {
                    let name = entry?.file_name().to_string_lossy().into_owned();
                    if !name.starts_with(STAGING_PREFIX) {
                        others += 1;
                    }
                }
                let earlier = std::fs::read_to_string(path.join(SUMMARY))
                    .is_ok_and(|s| s.starts_with("# prt shexp"));
                if others > 0 && !earlier && !force {
                    bail!(
                        "--out {} is not empty and is not an earlier prt shexp output; \
                         pass --force to write into it (only prt shexp's own file names are replaced)",
                        path.display()
                    );
                }
            }
        }
        Ok(OutputDir {
            path: path.to_path_buf(),
        })
    }

    /// Creates the folder (if missing) and a fresh staging folder inside it.
    pub fn begin(self) -> anyhow::Result<Staging> {
        let created = !self.path.exists();
        std::fs::create_dir_all(&self.path)
            .with_context(|| format!("creating {}", self.path.display()))?;
        for entry in std::fs::read_dir(&self.path)? {
            let entry = entry?;
            if entry
                .file_name()
                .to_string_lossy()
                .starts_with(STAGING_PREFIX)
            {
                let _ = std::fs::remove_dir_all(entry.path());
            }
        }
        let staging = self
            .path
            .join(format!("{STAGING_PREFIX}{}", std::process::id()));
        std::fs::create_dir(&staging).with_context(|| format!("creating {}", staging.display()))?;
        Ok(Staging {
            out: self.path,
            staging,
            created,
        })
    }
}

/// The staging folder of one run.
pub struct Staging {
    out: PathBuf,
    staging: PathBuf,
    created: bool,
}

impl Staging {
    /// Writes an sRGB PNG named `name`.
    pub fn write_png(&self, name: &str, image: &prt_scene::RgbImage) -> anyhow::Result<()> {
        let path = self.staging.join(name);
        prt_io::write_png_srgb(&path, image).with_context(|| format!("writing {}", path.display()))
    }

    /// Writes an animated sRGB PNG (APNG) named `name`.
    pub fn write_apng(
        &self,
        name: &str,
        frames: &[prt_io::ImageView<'_>],
        fps: u16,
    ) -> anyhow::Result<()> {
        let path = self.staging.join(name);
        prt_io::write_apng_srgb(&path, frames, fps)
            .with_context(|| format!("writing {}", path.display()))
    }

    /// Writes a text file named `name`.
    pub fn write_text(&self, name: &str, text: &str) -> anyhow::Result<()> {
        let path = self.staging.join(name);
        prt_io::write_atomically(&path, |w| {
            w.write_all(text.as_bytes())
                .map_err(|e| prt_io::IoError::Io {
                    path: path.clone(),
                    source: e,
                })
        })
        .with_context(|| format!("writing {}", path.display()))
    }

    /// Moves the outputs in when `result` is `Ok` (earlier outputs removed first), or
    /// discards them; returns `result`.
    pub fn finish(self, result: anyhow::Result<()>) -> anyhow::Result<()> {
        if let Err(e) = result {
            let _ = std::fs::remove_dir_all(&self.staging);
            if self.created {
                let _ = std::fs::remove_dir(&self.out);
            }
            return Err(e);
        }
        for entry in std::fs::read_dir(&self.out)? {
            let entry = entry?;
            if is_own_output(&entry.file_name().to_string_lossy()) {
                std::fs::remove_file(entry.path())
                    .with_context(|| format!("removing {}", entry.path().display()))?;
            }
        }
        let mut names: Vec<_> = std::fs::read_dir(&self.staging)?
            .map(|e| e.map(|e| e.file_name()))
            .collect::<Result<_, _>>()?;
        // The summary last: a folder with a summary always has all the files it lists.
        names.sort_by_key(|n| n == SUMMARY);
        let n = names.len();
        for name in names {
            let to = self.out.join(&name);
            std::fs::rename(self.staging.join(&name), &to)
                .with_context(|| format!("moving {} into place", to.display()))?;
        }
        std::fs::remove_dir(&self.staging)
            .with_context(|| format!("removing {}", self.staging.display()))?;
        eprintln!("wrote {n} files to {}", self.out.display());
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn own_outputs_are_recognised_by_name() {
        assert!(is_own_output("frame_0000.png") && is_own_output("frame_12345.png"));
        assert!(is_own_output("summary.md") && is_own_output("timings.csv"));
        assert!(is_own_output("animation.png") && is_own_output("strip.png"));
        assert!(!is_own_output("frame_01.png") && !is_own_output("frame_abcd.png"));
        assert!(!is_own_output("notes.txt") && !is_own_output("frame_0000.png.bak"));
    }
}
