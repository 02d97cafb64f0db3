//! The work a study asks for, bounded before anything is integrated, and the run time it
//! will take.
//!
//! Contract: a variant-step is one integration step of one variant at one speed. The
//! work of a study is `Σ over speeds of steps per revolution × revolutions × variants`
//! (the Sobol design's extra variants included). [`check`] refuses, with a
//! [`StudyError`] naming the key that drives it, a study whose excitation table of one
//! speed would not fit in memory ([`MAX_STEPS_PER_REVOLUTION`]) or whose total work no
//! machine finishes ([`MAX_VARIANT_STEPS`]); otherwise it returns the [`WorkEstimate`]
//! `valvetol check` prints, with the run time on the CPU backend from a measured cost.
//! The step itself is bounded where the study is read ([`crate::study::MIN_STEP_US`]).
//! The estimate sits with the time grid it counts ([`SpeedPlan`]), a layer above the study.

use super::plan::SpeedPlan;
use crate::study::{Study, StudyError};

/// Most integration steps per camshaft revolution. The excitation table holds two
/// 104-byte points per step, so 2e6 steps are a table of about 420 MB per speed. That
/// still allows a 0.1 µs step at 300 camshaft rpm (idle) or the automatic step of a
/// train stiff to 100 kHz at 150 rpm; anything finer is a mistaken step or speed.
pub const MAX_STEPS_PER_REVOLUTION: usize = 2_000_000;

/// Most variant-steps a study may ask for: 1e15 is about 28 hours of one H100 at the
/// design's target of 1e10 variant-steps/s, and years of the CPU backend. A larger study
/// is a mistake (or is split into several studies, e.g. by speed, or sampled with
/// `[rare_event]` importance sampling, which needs far fewer variants).
pub const MAX_VARIANT_STEPS: f64 = 1e15;

/// Measured cost of the CPU backend, seconds of wall time per variant-step of a network
/// of `coordinates` coordinates: a fixed part (stepping, the excitation table, the
/// metrics) plus a part per coordinate, fitted through two points of the development
/// machine, a 2-core AMD EPYC (AVX-512):
///
/// - 8 coordinates: a timed `valvetol run --backend cpu` (release build) of the shipped
///   `studies/seed000_healthy.toml` (rocker-roller, 400 variants × 3 revolutions ×
///   47 982 steps at 800 rpm = 5.76e7 variant-steps) took 10.2 s of CPU time (user;
///   sampling, equilibrium and writing the results included) on its 2 rayon threads:
///   10.2 s / 2 / 5.76e7 = 8.8e-8 s of wall time when both cores are free. The machine
///   was shared (load average about 12) during the measurement, so its wall time, 44 s,
///   was not used; the README's idle-machine run of the same study (7.3 s) agrees.
/// - 2 coordinates: the README's throughput table gives the seed 003 direct-acting train
///   (2 coordinates) 1.85× the variant-steps per second of the seed 000 train on the same
///   machine (2.3e7 against 1.25e7), so 8.8e-8 / 1.85 = 4.8e-8 s.
///
/// A straight line through both: 3.5e-8 s + 6.7e-9 s per coordinate.
pub fn cpu_seconds_per_variant_step(coordinates: usize) -> f64 {
    CPU_SECONDS_PER_VARIANT_STEP_FIXED
        + CPU_SECONDS_PER_VARIANT_STEP_PER_COORDINATE * coordinates.max(1) as f64
}

/// The fixed part of [`cpu_seconds_per_variant_step`], s.
pub const CPU_SECONDS_PER_VARIANT_STEP_FIXED: f64 = 3.5e-8;

/// The part per coordinate of [`cpu_seconds_per_variant_step`], s:
/// (8.8e-8 − 4.8e-8) / (8 − 2) coordinates.
pub const CPU_SECONDS_PER_VARIANT_STEP_PER_COORDINATE: f64 = 6.7e-9;

/// The machine the CPU cost was measured on, for the message `check` prints.
pub const CPU_COST_MACHINE: &str = "the 2-core AMD EPYC development machine";

/// What a study asks the integrator to do.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct WorkEstimate {
    /// Variants integrated at each speed (Sobol design rows included).
    pub variants: u64,
    /// Speeds.
    pub speeds: usize,
    /// Largest steps per revolution of any speed.
    pub max_steps_per_revolution: usize,
    /// Total variant-steps.
    pub variant_steps: f64,
    /// Estimated wall time on the CPU backend of [`CPU_COST_MACHINE`], s.
    pub cpu_seconds: f64,
}

/// Variants integrated at each speed: the samples, plus the Sobol pick-freeze design's
/// `(tolerances + 2) × base_samples` rows where `[sensitivity]` asks for it.
pub fn variants_per_speed(study: &Study) -> u64 {
    let sobol = study
        .sobol_base_samples
        .map_or(0, |n| n.saturating_mul(study.tolerances().len() as u64 + 2));
    study.samples.saturating_add(sobol)
}

/// Counts the work of `study` on `plans` for a network of `coordinates` coordinates.
pub fn estimate(study: &Study, plans: &[SpeedPlan], coordinates: usize) -> WorkEstimate {
    let variants = variants_per_speed(study);
    let variant_steps: f64 = plans
        .iter()
        .map(|p| p.steps_per_revolution as f64 * p.revolutions as f64 * variants as f64)
        .sum();
    WorkEstimate {
        variants,
        speeds: plans.len(),
        max_steps_per_revolution: plans
            .iter()
            .map(|p| p.steps_per_revolution)
            .max()
            .unwrap_or(0),
        variant_steps,
        cpu_seconds: variant_steps * cpu_seconds_per_variant_step(coordinates),
    }
}

/// A time grid finer than [`MAX_STEPS_PER_REVOLUTION`] at one speed.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error(
    "at {} camshaft rpm a step of {:.4} µs (from {}) takes {:.3e} steps per revolution, \
     more than the limit of {:.0e} (its excitation table alone would \
     need {:.1} GB): use a higher speed or a larger step",
    camshaft_rpm,
    step_s * 1e6,
    if *step_given { "step_us" } else { "the network's highest natural frequency" },
    *steps_per_revolution as f64,
    MAX_STEPS_PER_REVOLUTION,
    *steps_per_revolution as f64 * 2.0 * 104.0 / 1e9
)]
pub struct GridTooFine {
    /// The speed, camshaft rpm.
    pub camshaft_rpm: f64,
    /// The step, s.
    pub step_s: f64,
    /// Steps one revolution takes at this step.
    pub steps_per_revolution: usize,
    /// Whether the step came from `step_us` (else from the network's highest natural
    /// frequency).
    pub step_given: bool,
}

/// Refuses a time grid finer than [`MAX_STEPS_PER_REVOLUTION`].
///
/// # Errors
/// [`GridTooFine`]: a sentence with the speed, the step and what to change; `step_given`
/// says whether the step came from `step_us` (else from the network's highest natural
/// frequency).
pub fn check_steps_per_revolution(plan: &SpeedPlan, step_given: bool) -> Result<(), GridTooFine> {
    if plan.steps_per_revolution <= MAX_STEPS_PER_REVOLUTION {
        return Ok(());
    }
    Err(GridTooFine {
        camshaft_rpm: plan.camshaft_rpm,
        step_s: plan.step,
        steps_per_revolution: plan.steps_per_revolution,
        step_given,
    })
}

/// Bounds the work of `study` on `plans` before anything is integrated.
///
/// # Errors
/// [`StudyError`] at `[study] step_us` (or the speed key, when the step is automatic)
/// for a grid finer than [`MAX_STEPS_PER_REVOLUTION`], and at `[study] samples` for more
/// than [`MAX_VARIANT_STEPS`] in all.
pub fn check(
    study: &Study,
    plans: &[SpeedPlan],
    coordinates: usize,
) -> Result<WorkEstimate, StudyError> {
    let engine = study
        .echo
        .get("study")
        .is_some_and(|s| s.get("engine_rpm").is_some());
    let speed_key = if engine { "engine_rpm" } else { "camshaft_rpm" };
    for p in plans {
        check_steps_per_revolution(p, study.step.is_some()).map_err(|e| {
            study.error(
                "study",
                if study.step.is_some() {
                    "step_us"
                } else {
                    speed_key
                },
                e.to_string(),
            )
        })?;
    }
    let w = estimate(study, plans, coordinates);
    if w.variant_steps > MAX_VARIANT_STEPS {
        return Err(study.error(
            "study",
            "samples",
            format!(
                "{} variants × {} speed(s) × {} revolutions × up to {} steps per revolution = {:.2e} variant-steps, \
                 more than the limit of {MAX_VARIANT_STEPS:.0e} (about a day of an H100, {} of the CPU backend): \
                 use fewer samples, speeds or revolutions, split the speeds into several studies, or estimate a \
                 small probability with [rare_event]",
                w.variants,
                w.speeds,
                study.revolutions,
                w.max_steps_per_revolution,
                w.variant_steps,
                describe_duration(w.cpu_seconds)
            ),
        ));
    }
    Ok(w)
}

/// A duration in words: `42 s`, `3.5 min`, `2.1 h`, `4.0 days`, `3.2 years`.
pub fn describe_duration(seconds: f64) -> String {
    const MIN: f64 = 60.0;
    const HOUR: f64 = 3600.0;
    const DAY: f64 = 86_400.0;
    const YEAR: f64 = 365.25 * DAY;
    if !seconds.is_finite() {
        "forever".to_string()
    } else if seconds < 1.0 {
        "under a second".to_string()
    } else if seconds < 2.0 * MIN {
        format!("{seconds:.0} s")
    } else if seconds < 2.0 * HOUR {
        format!("{:.1} min", seconds / MIN)
    } else if seconds < 2.0 * DAY {
        format!("{:.1} h", seconds / HOUR)
    } else if seconds < YEAR {
        format!("{:.1} days", seconds / DAY)
    } else {
        format!("{:.1} years", seconds / YEAR)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The typed error prints the sentence the function used to format, byte for byte.
    #[test]
    fn grid_too_fine_prints_the_former_sentence() {
        for (step_given, source) in [
            (true, "step_us"),
            (false, "the network's highest natural frequency"),
        ] {
            let e = GridTooFine {
                camshaft_rpm: 1000.0,
                step_s: 0.005e-6,
                steps_per_revolution: 12_000_000,
                step_given,
            };
            let former = format!(
                "at {} camshaft rpm a step of {:.4} µs (from {source}) takes {:.3e} steps per revolution, \
                 more than the limit of {MAX_STEPS_PER_REVOLUTION:.0e} (its excitation table alone would \
                 need {:.1} GB): use a higher speed or a larger step",
                e.camshaft_rpm,
                e.step_s * 1e6,
                e.steps_per_revolution as f64,
                e.steps_per_revolution as f64 * 2.0 * 104.0 / 1e9
            );
            assert_eq!(e.to_string(), former);
        }
    }
}
