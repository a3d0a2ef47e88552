//! Errors of rig files (TOML and URDF) and of retargeting onto a rig.
//!
//! Every variant names the file; field-level problems also name the field in the
//! form a user can find in the file (`servo "left_knee" (id 11).min_deg`), and
//! syntax errors carry the line and column the parser reported. `Display` is one line.

use std::path::PathBuf;

/// Why a rig could not be loaded, validated or used for retargeting.
#[derive(Debug, thiserror::Error)]
pub enum RigError {
    /// The file could not be read.
    #[error("{}: cannot read", path.display())]
    Io {
        /// The rig file (or the URDF it references).
        path: PathBuf,
        /// What the OS said.
        source: std::io::Error,
    },
    /// The file is not valid TOML, or does not have the rig file's shape
    /// (unknown key, wrong type, missing required key).
    #[error("{}:{line}:{column}: {message}", path.display())]
    Toml {
        /// The rig file.
        path: PathBuf,
        /// 1-based line of the offending span (0 when the parser gave none).
        line: usize,
        /// 1-based column of the offending span (0 when the parser gave none).
        column: usize,
        /// The parser's message, on one line.
        message: String,
    },
    /// The URDF is not well-formed XML, or misses a required element or attribute.
    #[error("{}:{line}: {message}", path.display())]
    Urdf {
        /// The URDF file.
        path: PathBuf,
        /// 1-based line of the offending element (0 when unknown).
        line: usize,
        /// What is wrong.
        message: String,
    },
    /// A value is well-typed but wrong (duplicate id, `min_deg > max_deg`, unknown joint…).
    #[error("{}: {field}: {message}", path.display())]
    Field {
        /// The rig file.
        path: PathBuf,
        /// Which field, e.g. `servo "left_knee" (id 11).min_deg` or `poses.wave`.
        field: String,
        /// What is wrong with it.
        message: String,
    },
    /// Neither a file nor the name of a shipped rig.
    #[error("rig `{name}`: no such file, and not a shipped rig ({shipped})")]
    UnknownRig {
        /// What was given.
        name: String,
        /// The shipped rigs' names.
        shipped: String,
    },
    /// The file extension is neither `.toml` nor `.urdf`.
    #[error("{}: unsupported rig file type (expected .toml or .urdf)", path.display())]
    UnsupportedFile {
        /// The file given.
        path: PathBuf,
    },
    /// The rig cannot be retargeted onto (e.g. a bare URDF: no servo says what drives it).
    #[error("{}: cannot retarget: {message}", path.display())]
    NotRetargetable {
        /// The rig file.
        path: PathBuf,
        /// Which servos lack what.
        message: String,
    },
}

impl RigError {
    /// Shorthand for a [`RigError::Field`].
    pub(crate) fn field(
        path: impl Into<PathBuf>,
        field: impl Into<String>,
        message: impl Into<String>,
    ) -> Self {
        RigError::Field {
            path: path.into(),
            field: field.into(),
            message: message.into(),
        }
    }
}

/// 1-based (line, column) of byte offset `pos` in `text`.
pub(crate) fn line_col(text: &str, pos: usize) -> (usize, usize) {
    let pos = pos.min(text.len());
    let before = &text.as_bytes()[..pos];
    let line = before.iter().filter(|&&b| b == b'\n').count() + 1;
    let line_start = before
        .iter()
        .rposition(|&b| b == b'\n')
        .map_or(0, |i| i + 1);
    (line, pos - line_start + 1)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn line_col_counts_from_one() {
        let t = "a = 1\nbb = [\n";
        assert_eq!(line_col(t, 0), (1, 1));
        assert_eq!(line_col(t, 6), (2, 1));
        assert_eq!(line_col(t, 9), (2, 4));
    }
}
