//! Statistics of Monte-Carlo results: distributions, event probabilities,
//! capability, sensitivities and verdicts.
//!
//! Contract:
//! * pure functions on `f64` samples and `u64` counts; nothing here panics, on
//!   any input (empty slices, NaN, constant data, n = 0): such cases give `None`
//!   or the value documented on the item;
//! * non-finite samples are skipped where a function takes raw values
//!   ([`describe`], [`spearman`], [`standardised_regression`]); functions taking
//!   `sorted` expect ascending finite values (they do not panic otherwise, but the
//!   result is then meaningless);
//! * every interval is distribution-free or exact, never a normal approximation
//!   to the data: quantiles use order-statistic intervals (Hahn & Meeker 1991),
//!   probabilities Clopper–Pearson (1934) intervals, Sobol indices percentile-bootstrap
//!   intervals. The binomial tail behind the first two
//!   is summed exactly (Loader 2000 probabilities); only when n·p·(1−p) > 10⁶ is it
//!   approximated (Peizer & Pratt 1968, absolute error < 1e-10); the one exception is
//!   the importance-sampling estimate of weighted variants ([`importance_estimate`]),
//!   whose interval is normal (see there why);
//! * confidence levels are fractions strictly between 0 and 1 (0.95, not 95).
//! * it names no other layer of the crate: it is the bottom layer (`tests/layers.rs`),
//!   so the study can set its default sample count from the bounds the verdict uses.

mod binomial;
mod descriptive;
mod importance;
mod interval;
mod sensitivity;
mod sobol;
mod verdict;

/// Serde helpers for an `f64` that may be non-finite: `serde_json` writes NaN and ±∞ as
/// `null`, and this reads `null` back as NaN, so a summary written with a missing
/// statistic (an estimate with no data) reads back instead of failing.
pub mod nan_as_null {
    use serde::{Deserialize, Deserializer, Serializer};

    /// Writes `x` as a number (`null` where not finite, as `serde_json` does).
    ///
    /// # Errors
    /// The serializer's.
    pub fn serialize<S: Serializer>(x: &f64, s: S) -> Result<S::Ok, S::Error> {
        s.serialize_f64(*x)
    }

    /// Reads a number or `null` (NaN).
    ///
    /// # Errors
    /// Neither a number nor `null`.
    pub fn deserialize<'de, D: Deserializer<'de>>(d: D) -> Result<f64, D::Error> {
        Ok(Option::<f64>::deserialize(d)?.unwrap_or(f64::NAN))
    }

    /// The same for a pair (an interval).
    pub mod pair {
        use serde::{Deserialize, Deserializer, Serialize, Serializer};

        /// Writes the pair as a two-element array.
        ///
        /// # Errors
        /// The serializer's.
        pub fn serialize<S: Serializer>(x: &(f64, f64), s: S) -> Result<S::Ok, S::Error> {
            x.serialize(s)
        }

        /// Reads a two-element array of numbers or `null`s.
        ///
        /// # Errors
        /// Not such an array.
        pub fn deserialize<'de, D: Deserializer<'de>>(d: D) -> Result<(f64, f64), D::Error> {
            let (a, b) = <(Option<f64>, Option<f64>)>::deserialize(d)?;
            Ok((a.unwrap_or(f64::NAN), b.unwrap_or(f64::NAN)))
        }
    }
}

pub use descriptive::{
    capability, describe, plevel, quantile_interval, quantile_key, quantile_lower_bound,
    quantile_sorted, quantile_upper_bound, short_number, Capability, Describe, QuantileEstimate,
    REPORTED_QUANTILES,
};
pub use importance::{
    importance_estimate, judge_importance, WeightedProportion, MIN_EFFECTIVE_EVENTS,
};
pub use interval::{
    clopper_pearson, clopper_pearson_lower, clopper_pearson_upper, proportion_difference,
    Proportion,
};
pub use sensitivity::{
    contributions, logistic, logistic_regression, spearman, standardised_regression, Logistic,
    Regression, LOGISTIC_RIDGE,
};
pub use sobol::{sobol_indices, SobolIndex, SobolIndices, BOOTSTRAP_RESAMPLES};
pub use verdict::{
    judge_probability_below, judge_quantile, min_samples_for_event_pass,
    min_samples_for_quantile_bound, min_samples_for_quantile_lower_bound, Judgement, Verdict,
    MAX_SAMPLES_NEEDED,
};
