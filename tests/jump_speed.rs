//! The jump speed of a spring-held follower (DESIGN §5): with stiff contacts, cam contact
//! is lost where spring force falls below mass × deceleration. The dynamic solver must
//! agree with the quasi-static prediction.

mod common;

use std::f64::consts::PI;

use valvetol::metrics::Status;

/// Quasi-static jump speed (camshaft rad/s) of the `stiff_direct_acting` train: the cam
/// force `F0 − H + k·h − m_eff·ω²·(−h'')` first reaches zero at
/// `ω² = min over the deceleration of (F0 − H + k·h)/(m_eff·(−h''))` (cycloidal closed form).
fn predicted_jump_omega(preload: f64) -> f64 {
    let (lift, beta) = (8e-3, 70f64.to_radians());
    let (k, hold, m_eff) = (30e3, 2.0, 0.040 + 0.060);
    let mut best = f64::INFINITY;
    for i in 1..20000 {
        let u = i as f64 / 20000.0;
        // rise: h = L(u − sin(2πu)/2π), h'' = (2πL/β²) sin(2πu)
        let h = lift * (u - (2.0 * PI * u).sin() / (2.0 * PI));
        let h2 = 2.0 * PI * lift / (beta * beta) * (2.0 * PI * u).sin();
        if h2 < 0.0 {
            best = best.min((preload - hold + k * h) / (m_eff * -h2));
        }
    }
    best.sqrt()
}

fn loses_contact(rpm: f64, preload: f64) -> bool {
    let text = common::stiff_direct_acting(&format!("{rpm}"), &format!("{preload}"), "");
    let out = common::run(&text.replace("samples = 16", "samples = 1"));
    let i = out.model.layout.index("cam_contact_loss").expect("metric");
    let r = &out.results[0][0];
    assert_eq!(r.status, Status::Ok);
    r.metrics[i] > 0.5
}

#[test]
fn dynamic_onset_of_contact_loss_agrees_with_the_quasi_static_jump_speed() {
    // Tolerance ±2 % in speed (±4 % in inertia force, ≈ 7 N of the ≈ 180 N at the
    // critical point): the stiff, damped train (contacts 1e9 N/m, ζ ≈ 0.25) leaves a
    // residual ringing of ~3 N after the cam's jerk jumps (measured); a wrong inertia or
    // spring law moves the onset by far more (a 10 % mass error: 5 % in speed).
    let preload = 150.0;
    let omega = predicted_jump_omega(preload);
    let rpm = omega * 60.0 / (2.0 * PI);
    assert!(
        !loses_contact(0.98 * rpm, preload),
        "contact lost below the jump speed {rpm:.0} rpm"
    );
    assert!(
        loses_contact(1.02 * rpm, preload),
        "contact kept above the jump speed {rpm:.0} rpm"
    );
}
