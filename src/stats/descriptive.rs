//! Descriptive statistics, sample quantiles with distribution-free confidence
//! intervals, and process capability.

use serde::{Deserialize, Serialize};

use super::binomial;

/// Quantile levels reported for every metric: P1, P5, P50, P95, P99 and P99.865
/// (the +3σ point of a normal distribution).
pub const REPORTED_QUANTILES: [f64; 6] = [0.01, 0.05, 0.50, 0.95, 0.99, 0.99865];

/// A sample quantile with its distribution-free confidence interval.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct QuantileEstimate {
    /// Probability level of the quantile, in [0, 1].
    #[serde(with = "crate::stats::nan_as_null")]
    pub p: f64,
    /// Point estimate (Hyndman–Fan type 7).
    #[serde(with = "crate::stats::nan_as_null")]
    pub value: f64,
    /// Lower end of the two-sided interval; `None` when no order statistic has enough coverage.
    pub ci_low: Option<f64>,
    /// Upper end of the two-sided interval; `None` when no order statistic has enough coverage.
    pub ci_high: Option<f64>,
    /// Nominal two-sided confidence of `[ci_low, ci_high]`.
    #[serde(with = "crate::stats::nan_as_null")]
    pub confidence: f64,
}

/// Summary of one metric's sample.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Describe {
    /// Number of finite values used.
    pub n: usize,
    /// Arithmetic mean.
    #[serde(with = "crate::stats::nan_as_null")]
    pub mean: f64,
    /// Sample standard deviation (divisor n − 1); 0 when n = 1.
    #[serde(with = "crate::stats::nan_as_null")]
    pub sd: f64,
    /// Smallest finite value.
    #[serde(with = "crate::stats::nan_as_null")]
    pub min: f64,
    /// Largest finite value.
    #[serde(with = "crate::stats::nan_as_null")]
    pub max: f64,
    /// One estimate per level of [`REPORTED_QUANTILES`], in that order; written as an
    /// object with one named field per level (`p1`, `p50`, `p99_865`: [`quantile_key`]).
    #[serde(with = "named_quantiles")]
    pub quantiles: Vec<QuantileEstimate>,
}

/// The field name of quantile level `p` in `summary.json`: `p` and the percentage with
/// `_` for the decimal point (0.01 → `p1`, 0.5 → `p50`, 0.99865 → `p99_865`).
pub fn quantile_key(p: f64) -> String {
    // Rounded to 1e-3 %: 0.99865 × 100 is 99.86500000000001 in binary.
    let pct = (p * 1e5).round() / 1e3;
    format!("p{pct}").replace('.', "_")
}

/// A quantile level as engineers write it: 0.99 → `P99`, 0.99865 → `P99.865` (the
/// percentage in [`short_number`]'s form). The report's tables and charts and the
/// preflight's words name a level this way.
pub fn plevel(q: f64) -> String {
    format!("P{}", short_number(q * 100.0))
}

/// A number for a label: four decimals at most, trailing zeros dropped, no float noise
/// (`1e-12` and below is `0`); outside 1e-3..1e6 in magnitude one-decimal scientific
/// notation. The report's axis ticks, limits and confidences, and [`plevel`], use it.
pub fn short_number(v: f64) -> String {
    // Axis ticks computed as lo + i·step carry rounding noise around zero (2e-16).
    if v.abs() < 1e-12 {
        return "0".into();
    }
    let a = v.abs();
    if !(1e-3..1e6).contains(&a) {
        return format!("{v:.1e}");
    }
    let s = format!("{v:.4}");
    let s = s.trim_end_matches('0').trim_end_matches('.');
    if s == "-0" {
        "0".into()
    } else {
        s.into()
    }
}

/// `Describe::quantiles` as an object of named levels, so a spreadsheet or a JSON path
/// (`quantiles.p99_865.value`) reads a level without searching a list.
mod named_quantiles {
    use super::QuantileEstimate;
    use serde::ser::SerializeMap;
    use serde::{Deserialize, Deserializer, Serializer};

    pub fn serialize<S: Serializer>(q: &[QuantileEstimate], s: S) -> Result<S::Ok, S::Error> {
        let mut m = s.serialize_map(Some(q.len()))?;
        for x in q {
            m.serialize_entry(&super::quantile_key(x.p), x)?;
        }
        m.end()
    }

    pub fn deserialize<'de, D: Deserializer<'de>>(d: D) -> Result<Vec<QuantileEstimate>, D::Error> {
        let m = std::collections::BTreeMap::<String, QuantileEstimate>::deserialize(d)?;
        let mut v: Vec<QuantileEstimate> = m.into_values().collect();
        v.sort_by(|a, b| a.p.total_cmp(&b.p));
        Ok(v)
    }
}

fn valid_confidence(confidence: f64) -> bool {
    confidence > 0.0 && confidence < 1.0
}

/// Descriptive statistics of the finite values of `values`.
///
/// Non-finite values (NaN, ±∞) are skipped and not counted in `n`; the caller
/// counts them. Returns `None` if no finite value remains.
///
/// * `mean` is computed in two passes, `sd` is the sample standard deviation
///   (divisor n − 1) and is defined as 0 for a single value;
/// * quantile point estimates are Hyndman & Fan (1996) type 7 (linear
///   interpolation, numpy's default), see [`quantile_sorted`];
/// * each quantile carries the two-sided distribution-free order-statistic interval
///   of [`quantile_interval`] at `confidence` (both sides `None` if `confidence`
///   is not strictly between 0 and 1).
pub fn describe(values: &[f64], confidence: f64) -> Option<Describe> {
    let mut sorted: Vec<f64> = values.iter().copied().filter(|v| v.is_finite()).collect();
    if sorted.is_empty() {
        return None;
    }
    sorted.sort_by(f64::total_cmp);
    let n = sorted.len();
    let nf = n as f64;
    let mean = sorted.iter().sum::<f64>() / nf;
    let sd = if n > 1 {
        let ss: f64 = sorted.iter().map(|v| (v - mean) * (v - mean)).sum();
        (ss / (nf - 1.0)).sqrt()
    } else {
        0.0
    };
    let quantiles = REPORTED_QUANTILES
        .iter()
        .map(|&p| {
            let (ci_low, ci_high) = quantile_interval(&sorted, p, confidence);
            QuantileEstimate {
                p,
                value: quantile_sorted(&sorted, p),
                ci_low,
                ci_high,
                confidence,
            }
        })
        .collect();
    Some(Describe {
        n,
        mean,
        sd,
        min: sorted[0],
        max: sorted[n - 1],
        quantiles,
    })
}

/// Sample p-quantile of ascending, finite `sorted` values, Hyndman & Fan (1996)
/// type 7: with h = (n − 1)·p, x₍⌊h⌋₎ + (h − ⌊h⌋)(x₍⌊h⌋+1₎ − x₍⌊h⌋₎) (0-based), as
/// numpy's and R's default.
///
/// `p` is clamped to [0, 1]; returns NaN for an empty slice or a NaN `p`.
pub fn quantile_sorted(sorted: &[f64], p: f64) -> f64 {
    if sorted.is_empty() || p.is_nan() {
        return f64::NAN;
    }
    let p = p.clamp(0.0, 1.0);
    let h = (sorted.len() - 1) as f64 * p;
    let lo = (h.floor() as usize).min(sorted.len() - 1);
    let hi = (lo + 1).min(sorted.len() - 1);
    let frac = h - lo as f64;
    if frac == 0.0 {
        sorted[lo]
    } else {
        sorted[lo] + frac * (sorted[hi] - sorted[lo])
    }
}

/// Smallest r in 1..=n with P(Bin(n, p) ≤ r − 1) ≥ level, i.e. the smallest order
/// statistic x₍ᵣ₎ (1-based) with P(x₍ᵣ₎ ≥ ξ_p) ≥ level for continuous data.
fn smallest_rank_cdf_at_least(n: u64, p: f64, level: f64) -> Option<u64> {
    if n == 0 || binomial::cdf(n - 1, n, p) < level {
        return None;
    }
    let (mut lo, mut hi) = (1_u64, n); // invariant: answer in [lo, hi]
    while lo < hi {
        let mid = lo + (hi - lo) / 2;
        if binomial::cdf(mid - 1, n, p) >= level {
            hi = mid;
        } else {
            lo = mid + 1;
        }
    }
    Some(lo)
}

/// Largest l in 1..=n with P(Bin(n, p) ≤ l − 1) ≤ level, i.e. the largest order
/// statistic x₍ₗ₎ (1-based) with P(x₍ₗ₎ ≤ ξ_p) = P(Bin ≥ l) ≥ 1 − level.
fn largest_rank_cdf_at_most(n: u64, p: f64, level: f64) -> Option<u64> {
    // l = 1 needs P(Bin ≤ 0) = (1 − p)ⁿ ≤ level.
    if n == 0 || binomial::cdf(0, n, p) > level {
        return None;
    }
    let (mut lo, mut hi) = (1_u64, n); // invariant: answer in [lo, hi]
    while lo < hi {
        let mid = lo + (hi - lo).div_ceil(2);
        if binomial::cdf(mid - 1, n, p) <= level {
            lo = mid;
        } else {
            hi = mid - 1;
        }
    }
    Some(lo)
}

fn quantile_args_ok(sorted: &[f64], p: f64, confidence: f64) -> bool {
    !sorted.is_empty() && p > 0.0 && p < 1.0 && valid_confidence(confidence)
}

/// Two-sided distribution-free confidence interval [x₍ₗ₎, x₍ᵤ₎] for the
/// p-quantile of the population sampled by ascending `sorted`
/// (order-statistic interval, Hahn & Meeker 1991, *Statistical Intervals*, §5.2).
///
/// The interval is equal-tailed: l is the largest rank with
/// P(Bin(n, p) ≤ l − 1) ≤ α/2 and u the smallest with P(Bin(n, p) ≥ u) ≤ α/2,
/// α = 1 − confidence, so the coverage P(l ≤ Bin(n, p) ≤ u − 1) is at least
/// `confidence` for any continuous distribution. A side is `None` when no order
/// statistic achieves its α/2 (too few samples for that tail, e.g. the upper end
/// for P99.865 needs n ≥ 2731 at 95 %); the interval is then unbounded on that side.
/// Both sides are `None` for an empty slice, p outside (0, 1) or confidence outside (0, 1).
pub fn quantile_interval(sorted: &[f64], p: f64, confidence: f64) -> (Option<f64>, Option<f64>) {
    if !quantile_args_ok(sorted, p, confidence) {
        return (None, None);
    }
    let n = sorted.len() as u64;
    let half_alpha = 0.5 * (1.0 - confidence);
    let low = largest_rank_cdf_at_most(n, p, half_alpha).map(|l| sorted[(l - 1) as usize]);
    let high = smallest_rank_cdf_at_least(n, p, 1.0 - half_alpha).map(|u| sorted[(u - 1) as usize]);
    (low, high)
}

/// One-sided distribution-free upper confidence bound of the p-quantile: the
/// smallest order statistic x₍ᵣ₎ with P(x₍ᵣ₎ ≥ ξ_p) = P(Bin(n, p) ≤ r − 1) ≥ confidence
/// (Hahn & Meeker 1991, §5.2). `None` when even x₍ₙ₎ is not enough, i.e.
/// 1 − pⁿ < confidence (see [`min_samples_for_quantile_bound`](super::min_samples_for_quantile_bound)),
/// or for an empty slice, p or confidence outside (0, 1).
pub fn quantile_upper_bound(sorted: &[f64], p: f64, confidence: f64) -> Option<f64> {
    if !quantile_args_ok(sorted, p, confidence) {
        return None;
    }
    smallest_rank_cdf_at_least(sorted.len() as u64, p, confidence).map(|r| sorted[(r - 1) as usize])
}

/// One-sided distribution-free lower confidence bound of the p-quantile: the
/// largest order statistic x₍ₗ₎ with P(x₍ₗ₎ ≤ ξ_p) = P(Bin(n, p) ≥ l) ≥ confidence
/// (mirror of [`quantile_upper_bound`]). `None` when even x₍₁₎ is not enough,
/// i.e. 1 − (1 − p)ⁿ < confidence, or for an empty slice, p or confidence outside (0, 1).
pub fn quantile_lower_bound(sorted: &[f64], p: f64, confidence: f64) -> Option<f64> {
    if !quantile_args_ok(sorted, p, confidence) {
        return None;
    }
    largest_rank_cdf_at_most(sorted.len() as u64, p, 1.0 - confidence)
        .map(|l| sorted[(l - 1) as usize])
}

/// Process performance indices of a metric against its specification limits.
///
/// Named Pp and Ppk, not Cp and Cpk: they come from the overall standard deviation of
/// one Monte-Carlo sample, which has no rational subgroups to give a within-subgroup σ
/// (ISO 22514-2 and AIAG PPAP call the index from the overall σ the performance index).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Capability {
    /// Pp = (USL − LSL) / 6σ; `None` unless both limits are given.
    pub pp: Option<f64>,
    /// Ppk = min over the given limits of (USL − μ)/3σ and (μ − LSL)/3σ.
    #[serde(with = "crate::stats::nan_as_null")]
    pub ppk: f64,
    /// Lower specification limit used, if any.
    pub lower_limit: Option<f64>,
    /// Upper specification limit used, if any.
    pub upper_limit: Option<f64>,
}

/// Pp and Ppk (Montgomery, *Introduction to Statistical Quality Control*, ch. 8)
/// from a mean and standard deviation.
///
/// Cp needs both limits; Cpk = min((USL − mean)/3sd, (mean − LSL)/3sd) over the
/// limits given (one-sided Cpk = Cpu or Cpl). Non-finite limits are treated as
/// absent. Returns `None` when no limit is left, `mean` is not finite or `sd` is not
/// a finite number > 0. The indices assume a normal metric; they are not confidence bounds.
pub fn capability(
    mean: f64,
    sd: f64,
    lower_limit: Option<f64>,
    upper_limit: Option<f64>,
) -> Option<Capability> {
    let lower_limit = lower_limit.filter(|v| v.is_finite());
    let upper_limit = upper_limit.filter(|v| v.is_finite());
    if !mean.is_finite() || !sd.is_finite() || sd <= 0.0 {
        return None;
    }
    let cpu = upper_limit.map(|usl| (usl - mean) / (3.0 * sd));
    let cpl = lower_limit.map(|lsl| (mean - lsl) / (3.0 * sd));
    let ppk = match (cpl, cpu) {
        (Some(l), Some(u)) => l.min(u),
        (Some(l), None) => l,
        (None, Some(u)) => u,
        (None, None) => return None,
    };
    let pp = match (lower_limit, upper_limit) {
        (Some(lsl), Some(usl)) => Some((usl - lsl) / (6.0 * sd)),
        _ => None,
    };
    Some(Capability {
        pp,
        ppk,
        lower_limit,
        upper_limit,
    })
}
