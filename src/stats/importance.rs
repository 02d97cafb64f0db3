//! Importance-sampling estimates of an event probability from weighted variants.
//!
//! Contract: from `n` variants drawn from a proposal `g`, each with its likelihood-ratio
//! weight `w = f/g` and whether the event happened, [`importance_estimate`] gives the
//! unbiased estimate `p̂ = Σ wᵢ·1ᵢ / n` of the probability under the tolerances `f`, its
//! standard error `√(Σ (wᵢ1ᵢ − p̂)² / (n(n−1)))`, a two-sided normal interval
//! `p̂ ± z·se`, and Kish's effective sample sizes `(Σw)²/Σw²` of all variants and of the
//! event variants. The interval is a normal approximation — the one exception to this
//! module tree's exact intervals — because `p̂` is a mean of `n` independent terms whose
//! variance is finite for the proposals the study allows (scale ≥ 1): the central limit
//! theorem applies, and no exact interval exists for a weighted sum. It is trusted only
//! with at least [`MIN_EFFECTIVE_EVENTS`] effective events (the `n·p ≥ 10` rule of the
//! binomial's normal approximation, applied to the weighted events); below that
//! [`judge_importance`] says INCONCLUSIVE.

use serde::{Deserialize, Serialize};
use statrs::distribution::{ContinuousCDF, Normal};

use super::{Judgement, Verdict, MAX_SAMPLES_NEEDED};

/// Effective events below which the normal interval is not used to decide.
pub const MIN_EFFECTIVE_EVENTS: f64 = 10.0;

/// An importance-sampling estimate of an event probability.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct WeightedProportion {
    /// Variants.
    pub n: u64,
    /// Variants in which the event happened (drawn from the proposal).
    pub events: u64,
    /// Estimate Σ w·1 / n of the probability under the tolerances.
    #[serde(with = "crate::stats::nan_as_null")]
    pub estimate: f64,
    /// Standard error of the estimate.
    #[serde(with = "crate::stats::nan_as_null")]
    pub standard_error: f64,
    /// Lower end of the two-sided normal interval (≥ 0).
    #[serde(with = "crate::stats::nan_as_null")]
    pub ci_low: f64,
    /// Upper end of the two-sided normal interval (≤ 1).
    #[serde(with = "crate::stats::nan_as_null")]
    pub ci_high: f64,
    /// Two-sided confidence of the interval.
    #[serde(with = "crate::stats::nan_as_null")]
    pub confidence: f64,
    /// Kish effective sample size of all weights, (Σw)²/Σw².
    #[serde(with = "crate::stats::nan_as_null")]
    pub effective_sample_size: f64,
    /// Kish effective sample size of the event variants' weights.
    #[serde(with = "crate::stats::nan_as_null")]
    pub effective_events: f64,
    /// Mean weight (≈ 1 for a proposal that covers the tolerances; a check).
    #[serde(with = "crate::stats::nan_as_null")]
    pub mean_weight: f64,
}

fn z_of(p: f64) -> f64 {
    Normal::new(0.0, 1.0).map_or(f64::NAN, |n| n.inverse_cdf(p))
}

fn kish(w: impl Iterator<Item = f64>) -> f64 {
    let (s, s2) = w.fold((0.0, 0.0), |(s, s2), x| (s + x, s2 + x * x));
    if s2 > 0.0 {
        s * s / s2
    } else {
        0.0
    }
}

/// The estimate from `(weight, event)` of each variant; `None` for fewer than two
/// variants, a non-finite or negative weight, or a confidence outside (0, 1).
pub fn importance_estimate(
    variants: &[(f64, bool)],
    confidence: f64,
) -> Option<WeightedProportion> {
    let n = variants.len();
    if n < 2
        || !(confidence > 0.0 && confidence < 1.0)
        || variants.iter().any(|(w, _)| !(w.is_finite() && *w >= 0.0))
    {
        return None;
    }
    let term = |(w, e): &(f64, bool)| if *e { *w } else { 0.0 };
    let estimate = variants.iter().map(term).sum::<f64>() / n as f64;
    let ss: f64 = variants.iter().map(|v| (term(v) - estimate).powi(2)).sum();
    let standard_error = (ss / (n as f64 * (n as f64 - 1.0))).sqrt();
    let z = z_of(1.0 - 0.5 * (1.0 - confidence));
    Some(WeightedProportion {
        n: n as u64,
        events: variants.iter().filter(|(_, e)| *e).count() as u64,
        estimate,
        standard_error,
        ci_low: (estimate - z * standard_error).max(0.0),
        ci_high: (estimate + z * standard_error).min(1.0),
        confidence,
        effective_sample_size: kish(variants.iter().map(|(w, _)| *w)),
        effective_events: kish(variants.iter().filter(|(_, e)| *e).map(|(w, _)| *w)),
        mean_weight: variants.iter().map(|(w, _)| *w).sum::<f64>() / n as f64,
    })
}

/// Judges "the probability is below `limit`" at `confidence` from an estimate: one-sided
/// normal bounds `p̂ ∓ z_c·se`; PASS when the upper bound < limit, FAIL when the lower
/// bound > limit, otherwise (or with fewer than [`MIN_EFFECTIVE_EVENTS`] effective
/// events) INCONCLUSIVE, with `samples_needed ≈ n·(z_c·se / |limit − p̂|)²` (the standard
/// error falls as 1/√n) when the interval was trusted.
pub fn judge_importance(est: &WeightedProportion, limit: f64, confidence: f64) -> Judgement {
    let z = z_of(confidence);
    let low = (est.estimate - z * est.standard_error).max(0.0);
    let high = (est.estimate + z * est.standard_error).min(1.0);
    let trusted = est.effective_events >= MIN_EFFECTIVE_EVENTS;
    let verdict = if !(trusted && confidence > 0.0 && confidence < 1.0) {
        Verdict::Inconclusive
    } else if high < limit {
        Verdict::Pass
    } else if low > limit {
        Verdict::Fail
    } else {
        Verdict::Inconclusive
    };
    let samples_needed = (verdict == Verdict::Inconclusive && trusted && est.estimate != limit)
        .then(|| {
            let need = est.n as f64 * (z * est.standard_error / (limit - est.estimate)).powi(2);
            need.ceil().max(est.n as f64 + 1.0)
        })
        .filter(|x| x.is_finite() && *x <= MAX_SAMPLES_NEEDED as f64)
        .map(|x| x as u64);
    Judgement {
        verdict,
        estimate: est.estimate,
        bound_low: Some(low),
        bound_high: Some(high),
        limit,
        confidence,
        samples_needed,
    }
}
