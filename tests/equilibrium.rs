//! Static equilibrium of a preloaded, seated network against the hand solution.

mod common;

use valvetol::model::statics::{self, CamState};
use valvetol::model::Model;

#[test]
fn seated_direct_acting_train_balances_by_hand() {
    // Linear contacts: valve balance −(F0 + k y) + k_seat(−y) + H = 0 →
    // y_valve = (H − F0)/(k + k_seat); the tappet rests on the stem with δ_stem = H/k_stem;
    // the cam contact is open by the clearance. Newton stops at a force imbalance of
    // 1e-9 of the largest force, so positions agree to ~1e-12 relative: 1e-9 is safe.
    let text = common::stiff_direct_acting("1000", "250", "\n[lash]\nclearance_mm = 0.15\n");
    let study = common::parse(&text);
    let model = Model::new(&study).expect("model");
    let s = &model.equilibrium;
    let (f0, k, k_seat, h, k_stem) = (250.0, 30e3, 1e8, 2.0, 1e9);
    let y_valve = (h - f0) / (k + k_seat);
    let y_tappet = y_valve + h / k_stem;
    assert!(
        (s.u[1] - y_valve).abs() < 1e-9 * y_valve.abs(),
        "valve {} vs {}",
        s.u[1],
        y_valve
    );
    assert!(
        (s.u[0] - y_tappet).abs() < 1e-9 * y_tappet.abs(),
        "tappet {} vs {}",
        s.u[0],
        y_tappet
    );
    let force = |name: &str| s.forces[model.nominal.find_element(name).unwrap()];
    assert!(
        (force("seat") - (f0 - h + k * y_valve)).abs() < 1e-6,
        "seat force {}",
        force("seat")
    );
    assert_eq!(
        force("cam_contact"),
        0.0,
        "the clearance keeps the cam contact open"
    );
    assert!(
        (s.deflections[0] + 0.15e-3 + y_tappet).abs() < 1e-12,
        "cam gap = clearance + tappet travel"
    );
}

#[test]
fn rocker_roller_chain_carries_the_spring_preload_through_the_lever() {
    // Seed 000 train without a seat: the spring preload (less its own relaxation) reaches
    // the cam multiplied by L2/L1 = 2.5; every element of the chain is in compression.
    let study = valvetol::study::Study::load(std::path::Path::new("studies/seed000_healthy.toml"))
        .expect("study");
    let model = Model::new(&study).expect("model");
    let net = &model.nominal;
    let f = |name: &str| model.equilibrium.forces[net.find_element(name).unwrap()];
    let ratio = 50.0 / 20.0;
    // Force balance is exact to Newton's 1e-9 relative tolerance.
    assert!((f("cam_contact") - ratio * f("rocker_valve")).abs() < 1e-6 * f("cam_contact"));
    assert!((f("rocker_valve") - f("valve_spring")).abs() < 1e-6 * f("valve_spring"));
    assert!(
        f("valve_spring") < 940.0 && f("valve_spring") > 900.0,
        "spring relaxes by its travel: {}",
        f("valve_spring")
    );
    // And it really is an equilibrium: solve again from there and nothing moves.
    let again = statics::equilibrium(net, &CamState::BASE_CIRCLE).expect("equilibrium");
    assert!(again.residual <= 1e-9 * f("cam_contact"));
}
