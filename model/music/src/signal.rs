//! Small 1-D signal helpers shared by the beat-alignment score (`evaluation`) and the
//! kinematic beat finder (`corpus::accompany`): SciPy-style Gaussian smoothing and strict
//! local minima. They live here, the lowest crate both depend on, so the two compute
//! motion beats the same way.

/// Gaussian smoothing as SciPy's `gaussian_filter1d(x, sigma)`: kernel radius
/// `int(4σ + 0.5)`, normalised weights, 'reflect' boundary (d c b a | a b c d | d c b a).
pub fn gaussian_smooth(x: &[f64], sigma: f64) -> Vec<f64> {
    let n = x.len();
    if n == 0 || sigma.is_nan() || sigma <= 0.0 {
        return x.to_vec();
    }
    let radius = (4.0 * sigma + 0.5) as isize;
    let weights: Vec<f64> = (-radius..=radius)
        .map(|k| (-0.5 * (k as f64 / sigma).powi(2)).exp())
        .collect();
    let total: f64 = weights.iter().sum();
    let period = 2 * n as isize;
    let reflect = |i: isize| {
        let m = i.rem_euclid(period);
        (if m < n as isize { m } else { period - 1 - m }) as usize
    };
    (0..n as isize)
        .map(|i| {
            weights
                .iter()
                .zip(-radius..=radius)
                .map(|(w, k)| w * x[reflect(i + k)])
                .sum::<f64>()
                / total
        })
        .collect()
}

/// Indices of strict interior local minima (`x[i] < x[i−1]` and `x[i] < x[i+1]`).
pub fn local_minima(x: &[f64]) -> Vec<usize> {
    (1..x.len().saturating_sub(1))
        .filter(|&i| x[i] < x[i - 1] && x[i] < x[i + 1])
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn gaussian_smooth_preserves_constants_and_mass() {
        let c = gaussian_smooth(&[2.0; 7], 5.0);
        assert!(c.iter().all(|v| (v - 2.0).abs() < 1e-12));
        // An impulse in a long signal spreads with weights summing to 1.
        let mut x = vec![0.0; 101];
        x[50] = 1.0;
        let y = gaussian_smooth(&x, 5.0);
        assert!((y.iter().sum::<f64>() - 1.0).abs() < 1e-12);
        assert!((y[50] - 1.0 / (5.0 * (2.0 * std::f64::consts::PI).sqrt())).abs() < 1e-3);
    }

    #[test]
    fn endpoints_are_never_minima() {
        assert_eq!(local_minima(&[0.0, 1.0, 0.5, 1.0, 0.0]), vec![2]);
        assert!(local_minima(&[1.0, 1.0, 1.0]).is_empty());
    }
}
