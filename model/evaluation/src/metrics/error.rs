//! The one error type of the metrics: every variant names what was wrong.

use thiserror::Error;

/// Why a metric could not be computed. `what` names the argument (e.g. "generated
/// kinetic features", "motion positions") so the message points at the bad input.
#[derive(Debug, Error, Clone, PartialEq)]
pub enum MetricsError {
    /// An input set or sequence was empty.
    #[error("{what}: empty input")]
    Empty {
        /// Which input.
        what: &'static str,
    },
    /// Too few items for the statistic (e.g. a covariance needs two samples).
    #[error("{what}: needs at least {needed} items, got {got}")]
    TooFew {
        /// Which input.
        what: &'static str,
        /// Minimum count.
        needed: usize,
        /// Count given.
        got: usize,
    },
    /// Two inputs that must pair up one to one have different lengths.
    #[error("{what}: length mismatch ({left} vs {right})")]
    LengthMismatch {
        /// Which pair of inputs.
        what: &'static str,
        /// Length of the first.
        left: usize,
        /// Length of the second.
        right: usize,
    },
    /// Feature vectors (or channels) of the wrong dimension.
    #[error("{what}: expected dimension {expected}, got {got}")]
    DimensionMismatch {
        /// Which input.
        what: &'static str,
        /// Expected dimension.
        expected: usize,
        /// Dimension found.
        got: usize,
    },
    /// A NaN or infinite value in the input, with its position.
    #[error("{what}: non-finite value at row {row}, column {column}")]
    NonFinite {
        /// Which input.
        what: &'static str,
        /// Row (frame, sample) index.
        row: usize,
        /// Column (joint, channel, feature) index.
        column: usize,
    },
    /// A parameter outside its valid range (e.g. fps <= 0, k = 0).
    #[error("parameter `{name}` = {value} is invalid: {reason}")]
    InvalidParameter {
        /// Parameter name.
        name: &'static str,
        /// Value given.
        value: f64,
        /// What the valid range is.
        reason: &'static str,
    },
    /// No music beat falls inside the motion, so BAS is undefined.
    #[error("no music beat falls within the {frames} frames of the motion")]
    NoMusicBeats {
        /// Length of the motion speed curve in frames.
        frames: usize,
    },
    /// A clip that needs music (BAS, retrieval) has none.
    #[error("clip `{clip}` has no music")]
    MissingMusic {
        /// Clip name.
        clip: String,
    },
    /// The symmetric eigen-decomposition did not converge (non-finite or pathological
    /// matrix).
    #[error("{what}: eigen-decomposition did not converge")]
    NoConvergence {
        /// Which matrix.
        what: &'static str,
    },
}
