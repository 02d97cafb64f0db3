//! Gas force on the valve head (seed 003, eq 10; seed 004, fig. 8): a cylinder pressure
//! `p(φ)` against crank angle, timed to the cam by `[gas] peak_lift_crank_deg`, pushes
//! the valve onto its seat with `(p − p_port)·A`.
//!
//! Contract checked: at low speed (quasi-static) the gas force is carried by the seat
//! while the valve is closed and by the cam while it is open, and in both cases raises
//! that element's force by exactly `Δp(φ(θ))·A` at the crank angle the timing
//! convention gives (φ = φ_peak + 2·(θ − θ_peak)); the spring safety factor of seed 003
//! eq 10 adds the gas force to the spring force.

mod common;

use std::f64::consts::PI;

use valvetol::integrate::trace::{self, Trace};
use valvetol::model::Model;

/// Valve head diameter of the test train, m.
const HEAD: f64 = 0.030;
/// Stiffnesses of `common::stiff_direct_acting`, N/m: seat, valve spring, and the cam
/// and stem contacts (each).
const K_SEAT: f64 = 1e8;
const K_SPRING: f64 = 30e3;
const K_CONTACT: f64 = 1e9;
/// A valve clearance, so that on the base circle the seat alone holds the valve (with
/// none, the seat and the cam chain share any load on a closed valve by stiffness).
const LASH: &str = "\n[lash]\nclearance_mm = 0.1\n";

/// A triangle of cylinder pressure, 1 bar at firing TDC (0° and 720°) rising linearly to
/// 21 bar at 360°, against a 1 bar port; the cam's peak lift (at cam angle 180°:
/// open 110° + rise 70°) is placed at crank 360°. So at cam angle θ (deg) the crank angle
/// is φ = 360 + 2(θ − 180) and Δp = 20·(1 − |φ − 360|/360) bar, written out by hand here
/// rather than read back from the model.
const GAS: &str = r#"
[gas]
valve_head_diameter_mm = 30
port_pressure_bar = 1
peak_lift_crank_deg = 360
crank_deg = [0, 360, 720]
pressure_bar = [1, 21, 1]
"#;

fn expected_delta_p(cam_deg: f64) -> f64 {
    let phi = 360.0 + 2.0 * (cam_deg.rem_euclid(360.0) - 180.0);
    20e5 * (1.0 - (phi - 360.0).abs() / 360.0)
}

fn nominal_trace(extra: &str, camshaft_rpm: f64) -> (Model, Trace) {
    let text = common::stiff_direct_acting(&format!("{camshaft_rpm}"), "150", extra);
    let study = common::parse(&text);
    let model = Model::new(&study).expect("model");
    let t = trace::trace(&study, &model, None, camshaft_rpm, 20).expect("trace");
    (model, t)
}

#[test]
fn gas_force_raises_the_seat_and_cam_forces_by_the_pressure_times_the_area() {
    // 120 rpm camshaft: the cam's 70° rise takes 0.1 s while the train's modes are
    // above 1 kHz, so the train follows the gas force quasi-statically.
    let rpm = 120.0;
    let (_, plain) = nominal_trace(LASH, rpm);
    let (model, gas) = nominal_trace(&format!("{LASH}{GAS}"), rpm);
    let theta0 = model.theta_start.to_degrees();
    let area = PI * HEAD * HEAD / 4.0;
    let cam_p = plain.element_force("cam_contact").unwrap();
    let cam_g = gas.element_force("cam_contact").unwrap();
    let seat_p = plain.element_force("seat").unwrap();
    let seat_g = gas.element_force("seat").unwrap();
    let lift = plain.valve_lift();
    let (mut open_n, mut closed_n) = (0, 0);
    let (mut open_err, mut closed_err) = (0.0f64, 0.0f64);
    let mut peak_expected = 0.0f64;
    for i in 0..lift.len() {
        let theta = theta0 + plain.recording.cam_angle_deg[i];
        let f_gas = expected_delta_p(theta) * area;
        peak_expected = peak_expected.max(f_gas);
        if lift[i] > 1e-3 {
            // Valve well off its seat (1 mm: 20° of cam away from the lift-off, whose
            // later start under gas load rings the train): the cam carries it, less the
            // spring force lost as the chain's two contacts give way under it.
            let share = 1.0 / (1.0 + K_SPRING * (2.0 / K_CONTACT));
            open_err = open_err.max(((cam_g[i] - cam_p[i]) - share * f_gas).abs());
            open_n += 1;
        } else if plain.recording.cam_lift[i] == 0.0 {
            // On the base circle: the seat carries it, less the spring force lost as
            // the seat gives way under it (k_spring/(k_seat + k_spring) = 0.03 %).
            let share = K_SEAT / (K_SEAT + K_SPRING);
            closed_err = closed_err.max(((seat_g[i] - seat_p[i]) - share * f_gas).abs());
            closed_n += 1;
        }
    }
    assert!(
        open_n > 100 && closed_n > 100,
        "{open_n} open, {closed_n} closed samples"
    );
    // The largest gas force the table gives the event is 1414 N (21 − 1 bar on a 30 mm
    // head) at the peak lift; the check ranges over the whole event.
    assert!(
        peak_expected > 0.999 * 20e5 * area,
        "the samples miss the peak: {peak_expected} N"
    );

    // Tolerance: the table's kinks (at 0° and 360° of crank) change the slope of the gas
    // force by 2·A·(20 bar/360°)·(2 crank°/cam°)·ω_cam = 11.3 kN/s at 120 rpm, and a
    // lightly damped mode answers a slope change Δ(dF/dt) with a force ringing of
    // amplitude Δ(dF/dt)/ω_n; the softest such mode is the valve on its seat,
    // ω_n = sqrt(k_seat/m_valve) = 4.1e4 rad/s: 0.28 N. Allowed: 1.5× that plus 0.1 N
    // (0.5 N, 0.04 % of the 1414 N peak; measured worst 0.11 N open, 0.31 N closed).
    // The pressure changes by 3.9 N per crank degree on this head: a timing off by 0.2°
    // of crank, a wrong sign, or the force on the wrong coordinate fails.
    let omega_cam_deg = rpm * 6.0;
    let slope_change = 2.0 * area * (20e5 / 360.0) * 2.0 * omega_cam_deg;
    let omega_seat = (K_SEAT / 0.060f64).sqrt();
    let tol = 0.1 + 1.5 * slope_change / omega_seat;
    eprintln!(
        "largest error: {open_err:.4} N open, {closed_err:.4} N closed, tolerance {tol:.3} N"
    );
    assert!(
        open_err < tol,
        "cam force − gas force off by {open_err} N while open (tolerance {tol} N)"
    );
    assert!(
        closed_err < tol,
        "seat force − gas force off by {closed_err} N while closed (tolerance {tol} N)"
    );
}

#[test]
fn timing_moves_the_pressure_with_the_cam() {
    // Shifting peak_lift_crank_deg by 90° must move the crank angle at every cam angle
    // by 90°: the excitation table's gas column at cam angle θ equals the triangle at
    // φ = 450 + 2(θ − 180). Exact (both are the same linear interpolation): 1e-6 Pa.
    let text = common::stiff_direct_acting(
        "60",
        "150",
        &GAS.replace("peak_lift_crank_deg = 360", "peak_lift_crank_deg = 450"),
    );
    let study = common::parse(&text);
    let model = Model::new(&study).expect("model");
    let plan = valvetol::integrate::plan::plan_for_study(&study, &model, 60.0).unwrap();
    let exc = model.excitation(&plan, study.profile_error_order);
    let dtheta = plan.step_angle().to_degrees() / (2 * valvetol::integrate::plan::SUBSTEPS) as f64;
    let mut worst = 0.0f64;
    for (k, p) in exc.points.iter().enumerate().step_by(97) {
        let theta = model.theta_start.to_degrees() + k as f64 * dtheta;
        let phi = (450.0 + 2.0 * (theta - 180.0)).rem_euclid(720.0);
        let expected = 20e5 * (1.0 - (phi - 360.0).abs() / 360.0);
        worst = worst.max((p.gas_pressure - expected).abs());
    }
    assert!(worst < 1e-6 * 20e5, "gas column off by {worst} Pa");
}

#[test]
fn safety_factor_counts_the_gas_force() {
    // Seed 003 eq 10: (spring + gas) / inertia. With a constant 5 bar difference on the
    // 30 mm head (353 N), the factor at 1000 rpm must be (F0 + k·h + 353)/(m·a) at the
    // same worst point; the worst point can move, so compare with the closed form over
    // the cycloidal deceleration. Cycloidal 8 mm over 70°: h'' = (2πL/β²) sin(2πu).
    let constant = r#"
[gas]
valve_head_diameter_mm = 30
port_pressure_bar = 1
peak_lift_crank_deg = 360
crank_deg = [0, 720]
pressure_bar = [6, 6]
"#;
    let rpm = 1000.0;
    let (_, t) = nominal_trace(constant, rpm);
    let omega = rpm * 2.0 * PI / 60.0;
    let (lift, beta) = (8e-3, 70f64.to_radians());
    let (f0, k, m) = (150.0, 30e3, 0.040 + 0.060);
    let gas = 5e5 * PI * HEAD * HEAD / 4.0;
    let mut best = f64::INFINITY;
    for i in 1..20000 {
        let u = i as f64 / 20000.0;
        let h = lift * (u - (2.0 * PI * u).sin() / (2.0 * PI));
        let h2 = 2.0 * PI * lift / (beta * beta) * (2.0 * PI * u).sin();
        if h2 < 0.0 {
            best = best.min((f0 + k * h + gas) / (m * omega * omega * -h2));
        }
    }
    let study = common::parse(&common::stiff_direct_acting("1000", "150", constant));
    let model = Model::new(&study).unwrap();
    let sf = t.metrics[valvetol::metrics::MetricLayout::for_study(&study, &model)
        .unwrap()
        .safety_factor];
    // The factor is sampled every 16 table points (8 steps, 0.8° of cam at 3600
    // steps/rev): near its minimum the ratio is flat, so 0.5 % covers the grid.
    assert!(
        (sf - best).abs() < 5e-3 * best,
        "safety factor {sf}, closed form {best}"
    );
}
