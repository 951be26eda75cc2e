//! The one error type of this crate, and the limits that bound what a file may claim.

use std::path::{Path, PathBuf};

/// What went wrong, by cause.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum ErrorKind {
    /// The operating system failed to read or write the file.
    Io,
    /// The file is malformed: truncated, unparsable, non-finite values, indices out of range,
    /// counts larger than the file can hold.
    Invalid,
    /// The file is well formed but uses a variant this crate does not read.
    Unsupported,
    /// The file is well formed but larger than the configured [`Limits`].
    Limit,
}

/// An error reading or writing a file. Every message names the file and says what is
/// wrong and where (line, element, field), in lower case.
#[derive(Debug, thiserror::Error)]
pub enum IoError {
    /// The operating system failed to read or write the file.
    #[error("{}: {source}", path.display())]
    Io {
        /// The file.
        path: PathBuf,
        /// The underlying error.
        #[source]
        source: std::io::Error,
    },
    /// The file is malformed.
    #[error("{}: {message}", path.display())]
    Invalid {
        /// The file.
        path: PathBuf,
        /// What is wrong and where.
        message: String,
    },
    /// The file uses an unsupported variant.
    #[error("{}: unsupported: {message}", path.display())]
    Unsupported {
        /// The file.
        path: PathBuf,
        /// Which variant.
        message: String,
    },
    /// The file exceeds a configured limit.
    #[error("{}: over the limit: {message}", path.display())]
    Limit {
        /// The file.
        path: PathBuf,
        /// Which count, its value and the limit.
        message: String,
    },
}

impl IoError {
    /// The cause of the error.
    pub fn kind(&self) -> ErrorKind {
        match self {
            IoError::Io { .. } => ErrorKind::Io,
            IoError::Invalid { .. } => ErrorKind::Invalid,
            IoError::Unsupported { .. } => ErrorKind::Unsupported,
            IoError::Limit { .. } => ErrorKind::Limit,
        }
    }

    /// The file the error is about.
    pub fn path(&self) -> &Path {
        match self {
            IoError::Io { path, .. }
            | IoError::Invalid { path, .. }
            | IoError::Unsupported { path, .. }
            | IoError::Limit { path, .. } => path,
        }
    }

    pub(crate) fn io(path: &Path, source: std::io::Error) -> Self {
        IoError::Io {
            path: path.to_path_buf(),
            source,
        }
    }

    pub(crate) fn invalid(path: &Path, message: impl Into<String>) -> Self {
        IoError::Invalid {
            path: path.to_path_buf(),
            message: message.into(),
        }
    }

    pub(crate) fn unsupported(path: &Path, message: impl Into<String>) -> Self {
        IoError::Unsupported {
            path: path.to_path_buf(),
            message: message.into(),
        }
    }

    pub(crate) fn limit(path: &Path, message: impl Into<String>) -> Self {
        IoError::Limit {
            path: path.to_path_buf(),
            message: message.into(),
        }
    }
}

/// Upper bounds checked against a file's header before anything is allocated from it.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Limits {
    /// Most vertices a mesh may have.
    pub max_vertices: usize,
    /// Most faces (polygons before triangulation, or triangles) a mesh may have.
    pub max_faces: usize,
    /// Most pixels an image may have (`width × height`, summed over cube faces).
    pub max_pixels: u64,
    /// Most bytes a file may have, after decompression for gzipped files.
    pub max_file_bytes: u64,
}

impl Default for Limits {
    /// 100 M vertices, 200 M faces, 2²⁷ pixels (16384 × 8192), 4 GiB.
    fn default() -> Self {
        Self {
            max_vertices: 100_000_000,
            max_faces: 200_000_000,
            max_pixels: 1 << 27,
            max_file_bytes: 4 << 30,
        }
    }
}

impl Limits {
    pub(crate) fn check_vertices(&self, path: &Path, n: u64) -> Result<(), IoError> {
        if n > self.max_vertices as u64 {
            return Err(IoError::limit(
                path,
                format!("{n} vertices, limit {}", self.max_vertices),
            ));
        }
        Ok(())
    }

    pub(crate) fn check_faces(&self, path: &Path, n: u64) -> Result<(), IoError> {
        if n > self.max_faces as u64 {
            return Err(IoError::limit(
                path,
                format!("{n} faces, limit {}", self.max_faces),
            ));
        }
        Ok(())
    }

    /// Any accessor (glTF) holds vertex attributes or indices: at most
    /// `max(max_vertices, 3 · max_faces)` elements. The message says "elements", not
    /// "vertices", since an index accessor is not a vertex count.
    pub(crate) fn check_accessor(&self, path: &Path, k: usize, n: u64) -> Result<(), IoError> {
        let max = (self.max_vertices as u64).max(3 * self.max_faces as u64);
        if n > max {
            return Err(IoError::limit(
                path,
                format!("accessor {k} has {n} elements, limit {max}"),
            ));
        }
        Ok(())
    }

    pub(crate) fn check_pixels(&self, path: &Path, width: u64, height: u64) -> Result<(), IoError> {
        let n = width.saturating_mul(height);
        if n > self.max_pixels {
            return Err(IoError::limit(
                path,
                format!("{width}×{height} = {n} pixels, limit {}", self.max_pixels),
            ));
        }
        Ok(())
    }
}

/// Runs a third-party decoder, turning a panic on hostile input into an
/// [`ErrorKind::Invalid`] error whose message contains "decoder panicked", so that a bug
/// in a dependency cannot take the caller down. The fuzz tests assert this never fires.
pub(crate) fn guard<T>(
    path: &Path,
    what: &str,
    f: impl FnOnce() -> Result<T, IoError>,
) -> Result<T, IoError> {
    match std::panic::catch_unwind(std::panic::AssertUnwindSafe(f)) {
        Ok(r) => r,
        Err(payload) => {
            let msg = payload
                .downcast_ref::<&str>()
                .map(|s| s.to_string())
                .or_else(|| payload.downcast_ref::<String>().cloned())
                .unwrap_or_default();
            Err(IoError::invalid(
                path,
                format!("{what} decoder panicked on this input: {msg}"),
            ))
        }
    }
}
