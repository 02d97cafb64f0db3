//! Jump speed: the lowest speed at which a variant's cam contact is lost.
//!
//! Contract: [`jump_speeds`] reads each variant's `…_loss` flag and minimum contact force
//! of the cam contact at every study speed (taken in ascending order) and brackets the
//! variant's jump speed between the highest speed below its first loss and that first
//! loss. The resolution is the spacing of the study's speeds: a finer sweep
//! (`engine_rpm = { from, to, step }`) gives a finer bracket. Inside the bracket an
//! estimate is read off the quasi-static law of the contact margin, `F_min(ω) ≈ a − b·ω²`
//! (the spring force less mass × acceleration, the acceleration scaling with ω²),
//! through the two highest speeds that kept contact; it is clamped to the bracket, and it
//! is the bracket's midpoint when fewer than two such speeds exist.
//!
//! [`summarise`] gives the distribution of the estimates, the empirical distribution
//! `P(jump ≤ s)` at every study speed with exact (Clopper–Pearson) intervals, and, with
//! `[study] overspeed_engine_rpm`, the probability that the jump speed is at or below the
//! overspeed. That probability uses the brackets, not the estimates: a variant whose
//! bracket straddles the overspeed counts as an event for the upper bound and as none for
//! the lower one, and so does a variant excluded (diverged, failed) before its first loss.

use serde::{Deserialize, Serialize};

use crate::metrics::registry::Quantity;
use crate::metrics::Status;
use crate::model::network::Role;
use crate::pipeline::output::RunOutput;
use crate::stats::{self, Describe, Proportion};

/// One variant's jump speed, engine rpm.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct JumpSpeed {
    /// Highest study speed below the first loss (`None`: lost at the lowest speed).
    pub above_engine_rpm: Option<f64>,
    /// First study speed with contact loss (`None`: kept contact at every speed).
    pub at_or_below_engine_rpm: Option<f64>,
    /// Estimate inside the bracket (`None` when the bracket is open).
    pub estimate_engine_rpm: Option<f64>,
    /// False when the variant diverged or could not be set up at a speed that decides
    /// its bracket.
    pub usable: bool,
}

/// `P(jump ≤ speed)` at one study speed.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct JumpCdfPoint {
    /// Engine speed, rpm.
    pub engine_rpm: f64,
    /// The same, camshaft rpm (every speed in summary.json is keyed in both).
    #[serde(default)]
    pub camshaft_rpm: f64,
    /// Estimate and exact two-sided interval over the usable variants.
    pub probability: Option<Proportion>,
}

/// The probability that the jump speed is at or below the overspeed.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct OverspeedProbability {
    /// `[study] overspeed_engine_rpm`.
    pub engine_rpm: f64,
    /// Variants whose first loss is at or below the overspeed.
    pub events: u64,
    /// Variants whose bracket straddles the overspeed, or excluded before their first
    /// loss: counted as events for the upper bound only.
    pub undetermined: u64,
    /// Variants counted.
    pub n: u64,
    /// `events / n`.
    #[serde(with = "crate::stats::nan_as_null")]
    pub estimate: f64,
    /// Exact lower bound (two-sided at the study's confidence) with the events alone.
    #[serde(with = "crate::stats::nan_as_null")]
    pub ci_low: f64,
    /// Exact upper bound with the undetermined variants counted as events.
    #[serde(with = "crate::stats::nan_as_null")]
    pub ci_high: f64,
}

/// The jump speed of a run.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct JumpSummary {
    /// The cam contact judged.
    pub contact: String,
    /// Study speeds, engine rpm, ascending.
    pub speeds_engine_rpm: Vec<f64>,
    /// The same, camshaft rpm.
    #[serde(default)]
    pub speeds_camshaft_rpm: Vec<f64>,
    /// Variants with a usable bracket.
    pub n_usable: usize,
    /// Variants excluded before their first loss (diverged or not set up).
    pub n_excluded: usize,
    /// Usable variants that lost contact already at the lowest speed.
    pub n_below_range: usize,
    /// Usable variants that kept contact at every speed.
    pub n_above_range: usize,
    /// Distribution of the estimates of the bracketed variants, engine rpm.
    pub estimate: Option<Describe>,
    /// `P(jump ≤ s)` at every study speed.
    pub cdf: Vec<JumpCdfPoint>,
    /// With `[study] overspeed_engine_rpm`.
    pub overspeed: Option<OverspeedProbability>,
}

/// Metric indices of the cam contact: `(name, loss flag, minimum force)`.
fn cam_contact(out: &RunOutput) -> Option<(String, usize, usize)> {
    let layout = &out.layout;
    let net = &out.model.nominal;
    let ci = layout
        .contacts
        .iter()
        .position(|c| net.elements[c.element].role == Role::CamContact)?;
    Some((
        net.elements[layout.contacts[ci].element].name.clone(),
        layout.column(Quantity::ContactOpened, ci)?,
        layout.column(Quantity::ContactForceMin, ci)?,
    ))
}

/// Every variant's jump speed, in variant order (`None` without a cam contact).
pub fn jump_speeds(out: &RunOutput) -> Option<Vec<JumpSpeed>> {
    let (_, loss, force_min) = cam_contact(out)?;
    let mut order: Vec<usize> = (0..out.plans.len()).collect();
    order.sort_by(|&a, &b| {
        out.plans[a]
            .camshaft_rpm
            .total_cmp(&out.plans[b].camshaft_rpm)
    });
    let engine = |si: usize| 2.0 * out.plans[si].camshaft_rpm;
    let omega = |si: usize| out.plans[si].omega;
    Some(
        (0..out.variants.len())
            .map(|vi| {
                let mut kept: Vec<usize> = Vec::new();
                for &si in &order {
                    let r = &out.results[si][vi];
                    if r.status != Status::Ok {
                        return JumpSpeed {
                            above_engine_rpm: kept.last().map(|&k| engine(k)),
                            at_or_below_engine_rpm: None,
                            estimate_engine_rpm: None,
                            usable: false,
                        };
                    }
                    if r.metrics[loss] > 0.5 {
                        let above = kept.last().map(|&k| engine(k));
                        let estimate = above.map(|lo| {
                            let hi = engine(si);
                            let mid = 0.5 * (lo + hi);
                            let [.., k1, k2] = kept[..] else { return mid };
                            let (f1, f2) = (
                                out.results[k1][vi].metrics[force_min],
                                out.results[k2][vi].metrics[force_min],
                            );
                            let (w1, w2) = (omega(k1), omega(k2));
                            let b = (f1 - f2) / (w2 * w2 - w1 * w1);
                            let a = f2 + b * w2 * w2;
                            if b > 0.0 && a > 0.0 && a.is_finite() {
                                // ω* = sqrt(a/b) rad/s of the camshaft → engine rpm.
                                let rpm = 2.0 * (a / b).sqrt() * 60.0 / std::f64::consts::TAU;
                                rpm.clamp(lo, hi)
                            } else {
                                mid
                            }
                        });
                        return JumpSpeed {
                            above_engine_rpm: above,
                            at_or_below_engine_rpm: Some(engine(si)),
                            estimate_engine_rpm: estimate,
                            usable: true,
                        };
                    }
                    kept.push(si);
                }
                JumpSpeed {
                    above_engine_rpm: kept.last().map(|&k| engine(k)),
                    at_or_below_engine_rpm: None,
                    estimate_engine_rpm: None,
                    usable: true,
                }
            })
            .collect(),
    )
}

/// The jump speed's statistics (`None` without a cam contact, without variants, or for
/// an importance-sampled run: its variants come from the proposal, not the tolerances,
/// and an unweighted count of them would misstate every probability here).
pub fn summarise(out: &RunOutput) -> Option<JumpSummary> {
    if out.study.design.rare_event.is_some() {
        return None;
    }
    let (contact, ..) = cam_contact(out)?;
    let all = jump_speeds(out)?;
    if all.is_empty() {
        return None;
    }
    let conf = out.study.confidence;
    let mut speeds: Vec<f64> = out.plans.iter().map(|p| 2.0 * p.camshaft_rpm).collect();
    speeds.sort_by(f64::total_cmp);
    let usable: Vec<&JumpSpeed> = all.iter().filter(|j| j.usable).collect();
    let estimates: Vec<f64> = usable
        .iter()
        .filter_map(|j| j.estimate_engine_rpm)
        .collect();
    let lost_by = |s: f64| {
        usable
            .iter()
            .filter(|j| j.at_or_below_engine_rpm.is_some_and(|r| r <= s))
            .count() as u64
    };
    let cdf = speeds
        .iter()
        .map(|&s| JumpCdfPoint {
            engine_rpm: s,
            camshaft_rpm: s / 2.0,
            probability: stats::clopper_pearson(lost_by(s), usable.len() as u64, conf),
        })
        .collect();
    let overspeed = out.study.overspeed_engine_rpm.map(|o| {
        let events = lost_by(o);
        let straddle = usable
            .iter()
            .filter(|j| {
                j.at_or_below_engine_rpm.is_some_and(|r| r > o)
                    && j.above_engine_rpm.is_some_and(|a| a < o)
            })
            .count() as u64;
        let excluded = all
            .iter()
            .filter(|j| !j.usable && j.above_engine_rpm.is_none_or(|a| a < o))
            .count() as u64;
        // Excluded variants that kept contact past the overspeed are plain non-events.
        let n = all.len() as u64;
        let undetermined = straddle + excluded;
        let side = 1.0 - 0.5 * (1.0 - conf);
        OverspeedProbability {
            engine_rpm: o,
            events,
            undetermined,
            n,
            estimate: if n > 0 {
                events as f64 / n as f64
            } else {
                f64::NAN
            },
            ci_low: stats::clopper_pearson_lower(events, n, side).unwrap_or(0.0),
            ci_high: stats::clopper_pearson_upper(events + undetermined, n, side).unwrap_or(1.0),
        }
    });
    Some(JumpSummary {
        contact,
        speeds_camshaft_rpm: speeds.iter().map(|s| s / 2.0).collect(),
        speeds_engine_rpm: speeds,
        n_usable: usable.len(),
        n_excluded: all.len() - usable.len(),
        n_below_range: usable
            .iter()
            .filter(|j| j.at_or_below_engine_rpm.is_some() && j.above_engine_rpm.is_none())
            .count(),
        n_above_range: usable
            .iter()
            .filter(|j| j.at_or_below_engine_rpm.is_none())
            .count(),
        estimate: stats::describe(&estimates, conf),
        cdf,
        overspeed,
    })
}
