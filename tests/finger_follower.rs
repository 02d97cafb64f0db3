//! The `finger_follower` topology (seed 004's end-pivot roller finger on a lash-adjuster
//! pivot) statically, by hand, and the seating-force metric on a closing with a known
//! answer. At a fixed cam lift the finger's three balances (moments about the pivot, the
//! pivot's force, the valve's) are linear in the spring force, which the network's
//! equilibrium must solve to Newton's tolerance. The shipped seed 004 study stands on its
//! hydraulic lash adjuster: its rest force and lever balance by hand, and over its measured
//! revolution the chamber refills once, at the closing ramp's end, without pumping up.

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
    model.nominal.find_element(name).expect(name)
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
        .layout
        .index("cam_contact_loss")
        .expect("cam contact monitored");
    for r in &out.results[0] {
        assert_eq!(r.status, valvetol::metrics::Status::Ok);
        assert_eq!(r.metrics[loss], 0.0, "cam contact lost");
    }
}

/// The shipped seed 004 study, as `valvetol run` reads it.
fn shipped_seed004() -> (valvetol::study::Study, Model) {
    let path = std::path::Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("studies/seed004_finger_follower.toml");
    let study = valvetol::study::Study::load(&path).unwrap_or_else(|e| panic!("{e}"));
    let model = Model::new(&study).unwrap_or_else(|e| panic!("{e}"));
    (study, model)
}

#[test]
fn the_shipped_seed004_finger_rests_on_its_lash_adjuster_with_spring_plus_supply_pressure() {
    let (_, model) = shipped_seed004();
    assert!(
        model.nominal.elements.iter().all(|e| e.name != "pivot"),
        "the shipped study still stands on the mechanical [pivot]"
    );
    let eq = &model.equilibrium;
    let f = |name: &str| eq.forces[index(&model, name)];
    // The study's header: F_s + A·p_s = 20 N + π·0.011²/4 m² × 3e5 Pa = 48.51 N, to
    // Newton's tolerance (the chamber starts at the supply pressure whatever the
    // plunger's travel).
    let hla = 20.0 + std::f64::consts::PI * 0.011f64.powi(2) / 4.0 * 3e5;
    assert!(
        (f("lash_adjuster") - hla).abs() < 1e-6 * hla,
        "HLA {} N against {hla} N",
        f("lash_adjuster")
    );
    // Moments about the roller: the valve tip gets F·a/(b − a) = 48.51 × 20/12 = 80.85 N,
    // and the seat what the 240 N spring has left (the header's 159.1 N), both to 1e-6
    // relative (Newton's tolerance; the gas force is zero at the start angle).
    let tip = hla * 20.0 / 12.0;
    assert!(
        (f("finger_valve") / tip - 1.0).abs() < 1e-6,
        "valve tip {} N against {tip} N",
        f("finger_valve")
    );
    let seat = f("valve_spring") - tip;
    assert!(
        (f("seat") / seat - 1.0).abs() < 1e-6,
        "seat {} N against {seat} N",
        f("seat")
    );
    assert!((f("seat") - 159.1).abs() < 0.1, "seat {} N", f("seat"));
}

#[test]
fn the_shipped_seed004_lash_adjuster_refills_at_the_ramp_end_and_does_not_pump_up() {
    // The nominal train over the study's measured revolution (after its 2 settling ones).
    let (study, model) = shipped_seed004();
    let t = valvetol::integrate::trace::trace(&study, &model, None, 1250.0, 1).expect("trace");
    assert_eq!(t.status, valvetol::metrics::Status::Ok);
    let rec = &t.recording;
    let h = match model.nominal.elements[index(&model, "lash_adjuster")].law {
        valvetol::model::network::ElementLaw::Hydraulic(h) => h,
        _ => panic!("lash_adjuster is hydraulic"),
    };
    let pivot = model
        .nominal
        .coordinates
        .iter()
        .position(|c| c.name == "pivot")
        .expect("pivot");
    let n = rec.time.len();
    let angle = |i: usize| rec.cam_angle_deg[i].rem_euclid(360.0);
    let (mut leaked, mut p_max) = (0.0, 0.0f64);
    for i in 1..n {
        let dt = rec.time[i] - rec.time[i - 1];
        let (p0, p1) = (rec.pressure[i - 1][0], rec.pressure[i][0]);
        leaked -= 0.5 * dt * (h.leakage_flow(p0) + h.leakage_flow(p1));
        p_max = p_max.max(p1);
        // The check valve opens only below the supply pressure: once, as the closing
        // ramp ends at 250° of cam and the finger hands the spring's load to the seat
        // (measured 250.4°–251.4°). 249°–255° allows three periods of the finger's
        // 4.2 kHz ringing on the oil column after it (1.8° each at 1250 rpm).
        if p1 < h.supply_pressure {
            let a = angle(i);
            assert!(
                (249.0..255.0).contains(&a),
                "check valve open at {a:.2}° ({:.3} bar)",
                p1 * 1e-5
            );
        }
    }
    assert!(
        rec.pressure.iter().any(|p| p[0] < h.supply_pressure),
        "the check valve never opened: nothing refills the leak-down"
    );
    // The chamber carries the lift (and the combustion load the zero-lash chain shares
    // with the seat): 30 bar against the measured 42.7 bar.
    assert!(p_max > 30e5, "peak chamber pressure {} bar", p_max * 1e-5);
    // No pump-up: over the revolution the plunger sinks by the leakage, 0.159 mm³ or
    // 1.67 µm at A = 95 mm², and the check valve gives it back; what is left of that
    // (the chamber still settling, halving each revolution) was measured 0.108 µm,
    // extending, 6.5 % of the leak-down. A pumping adjuster would gain of the order of
    // the leak-down each revolution: 15 % of it fails.
    let drift = rec.position[n - 1][pivot] - rec.position[0][pivot];
    let leak_down = leaked / h.area;
    println!(
        "leakage {:.4e} m³ ({:.3} µm of plunger), drift {:.4} µm, peak {:.2} bar",
        leaked,
        leak_down * 1e6,
        drift * 1e6,
        p_max * 1e-5
    );
    assert!(
        drift.abs() < 0.15 * leak_down,
        "plunger drift {drift} m over a leak-down of {leak_down} m"
    );
    // On the quiet base circle at the end of the revolution the HLA pushes a little more
    // than its static F_s + A·p_s = 48.51 N (the refill at the ramp end leaves the
    // chamber above the supply pressure: measured 54.0 N, +11 %); the valve would only
    // be lifted off its seat at 144 N (240 N × (b − a)/a). 20 % above the static force
    // fails a pump-up long before that.
    let hla = rec.force[n - 1][index(&model, "lash_adjuster")];
    assert!(
        (48.5..1.2 * 48.51).contains(&hla),
        "HLA {hla} N on the base circle"
    );
}
