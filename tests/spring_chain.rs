//! The valve spring as a chain of coil masses (seed 004, eq 13) and from its wire
//! geometry (seed 003, eqs 11–14):
//!
//! - the surge frequency of a fixed–fixed chain against the closed form `½·sqrt(k/m_s)`:
//!   N coil masses of `m_s/(N+1)` on N+1 segments of rate `(N+1)·k` have the lowest mode
//!   `ω = 2·sqrt((N+1)k/(m_s/(N+1)))·sin(π/(2(N+1)))`, i.e. `f = ½·sqrt(k/m_s)·sinc(x)` with
//!   `x = π/(2(N+1))`: the discrete chain undershoots the continuum by `1 − sinc(x) ≈
//!   x²/6`, 0.84 % at N = 6 and 0.24 % at N = 12;
//! - coil clash occurs when the valve lift exceeds the coil gap, and not otherwise, with
//!   the quasi-static clash force the series chain gives;
//! - the rate from the wire geometry and the Wahl-corrected shear stress metric;
//! - the lumped default (no new keys) is the same network as before: one spring element,
//!   a third of the spring's mass on the valve.

mod common;

use std::f64::consts::PI;

use valvetol::metrics::Status;
use valvetol::model::network::{ElementLaw, Role};
use valvetol::model::Model;

/// A direct-acting train: 8 mm cycloidal lift, spring 30 N/mm, 30 g, 300 N preload.
/// `spring_extra` goes into `[valve_spring]`; `valve_g` is the valve mass.
fn train(camshaft_rpm: f64, valve_g: f64, spring_extra: &str) -> String {
    format!(
        r#"
[study]
name = "spring chain"
topology = "direct_acting"
samples = 1
seed = 1
camshaft_rpm = {camshaft_rpm}
revolutions = 2
settling_revolutions = 1

[cam]
law = "cycloidal"
base_radius_mm = 30
lift_mm = 8
open_deg = 110
rise_deg = 70
return_deg = 70
width_mm = 15

[tappet]
mass_g = 40

[cam_contact]
stiffness_n_per_mm = 1e6
damping_n_s_per_m = 1000

[stem_contact]
stiffness_n_per_mm = 1e6
damping_n_s_per_m = 1000

[valve]
mass_g = {valve_g}

[valve_spring]
rate_n_per_mm = 30
preload_n = 300
mass_g = 30
damping_n_s_per_m = 0
{spring_extra}

[seat]
stiffness_n_per_mm = 1e5
damping_n_s_per_m = 520
"#
    )
}

/// Lowest natural frequency of the modes in which the coil masses carry most of the
/// kinetic energy.
fn surge_frequency(coils: usize) -> f64 {
    // A valve of 1e6 kg pins the spring's valve end (its own mode sits near 0.05 Hz; at
    // 1000 kg it still shifted the surge by 2.7e-6): the chain is fixed–fixed.
    let text = train(1000.0, 1e9, &format!("coil_masses = {coils}"));
    let model = Model::new(&common::parse(&text)).expect("model");
    model
        .modes
        .iter()
        .find(|m| {
            m.participation
                .iter()
                .filter(|(n, _)| n.starts_with("coil_"))
                .map(|(_, p)| p)
                .sum::<f64>()
                > 0.5
        })
        .expect("a surge mode")
        .frequency_hz
}

#[test]
fn surge_frequency_of_the_coil_chain_converges_on_the_fixed_fixed_closed_form() {
    let continuum = 0.5 * (30e3f64 / 0.030).sqrt(); // 500 Hz
    let mut last_error = f64::INFINITY;
    for n in [2usize, 6, 12] {
        let f = surge_frequency(n);
        let x = PI / (2.0 * (n as f64 + 1.0));
        let discrete = continuum * x.sin() / x;
        // The modal analysis must reproduce the discrete chain's closed form to 1e-6 (the
        // pinned valve's own shift is ~3e-9).
        assert!(
            (f / discrete - 1.0).abs() < 1e-6,
            "N = {n}: {f:.4} Hz, discrete chain closed form {discrete:.4} Hz"
        );
        let error = 1.0 - f / continuum;
        eprintln!(
            "N = {n}: surge {f:.3} Hz, {:.3} % below {continuum:.1} Hz",
            error * 100.0
        );
        // Converges from below, monotonically, as x²/6.
        assert!(error > 0.0 && error < last_error, "N = {n}: error {error}");
        last_error = error;
        if n >= 6 {
            // 1 − sinc(π/14) = 0.84 %: within 1 % from N = 6 on.
            assert!(error < 0.01, "N = {n}: {f:.2} Hz vs {continuum:.2} Hz");
        }
    }
    // At N = 12, 0.243 % low (x²/6 = π²/(24·169) = 0.2433 %, the next term 3e-6).
    assert!(
        (last_error - 0.002433).abs() < 2e-5,
        "N = 12 error {last_error}"
    );
}

fn coil_clash_run(gap_mm: f64) -> (f64, f64) {
    // 300 rpm: the coils' inertia forces are ~1 N, so the chain is compressed uniformly
    // (quasi-static) and clashes exactly when the 8 mm lift exceeds the coil gap.
    let text = train(
        300.0,
        60.0,
        &format!("coil_masses = 4\ncoil_gap_mm = {gap_mm}"),
    );
    let out = common::run(&text);
    let r = &out.results[0][0];
    assert_eq!(r.status, Status::Ok);
    let layout = &out.layout;
    let event = layout.index("coil_clash").expect("coil_clash metric");
    let force = layout
        .index("coil_clash_force_max_n")
        .expect("force metric");
    (r.metrics[event], r.metrics[force])
}

#[test]
fn coils_clash_when_the_lift_exceeds_the_coil_gap_and_not_otherwise() {
    let (clash, force) = coil_clash_run(8.5);
    assert_eq!(
        clash, 0.0,
        "clash with 0.5 mm of gap left (force {force} N)"
    );
    assert_eq!(force, 0.0);
    let (clash, force) = coil_clash_run(7.5);
    eprintln!("coil gap 7.5 mm: clash force {force:.2} N");
    assert_eq!(clash, 1.0, "no clash with the lift 0.5 mm past the gap");
    // Quasi-static series chain: every segment takes 1/5 of the lift and 1/5 of the gap,
    // so each clash contact (10 × the segment rate 5k) closes by (8 − 7.5)/5 mm and
    // carries 10·5k·0.1 mm = 10·k·0.5 mm = 150 N, less the ≈ 1.4 µm the two 1e9 N/m
    // contacts take off the valve lift under ≈ 690 N (0.3 %). 3 % covers the dynamic part
    // at 300 rpm (valve-side inertia ≈ 5 N at the nose, coil inertia ≈ 1 N).
    assert!(
        (force / 149.6 - 1.0).abs() < 0.03,
        "clash force {force:.1} N, expected 149.6 N"
    );
}

#[test]
fn lumped_default_is_one_spring_with_a_third_of_its_mass_on_the_valve() {
    let model = Model::new(&common::parse(&train(1000.0, 60.0, ""))).expect("model");
    let net = &model.nominal;
    assert_eq!(net.coordinates.len(), 2);
    // Exactly 60 g + 30 g / 3, as the builder wrote it before coil chains existed.
    assert_eq!(net.coordinates[net.valve].mass, 60e-3 + 30e-3 / 3.0);
    let springs: Vec<_> = net
        .elements
        .iter()
        .filter(|e| matches!(e.law, ElementLaw::Spring(_)) && e.name != "tappet_hold")
        .collect();
    assert_eq!(springs.len(), 1);
    assert_eq!(springs[0].role, Role::ValveSpring);
    let study = common::parse(&train(1000.0, 60.0, ""));
    let layout = valvetol::metrics::MetricLayout::for_study(&study, &model).expect("layout");
    assert!(layout.index("coil_clash").is_none());
    assert!(layout.index("valve_spring_shear_stress_max_mpa").is_none());
    // Writing the defaults out changes nothing.
    let explicit = Model::new(&common::parse(&train(
        1000.0,
        60.0,
        "coil_masses = 0\ncoil_gap_mm = 0",
    )))
    .expect("model");
    assert_eq!(explicit.nominal, model.nominal);
}

#[test]
fn chain_mass_and_rate_add_up_to_the_lumped_spring() {
    // Statically the chain is the lumped spring: same preload and rate at the valve, so
    // the same equilibrium (u = 0 on the seat) and the same kinematic mass at the valve,
    // Σ m_j κ_j² → m_s/3 (the discrete sum gives m_s·(N(2N+1)/(6(N+1)²) + 1/(2(N+1)))).
    let n: f64 = 6.0;
    let model = Model::new(&common::parse(&train(1000.0, 60.0, "coil_masses = 6"))).expect("m");
    let net = &model.nominal;
    assert_eq!(net.coordinates.len(), 8);
    let kv = net.coordinates[net.valve].kinematic_ratio;
    let spring_share: f64 = net
        .coordinates
        .iter()
        .filter(|c| c.name.starts_with("coil_"))
        .map(|c| c.mass * (c.kinematic_ratio / kv).powi(2))
        .sum::<f64>()
        + (net.coordinates[net.valve].mass - 60e-3);
    let expected = 30e-3 * (n * (2.0 * n + 1.0) / (6.0 * (n + 1.0).powi(2)) + 0.5 / (n + 1.0));
    assert!(
        (spring_share / expected - 1.0).abs() < 1e-12,
        "{spring_share}"
    );
    // Within 2.5 % of the Rayleigh third for N = 6 (it is 10.10 g against 10 g).
    assert!((spring_share / 10e-3 - 1.0).abs() < 0.025, "{spring_share}");
    // The chain holds the valve on its seat with the lumped spring's force (300 N less
    // the 0.09 N the 3 µm of seat deflection takes off): the same to 1e-6 N, Newton's
    // tolerance.
    let lumped = Model::new(&common::parse(&train(1000.0, 60.0, ""))).expect("m");
    let force =
        |m: &Model| m.equilibrium.forces[m.nominal.find_role(Role::ValveSpring).expect("spring")];
    assert!(
        (force(&model) - force(&lumped)).abs() < 1e-6,
        "{} vs {}",
        force(&model),
        force(&lumped)
    );
    assert!((force(&lumped) - 300.0).abs() < 0.2);
}

#[test]
fn rate_from_the_wire_geometry_and_the_shear_stress_metric() {
    // d = 4 mm, D = 24 mm, n = 6.04 active coils, G = 79.3 GPa: k = 30.40 N/mm (see
    // spring::tests for the hand calculation at n = 6); within 10 % of the given 30 N/mm.
    let geometry = "wire_diameter_mm = 4\nmean_diameter_mm = 24\nactive_coils = 6.04";
    let out = common::run(&train(1000.0, 60.0, geometry));
    let layout = &out.layout;
    let stress = layout
        .index("valve_spring_shear_stress_max_mpa")
        .expect("stress metric");
    let force = layout.index("valve_spring_force_max_n").expect("force");
    let r = &out.results[0][0];
    // τ = K_w·8FD/(πd³), C = 6, K_w = 1.2525: 1.1961 MPa per N (exact arithmetic).
    let per_n = 1.2525 * 8.0 * 0.024 / (PI * 0.004f64.powi(3)) * 1e-6;
    assert!(
        (r.metrics[stress] / (r.metrics[force] * per_n) - 1.0).abs() < 1e-12,
        "{} MPa for {} N",
        r.metrics[stress],
        r.metrics[force]
    );
    // Leaving the rate out derives it from the geometry: 30.40 N/mm.
    let text = train(1000.0, 60.0, geometry).replace("rate_n_per_mm = 30\n", "");
    let model = Model::new(&common::parse(&text)).expect("model");
    let spring = model.nominal.find_role(Role::ValveSpring).expect("spring");
    let ElementLaw::Spring(s) = model.nominal.elements[spring].law else {
        panic!("spring law")
    };
    let k = 79.3e9 * 0.004f64.powi(4) / (8.0 * 0.024f64.powi(3) * 6.04);
    assert!((s.stiffness / k - 1.0).abs() < 1e-12, "{} N/m", s.stiffness);
}
