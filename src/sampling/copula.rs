//! Correlated normal scores: the Gaussian copula of a `[[correlation]]` group.
//!
//! Contract: a group's uniforms `u` (independent, from the plan) become correlated
//! uniforms `u' = Φ(L·Φ⁻¹(u))`, `L` the lower Cholesky factor of the group's correlation
//! matrix, so the parameters' normal scores `Φ⁻¹(u')` have exactly that correlation and
//! each parameter keeps its own marginal distribution (its inverse CDF is applied to
//! `u'` afterwards). Rank correlations follow: for a normal-score correlation ρ,
//! Spearman's ρ_s = (6/π)·asin(ρ/2) (Pearson 1907; e.g. Kruskal 1958, eq. 5.8).

use nalgebra::DMatrix;
use statrs::distribution::{Continuous, ContinuousCDF, Normal};

/// The lower Cholesky factor of a group's matrix: the study's correlation type owns it
/// (it checks every matrix with it), the copula multiplies by it.
pub use crate::study::design::cholesky;

/// The standard normal distribution.
pub fn standard_normal() -> Normal {
    // Mean 0, sd 1 is always a valid normal: the constructor cannot fail here.
    Normal::new(0.0, 1.0).unwrap_or_else(|_| unreachable!("N(0,1) is valid"))
}

/// Normal score of a uniform: Φ⁻¹(u), u ∈ (0, 1).
pub fn normal_score(u: f64) -> f64 {
    standard_normal().inverse_cdf(u.clamp(1e-300, 1.0 - 1e-16))
}

/// The uniform of a normal score, Φ(z), kept inside (0, 1).
pub fn uniform_of_score(z: f64) -> f64 {
    standard_normal().cdf(z).clamp(1e-300, 1.0 - 1e-16)
}

/// ln φ(z) of the standard normal.
pub fn ln_pdf(z: f64) -> f64 {
    standard_normal().ln_pdf(z)
}

/// `z' = L·z` for one group (`z` and the result in the group's parameter order).
pub fn correlate(l: &[Vec<f64>], z: &[f64]) -> Vec<f64> {
    l.iter()
        .map(|row| row.iter().zip(z).map(|(a, b)| a * b).sum())
        .collect()
}

/// The mean `μ = R_{·S} R_SS⁻¹ δ` of all of a group's scores given the scores of its
/// members `s` (positions) equal `delta`: the conditional expectation under the
/// correlation `r`. `μ_S = δ`; a singular `R_SS` (never, for a positive-definite `r`)
/// gives zeros.
pub fn conditional_shift(r: &[Vec<f64>], s: &[usize], delta: &[f64]) -> Vec<f64> {
    let n = r.len();
    let rss = DMatrix::from_fn(s.len(), s.len(), |a, b| r[s[a]][s[b]]);
    let Some(inv) = rss.try_inverse() else {
        return vec![0.0; n];
    };
    let w = inv * nalgebra::DVector::from_column_slice(delta);
    (0..n)
        .map(|i| s.iter().zip(w.iter()).map(|(&k, wk)| r[i][k] * wk).sum())
        .collect()
}

/// Solves `L·y = b` for lower-triangular `L` (forward substitution).
pub fn solve_lower(l: &[Vec<f64>], b: &[f64]) -> Vec<f64> {
    let mut y = Vec::with_capacity(b.len());
    for (i, row) in l.iter().enumerate() {
        let s: f64 = row[..i].iter().zip(&y).map(|(a, x)| a * x).sum();
        y.push((b[i] - s) / row[i]);
    }
    y
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn cholesky_reproduces_the_matrix_and_rejects_indefinite_ones() {
        let m = vec![
            vec![1.0, 0.8, 0.3],
            vec![0.8, 1.0, 0.5],
            vec![0.3, 0.5, 1.0],
        ];
        let l = cholesky(&m).expect("positive definite");
        for i in 0..3 {
            for j in 0..3 {
                let llt: f64 = (0..3).map(|k| l[i][k] * l[j][k]).sum();
                // Round-off of a 3×3 factorisation: a few ulps of 1.
                assert!((llt - m[i][j]).abs() < 1e-14, "({i},{j}): {llt}");
            }
        }
        // ρ12 = ρ13 = 0.9 forces ρ23 ≥ 0.62; −0.5 is impossible.
        let bad = vec![
            vec![1.0, 0.9, 0.9],
            vec![0.9, 1.0, -0.5],
            vec![0.9, -0.5, 1.0],
        ];
        assert!(cholesky(&bad).is_none());
        let b = [0.3, -1.2, 2.0];
        let y = solve_lower(&l, &b);
        let back = correlate(&l, &y);
        for i in 0..3 {
            assert!((back[i] - b[i]).abs() < 1e-14, "{back:?}");
        }
        // Given score 2 of the middle one: the others move by their correlations with it.
        let mu = conditional_shift(&m, &[1], &[2.0]);
        for (got, want) in mu.iter().zip([1.6, 2.0, 1.0]) {
            assert!((got - want).abs() < 1e-14, "{mu:?}");
        }
        assert!(cholesky(&[vec![1.0, 1.0], vec![1.0, 1.0]]).is_none());
    }
}
