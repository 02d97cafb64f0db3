//! Variance-based sensitivity: first-order and total Sobol indices from a pick-freeze
//! design, with bootstrap confidence intervals.
//!
//! Contract: [`sobol_indices`] takes the model's outputs on the rows of two independent
//! sample matrices A and B (N rows each, one column per input) and on the d matrices
//! `A_B^(i)` (A with column i taken from B), and returns per input
//! - the first-order index `S_i = V_i / V`, with Saltelli et al. (2010, "Variance based
//!   sensitivity analysis of model output", Comput. Phys. Commun. 181, table 2 (b))
//!   `V_i = (1/N) Σ_j (f(B)_j − f̄) (f(A_B^(i))_j − f(A)_j)`, the outputs centred by the
//!   mean f̄ of A and B: the centring leaves the expectation unchanged but not the
//!   variance — a metric whose mean is large against its spread (a spring force of
//!   440 ± 5 N) would otherwise bury `V_i` in noise of order f̄·sd/√N;
//! - the total index `S_Ti = V_Ti / V`, with Jansen's (1999) estimator, Saltelli 2010
//!   table 2 (f): `V_Ti = (1/2N) Σ_j (f(A)_j − f(A_B^(i))_j)²`;
//! - `V` the variance of all 2N outputs of A and B;
//! - percentile-bootstrap intervals at `confidence`, resampling the N rows (a row and its
//!   d + 2 outputs stay together), with a fixed seed so the intervals are reproducible,
//!   and the bootstrap standard error.
//!
//! Rows with any non-finite output (a diverged variant) are left out. `None` when the
//! shapes disagree, fewer than 2 rows are left, or the output does not vary.

use rand_chacha::rand_core::{RngCore, SeedableRng};
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};

/// One input's indices.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct SobolIndex {
    /// First-order index S_i (Saltelli 2010).
    #[serde(with = "crate::stats::nan_as_null")]
    pub first_order: f64,
    /// Its bootstrap interval at the confidence asked for.
    #[serde(with = "crate::stats::nan_as_null::pair")]
    pub first_order_interval: (f64, f64),
    /// Bootstrap standard error of S_i.
    #[serde(with = "crate::stats::nan_as_null")]
    pub first_order_se: f64,
    /// Total index S_Ti (Jansen).
    #[serde(with = "crate::stats::nan_as_null")]
    pub total: f64,
    /// Its bootstrap interval.
    #[serde(with = "crate::stats::nan_as_null::pair")]
    pub total_interval: (f64, f64),
    /// Bootstrap standard error of S_Ti.
    #[serde(with = "crate::stats::nan_as_null")]
    pub total_se: f64,
}

/// The indices of every input at one output (see the module contract).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct SobolIndices {
    /// Rows used (base samples with every output finite).
    pub rows: usize,
    /// Variance of the output over A and B.
    #[serde(with = "crate::stats::nan_as_null")]
    pub variance: f64,
    /// Confidence of the intervals.
    #[serde(with = "crate::stats::nan_as_null")]
    pub confidence: f64,
    /// Per input, in column order.
    pub inputs: Vec<SobolIndex>,
}

/// Bootstrap resamples used for the intervals (1000: the percentile limits of a 95 %
/// interval then rest on 25 resamples each side).
pub const BOOTSTRAP_RESAMPLES: usize = 1000;

/// Point estimates (S_i, S_Ti per input) on the rows `rows` of the outputs.
fn estimate(
    f_a: &[f64],
    f_b: &[f64],
    f_ab: &[Vec<f64>],
    rows: &[usize],
) -> Option<(Vec<f64>, Vec<f64>)> {
    let n = rows.len() as f64;
    let mean = rows.iter().map(|&j| f_a[j] + f_b[j]).sum::<f64>() / (2.0 * n);
    let var = rows
        .iter()
        .map(|&j| (f_a[j] - mean).powi(2) + (f_b[j] - mean).powi(2))
        .sum::<f64>()
        / (2.0 * n - 1.0);
    if !var.is_finite() || var <= 0.0 {
        return None;
    }
    let mut first = Vec::with_capacity(f_ab.len());
    let mut total = Vec::with_capacity(f_ab.len());
    for ab in f_ab {
        let vi = rows
            .iter()
            .map(|&j| (f_b[j] - mean) * (ab[j] - f_a[j]))
            .sum::<f64>()
            / n;
        let vti = rows.iter().map(|&j| (f_a[j] - ab[j]).powi(2)).sum::<f64>() / (2.0 * n);
        first.push(vi / var);
        total.push(vti / var);
    }
    Some((first, total))
}

/// Sobol indices with bootstrap intervals (see the module contract). `f_ab[i]` holds the
/// outputs on `A_B^(i)`; `seed` seeds the bootstrap.
pub fn sobol_indices(
    f_a: &[f64],
    f_b: &[f64],
    f_ab: &[Vec<f64>],
    confidence: f64,
    seed: u64,
) -> Option<SobolIndices> {
    let n = f_a.len();
    if f_b.len() != n
        || f_ab.iter().any(|v| v.len() != n)
        || !(confidence > 0.0 && confidence < 1.0)
    {
        return None;
    }
    let rows: Vec<usize> = (0..n)
        .filter(|&j| {
            f_a[j].is_finite() && f_b[j].is_finite() && f_ab.iter().all(|v| v[j].is_finite())
        })
        .collect();
    if rows.len() < 2 {
        return None;
    }
    let mean = rows.iter().map(|&j| f_a[j] + f_b[j]).sum::<f64>() / (2 * rows.len()) as f64;
    let variance = rows
        .iter()
        .map(|&j| (f_a[j] - mean).powi(2) + (f_b[j] - mean).powi(2))
        .sum::<f64>()
        / (2 * rows.len() - 1) as f64;
    let (first, total) = estimate(f_a, f_b, f_ab, &rows)?;
    let d = f_ab.len();
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let mut boot_first: Vec<Vec<f64>> = vec![Vec::with_capacity(BOOTSTRAP_RESAMPLES); d];
    let mut boot_total: Vec<Vec<f64>> = vec![Vec::with_capacity(BOOTSTRAP_RESAMPLES); d];
    let mut resample = vec![0usize; rows.len()];
    for _ in 0..BOOTSTRAP_RESAMPLES {
        for r in resample.iter_mut() {
            // Multiply-shift: an unbiased-enough index in 0..len for len ≪ 2^32.
            *r = rows[(((rng.next_u64() >> 32) * rows.len() as u64) >> 32) as usize];
        }
        // A resample whose output happens not to vary gives no estimate: skipped.
        if let Some((f, t)) = estimate(f_a, f_b, f_ab, &resample) {
            for i in 0..d {
                boot_first[i].push(f[i]);
                boot_total[i].push(t[i]);
            }
        }
    }
    let interval = |v: &mut Vec<f64>, point: f64| -> ((f64, f64), f64) {
        if v.is_empty() {
            return ((point, point), 0.0);
        }
        v.sort_by(f64::total_cmp);
        let tail = (1.0 - confidence) / 2.0;
        let at = |q: f64| v[((q * (v.len() - 1) as f64).round() as usize).min(v.len() - 1)];
        let m = v.iter().sum::<f64>() / v.len() as f64;
        let se =
            (v.iter().map(|x| (x - m).powi(2)).sum::<f64>() / (v.len().max(2) - 1) as f64).sqrt();
        ((at(tail), at(1.0 - tail)), se)
    };
    let inputs = (0..d)
        .map(|i| {
            let (fi, fse) = interval(&mut boot_first[i], first[i]);
            let (ti, tse) = interval(&mut boot_total[i], total[i]);
            SobolIndex {
                first_order: first[i],
                first_order_interval: fi,
                first_order_se: fse,
                total: total[i],
                total_interval: ti,
                total_se: tse,
            }
        })
        .collect();
    Some(SobolIndices {
        rows: rows.len(),
        variance,
        confidence,
        inputs,
    })
}
