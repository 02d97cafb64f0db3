//! Sensitivity of a metric to the tolerances: Spearman rank correlation and
//! standardised regression coefficients.

use nalgebra::{DMatrix, DVector};
use serde::{Deserialize, Serialize};

/// Ranks 1..=n with ties given their average rank.
fn average_ranks(values: &[f64]) -> Vec<f64> {
    let mut order: Vec<usize> = (0..values.len()).collect();
    order.sort_by(|&a, &b| values[a].total_cmp(&values[b]));
    let mut ranks = vec![0.0; values.len()];
    let mut i = 0;
    while i < order.len() {
        let mut j = i;
        while j + 1 < order.len() && values[order[j + 1]] == values[order[i]] {
            j += 1;
        }
        // Positions i..=j (0-based) share the mean of ranks i+1..=j+1.
        let rank = 0.5 * ((i + 1) + (j + 1)) as f64;
        for &idx in &order[i..=j] {
            ranks[idx] = rank;
        }
        i = j + 1;
    }
    ranks
}

/// Pearson correlation; `None` if either input has zero variance.
fn pearson(x: &[f64], y: &[f64]) -> Option<f64> {
    let n = x.len() as f64;
    let mx = x.iter().sum::<f64>() / n;
    let my = y.iter().sum::<f64>() / n;
    let (mut sxy, mut sxx, mut syy) = (0.0, 0.0, 0.0);
    for (a, b) in x.iter().zip(y) {
        let (da, db) = (a - mx, b - my);
        sxy += da * db;
        sxx += da * da;
        syy += db * db;
    }
    if sxx <= 0.0 || syy <= 0.0 {
        return None;
    }
    Some((sxy / (sxx * syy).sqrt()).clamp(-1.0, 1.0))
}

/// Spearman rank correlation ρ (Spearman 1904): the Pearson correlation of the
/// ranks, ties receiving their average rank, so it is exact with ties.
///
/// Pairs in which either value is not finite are dropped. Returns `None` if the
/// lengths differ, fewer than 3 pairs remain, or either input is constant.
pub fn spearman(x: &[f64], y: &[f64]) -> Option<f64> {
    if x.len() != y.len() {
        return None;
    }
    let (xs, ys): (Vec<f64>, Vec<f64>) = x
        .iter()
        .zip(y)
        .filter(|(a, b)| a.is_finite() && b.is_finite())
        .map(|(a, b)| (*a, *b))
        .unzip();
    if xs.len() < 3 {
        return None;
    }
    pearson(&average_ranks(&xs), &average_ranks(&ys))
}

/// Result of a standardised linear regression.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Regression {
    /// One standardised regression coefficient per input column, in input order;
    /// `None` for a column that is constant (left out of the fit).
    pub src: Vec<Option<f64>>,
    /// Coefficient of determination of the linear fit, in [0, 1].
    pub r_squared: f64,
    /// Number of rows used (rows with a non-finite value are dropped).
    pub n: usize,
}

/// Mean and sample standard deviation.
fn mean_sd(v: &[f64]) -> (f64, f64) {
    let n = v.len() as f64;
    let mean = v.iter().sum::<f64>() / n;
    let ss: f64 = v.iter().map(|x| (x - mean) * (x - mean)).sum();
    (mean, (ss / (n - 1.0)).sqrt())
}

/// Standardised regression coefficients (SRC; Saltelli et al. 2008, *Global
/// Sensitivity Analysis: The Primer*, §1.2.5): least-squares regression of the
/// standardised `y` on the standardised input columns, solved by SVD (nalgebra),
/// so SRCᵢ = bᵢ·sd(xᵢ)/sd(y) for the raw slope bᵢ. For a nearly linear model
/// (R² near 1) with independent inputs SRCᵢ² is the share of var(y) due to xᵢ.
///
/// Each inner `Vec` of `columns` is one input column with the same length as `y`.
/// Rows in which any value is non-finite are dropped first. Constant columns get
/// `None` and are left out of the fit; collinear columns get the minimum-norm
/// solution. Returns `None` when the lengths disagree, `y` is constant,
/// n ≤ (number of used columns) + 1, or the SVD fails to converge.
pub fn standardised_regression(columns: &[Vec<f64>], y: &[f64]) -> Option<Regression> {
    if columns.iter().any(|c| c.len() != y.len()) {
        return None;
    }
    let rows: Vec<usize> = (0..y.len())
        .filter(|&i| y[i].is_finite() && columns.iter().all(|c| c[i].is_finite()))
        .collect();
    let n = rows.len();
    if n < 2 {
        return None;
    }
    let ys: Vec<f64> = rows.iter().map(|&i| y[i]).collect();
    let (my, sy) = mean_sd(&ys);
    if !(sy.is_finite() && sy > 0.0) {
        return None;
    }
    // Standardise the non-constant columns.
    let mut used: Vec<(usize, Vec<f64>)> = Vec::new();
    for (j, col) in columns.iter().enumerate() {
        let xs: Vec<f64> = rows.iter().map(|&i| col[i]).collect();
        let (m, s) = mean_sd(&xs);
        if s > 0.0 && s.is_finite() {
            used.push((j, xs.iter().map(|v| (v - m) / s).collect()));
        }
    }
    if n <= used.len() + 1 {
        return None;
    }
    let zy = DVector::from_iterator(n, ys.iter().map(|v| (v - my) / sy));
    let mut src = vec![None; columns.len()];
    if used.is_empty() {
        return Some(Regression {
            src,
            r_squared: 0.0,
            n,
        });
    }
    let design = DMatrix::from_fn(n, used.len(), |i, j| used[j].1[i]);
    let svd = nalgebra::SVD::try_new(design.clone(), true, true, f64::EPSILON, 10_000)?;
    let tol = f64::EPSILON * n as f64 * svd.singular_values.max();
    let beta = svd.solve(&zy, tol).ok()?;
    let resid = &zy - &design * &beta;
    let ss_tot = zy.norm_squared(); // = n − 1
    let r_squared = (1.0 - resid.norm_squared() / ss_tot).clamp(0.0, 1.0);
    for (k, (j, _)) in used.iter().enumerate() {
        src[*j] = Some(beta[k]);
    }
    Some(Regression { src, r_squared, n })
}

/// Contribution percentages 100·SRCᵢ² / Σ SRC² (the variance decomposition of a
/// linear model with independent inputs); `None` entries count as 0. All zeros if
/// the sum is 0 or not finite.
pub fn contributions(src: &[Option<f64>]) -> Vec<f64> {
    let sq: Vec<f64> = src
        .iter()
        .map(|s| s.filter(|v| v.is_finite()).map_or(0.0, |v| v * v))
        .collect();
    let total: f64 = sq.iter().sum();
    if !(total.is_finite() && total > 0.0) {
        return vec![0.0; src.len()];
    }
    sq.iter().map(|s| 100.0 * s / total).collect()
}

/// A logistic regression of a 0/1 event on standardised inputs.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Logistic {
    /// Intercept of the linear predictor (log-odds at the inputs' means).
    pub intercept: f64,
    /// One coefficient per input column (log-odds per standard deviation of the input);
    /// `None` for a constant column (left out).
    pub coefficients: Vec<Option<f64>>,
    /// Means of the input columns (to standardise a changed input).
    pub means: Vec<f64>,
    /// Standard deviations of the input columns.
    pub sds: Vec<f64>,
    /// McFadden's pseudo-R²: 1 − deviance / null deviance, in [0, 1].
    pub pseudo_r_squared: f64,
    /// Rows used.
    pub n: usize,
}

/// The ridge weight of [`logistic_regression`]: with completely separated data (an event
/// that every variant beyond some clearance has) the maximum-likelihood coefficients are
/// infinite; a penalty of 1 on the standardised coefficients (a N(0, 1) prior on each
/// log-odds slope per sd, negligible beside the likelihood of a few hundred rows when
/// the data are not separated) keeps them finite and the fitted probabilities steep.
pub const LOGISTIC_RIDGE: f64 = 1.0;

/// The logistic function 1 / (1 + e⁻ˣ).
pub fn logistic(x: f64) -> f64 {
    1.0 / (1.0 + (-x).exp())
}

/// Logistic regression of the 0/1 `y` (values > 0.5 count as events) on the
/// standardised `columns`, fitted by Newton's method (iteratively reweighted least
/// squares; McCullagh & Nelder 1989, §4.4) with the ridge penalty [`LOGISTIC_RIDGE`] on
/// the slopes. Rows with a non-finite value are dropped. Returns `None` when the lengths
/// disagree, fewer than 3 rows are left, `y` is constant (no event or only events), or
/// the iteration does not converge in 100 steps.
pub fn logistic_regression(columns: &[Vec<f64>], y: &[f64]) -> Option<Logistic> {
    if columns.iter().any(|c| c.len() != y.len()) {
        return None;
    }
    let rows: Vec<usize> = (0..y.len())
        .filter(|&i| y[i].is_finite() && columns.iter().all(|c| c[i].is_finite()))
        .collect();
    let n = rows.len();
    if n < 3 {
        return None;
    }
    let ys: Vec<f64> = rows
        .iter()
        .map(|&i| if y[i] > 0.5 { 1.0 } else { 0.0 })
        .collect();
    let events: f64 = ys.iter().sum();
    if events == 0.0 || events == n as f64 {
        return None;
    }
    let mut means = Vec::with_capacity(columns.len());
    let mut sds = Vec::with_capacity(columns.len());
    let mut used: Vec<(usize, Vec<f64>)> = Vec::new();
    for (j, col) in columns.iter().enumerate() {
        let xs: Vec<f64> = rows.iter().map(|&i| col[i]).collect();
        let (m, s) = mean_sd(&xs);
        means.push(m);
        sds.push(s);
        if s > 0.0 && s.is_finite() {
            used.push((j, xs.iter().map(|v| (v - m) / s).collect()));
        }
    }
    let d = used.len() + 1;
    let x = DMatrix::from_fn(n, d, |i, j| if j == 0 { 1.0 } else { used[j - 1].1[i] });
    let yv = DVector::from_vec(ys.clone());
    let mut beta = DVector::zeros(d);
    let p0 = events / n as f64;
    beta[0] = (p0 / (1.0 - p0)).ln();
    let mut penalty = DMatrix::identity(d, d) * LOGISTIC_RIDGE;
    penalty[(0, 0)] = 0.0;
    let mut converged = false;
    for _ in 0..100 {
        let eta = &x * &beta;
        let p = eta.map(logistic);
        let w = p.map(|q| (q * (1.0 - q)).max(1e-12));
        let grad = x.transpose() * (&yv - &p) - &penalty * &beta;
        let mut h = penalty.clone();
        for i in 0..n {
            let row = x.row(i);
            h += row.transpose() * row * w[i];
        }
        let step = h.lu().solve(&grad)?;
        beta += &step;
        if step.amax() < 1e-9 {
            converged = true;
            break;
        }
    }
    if !converged || beta.iter().any(|b| !b.is_finite()) {
        return None;
    }
    let eta = &x * &beta;
    let ll = |p: &dyn Fn(usize) -> f64| -> f64 {
        (0..n)
            .map(|i| {
                let q = p(i).clamp(1e-300, 1.0 - 1e-16);
                ys[i] * q.ln() + (1.0 - ys[i]) * (1.0 - q).ln()
            })
            .sum()
    };
    let ll_model = ll(&|i| logistic(eta[i]));
    let ll_null = ll(&|_| p0);
    let pseudo_r_squared = if ll_null < 0.0 {
        (1.0 - ll_model / ll_null).clamp(0.0, 1.0)
    } else {
        0.0
    };
    let mut coefficients = vec![None; columns.len()];
    for (k, (j, _)) in used.iter().enumerate() {
        coefficients[*j] = Some(beta[k + 1]);
    }
    Some(Logistic {
        intercept: beta[0],
        coefficients,
        means,
        sds,
        pseudo_r_squared,
        n,
    })
}

impl Logistic {
    /// The fitted probability of the event at the inputs `x` (one value per column).
    pub fn probability(&self, x: &[f64]) -> f64 {
        let eta = self.intercept
            + self
                .coefficients
                .iter()
                .zip(x)
                .zip(self.means.iter().zip(&self.sds))
                .filter_map(|((b, xi), (m, s))| b.map(|b| b * (xi - m) / s))
                .sum::<f64>();
        logistic(eta)
    }
}
