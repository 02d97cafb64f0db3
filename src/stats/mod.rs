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

mod binomial;
mod descriptive;
mod importance;
mod interval;
mod sensitivity;
mod sobol;
mod verdict;

pub use descriptive::{
    capability, describe, quantile_interval, quantile_lower_bound, quantile_sorted,
    quantile_upper_bound, Capability, Describe, QuantileEstimate, REPORTED_QUANTILES,
};
pub use importance::{
    importance_estimate, judge_importance, WeightedProportion, MIN_EFFECTIVE_EVENTS,
};
pub use interval::{clopper_pearson, clopper_pearson_lower, clopper_pearson_upper, Proportion};
pub use sensitivity::{contributions, spearman, standardised_regression, Regression};
pub use sobol::{sobol_indices, SobolIndex, SobolIndices, BOOTSTRAP_RESAMPLES};
pub use verdict::{
    judge_probability_below, judge_quantile, min_samples_for_event_pass,
    min_samples_for_quantile_bound, min_samples_for_quantile_lower_bound, Judgement, Verdict,
    MAX_SAMPLES_NEEDED,
};
