//! A set of equal-length feature vectors (one per clip), stored row-major in f64.

use crate::metrics::error::MetricsError;

/// `len()` feature vectors of dimension `dim()`, row-major. Construction checks that the
/// data is a whole number of rows and finite, so every metric can trust it.
#[derive(Debug, Clone, PartialEq)]
pub struct FeatureSet {
    dim: usize,
    data: Vec<f64>,
}

impl FeatureSet {
    /// Wrap row-major data of `dim` columns. Errors on `dim == 0`, a ragged length, or a
    /// non-finite value (named by row and column).
    pub fn new(dim: usize, data: Vec<f64>) -> Result<FeatureSet, MetricsError> {
        Self::named("feature set", dim, data)
    }

    /// As [`FeatureSet::new`], naming the input `what` in errors.
    pub fn named(
        what: &'static str,
        dim: usize,
        data: Vec<f64>,
    ) -> Result<FeatureSet, MetricsError> {
        if dim == 0 {
            return Err(MetricsError::DimensionMismatch {
                what,
                expected: 1,
                got: 0,
            });
        }
        if data.len() % dim != 0 {
            return Err(MetricsError::DimensionMismatch {
                what,
                expected: dim,
                got: data.len() % dim,
            });
        }
        if let Some(i) = data.iter().position(|x| !x.is_finite()) {
            return Err(MetricsError::NonFinite {
                what,
                row: i / dim,
                column: i % dim,
            });
        }
        Ok(FeatureSet { dim, data })
    }

    /// Build from rows, which must all have the same length.
    pub fn from_rows<R: AsRef<[f64]>>(
        what: &'static str,
        rows: &[R],
    ) -> Result<FeatureSet, MetricsError> {
        let first = rows.first().ok_or(MetricsError::Empty { what })?;
        let dim = first.as_ref().len();
        let mut data = Vec::with_capacity(dim * rows.len());
        for r in rows {
            let r = r.as_ref();
            if r.len() != dim {
                return Err(MetricsError::DimensionMismatch {
                    what,
                    expected: dim,
                    got: r.len(),
                });
            }
            data.extend_from_slice(r);
        }
        Self::named(what, dim, data)
    }

    /// Build from f32 rows (e.g. embeddings from a network).
    pub fn from_f32_rows<R: AsRef<[f32]>>(
        what: &'static str,
        rows: &[R],
    ) -> Result<FeatureSet, MetricsError> {
        let rows: Vec<Vec<f64>> = rows
            .iter()
            .map(|r| r.as_ref().iter().map(|&x| f64::from(x)).collect())
            .collect();
        Self::from_rows(what, &rows)
    }

    /// Number of vectors.
    pub fn len(&self) -> usize {
        self.data.len() / self.dim
    }

    /// True when the set holds no vector.
    pub fn is_empty(&self) -> bool {
        self.data.is_empty()
    }

    /// Dimension of each vector.
    pub fn dim(&self) -> usize {
        self.dim
    }

    /// Vector `i` (panics if `i >= len()`, like slice indexing).
    pub fn row(&self, i: usize) -> &[f64] {
        &self.data[i * self.dim..(i + 1) * self.dim]
    }

    /// Iterate over the vectors.
    pub fn rows(&self) -> impl Iterator<Item = &[f64]> {
        self.data.chunks_exact(self.dim)
    }

    /// The row-major data.
    pub fn data(&self) -> &[f64] {
        &self.data
    }

    /// A copy with `f` applied to every element; errors if `f` makes a value
    /// non-finite (the set's invariant).
    pub fn map(&self, f: impl Fn(f64) -> f64) -> Result<FeatureSet, MetricsError> {
        Self::named(
            "mapped feature set",
            self.dim,
            self.data.iter().map(|&x| f(x)).collect(),
        )
    }

    /// Per-column mean and population standard deviation (ddof = 0, as NumPy's
    /// `std`). Errors on an empty set.
    pub fn column_mean_std(
        &self,
        what: &'static str,
    ) -> Result<(Vec<f64>, Vec<f64>), MetricsError> {
        let n = self.len();
        if n == 0 {
            return Err(MetricsError::Empty { what });
        }
        let mut mean = vec![0.0; self.dim];
        for r in self.rows() {
            for (m, x) in mean.iter_mut().zip(r) {
                *m += x;
            }
        }
        mean.iter_mut().for_each(|m| *m /= n as f64);
        let mut var = vec![0.0; self.dim];
        for r in self.rows() {
            for ((v, x), m) in var.iter_mut().zip(r).zip(&mean) {
                *v += (x - m) * (x - m);
            }
        }
        let std = var.iter().map(|v| (v / n as f64).sqrt()).collect();
        Ok((mean, std))
    }

    /// `(x - mean) / (std + eps)` per column, with `mean`/`std` from elsewhere (the ground
    /// truth, for Bailando's normalisation).
    pub fn standardized(
        &self,
        mean: &[f64],
        std: &[f64],
        eps: f64,
    ) -> Result<FeatureSet, MetricsError> {
        if mean.len() != self.dim || std.len() != self.dim {
            return Err(MetricsError::DimensionMismatch {
                what: "normalisation statistics",
                expected: self.dim,
                got: mean.len().min(std.len()),
            });
        }
        let mut data = self.data.clone();
        for r in data.chunks_exact_mut(self.dim) {
            for ((x, m), s) in r.iter_mut().zip(mean).zip(std) {
                *x = (*x - m) / (s + eps);
            }
        }
        Ok(FeatureSet {
            dim: self.dim,
            data,
        })
    }
}
