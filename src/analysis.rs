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

use serde::Serialize;

use crate::metrics::{MetricKind, Status};
use crate::pipeline::output::RunOutput;
use crate::stats::{self, Capability, Describe, Judgement, Proportion, Verdict};
use crate::study::{Criterion, CriterionTarget};

/// Statistics of one metric at one speed.
#[derive(Debug, Clone, Serialize)]
pub struct MetricSummary {
    /// Unit.
    pub unit: &'static str,
    /// Kind.
    pub kind: MetricKind,
    /// Distribution (None when no ok variant has a finite value).
    #[serde(flatten)]
    pub describe: Option<Describe>,
    /// Ok variants in which the metric's event did not happen, so it has no value (a
    /// valve that never seated has no seating velocity): left out of the distribution,
    /// counted here, and judged as failing by every criterion on the metric.
    pub not_observed: usize,
    /// Probability that the event happened (event metrics only).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub probability: Option<Proportion>,
    /// Capability against the limits of the criteria on this metric.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub capability: Option<Capability>,
    /// Importance-sampling estimate of the event's probability (the `[rare_event]`
    /// event only; it replaces `probability`).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub importance: Option<stats::WeightedProportion>,
}

/// Sensitivity of one metric to one tolerance.
#[derive(Debug, Clone, Serialize)]
pub struct InputSensitivity {
    /// Tolerance path, e.g. `valve.mass_g`.
    pub parameter: String,
    /// Spearman rank correlation.
    pub spearman: Option<f64>,
    /// Standardised regression coefficient.
    pub src: Option<f64>,
    /// Share of the linear model's explained variance, %.
    pub contribution_pct: f64,
}

/// Sensitivity of one metric.
#[derive(Debug, Clone, Serialize)]
pub struct MetricSensitivity {
    /// R² of the linear regression on the standardised tolerances.
    pub r_squared: Option<f64>,
    /// Per tolerance.
    pub inputs: Vec<InputSensitivity>,
}

/// Everything at one speed.
#[derive(Debug, Clone, Serialize)]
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
    /// Per metric (continuous and count metrics only).
    pub sensitivity: std::collections::BTreeMap<String, MetricSensitivity>,
    /// With `[sensitivity] method = "sobol"`: per metric (continuous and count metrics),
    /// the Sobol indices of each tolerance from the pick-freeze design.
    #[serde(skip_serializing_if = "std::collections::BTreeMap::is_empty")]
    pub sobol: std::collections::BTreeMap<String, MetricSobol>,
}

/// Sobol indices of one metric at one speed (`stats::sobol_indices` on the design).
#[derive(Debug, Clone, Serialize)]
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
    for (mi, def) in out.model.layout.metrics.iter().enumerate() {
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
#[derive(Debug, Clone, Serialize)]
pub struct CriterionAtSpeed {
    /// Camshaft speed, rpm.
    pub camshaft_rpm: f64,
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
    #[serde(skip_serializing_if = "Option::is_none")]
    pub reason: Option<String>,
}

/// A criterion's verdict over its speeds.
#[derive(Debug, Clone, Serialize)]
pub struct CriterionResult {
    /// The criterion as written.
    #[serde(flatten)]
    pub criterion: Criterion,
    /// FAIL if any speed fails; else INCONCLUSIVE if any is inconclusive; else PASS.
    pub verdict: Verdict,
    /// The speed that decides the verdict (the worst).
    pub worst_camshaft_rpm: f64,
    /// Largest samples-needed over the inconclusive speeds.
    pub samples_needed: Option<u64>,
    /// Per speed.
    pub speeds: Vec<CriterionAtSpeed>,
    /// The first speed's reason for an INCONCLUSIVE the bounds alone did not give.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub reason: Option<String>,
}

/// The statistics of a run.
#[derive(Debug, Clone, Serialize)]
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
    let layout = &out.model.layout;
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
                let describe = stats::describe(&values, conf);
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
                        unit: def.unit,
                        kind: def.kind,
                        describe,
                        not_observed,
                        probability: probability.flatten(),
                        capability,
                        importance,
                    },
                );
                if def.kind != MetricKind::Event && !out.tolerances.is_empty() {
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
                    let inputs = out
                        .tolerances
                        .iter()
                        .enumerate()
                        .map(|(t, tol)| InputSensitivity {
                            parameter: tol.path.clone(),
                            spearman: stats::spearman(&cols_ok[t], &y),
                            src: src[t],
                            contribution_pct: contrib[t],
                        })
                        .collect();
                    sensitivity.insert(
                        def.name.clone(),
                        MetricSensitivity {
                            r_squared: reg.map(|r| r.r_squared),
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
    let discretisation = crate::discretisation::measure(out, &criteria);
    crate::discretisation::apply(out, &mut criteria, &discretisation);
    let overall_verdict = if criteria.iter().any(|c| c.verdict == Verdict::Fail) {
        Verdict::Fail
    } else if criteria.is_empty() || criteria.iter().any(|c| c.verdict == Verdict::Inconclusive) {
        Verdict::Inconclusive
    } else {
        Verdict::Pass
    };
    Summary {
        speeds,
        criteria,
        overall_verdict,
        jump_speed: crate::jump::summarise(out),
        discretisation,
        defaults_in_force: crate::defaults::defaults_in_force(&out.study, &out.plans),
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
    let mi = out
        .model
        .layout
        .index(event)
        .filter(|_| re.event == event)?;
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
    let layout = &out.model.layout;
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
        speeds.push(CriterionAtSpeed {
            camshaft_rpm: plan.camshaft_rpm,
            judgement: j,
            excluded,
            not_observed: unobserved,
            reason: None,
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
        samples_needed,
        speeds,
        reason: None,
    }
}
