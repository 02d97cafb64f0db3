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
    let i = out.layout.index("cam_contact_loss").expect("metric");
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

#[test]
fn each_variants_jump_speed_is_bracketed_where_the_quasi_static_law_puts_it() {
    // 24 variants with the preload uniform on 130–170 N, swept in 1.5 % steps across
    // ±12 % of the nominal jump speed; the overspeed sits inside the sweep.
    let nominal = predicted_jump_omega(150.0) * 60.0 / (2.0 * PI);
    let (from, to) = (0.88 * nominal, 1.12 * nominal);
    let step = 0.015 * nominal;
    // Between two swept speeds, so that some brackets straddle it.
    let overspeed_engine = 2.0 * 1.0075 * nominal;
    let text = common::stiff_direct_acting(
        &format!("{{ from = {from}, to = {to}, step = {step} }}"),
        "{ min = 130, max = 170 }",
        "",
    )
    .replace("samples = 16", "samples = 24")
    .replace(
        "settling_revolutions = 1",
        &format!("settling_revolutions = 1\noverspeed_engine_rpm = {overspeed_engine}"),
    );
    let out = common::run(&text);
    let jumps = valvetol::jump::jump_speeds(&out).expect("a cam contact");
    let t = out
        .tolerances
        .iter()
        .position(|t| t.path == "valve_spring.preload_n")
        .expect("preload scattered");
    let mut worst_estimate = 0.0f64;
    let (mut events, mut straddling) = (0u64, 0u64);
    // Variants the quasi-static law puts below the overspeed for sure (by more than the
    // 2 % allowance) and possibly (within it).
    let (mut surely_below, mut possibly_below) = (0u64, 0u64);
    for (v, j) in out.variants.iter().zip(&jumps) {
        let preload = v.draw.values[t];
        let predicted = 2.0 * predicted_jump_omega(preload) * 60.0 / (2.0 * PI);
        if predicted * 1.02 <= overspeed_engine {
            surely_below += 1;
        }
        if predicted <= 1.02 * overspeed_engine {
            possibly_below += 1;
        }
        assert!(j.usable, "variant {}: {j:?}", v.draw.index);
        let (lo, hi) = (
            j.above_engine_rpm
                .expect("kept contact at the lowest speed"),
            j.at_or_below_engine_rpm
                .expect("lost contact by the highest speed"),
        );
        // The bracket holds the prediction, with the ±2 % the onset test above allows
        // for the train's residual ringing.
        assert!(
            0.98 * lo <= predicted && predicted <= 1.02 * hi,
            "variant {} (preload {preload:.1} N): predicted {predicted:.0} outside ({lo:.0}, {hi:.0}] engine rpm",
            v.draw.index
        );
        if hi <= overspeed_engine {
            events += 1;
        } else if lo < overspeed_engine {
            straddling += 1;
        }
        let e = j.estimate_engine_rpm.expect("estimate inside the bracket");
        assert!(lo <= e && e <= hi);
        worst_estimate = worst_estimate.max((e - predicted).abs() / predicted);
    }
    eprintln!("worst estimate error against the quasi-static law: {worst_estimate:.4}");
    // The quadratic margin law is the quasi-static law itself: within the same 2 %.
    assert!(worst_estimate < 0.02, "estimate off by {worst_estimate}");

    let summary = valvetol::jump::summarise(&out).expect("summary");
    assert_eq!(summary.n_usable, 24);
    let p: Vec<f64> = summary
        .cdf
        .iter()
        .map(|c| c.probability.as_ref().unwrap().estimate)
        .collect();
    assert!(
        p.windows(2).all(|w| w[0] <= w[1]),
        "P(jump ≤ s) rises: {p:?}"
    );
    assert_eq!((p[0], *p.last().unwrap()), (0.0, 1.0));
    // The overspeed count agrees with the quasi-static law within its 2 % allowance.
    let o = summary.overspeed.expect("overspeed given");
    assert!(
        surely_below <= o.events + o.undetermined && o.events <= possibly_below,
        "overspeed: {o:?}; quasi-static: {surely_below} surely, {possibly_below} possibly below"
    );
    assert_eq!((o.events, o.undetermined, o.n), (events, straddling, 24));
    assert!(
        straddling > 0,
        "the overspeed between two speeds leaves brackets across it"
    );
    assert!(o.ci_low <= o.estimate && o.estimate <= o.ci_high, "{o:?}");
    eprintln!("overspeed: {o:?}; quasi-static: {surely_below}..{possibly_below} of 24");
}
