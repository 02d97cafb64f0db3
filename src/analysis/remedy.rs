//! What to change for a criterion that does not pass: which tolerance to tighten, or
//! which nominal to move, and by how much, estimated from the sampled variants.
//!
//! Contract: [`remedy`] takes a FAIL or INCONCLUSIVE criterion at its deciding speed and
//! fits a response surface to the variants already integrated there — a linear
//! regression of the judged metric on the tolerances (its R² stated) for a quantile
//! criterion, a logistic regression of the 0/1 event ([`stats::logistic_regression`],
//! its McFadden pseudo-R² stated) for a probability criterion. A change to one tolerance
//! is then applied to every sampled variant through the fitted slope, keeping each
//! variant's residual (so the scatter the surface does not explain stays), and the
//! criterion is judged again on that changed sample exactly as the run judged it, at the
//! run's sample size: the smallest change that gives PASS is reported. Two changes per
//! driving tolerance: tighten its spread about its nominal (factor k of the spread), or
//! move its nominal (shift Δ in the study's unit). A change that takes the variants past
//! the sampled range is flagged `extrapolated`. Each change comes with the
//! `valvetol run … --set` arguments that write it into the study, so the suggestion can
//! be verified by a run; the estimate is a model's, the verdict is the new run's.
//!
//! When no change can give a PASS at the run's sample size (zero events in N variants
//! still bound the probability at ≈ 3/N; a quantile bound that needs more order
//! statistics than the sample has), the remedy says that more samples are needed instead.

use serde::{Deserialize, Serialize};

use crate::metrics::Status;
use crate::runner::RunOutput;
use crate::stats::{self, Verdict};
use crate::study::{Criterion, CriterionTarget};

/// How many driving tolerances get a suggested change.
pub const REMEDY_TOLERANCES: usize = 3;

/// What would make a criterion pass.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct Remedy {
    /// The speed the changes are estimated at (the criterion's deciding speed), camshaft rpm.
    pub camshaft_rpm: f64,
    /// The same, engine rpm.
    pub engine_rpm: f64,
    /// The response surface in words.
    pub model: String,
    /// Its goodness of fit: R² (linear) or McFadden's pseudo-R² (logistic).
    pub fit: Option<f64>,
    /// `R²` or `pseudo-R²`.
    pub fit_name: String,
    /// True when no change can show a PASS at the run's sample size: more samples are
    /// needed first ([`Remedy::samples_needed`]).
    pub samples_only: bool,
    /// Samples estimated to decide (from the judgement), when known.
    pub samples_needed: Option<u64>,
    /// Suggested changes, most effective tolerance first.
    pub actions: Vec<Action>,
    /// What else the reader should know, in words.
    pub note: String,
}

/// Which kind of change.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum ActionKind {
    /// Narrow the spread about the nominal.
    Tighten,
    /// Move the nominal (the whole distribution).
    MoveNominal,
}

/// One suggested change to one tolerance.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct Action {
    /// Tolerance path.
    pub parameter: String,
    /// Its unit.
    pub unit: String,
    /// Which change.
    pub kind: ActionKind,
    /// True when the change gives a PASS on the changed sample; false when even the
    /// largest change tried does not (tightening to no spread at all, or moving the
    /// nominal by ten standard deviations).
    pub passes: bool,
    /// Tighten: the new spread as a fraction of the present one.
    pub spread_factor: Option<f64>,
    /// Move: the shift of the nominal, in the tolerance's unit.
    pub shift: Option<f64>,
    /// The nominal now.
    pub nominal: f64,
    /// The tolerance as the study would then write it.
    pub proposed: String,
    /// The judged quantity (quantile or probability) on the changed sample.
    #[serde(with = "crate::stats::nan_as_null")]
    pub predicted_estimate: f64,
    /// The deciding bound on the changed sample.
    pub predicted_bound: Option<f64>,
    /// The change takes variants beyond the range that was sampled.
    pub extrapolated: bool,
    /// `--set` arguments that write the change into the study.
    pub set: Vec<String>,
}

/// A change applied to one tolerance column: the new value of each variant's draw.
enum Change {
    Scale(f64),
    Shift(f64),
}

fn apply(x: f64, centre: f64, change: &Change) -> f64 {
    match change {
        Change::Scale(k) => centre + k * (x - centre),
        Change::Shift(d) => x + d,
    }
}

/// The judgement of the criterion on a changed sample.
struct Judge<'a> {
    c: &'a Criterion,
    /// Tolerance values per ok row (study units), row-major.
    x: Vec<Vec<f64>>,
    /// Judged metric per ok row (NaN: not observed).
    y: Vec<f64>,
    /// Rows excluded (diverged, failed): counted as failing like the run's worst case
    /// only where the run's verdict did so; here they are left out, as the estimate is.
    centres: Vec<f64>,
    linear: Option<(Vec<f64>, f64)>,
    logistic: Option<stats::Logistic>,
}

impl Judge<'_> {
    fn judge(&self, t: usize, change: &Change) -> stats::Judgement {
        let c = self.c;
        match &c.target {
            CriterionTarget::Quantile { quantile, .. } => {
                let (slopes, _) = self.linear.as_ref().expect("linear model");
                let bad = if c.below {
                    f64::INFINITY
                } else {
                    f64::NEG_INFINITY
                };
                let mut v: Vec<f64> = self
                    .x
                    .iter()
                    .zip(&self.y)
                    .map(|(row, y)| {
                        if y.is_nan() {
                            bad
                        } else {
                            y + slopes[t] * (apply(row[t], self.centres[t], change) - row[t])
                        }
                    })
                    .collect();
                v.sort_by(f64::total_cmp);
                stats::judge_quantile(&v, *quantile, c.limit, c.below, c.confidence)
            }
            CriterionTarget::Probability { .. } => {
                let l = self.logistic.as_ref().expect("logistic model");
                let mut expected = 0.0;
                for (row, y) in self.x.iter().zip(&self.y) {
                    if y.is_nan() {
                        expected += 1.0;
                        continue;
                    }
                    let mut r = row.clone();
                    r[t] = apply(row[t], self.centres[t], change);
                    expected += l.probability(&r);
                }
                let n = self.y.len() as u64;
                let events = (expected.round() as u64).min(n);
                // The verdict from the nearest whole count; the estimate the model's own
                // (a fraction of an event is what a bigger run would see).
                stats::Judgement {
                    estimate: expected / n.max(1) as f64,
                    ..stats::judge_probability_below(events, n, c.limit, c.confidence)
                }
            }
        }
    }
}

fn deciding_bound(c: &Criterion, j: &stats::Judgement) -> Option<f64> {
    if c.below {
        j.bound_high
    } else {
        j.bound_low
    }
}

/// Rounds `x` to 3 significant digits of `scale`, towards `up` (true: away from zero).
fn round_to(x: f64, scale: f64, up: bool) -> f64 {
    if !(scale.is_finite() && scale > 0.0 && x.is_finite()) {
        return x;
    }
    let step = 10f64.powf((scale.log10()).floor() - 2.0);
    let q = x / step;
    let r = if up == (x >= 0.0) {
        q.ceil()
    } else {
        q.floor()
    };
    let v = r * step;
    // Print without binary noise (0.30000000000000004).
    let decimals = (-(step.log10().floor())).max(0.0) as usize;
    format!("{v:.decimals$}").parse().unwrap_or(v)
}

/// The `--set` arguments and the written form of a tolerance after `change`, from the
/// study's own form of it (its echo).
fn proposal(out: &RunOutput, t: usize, change: &Change, scale: f64) -> (Vec<String>, String) {
    let tol = &out.tolerances[t];
    let (section, key) = tol.path.split_once('.').unwrap_or(("", tol.path.as_str()));
    let v = &out.study.echo[section][key];
    let g = |k: &str| v.get(k).and_then(serde_json::Value::as_f64);
    let unit = tol.spec.unit;
    let centre = tol.param.nominal();
    let mut set = Vec::new();
    let mut put = |k: &str, x: f64| set.push(format!("{}.{k}={x}", tol.path));
    let written = match change {
        Change::Scale(k) => {
            if let (Some(n), Some(tl)) = (g("nominal"), g("tol")) {
                let new = round_to(tl * k, tl, false);
                put("tol", new);
                format!("{n} ± {new} {unit}")
            } else if let (Some(m), Some(sd)) = (g("mean"), g("sd")) {
                let new = round_to(sd * k, sd, false);
                put("sd", new);
                format!("mean {m}, sd {new} {unit}")
            } else if let (Some(lo), Some(hi)) = (g("min"), g("max")) {
                let nlo = round_to(centre - k * (centre - lo), hi - lo, true);
                let nhi = round_to(centre + k * (hi - centre), hi - lo, false);
                put("min", nlo);
                put("max", nhi);
                if let Some(mode) = g("mode") {
                    format!("{nlo} … {mode} … {nhi} {unit}")
                } else {
                    format!("{nlo} … {nhi} {unit}")
                }
            } else {
                format!("spread × {}", round_to(*k, 1.0, false))
            }
        }
        Change::Shift(d) => {
            let d = round_to(*d, scale, true);
            let mut shifted = |k: &str| -> Option<f64> {
                let x = g(k)?;
                let new = round_to(x + d, scale.max(x.abs() * 1e-3), d > 0.0);
                put(k, new);
                Some(new)
            };
            let w = if let (Some(n), Some(tl)) = (shifted("nominal"), g("tol")) {
                format!("{n} ± {tl} {unit}")
            } else if let (Some(m), Some(sd)) = (shifted("mean"), g("sd")) {
                format!("mean {m}, sd {sd} {unit}")
            } else {
                let lo = shifted("min");
                let mode = shifted("mode");
                let hi = shifted("max");
                match (lo, mode, hi) {
                    (Some(lo), Some(m), Some(hi)) => format!("{lo} … {m} … {hi} {unit}"),
                    (Some(lo), None, Some(hi)) => format!("{lo} … {hi} {unit}"),
                    _ => format!("nominal {} {unit}", centre + d),
                }
            };
            shifted("lower");
            shifted("upper");
            w
        }
    };
    (set, written)
}

/// Largest k in [0, 1] (tighten) or smallest |Δ| (move) that passes, by bisection on a
/// change that is monotone in its size; `None` when the largest change tried fails.
fn smallest_passing(
    pass: &dyn Fn(f64) -> bool,
    lo: f64,
    hi: f64,
    passes_at_hi: bool,
) -> Option<f64> {
    if !passes_at_hi {
        return None;
    }
    let (mut ok, mut bad) = (hi, lo);
    for _ in 0..40 {
        let mid = 0.5 * (ok + bad);
        if pass(mid) {
            ok = mid;
        } else {
            bad = mid;
        }
    }
    Some(ok)
}

/// What would make criterion `c` (judged `verdict` with the judgement `deciding` at
/// speed index `si`) pass; `None` for a PASS or where no model can be fitted.
pub fn remedy(
    out: &RunOutput,
    c: &Criterion,
    si: usize,
    deciding: &stats::Judgement,
) -> Option<Remedy> {
    if deciding.verdict == Verdict::Pass || out.tolerances.is_empty() {
        return None;
    }
    let plan = &out.plans[si];
    let (x, y) = ok_sample(out, c, si)?;
    let n = y.len();
    let d = out.tolerances.len();
    let columns: Vec<Vec<f64>> = (0..d).map(|t| x.iter().map(|r| r[t]).collect()).collect();
    let centres: Vec<f64> = out.tolerances.iter().map(|t| t.param.nominal()).collect();
    let best = best_possible(c, n);
    let base = Remedy {
        camshaft_rpm: plan.camshaft_rpm,
        engine_rpm: 2.0 * plan.camshaft_rpm,
        model: String::new(),
        fit: None,
        fit_name: String::new(),
        samples_only: false,
        samples_needed: deciding.samples_needed,
        actions: Vec::new(),
        note: String::new(),
    };
    let more_samples = more_samples_note(c, n, &best);
    let mut surface = Surface {
        out,
        judge: Judge {
            c,
            x,
            y,
            centres,
            linear: None,
            logistic: None,
        },
        columns,
        is_prob: matches!(c.target, CriterionTarget::Probability { .. }),
        pass_possible: best.verdict == Verdict::Pass,
    };
    if !surface.pass_possible && surface.safe(deciding) {
        return Some(Remedy {
            samples_only: true,
            note: format!("the estimate is already on the safe side of the limit; {more_samples}"),
            ..base
        });
    }
    let fitted = surface.fit()?;
    let actions = surface.actions(&fitted.effects);
    let note = surface.note(&fitted, &actions, plan.camshaft_rpm, &more_samples);
    Some(Remedy {
        model: fitted.model.into(),
        fit: Some(fitted.fit),
        fit_name: fitted.fit_name.into(),
        actions,
        note,
        ..base
    })
}

/// The sample the surface is fitted to, from the ok variants at speed index `si`: their
/// tolerance draws (one row per variant, study units) and their judged metric; `None`
/// when the metric is unknown or there are fewer than (tolerances + 3) ok variants.
fn ok_sample(out: &RunOutput, c: &Criterion, si: usize) -> Option<(Vec<Vec<f64>>, Vec<f64>)> {
    let name = match &c.target {
        CriterionTarget::Probability { event } => event,
        CriterionTarget::Quantile { metric, .. } => metric,
    };
    let mi = out.layout.index(name)?;
    let mut x = Vec::new();
    let mut y = Vec::new();
    for (r, v) in out.results[si].iter().zip(&out.variants) {
        if r.status == Status::Ok {
            x.push(v.draw.values.clone());
            y.push(r.metrics[mi]);
        }
    }
    if y.len() < out.tolerances.len() + 3 {
        return None;
    }
    Some((x, y))
}

/// The best the run could show at its size `n`: every variant on the safe side.
fn best_possible(c: &Criterion, n: usize) -> stats::Judgement {
    match c.target {
        CriterionTarget::Probability { .. } => {
            stats::judge_probability_below(0, n as u64, c.limit, c.confidence)
        }
        CriterionTarget::Quantile { quantile, .. } => {
            let safe = if c.below { f64::MIN } else { f64::MAX };
            let v = vec![safe; n];
            stats::judge_quantile(&v, quantile, c.limit, c.below, c.confidence)
        }
    }
}

/// Why no change can show a PASS with `n` variants (`best`: the best the run could show)
/// and how many samples it would take.
fn more_samples_note(c: &Criterion, n: usize, best: &stats::Judgement) -> String {
    match c.target {
        CriterionTarget::Probability { .. } => format!(
            "even with no event in {n} variants the {} % upper bound on the probability would be {:.3} > {}, so no \
             change can show a PASS at this sample size: at least {} samples are needed to show one",
            100.0 * c.confidence,
            best.bound_high.unwrap_or(1.0),
            c.limit,
            stats::min_samples_for_event_pass(c.limit, c.confidence)
                .map_or("many more".to_string(), |m| m.to_string())
        ),
        CriterionTarget::Quantile { quantile, .. } => format!(
            "{n} variants are too few for the one-sided {} % bound on this quantile to exist (it needs at least {}), so \
             no change can show a PASS at this sample size",
            100.0 * c.confidence,
            stats::min_samples_for_quantile_bound(quantile, c.confidence)
        ),
    }
}

/// One criterion's sample at its deciding speed, the response surface fitted to it, and
/// what a change to one tolerance has to reach there.
struct Surface<'a> {
    out: &'a RunOutput,
    /// The criterion judged on changed samples (its model set by [`Surface::fit`]).
    judge: Judge<'a>,
    /// Tolerance values, one column per tolerance (study units), one entry per ok row.
    columns: Vec<Vec<f64>>,
    /// A probability criterion (logistic surface); else a quantile one (linear surface).
    is_prob: bool,
    /// A PASS can be shown at the run's sample size; else a change has to bring the
    /// estimate to the safe side of the limit, after which more samples decide.
    pass_possible: bool,
}

/// The fitted response surface: what it is, its goodness of fit, and each tolerance's
/// standardised effect.
struct Fitted {
    /// The surface in words.
    model: &'static str,
    /// R² or McFadden's pseudo-R².
    fit: f64,
    /// `R²` or `pseudo-R²`.
    fit_name: &'static str,
    /// (tolerance index, standardised effect), largest effect first; tolerances with no
    /// finite, non-zero effect left out.
    effects: Vec<(usize, f64)>,
}

impl Surface<'_> {
    /// Whether judgement `j` reaches what a change has to reach: a PASS at the run's size
    /// where one is possible, else the estimate on the safe side of the limit.
    fn safe(&self, j: &stats::Judgement) -> bool {
        let c = self.judge.c;
        if self.pass_possible {
            j.verdict == Verdict::Pass
        } else if c.below {
            j.estimate < c.limit
        } else {
            j.estimate > c.limit
        }
    }

    /// Fits the surface — a logistic regression of the event, or a linear regression of
    /// the metric, on the tolerances — and gives it to the judge; `None` when it cannot
    /// be fitted.
    fn fit(&mut self) -> Option<Fitted> {
        let d = self.columns.len();
        // Per tolerance: (index, standardised effect); the linear slopes go to the judge.
        let mut effects: Vec<(usize, f64)> = Vec::new();
        let (model, fit, fit_name) = if self.is_prob {
            let l = stats::logistic_regression(&self.columns, &self.judge.y)?;
            for (t, b) in l.coefficients.iter().enumerate() {
                if let Some(b) = b.filter(|b| b.is_finite() && *b != 0.0) {
                    effects.push((t, b));
                }
            }
            let fit = l.pseudo_r_squared;
            self.judge.logistic = Some(l);
            (
                "logistic regression of the event on the tolerances",
                fit,
                "pseudo-R²",
            )
        } else {
            let reg = stats::standardised_regression(&self.columns, &self.judge.y)?;
            let finite_y: Vec<f64> = self
                .judge
                .y
                .iter()
                .copied()
                .filter(|v| v.is_finite())
                .collect();
            let (_, sy) = mean_sd(&finite_y);
            let mut slopes = vec![0.0; d];
            for (t, slope) in slopes.iter_mut().enumerate() {
                let (_, sx) = mean_sd(&self.columns[t]);
                if let Some(src) = reg.src[t].filter(|s| s.is_finite() && *s != 0.0) {
                    *slope = src * sy / sx;
                    effects.push((t, src));
                }
            }
            let r2 = reg.r_squared;
            self.judge.linear = Some((slopes, r2));
            (
                "linear regression of the metric on the tolerances",
                r2,
                "R²",
            )
        };
        effects.sort_by(|a, b| b.1.abs().total_cmp(&a.1.abs()));
        Some(Fitted {
            model,
            fit,
            fit_name,
            effects,
        })
    }

    /// The suggested changes: for each of the first [`REMEDY_TOLERANCES`] of `effects`
    /// (largest first), a tightening and a move of its nominal.
    fn actions(&self, effects: &[(usize, f64)]) -> Vec<Action> {
        let mut actions = Vec::new();
        let top = effects.first().map_or(0.0, |e| e.1.abs());
        for (rank, &(t, effect)) in effects.iter().take(REMEDY_TOLERANCES).enumerate() {
            // A tolerance with a quarter of the leading effect or less would need changes
            // far outside what was sampled: not a useful suggestion.
            if effect.abs() < 0.25 * top {
                break;
            }
            actions.extend(self.tighten(rank, t));
            actions.extend(self.move_nominal(rank, t, effect));
        }
        actions
    }

    /// Whether `change` to tolerance `t` alone reaches what a change has to reach.
    fn passes(&self, t: usize, change: &Change) -> bool {
        self.safe(&self.judge.judge(t, change))
    }

    /// Tightening tolerance `t` (the `rank`-th by effect): the largest factor of its
    /// spread that passes; for the leading tolerance, the no-spread one that does not.
    fn tighten(&self, rank: usize, t: usize) -> Option<Action> {
        // The largest factor k that passes (k = 0: no spread at all).
        let k = smallest_passing(
            &|k| self.passes(t, &Change::Scale(k)),
            1.0,
            0.0,
            self.passes(t, &Change::Scale(0.0)),
        );
        match k {
            // A little inside the boundary found, so the rounded spread passes too.
            Some(k) => {
                Some(self.action(t, ActionKind::Tighten, Change::Scale(k * 0.98), true, false))
            }
            // Said for the leading tolerance only: that tightening it cannot do it is
            // the reason to move a nominal instead.
            None if rank == 0 => {
                Some(self.action(t, ActionKind::Tighten, Change::Scale(0.0), false, false))
            }
            None => None,
        }
    }

    /// Moving the nominal of tolerance `t` (the `rank`-th by effect, standardised effect
    /// `effect`) by the smallest shift that passes, up to 10 sd; one that does not pass
    /// is kept for the leading tolerance only.
    fn move_nominal(&self, rank: usize, t: usize, effect: f64) -> Option<Action> {
        let (_, sx) = mean_sd(&self.columns[t]);
        let (lo, hi) = self.columns[t]
            .iter()
            .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), v| {
                (a.min(*v), b.max(*v))
            });
        // Move the nominal the way that lowers the metric (or the event's odds) for a
        // `below` criterion, raises it for an `above` one.
        let lowers = if self.is_prob || self.judge.c.below {
            -1.0
        } else {
            1.0
        };
        let dir = lowers * effect.signum();
        let far = 10.0 * sx;
        let t_pass = smallest_passing(
            &|s| self.passes(t, &Change::Shift(dir * s)),
            0.0,
            far,
            self.passes(t, &Change::Shift(dir * far)),
        );
        let half_range = 0.5 * (hi - lo);
        let action = match t_pass {
            Some(s) => {
                let s = s * 1.02;
                self.action(
                    t,
                    ActionKind::MoveNominal,
                    Change::Shift(dir * s),
                    true,
                    s > half_range,
                )
            }
            None => self.action(
                t,
                ActionKind::MoveNominal,
                Change::Shift(dir * far),
                false,
                true,
            ),
        };
        (action.passes || rank == 0).then_some(action)
    }

    /// The suggestion to apply `change` to tolerance `t`: the judgement of the changed
    /// sample and the `--set` arguments that write the change into the study.
    fn action(
        &self,
        t: usize,
        kind: ActionKind,
        change: Change,
        passes: bool,
        extrapolated: bool,
    ) -> Action {
        let tol = &self.out.tolerances[t];
        let (_, sx) = mean_sd(&self.columns[t]);
        let jj = self.judge.judge(t, &change);
        let (set, proposed) = proposal(self.out, t, &change, sx);
        Action {
            parameter: tol.path.clone(),
            unit: tol.spec.unit.to_string(),
            kind,
            passes,
            spread_factor: match change {
                Change::Scale(k) => Some(k),
                Change::Shift(_) => None,
            },
            shift: match change {
                Change::Shift(d) => Some(d),
                Change::Scale(_) => None,
            },
            nominal: self.judge.centres[t],
            proposed,
            predicted_estimate: jj.estimate,
            predicted_bound: deciding_bound(self.judge.c, &jj),
            extrapolated,
            set,
        }
    }

    /// The remedy's note: the sample and surface the `actions` rest on (estimated at
    /// `camshaft_rpm`), whether any reaches the limit, and what the target was.
    fn note(
        &self,
        fitted: &Fitted,
        actions: &[Action],
        camshaft_rpm: f64,
        more_samples: &str,
    ) -> String {
        let n = self.judge.y.len();
        let (model, fit, fit_name) = (fitted.model, fitted.fit, fitted.fit_name);
        let weak = fit < 0.5;
        let none_reaches = !actions.iter().any(|a| a.passes);
        format!(
            "{}estimated from the {n} variants at {} rpm camshaft ({} rpm engine) through a {model} ({fit_name} = {fit:.3}){}; \
             each change alone, the others as drawn; {}verify with a run of the changed study",
            if none_reaches {
                "no change of one tolerance (tightened to no spread, or its nominal moved by up to 10 sd) reaches the limit: \
                 the design itself (a nominal not toleranced, the cam profile, the limit) has to change; "
            } else {
                ""
            },
            camshaft_rpm,
            2.0 * camshaft_rpm,
            if weak {
                ": the surface explains little of the scatter, read the changes as directions more than sizes"
            } else {
                ""
            },
            if self.pass_possible {
                "the target is a PASS at the run's sample size; ".to_string()
            } else {
                format!("{more_samples}; the changes bring the estimate under the limit; ")
            }
        )
    }
}

fn mean_sd(v: &[f64]) -> (f64, f64) {
    let f: Vec<f64> = v.iter().copied().filter(|x| x.is_finite()).collect();
    let n = f.len().max(1) as f64;
    let m = f.iter().sum::<f64>() / n;
    let var = f.iter().map(|x| (x - m) * (x - m)).sum::<f64>() / (n - 1.0).max(1.0);
    (m, var.sqrt())
}
