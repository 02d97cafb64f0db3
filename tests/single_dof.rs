//! A single-degree-of-freedom network against its exact free and forced response, and
//! the integrator's order of convergence (DESIGN §5: closed forms, step halving).
//!
//! The network is one mass on a spring-damper whose far end is driven by the "lift":
//! `m q̈ = k (h − q) + c (ḣ − q̇)` (κ = 0, so the deviation is the position itself). The
//! excitation table is written directly, so `h(t)` is an exact sinusoid.

mod common;

use std::f64::consts::PI;

use valvetol::integrate::cpu::{self, Recording};
use valvetol::integrate::plan::{CamErrors, Excitation, ExcitationPoint, SpeedPlan};
use valvetol::metrics::{MetricLayout, Status};
use valvetol::model::network::{
    ContactLaw, Coordinate, CoordinateKind, Element, ElementLaw, FollowerGeometry, Network,
    Projection, Role, SpringLaw, Term,
};

const M: f64 = 0.1; // kg
const K: f64 = 4.0e5; // N/m → ω_n = 2000 rad/s (318 Hz)
const C: f64 = 20.0; // N·s/m → ζ = 0.05

fn network(contact: Option<ContactLaw>) -> Network {
    let law = match contact {
        Some(c) => ElementLaw::Contact(c),
        None => ElementLaw::Spring(SpringLaw {
            preload: 0.0,
            stiffness: K,
            damping: C,
        }),
    };
    // With a contact drive, a preloaded spring holds the mass on the driver (like a valve
    // spring): it separates where the drive decelerates faster than preload/m allows.
    let holding = contact.map(|_| Element {
        name: "holding_spring".into(),
        terms: vec![Term {
            coordinate: 0,
            coefficient: 1.0,
            projection: Projection::One,
        }],
        lift_coefficient: 0.0,
        lift_projection: Projection::One,
        gap: 0.0,
        law: ElementLaw::Spring(SpringLaw {
            preload: 20.0,
            stiffness: 1.0e4,
            damping: 0.0,
        }),
        role: Role::Structure,
        hertz: None,
    });
    let mut net = Network {
        topology: "sdof".into(),
        coordinates: vec![Coordinate {
            name: "mass".into(),
            kind: CoordinateKind::Translation,
            mass: M,
            kinematic_ratio: 0.0,
        }],
        elements: vec![Element {
            name: "drive".into(),
            terms: vec![Term {
                coordinate: 0,
                coefficient: -1.0,
                projection: Projection::One,
            }],
            lift_coefficient: 1.0,
            lift_projection: Projection::One,
            gap: 0.0,
            law,
            role: Role::Structure,
            hertz: None,
        }],
        valve: 0,
        valve_lash: 0.0,
        follower: FollowerGeometry::Flat,
        cam_drive: None,
    };
    net.elements.extend(holding);
    net
}

/// One "revolution" of `period` s sampled with `steps` steps; the drive is
/// `h = amp·sin(harmonic·ω·t)`.
fn table(period: f64, steps: usize, amp: f64, harmonic: f64, revolutions: u32) -> Excitation {
    let omega = 2.0 * PI / period;
    let plan = SpeedPlan {
        camshaft_rpm: 60.0 / period,
        omega,
        steps_per_revolution: steps,
        step: period / steps as f64,
        revolutions,
        settling_revolutions: 0,
        theta_start: 0.0,
    };
    let w = harmonic * omega;
    let points = common::table_times(&plan)
        .map(|t| {
            let theta = omega * t;
            ExcitationPoint {
                lift: amp * (w * t).sin(),
                lift_rate: amp * w * (w * t).cos(),
                lift_accel: -amp * w * w * (w * t).sin(),
                cos_pressure: 1.0,
                sin_pressure: 0.0,
                inv_pitch_radius: 0.0,
                cam_radius: 1.0,
                sin_theta: theta.sin(),
                cos_theta: theta.cos(),
                sin_n_theta: 0.0,
                cos_n_theta: 0.0,
                after_peak: 0.0,
                gas_pressure: 0.0,
            }
        })
        .collect();
    Excitation::from_points(plan, points, 1.0, 0.0)
}

fn integrate(net: &Network, exc: &Excitation, u0: f64) -> Recording {
    let layout = MetricLayout::new(net, 2);
    let mut rec = Recording {
        every: 1,
        ..Default::default()
    };
    let (status, _) =
        cpu::integrate_recorded(net, &CamErrors::default(), &[u0], exc, &layout, &mut rec);
    assert_eq!(status, Status::Ok);
    rec
}

fn free_exact(t: f64, u0: f64) -> f64 {
    let wn = (K / M).sqrt();
    let zeta = C / (2.0 * (K * M).sqrt());
    let wd = wn * (1.0 - zeta * zeta).sqrt();
    (-zeta * wn * t).exp() * (u0 * (wd * t).cos() + zeta * wn * u0 / wd * (wd * t).sin())
}

fn forced_exact(t: f64, amp: f64, w: f64) -> f64 {
    // Particular: u_p = Im(H e^{iwt}), H = amp (k + i c w) / (k − m w² + i c w).
    let (nr, ni) = (amp * K, amp * C * w);
    let (dr, di) = (K - M * w * w, C * w);
    let den = dr * dr + di * di;
    let (hr, hi) = ((nr * dr + ni * di) / den, (ni * dr - nr * di) / den);
    let up = |t: f64| hr * (w * t).sin() + hi * (w * t).cos();
    let upd = |t: f64| w * (hr * (w * t).cos() - hi * (w * t).sin());
    // Homogeneous part matching u(0) = 0, u'(0) = 0.
    let wn = (K / M).sqrt();
    let zeta = C / (2.0 * (K * M).sqrt());
    let sigma = zeta * wn;
    let wd = wn * (1.0 - zeta * zeta).sqrt();
    let c1 = -up(0.0);
    let c2 = (sigma * c1 - upd(0.0)) / wd;
    up(t) + (-sigma * t).exp() * (c1 * (wd * t).cos() + c2 * (wd * t).sin())
}

#[test]
fn free_response_matches_the_damped_oscillator() {
    // 20 ms with a 5 µs step: ω_n·Δt = 0.01. RK4's phase error per step is
    // (ω Δt)^5/120 ≈ 1e-12 relative, ×4000 steps ≈ 4e-9: 1e-7 of the initial
    // amplitude is a bound with margin that a wrong law (or a missing damping term,
    // which changes the amplitude by 60 % here) cannot meet.
    let net = network(None);
    let exc = table(0.02, 4000, 0.0, 1.0, 1);
    let u0 = 1e-3;
    let rec = integrate(&net, &exc, u0);
    let mut worst: f64 = 0.0;
    for (t, p) in rec.time.iter().zip(&rec.position) {
        worst = worst.max((p[0] - free_exact(*t, u0)).abs());
    }
    assert!(worst < 1e-7 * u0, "largest error {worst:e} m");
}

#[test]
fn forced_response_matches_the_closed_form() {
    // Drive at 0.8 ω_n (near resonance: amplification ≈ 2.7), from rest. Same error
    // argument as the free response; the bound is relative to the 0.1 mm drive.
    let net = network(None);
    let period = 0.02;
    let harmonic = 5.0; // w = 5·2π/0.02 = 1571 rad/s ≈ 0.785 ω_n
    let exc = table(period, 4000, 1e-4, harmonic, 2);
    let rec = integrate(&net, &exc, 0.0);
    let w = harmonic * 2.0 * PI / period;
    let mut worst: f64 = 0.0;
    let mut peak: f64 = 0.0;
    for (t, p) in rec.time.iter().zip(&rec.position) {
        worst = worst.max((p[0] - forced_exact(*t, 1e-4, w)).abs());
        peak = peak.max(p[0].abs());
    }
    assert!(
        peak > 2e-4,
        "the response should be amplified near resonance, peak {peak:e}"
    );
    assert!(
        worst < 1e-8,
        "largest error {worst:e} m against the closed form"
    );
}

/// Largest error over the run: against the closed form for the linear drive, against the
/// same integrator at a 32× finer step for the contact drive (sampled at common times).
fn error_at_end(net: &Network, steps: usize) -> f64 {
    let period = 0.004;
    let exc = table(period, steps, 1e-4, 1.0, 2);
    let rec = integrate(net, &exc, 0.0);
    if matches!(net.elements[0].law, ElementLaw::Spring(_)) {
        let w = 2.0 * PI / period;
        rec.time
            .iter()
            .zip(&rec.position)
            .map(|(t, p)| (p[0] - forced_exact(*t, 1e-4, w)).abs())
            .fold(0.0, f64::max)
    } else {
        let fine = table(period, steps * 32, 1e-4, 1.0, 2);
        let r = integrate(net, &fine, 0.0);
        rec.position
            .iter()
            .enumerate()
            .map(|(i, p)| (p[0] - r.position[32 * i][0]).abs())
            .fold(0.0, f64::max)
    }
}

#[test]
fn rk4_converges_at_fourth_order() {
    // Slope of log(error) against log(step) over two halvings must be 4 within 0.3: the
    // asymptotic range is reached when ω_n Δt ≤ 0.1 (here 0.08 → 0.02).
    let net = network(None);
    let e: Vec<f64> = [100, 200, 400]
        .iter()
        .map(|&n| error_at_end(&net, n))
        .collect();
    let slope1 = (e[0] / e[1]).log2();
    let slope2 = (e[1] / e[2]).log2();
    assert!(
        (slope1 - 4.0).abs() < 0.3 && (slope2 - 4.0).abs() < 0.3,
        "errors {e:?}, slopes {slope1:.2} {slope2:.2}"
    );
}

fn contact_orders(damping: f64) -> (Vec<f64>, Vec<f64>) {
    let contact = ContactLaw {
        linear: 0.0,
        quadratic: 0.0,
        hertz: 2.0e10, // N/m^1.5: ≈ 4e5 N/m tangent at 0.1 mm
        hertz_exponent: 1.5,
        penetration_damping: damping,
        separation_damping: damping,
        damping_depth: 2e-6,
    };
    let net = network(Some(contact));
    let e: Vec<f64> = [400, 800, 1600, 3200]
        .iter()
        .map(|&n| error_at_end(&net, n))
        .collect();
    let orders: Vec<f64> = e.windows(2).map(|w| (w[0] / w[1]).log2()).collect();
    eprintln!("contact drive, damping {damping}: errors {e:?}, observed orders {orders:?}");
    (e, orders)
}

#[test]
fn hertzian_impacts_converge_above_second_order_without_damping() {
    // The mass is driven into and out of a one-sided Hertzian contact (p = 1.5) and held
    // by a preloaded spring, so it separates and re-impacts every cycle. δ^1.5 is C¹ at
    // first touch with an unbounded second derivative: plain RK4 pays a local error of
    // order Δt^2.5 at each crossing, a global order of about 2.5 (not 4). The steps in
    // which the contact switches are integrated again as 4 substeps (plan.rs `SUBSTEPS`),
    // which takes that local error down by 4^2.5 at the same step: the measured order over
    // the three halvings is 4.2 (single halvings scatter from 1.1 to 6.8 as the crossing
    // falls at other places within the step and its substeps). Required: > 3 on average,
    // and the finest error below 1e-10 m; without the substeps the average is about 2.5.
    let (e, orders) = contact_orders(0.0);
    let mean_order = (e[0] / e[3]).log2() / 3.0;
    assert!(mean_order > 3.0, "errors {e:?}, observed orders {orders:?}");
    assert!(e[3] < 1e-10, "finest error {:e} m", e[3]);
}

#[test]
fn damped_impacts_still_converge() {
    // With contact damping the force is clipped at zero while the contact opens fast
    // (F = max(0, elastic + damping)): a kink in force, so plain RK4 drops to about first
    // order near separation (single halvings scattered between 0.6 and 1.5). With the
    // contact-switch substeps the average order over the three halvings is 2.2 measured
    // (halvings 2.0, 1.1, 3.6); the test holds it at ≥ 1.8, so that losing the substeps
    // (≈ 1) or a regression to a discontinuous force (order 0: no convergence) fails.
    let (e, orders) = contact_orders(20.0);
    let mean_order = (e[0] / e[3]).log2() / 3.0;
    assert!(mean_order > 1.8, "errors {e:?}, observed orders {orders:?}");
    assert!(e[3] < 2e-9, "finest error {:e} m", e[3]);
}
