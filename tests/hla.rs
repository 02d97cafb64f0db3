//! The hydraulic lash adjuster (seed 004, eqs 14–16) against the hydraulic equation's own
//! balances, and its integration in a valve train.
//!
//! Contract checked:
//! - leak-down: under a constant load the plunger sinks at the leakage flow over the
//!   plunger area, `ẋ = G·(P − p_s)/A` with `P` the pressure that carries the load;
//! - pump-up: below the supply pressure the plunger rises at the flow the check valve's
//!   law gives (orifice branch and laminar branch) over the area;
//! - volume balance: over a revolution of the seed 001 train the oil the check valve lets
//!   in equals what leaks out (periodic state), and the integrated pressure equation
//!   closes `∫Q dt = ∫V/β dP − A·Δx`;
//! - step halving: the plunger's trajectory converges as the step is halved.

mod common;

use std::f64::consts::PI;
use std::path::Path;

use valvetol::integrate::cpu::{self, Recording};
use valvetol::integrate::plan::{self, CamErrors, Excitation, ExcitationPoint, SpeedPlan};
use valvetol::metrics::{MetricLayout, Status};
use valvetol::model::network::{
    Coordinate, CoordinateKind, Element, ElementLaw, FollowerGeometry, HydraulicLaw, Network,
    Projection, Role, SpringLaw, Term,
};
use valvetol::model::Model;
use valvetol::study::Study;

/// The HLA of `studies/seed001_direct_acting_hla.toml` (the `[lash_adjuster]` defaults),
/// written out here rather than read from the builder.
fn law() -> HydraulicLaw {
    let d: f64 = 0.011;
    let c: f64 = 4e-6;
    HydraulicLaw {
        area: PI * d * d / 4.0,
        volume: 400e-9,
        bulk_modulus: 1e9,
        supply_pressure: 3e5,
        spring_preload: 10.0,
        check_valve_coefficient: 0.7 * 0.25e-6 * (2.0f64 / 850.0).sqrt(),
        laminar_pressure: 0.5e5,
        leakage_conductance: PI * d * c.powi(3) / (12.0 * 10e-3 * 6e-3),
    }
}

/// Plunger mass of the bench (kg) and the damper that keeps it from ringing on the oil
/// column (N·s/m; ζ ≈ 0.47 on β·A²/V0 = 22.6 N/µm).
const M: f64 = 0.05;
const C: f64 = 1000.0;

fn element(name: &str, coefficient: f64, law: ElementLaw) -> Element {
    Element {
        name: name.into(),
        terms: vec![Term {
            coordinate: 0,
            coefficient,
            projection: Projection::One,
        }],
        lift_coefficient: 0.0,
        lift_projection: Projection::One,
        gap: 0.0,
        law,
        role: Role::Structure,
        hertz: None,
    }
}

/// A bench: one plunger (κ = 0, so the cam does not move it) on the HLA, pressed into it
/// by a constant load with a damper: `m ẍ = F_load − C·ẋ − F_hla(P)`, `x = u`.
fn bench(load: f64) -> Network {
    Network {
        topology: "hla_bench".into(),
        coordinates: vec![Coordinate {
            name: "plunger".into(),
            kind: CoordinateKind::Translation,
            mass: M,
            kinematic_ratio: 0.0,
        }],
        elements: vec![
            element("lash_adjuster", 1.0, ElementLaw::Hydraulic(law())),
            // δ = −x, F = F_load + C·δ̇; its generalised force −(−1)·F pushes x positive.
            element(
                "load",
                -1.0,
                ElementLaw::Spring(SpringLaw {
                    preload: load,
                    stiffness: 0.0,
                    damping: C,
                }),
            ),
        ],
        valve: 0,
        valve_lash: 0.0,
        follower: FollowerGeometry::Flat,
        cam_drive: None,
    }
}

/// A still cam for `duration` s in `steps` steps.
fn still(duration: f64, steps: usize) -> Excitation {
    let plan = SpeedPlan {
        camshaft_rpm: 60.0 / duration,
        omega: 2.0 * PI / duration,
        steps_per_revolution: steps,
        step: duration / steps as f64,
        revolutions: 1,
        settling_revolutions: 0,
        theta_start: 0.0,
    };
    let points = common::table_times(&plan)
        .map(|_| ExcitationPoint {
            cos_pressure: 1.0,
            cam_radius: 1.0,
            ..Default::default()
        })
        .collect();
    Excitation::from_points(plan, points, 1.0, 0.0)
}

/// Integrates the bench from rest at `x = 0` and chamber pressure `p0`.
fn run_bench(load: f64, p0: f64, duration: f64) -> Recording {
    let net = bench(load);
    let layout = MetricLayout::new(&net, 1);
    let mut rec = Recording {
        every: 1,
        ..Default::default()
    };
    // 1 µs: λ·Δt = 0.13 for the check valve's fastest relaxation, ω·Δt = 0.02 for the
    // plunger on the oil column.
    let exc = still(duration, (duration / 1e-6).round() as usize);
    let (status, _) = cpu::integrate_recorded_from_pressure(
        &net,
        &CamErrors::default(),
        &[0.0],
        &[p0],
        &exc,
        &layout,
        &mut rec,
    );
    assert_eq!(status, Status::Ok);
    rec
}

/// Mean compression rate between two times, m/s.
fn rate_between(rec: &Recording, t1: f64, t2: f64) -> f64 {
    let i = rec.time.iter().position(|t| *t >= t1).unwrap();
    let j = rec
        .time
        .iter()
        .position(|t| *t >= t2)
        .unwrap_or(rec.time.len() - 1);
    (rec.position[j][0] - rec.position[i][0]) / (rec.time[j] - rec.time[i])
}

#[test]
fn leak_down_under_a_constant_load_sinks_at_the_leakage_flow_over_the_area() {
    let h = law();
    // Carry 500 N: P* = 5.2 MPa. The steady state is dP/dt = 0 with the load balanced:
    // A·ẋ = −Q_l(P*) = G·(P* − p_s), and F_load = F_s + A·P* + C·ẋ (the damper's share is
    // put into the load so that P* is exactly the pressure that carries it).
    let p_star = 5.2e6;
    let rate = h.leakage_conductance * (p_star - h.supply_pressure) / h.area;
    let load = h.spring_preload + h.area * p_star + C * rate;
    let rec = run_bench(load, p_star, 0.02);
    let measured = rate_between(&rec, 0.005, 0.02);
    // 1e-6: the start transient (the damper takes C·ẋ = 0.16 N off the oil within the
    // plunger's ~0.05 ms time constant C/k) is long over after 5 ms, and RK4 is exact on
    // the steady state (constant rate, linear leakage); measured 3e-12.
    let err = (measured / rate - 1.0).abs();
    println!("leak-down {measured:.6e} m/s, expected {rate:.6e} m/s, relative {err:.2e}");
    assert!(
        rate > 1e-4 && rate < 1e-3,
        "a plausible leak-down rate: {rate}"
    );
    assert!(err < 1e-6, "leak-down {measured} m/s, expected {rate} m/s");
    let p_end = rec.pressure.last().unwrap()[0];
    assert!(
        (p_end / p_star - 1.0).abs() < 1e-4,
        "pressure {p_end} Pa, load needs {p_star} Pa"
    );
}

#[test]
fn pump_up_from_low_pressure_follows_the_check_valve_law() {
    let h = law();
    // Two pressure drops: 1 bar (orifice branch, Q = C_d·S·sqrt(2Δp/ρ)) and 0.2 bar
    // (laminar branch, Q = Q_t·s²(5 − 3s)/2, s = Δp/Δp_t), the expected flows written from
    // the seed's formula here rather than through `check_valve_flow`.
    let k = 0.7 * 0.25e-6 * (2.0f64 / 850.0).sqrt();
    let orifice = k * 1e5f64.sqrt();
    let s = 0.2 / 0.5;
    let laminar = k * 0.5e5f64.sqrt() * s * s * (5.0 - 3.0 * s) / 2.0;
    for (dp, q_cv) in [(1e5, orifice), (0.2e5, laminar)] {
        let p_star = h.supply_pressure - dp;
        // Steady pump-up: A·ẋ = −(Q_cv + Q_l) (the plunger rises, ẋ < 0), and the load is
        // what the plunger then carries, F_s + A·P* + C·ẋ.
        let rate = -(q_cv + h.leakage_conductance * dp) / h.area;
        let load = h.spring_preload + h.area * p_star + C * rate;
        // From a drained chamber, 0 bar gauge.
        let rec = run_bench(load, 0.0, 0.004);
        let measured = rate_between(&rec, 0.002, 0.004);
        let err = (measured / rate - 1.0).abs();
        println!(
            "pump-up at Δp {dp} Pa: {measured:.6e} m/s, expected {rate:.6e}, relative {err:.2e}"
        );
        // 1e-6: the transient from the drained start decays with the check valve's rate
        // (~1e4–1e5 1/s) and the plunger's C/k, and is gone by 2 ms; the chamber volume
        // grows by a few % over the run, which changes nothing in the steady state
        // (dP/dt = 0). Measured 1e-13.
        assert!(err < 1e-6, "pump-up {measured} m/s, expected {rate} m/s");
        let p_end = rec.pressure.last().unwrap()[0];
        assert!(
            (p_end - p_star).abs() < 1e-3 * dp,
            "pressure {p_end} Pa, expected {p_star} Pa"
        );
    }
}

/// The seed 001 study at one speed, `measured` revolutions after `settling` ones.
fn seed001(rpm: f64, measured: u32, settling: u32) -> (Study, Model) {
    let revolutions = measured + settling;
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("studies/seed001_direct_acting_hla.toml");
    let text = std::fs::read_to_string(&path).unwrap();
    let text = text
        .replace(
            "camshaft_rpm = [350, 750, 1000, 1250, 2000]",
            &format!("camshaft_rpm = {rpm}"),
        )
        .replace("revolutions = 3", &format!("revolutions = {revolutions}"))
        .replace(
            "settling_revolutions = 2",
            &format!("settling_revolutions = {settling}"),
        );
    let study = Study::parse(&text, &path).unwrap();
    let model = Model::new(&study).unwrap();
    (study, model)
}

/// The nominal seed 001 train at `rpm` with `steps` steps per revolution, every step
/// recorded.
fn run_train(study: &Study, model: &Model, rpm: f64, steps: Option<usize>) -> Recording {
    run_train_metrics(study, model, rpm, steps).0
}

/// As [`run_train`], with the run's metric vector.
fn run_train_metrics(
    study: &Study,
    model: &Model,
    rpm: f64,
    steps: Option<usize>,
) -> (Recording, Vec<f64>) {
    let mut plan = plan::plan_for_study(study, model, rpm).unwrap();
    if let Some(n) = steps {
        plan.steps_per_revolution = n;
        plan.step = 60.0 / rpm / n as f64;
    }
    let exc = model.excitation(&plan, study.profile_error_order);
    let mut rec = Recording {
        every: 1,
        ..Default::default()
    };
    let (status, metrics) = cpu::integrate_recorded(
        &model.nominal,
        &CamErrors::default(),
        &model.equilibrium.u,
        &exc,
        &valvetol::metrics::MetricLayout::for_study(study, model).unwrap(),
        &mut rec,
    );
    assert_eq!(status, Status::Ok);
    (rec, metrics)
}

/// Index of the train's `lash_adjuster` element.
fn lash_adjuster_element(model: &Model) -> usize {
    model.nominal.find_element("lash_adjuster").unwrap()
}

fn compression(model: &Model, rec: &Recording, i: usize) -> f64 {
    let c = &model.nominal.coordinates;
    let t = c.iter().position(|c| c.name == "tappet").unwrap();
    let p = c.iter().position(|c| c.name == "plunger").unwrap();
    rec.position[i][t] - rec.position[i][p]
}

#[test]
fn over_a_revolution_the_check_valve_refills_what_leaks_out() {
    let rpm = 2000.0;
    let (study, model) = seed001(rpm, 1, 2);
    let h = match model.nominal.elements[lash_adjuster_element(&model)].law {
        ElementLaw::Hydraulic(h) => h,
        _ => panic!("lash_adjuster is hydraulic"),
    };
    let rec = run_train(&study, &model, rpm, None);
    let n = rec.time.len();
    let (mut v_cv, mut v_leak, mut v_p) = (0.0, 0.0, 0.0);
    let mut p_max = 0.0f64;
    for i in 1..n {
        let dt = rec.time[i] - rec.time[i - 1];
        let (p0, p1) = (rec.pressure[i - 1][0], rec.pressure[i][0]);
        p_max = p_max.max(p1);
        let cv = |p: f64| h.check_valve_flow(h.supply_pressure - p);
        v_cv += 0.5 * dt * (cv(p0) + cv(p1));
        v_leak -= 0.5 * dt * (h.leakage_flow(p0) + h.leakage_flow(p1));
        let vol = |i: usize| h.chamber_volume(compression(&model, &rec, i));
        v_p += 0.5 * (vol(i - 1) + vol(i)) / h.bulk_modulus * (p1 - p0);
    }
    let dx = compression(&model, &rec, n - 1) - compression(&model, &rec, 0);
    // The integrated eq 14: ∫(Q_cv + Q_l) dt = ∫V/β dP − A·Δx.
    let closure = (v_cv - v_leak) - (v_p - h.area * dx);
    println!(
        "per revolution: check valve in {v_cv:.4e} m³, leakage out {v_leak:.4e} m³, \
         ∫V/β dP {v_p:.4e}, A·Δx {:.4e}, closure {closure:.3e}, peak pressure {:.2} MPa",
        h.area * dx,
        p_max * 1e-6
    );
    // The lift loads the chamber to ~50 bar, so it must leak during every event.
    assert!(p_max > 3e6, "peak chamber pressure {p_max} Pa");
    // 1 %: after two settling revolutions the train nearly repeats itself, so what the
    // check valve lets in on the base circle is what leaked out over the lift. The rest is
    // the oil still being stored (∫V/β dP − A·Δx, the chamber ends the revolution a little
    // fuller than it began): measured 0.48 %.
    let imbalance = (v_cv - v_leak).abs() / v_leak;
    assert!(
        imbalance < 0.01,
        "refill {v_cv} m³ against leakage {v_leak} m³"
    );
    // 1e-3 of the leakage volume: the trapezoid rule on the recorded samples against
    // RK4's stages, whose error is largest on the check valve's refill spike, a few
    // dozen steps wide; measured 1.2e-4.
    assert!(
        closure.abs() < 1e-3 * v_leak,
        "eq 14 does not close: {closure} m³ of {v_leak} m³"
    );
}

#[test]
fn the_plunger_trajectory_converges_as_the_step_is_halved() {
    let rpm = 2000.0;
    let (study, model) = seed001(rpm, 1, 1);
    let base = 20_000;
    let runs: Vec<Recording> = [1, 2, 4]
        .iter()
        .map(|k| run_train(&study, &model, rpm, Some(base * k)))
        .collect();
    // Compare the plunger compression at the coarse grid's sample times.
    let diff = |a: usize, b: usize| {
        let (ka, kb) = (1usize << a, 1usize << b);
        (0..runs[0].time.len())
            .map(|i| {
                (compression(&model, &runs[a], i * ka) - compression(&model, &runs[b], i * kb))
                    .abs()
            })
            .fold(0.0f64, f64::max)
    };
    let (d01, d12) = (diff(0, 1), diff(1, 2));
    let ratio = d01 / d12;
    let range = (0..runs[2].time.len())
        .map(|i| compression(&model, &runs[2], i))
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), x| {
            (lo.min(x), hi.max(x))
        });
    println!(
        "max |Δx|: h vs h/2 {d01:.3e} m, h/2 vs h/4 {d12:.3e} m, ratio {ratio:.2}, range {:.3e} m",
        range.1 - range.0
    );
    // > 3: at least second order (ratio 4; first order gives 2, RK4 on smooth forces 16).
    // The seat contact's force has a kink where the valve lifts off and lands, and the
    // check valve's laminar branch is C¹ only, which caps the global order at 2 for this
    // trajectory; measured 4.1. (With the check valve's first laminar form, a kink at
    // zero flow, the ratio was 1.5: the reason for the C¹ cubic.)
    assert!(ratio > 3.0, "step halving ratio {ratio}");
    // And the finest pair agrees to 1e-3 of the compression's range (25.6 µm, the oil
    // column under the lift's load): measured 1.2e-6.
    assert!(
        d12 < 1e-3 * (range.1 - range.0),
        "h/2 vs h/4 differ by {d12} m"
    );
}

#[test]
fn the_modes_see_the_oil_column_and_the_step_resolves_the_check_valve() {
    use valvetol::model::statics::{self, CamState, StaticState};
    let h = law();
    // The bench: the plunger on the oil column alone (the load has no stiffness), so its
    // one mode is sqrt(β·A²/V0 / m)/2π; written from the parameters, not from the law.
    // (The bench has no static equilibrium of its own: the oil's static force does not
    // depend on the position, so the state is given.)
    let net = bench(100.0);
    let state = StaticState {
        u: vec![0.0],
        deflections: vec![0.0, 0.0],
        forces: vec![100.0, 100.0],
        iterations: 0,
        residual: 0.0,
    };
    let modes = statics::modes(&net, &state, &CamState::BASE_CIRCLE);
    let k = 1e9 * h.area * h.area / 400e-9;
    let expected = (k / M).sqrt() / (2.0 * PI);
    // 1e-12: one eigenvalue of a 1×1 matrix, round-off only.
    assert!(
        (modes[0].frequency_hz / expected - 1.0).abs() < 1e-12,
        "{} Hz, expected {expected} Hz",
        modes[0].frequency_hz
    );
    // The seed 001 train: the check valve's fastest rate λ = β/V0·(25/18·Q_t/Δp_t + G)
    // sets the step (0.25/λ), faster than any mechanical mode there.
    let (study, model) = seed001(2000.0, 1, 1);
    let qt = h.check_valve_coefficient * (0.5e5f64).sqrt();
    let lambda = 1e9 / 400e-9 * (25.0 / 18.0 * qt / 0.5e5 + h.leakage_conductance);
    let mechanical = model
        .modes
        .iter()
        .map(|m| m.frequency_hz)
        .fold(0.0, f64::max);
    assert!(
        lambda / (2.0 * PI) > mechanical,
        "λ/2π {} Hz",
        lambda / (2.0 * PI)
    );
    // At rest the chamber sits at the supply pressure: the static force of the train's
    // lash adjuster is F_s + A·p_s (10 N + 28.5 N), round-off only.
    let e = lash_adjuster_element(&model);
    let f = model.equilibrium.forces[e];
    assert!(
        (f - (10.0 + h.area * 3e5)).abs() < 1e-9,
        "static force {f} N"
    );
    let plan = plan::plan_for_study(&study, &model, 2000.0).unwrap();
    // The grid rounds the step down to a whole number of steps per revolution: within
    // one step in 17 000.
    let ratio = plan.step * lambda / 0.25;
    assert!(ratio <= 1.0 && ratio > 0.9999, "λ·Δt / 0.25 = {ratio}");
}

#[test]
fn a_step_too_long_for_the_check_valve_is_reported_as_diverged() {
    // 200 µs: ω·Δt ≈ 4.2 for the plunger on the oil column (RK4 is stable below 2.83),
    // so its oscillation grows without bound once the check valve has shut; a drained
    // chamber squeezed by 500 N must end as Diverged, not as numbers. (A step too long for
    // the check valve alone does not diverge: the valve is one-sided and shuts on any
    // overshoot, so the step rule, not the divergence check, guards that accuracy.)
    let load = 500.0;
    let net = bench(load);
    let layout = MetricLayout::new(&net, 1);
    let mut rec = Recording {
        every: 1,
        ..Default::default()
    };
    let exc = still(0.02, 100);
    let (status, metrics) = cpu::integrate_recorded_from_pressure(
        &net,
        &CamErrors::default(),
        &[0.0],
        &[0.0],
        &exc,
        &layout,
        &mut rec,
    );
    assert_eq!(status, Status::Diverged);
    // No metrics: the first two slots say only where it diverged (the step) and which
    // state (the chamber, after the bench's one coordinate).
    let r = valvetol::integrate::VariantResult { status, metrics };
    let (_, state) = valvetol::integrate::divergence(&r).expect("where it diverged");
    assert_eq!(state, Some(1), "the chamber pressure, state 1 of the bench");
    assert!(r.metrics[2..].iter().all(|m| m.is_nan()));
}

/// The lash adjuster's metrics are the extremes of its force and chamber pressure over
/// the measured revolution: the same f64 numbers the recording holds at every step, so
/// they must agree exactly; and they say what the chamber does (loaded to tens of bar on
/// the lift, back near the gallery pressure on the base circle).
#[test]
fn the_lash_adjuster_metrics_are_the_extremes_of_its_force_and_pressure() {
    let rpm = 2000.0;
    let (study, model) = seed001(rpm, 1, 2);
    let layout = &valvetol::metrics::MetricLayout::for_study(&study, &model).unwrap();
    let e = lash_adjuster_element(&model);
    let (rec, metrics) = run_train_metrics(&study, &model, rpm, None);
    let get = |name: &str| metrics[layout.index(name).unwrap()];
    let f: Vec<f64> = rec.force.iter().map(|f| f[e]).collect();
    let p: Vec<f64> = rec.pressure.iter().map(|p| p[0]).collect();
    let max = |v: &[f64]| v.iter().copied().fold(f64::NEG_INFINITY, f64::max);
    let min = |v: &[f64]| v.iter().copied().fold(f64::INFINITY, f64::min);
    assert_eq!(get("lash_adjuster_force_max_n"), max(&f));
    assert_eq!(get("lash_adjuster_force_min_n"), min(&f));
    assert_eq!(get("lash_adjuster_pressure_max_bar"), max(&p) * 1e-5);
    assert_eq!(get("lash_adjuster_pressure_min_bar"), min(&p) * 1e-5);
    let (p_max, p_min) = (
        get("lash_adjuster_pressure_max_bar"),
        get("lash_adjuster_pressure_min_bar"),
    );
    println!(
        "lash adjuster: force {:.1}–{:.1} N, chamber {p_min:.2}–{p_max:.1} bar",
        get("lash_adjuster_force_min_n"),
        get("lash_adjuster_force_max_n")
    );
    // The lift loads the chamber far above the 3 bar gallery (measured 61.6 bar), and on
    // the base circle it falls below the gallery, where the check valve refills it
    // (measured 1.88 bar): the refill needs P < p_s, and a chamber that never fell below
    // p_s would not have refilled what leaked. It stays above 0 gauge (measured 1.9 bar),
    // so the oil is never under tension.
    assert!(p_max > 30.0, "{p_max} bar");
    assert!(p_min > 0.0 && p_min < 3.0, "{p_min} bar");
    // Never below the plunger spring's preload (10 N): the force has no pulling branch.
    assert!(get("lash_adjuster_force_min_n") >= 10.0);
}
