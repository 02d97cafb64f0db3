//! What can be said about a study before any variant runs (`valvetol check`, the start
//! of `valvetol run`): whether its sample count can decide its criteria, and parameter
//! values that are legal but implausible.
//!
//! Contract: [`preflight`] takes a validated study and its nominal model and returns, per
//! criterion, the smallest sample count that can decide it ([`min_samples_to_decide`],
//! from the very bounds the verdict uses: `stats::min_samples_for_quantile_bound`,
//! `stats::min_samples_for_event_pass`) and warnings — fewer samples than that, a valve
//! clearance larger than the cam's ramp, masses, stiffnesses and preloads outside the
//! ranges the seed papers span (with a wide margin). It never rejects a study: every
//! finding is a warning, and the run goes ahead as written.

use serde::Serialize;

use crate::model::cam::CamProfile;
use crate::model::Model;
use crate::stats;
use crate::study::{CriterionTarget, Study};

/// How many samples one criterion needs before it can be decided.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Decidability {
    /// Criterion name.
    pub criterion: String,
    /// Smallest sample count at which a PASS is possible at all; `None` when the verdict
    /// is not bounded this way (the `[rare_event]` event is judged from weighted draws) or
    /// no count up to `stats::MAX_SAMPLES_NEEDED` can.
    pub min_samples: Option<u64>,
    /// Why, in words (which bound, at which confidence).
    pub basis: String,
    /// Variants the study can take (`samples`, or `max_samples` with `samples = "auto"`).
    pub study_samples: u64,
    /// Whether `study_samples` reaches `min_samples`.
    pub enough: bool,
}

/// Everything [`preflight`] found.
#[derive(Debug, Clone, PartialEq, Serialize, Default)]
pub struct Preflight {
    /// Per criterion, in study order.
    pub decidability: Vec<Decidability>,
    /// Findings to show before the run (never errors).
    pub warnings: Vec<String>,
}

impl Preflight {
    /// One line per criterion, then one per warning (prefixed `warning:`), for a terminal.
    pub fn lines(&self) -> Vec<String> {
        let mut out: Vec<String> = self
            .decidability
            .iter()
            .map(|d| match d.min_samples {
                Some(n) => format!(
                    "criterion \"{}\": can PASS from {n} samples on ({}); the study takes {}",
                    d.criterion, d.basis, d.study_samples
                ),
                None => format!("criterion \"{}\": {}", d.criterion, d.basis),
            })
            .collect();
        out.extend(self.warnings.iter().map(|w| format!("warning: {w}")));
        out
    }
}

/// The smallest sample count that can decide a criterion, and why (the study's own: its
/// default sample count is the one that can decide the criteria).
pub use crate::study::min_samples_to_decide;

/// Checks a validated study against its criteria and the physical ranges (module contract).
pub fn preflight(study: &Study, model: &Model) -> Preflight {
    let mut p = Preflight::default();
    let study_samples = study.auto_samples.map_or(study.samples, |a| a.max);
    let rare_event = study.design.rare_event.as_ref().map(|r| r.event.as_str());
    for c in &study.criteria {
        let weighted = matches!(&c.target, CriterionTarget::Probability { event } if Some(event.as_str()) == rare_event);
        if weighted {
            p.decidability.push(Decidability {
                criterion: c.name.clone(),
                min_samples: None,
                basis: "judged from the importance-sampling estimate of [rare_event]: no fixed smallest sample count".into(),
                study_samples,
                enough: true,
            });
            continue;
        }
        let (min_samples, basis) = min_samples_to_decide(c);
        let enough = min_samples.is_some_and(|n| study_samples >= n);
        if !enough {
            let key = if study.auto_samples.is_some() {
                "max_samples"
            } else {
                "samples"
            };
            p.warnings.push(match min_samples {
                Some(n) => format!(
                    "criterion \"{}\" cannot PASS with {study_samples} samples: it needs at least {n} ({basis}); \
                     raise [study] {key} to {n} or more, or use samples = \"auto\"",
                    c.name
                ),
                None => format!(
                    "criterion \"{}\" cannot PASS with any sample count up to {}",
                    c.name,
                    stats::MAX_SAMPLES_NEEDED
                ),
            });
        }
        p.decidability.push(Decidability {
            criterion: c.name.clone(),
            min_samples,
            basis,
            study_samples,
            enough,
        });
    }
    p.warnings.extend(clearance_on_flank(study, model));
    p.warnings.extend(implausible_values(study));
    p.warnings.extend(free_follower(study));
    p
}

/// No hold force on a follower and no fade-in depth on a contact's damping: between
/// events nothing holds the follower, and the damping force jumps at first touch. Such a
/// train rattles freely in the lash and is chaotic there: on the 8-degree-of-freedom
/// reference train (`tests/trust_metrics.rs`, `VALVETOL_ACCURACY_PLAIN=1`) 0.1 nm more
/// eccentricity moved a peak cam force by 0.08 %, and at the default step forces were off
/// by up to 2.6 % (3000 rpm) and 5 % (1000 rpm) against a sixteenth of the step, where the
/// defaults (5 N hold, 1 µm depth) converge to 0.5 %. Legal, but it should be a choice.
fn free_follower(study: &Study) -> Vec<String> {
    // A key fixed at zero in every variant (a tolerance around zero still holds some).
    let zero = |section: &str, key: &str| {
        study.entry(section, key).is_some_and(|e| {
            let (lo, hi) = e.param.support();
            e.param.nominal() == 0.0 && lo == 0.0 && hi == 0.0
        })
    };
    let free: Vec<&str> = study
        .components
        .iter()
        .filter(|(section, _)| zero(section, "hold_force_n"))
        .map(|(section, _)| section.as_str())
        .collect();
    let abrupt: Vec<&str> = study
        .components
        .iter()
        .filter(|(section, _)| zero(section, "damping_depth_um"))
        .map(|(section, _)| section.as_str())
        .collect();
    if free.is_empty() || abrupt.is_empty() {
        return vec![];
    }
    let list = |v: &[&str]| {
        v.iter()
            .map(|s| format!("[{s}]"))
            .collect::<Vec<_>>()
            .join(", ")
    };
    vec![format!(
        "{} hold_force_n = 0 with {} damping_depth_um = 0: nothing holds the follower between \
         events and the contact damping jumps at first touch, so the follower rattles freely in \
         the lash; such a train is chaotic there and its forces do not converge with the step \
         (several per cent at the default step on the reference train, against 0.5 % with the \
         defaults hold_force_n = 5, damping_depth_um = 1). Set either if the real train has it",
        list(&free),
        list(&abrupt)
    )]
}

/// A clearance larger than the ramp it should be taken up on: the take-up (opening) or
/// the seating (closing) then happens on the flank of the main rise or return, at a speed
/// the ramp was meant to avoid — a common cause of contact loss and bounce.
fn clearance_on_flank(study: &Study, model: &Model) -> Vec<String> {
    let CamProfile::Event(cam) = &model.cam else {
        // A measured table has no separate ramps to compare with.
        return vec![];
    };
    let Some(e) = study.entry("lash", "clearance_mm") else {
        return vec![];
    };
    let kappa = model.nominal.coordinates[model.nominal.valve]
        .kinematic_ratio
        .max(1e-12);
    // The clearance is given where it sits (valve side); the ramp is lift at the cam.
    let nominal_at_cam = e.param.nominal() * e.spec.to_si / kappa;
    let max_at_cam = e.param.support().1 * e.spec.to_si / kappa;
    if max_at_cam <= 0.0 {
        return vec![];
    }
    let mut out = Vec::new();
    for (name, ramp) in [("opening", cam.opening_ramp), ("closing", cam.closing_ramp)] {
        let height = ramp.map_or(0.0, |r| r.height_m);
        let what = if name == "opening" {
            "the clearance is taken up on the flank of the rise, not on the ramp"
        } else {
            "the valve seats on the flank of the return, not on the ramp"
        };
        // 1 nm: a clearance equal to the ramp (up to rounding of mm to m) is taken up on it.
        if nominal_at_cam > height + 1e-9 {
            out.push(format!(
                "[lash] clearance_mm: the clearance ({:.3} mm at the cam) exceeds the {name} ramp height \
                 ({:.3} mm, [cam] {name}_ramp_mm): {what} — a common cause of contact loss and bounce",
                nominal_at_cam * 1e3,
                height * 1e3
            ));
        } else if max_at_cam > height + 1e-9 {
            out.push(format!(
                "[lash] clearance_mm: the clearance's tolerance reaches {:.3} mm at the cam, above the {name} ramp \
                 height ({:.3} mm, [cam] {name}_ramp_mm): in those variants {what}",
                max_at_cam * 1e3,
                height * 1e3
            ));
        }
    }
    out
}

/// A physical range for a kind of parameter, and where it comes from.
struct Range {
    /// Lowest plausible value, in the key's unit.
    lo: f64,
    /// Highest plausible value, in the key's unit.
    hi: f64,
    /// The seed values the range is built on.
    source: &'static str,
}

/// Masses (g): the seeds span 1.5 g (cotters, seed 003 table 1) to 1360 g (follower
/// M_f, seed 000 table 2); a factor 10 either way.
const MASS_G: Range = Range {
    lo: 0.15,
    hi: 13_600.0,
    source: "the seeds span 1.5 g (cotters, seed 003 table 1) to 1360 g (seed 000 table 2)",
};
/// Valve-spring rate (N/mm): 25 N/mm (seed 003 table 1, printed "25 N/m") to 94 N/mm
/// (K_rs, seed 000 table 2); a factor 10 either way.
const SPRING_RATE_N_PER_MM: Range = Range {
    lo: 2.5,
    hi: 940.0,
    source:
        "valve springs in the seeds are 25 N/mm (seed 003 table 1) to 94 N/mm (seed 000 table 2)",
};
/// Valve-spring preload (N): 200 N (seed 003 table 1) to 940 N (K_rs·δ_rs =
/// 94 N/mm · 10 mm, seed 000 table 2), 240 N in seed 004; a factor 10 either way.
const SPRING_PRELOAD_N: Range = Range {
    lo: 20.0,
    hi: 9_400.0,
    source: "valve-spring preloads in the seeds are 200 N (seed 003 table 1) to 940 N (seed 000 table 2: K_rs·δ_rs)",
};
/// Contact, bearing and link stiffnesses (N/mm): 3e4 N/mm (valve–retainer, seed 001
/// table 2) to 2.6e5 N/mm (bearings, seed 000 table 2); a factor 10 either way (a steel
/// pushrod's E·A/L, ~3e4 N/mm, lies inside).
const ELEMENT_STIFFNESS_N_PER_MM: Range = Range {
    lo: 3.0e3,
    hi: 2.6e6,
    source: "contact and bearing stiffnesses in the seeds are 3e4 N/mm (seed 001 table 2) to 2.6e5 N/mm (seed 000 table 2)",
};

/// The range a key is checked against, if it is one of the kinds checked.
fn range_for(section: &str, key: &str, unit: &str) -> Option<&'static Range> {
    if key.ends_with("mass_g") {
        Some(&MASS_G)
    } else if section == "valve_spring" && key == "rate_n_per_mm" {
        Some(&SPRING_RATE_N_PER_MM)
    } else if section == "valve_spring" && key == "preload_n" {
        Some(&SPRING_PRELOAD_N)
    } else if unit == "N/mm" {
        Some(&ELEMENT_STIFFNESS_N_PER_MM)
    } else {
        None
    }
}

/// Masses, stiffnesses and preloads outside [`range_for`]'s ranges. A value of 0 is
/// skipped where 0 means "not given" (a spring rate derived from the wire, a massless
/// spring, a contact with only a Hertzian term).
fn implausible_values(study: &Study) -> Vec<String> {
    let mut out = Vec::new();
    for (section, entries) in &study.components {
        for (key, e) in entries {
            let Some(r) = range_for(section, key, e.spec.unit) else {
                continue;
            };
            let x = e.param.nominal();
            if x == 0.0 || (r.lo..=r.hi).contains(&x) {
                continue;
            }
            // Exponent form for the absurd (1e300 has 301 digits in plain form).
            let shown = if x.abs() >= 1e6 || x.abs() < 1e-3 {
                format!("{x:e}")
            } else {
                format!("{x}")
            };
            out.push(format!(
                "[{section}] {key} = {shown} {} is outside the physical range {} – {} {} ({}, widened tenfold): check the value and its unit",
                e.spec.unit, r.lo, r.hi, e.spec.unit, r.source
            ));
        }
    }
    out
}
