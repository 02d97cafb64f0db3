//! Integration of all variants at all speeds.
//!
//! Contract: [`prepare`] turns a study and a range of variant indices into
//! [`PreparedVariant`]s (draws, network, cam errors, static equilibrium), independent of
//! the speed and the backend. [`run_speed_cpu`] integrates them at one speed on the CPU
//! backend, blocks of [`cpu::LANES`] in parallel (rayon), and returns one
//! [`VariantResult`] per variant in index order — identical whatever the thread count.

pub mod cpu;
pub mod gpu;
pub mod plan;
pub mod rotation;
pub mod trace;

use rayon::prelude::*;

use crate::metrics::{MetricLayout, Status};
use crate::model::network::Network;
use crate::model::statics::{self, CamState};
use crate::model::{topology, Model};
use crate::sampling::{self, VariantDraw};
use crate::study::{Study, Tolerance};
use plan::{CamErrors, Excitation, LaneCam, SpeedPlan};

/// A variant ready to integrate at any speed.
#[derive(Debug, Clone)]
pub struct PreparedVariant {
    /// Draws (study units).
    pub draw: VariantDraw,
    /// Its network.
    pub network: Network,
    /// Its cam errors.
    pub errors: CamErrors,
    /// Static equilibrium deviations at the start angle.
    pub initial_u: Vec<f64>,
    /// Why the variant could not be set up, if it could not.
    pub setup_error: Option<String>,
}

/// One variant's outcome at one speed.
#[derive(Debug, Clone, PartialEq)]
pub struct VariantResult {
    /// Ok / diverged / failed.
    pub status: Status,
    /// Metrics in [`MetricLayout`] order (NaN where not ok).
    pub metrics: Vec<f64>,
}

/// The metric vector of a diverged variant: every metric NaN (not a number: a diverged
/// variant has no metrics), except that the first slot carries the step at which the state
/// left its bounds and the second the index of that state (a coordinate, or the
/// coordinates' count plus a chamber; NaN when the backend does not say). So the detail
/// travels with the result through checkpoints and shards without a format change; only
/// [`divergence`] reads it, and nothing reads a diverged row's metrics.
pub fn diverged_metrics(len: usize, step: usize, state: Option<usize>) -> Vec<f64> {
    let mut m = vec![f64::NAN; len];
    if len >= 2 {
        m[0] = step as f64;
        m[1] = state.map_or(f64::NAN, |s| s as f64);
    }
    m
}

/// The step and state a diverged result carries ([`diverged_metrics`]).
pub fn divergence(r: &VariantResult) -> Option<(usize, Option<usize>)> {
    if r.status != Status::Diverged || r.metrics.len() < 2 || !r.metrics[0].is_finite() {
        return None;
    }
    let state = r.metrics[1];
    Some((
        r.metrics[0] as usize,
        state.is_finite().then_some(state as usize),
    ))
}

/// The `status_detail` of a diverged result at `plan`: the step, revolution and cam angle
/// where the state left its bounds, and which state.
pub fn divergence_detail(r: &VariantResult, network: &Network, plan: &SpeedPlan) -> String {
    let Some((step, state)) = divergence(r) else {
        return "the state became non-finite or left its bounds".into();
    };
    let spr = plan.steps_per_revolution.max(1);
    let nc = network.coordinates.len();
    let which = match state {
        Some(j) if j < nc => format!(
            "`{}` left its bounds (1 m from its kinematic motion or 1e4 m/s)",
            network.coordinates[j].name
        ),
        Some(j) => format!(
            "the chamber pressure of hydraulic element {} left ±1e9 Pa",
            j - nc + 1
        ),
        None => "the state left its bounds".into(),
    };
    format!(
        "diverged at step {step} (revolution {}, cam angle {:.1}° into it): {which}; a smaller step_us may integrate it",
        step / spr + 1,
        (step % spr) as f64 * plan.step_angle().to_degrees()
    )
}

/// Draws and sets up variants `indices`.
pub fn prepare(
    study: &Study,
    model: &Model,
    tolerances: &[Tolerance],
    indices: std::ops::Range<u64>,
) -> Vec<PreparedVariant> {
    let sampler = sampling::Sampler::new(study, tolerances);
    let draws = indices
        .collect::<Vec<u64>>()
        .par_iter()
        .map(|&index| sampler.draw(index))
        .collect();
    prepare_draws(study, model, tolerances, draws)
}

/// Sets up variants from draws made elsewhere (the pick-freeze design of
/// `sampling::sobol_design`).
pub fn prepare_draws(
    study: &Study,
    model: &Model,
    tolerances: &[Tolerance],
    draws: Vec<VariantDraw>,
) -> Vec<PreparedVariant> {
    let nominal_values = crate::model::nominal_values(study);
    let signature = model.nominal.structure_signature();
    let point = start_point_excitation(model, study.profile_error_order);
    draws
        .into_par_iter()
        .map(|draw| {
            let values = sampling::variant_values(&nominal_values, tolerances, &draw);
            let errors = CamErrors::new(
                values.get("cam", "eccentricity_um"),
                draw.eccentricity_phase,
                values.get("cam", "profile_tolerance_um"),
                draw.profile_phase,
            );
            let network = match topology::build(&study.topology, &values) {
                Ok(n) => n,
                Err(m) => return failed(draw, model, errors, m),
            };
            if let Err(e) = network.check() {
                return failed(draw, model, errors, e.to_string());
            }
            if network.structure_signature() != signature {
                return failed(
                    draw,
                    model,
                    errors,
                    "variant network differs in structure from the nominal".into(),
                );
            }
            // Equilibrium where the integration starts: on the base circle, with this
            // variant's cam errors at that angle.
            let c = LaneCam::at(&point, &errors, 0.0, study.profile_error_order as f64);
            let cam = CamState {
                lift: c.lift,
                cos_pressure: c.cos_pressure,
                sin_pressure: c.sin_pressure,
                gas_pressure: point.gas_pressure,
            };
            match statics::equilibrium(&network, &cam) {
                Ok(s) => PreparedVariant {
                    draw,
                    network,
                    errors,
                    initial_u: s.u,
                    setup_error: None,
                },
                Err(m) => PreparedVariant {
                    draw,
                    network,
                    errors,
                    initial_u: vec![0.0; model.nominal.coordinates.len()],
                    setup_error: Some(m),
                },
            }
        })
        .collect()
}

fn start_point_excitation(model: &Model, profile_order: u32) -> plan::ExcitationPoint {
    // A one-point table at the start angle, so that equilibrium and integration see the
    // same cam state.
    let p = SpeedPlan {
        camshaft_rpm: 1.0,
        omega: 1.0,
        steps_per_revolution: 16,
        step: 1.0,
        revolutions: 1,
        settling_revolutions: 0,
        theta_start: model.theta_start,
    };
    model.excitation(&p, profile_order).points[0]
}

fn failed(draw: VariantDraw, model: &Model, errors: CamErrors, m: String) -> PreparedVariant {
    PreparedVariant {
        draw,
        network: model.nominal.clone(),
        errors,
        initial_u: vec![0.0; model.nominal.coordinates.len()],
        setup_error: Some(m),
    }
}

/// Integrates `variants` at one speed on the CPU backend; `progress` is called with the
/// number of variants finished by each block.
pub fn run_speed_cpu(
    variants: &[PreparedVariant],
    exc: &Excitation,
    layout: &MetricLayout,
    progress: &(dyn Fn(u64) + Sync),
) -> Vec<VariantResult> {
    // Variants that could not be set up are not integrated; the rest go in blocks.
    let ok = set_up(variants);
    let blocks: Vec<&[usize]> = ok.chunks(cpu::LANES).collect();
    let done: Vec<Vec<(usize, VariantResult)>> = blocks
        .par_iter()
        .map(|idx| {
            let nets: Vec<&Network> = idx.iter().map(|&i| &variants[i].network).collect();
            let errs: Vec<CamErrors> = idx.iter().map(|&i| variants[i].errors).collect();
            let init: Vec<&[f64]> = idx
                .iter()
                .map(|&i| variants[i].initial_u.as_slice())
                .collect();
            let r = cpu::integrate_block(&nets, &errs, &init, exc, layout);
            progress(idx.len() as u64);
            idx.iter()
                .zip(r)
                .map(|(&i, (status, metrics))| (i, VariantResult { status, metrics }))
                .collect()
        })
        .collect();
    let mut out = not_run(variants.len(), layout);
    for (i, r) in done.into_iter().flatten() {
        out[i] = r;
    }
    report_not_set_up(variants.len() - ok.len(), progress);
    out
}

/// Indices of the variants that were set up (the ones a backend integrates).
pub(crate) fn set_up(variants: &[PreparedVariant]) -> Vec<usize> {
    (0..variants.len())
        .filter(|&i| variants[i].setup_error.is_none())
        .collect()
}

/// One `failed` result per variant, for a backend to overwrite with what it integrates.
pub(crate) fn not_run(n: usize, layout: &MetricLayout) -> Vec<VariantResult> {
    (0..n)
        .map(|_| VariantResult {
            status: Status::Failed,
            metrics: vec![f64::NAN; layout.len()],
        })
        .collect()
}

/// Counts the variants that could not be set up as done, for the progress bar.
pub(crate) fn report_not_set_up(count: usize, progress: &(dyn Fn(u64) + Sync)) {
    if count > 0 {
        progress(count as u64);
    }
}

/// Cam lift above which `net`'s follower is on the event at `exc`'s speed (m): its own
/// clearance referred to the cam plus [`plan::ENGAGEMENT_MARGIN`], or the ramp height
/// if higher. Where the variant's own lift (eccentricity and profile error included) is
/// above it, the rigid train would hold every contact between cam and valve closed.
pub fn event_threshold(net: &Network, exc: &Excitation) -> f64 {
    let kv = net.coordinates[net.valve].kinematic_ratio;
    let lash_at_cam = if kv > 0.0 { net.valve_lash / kv } else { 0.0 };
    exc.ramp_height.max(lash_at_cam + plan::ENGAGEMENT_MARGIN)
}

/// The largest kinematic valve lift `max(0, κ_valve·h − valve_lash)` of `net` over the
/// nominal lift in `exc`, m.
pub fn kinematic_lift_max(net: &Network, exc: &Excitation) -> f64 {
    let kv = net.coordinates[net.valve].kinematic_ratio;
    exc.points
        .iter()
        .map(|p| (kv * p.lift - net.valve_lash).max(0.0))
        .fold(0.0, f64::max)
}

/// Kinematic spring safety factor of a variant at one speed (seed 003, eq 10): the
/// smallest ratio of valve-spring force (plus the gas force on the head, where the study
/// has a `[gas]` section) to the train's inertia force, reduced to the
/// valve, over the part of the event where the valve decelerates (where the spring must
/// hold the train on the cam). Infinite when nothing decelerates.
pub fn spring_safety_factor(net: &Network, exc: &Excitation) -> f64 {
    let Some(spring) = net.find_role(crate::model::network::Role::ValveSpring) else {
        return f64::NAN;
    };
    let (f0, k) = match net.elements[spring].law {
        crate::model::network::ElementLaw::Spring(s) => (s.preload, s.stiffness),
        _ => return f64::NAN,
    };
    // Gas force closing the valve, per Pa of the table's pressure difference (seed 003,
    // eq 10 adds it to the spring force): Σ c_valve·A over the gas elements.
    let gas_area: f64 = net
        .elements
        .iter()
        .filter_map(|e| match e.law {
            crate::model::network::ElementLaw::Gas(g) => Some(
                e.terms
                    .iter()
                    .filter(|t| t.coordinate == net.valve)
                    .map(|t| t.coefficient * g.area)
                    .sum::<f64>(),
            ),
            _ => None,
        })
        .sum();
    let kv = net.coordinates[net.valve].kinematic_ratio;
    let m_eff = net.effective_mass_at_valve();
    // The spring element's deflection per metre of valve lift: 1 for one lumped spring,
    // 1/(N+1) for the valve-end segment of a chain of N coil masses (whose rate is
    // (N+1)·k), so that the force at a lift is F0 + k·lift either way.
    let [e_one, _, _] = net.elements[spring].kinematic_excitation(&net.coordinates);
    let per_lift = e_one / kv;
    let mut sf = f64::INFINITY;
    for p in exc.points.iter().step_by(16) {
        let lift = (kv * p.lift - net.valve_lash).max(0.0);
        let decel = -kv * p.lift_accel;
        if lift > 0.0 && decel > 0.0 {
            sf = sf.min((f0 + k * per_lift * lift + gas_area * p.gas_pressure) / (m_eff * decel));
        }
    }
    sf
}
