//! The pushrod (OHV) topology and the camshaft bearing, statically, by hand: at a fixed
//! cam lift the force balance of cam → lifter → pushrod → rocker → valve is one linear
//! equation in the spring force, which the network's equilibrium must solve to Newton's
//! tolerance. This holds the builder's lever terms (L1, L2), the lash, the rocker hold
//! force and the bearing compliance to their written meaning.

mod common;

use valvetol::model::network::Role;
use valvetol::model::statics::{self, CamState};
use valvetol::model::Model;

const PUSHROD: &str = r#"
[study]
name = "pushrod statics"
topology = "pushrod"
samples = 1
camshaft_rpm = 1000

[cam]
law = "cycloidal"
base_radius_mm = 20
lift_mm = 7
open_deg = 110
rise_deg = 80
return_deg = 80
width_mm = 15

[lifter]
mass_g = 55

[cam_contact]
stiffness_n_per_mm = 7e4

[lifter_pushrod]
stiffness_n_per_mm = 5e4

[pushrod]
mass_g = 40
stiffness_n_per_mm = 23400

[pushrod_rocker]
stiffness_n_per_mm = 5e4

[rocker]
inertia_kg_mm2 = 60
follower_arm_mm = 24
valve_arm_mm = 36
hold_force_n = 5

[rocker_valve]
stiffness_n_per_mm = 4e4

[lash]
clearance_mm = 0.3

[valve]
mass_g = 110

[valve_spring]
rate_n_per_mm = 58
preload_n = 500
mass_g = 70

[seat]
stiffness_n_per_mm = 1e5

[camshaft]
mass_g = 400
vertical_bearing_n_per_mm = 2e5
"#;

#[test]
fn pushrod_train_at_a_fixed_lift_balances_by_hand() {
    let model = Model::new(&common::parse(PUSHROD)).expect("model");
    let net = &model.nominal;
    let h = 5e-3;
    let cam = CamState {
        lift: h,
        cos_pressure: 1.0,
        sin_pressure: 0.0,
        gas_pressure: 0.0,
    };
    let s = statics::equilibrium(net, &cam).expect("equilibrium");
    // Hand solution. r = L2/L1 = 1.5; the cam side's compliance in series (cam contact,
    // lifter–pushrod, pushrod, pushrod–rocker, camshaft bearing) carries the cam force
    // F_c = r·F_s + H (H the 5 N hold at the pushrod end); the rocker–valve contact the
    // spring force F_s. Valve lift y = r·(h − F_c·C) − lash − F_s/k_rv, F_s = F0 + k·y:
    // F_s·(1 + k(r²C + 1/k_rv)) = F0 + k(r·h − r·H·C − lash).
    let r = 1.5;
    let hold = 5.0;
    let compliance = 1.0 / 7e7 + 1.0 / 5e7 + 1.0 / 2.34e7 + 1.0 / 5e7 + 1.0 / 2e8;
    let (f0, k, k_rv, lash) = (500.0, 58e3, 4e7, 0.3e-3);
    let spring_force = (f0 + k * (r * h - r * hold * compliance - lash))
        / (1.0 + k * (r * r * compliance + 1.0 / k_rv));
    let cam_force = r * spring_force + hold;
    let force = |name: &str| s.forces[net.find_element(name).expect(name)];
    // Newton stops at a force balance of 1e-9 of the largest force: 1e-8 relative.
    let close = |a: f64, b: f64| (a / b - 1.0).abs() < 1e-8;
    assert!(
        close(force("valve_spring"), spring_force),
        "spring {} N, by hand {spring_force} N",
        force("valve_spring")
    );
    assert!(close(force("rocker_valve"), spring_force));
    for c in ["cam_contact", "lifter_pushrod", "pushrod", "pushrod_rocker"] {
        assert!(
            close(force(c), cam_force),
            "{c}: {} N, by hand {cam_force} N",
            force(c)
        );
    }
    // The bearing carries the cam force back (it pulls: a spring element, negative).
    assert!(close(-force("camshaft_bearing"), cam_force));
    assert_eq!(
        force("seat"),
        0.0,
        "the valve is off its seat at 5 mm of cam lift"
    );
    // Valve lift from the hand solution: r·h − lash − elastic losses.
    let valve_lift = (spring_force - f0) / k;
    let u_valve = s.u[net.valve];
    assert!(
        ((u_valve + r * h) / valve_lift - 1.0).abs() < 1e-8,
        "valve at {} mm, by hand {} mm",
        (u_valve + r * h) * 1e3,
        valve_lift * 1e3
    );
}

#[test]
fn on_the_base_circle_the_hold_force_closes_the_cam_side_and_the_lash_stays_open() {
    let model = Model::new(&common::parse(PUSHROD)).expect("model");
    let net = &model.nominal;
    let eq = &model.equilibrium;
    let i = |name: &str| net.find_element(name).expect(name);
    // The 5 N hold at the pushrod end is all the cam side carries (to 1e-6 N).
    for c in ["cam_contact", "lifter_pushrod", "pushrod", "pushrod_rocker"] {
        assert!(
            (eq.forces[i(c)] - 5.0).abs() < 1e-6,
            "{c}: {} N",
            eq.forces[i(c)]
        );
    }
    // The spring holds the valve on its seat with its preload, less what the 5 µm seat
    // give takes off the spring (58 N/mm × 5 µm = 0.29 N).
    let seat = eq.forces[i("seat")];
    assert!((seat - 500.0).abs() < 0.5, "seat {seat} N");
    // The clearance is open by 0.3 mm, less the seat's give (the valve sits 5 µm into
    // it), plus the cam side's elastic give under the 5 N hold seen at the valve
    // (r·H·C, C the cam side's series compliance): 0.29577 mm. To 1e-12 m (Newton).
    let compliance = 1.0 / 7e7 + 1.0 / 5e7 + 1.0 / 2.34e7 + 1.0 / 5e7 + 1.0 / 2e8;
    let expected = 0.3e-3 - seat / 1e8 + 1.5 * 5.0 * compliance;
    let gap = -eq.deflections[i("rocker_valve")];
    assert!(
        (gap - expected).abs() < 1e-12,
        "lash gap {} mm, by hand {} mm",
        gap * 1e3,
        expected * 1e3
    );
    assert_eq!(net.find_role(Role::CamContact), Some(0));
}

#[test]
fn camshaft_bearing_in_direct_acting_carries_the_cam_force() {
    let lash = "\n[lash]\nclearance_mm = 0.1\n";
    let bearing = "\n[camshaft]\nmass_g = 300\nvertical_bearing_n_per_mm = 2e5\n";
    let with = Model::new(&common::parse(&common::stiff_direct_acting(
        "1000",
        "200",
        &format!("{lash}{bearing}"),
    )))
    .expect("model");
    let rigid = Model::new(&common::parse(&common::stiff_direct_acting(
        "1000", "200", lash,
    )))
    .expect("m");
    // Without the section the network is the one it always was (no camshaft coordinate).
    assert_eq!(rigid.nominal.coordinates.len(), 2);
    assert_eq!(with.nominal.coordinates.len(), 3);
    // At 4 mm of cam lift (clearance 0.1 mm at the cam, stiff 1e9 N/m contacts).
    let cam = CamState {
        lift: 4e-3,
        cos_pressure: 1.0,
        sin_pressure: 0.0,
        gas_pressure: 0.0,
    };
    let net = &with.nominal;
    let s = statics::equilibrium(net, &cam).expect("equilibrium");
    let i = |name: &str| net.find_element(name).expect(name);
    let cam_force = s.forces[i("cam_contact")];
    // The cam carries the spring force less the 2 N tappet hold (which pushes the same
    // way as the cam); the bearing pulls back with the cam force and gives by F/k_b.
    // Newton's balance: 1e-9 of the largest force.
    assert!((cam_force - (s.forces[i("valve_spring")] - 2.0)).abs() < 1e-6);
    assert!((s.forces[i("camshaft_bearing")] + cam_force).abs() < 1e-6);
    let cy = net
        .coordinates
        .iter()
        .position(|c| c.name == "camshaft")
        .expect("camshaft coordinate");
    assert!(
        (s.u[cy] + cam_force / 2e8).abs() < 1e-12,
        "camshaft at {} m, F/k_b = {} m",
        s.u[cy],
        cam_force / 2e8
    );
    // The bearing's give comes off the valve lift: the valve sits lower than in the
    // rigid-shaft train by F_c/k_b, less the spring's share of it (the 30 N/mm spring
    // against the 5e8 N/m contact chain: k/(K + k) = 6e-5), so to 1e-3.
    let rigid_state = statics::equilibrium(&rigid.nominal, &cam).expect("equilibrium");
    let drop = rigid_state.u[rigid.nominal.valve] - s.u[net.valve];
    assert!(
        (drop / (cam_force / 2e8) - 1.0).abs() < 1e-3,
        "valve {} µm lower, F/k_b = {} µm",
        drop * 1e6,
        cam_force / 2e8 * 1e6
    );
}
