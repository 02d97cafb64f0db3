//! Integration of all variants at all speeds.
//!
//! Contract: [`prepare`] turns a study and a range of variant indices into
//! [`PreparedVariant`]s (draws, network, cam errors, static equilibrium), independent of
//! the speed and the backend. [`run_speed_cpu`] integrates them at one speed on the CPU
//! backend, blocks of [`cpu::block_width`] in parallel (rayon), and returns one
//! [`VariantResult`] per variant in index order — identical whatever the thread count.

pub mod cpu;
pub mod gpu;
/// The time grid and the excitation table, kept with the model they are built from
/// (`crate::model::plan`); named here too, where the integrators have always found them.
pub use crate::model::plan;
pub mod rotation;
pub mod trace;

use rayon::prelude::*;

use crate::metrics::{MetricLayout, Status};
use crate::model::network::Network;
use plan::{CamErrors, Excitation, SpeedPlan};

/// Preparing variants is sampling's work; named here too, where the backends and the
/// pipeline have always found it.
pub use crate::sampling::variant::{
    prepare, prepare_draws, prepare_records, PreparedVariant, VariantRecord,
};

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

/// RK4's stability limit on the imaginary axis: a vibration at ω is integrated stably by
/// a step Δt only while ω·Δt < 2√2.
pub const RK4_STABILITY_LIMIT: f64 = 2.0 * std::f64::consts::SQRT_2;

/// The `state` a diverged result carries for a contact that closed beyond the step's
/// stability limit ([`closed_contact_omega_step`]): this plus the element's index.
pub const UNSTABLE_CONTACT_STATE: usize = 1 << 20;

/// ω_e·Δt of contact `element` of `net` while closed, with ω_e² = k·Σ c²/m over its
/// terms (k its linear stiffness; c, m the lever coefficients and masses of its
/// coordinates); 0 for an element that is not a contact.
///
/// ω_e is a lower bound on the highest natural frequency of the train with that contact
/// closed (the element's own share of the mass-normalised stiffness, whose largest
/// eigenvalue the whole can only exceed), so where ω_e·Δt passes
/// [`RK4_STABILITY_LIMIT`] the step is unstable whenever the contact closes. Such a
/// contact chatters at the step rate, and the contact-switch substeps would integrate
/// that chatter stably, into plausible-looking but wrong metrics; both integrators
/// mark the variant diverged instead, at the first step it closes.
pub fn closed_contact_omega_step(net: &Network, element: usize, step: f64) -> f64 {
    let e = &net.elements[element];
    let crate::model::network::ElementLaw::Contact(c) = e.law else {
        return 0.0;
    };
    let inv_mass: f64 = e
        .terms
        .iter()
        .map(|t| t.coefficient * t.coefficient / net.coordinates[t.coordinate].mass)
        .sum();
    (c.linear * inv_mass).max(0.0).sqrt() * step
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
        Some(j)
            if j >= UNSTABLE_CONTACT_STATE
                && j - UNSTABLE_CONTACT_STATE < network.elements.len() =>
        {
            let e = j - UNSTABLE_CONTACT_STATE;
            format!(
                "the contact `{}` closed, and its own vibration (ω·Δt = {:.2}) is beyond RK4's stability limit {:.2}",
                network.elements[e].name,
                closed_contact_omega_step(network, e, plan.step),
                RK4_STABILITY_LIMIT
            )
        }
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
    // Blocks as wide as the first network's working set allows (all share its structure).
    let width = ok
        .first()
        .map_or(cpu::LANES, |&i| cpu::block_width(&variants[i].network));
    let blocks: Vec<&[usize]> = ok.chunks(width).collect();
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
    kinematic_lift_max_of(net, exc.lift_range())
}

/// [`kinematic_lift_max`] from the table's lift range ([`Excitation::lift_range`]). The same number: `κ·h − lash`
/// is monotonic in `h` (and so is its rounding), so its largest value over the table is
/// at the largest lift for `κ ≥ 0` and at the smallest for `κ < 0`.
pub fn kinematic_lift_max_of(net: &Network, (lo, hi): (f64, f64)) -> f64 {
    let kv = net.coordinates[net.valve].kinematic_ratio;
    let h = if kv >= 0.0 { hi } else { lo };
    if h.is_finite() {
        (kv * h - net.valve_lash).max(0.0)
    } else {
        0.0
    }
}

/// The terms of the kinematic spring safety factor of one network (seed 003, eq 10):
/// the valve-spring force (plus the gas force on the head) and the train's inertia force,
/// reduced to the valve, at a point of the cam; [`spring_safety_factor`] is their
/// smallest ratio over the decelerating part of the event.
#[derive(Debug, Clone, Copy)]
pub struct SpringMarginLaw {
    preload: f64,
    stiffness: f64,
    gas_area: f64,
    kv: f64,
    valve_lash: f64,
    m_eff: f64,
    per_lift: f64,
}

/// One point of [`SpringMarginLaw`]: kinematic valve lift (m), spring force available
/// and inertia force demanded (N; positive where the train decelerates, the part of the
/// event where the spring must hold it on the cam).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SpringMarginPoint {
    /// Kinematic valve lift `max(0, κ_v·h − lash)`, m.
    pub lift: f64,
    /// Spring force (plus gas force) at that lift, N.
    pub spring_force: f64,
    /// Inertia force `m_eff·(−κ_v·ḧ)`, N.
    pub inertia_force: f64,
}

impl SpringMarginLaw {
    /// The law of `net`'s valve spring; None without a linear valve spring.
    pub fn of(net: &Network) -> Option<SpringMarginLaw> {
        let spring = net.find_role(crate::model::network::Role::ValveSpring)?;
        let (preload, stiffness) = match net.elements[spring].law {
            crate::model::network::ElementLaw::Spring(s) => (s.preload, s.stiffness),
            _ => return None,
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
        // The spring element's deflection per metre of valve lift: 1 for one lumped spring,
        // 1/(N+1) for the valve-end segment of a chain of N coil masses (whose rate is
        // (N+1)·k), so that the force at a lift is F0 + k·lift either way.
        let [e_one, _, _] = net.elements[spring].kinematic_excitation(&net.coordinates);
        Some(SpringMarginLaw {
            preload,
            stiffness,
            gas_area,
            kv,
            valve_lash: net.valve_lash,
            m_eff: net.effective_mass_at_valve(),
            per_lift: e_one / kv,
        })
    }

    /// The law at one point of the cam.
    pub fn at(&self, p: &plan::ExcitationPoint) -> SpringMarginPoint {
        let lift = (self.kv * p.lift - self.valve_lash).max(0.0);
        let decel = -self.kv * p.lift_accel;
        SpringMarginPoint {
            lift,
            spring_force: self.preload
                + self.stiffness * self.per_lift * lift
                + self.gas_area * p.gas_pressure,
            inertia_force: self.m_eff * decel,
        }
    }
}

/// Kinematic spring safety factor of a variant at one speed (seed 003, eq 10): the
/// smallest ratio of valve-spring force (plus the gas force on the head, where the study
/// has a `[gas]` section) to the train's inertia force, reduced to the
/// valve, over the part of the event where the valve decelerates (where the spring must
/// hold the train on the cam). Infinite when nothing decelerates.
pub fn spring_safety_factor(net: &Network, exc: &Excitation) -> f64 {
    let Some(law) = SpringMarginLaw::of(net) else {
        return f64::NAN;
    };
    let mut sf = f64::INFINITY;
    for p in exc.step_starts().step_by(8) {
        let m = law.at(p);
        if m.lift > 0.0 && m.inertia_force > 0.0 {
            sf = sf.min(m.spring_force / m.inertia_force);
        }
    }
    sf
}
