//! The `finger_follower` topology (seed 004's end-pivot roller finger on a lash-adjuster
//! pivot) statically, by hand, and the seating-force metric on a closing with a known
//! answer. At a fixed cam lift the finger's three balances (moments about the pivot, the
//! pivot's force, the valve's) are linear in the spring force, which the network's
//! equilibrium must solve to Newton's tolerance.

mod common;

use valvetol::metrics::MetricLayout;
use valvetol::model::network::Projection;
use valvetol::model::statics::{self, CamState};
use valvetol::model::Model;

const FINGER: &str = r#"
[study]
name = "finger follower statics"
topology = "finger_follower"
samples = 1
camshaft_rpm = 1000

[cam]
law = "cycloidal"
base_radius_mm = 17
lift_mm = 5
open_deg = 110
rise_deg = 60
return_deg = 60
width_mm = 8

[finger]
inertia_kg_mm2 = 12
cam_arm_mm = 20
valve_arm_mm = 32
roller_radius_mm = 8.75

[pivot]
mass_g = 15
stiffness_n_per_mm = 2.5e4
preload_n = 20

[cam_contact]
stiffness_n_per_mm = 7e4

[finger_valve]
stiffness_n_per_mm = 4e4

[valve]
mass_g = 50

[valve_spring]
rate_n_per_mm = 32
preload_n = 240
mass_g = 20

[seat]
stiffness_n_per_mm = 1e5
"#;

fn index(model: &Model, name: &str) -> usize {
    model
        .nominal
        .elements
        .iter()
        .position(|e| e.name == name)
        .unwrap_or_else(|| panic!("{name}"))
}

#[test]
fn finger_at_a_fixed_lift_balances_by_hand() {
    let model = Model::new(&common::parse(FINGER)).expect("model");
    let net = &model.nominal;
    let h = 3e-3;
    let cam = CamState {
        lift: h,
        cos_pressure: 1.0,
        sin_pressure: 0.0,
        gas_pressure: 0.0,
    };
    let s = statics::equilibrium(net, &cam).expect("equilibrium");
    // Hand solution, r = b/a = 32/20 = 1.6. Moments about the pivot: a·F_c = b·F_v; the
    // pivot carries F_p = F_c − F_v = (r − 1)·F_s and the valve tip F_v = F_s. Compliances:
    // the pivot gives p = (F_p − F0)/k_p, the cam contact F_c/k_c at the roller (r times
    // that at the valve), the tip F_v/k_v; the finger rigid. So the valve lift is
    // y = r·h + (r − 1)·F0/k_p − F_s·C, C = (r − 1)²/k_p + r²/k_c + 1/k_v, and with
    // F_s = F0s + k·y: F_s = (F0s + k(r h + (r − 1) F0/k_p))/(1 + k C).
    let r = 1.6;
    let (k_p, k_c, k_v) = (2.5e7, 7e7, 4e7);
    let (f0, f0s, k) = (20.0, 240.0, 32e3);
    let c = (r - 1.0) * (r - 1.0) / k_p + r * r / k_c + 1.0 / k_v;
    let spring = (f0s + k * (r * h + (r - 1.0) * f0 / k_p)) / (1.0 + k * c);
    let force = |name: &str| s.forces[index(&model, name)];
    // Newton stops at a force balance of 1e-9 of the largest force: 1e-8 relative.
    let close = |a: f64, b: f64| (a / b - 1.0).abs() < 1e-8;
    assert!(
        close(force("valve_spring"), spring),
        "spring {} N, by hand {spring} N",
        force("valve_spring")
    );
    assert!(close(force("finger_valve"), spring));
    assert!(
        close(force("cam_contact"), r * spring),
        "cam {} N, by hand {} N",
        force("cam_contact"),
        r * spring
    );
    // The lever ratio of the loads: F_v/F_c = a/b = 0.625.
    assert!(close(force("finger_valve") / force("cam_contact"), 0.625));
    assert!(
        close(force("pivot"), (r - 1.0) * spring),
        "pivot {} N, by hand {} N",
        force("pivot"),
        (r - 1.0) * spring
    );
    assert_eq!(force("seat"), 0.0, "the valve is off its seat at 3 mm");
    let y = s.u[net.valve] + r * h;
    assert!(
        close(y, (spring - f0s) / k),
        "valve at {} mm, by hand {} mm",
        y * 1e3,
        (spring - f0s) / k * 1e3
    );
}

#[test]
fn on_the_base_circle_the_plunger_spring_holds_the_finger_at_zero_lash() {
    let model = Model::new(&common::parse(FINGER)).expect("model");
    let eq = &model.equilibrium;
    let f = |name: &str| eq.forces[index(&model, name)];
    // The 20 N plunger spring pushes the finger up at the pivot against the cam above the
    // roller (a = 20 mm) and the valve tip below the pad (b = 32 mm). Moments about the
    // pivot give F_v/F_c = a/b whatever the support force is (to Newton's 1e-8); the
    // support carries F_c − F_v, which is the 20 N preload plus k_p times the plunger's
    // travel, so with a rigid finger F_v = F0·a/(b − a) = 33.3 N and F_c = 53.3 N.
    assert!(
        (f("finger_valve") / f("cam_contact") - 0.625).abs() < 1e-8,
        "tip {} N, cam {} N",
        f("finger_valve"),
        f("cam_contact")
    );
    assert!((f("pivot") - (f("cam_contact") - f("finger_valve"))).abs() < 1e-6);
    // Within 1 % of the preload: the cam and tip contacts give ~1 µm under ~50 N, which
    // moves the plunger by a few nanometres, k_p·p ≈ 0.1 N (measured 20.10 N).
    assert!(
        (f("pivot") / 20.0 - 1.0).abs() < 0.01,
        "pivot {} N",
        f("pivot")
    );
    // The seat carries the spring preload less the tip's push: 240 − 33.3 N.
    assert!(
        (f("seat") - (f("valve_spring") - f("finger_valve"))).abs() < 1e-6,
        "seat {} N",
        f("seat")
    );
}

#[test]
fn kinematic_ratios_follow_the_arms_and_rigid_chains_see_no_excitation() {
    let model = Model::new(&common::parse(FINGER)).expect("model");
    let net = &model.nominal;
    let kappa = |name: &str| {
        net.coordinates
            .iter()
            .find(|c| c.name == name)
            .unwrap_or_else(|| panic!("{name}"))
            .kinematic_ratio
    };
    // θ = h/a (rad per m of roller lift), the plunger fixed, the valve b/a.
    assert!((kappa("finger") - 1.0 / 0.020).abs() < 1e-12);
    assert_eq!(kappa("pivot"), 0.0);
    assert!((kappa("valve") - 1.6).abs() < 1e-12);
    // Every element inside the rigid chain has zero kinematic excitation
    // E = Σ c·κ + s (network contract), with cos α = 1; only the seat and spring, which
    // tie the valve to the head, see the lift (E = −1.6 and +1.6).
    for e in &net.elements {
        let ex: f64 = e
            .terms
            .iter()
            .map(|t| t.coefficient * net.coordinates[t.coordinate].kinematic_ratio)
            .sum::<f64>()
            + e.lift_coefficient;
        let expected = match e.name.as_str() {
            "seat" => -1.6,
            "valve_spring" => 1.6,
            _ => 0.0,
        };
        assert!(
            (ex - expected).abs() < 1e-12,
            "{}: excitation {ex}, expected {expected}",
            e.name
        );
    }
    // The cam contact acts along the line of action, as in rocker_roller.
    let cam = &net.elements[index(&model, "cam_contact")];
    assert!(cam
        .terms
        .iter()
        .all(|t| t.projection == Projection::CosPressureAngle));
    assert_eq!(cam.lift_projection, Projection::CosPressureAngle);
}

/// Cylinder pressure that is zero (against a 1 bar port) from crank 360° to 540° and
/// rises linearly to 40 bar at crank 720° = 0°: with the peak lift (cam 180°) placed at
/// crank 360°, the valve seats (cam 250°, crank 500°) and its 10° window (crank 520°) lie
/// in the flat part, while the closed valve later carries 40 bar. A valve clearance, so
/// that on the base circle the seat alone holds the valve (with none, the seat and the
/// cam chain share any load on a closed valve by stiffness).
const GAS: &str = r#"
[lash]
clearance_mm = 0.1
[gas]
valve_head_diameter_mm = 30
port_pressure_bar = 1
peak_lift_crank_deg = 360
crank_deg = [0, 360, 540, 720]
pressure_bar = [41, 1, 1, 41]
"#;

#[test]
fn seating_force_is_the_closing_impact_not_the_gas_load_on_the_closed_valve() {
    // 120 rpm camshaft: the train's modes (above 1 kHz) follow the cam quasi-statically.
    let text =
        common::stiff_direct_acting("120", "150", GAS).replace("samples = 16", "samples = 2");
    let out = common::run(&text);
    let layout = MetricLayout::new(&out.model.nominal, out.study.orders);
    let m = &out.results[0][0].metrics;
    let at = |name: &str| m[layout.index(name).unwrap_or_else(|| panic!("{name}"))];
    // The spring preload less the 2 N tappet hold, which the stem passes to the valve.
    let rest = 150.0 - 2.0;
    // Closed-form bounds of the seating force. Below: the seat force the valve settles to
    // with no gas (preload less the 2 N tappet hold). Above: that plus an
    // undamped linear impact of the valve and tappet (0.1 kg) at the measured seating
    // velocity on the 1e8 N/m seat, v·sqrt(k·m), plus the seat damping's c·v (520 N·s/m).
    let v = at("seating_velocity_m_s");
    let upper = rest + v * (1e8f64 * 0.1).sqrt() + 520.0 * v;
    let seating = at("seating_force_peak_n");
    eprintln!("rest {rest:.3} N, seating velocity {v:.5} m/s, seating force {seating:.3} N, bound {upper:.3} N, seat max {:.1} N", at("seat_force_max_n"));
    // 0.1 N below: the settling valve's seat force oscillates about its rest value.
    assert!(
        seating >= rest - 0.1 && seating <= upper,
        "seating force {seating} N outside [{rest}, {upper}] N"
    );
    // The largest seat force over the revolution is the gas load on the closed valve:
    // rest + 40 bar × π·30²/4 mm² = rest + 2827 N, to 1 % (the cam's sampling of the
    // pressure peak and the seat/cam chain sharing of it).
    let gas = 40e5 * std::f64::consts::PI * 0.03 * 0.03 / 4.0;
    let max = at("seat_force_max_n");
    assert!(
        (max / (rest + gas) - 1.0).abs() < 0.01,
        "seat force max {max} N, expected {} N",
        rest + gas
    );
}

/// The same finger with its pivot on a hydraulic lash adjuster (all `[lash_adjuster]`
/// defaults: plunger 11 mm, spring 10 N, supply 3 bar gauge) instead of `[pivot]`.
fn finger_on_hla() -> String {
    FINGER.replace(
        "[pivot]\nmass_g = 15\nstiffness_n_per_mm = 2.5e4\npreload_n = 20\n",
        "[lash_adjuster]\nplunger_mass_g = 15\n",
    )
}

#[test]
fn on_a_hydraulic_lash_adjuster_the_pivot_carries_spring_plus_supply_pressure() {
    let text = finger_on_hla();
    assert!(
        text.contains("[lash_adjuster]"),
        "the [pivot] section was replaced"
    );
    let model = Model::new(&common::parse(&text)).expect("model");
    let eq = &model.equilibrium;
    let f = |name: &str| eq.forces[index(&model, name)];
    // At rest the chamber sits at the supply pressure (the one pressure where check-valve
    // and leakage flows balance), so the HLA pushes with F_s + A·p_s =
    // 10 + π·0.011²/4 · 3e5 = 38.51 N whatever the plunger's travel; the lever balance
    // about the pivot holds to Newton's tolerance as with the mechanical pivot.
    let expected = 10.0 + std::f64::consts::PI * 0.011f64.powi(2) / 4.0 * 3e5;
    assert!(
        (f("lash_adjuster") - expected).abs() < 1e-6 * expected,
        "HLA {} N against {expected} N",
        f("lash_adjuster")
    );
    assert!((f("finger_valve") / f("cam_contact") - 0.625).abs() < 1e-8);
    assert!((f("lash_adjuster") - (f("cam_contact") - f("finger_valve"))).abs() < 1e-6);
    // Both supports at once, or none, is refused naming the section.
    let both = text.replace(
        "[lash_adjuster]",
        "[pivot]\nmass_g = 15\nstiffness_n_per_mm = 2.5e4\n\n[lash_adjuster]",
    );
    let e = Model::new(&common::parse(&both)).unwrap_err().to_string();
    assert!(e.contains("exactly one support"), "{e}");
}

#[test]
fn a_finger_on_a_lash_adjuster_runs_with_contact_kept_at_moderate_speed() {
    // 4 variants, 1000 rpm camshaft: the HLA neither pumps the finger off the valve nor
    // lets the cam contact go (the chamber stays near supply pressure between events).
    let text = finger_on_hla().replace(
        "samples = 1",
        "samples = 4\nrevolutions = 2\nsettling_revolutions = 1",
    );
    let out = common::run(&text);
    let loss = out
        .model
        .layout
        .index("cam_contact_loss")
        .expect("cam contact monitored");
    for r in &out.results[0] {
        assert_eq!(r.status, valvetol::metrics::Status::Ok);
        assert_eq!(r.metrics[loss], 0.0, "cam contact lost");
    }
}
