//! PASS / FAIL / INCONCLUSIVE judgements of acceptance criteria, with the
//! number of samples likely needed to decide an inconclusive one.

use serde::{Deserialize, Serialize};

use super::binomial;
use super::descriptive::{quantile_lower_bound, quantile_sorted, quantile_upper_bound};

/// Largest sample count the searches consider; beyond it "cannot decide".
pub const MAX_SAMPLES_NEEDED: u64 = 1_000_000_000_000;

/// Outcome of a criterion at a confidence level.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "UPPERCASE")]
pub enum Verdict {
    /// The criterion holds with the stated confidence.
    Pass,
    /// The criterion is violated with the stated confidence.
    Fail,
    /// The samples do not decide it at the stated confidence.
    Inconclusive,
}

/// A criterion's verdict with the numbers behind it.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Judgement {
    /// The verdict.
    pub verdict: Verdict,
    /// Point estimate of the judged quantity (event rate or sample quantile); NaN if there is no data.
    #[serde(with = "crate::stats::nan_as_null")]
    pub estimate: f64,
    /// One-sided lower confidence bound at `confidence`, when it exists.
    pub bound_low: Option<f64>,
    /// One-sided upper confidence bound at `confidence`, when it exists.
    pub bound_high: Option<f64>,
    /// The limit judged against.
    #[serde(with = "crate::stats::nan_as_null")]
    pub limit: f64,
    /// Confidence level of each one-sided bound.
    #[serde(with = "crate::stats::nan_as_null")]
    pub confidence: f64,
    /// For INCONCLUSIVE only: the estimated total number of samples that would decide
    /// the criterion if the observed behaviour held; `None` when it can never decide
    /// (estimate exactly at the limit), would need more than [`MAX_SAMPLES_NEEDED`],
    /// or the inputs are invalid.
    pub samples_needed: Option<u64>,
}

/// Whether `x` lies strictly between 0 and 1 (false for NaN).
fn open_unit(x: f64) -> bool {
    x > 0.0 && x < 1.0
}

/// Whether, with `n` samples showing the rate `rate` (events rounded to the nearest
/// integer), the one-sided Clopper–Pearson bound decides against `limit`.
fn rate_decides(rate: f64, limit: f64, n: u64, confidence: f64) -> bool {
    let k = ((rate * n as f64).round() as u64).min(n);
    if rate < limit {
        binomial::cp_upper(k, n, confidence) < limit
    } else {
        binomial::cp_lower(k, n, confidence) > limit
    }
}

/// Smallest N > `known_undecided` for which [`rate_decides`] holds: doubling,
/// then bisection (the decision is monotone in N up to rounding of k).
fn samples_to_decide(rate: f64, limit: f64, known_undecided: u64, confidence: f64) -> Option<u64> {
    if rate == limit || !rate.is_finite() || !limit.is_finite() {
        return None;
    }
    let mut lo = known_undecided; // does not decide (or is 0)
    let mut hi = known_undecided.max(1);
    loop {
        if hi > lo && rate_decides(rate, limit, hi, confidence) {
            break;
        }
        if hi >= MAX_SAMPLES_NEEDED {
            return None;
        }
        lo = hi;
        hi = hi.saturating_mul(2).min(MAX_SAMPLES_NEEDED);
    }
    while hi - lo > 1 {
        let mid = lo + (hi - lo) / 2;
        if rate_decides(rate, limit, mid, confidence) {
            hi = mid;
        } else {
            lo = mid;
        }
    }
    Some(hi)
}

/// Judges "the probability of the event is below `limit`" at `confidence` from
/// `events` occurrences in `n` samples, with one-sided exact Clopper–Pearson
/// bounds (Clopper & Pearson 1934):
///
/// * PASS when the upper bound < `limit`;
/// * FAIL when the lower bound > `limit` (the probability exceeds the limit with that confidence);
/// * otherwise INCONCLUSIVE, with `samples_needed` the smallest N (doubling then
///   bisection, at most [`MAX_SAMPLES_NEEDED`]) for which, if the observed rate k/n held
///   (0 events when k = 0), the corresponding bound would decide; `None` if it never
///   can (rate exactly at the limit). With 0 events this is the rule of three made
///   exact: the smallest N with 1 − (1 − c)^(1/N) < limit.
///
/// `bound_low`/`bound_high` are the one-sided bounds. With n = 0 the verdict is
/// INCONCLUSIVE, the estimate NaN and `samples_needed` as for 0 events. Invalid
/// inputs (events > n, confidence outside (0, 1), NaN limit) give INCONCLUSIVE with
/// NaN estimate, no bounds and no `samples_needed`.
pub fn judge_probability_below(events: u64, n: u64, limit: f64, confidence: f64) -> Judgement {
    let mut j = Judgement {
        verdict: Verdict::Inconclusive,
        estimate: f64::NAN,
        bound_low: None,
        bound_high: None,
        limit,
        confidence,
        samples_needed: None,
    };
    if events > n || !open_unit(confidence) || limit.is_nan() {
        return j;
    }
    if n == 0 {
        j.samples_needed = samples_to_decide(0.0, limit, 0, confidence);
        return j;
    }
    let rate = events as f64 / n as f64;
    let low = binomial::cp_lower(events, n, confidence);
    let high = binomial::cp_upper(events, n, confidence);
    j.estimate = rate;
    j.bound_low = Some(low);
    j.bound_high = Some(high);
    if high < limit {
        j.verdict = Verdict::Pass;
    } else if low > limit {
        j.verdict = Verdict::Fail;
    } else {
        j.samples_needed = samples_to_decide(rate, limit, n, confidence);
    }
    j
}

/// Smallest sample count at which "the probability of the event is below `limit`" can
/// PASS at `confidence` at all: the smallest N whose one-sided Clopper–Pearson upper
/// bound with zero events, 1 − (1 − c)^(1/N), is below `limit` — the same search
/// [`judge_probability_below`] uses for `samples_needed` with no events (so a run of this
/// size with no event is judged PASS and one sample fewer cannot be). E.g. 2995 for
/// 1e-3 at 95 %. `None` when no N up to [`MAX_SAMPLES_NEEDED`] can, or for a limit or
/// confidence outside (0, 1).
pub fn min_samples_for_event_pass(limit: f64, confidence: f64) -> Option<u64> {
    if !open_unit(confidence) || limit.is_nan() || limit <= 0.0 {
        return None;
    }
    samples_to_decide(0.0, limit, 0, confidence)
}

/// Smallest n for which the one-sided distribution-free upper bound of the
/// p-quantile exists at `confidence`: the largest order statistic x₍ₙ₎ covers the
/// quantile with probability 1 − pⁿ, so n = ⌈ln(1 − c)/ln p⌉ (checked exactly around
/// the rounding; order-statistic bounds, Hahn & Meeker 1991). E.g. 2218 for P99.865
/// at 95 %, 59 for P95 at 95 %. Returns `u64::MAX` ("never") when p or confidence is
/// not strictly between 0 and 1, or the count does not fit.
pub fn min_samples_for_quantile_bound(p: f64, confidence: f64) -> u64 {
    if !open_unit(p) || !open_unit(confidence) {
        return u64::MAX;
    }
    let exists = |n: f64| -(n * p.ln()).exp_m1() >= confidence; // 1 − pⁿ ≥ c
    let guess = ((1.0 - confidence).ln() / p.ln()).ceil().max(1.0);
    if !guess.is_finite() || guess > 1e18 {
        return u64::MAX;
    }
    let mut n = guess;
    while n > 1.0 && exists(n - 1.0) {
        n -= 1.0;
    }
    while !exists(n) {
        n += 1.0;
    }
    n as u64
}

/// Smallest n for which the one-sided distribution-free lower bound of the
/// p-quantile exists at `confidence` (1 − (1 − p)ⁿ ≥ c): the mirror of
/// [`min_samples_for_quantile_bound`], equal to it at 1 − p.
pub fn min_samples_for_quantile_lower_bound(p: f64, confidence: f64) -> u64 {
    min_samples_for_quantile_bound(1.0 - p, confidence)
}

/// Standard normal quantile at `confidence` (0 < confidence < 1).
fn z_value(confidence: f64) -> f64 {
    use statrs::distribution::{ContinuousCDF, Normal};
    Normal::standard().inverse_cdf(confidence)
}

/// Judges "the p-quantile of the metric is below `limit`" (`upper_limit = true`)
/// or "above `limit`" (`false`) at `confidence`, distribution-free, from
/// ascending finite `sorted` samples, with the one-sided order-statistic bounds
/// [`quantile_lower_bound`]/[`quantile_upper_bound`] (Hahn & Meeker 1991):
///
/// * below: PASS when the upper bound < `limit`, FAIL when the lower bound > `limit`;
/// * above: PASS when the lower bound > `limit`, FAIL when the upper bound < `limit`;
/// * otherwise INCONCLUSIVE (this includes a bound that does not exist yet because
///   n is too small for an extreme quantile).
///
/// `samples_needed` (INCONCLUSIVE only) is an estimate. Let F be the fraction of
/// samples strictly below `limit` (for the bound to fall below it) or at/below it
/// (for the bound to rise above it). The bound's rank is ≈ N·p ± z·√(N p (1−p)),
/// z = Φ⁻¹(confidence), so, if F stayed as observed, the bound lands on the
/// estimate's side of the limit once N ≥ z² p (1−p) / (F − p)². The result is at
/// least n + 1 and at least the minimum n for which that bound exists
/// ([`min_samples_for_quantile_bound`] or [`min_samples_for_quantile_lower_bound`]).
/// It is `None` when F = p (estimate at the limit), when it would exceed
/// [`MAX_SAMPLES_NEEDED`], or for invalid inputs; with no samples it is the
/// minimum n for the bound that could PASS.
///
/// Invalid inputs (p or confidence outside (0, 1), NaN limit) give INCONCLUSIVE
/// with no bounds and no `samples_needed`.
pub fn judge_quantile(
    sorted: &[f64],
    p: f64,
    limit: f64,
    upper_limit: bool,
    confidence: f64,
) -> Judgement {
    let mut j = Judgement {
        verdict: Verdict::Inconclusive,
        estimate: quantile_sorted(sorted, p),
        bound_low: None,
        bound_high: None,
        limit,
        confidence,
        samples_needed: None,
    };
    if !open_unit(p) || !open_unit(confidence) || limit.is_nan() {
        return j;
    }
    let min_upper = min_samples_for_quantile_bound(p, confidence);
    let min_lower = min_samples_for_quantile_lower_bound(p, confidence);
    if sorted.is_empty() {
        j.samples_needed = Some(if upper_limit { min_upper } else { min_lower });
        return j;
    }
    j.bound_low = quantile_lower_bound(sorted, p, confidence);
    j.bound_high = quantile_upper_bound(sorted, p, confidence);
    let below = j.bound_high.is_some_and(|b| b < limit);
    let above = j.bound_low.is_some_and(|b| b > limit);
    j.verdict = match (upper_limit, below, above) {
        (true, true, _) | (false, _, true) => Verdict::Pass,
        (true, _, true) | (false, true, _) => Verdict::Fail,
        _ => Verdict::Inconclusive,
    };
    if j.verdict != Verdict::Inconclusive {
        return j;
    }
    let n = sorted.len() as u64;
    let nf = sorted.len() as f64;
    let frac_below = sorted.iter().filter(|&&x| x < limit).count() as f64 / nf;
    let frac_at_or_below = sorted.iter().filter(|&&x| x <= limit).count() as f64 / nf;
    let (gap, min_exist) = if frac_below > p {
        (frac_below - p, min_upper)
    } else if frac_at_or_below < p {
        (p - frac_at_or_below, min_lower)
    } else {
        return j;
    };
    let z = z_value(confidence);
    let estimate = (z * z * p * (1.0 - p) / (gap * gap)).ceil();
    if estimate.is_nan() || estimate > MAX_SAMPLES_NEEDED as f64 || min_exist > MAX_SAMPLES_NEEDED {
        return j;
    }
    j.samples_needed = Some((estimate as u64).max(n + 1).max(min_exist));
    j
}
