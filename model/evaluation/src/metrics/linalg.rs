//! The linear algebra FID needs: mean and covariance of a feature set, the square root of
//! a symmetric positive semi-definite matrix, and tr(sqrtm(Σ1·Σ2)).
//!
//! Built on `nalgebra`'s `SymmetricEigen` (Householder tridiagonalisation + implicit
//! symmetric QR): a well-kept, widely used crate whose symmetric solver is exact enough
//! for the 72×72 / 32×32 feature covariances and fast for the 512×512 embedding
//! covariances (a hand-written cyclic Jacobi would be ~10× slower at 512).
//!
//! **FID's matrix square root.** FID needs tr(sqrtm(Σ1 Σ2)), and Σ1 Σ2 is not symmetric,
//! so a symmetric eigen-solver cannot take its square root directly (SciPy's `sqrtm`,
//! which Bailando uses, runs a complex Schur decomposition and then drops the imaginary
//! rounding noise). We use the identity
//!
//! tr(sqrtm(Σ1 Σ2)) = tr(sqrtm(S Σ2 S)),  S = Σ1^{1/2},
//!
//! which holds because Σ1 Σ2 = S (S Σ2 S) S^{-1} is similar to the symmetric PSD matrix
//! S Σ2 S (for singular Σ1 the two products S·(SΣ2) and (SΣ2)·S still share their
//! non-zero eigenvalues). So the trace is Σ sqrt(λ_i) over the eigenvalues of S Σ2 S, and
//! both steps are symmetric eigen-decompositions. Eigenvalues that rounding pushes
//! slightly below zero are clamped to zero (a PSD matrix has none).

use nalgebra::{DMatrix, DVector, SymmetricEigen};

use crate::metrics::error::MetricsError;
use crate::metrics::feature_set::FeatureSet;

/// Mean vector and unbiased covariance (divided by n − 1, as NumPy's `np.cov`) of the
/// rows of `set`. Needs at least two rows.
pub fn mean_and_covariance(
    what: &'static str,
    set: &FeatureSet,
) -> Result<(DVector<f64>, DMatrix<f64>), MetricsError> {
    let n = set.len();
    if n < 2 {
        return Err(MetricsError::TooFew {
            what,
            needed: 2,
            got: n,
        });
    }
    let d = set.dim();
    let x = DMatrix::from_row_slice(n, d, set.data());
    let mean = DVector::from_iterator(d, x.column_iter().map(|c| c.sum() / n as f64));
    let mut centred = x;
    for (mut col, m) in centred.column_iter_mut().zip(mean.iter()) {
        col.add_scalar_mut(-m);
    }
    let cov = (centred.transpose() * &centred) / (n as f64 - 1.0);
    Ok((mean, cov))
}

/// Eigenvalues and eigenvectors (columns) of the symmetric part of `m`.
pub fn symmetric_eigen(
    what: &'static str,
    m: &DMatrix<f64>,
) -> Result<(DVector<f64>, DMatrix<f64>), MetricsError> {
    if !m.is_square() {
        return Err(MetricsError::DimensionMismatch {
            what,
            expected: m.nrows(),
            got: m.ncols(),
        });
    }
    if m.iter().any(|x| !x.is_finite()) {
        return Err(MetricsError::NoConvergence { what });
    }
    let sym = (m + m.transpose()) * 0.5;
    let max_iter = 1000 * m.nrows().max(1);
    let eig = SymmetricEigen::try_new(sym, f64::EPSILON, max_iter)
        .ok_or(MetricsError::NoConvergence { what })?;
    Ok((eig.eigenvalues, eig.eigenvectors))
}

/// The symmetric PSD square root V·diag(sqrt(max(λ, 0)))·Vᵀ of a symmetric positive
/// semi-definite matrix (its symmetric part is used; negative rounding eigenvalues are
/// clamped to 0).
pub fn sqrtm_psd(what: &'static str, m: &DMatrix<f64>) -> Result<DMatrix<f64>, MetricsError> {
    let (vals, vecs) = symmetric_eigen(what, m)?;
    let root = DVector::from_iterator(vals.len(), vals.iter().map(|&l| l.max(0.0).sqrt()));
    let scaled = &vecs * DMatrix::from_diagonal(&root);
    Ok(scaled * vecs.transpose())
}

/// tr(sqrtm(Σ1·Σ2)) for symmetric PSD Σ1, Σ2, computed as tr(sqrtm(S Σ2 S)) with
/// S = Σ1^{1/2} (see the module doc for why this is equal).
pub fn trace_sqrt_product(s1: &DMatrix<f64>, s2: &DMatrix<f64>) -> Result<f64, MetricsError> {
    if s1.shape() != s2.shape() {
        return Err(MetricsError::DimensionMismatch {
            what: "covariance matrices",
            expected: s1.nrows(),
            got: s2.nrows(),
        });
    }
    let root1 = sqrtm_psd("first covariance", s1)?;
    let inner = &root1 * s2 * &root1;
    let (vals, _) = symmetric_eigen("sqrt(Σ1)·Σ2·sqrt(Σ1)", &inner)?;
    Ok(vals.iter().map(|&l| l.max(0.0).sqrt()).sum())
}

/// Trace of a square matrix.
pub fn trace(m: &DMatrix<f64>) -> f64 {
    m.diagonal().sum()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn sqrtm_of_hand_computed_2x2() {
        // [[5,4],[4,5]] has eigenvalues 9 and 1 with eigenvectors (1,1)/√2, (1,-1)/√2,
        // so its root is (3·P1 + 1·P2) = [[2,1],[1,2]]; check: [[2,1],[1,2]]² = [[5,4],[4,5]].
        let m = DMatrix::from_row_slice(2, 2, &[5.0, 4.0, 4.0, 5.0]);
        let r = sqrtm_psd("m", &m).unwrap();
        let want = [2.0, 1.0, 1.0, 2.0];
        for (got, want) in r.iter().zip(want) {
            assert!((got - want).abs() < 1e-12, "{r}");
        }
    }

    #[test]
    fn trace_sqrt_product_matches_non_commuting_hand_case() {
        // Σ1 = diag(4, 1), Σ2 = [[2,1],[1,2]]: Σ1·Σ2 = [[8,4],[1,2]] with trace 10 and
        // determinant 12. For a 2×2 matrix with positive eigenvalues,
        // tr sqrt(A) = sqrt(tr A + 2 sqrt(det A)) = sqrt(10 + 4√3).
        let s1 = DMatrix::from_row_slice(2, 2, &[4.0, 0.0, 0.0, 1.0]);
        let s2 = DMatrix::from_row_slice(2, 2, &[2.0, 1.0, 1.0, 2.0]);
        let got = trace_sqrt_product(&s1, &s2).unwrap();
        let want = (10.0 + 4.0 * 3f64.sqrt()).sqrt();
        assert!((got - want).abs() < 1e-12, "{got} vs {want}");
        // And symmetric in its arguments (same eigenvalues of Σ1Σ2 and Σ2Σ1).
        let back = trace_sqrt_product(&s2, &s1).unwrap();
        assert!((back - want).abs() < 1e-12);
    }

    #[test]
    fn covariance_is_unbiased() {
        // Rows (0,0), (2,0): mean (1,0), var_x = ((1)^2 + (1)^2) / (2-1) = 2.
        let set = FeatureSet::new(2, vec![0.0, 0.0, 2.0, 0.0]).unwrap();
        let (mu, cov) = mean_and_covariance("s", &set).unwrap();
        assert_eq!(mu.as_slice(), &[1.0, 0.0]);
        assert_eq!(cov[(0, 0)], 2.0);
        assert_eq!(cov[(1, 1)], 0.0);
    }

    #[test]
    fn nan_matrix_is_an_error_not_a_panic() {
        let m = DMatrix::from_row_slice(2, 2, &[f64::NAN, 0.0, 0.0, 1.0]);
        assert!(matches!(
            sqrtm_psd("m", &m),
            Err(MetricsError::NoConvergence { .. })
        ));
    }
}
