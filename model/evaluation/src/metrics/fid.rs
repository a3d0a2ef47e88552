//! Fréchet distance between two sets of feature vectors (FID), as Bailando's `calc_fid`:
//!
//! FID = |μ1 − μ2|² + tr Σ1 + tr Σ2 − 2 tr sqrtm(Σ1 Σ2),
//!
//! with μ, Σ the mean and unbiased covariance of each set.
//!
//! Bailando: SciPy `sqrtm` of the non-symmetric product, retried with 1e-5 added to the
//! diagonals when it comes out non-finite, imaginary part dropped. Here the trace term is
//! computed with symmetric eigen-decompositions (see [`crate::metrics::linalg`]), which is
//! exact for PSD inputs and needs no diagonal offset; the result is clamped at 0 (a
//! distance; negatives are rounding only).

use nalgebra::{DMatrix, DVector};

use crate::metrics::error::MetricsError;
use crate::metrics::feature_set::FeatureSet;
use crate::metrics::linalg::{mean_and_covariance, trace, trace_sqrt_product};

/// Mean and covariance of a feature set: precompute once for a reference set (the ground
/// truth) and compare many sets against it.
#[derive(Debug, Clone, PartialEq)]
pub struct GaussianStats {
    /// Mean vector.
    pub mean: DVector<f64>,
    /// Unbiased covariance matrix.
    pub cov: DMatrix<f64>,
}

impl GaussianStats {
    /// Statistics of `set` (needs at least two vectors).
    pub fn from_set(what: &'static str, set: &FeatureSet) -> Result<GaussianStats, MetricsError> {
        let (mean, cov) = mean_and_covariance(what, set)?;
        Ok(GaussianStats { mean, cov })
    }
}

/// Fréchet distance between two Gaussians.
pub fn frechet_distance(a: &GaussianStats, b: &GaussianStats) -> Result<f64, MetricsError> {
    if a.mean.len() != b.mean.len() {
        return Err(MetricsError::DimensionMismatch {
            what: "Fréchet distance inputs",
            expected: a.mean.len(),
            got: b.mean.len(),
        });
    }
    let diff = &a.mean - &b.mean;
    let tr_covmean = trace_sqrt_product(&a.cov, &b.cov)?;
    let d = diff.dot(&diff) + trace(&a.cov) + trace(&b.cov) - 2.0 * tr_covmean;
    Ok(d.max(0.0))
}

/// FID between two feature sets (each needs ≥ 2 vectors of the same dimension).
pub fn fid(generated: &FeatureSet, reference: &FeatureSet) -> Result<f64, MetricsError> {
    if generated.dim() != reference.dim() {
        return Err(MetricsError::DimensionMismatch {
            what: "FID feature sets",
            expected: reference.dim(),
            got: generated.dim(),
        });
    }
    let a = GaussianStats::from_set("generated features", generated)?;
    let b = GaussianStats::from_set("reference features", reference)?;
    frechet_distance(&a, &b)
}
