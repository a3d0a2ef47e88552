//! The classic metrics table: FID_k, FID_g, Div_k, Div_g, as Bailando's
//! `utils/metrics_new.py` (`quantized_metrics`, `calc_fid`, `calculate_avg_distance`).
//!
//! Per clip, a 72-dim kinetic and a 32-dim geometric feature vector
//! ([`crate::metrics::features`]). Both the generated and the ground-truth sets are
//! normalised with the **ground truth's** per-dimension mean and population std
//! ((x − μ_gt) / (σ_gt + 1e-10), Bailando's `normalize`); FID is the Fréchet distance of
//! the normalised sets, Div the mean pairwise Euclidean distance within the normalised
//! generated set. A feature dimension that is constant over the ground truth (a geometric
//! feature that never fires) gets σ = 0 and the 1e-10 blows any deviation up, exactly as
//! in Bailando; such dimensions dominate FID_g, so a ground-truth set should be large and
//! varied. (Some forks use 1e-5 instead of 1e-10; we follow `metrics_new.py`.)

use crate::metrics::error::MetricsError;
use crate::metrics::feature_set::FeatureSet;
use crate::metrics::features::{geometric_features, kinetic_features, FeatureConfig};
use crate::metrics::fid::fid;
use crate::metrics::joints::JointPositions;

/// ε added to the ground truth's std in the normalisation (Bailando's `normalize`).
pub const NORMALIZE_EPS: f64 = 1e-10;

/// A clip's kinetic and geometric feature vectors.
#[derive(Debug, Clone, PartialEq)]
pub struct ClassicFeatures {
    /// 72 kinetic features.
    pub kinetic: Vec<f64>,
    /// 32 geometric features.
    pub geometric: Vec<f64>,
}

/// Both feature vectors of one clip's joint positions (needs ≥ 3 frames).
pub fn clip_features(
    positions: &[JointPositions],
    cfg: &FeatureConfig,
) -> Result<ClassicFeatures, MetricsError> {
    Ok(ClassicFeatures {
        kinetic: kinetic_features(positions, cfg)?,
        geometric: geometric_features(positions, cfg)?,
    })
}

/// The four classic scores of a generated set against the ground truth.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ClassicScores {
    /// FID on normalised kinetic features (lower is better).
    pub fid_k: f64,
    /// FID on normalised geometric features (lower is better).
    pub fid_g: f64,
    /// Diversity of the normalised kinetic features (closer to the ground truth's is
    /// better).
    pub div_k: f64,
    /// Diversity of the normalised geometric features.
    pub div_g: f64,
}

/// Mean pairwise Euclidean distance over all unordered pairs of vectors (Bailando's
/// `calculate_avg_distance`; needs ≥ 2 vectors).
pub fn diversity(set: &FeatureSet) -> Result<f64, MetricsError> {
    let n = set.len();
    if n < 2 {
        return Err(MetricsError::TooFew {
            what: "diversity set",
            needed: 2,
            got: n,
        });
    }
    let mut sum = 0.0;
    for i in 0..n {
        for k in i + 1..n {
            sum += set
                .row(i)
                .iter()
                .zip(set.row(k))
                .map(|(a, b)| (a - b) * (a - b))
                .sum::<f64>()
                .sqrt();
        }
    }
    Ok(sum / (n * (n - 1) / 2) as f64)
}

/// Normalise `generated` and `ground_truth` with the ground truth's per-dimension mean
/// and population std (Bailando's `normalize(gt, pred)`), returning (generated, gt).
pub fn normalize_by_ground_truth(
    generated: &FeatureSet,
    ground_truth: &FeatureSet,
) -> Result<(FeatureSet, FeatureSet), MetricsError> {
    if generated.dim() != ground_truth.dim() {
        return Err(MetricsError::DimensionMismatch {
            what: "generated vs ground-truth features",
            expected: ground_truth.dim(),
            got: generated.dim(),
        });
    }
    let (mean, std) = ground_truth.column_mean_std("ground-truth features")?;
    Ok((
        generated.standardized(&mean, &std, NORMALIZE_EPS)?,
        ground_truth.standardized(&mean, &std, NORMALIZE_EPS)?,
    ))
}

/// FID_k, FID_g, Div_k, Div_g of `generated` clips against `ground_truth` clips (each
/// set needs ≥ 2 clips; the sets need not be the same size).
pub fn classic_scores(
    generated: &[ClassicFeatures],
    ground_truth: &[ClassicFeatures],
) -> Result<ClassicScores, MetricsError> {
    let set = |what, clips: &[ClassicFeatures], kinetic: bool| {
        let rows: Vec<&[f64]> = clips
            .iter()
            .map(|c| {
                if kinetic {
                    &c.kinetic[..]
                } else {
                    &c.geometric[..]
                }
            })
            .collect();
        FeatureSet::from_rows(what, &rows)
    };
    let (gen_k, gt_k) = normalize_by_ground_truth(
        &set("generated kinetic features", generated, true)?,
        &set("ground-truth kinetic features", ground_truth, true)?,
    )?;
    let (gen_g, gt_g) = normalize_by_ground_truth(
        &set("generated geometric features", generated, false)?,
        &set("ground-truth geometric features", ground_truth, false)?,
    )?;
    Ok(ClassicScores {
        fid_k: fid(&gen_k, &gt_k)?,
        fid_g: fid(&gen_g, &gt_g)?,
        div_k: diversity(&gen_k)?,
        div_g: diversity(&gen_g)?,
    })
}
