//! Exact (Clopper–Pearson) confidence intervals for event probabilities.

use serde::{Deserialize, Serialize};

use super::binomial;

/// An observed event proportion with its two-sided exact confidence interval.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Proportion {
    /// Number of samples in which the event occurred.
    pub events: u64,
    /// Number of samples.
    pub n: u64,
    /// Point estimate events / n.
    #[serde(with = "crate::stats::nan_as_null")]
    pub estimate: f64,
    /// Lower end of the two-sided interval (0 when events = 0).
    #[serde(with = "crate::stats::nan_as_null")]
    pub ci_low: f64,
    /// Upper end of the two-sided interval (1 when events = n).
    #[serde(with = "crate::stats::nan_as_null")]
    pub ci_high: f64,
    /// Nominal two-sided confidence.
    #[serde(with = "crate::stats::nan_as_null")]
    pub confidence: f64,
}

fn args_ok(events: u64, n: u64, confidence: f64) -> bool {
    n > 0 && events <= n && confidence > 0.0 && confidence < 1.0
}

/// Two-sided exact Clopper–Pearson interval (Clopper & Pearson 1934): each end
/// is the one-sided bound at 1 − α/2, α = 1 − confidence, i.e. the
/// Beta(k, n−k+1) quantile at α/2 and the Beta(k+1, n−k) quantile at 1 − α/2.
/// Coverage is at least `confidence` for every true probability (conservative).
///
/// Returns `None` for n = 0, events > n or confidence outside (0, 1).
pub fn clopper_pearson(events: u64, n: u64, confidence: f64) -> Option<Proportion> {
    if !args_ok(events, n, confidence) {
        return None;
    }
    let side = 1.0 - 0.5 * (1.0 - confidence);
    Some(Proportion {
        events,
        n,
        estimate: events as f64 / n as f64,
        ci_low: binomial::cp_lower(events, n, side),
        ci_high: binomial::cp_upper(events, n, side),
        confidence,
    })
}

/// One-sided exact upper bound at `confidence` (Clopper & Pearson 1934): the
/// Beta(k+1, n−k) quantile at `confidence`, i.e. the probability at which seeing at
/// most `events` events has chance 1 − confidence. 1 when events = n; for
/// events = 0 it is the closed form 1 − (1 − confidence)^(1/n) (≈ 3/n at 95 %, the
/// rule of three). `None` for n = 0, events > n or confidence outside (0, 1).
pub fn clopper_pearson_upper(events: u64, n: u64, confidence: f64) -> Option<f64> {
    args_ok(events, n, confidence).then(|| binomial::cp_upper(events, n, confidence))
}

/// One-sided exact lower bound at `confidence` (Clopper & Pearson 1934): the
/// Beta(k, n−k+1) quantile at 1 − confidence. 0 when events = 0; for events = n
/// it is the closed form (1 − confidence)^(1/n). `None` for n = 0, events > n or
/// confidence outside (0, 1).
pub fn clopper_pearson_lower(events: u64, n: u64, confidence: f64) -> Option<f64> {
    args_ok(events, n, confidence).then(|| binomial::cp_lower(events, n, confidence))
}
