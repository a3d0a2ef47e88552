//! The embedding-space maths of the MATHDance paper's retrieval-based metrics (§ on the
//! evaluation protocol, after Guo et al. 2022 for text-to-motion), given embeddings from
//! the contrastive music/dance evaluator. No network here.
//!
//! - **R@k**: generated dance i is a query against all test music; it is a hit when its
//!   own music i ranks within the top k. Ranks are 1-based and pessimistic on ties
//!   (rank = 1 + the number of *other* candidates at least as similar), so a degenerate
//!   evaluator that scores everything equal gets rank n, not 1.
//! - **Median / mean rank** of the own music.
//! - **MM-Dist**: mean Euclidean distance between each dance embedding and its own
//!   music's embedding.
//! - **FID** on dance embeddings, generated vs real ([`crate::metrics::fid()`]).
//! - **M-Dist**: mean Euclidean distance between each generated dance's embedding and
//!   its ground truth's.
//! - **DIV**: mean pairwise Euclidean distance among the generated embeddings.
//!
//! Similarity for ranking: cosine (the evaluator is trained with a CLIP loss, whose
//! logits are scaled cosine similarities). [`Similarity::NegEuclidean`] ranks by
//! distance instead (what Guo et al.'s R-precision does).

use crate::metrics::classic::diversity;
use crate::metrics::error::MetricsError;
use crate::metrics::feature_set::FeatureSet;
use crate::metrics::fid::fid;

/// How to score a (query, candidate) pair for ranking; higher is more similar.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum Similarity {
    /// Cosine similarity (zero vectors score 0 against everything).
    #[default]
    Cosine,
    /// Negative Euclidean distance.
    NegEuclidean,
}

fn euclid(a: &[f64], b: &[f64]) -> f64 {
    a.iter()
        .zip(b)
        .map(|(x, y)| (x - y) * (x - y))
        .sum::<f64>()
        .sqrt()
}

fn check_same_dim(what: &'static str, a: &FeatureSet, b: &FeatureSet) -> Result<(), MetricsError> {
    if a.dim() != b.dim() {
        return Err(MetricsError::DimensionMismatch {
            what,
            expected: a.dim(),
            got: b.dim(),
        });
    }
    Ok(())
}

fn check_paired(what: &'static str, a: &FeatureSet, b: &FeatureSet) -> Result<(), MetricsError> {
    check_same_dim(what, a, b)?;
    if a.is_empty() {
        return Err(MetricsError::Empty { what });
    }
    if a.len() != b.len() {
        return Err(MetricsError::LengthMismatch {
            what,
            left: a.len(),
            right: b.len(),
        });
    }
    Ok(())
}

/// Row-major `queries.len() × candidates.len()` similarity matrix.
pub fn similarity_matrix(
    queries: &FeatureSet,
    candidates: &FeatureSet,
    kind: Similarity,
) -> Result<Vec<f64>, MetricsError> {
    check_same_dim("similarity matrix inputs", queries, candidates)?;
    let norm = |r: &[f64]| r.iter().map(|x| x * x).sum::<f64>().sqrt();
    let cand_norms: Vec<f64> = candidates.rows().map(norm).collect();
    let mut out = Vec::with_capacity(queries.len() * candidates.len());
    for q in queries.rows() {
        let qn = norm(q);
        for (c, &cn) in candidates.rows().zip(&cand_norms) {
            out.push(match kind {
                Similarity::Cosine => {
                    let d: f64 = q.iter().zip(c).map(|(a, b)| a * b).sum();
                    if qn > 0.0 && cn > 0.0 {
                        d / (qn * cn)
                    } else {
                        0.0
                    }
                }
                Similarity::NegEuclidean => -euclid(q, c),
            });
        }
    }
    Ok(out)
}

/// 1-based rank of the matching candidate (column i) in each row i of a row-major
/// `n × n` similarity matrix, pessimistic on ties.
pub fn ranks_from_similarity(similarity: &[f64], n: usize) -> Result<Vec<usize>, MetricsError> {
    const WHAT: &str = "similarity matrix";
    if n == 0 {
        return Err(MetricsError::Empty { what: WHAT });
    }
    if similarity.len() != n * n {
        return Err(MetricsError::LengthMismatch {
            what: WHAT,
            left: similarity.len(),
            right: n * n,
        });
    }
    if let Some(i) = similarity.iter().position(|x| !x.is_finite()) {
        return Err(MetricsError::NonFinite {
            what: WHAT,
            row: i / n,
            column: i % n,
        });
    }
    Ok(similarity
        .chunks_exact(n)
        .enumerate()
        .map(|(i, row)| {
            let own = row[i];
            1 + row
                .iter()
                .enumerate()
                .filter(|&(k, &s)| k != i && s >= own)
                .count()
        })
        .collect())
}

/// Share of queries whose match ranks within the top `k` (k ≥ 1), in [0, 1].
pub fn recall_at_k(ranks: &[usize], k: usize) -> Result<f64, MetricsError> {
    if k == 0 {
        return Err(MetricsError::InvalidParameter {
            name: "k",
            value: 0.0,
            reason: "must be ≥ 1",
        });
    }
    if ranks.is_empty() {
        return Err(MetricsError::Empty { what: "ranks" });
    }
    Ok(ranks.iter().filter(|&&r| r <= k).count() as f64 / ranks.len() as f64)
}

/// Median rank (mean of the two middle ranks for an even count, as NumPy's `median`).
pub fn median_rank(ranks: &[usize]) -> Result<f64, MetricsError> {
    if ranks.is_empty() {
        return Err(MetricsError::Empty { what: "ranks" });
    }
    let mut r = ranks.to_vec();
    r.sort_unstable();
    let m = r.len() / 2;
    Ok(if r.len() % 2 == 1 {
        r[m] as f64
    } else {
        (r[m - 1] + r[m]) as f64 / 2.0
    })
}

/// Mean rank.
pub fn mean_rank(ranks: &[usize]) -> Result<f64, MetricsError> {
    if ranks.is_empty() {
        return Err(MetricsError::Empty { what: "ranks" });
    }
    Ok(ranks.iter().sum::<usize>() as f64 / ranks.len() as f64)
}

/// Mean Euclidean distance between paired rows of two equally long sets.
pub fn mean_paired_distance(
    what: &'static str,
    a: &FeatureSet,
    b: &FeatureSet,
) -> Result<f64, MetricsError> {
    check_paired(what, a, b)?;
    Ok(a.rows()
        .zip(b.rows())
        .map(|(x, y)| euclid(x, y))
        .sum::<f64>()
        / a.len() as f64)
}

/// MM-Dist: mean distance between dance i's and music i's embeddings.
pub fn mm_dist(dance: &FeatureSet, music: &FeatureSet) -> Result<f64, MetricsError> {
    mean_paired_distance("MM-Dist dance vs music embeddings", dance, music)
}

/// M-Dist: mean distance between generated dance i's and ground-truth dance i's
/// embeddings.
pub fn m_dist(generated: &FeatureSet, ground_truth: &FeatureSet) -> Result<f64, MetricsError> {
    mean_paired_distance(
        "M-Dist generated vs ground-truth embeddings",
        generated,
        ground_truth,
    )
}

/// The paper's five metrics plus the retrieval table's recall and rank columns.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RetrievalScores {
    /// Recall@5 of own music, in [0, 1] (the paper prints percent).
    pub r_at_5: f64,
    /// Recall@10, in [0, 1].
    pub r_at_10: f64,
    /// Median rank of own music.
    pub median_rank: f64,
    /// Mean rank of own music.
    pub mean_rank: f64,
    /// MM-Dist.
    pub mm_dist: f64,
    /// FID of generated vs real dance embeddings.
    pub fid: f64,
    /// M-Dist.
    pub m_dist: f64,
    /// DIV of the generated embeddings.
    pub div: f64,
}

/// All retrieval metrics from embeddings: `generated[i]` and `ground_truth[i]` are dance
/// embeddings of clip i, `music[i]` its music's embedding (all the same length ≥ 2).
pub fn retrieval_scores(
    generated: &FeatureSet,
    music: &FeatureSet,
    ground_truth: &FeatureSet,
    kind: Similarity,
) -> Result<RetrievalScores, MetricsError> {
    check_paired("generated dance vs music embeddings", generated, music)?;
    check_paired(
        "generated vs ground-truth embeddings",
        generated,
        ground_truth,
    )?;
    let sim = similarity_matrix(generated, music, kind)?;
    let ranks = ranks_from_similarity(&sim, generated.len())?;
    Ok(RetrievalScores {
        r_at_5: recall_at_k(&ranks, 5)?,
        r_at_10: recall_at_k(&ranks, 10)?,
        median_rank: median_rank(&ranks)?,
        mean_rank: mean_rank(&ranks)?,
        mm_dist: mm_dist(generated, music)?,
        fid: fid(generated, ground_truth)?,
        m_dist: m_dist(generated, ground_truth)?,
        div: diversity(generated)?,
    })
}
