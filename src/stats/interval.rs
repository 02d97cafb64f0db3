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

/// Wilson's score interval for a binomial proportion (Wilson 1927), two-sided at
/// `confidence`: the building block of [`proportion_difference`].
fn wilson(events: u64, n: u64, confidence: f64) -> (f64, f64) {
    use statrs::distribution::{ContinuousCDF, Normal};
    // N(0, 1) is always a valid normal; 1.96 is never used.
    let z = Normal::new(0.0, 1.0).map_or(1.96, |n| n.inverse_cdf(0.5 + confidence / 2.0));
    let nf = n as f64;
    let p = events as f64 / nf;
    let z2 = z * z;
    let centre = (p + z2 / (2.0 * nf)) / (1.0 + z2 / nf);
    let half = z / (1.0 + z2 / nf) * (p * (1.0 - p) / nf + z2 / (4.0 * nf * nf)).sqrt();
    ((centre - half).max(0.0), (centre + half).min(1.0))
}

/// The difference `p_b − p_a` of two independent proportions with Newcombe's hybrid
/// score interval (Newcombe 1998, *Statistics in Medicine* 17, method 10), two-sided at
/// `confidence`: `(difference, low, high)`. Unlike the Wald interval it stays inside
/// [−1, 1] and keeps its coverage at zero events, the usual case of a contact-loss
/// probability. `None` when either sample is empty or the arguments are invalid.
pub fn proportion_difference(
    events_a: u64,
    n_a: u64,
    events_b: u64,
    n_b: u64,
    confidence: f64,
) -> Option<(f64, f64, f64)> {
    if !args_ok(events_a, n_a, confidence) || !args_ok(events_b, n_b, confidence) {
        return None;
    }
    let (pa, pb) = (events_a as f64 / n_a as f64, events_b as f64 / n_b as f64);
    let (la, ua) = wilson(events_a, n_a, confidence);
    let (lb, ub) = wilson(events_b, n_b, confidence);
    let d = pb - pa;
    let low = d - ((pb - lb).powi(2) + (ua - pa).powi(2)).sqrt();
    let high = d + ((ub - pb).powi(2) + (pa - la).powi(2)).sqrt();
    Some((d, low.max(-1.0), high.min(1.0)))
}
