//! Typed errors of the retarget crate.
//!
//! Every variant names the file it concerns, so the binary can show a one-line message
//! (`path: what is wrong`) without adding context of its own. Values built in memory
//! (not read from a file) carry the pseudo-path [`IN_MEMORY`]; loaders replace it with the
//! real file through [`MotionError::with_path`].

use std::path::{Path, PathBuf};

pub use crate::rig_error::RigError;

/// An error and its causes on one line, `outer: inner: innermost`: how a library error
/// becomes text where it must (a log line, a report field). Each error prints only its
/// own part; the chain of `source()`s supplies the rest.
pub fn one_line(e: &dyn std::error::Error) -> String {
    let mut out = e.to_string();
    let mut cause = e.source();
    while let Some(c) = cause {
        out.push_str(": ");
        out.push_str(&c.to_string());
        cause = c.source();
    }
    out.replace('\n', " ")
}

/// Pseudo-path carried by errors about motions or skeletons built in memory.
pub const IN_MEMORY: &str = "<in-memory>";

/// What can go wrong reading, validating or writing a motion clip or a skeleton.
#[derive(Debug, thiserror::Error)]
pub enum MotionError {
    /// The file could not be opened, read or written.
    #[error("{}", path.display())]
    Io {
        /// The file concerned.
        path: PathBuf,
        /// The operating system's error.
        #[source]
        source: std::io::Error,
    },
    /// A text format (TOML, BVH, …) is malformed; `line` is 1-based when known.
    #[error("{}{}: {message}", path.display(), line.map(|l| format!(":{l}")).unwrap_or_default())]
    Parse {
        /// The file concerned.
        path: PathBuf,
        /// 1-based line number, when the format has lines and it is known.
        line: Option<usize>,
        /// What is wrong.
        message: String,
    },
    /// An array has the wrong shape, element type or layout (npy/npz files, raw buffers).
    #[error("{}: {message}", path.display())]
    Format {
        /// The file concerned.
        path: PathBuf,
        /// What is wrong (expected vs found).
        message: String,
    },
    /// A value is NaN or infinite.
    #[error("{}: frame {frame}, column {column}: value {value} is not finite", path.display())]
    NonFinite {
        /// The file concerned.
        path: PathBuf,
        /// 0-based frame index.
        frame: usize,
        /// 0-based column within the frame.
        column: usize,
        /// The offending value.
        value: f32,
    },
    /// The content is well-formed but not acceptable (empty clip, bad frame rate, …).
    #[error("{}: {message}", path.display())]
    Invalid {
        /// The file concerned.
        path: PathBuf,
        /// What is wrong.
        message: String,
    },
    /// The file type or a feature of it is not supported.
    #[error("{}: unsupported: {message}", path.display())]
    Unsupported {
        /// The file concerned.
        path: PathBuf,
        /// What is not supported.
        message: String,
    },
}

impl MotionError {
    /// The file this error concerns ([`IN_MEMORY`] for values built in memory).
    pub fn path(&self) -> &Path {
        match self {
            MotionError::Io { path, .. }
            | MotionError::Parse { path, .. }
            | MotionError::Format { path, .. }
            | MotionError::NonFinite { path, .. }
            | MotionError::Invalid { path, .. }
            | MotionError::Unsupported { path, .. } => path,
        }
    }

    /// Replace the file this error names (used by loaders to attach the real path to an
    /// error raised while validating in-memory data).
    pub fn with_path(mut self, new_path: &Path) -> MotionError {
        match &mut self {
            MotionError::Io { path, .. }
            | MotionError::Parse { path, .. }
            | MotionError::Format { path, .. }
            | MotionError::NonFinite { path, .. }
            | MotionError::Invalid { path, .. }
            | MotionError::Unsupported { path, .. } => *path = new_path.to_path_buf(),
        }
        self
    }

    /// Shorthand for an [`MotionError::Io`] error.
    pub fn io(path: &Path, source: std::io::Error) -> MotionError {
        MotionError::Io {
            path: path.to_path_buf(),
            source,
        }
    }

    /// Shorthand for a [`MotionError::Format`] error.
    pub fn format(path: &Path, message: impl Into<String>) -> MotionError {
        MotionError::Format {
            path: path.to_path_buf(),
            message: message.into(),
        }
    }

    /// Shorthand for an [`MotionError::Invalid`] error.
    pub fn invalid(path: &Path, message: impl Into<String>) -> MotionError {
        MotionError::Invalid {
            path: path.to_path_buf(),
            message: message.into(),
        }
    }
}
