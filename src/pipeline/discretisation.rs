//! Every run measures its own discretisation error (issue 12, item 5).
//!
//! Contract: [`measure`] integrates, at every speed, a few trains again on the CPU backend
//! (f64) at the run's step h and at h/2 — the nominal train and, per criterion, the
//! variants that decide it (for a quantile criterion the order statistics at and next to
//! its deciding bound; for an event criterion the variants nearest the event's threshold
//! on a continuous margin metric, with and without the event) — and reports per metric
//! and speed the estimated error of the run's value. [`apply`] then turns a PASS or FAIL
//! whose deciding bound lies within that error of its limit into INCONCLUSIVE, with the
//! reason. The nominal train is also integrated at h/4 to observe the order of
//! convergence. Deterministic: the same run gives the same figures, whatever the backend
//! or how it was split into shards (the merge computes the same). After a run on the CPU
//! backend the variants' results at h are the run's own, which are the bits integrating
//! them again would give; only the nominal is integrated at h then.
//!
//! The error estimate. For a method of order p, m(h) = m* + C·hᵖ, so the error of the
//! run's value is |m(h) − m*| = |m(h) − m(h/2)| / (1 − 2⁻ᵖ). Fixed-step RK4 keeps p = 4
//! on smooth motion but drops to first order where a contact force switches on inside a
//! step (DESIGN §1, "Lessons"); the observed order of a metric can be lower still before
//! the asymptotic range. So p is taken as the order observed on the nominal train from
//! h, h/2 and h/4, p = log₂(|m(h) − m(h/2)| / |m(h/2) − m(h/4)|), but never above 1 and
//! never below 1/2: the factor 1/(1 − 2⁻ᵖ) is 2 at p = 1 (and overstates a fourth-order
//! metric's error by only 1.9×, the safe side) and at most 3.4 at p = ½. Where the
//! nominal shows no order (a metric exactly unchanged, or not observed) p = 1. An event
//! (0/1) cannot be differenced: its error is the number of checked variants whose event
//! changes between h and h/2, times the same factor, in events.
//!
//! Stopping: [`measure`] polls the caller's `poll` before each speed and before each of
//! its integrations (as a run polls between chunks), and returns the poll's error at the
//! first that fails, integrating nothing more; a Ctrl-C waits at most for the
//! integrations in flight.

use std::collections::BTreeMap;

use serde::{Deserialize, Serialize};

use crate::analysis::{CriterionAtSpeed, CriterionResult};
use crate::integrate::{self, PreparedVariant, VariantResult};
use crate::metrics::registry as metric;
use crate::metrics::{MetricKind, MetricLayout, Status};
use crate::model::plan::Excitation;
use crate::pipeline::output::RunOutput;
use crate::sampling::VariantDraw;
use crate::stats::{self, Verdict};
use crate::study::CriterionTarget;

/// Order statistics on each side of a quantile criterion's deciding bound that are
/// checked too (the bound's rank can pass to a neighbour when the step changes).
const QUANTILE_NEIGHBOURS: usize = 1;
/// Variants checked on each side of an event's threshold (with the event, without).
const EVENT_SIDE: usize = 2;
/// Lowest and highest order of convergence the error estimate assumes (module docs).
const ORDER_RANGE: (f64, f64) = (0.5, 1.0);

/// A train integrated again: the nominal (`variant` None) or a variant by index.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct CheckedTrain {
    /// Variant index (`variants.csv`), or None for the nominal train.
    pub variant: Option<u64>,
    /// Why it was checked (criterion names, `nominal`).
    pub reasons: Vec<String>,
    /// `ok` at both steps, else the status that stopped the comparison.
    pub status: String,
}

/// The estimated error of one metric at one speed.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct MetricError {
    /// Unit of `error` (for an event: `events`).
    pub unit: String,
    /// Estimated error of the run's value, largest over the checked trains; for an event
    /// the number of events that may change.
    #[serde(with = "crate::stats::nan_as_null")]
    pub error: f64,
    /// `error` relative to the nominal train's value at h (None where that is 0 or not
    /// observed).
    pub relative: Option<f64>,
    /// Largest |m(h) − m(h/2)| over the checked trains (for an event: trains whose event
    /// changed).
    #[serde(with = "crate::stats::nan_as_null")]
    pub half_step_change: f64,
    /// Order of convergence observed on the nominal train (None where it shows none).
    pub observed_order: Option<f64>,
    /// The factor 1/(1 − 2⁻ᵖ) applied (module docs).
    #[serde(with = "crate::stats::nan_as_null")]
    pub factor: f64,
    /// Trains whose metric was observed at one step and not at the other.
    pub observation_changes: usize,
    /// The train with the largest change (None: nominal).
    pub worst_variant: Option<u64>,
}

/// The discretisation check at one speed.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct SpeedDiscretisation {
    /// Camshaft speed, rpm.
    pub camshaft_rpm: f64,
    /// The run's step h, s.
    pub step_s: f64,
    /// The trains integrated again.
    pub trains: Vec<CheckedTrain>,
    /// Per metric.
    pub metrics: BTreeMap<String, MetricError>,
}

/// What [`measure`] found (summary.json's `discretisation`).
#[derive(Debug, Clone, Default, Serialize, Deserialize)]
pub struct Discretisation {
    /// How the figures were obtained, in words.
    pub method: String,
    /// Per speed of the run.
    pub speeds: Vec<SpeedDiscretisation>,
}

impl Discretisation {
    fn at(&self, rpm: f64) -> Option<&SpeedDiscretisation> {
        self.speeds
            .iter()
            .find(|s| (s.camshaft_rpm - rpm).abs() < 1e-9)
    }
}

/// What [`measure`] asks before each piece of work: `Err` stops it with that error.
pub type Poll<'a, E> = &'a (dyn Fn() -> Result<(), E> + Sync);

/// Integrates `trains` on the CPU over the table `exc`, with the host-derived metrics
/// filled in as the runner fills them; first asks `poll`.
fn integrate_polled<E>(
    out: &RunOutput,
    trains: &[PreparedVariant],
    exc: &Excitation,
    poll: Poll<'_, E>,
) -> Result<Vec<VariantResult>, E> {
    poll()?;
    Ok(integrate_at(out, trains, exc))
}

/// Integrates `trains` on the CPU over the table `exc`, with the host-derived metrics
/// filled in as the runner fills them.
fn integrate_at(
    out: &RunOutput,
    trains: &[PreparedVariant],
    exc: &Excitation,
) -> Vec<VariantResult> {
    let layout = &out.layout;
    let mut r = integrate::run_speed_cpu(trains, exc, layout, &|_| {});
    for (v, res) in trains.iter().zip(r.iter_mut()) {
        if res.status == Status::Ok {
            res.metrics[layout.safety_factor] = integrate::spring_safety_factor(&v.network, exc);
        }
    }
    r
}

/// The excitation tables at the step h of table `h` (the run's own: [`RunOutput::table`]),
/// at h/2 and at h/4. The other two are views on it ([`Excitation::refined`]), point for
/// point what building them would give. They evaluate the cam law only for the lifts of
/// the h/4 grid (about as long as building the table at h, measured) and, during the
/// runs, for the steps taken as substeps; and they hold no points of their own (but a
/// copy where a view re-marks its peak), against 1 + 2 + 4 tables' memory built.
fn tables(h: &Excitation) -> [Excitation; 3] {
    let [h2, h4] = <[Excitation; 2]>::try_from(h.refined(&[2, 4]))
        .unwrap_or_else(|_| unreachable!("two factors, two views"));
    [h.clone(), h2, h4]
}

/// The `trains` of `picks` (nominal first, then variants by position in
/// `out.variants`) at the run's own step at speed `si`. Where the run was integrated on
/// the CPU backend, a variant's result there is the run's own: [`integrate_at`] would
/// give its very bits again (the CPU integrator's results depend on the variant alone,
/// not on the block or its width; `tests::run_step_results_are_the_runs`), so only the
/// nominal train is integrated. After any other backend, all are.
fn at_run_step<E>(
    out: &RunOutput,
    si: usize,
    exc: &Excitation,
    picks: &[(Option<usize>, Vec<String>)],
    trains: &[PreparedVariant],
    poll: Poll<'_, E>,
) -> Result<Vec<VariantResult>, E> {
    let own: Option<Vec<VariantResult>> = (out.backend == "cpu")
        .then(|| {
            picks[1..]
                .iter()
                .map(|(p, _)| p.map(|i| out.results[si][i].clone()))
                .collect()
        })
        .flatten();
    match (picks[0].0, own) {
        (None, Some(own)) => {
            let mut r = integrate_polled(out, &trains[..1], exc, poll)?;
            r.extend(own);
            Ok(r)
        }
        _ => integrate_polled(out, trains, exc, poll),
    }
}

/// The nominal train as a prepared variant (no tolerances, no cam errors).
fn nominal_train(out: &RunOutput) -> PreparedVariant {
    PreparedVariant {
        draw: VariantDraw {
            index: u64::MAX,
            values: vec![],
            eccentricity_phase: 0.0,
            profile_phase: 0.0,
            weight: 1.0,
        },
        network: out.model.nominal.clone(),
        errors: Default::default(),
        initial_u: out.model.equilibrium.u.clone(),
        setup_error: None,
    }
}

/// Positions (in `out.variants`) of the ok variants at speed `si` with a finite value of
/// metric `mi`, sorted by it (ties by position).
fn ranked(out: &RunOutput, si: usize, mi: usize, ascending: bool) -> Vec<usize> {
    let res = &out.results[si];
    let mut v: Vec<usize> = (0..res.len())
        .filter(|&i| res[i].status == Status::Ok && res[i].metrics[mi].is_finite())
        .collect();
    v.sort_by(|&a, &b| {
        let o = res[a].metrics[mi].total_cmp(&res[b].metrics[mi]);
        if ascending {
            o
        } else {
            o.reverse()
        }
    });
    v
}

/// A continuous metric's column ranking variants by nearness to an event, and whether
/// small values are near.
type Margin = (usize, bool);

/// For the event in column `event`, the continuous metric that measures how near a
/// variant is to it, and whether small values are near: (rank of the variants with the
/// event, rank of those without). `X_loss` has the contact's smallest force (a loss is the
/// force reaching 0) and the loss duration (the shortest losses are the marginal ones);
/// the valve bounce has the largest lift after seating; the coil clash the peak clash
/// force and the spring's peak force (the most compressed springs are nearest solid).
///
/// Resolved through the layout, not by name: the event's column knows its registry row
/// and its instance, and the margins are that instance's columns of their rows, so a
/// margin is always the event's own element's (a name template such as
/// `{c}_force_min_n` is shared by several scopes' rows).
fn margins(layout: &MetricLayout, event: usize) -> (Option<Margin>, Option<Margin>) {
    let column = layout.columns[event];
    let of = |spec: &metric::MetricSpec, small_is_near: bool| {
        layout
            .column_of(spec, column.instance)
            .map(|c| (c, small_is_near))
    };
    let single = |spec: &metric::MetricSpec, small_is_near: bool| {
        layout.column_of(spec, 0).map(|c| (c, small_is_near))
    };
    if column.spec == metric::CONTACT_LOSS {
        (
            of(&metric::CONTACT_LOSS_DURATION, true),
            of(&metric::CONTACT_FORCE_MIN, true),
        )
    } else if column.spec == metric::VALVE_BOUNCE {
        (
            single(&metric::BOUNCE_HEIGHT, true),
            single(&metric::BOUNCE_HEIGHT, false),
        )
    } else if column.spec == metric::COIL_CLASH {
        (
            single(&metric::COIL_CLASH_FORCE_MAX, true),
            single(&metric::VALVE_SPRING_FORCE_MAX, false),
        )
    } else {
        (None, None)
    }
}

/// The variants (positions) that decide criterion `c` at speed `si`.
fn deciding(out: &RunOutput, si: usize, c: &CriterionResult, at: &CriterionAtSpeed) -> Vec<usize> {
    let layout = &out.layout;
    let res = &out.results[si];
    match &c.criterion.target {
        CriterionTarget::Quantile { metric, .. } => {
            let Some(mi) = layout.index(metric) else {
                return vec![];
            };
            let j = &at.judgement;
            // The bound that decided (or, undecided, the one nearest the limit).
            let bound = match (j.verdict, c.criterion.below) {
                (Verdict::Pass, true) | (Verdict::Fail, false) => j.bound_high,
                (Verdict::Pass, false) | (Verdict::Fail, true) => j.bound_low,
                _ => [j.bound_low, j.bound_high]
                    .into_iter()
                    .flatten()
                    .min_by(|a, b| (a - j.limit).abs().total_cmp(&(b - j.limit).abs())),
            };
            let order = ranked(out, si, mi, true);
            let Some(rank) =
                bound.and_then(|b| order.iter().position(|&i| res[i].metrics[mi] == b))
            else {
                return vec![];
            };
            let lo = rank.saturating_sub(QUANTILE_NEIGHBOURS);
            let hi = (rank + QUANTILE_NEIGHBOURS + 1).min(order.len());
            order[lo..hi].to_vec()
        }
        CriterionTarget::Probability { event } => {
            let Some(ei) = layout.index(event) else {
                return vec![];
            };
            let (with, without) = margins(layout, ei);
            let has = |i: usize| res[i].metrics[ei] > 0.5;
            let mut picked = Vec::new();
            for (side, want) in [(with, true), (without, false)] {
                let order: Vec<usize> = match side {
                    Some((mi, asc)) => ranked(out, si, mi, asc),
                    // No margin metric: the variants in index order.
                    None => (0..res.len())
                        .filter(|&i| res[i].status == Status::Ok)
                        .collect(),
                };
                picked.extend(
                    order
                        .into_iter()
                        .filter(|&i| has(i) == want)
                        .take(EVENT_SIDE),
                );
            }
            picked
        }
    }
}

/// Measures the run's discretisation error (module contract); `criteria` are the
/// verdicts of [`crate::analysis::judge_criteria`] on `out`.
///
/// # Errors
/// The first error `poll` returns (module docs, "Stopping").
pub fn measure<E: Send>(
    out: &RunOutput,
    criteria: &[CriterionResult],
    poll: Poll<'_, E>,
) -> Result<Discretisation, E> {
    let layout = &out.layout;
    let mut speeds = Vec::new();
    for (si, plan) in out.plans.iter().enumerate() {
        poll()?;
        // Trains: nominal first, then the deciding variants of each criterion here.
        let mut picks: Vec<(Option<usize>, Vec<String>)> = vec![(None, vec!["nominal".into()])];
        for c in criteria {
            let Some(at) = c
                .speeds
                .iter()
                .find(|s| (s.camshaft_rpm - plan.camshaft_rpm).abs() < 1e-9)
            else {
                continue;
            };
            for i in deciding(out, si, c, at) {
                match picks.iter_mut().find(|(p, _)| *p == Some(i)) {
                    Some((_, why)) => why.push(c.criterion.name.clone()),
                    None => picks.push((Some(i), vec![c.criterion.name.clone()])),
                }
            }
        }
        let trains: Vec<PreparedVariant> = picks
            .iter()
            .map(|(p, _)| p.map_or_else(|| nominal_train(out), |i| out.prepared(i)))
            .collect();
        let tabulating = super::timing::phase("analysis: check tables");
        let [exc_h, exc_h2, exc_h4] = tables(&out.table(si));
        drop(tabulating);
        // The three integrations are independent; each is one block or less, so run
        // side by side they keep both cores busy. The results do not depend on it.
        let integrating = super::timing::phase("analysis: check integrations");
        let ((at_h, at_h2), nominal_h4) = rayon::join(
            || {
                rayon::join(
                    || at_run_step(out, si, &exc_h, &picks, &trains, poll),
                    || {
                        let _t = super::timing::phase("analysis: check at h/2");
                        integrate_polled(out, &trains, &exc_h2, poll)
                    },
                )
            },
            || {
                let _t = super::timing::phase("analysis: check nominal at h/4");
                integrate_polled(out, &trains[..1], &exc_h4, poll)
            },
        );
        drop(integrating);
        drop((exc_h, exc_h2, exc_h4));
        let (at_h, at_h2, nominal_h4) = (at_h?, at_h2?, nominal_h4?);
        let index = |k: usize| picks[k].0.map(|i| out.variants[i].draw.index);
        let checked: Vec<CheckedTrain> = picks
            .iter()
            .enumerate()
            .map(|(k, (_, why))| CheckedTrain {
                variant: index(k),
                reasons: why.clone(),
                status: if at_h[k].status == Status::Ok && at_h2[k].status == Status::Ok {
                    "ok".into()
                } else {
                    format!(
                        "{} at h, {} at h/2",
                        at_h[k].status.as_str(),
                        at_h2[k].status.as_str()
                    )
                },
            })
            .collect();
        let mut metrics = BTreeMap::new();
        for (mi, def) in layout.metrics.iter().enumerate() {
            let (n0, n1, n2) = (
                at_h[0].metrics[mi],
                at_h2[0].metrics[mi],
                nominal_h4[0].metrics[mi],
            );
            let observed_order = ((n0 - n1).abs() > 0.0 && (n1 - n2).abs() > 0.0)
                .then(|| ((n0 - n1).abs() / (n1 - n2).abs()).log2())
                .filter(|p| p.is_finite());
            let p = observed_order.map_or(1.0, |p| p.clamp(ORDER_RANGE.0, ORDER_RANGE.1));
            let factor = 1.0 / (1.0 - 2f64.powf(-p));
            let mut change = 0.0f64;
            let mut worst = None;
            let mut observation_changes = 0;
            for (k, (rh, rh2)) in at_h.iter().zip(&at_h2).enumerate() {
                if rh.status != Status::Ok || rh2.status != Status::Ok {
                    continue;
                }
                let (a, b) = (rh.metrics[mi], rh2.metrics[mi]);
                if a.is_finite() != b.is_finite() {
                    observation_changes += 1;
                    continue;
                }
                let d = if def.kind == MetricKind::Event {
                    f64::from(u8::from((a > 0.5) != (b > 0.5)))
                } else {
                    (a - b).abs()
                };
                if d.is_finite() && d > change {
                    change = d;
                    worst = Some(index(k));
                }
            }
            let changes = if def.kind == MetricKind::Event {
                // Events that may change: every checked train whose event changed.
                at_h.iter()
                    .zip(&at_h2)
                    .filter(|(a, b)| {
                        a.status == Status::Ok
                            && b.status == Status::Ok
                            && (a.metrics[mi] > 0.5) != (b.metrics[mi] > 0.5)
                    })
                    .count() as f64
            } else {
                change
            };
            let error = factor * changes;
            metrics.insert(
                def.name.clone(),
                MetricError {
                    unit: if def.kind == MetricKind::Event {
                        "events".into()
                    } else {
                        def.unit.to_string()
                    },
                    error,
                    relative: (n0.is_finite() && n0 != 0.0).then(|| error / n0.abs()),
                    half_step_change: changes,
                    observed_order,
                    factor,
                    observation_changes,
                    worst_variant: worst.flatten(),
                },
            );
        }
        speeds.push(SpeedDiscretisation {
            camshaft_rpm: plan.camshaft_rpm,
            step_s: plan.step,
            trains: checked,
            metrics,
        });
    }
    Ok(Discretisation {
        method: "the nominal train and each criterion's deciding variants integrated again on the CPU (f64) at the \
                 run's step h and at h/2 (the nominal also at h/4); error of the run's value = |m(h) − m(h/2)| / (1 − 2^−p), \
                 p the order observed on the nominal clamped to [0.5, 1] (1 where none is observed); events: trains whose \
                 event changes, times the same factor"
            .into(),
        speeds,
    })
}

/// Turns each PASS or FAIL of `criteria` whose deciding bound lies within the estimated
/// discretisation error of its limit into INCONCLUSIVE, saying why, and recomputes each
/// criterion's verdict over its speeds. A quantile's bound is compared with the metric's
/// error; an event's with the bound it would have if that many events changed (the
/// `[rare_event]` event, judged from weighted draws, keeps its verdict: its error is
/// reported only).
pub fn apply(out: &RunOutput, criteria: &mut [CriterionResult], d: &Discretisation) {
    for c in criteria.iter_mut() {
        let crit = c.criterion.clone();
        for at in c.speeds.iter_mut() {
            let j = &at.judgement;
            if j.verdict == Verdict::Inconclusive {
                continue;
            }
            let Some(ds) = d.at(at.camshaft_rpm) else {
                continue;
            };
            let reason = match &crit.target {
                CriterionTarget::Quantile { metric, .. } => {
                    let Some(e) = ds.metrics.get(metric) else {
                        continue;
                    };
                    let bound = match (j.verdict, crit.below) {
                        (Verdict::Pass, true) | (Verdict::Fail, false) => j.bound_high,
                        _ => j.bound_low,
                    };
                    let Some(b) = bound else {
                        continue;
                    };
                    ((b - j.limit).abs() <= e.error).then(|| {
                        format!(
                            "within the estimated discretisation error {} {} of the limit (deciding bound {}, limit {}): halve step_us",
                            sig(e.error),
                            e.unit,
                            sig(b),
                            sig(j.limit)
                        )
                    })
                }
                CriterionTarget::Probability { event } => {
                    // The `[rare_event]` event is judged from weighted draws: a count of
                    // events that may change has no bound to move there.
                    let weighted = out
                        .study
                        .design
                        .rare_event
                        .as_ref()
                        .is_some_and(|r| &r.event == event);
                    let Some(e) = ds.metrics.get(event).filter(|_| !weighted) else {
                        continue;
                    };
                    let shift = e.error.ceil() as u64;
                    if shift == 0 {
                        continue;
                    }
                    let Some(si) = out
                        .plans
                        .iter()
                        .position(|p| (p.camshaft_rpm - at.camshaft_rpm).abs() < 1e-9)
                    else {
                        continue;
                    };
                    let Some(ei) = out.layout.index(event) else {
                        continue;
                    };
                    let values: Vec<f64> = out.results[si]
                        .iter()
                        .filter(|r| r.status == Status::Ok && r.metrics[ei].is_finite())
                        .map(|r| r.metrics[ei])
                        .collect();
                    let n = values.len() as u64;
                    let events = values.iter().filter(|x| **x > 0.5).count() as u64;
                    let moved = if j.verdict == Verdict::Pass {
                        (events + shift).min(n)
                    } else {
                        events.saturating_sub(shift)
                    };
                    let again = stats::judge_probability_below(moved, n, j.limit, j.confidence);
                    (again.verdict != j.verdict).then(|| {
                        format!(
                            "within the estimated discretisation error of the limit: {shift} event(s) may change with the step \
                             ({} of the checked variants near the threshold changed between h and h/2), and {moved} events in {n} \
                             would not decide it: halve step_us",
                            e.half_step_change
                        )
                    })
                }
            };
            if let Some(r) = reason {
                at.judgement.verdict = Verdict::Inconclusive;
                // More samples do not decide what a finer step must.
                at.judgement.samples_needed = None;
                at.reason = Some(r);
            }
        }
        let worst = c
            .speeds
            .iter()
            .map(|s| s.judgement.verdict)
            .max_by_key(|v| match v {
                Verdict::Fail => 2,
                Verdict::Inconclusive => 1,
                Verdict::Pass => 0,
            })
            .unwrap_or(Verdict::Inconclusive);
        if worst != c.verdict {
            c.verdict = worst;
            if let Some(s) = c.speeds.iter().find(|s| s.judgement.verdict == worst) {
                c.worst_camshaft_rpm = s.camshaft_rpm;
            }
        }
        c.reason = c.speeds.iter().find_map(|s| s.reason.clone());
    }
}

/// Four significant digits, as the report writes them.
fn sig(x: f64) -> String {
    if x == 0.0 || !x.is_finite() {
        return format!("{x}");
    }
    let digits = (3 - x.abs().log10().floor() as i32).max(0) as usize;
    format!("{x:.digits$}")
}

#[cfg(test)]
mod tests {
    //! The results at the run's step that [`measure`] takes from a CPU run are, bit for
    //! bit, those it would get by integrating the trains again; an event's margins are
    //! its own element's columns.

    use super::*;
    use crate::model::plan::SpeedPlan;

    /// A CPU run of `file` with `samples` variants over two revolutions.
    fn short_run(file: &str, samples: u64) -> RunOutput {
        let path = std::path::PathBuf::from(env!("CARGO_MANIFEST_DIR"))
            .join("studies")
            .join(file);
        let text = std::fs::read_to_string(&path).unwrap();
        let mut study = crate::study::Study::parse(&text, &path).unwrap();
        study.samples = samples;
        study.revolutions = 2;
        study.settling_revolutions = 1;
        crate::runner::run(study, &|_, _| {}).unwrap()
    }

    /// Every variant of a CPU run of `file` (`samples` of them, two revolutions), checked
    /// by [`at_run_step`] against [`integrate_at`] of the same trains.
    fn check(file: &str, samples: u64) {
        let out = short_run(file, samples);
        assert_eq!(out.backend, "cpu", "{file}: the run is on the CPU backend");
        for (si, plan) in out.plans.iter().enumerate() {
            // The nominal, then every variant the run integrated: the trains fall into
            // other blocks (and block widths) than in the run.
            let picks: Vec<(Option<usize>, Vec<String>)> = std::iter::once((None, vec![]))
                .chain(
                    (0..out.variants.len())
                        .filter(|&i| out.variants[i].setup_error.is_none())
                        .map(|i| (Some(i), vec![])),
                )
                .collect();
            assert!(picks.len() > 1, "{file}: some variant is checked");
            let trains: Vec<PreparedVariant> = picks
                .iter()
                .map(|(p, _)| p.map_or_else(|| nominal_train(&out), |i| out.prepared(i)))
                .collect();
            let exc = out.model.excitation(plan, out.study.profile_error_order);
            let reused =
                at_run_step(&out, si, &exc, &picks, &trains, &|| Ok::<(), ()>(())).unwrap();
            let again = integrate_at(&out, &trains, &exc);
            assert_eq!(reused.len(), again.len());
            for (k, (a, b)) in reused.iter().zip(&again).enumerate() {
                assert_eq!(a.status, b.status, "{file}: train {k}'s status");
                let bits = |r: &VariantResult| -> Vec<u64> {
                    r.metrics.iter().map(|m| m.to_bits()).collect()
                };
                assert_eq!(bits(a), bits(b), "{file}: train {k}'s metric bits");
            }
        }
    }

    #[test]
    fn run_step_results_are_the_runs() {
        // 11 variants: the run's blocks are 8 and 3, the check's 8 and 4 (nominal first).
        check("seed000_profile_error.toml", 11);
        // One variant: the run integrates it in a one-lane block, the check in a full one.
        check("seed001_rotation.toml", 1);
    }

    /// A poll that refuses stops the check there with its error: the speed's own poll
    /// passes, the first integration's is refused, and nothing more is asked (one speed:
    /// its poll and at most its three integrations' polls, which run side by side). A
    /// poll that always passes gives every speed.
    #[test]
    fn a_refusing_poll_stops_the_check() {
        use std::sync::atomic::{AtomicUsize, Ordering};
        let out = short_run("seed000_profile_error.toml", 4);
        assert_eq!(out.plans.len(), 1, "one speed");
        let criteria = crate::analysis::judge_criteria(&out, &out.study.criteria);
        let asked = AtomicUsize::new(0);
        let refuse_after_first = || match asked.fetch_add(1, Ordering::SeqCst) {
            0 => Ok(()),
            _ => Err("stop"),
        };
        let stopped = measure(&out, &criteria, &refuse_after_first);
        assert_eq!(stopped.err(), Some("stop"));
        let n = asked.load(Ordering::SeqCst);
        assert!((2..=4).contains(&n), "{n} polls");
        let full = measure(&out, &criteria, &|| Ok::<(), ()>(())).unwrap();
        assert_eq!(full.speeds.len(), 1);
    }

    /// The check's tables at h/2 and h/4, views on the run's table at h, are point for
    /// point the tables a run would build at those steps, on every shipped study at each
    /// of its speeds (the gas column included; `plan::tests::assert_same_table`). Exact equality: the check's runs at h/2 and h/4 must be the
    /// runs over the built tables, and its run at h the run's own, bit for bit
    /// (`run_step_results_are_the_runs`).
    #[test]
    fn the_checks_tables_are_the_tables_built_at_their_step() {
        let dir = std::path::PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("studies");
        let mut files: Vec<_> = std::fs::read_dir(&dir)
            .unwrap()
            .map(|e| e.unwrap().path())
            .filter(|p| p.extension().is_some_and(|x| x == "toml"))
            .collect();
        files.sort();
        assert!(files.len() >= 10, "the shipped studies are found");
        let mut gas = 0;
        for path in &files {
            let text = std::fs::read_to_string(path).unwrap();
            let study = crate::study::Study::parse(&text, path).unwrap();
            let model = crate::model::Model::new(&study).unwrap();
            let order = study.profile_error_order;
            for plan in crate::runner::plans(&study, &model).unwrap() {
                // A coarse grid of its own (a few hundred steps a revolution) keeps the
                // test fast; the identity does not depend on the grid's size.
                let plan = SpeedPlan {
                    steps_per_revolution: 360,
                    step: 2.0 * std::f64::consts::PI / plan.omega / 360.0,
                    ..plan
                };
                let [h, h2, h4] = tables(&model.excitation(&plan, order));
                for (table, k) in [&h, &h2, &h4].into_iter().zip([1, 2, 4]) {
                    let built = model.excitation(&plan.refined(k), order);
                    let name = format!("{} at {} rpm, h/{k}", path.display(), plan.camshaft_rpm);
                    crate::model::plan::tests::assert_same_table(table, &built, &name);
                    gas += usize::from(built.points.iter().any(|p| p.gas_pressure != 0.0));
                }
            }
        }
        assert!(gas > 0, "a study with a gas load is among them");
    }

    #[test]
    #[should_panic(expected = "refines by 1, 2 or 4")]
    fn a_table_is_refined_only_by_a_power_of_two_up_to_the_substeps() {
        let m = model("seed003_direct_acting_na.toml");
        let plan = SpeedPlan {
            camshaft_rpm: 1000.0,
            omega: 1000.0 * std::f64::consts::TAU / 60.0,
            steps_per_revolution: 90,
            step: 1e-5,
            revolutions: 1,
            settling_revolutions: 0,
            theta_start: m.theta_start,
        };
        m.excitation(&plan, 3).refined(&[3]);
    }

    fn layout_of(file: &str) -> MetricLayout {
        let path = std::path::PathBuf::from(env!("CARGO_MANIFEST_DIR"))
            .join("studies")
            .join(file);
        let text = std::fs::read_to_string(&path).expect("shipped study");
        let study = crate::study::Study::parse(&text, &path).expect("study parses");
        let model = crate::model::Model::new(&study).expect("model");
        MetricLayout::for_study(&study, &model).expect("layout")
    }

    fn model(file: &str) -> crate::model::Model {
        let path = std::path::PathBuf::from(env!("CARGO_MANIFEST_DIR"))
            .join("studies")
            .join(file);
        let text = std::fs::read_to_string(&path).expect("shipped study");
        let study = crate::study::Study::parse(&text, &path).expect("study parses");
        crate::model::Model::new(&study).expect("model")
    }

    /// Each event's margins are the columns of the event's own instance and of the rows
    /// the contract names, on trains with several contacts, coil gaps, drive contacts
    /// and a lash adjuster (whose `{c}_force_min_n` shares the contacts' template).
    #[test]
    fn the_margins_of_an_event_are_its_own_elements_columns() {
        let mut losses = 0;
        for file in [
            "seed000_healthy.toml",
            "seed001_direct_acting_hla.toml",
            "seed002_desmodromic_medium.toml",
            "seed004_finger_follower.toml",
            "pushrod_ohv_example.toml",
        ] {
            let layout = layout_of(file);
            for (ei, c) in layout.columns.iter().enumerate() {
                let (with, without) = margins(&layout, ei);
                let name = &layout.metrics[ei].name;
                if c.spec == metric::CONTACT_LOSS {
                    let element = metric::CONTACT_LOSS.element_of(name).expect("a contact");
                    let (d, f) = (with.expect("duration").0, without.expect("force").0);
                    assert_eq!(layout.columns[d].spec, metric::CONTACT_LOSS_DURATION);
                    assert_eq!(layout.columns[f].spec, metric::CONTACT_FORCE_MIN);
                    assert_eq!(layout.columns[d].instance, c.instance, "{file}: {name}");
                    assert_eq!(layout.columns[f].instance, c.instance, "{file}: {name}");
                    assert_eq!(
                        layout.metrics[f].name,
                        metric::CONTACT_FORCE_MIN.of(element)
                    );
                    assert_eq!(with.map(|m| m.1), Some(true));
                    losses += 1;
                } else if c.spec == metric::VALVE_BOUNCE {
                    let h = layout.column_of(&metric::BOUNCE_HEIGHT, 0);
                    assert_eq!(
                        (with, without),
                        (h.map(|h| (h, true)), h.map(|h| (h, false)))
                    );
                } else if c.spec.kind != MetricKind::Event {
                    assert_eq!((with, without), (None, None), "{file}: {name}");
                }
            }
        }
        assert!(losses >= 8, "{losses} contact-loss events");
    }
}
