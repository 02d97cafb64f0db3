//! From per-variant metrics to statistics and verdicts (DESIGN §3).
//!
//! Contract: [`analyse`] reduces a [`RunOutput`] to a [`Summary`]: per speed and metric
//! the distribution with distribution-free quantile intervals, event probabilities with
//! Clopper–Pearson intervals, capability against the criteria's limits, sensitivities of
//! each metric to each tolerance, and every criterion's verdict. Only variants with
//! status `ok` enter the statistics; the others are counted, and a criterion whose verdict
//! could change if every excluded variant had failed is INCONCLUSIVE, and so is one whose
//! deciding bound lies within the run's measured discretisation error of its limit
//! ([`crate::discretisation`], which integrates a few trains again at half the step).
//! The summary also lists the defaults in force ([`crate::defaults`]).
//!
//! With a `[rare_event]` proposal the variants are weighted (f/g): the estimated event's
//! probability is the importance-sampling estimate (`importance`, its `probability` left
//! out) and its criterion is judged from it; every other statistic is of the proposal's
//! sample, not of the tolerances, which `summary.json`'s `sampling.weighted` says (the
//! study admits no other criterion, see [`crate::study::design`]).

use serde::{Deserialize, Serialize};

use crate::metrics::registry::{self, MetricSpec, Scope};
use crate::metrics::{MetricKind, MetricLayout, Status};
use crate::pipeline::output::RunOutput;
use crate::stats::{self, Capability, Describe, Judgement, Proportion, Verdict};
use crate::study::{Criterion, CriterionTarget};

pub mod remedy;

/// Statistics of one metric at one speed.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct MetricSummary {
    /// Unit.
    pub unit: String,
    /// Kind.
    pub kind: MetricKind,
    /// Distribution (None when no ok variant has a finite value, and for an event: the
    /// quantiles of a 0/1 value say nothing its probability does not).
    #[serde(flatten)]
    pub describe: Option<Describe>,
    /// Ok variants in which the metric's event did not happen, so it has no value (a
    /// valve that never seated has no seating velocity): left out of the distribution,
    /// counted here, and judged as failing by every criterion on the metric.
    pub not_observed: usize,
    /// Probability that the event happened (event metrics only).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub probability: Option<Proportion>,
    /// Performance (Pp, Ppk) against the limits of the criteria on this metric.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub capability: Option<Capability>,
    /// Importance-sampling estimate of the event's probability (the `[rare_event]`
    /// event only; it replaces `probability`).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub importance: Option<stats::WeightedProportion>,
}

/// Sensitivity of one metric to one tolerance.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct InputSensitivity {
    /// Tolerance path, e.g. `valve.mass_g`.
    pub parameter: String,
    /// Spearman rank correlation.
    pub spearman: Option<f64>,
    /// Standardised regression coefficient.
    pub src: Option<f64>,
    /// Share of the linear model's explained variance, %.
    #[serde(with = "crate::stats::nan_as_null")]
    pub contribution_pct: f64,
    /// Event metrics: the logistic regression's slope, log-odds per standard deviation of
    /// the tolerance ([`stats::logistic_regression`]).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub log_odds_per_sd: Option<f64>,
}

/// Sensitivity of one metric: for a continuous or count metric the linear regression
/// (SRC) and Spearman ranks; for an event the same on the 0/1 outcome (a linear
/// probability model; the Spearman coefficient is then a rank-biserial correlation) and
/// a logistic regression.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct MetricSensitivity {
    /// R² of the linear regression on the standardised tolerances.
    pub r_squared: Option<f64>,
    /// Events: McFadden's pseudo-R² of the logistic regression.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub pseudo_r_squared: Option<f64>,
    /// Per tolerance.
    pub inputs: Vec<InputSensitivity>,
}

/// Everything at one speed.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct SpeedSummary {
    /// Camshaft speed, rpm.
    pub camshaft_rpm: f64,
    /// Engine speed, rpm (2 × camshaft).
    pub engine_rpm: f64,
    /// Integration step, s.
    pub step_s: f64,
    /// Steps per camshaft revolution.
    pub steps_per_revolution: usize,
    /// Variants with status ok.
    pub n_ok: usize,
    /// Variants that diverged.
    pub n_diverged: usize,
    /// Variants that could not be set up.
    pub n_failed: usize,
    /// Per metric.
    pub metrics: std::collections::BTreeMap<String, MetricSummary>,
    /// Per metric (events too: see [`MetricSensitivity`]).
    pub sensitivity: std::collections::BTreeMap<String, MetricSensitivity>,
    /// With `[sensitivity] method = "sobol"`: per metric (continuous and count metrics),
    /// the Sobol indices of each tolerance from the pick-freeze design.
    #[serde(default, skip_serializing_if = "std::collections::BTreeMap::is_empty")]
    pub sobol: std::collections::BTreeMap<String, MetricSobol>,
}

/// Sobol indices of one metric at one speed (`stats::sobol_indices` on the design).
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct MetricSobol {
    /// Tolerance paths, in the order of `inputs`.
    pub parameters: Vec<String>,
    /// The indices.
    #[serde(flatten)]
    pub indices: stats::SobolIndices,
}

/// The Sobol indices of every continuous or count metric at speed `si` (empty without a
/// design). A design variant that is not ok gives NaN and so leaves its row out.
fn sobol_at(out: &RunOutput, si: usize) -> std::collections::BTreeMap<String, MetricSobol> {
    let mut map = std::collections::BTreeMap::new();
    let Some(design) = &out.sobol else {
        return map;
    };
    let n = design.base as usize;
    let d = out.tolerances.len();
    let res = &design.results[si];
    if res.len() != (d + 2) * n {
        return map;
    }
    for (mi, def) in out.layout.metrics.iter().enumerate() {
        if def.kind == MetricKind::Event {
            continue;
        }
        let column = |k: usize| -> Vec<f64> {
            res[k * n..(k + 1) * n]
                .iter()
                .map(|r| {
                    if r.status == Status::Ok {
                        r.metrics[mi]
                    } else {
                        f64::NAN
                    }
                })
                .collect()
        };
        let f_ab: Vec<Vec<f64>> = (0..d).map(|i| column(2 + i)).collect();
        // Seeded by the study's seed and the metric: reproducible intervals.
        let seed = out.study.seed ^ (mi as u64).wrapping_mul(0x9e37_79b9_7f4a_7c15);
        if let Some(indices) =
            stats::sobol_indices(&column(0), &column(1), &f_ab, out.study.confidence, seed)
        {
            map.insert(
                def.name.clone(),
                MetricSobol {
                    parameters: out.tolerances.iter().map(|t| t.path.clone()).collect(),
                    indices,
                },
            );
        }
    }
    map
}

/// One criterion at one speed.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct CriterionAtSpeed {
    /// Camshaft speed, rpm.
    pub camshaft_rpm: f64,
    /// Engine speed, rpm (2 × camshaft).
    #[serde(default)]
    pub engine_rpm: f64,
    /// The judgement.
    #[serde(flatten)]
    pub judgement: Judgement,
    /// Variants excluded (diverged or failed) that could have changed the verdict.
    pub excluded: usize,
    /// Ok variants in which the judged metric was not observed (its event did not
    /// happen): judged as failing values, never as passing ones.
    pub not_observed: usize,
    /// Why a verdict the bounds decided is INCONCLUSIVE after all (the deciding bound lies
    /// within the estimated discretisation error of the limit: [`crate::discretisation`]).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub reason: Option<String>,
    /// Quantile criteria: the share of judged variants beyond the limit (not-observed
    /// ones counted as beyond), with its two-sided Clopper–Pearson interval at the
    /// criterion's confidence.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub out_of_spec: Option<Proportion>,
    /// Quantile criteria: the one-sided performance index against this limit,
    /// (USL − mean)/3sd or (mean − LSL)/3sd over the ok values (normal assumption).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub ppk: Option<f64>,
}

/// A criterion's verdict over its speeds.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct CriterionResult {
    /// The criterion as written.
    #[serde(flatten)]
    pub criterion: Criterion,
    /// FAIL if any speed fails; else INCONCLUSIVE if any is inconclusive; else PASS.
    pub verdict: Verdict,
    /// The speed that decides the verdict (the worst); NaN (`null`) without speeds.
    #[serde(with = "crate::stats::nan_as_null")]
    pub worst_camshaft_rpm: f64,
    /// The same in engine rpm (2 × camshaft).
    #[serde(default, with = "crate::stats::nan_as_null")]
    pub worst_engine_rpm: f64,
    /// Largest samples-needed over the inconclusive speeds.
    pub samples_needed: Option<u64>,
    /// Per speed.
    pub speeds: Vec<CriterionAtSpeed>,
    /// The first speed's reason for an INCONCLUSIVE the bounds alone did not give.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub reason: Option<String>,
    /// The tolerances that drive this criterion at its deciding speed, largest first
    /// (at most [`TOP_CONTRIBUTORS`]).
    #[serde(default)]
    pub contributors: Vec<Contributor>,
    /// For a FAIL or INCONCLUSIVE criterion: what would make it pass
    /// ([`remedy`]).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub remedy: Option<remedy::Remedy>,
}

/// How many tolerances a criterion lists as its drivers.
pub const TOP_CONTRIBUTORS: usize = 5;

/// One tolerance driving a criterion (from its metric's sensitivity at the deciding
/// speed).
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct Contributor {
    /// Tolerance path.
    pub parameter: String,
    /// Spearman rank correlation with the judged metric (events: with the 0/1 outcome).
    pub spearman: Option<f64>,
    /// Standardised regression coefficient.
    pub src: Option<f64>,
    /// Share of the linear model's explained variance, %.
    #[serde(with = "crate::stats::nan_as_null")]
    pub contribution_pct: f64,
    /// Events: log-odds per sd of the tolerance (logistic regression).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub log_odds_per_sd: Option<f64>,
}

/// The statistics of a run.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct Summary {
    /// Per speed.
    pub speeds: Vec<SpeedSummary>,
    /// Per criterion.
    pub criteria: Vec<CriterionResult>,
    /// FAIL if any criterion fails, else INCONCLUSIVE if any is, else PASS (PASS with no
    /// criteria is reported as INCONCLUSIVE: nothing was judged).
    pub overall_verdict: Verdict,
    /// Each variant's jump speed across the study's speeds (see [`crate::jump`]).
    pub jump_speed: Option<crate::jump::JumpSummary>,
    /// The run's own discretisation error per speed and metric ([`crate::discretisation`]).
    pub discretisation: crate::discretisation::Discretisation,
    /// Every key the study left out that took a default ([`crate::defaults`]).
    pub defaults_in_force: Vec<crate::defaults::DefaultInForce>,
}

fn ok_values(out: &RunOutput, speed: usize, metric: usize) -> Vec<f64> {
    out.results[speed]
        .iter()
        .filter(|r| r.status == Status::Ok)
        .map(|r| r.metrics[metric])
        .filter(|x| x.is_finite())
        .collect()
}

/// Ok variants at speed `speed` whose `metric` is not observed (NaN).
fn not_observed(out: &RunOutput, speed: usize, metric: usize) -> usize {
    out.results[speed]
        .iter()
        .filter(|r| r.status == Status::Ok && r.metrics[metric].is_nan())
        .count()
}

fn limits_for(criteria: &[Criterion], metric: &str) -> (Option<f64>, Option<f64>) {
    let mut lo = None;
    let mut hi = None;
    for c in criteria {
        if let CriterionTarget::Quantile { metric: m, .. } = &c.target {
            if m == metric {
                if c.below {
                    hi = Some(hi.map_or(c.limit, |h: f64| h.min(c.limit)));
                } else {
                    lo = Some(lo.map_or(c.limit, |l: f64| l.max(c.limit)));
                }
            }
        }
    }
    (lo, hi)
}

/// Reduces a run to its statistics.
pub fn analyse(out: &RunOutput) -> Summary {
    match analyse_polled(out, &|| Ok::<(), std::convert::Infallible>(())) {
        Ok(s) => s,
        Err(never) => match never {},
    }
}

/// [`analyse`], asking `poll` before each piece of the discretisation check's work and
/// stopping with its first error (the command line passes [`crate::interrupt::check`],
/// so that a Ctrl-C during the check stops the run as one during the chunks does).
///
/// # Errors
/// The first error `poll` returns.
pub fn analyse_polled<E: Send>(
    out: &RunOutput,
    poll: crate::discretisation::Poll<'_, E>,
) -> Result<Summary, E> {
    let layout = &out.layout;
    let conf = out.study.confidence;
    let tol_columns: Vec<Vec<f64>> = (0..out.tolerances.len())
        .map(|t| out.variants.iter().map(|v| v.draw.values[t]).collect())
        .collect();
    let speeds: Vec<SpeedSummary> = out
        .plans
        .iter()
        .enumerate()
        .map(|(si, plan)| {
            let res = &out.results[si];
            let ok_mask: Vec<bool> = res.iter().map(|r| r.status == Status::Ok).collect();
            let n_ok = ok_mask.iter().filter(|b| **b).count();
            let n_diverged = res.iter().filter(|r| r.status == Status::Diverged).count();
            let n_failed = res.iter().filter(|r| r.status == Status::Failed).count();
            let mut metrics = std::collections::BTreeMap::new();
            let mut sensitivity = std::collections::BTreeMap::new();
            let cols_ok: Vec<Vec<f64>> = tol_columns
                .iter()
                .map(|c| {
                    c.iter()
                        .zip(&ok_mask)
                        .filter(|(_, m)| **m)
                        .map(|(x, _)| *x)
                        .collect()
                })
                .collect();
            for (mi, def) in layout.metrics.iter().enumerate() {
                let values = ok_values(out, si, mi);
                let not_observed = not_observed(out, si, mi);
                // A 0/1 event has a probability, not a distribution worth quantiles.
                let describe = (def.kind != MetricKind::Event)
                    .then(|| stats::describe(&values, conf))
                    .flatten();
                let probability = (def.kind == MetricKind::Event).then(|| {
                    let events = values.iter().filter(|x| **x > 0.5).count() as u64;
                    stats::clopper_pearson(events, values.len() as u64, conf)
                });
                let importance = rare_event_estimate(out, si, &def.name, conf, false);
                let probability = probability.filter(|_| importance.is_none());
                let (lo, hi) = limits_for(&out.study.criteria, &def.name);
                let capability = describe
                    .as_ref()
                    .and_then(|d| stats::capability(d.mean, d.sd, lo, hi));
                metrics.insert(
                    def.name.clone(),
                    MetricSummary {
                        unit: def.unit.to_string(),
                        kind: def.kind,
                        describe,
                        not_observed,
                        probability: probability.flatten(),
                        capability,
                        importance,
                    },
                );
                if !out.tolerances.is_empty() {
                    let y: Vec<f64> = res
                        .iter()
                        .filter(|r| r.status == Status::Ok)
                        .map(|r| r.metrics[mi])
                        .collect();
                    let reg = stats::standardised_regression(&cols_ok, &y);
                    let src: Vec<Option<f64>> = reg
                        .as_ref()
                        .map_or(vec![None; out.tolerances.len()], |r| r.src.clone());
                    let contrib = stats::contributions(&src);
                    let logistic = (def.kind == MetricKind::Event)
                        .then(|| stats::logistic_regression(&cols_ok, &y))
                        .flatten();
                    let inputs = out
                        .tolerances
                        .iter()
                        .enumerate()
                        .map(|(t, tol)| InputSensitivity {
                            parameter: tol.path.clone(),
                            spearman: stats::spearman(&cols_ok[t], &y),
                            src: src[t],
                            contribution_pct: contrib[t],
                            log_odds_per_sd: logistic.as_ref().and_then(|l| l.coefficients[t]),
                        })
                        .collect();
                    sensitivity.insert(
                        def.name.clone(),
                        MetricSensitivity {
                            r_squared: reg.map(|r| r.r_squared),
                            pseudo_r_squared: logistic.map(|l| l.pseudo_r_squared),
                            inputs,
                        },
                    );
                }
            }
            SpeedSummary {
                camshaft_rpm: plan.camshaft_rpm,
                engine_rpm: 2.0 * plan.camshaft_rpm,
                step_s: plan.step,
                steps_per_revolution: plan.steps_per_revolution,
                n_ok,
                n_diverged,
                n_failed,
                metrics,
                sensitivity,
                sobol: sobol_at(out, si),
            }
        })
        .collect();

    let mut criteria = judge_criteria(out, &out.study.criteria);
    // Once the bounds are known, the trains that decide them are integrated again at half
    // the step; a verdict within that error of its limit becomes INCONCLUSIVE. Here, not
    // in the runner, so that a merged run (which passes only through here) gets the same.
    let checking = crate::pipeline::timing::phase("analysis: discretisation check");
    let discretisation = crate::discretisation::measure(out, &criteria, poll)?;
    drop(checking);
    crate::discretisation::apply(out, &mut criteria, &discretisation);
    for c in &mut criteria {
        drivers(out, &speeds, c);
    }
    let overall_verdict = if criteria.iter().any(|c| c.verdict == Verdict::Fail) {
        Verdict::Fail
    } else if criteria.is_empty() || criteria.iter().any(|c| c.verdict == Verdict::Inconclusive) {
        Verdict::Inconclusive
    } else {
        Verdict::Pass
    };
    Ok(Summary {
        speeds,
        criteria,
        overall_verdict,
        jump_speed: crate::jump::summarise(out),
        discretisation,
        defaults_in_force: crate::defaults::defaults_in_force(&out.study, &out.plans),
    })
}

/// Fills a judged criterion's `contributors` (from its metric's sensitivity at the
/// deciding speed) and, unless it passes, its `remedy`.
fn drivers(out: &RunOutput, speeds: &[SpeedSummary], c: &mut CriterionResult) {
    let Some(si) = out
        .plans
        .iter()
        .position(|p| (p.camshaft_rpm - c.worst_camshaft_rpm).abs() < 1e-9)
    else {
        return;
    };
    let metric = match &c.criterion.target {
        CriterionTarget::Probability { event } => event,
        CriterionTarget::Quantile { metric, .. } => metric,
    };
    if let Some(sens) = speeds[si].sensitivity.get(metric) {
        let mut v: Vec<Contributor> = sens
            .inputs
            .iter()
            .filter(|i| i.src.is_some() || i.spearman.is_some())
            .map(|i| Contributor {
                parameter: i.parameter.clone(),
                spearman: i.spearman,
                src: i.src,
                contribution_pct: i.contribution_pct,
                log_odds_per_sd: i.log_odds_per_sd,
            })
            .collect();
        v.sort_by(|a, b| {
            let key = |x: &Contributor| x.src.or(x.spearman).map_or(0.0, f64::abs);
            key(b).total_cmp(&key(a))
        });
        v.truncate(TOP_CONTRIBUTORS);
        c.contributors = v;
    }
    if c.verdict != Verdict::Pass {
        if let Some(at) = c
            .speeds
            .iter()
            .find(|s| (s.camshaft_rpm - c.worst_camshaft_rpm).abs() < 1e-9)
        {
            let j = Judgement {
                verdict: c.verdict,
                ..at.judgement.clone()
            };
            c.remedy = remedy::remedy(out, &c.criterion, si, &j);
        }
    }
}

/// The importance-sampling estimate of `event` at speed `si` when it is the
/// `[rare_event]` event; with `excluded_as_events`, the variants that are not ok count
/// as events with their weights (the pessimistic case), otherwise they are left out.
fn rare_event_estimate(
    out: &RunOutput,
    si: usize,
    event: &str,
    confidence: f64,
    excluded_as_events: bool,
) -> Option<stats::WeightedProportion> {
    let re = out.study.design.rare_event.as_ref()?;
    let mi = out.layout.index(event).filter(|_| re.event == event)?;
    let terms: Vec<(f64, bool)> = out.results[si]
        .iter()
        .zip(&out.variants)
        .filter_map(|(r, v)| match r.status {
            Status::Ok => Some((v.draw.weight, r.metrics[mi] > 0.5)),
            _ if excluded_as_events => Some((v.draw.weight, true)),
            _ => None,
        })
        .collect();
    stats::importance_estimate(&terms, confidence)
}

/// The verdict of each of `criteria` on the run (what [`analyse`] reports as `criteria`
/// when given the study's own), without the rest of the statistics: the rounds of
/// `samples = "auto"` judge them after every round, at their own confidence and at the
/// stopping confidence.
pub fn judge_criteria(out: &RunOutput, criteria: &[Criterion]) -> Vec<CriterionResult> {
    criteria.iter().map(|c| judge(out, c)).collect()
}

fn judge(out: &RunOutput, c: &Criterion) -> CriterionResult {
    let layout = &out.layout;
    let mut speeds = Vec::new();
    for (si, plan) in out.plans.iter().enumerate() {
        if !c.speeds_camshaft_rpm.is_empty()
            && !c
                .speeds_camshaft_rpm
                .iter()
                .any(|s| (s - plan.camshaft_rpm).abs() < 1e-9)
        {
            continue;
        }
        let excluded = out.results[si]
            .iter()
            .filter(|r| r.status != Status::Ok)
            .count();
        let (name, is_prob) = match &c.target {
            CriterionTarget::Probability { event } => (event, true),
            CriterionTarget::Quantile { metric, .. } => (metric, false),
        };
        let Some(mi) = layout.index(name) else {
            continue;
        };
        let values = ok_values(out, si, mi);
        // A variant whose metric was not observed cannot count as passing: it is judged
        // as an event (probability criteria) or as a value on the failing side of every
        // limit (quantile criteria).
        let unobserved = not_observed(out, si, mi);
        let weighted = rare_event_estimate(out, si, name, c.confidence, false)
            .zip(rare_event_estimate(out, si, name, c.confidence, true));
        let j = if let (true, Some((est, worst))) = (is_prob, weighted) {
            let j = stats::judge_importance(&est, c.limit, c.confidence);
            let w = stats::judge_importance(&worst, c.limit, c.confidence);
            if excluded > 0 && w.verdict != j.verdict {
                Judgement {
                    verdict: Verdict::Inconclusive,
                    ..j
                }
            } else {
                j
            }
        } else if is_prob {
            let events = values.iter().filter(|x| **x > 0.5).count() as u64 + unobserved as u64;
            let n = (values.len() + unobserved) as u64;
            let j = stats::judge_probability_below(events, n, c.limit, c.confidence);
            // Pessimistic: every excluded variant had the event.
            let worst = stats::judge_probability_below(
                events + excluded as u64,
                n + excluded as u64,
                c.limit,
                c.confidence,
            );
            if excluded > 0 && worst.verdict != j.verdict {
                Judgement {
                    verdict: Verdict::Inconclusive,
                    ..j
                }
            } else {
                j
            }
        } else {
            let CriterionTarget::Quantile { quantile, .. } = c.target else {
                unreachable!()
            };
            let bad = if c.below {
                f64::INFINITY
            } else {
                f64::NEG_INFINITY
            };
            let mut sorted = values.clone();
            sorted.extend(std::iter::repeat_n(bad, unobserved));
            sorted.sort_by(f64::total_cmp);
            let j = stats::judge_quantile(&sorted, quantile, c.limit, c.below, c.confidence);
            let mut worst = sorted.clone();
            worst.extend(std::iter::repeat_n(bad, excluded));
            worst.sort_by(f64::total_cmp);
            let wj = stats::judge_quantile(&worst, quantile, c.limit, c.below, c.confidence);
            if excluded > 0 && wj.verdict != j.verdict {
                Judgement {
                    verdict: Verdict::Inconclusive,
                    ..j
                }
            } else {
                j
            }
        };
        let (out_of_spec, ppk) = if is_prob {
            (None, None)
        } else {
            let beyond = values
                .iter()
                .filter(|v| {
                    if c.below {
                        **v > c.limit
                    } else {
                        **v < c.limit
                    }
                })
                .count()
                + unobserved;
            let share = stats::clopper_pearson(
                beyond as u64,
                (values.len() + unobserved) as u64,
                c.confidence,
            );
            let (lo, hi) = if c.below {
                (None, Some(c.limit))
            } else {
                (Some(c.limit), None)
            };
            let ppk = stats::describe(&values, c.confidence)
                .and_then(|d| stats::capability(d.mean, d.sd, lo, hi))
                .map(|x| x.ppk);
            (share, ppk)
        };
        speeds.push(CriterionAtSpeed {
            camshaft_rpm: plan.camshaft_rpm,
            engine_rpm: 2.0 * plan.camshaft_rpm,
            judgement: j,
            excluded,
            not_observed: unobserved,
            reason: None,
            out_of_spec,
            ppk,
        });
    }
    let rank = |v: Verdict| match v {
        Verdict::Fail => 2,
        Verdict::Inconclusive => 1,
        Verdict::Pass => 0,
    };
    let verdict = speeds
        .iter()
        .map(|s| s.judgement.verdict)
        .max_by_key(|v| rank(*v))
        .unwrap_or(Verdict::Inconclusive);
    let worst_camshaft_rpm = speeds
        .iter()
        .filter(|s| s.judgement.verdict == verdict)
        .max_by(|a, b| {
            let margin = |s: &CriterionAtSpeed| {
                let e = s.judgement.estimate;
                if c.below {
                    e - c.limit
                } else {
                    c.limit - e
                }
            };
            margin(a).total_cmp(&margin(b))
        })
        .map_or(f64::NAN, |s| s.camshaft_rpm);
    let samples_needed = speeds
        .iter()
        .filter(|s| s.judgement.verdict == Verdict::Inconclusive)
        .filter_map(|s| s.judgement.samples_needed)
        .max();
    CriterionResult {
        criterion: c.clone(),
        verdict,
        worst_camshaft_rpm,
        worst_engine_rpm: 2.0 * worst_camshaft_rpm,
        samples_needed,
        speeds,
        reason: None,
        contributors: Vec::new(),
        remedy: None,
    }
}

/// Format of `summary.json` (bumped when a field changes meaning): 2 writes quantiles as
/// named fields, Pp/Ppk for Cp/Cpk, and each criterion's contributors and remedy; 3 names
/// each metric's registry row (scope, template, element) and the model's cam contact, so
/// that a reader finds a column's meaning without matching its name.
pub const SUMMARY_FORMAT: u32 = 3;

/// Integration settings, as `summary.json` records them.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct IntegrationInfo {
    /// Method in words.
    pub method: String,
    /// `f64` or `f32`.
    pub precision: String,
    /// Revolutions per variant and speed.
    pub revolutions: u32,
    /// Leading revolutions discarded.
    pub settling_revolutions: u32,
    /// Highest natural frequency over the nominal train and the stiffest tolerance
    /// corner, Hz (what sizes the step).
    pub highest_natural_frequency_hz: Option<f64>,
    /// Lift above which the cam is on its event, mm.
    pub event_threshold_mm: Option<f64>,
}

/// One coordinate of the network.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct CoordinateInfo {
    /// Name (`valve`, `rocker`…).
    pub name: String,
    /// `translation` or `rotation`.
    pub kind: String,
}

/// The model as echoed in `summary.json`.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct ModelInfo {
    /// Topology name.
    pub topology: String,
    /// Coordinates.
    pub coordinates: Vec<CoordinateInfo>,
    /// Natural frequencies of the nominal seated train, Hz, ascending.
    pub natural_frequencies_hz: Vec<Option<f64>>,
    /// Static forces of every element at the seated equilibrium, N.
    #[serde(default)]
    pub equilibrium_forces_n: std::collections::BTreeMap<String, Option<f64>>,
    /// The cam contact (`crate::pipeline::histories::cam_contact_of`: the element with
    /// the cam-contact role, else the first monitored contact), whose forces the report
    /// shows first. `None` in a summary written before format 3.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub cam_contact: Option<String>,
}

/// One scattered parameter.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct ToleranceInfo {
    /// Path, e.g. `valve.mass_g`.
    pub parameter: String,
    /// Unit.
    pub unit: String,
    /// The distribution as sampled (`distribution`: normal | uniform | …).
    pub distribution: serde_json::Value,
    /// The distribution in words.
    pub description: String,
    /// As the study file writes it (`45 ± 0.9 (Cp 1.33)`, `mean 45, sd 0.3`).
    #[serde(default)]
    pub as_written: String,
    /// Nominal value.
    pub nominal: Option<f64>,
    /// Mean of the drawn values.
    pub sampled_mean: Option<f64>,
    /// Standard deviation of the drawn values.
    pub sampled_sd: Option<f64>,
}

/// One metric column.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct MetricInfo {
    /// Column name.
    pub name: String,
    /// Unit.
    pub unit: String,
    /// Kind.
    pub kind: MetricKind,
    /// Meaning.
    pub doc: String,
    /// The registry row the column is an instance of: its scope, which with
    /// [`MetricInfo::row`] names the row (`None` in a summary written before format 3).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub scope: Option<Scope>,
    /// The row's name template (`{c}_force_min_n`).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub row: Option<String>,
    /// The element a per-element row's column is of (`cam_contact`).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub element: Option<String>,
}

impl MetricInfo {
    /// The metric columns of `layout` as `summary.json` lists them, each with its row.
    pub fn of_layout(layout: &MetricLayout) -> Vec<MetricInfo> {
        layout
            .metrics
            .iter()
            .zip(&layout.columns)
            .map(|(m, c)| MetricInfo {
                name: m.name.clone(),
                unit: m.unit.to_string(),
                kind: m.kind,
                doc: m.doc.clone(),
                scope: Some(c.spec.scope),
                row: Some(c.spec.name.to_string()),
                element: c.spec.element_of(&m.name).map(str::to_string),
            })
            .collect()
    }

    /// The column's registry row: the one it was written with, or, for a summary written
    /// before format 3 (no row recorded), the row its name matches
    /// ([`registry::spec_of`], which cannot tell element scopes apart).
    pub fn spec(&self) -> Option<&'static MetricSpec> {
        match (self.scope, &self.row) {
            (Some(scope), Some(row)) => registry::row_of(scope, row),
            _ => registry::spec_of(&self.name),
        }
    }
}

/// What identifies the `variants.csv` a summary was made with.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct CsvRecord {
    /// Data rows.
    pub rows: u64,
    /// SHA-256, hexadecimal.
    pub sha256: String,
}

/// `summary.json`: the one type the analysis writes and the report, `compare` and the
/// merge read back (render, never recompute).
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct SummaryFile {
    /// Format number ([`SUMMARY_FORMAT`]).
    pub format: u32,
    /// valvetol version that wrote it.
    pub valvetol_version: String,
    /// Study name.
    pub study_name: String,
    /// Study file.
    pub study_file: String,
    /// Command line as invoked.
    pub command: String,
    /// The study file as JSON.
    #[serde(default)]
    pub study: serde_json::Value,
    /// `cpu`, `gpu` or `gpu+cpu`.
    pub backend: String,
    /// Device in words.
    pub device: String,
    /// Samples.
    pub samples: u64,
    /// Seed.
    pub seed: u64,
    /// The sampling plan (`crate::sampling::Sampler::describe`).
    #[serde(default)]
    pub sampling: Option<serde_json::Value>,
    /// Integration wall time, s.
    pub run_time_s: Option<f64>,
    /// What went wrong during the run and was recovered from.
    #[serde(default)]
    pub warnings: Vec<String>,
    /// Integration settings.
    pub integration: IntegrationInfo,
    /// Model.
    pub model: ModelInfo,
    /// Scattered parameters.
    pub tolerances: Vec<ToleranceInfo>,
    /// Metric columns.
    pub metrics: Vec<MetricInfo>,
    /// Per speed.
    pub speeds: Vec<SpeedSummary>,
    /// Criteria.
    pub criteria: Vec<CriterionResult>,
    /// The overall verdict.
    pub overall_verdict: Verdict,
    /// The jump speed across the speeds.
    #[serde(default)]
    pub jump_speed: Option<crate::jump::JumpSummary>,
    /// The run's own discretisation error.
    #[serde(default)]
    pub discretisation: Option<crate::discretisation::Discretisation>,
    /// Every key the study left out that took a default.
    #[serde(default)]
    pub defaults_in_force: Vec<crate::defaults::DefaultInForce>,
    /// With `samples = "auto"`: the rounds run (`crate::rounds::Rounds`).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub sampling_rounds: Option<serde_json::Value>,
    /// A merged run's shards (`crate::merge`).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub shards: Option<Vec<serde_json::Value>>,
    /// The `variants.csv` it was made with.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub variants_csv: Option<CsvRecord>,
    /// When the run finished (UTC, ISO 8601).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub finished_at_utc: Option<String>,
}

/// A tolerance as the study file writes it, from the file's own form (kept in the
/// study's echo): the drawing form `nominal ± tol` stays that, not the sd it implies.
fn as_written(out: &RunOutput, t: &crate::study::Tolerance) -> String {
    let (section, key) = t.path.split_once('.').unwrap_or(("", t.path.as_str()));
    let v = &out.study.echo[section][key];
    let g = |k: &str| v.get(k).and_then(serde_json::Value::as_f64);
    let unit = t.spec.unit;
    let mut s = match (
        g("nominal"),
        g("tol"),
        g("mean"),
        g("sd"),
        g("min"),
        g("max"),
    ) {
        (Some(n), Some(tol), ..) => {
            let mut s = format!("{n} ± {tol} {unit}");
            if let Some(cp) = g("cp") {
                s.push_str(&format!(" (Cp {cp})"));
            }
            if v.get("truncate").and_then(serde_json::Value::as_bool) == Some(false) {
                s.push_str(", not truncated");
            }
            s
        }
        (_, _, Some(m), Some(sd), ..) => format!("mean {m}, sd {sd} {unit} (normal)"),
        (.., Some(lo), Some(hi)) => match g("mode") {
            Some(mode) => format!("{lo} … {mode} … {hi} {unit} (triangular)"),
            None => format!("{lo} … {hi} {unit} (uniform)"),
        },
        _ => t.param.describe(unit),
    };
    match (g("lower"), g("upper")) {
        (None, None) => {}
        (l, u) => s.push_str(&format!(
            ", truncated to [{}, {}]",
            l.map_or("−∞".into(), |x| x.to_string()),
            u.map_or("∞".into(), |x| x.to_string())
        )),
    }
    s
}

fn mean_sd_of(v: &[f64]) -> (f64, f64) {
    let n = v.len().max(1) as f64;
    let m = v.iter().sum::<f64>() / n;
    let sd = if v.len() < 2 {
        0.0
    } else {
        (v.iter().map(|x| (x - m) * (x - m)).sum::<f64>() / (n - 1.0)).sqrt()
    };
    (m, sd)
}

impl SummaryFile {
    /// The summary of `out` as `summary.json` writes it, run by `command`; without the
    /// `variants_csv` record and the finishing time, which the writer adds.
    pub fn new(out: &RunOutput, summary: Summary, command: &str) -> SummaryFile {
        let model = &out.model;
        let tolerances = out
            .tolerances
            .iter()
            .enumerate()
            .map(|(i, t)| {
                let drawn: Vec<f64> = out.variants.iter().map(|v| v.draw.values[i]).collect();
                let (m, sd) = mean_sd_of(&drawn);
                ToleranceInfo {
                    parameter: t.path.clone(),
                    unit: t.spec.unit.to_string(),
                    distribution: serde_json::to_value(t.param).unwrap_or_default(),
                    description: t.param.describe(t.spec.unit),
                    as_written: as_written(out, t),
                    nominal: Some(t.param.nominal()),
                    sampled_mean: Some(m),
                    sampled_sd: Some(sd),
                }
            })
            .collect();
        SummaryFile {
            format: SUMMARY_FORMAT,
            valvetol_version: env!("CARGO_PKG_VERSION").into(),
            study_name: out.study.name.clone(),
            study_file: out.study.file.display().to_string(),
            command: command.into(),
            study: out.study.echo.clone(),
            backend: out.backend.clone(),
            device: out.device.clone(),
            samples: out.study.samples,
            seed: out.study.seed,
            sampling: Some(
                crate::sampling::Sampler::new(&out.study, &out.tolerances).describe(&out.study),
            ),
            run_time_s: Some(out.run_time_s),
            warnings: out.warnings.clone(),
            integration: IntegrationInfo {
                method: "classical RK4, fixed step, deviations from the kinematic motion".into(),
                precision: match out.backend.as_str() {
                    "cpu" => "f64",
                    "gpu" => "f32",
                    _ => "f32 on the GPU, f64 on the CPU after the fall-back",
                }
                .into(),
                revolutions: out.study.revolutions,
                settling_revolutions: out.study.settling_revolutions,
                highest_natural_frequency_hz: Some(model.highest_frequency_hz()),
                event_threshold_mm: Some(model.geometry.event_threshold * 1e3),
            },
            model: ModelInfo {
                topology: model.nominal.topology.clone(),
                coordinates: model
                    .nominal
                    .coordinates
                    .iter()
                    .map(|c| CoordinateInfo {
                        name: c.name.clone(),
                        kind: serde_json::to_value(c.kind)
                            .ok()
                            .and_then(|v| v.as_str().map(str::to_string))
                            .unwrap_or_default(),
                    })
                    .collect(),
                natural_frequencies_hz: model
                    .modes
                    .iter()
                    .map(|m| Some(m.frequency_hz).filter(|f| f.is_finite()))
                    .collect(),
                equilibrium_forces_n: model
                    .nominal
                    .elements
                    .iter()
                    .zip(&model.equilibrium.forces)
                    .map(|(e, f)| (e.name.clone(), Some(*f).filter(|f| f.is_finite())))
                    .collect(),
                cam_contact: crate::pipeline::histories::cam_contact_of(model, &out.layout),
            },
            tolerances,
            metrics: MetricInfo::of_layout(&out.layout),
            speeds: summary.speeds,
            criteria: summary.criteria,
            overall_verdict: summary.overall_verdict,
            jump_speed: summary.jump_speed,
            discretisation: Some(summary.discretisation),
            defaults_in_force: summary.defaults_in_force,
            sampling_rounds: out
                .rounds
                .as_ref()
                .and_then(|r| serde_json::to_value(r).ok()),
            shards: None,
            variants_csv: None,
            finished_at_utc: None,
        }
    }
}
