//! Errors of the dataset readers; every variant names the file or folder at fault.

use std::path::PathBuf;

/// A dataset could not be read.
#[derive(Debug, thiserror::Error)]
pub enum DataError {
    /// A file or folder could not be read or written.
    #[error("{}", path.display())]
    Io {
        /// The file or folder.
        path: PathBuf,
        /// The cause.
        source: std::io::Error,
    },
    /// A motion file is corrupt or has the wrong shape (the inner error names it).
    #[error(transparent)]
    Motion(#[from] retarget::error::MotionError),
    /// A genre label file is malformed.
    #[error("{}: {message}", path.display())]
    Labels {
        /// The label file.
        path: PathBuf,
        /// What is wrong.
        message: String,
    },
    /// The folder holds no motion this reader understands.
    #[error("{}: no motion files found (expected motion/*.npy, or .npz/.bvh/.npy files)", dir.display())]
    Empty {
        /// The folder.
        dir: PathBuf,
    },
    /// A normalisation-statistics file is malformed.
    #[error("{}: {message}", path.display())]
    Norm {
        /// The statistics file.
        path: PathBuf,
        /// What is wrong.
        message: String,
    },
}
