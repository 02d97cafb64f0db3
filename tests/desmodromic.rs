//! The desmodromic train (seed 002): a positive drive has no spring-driven jump, and its
//! drive contacts separate only through the backlash.
//!
//! - Far beyond the speed at which the light hold force alone would let the valve leave
//!   the cam (the jump speed of a train held by 5 N instead of a spring), the valve stays
//!   on its prescribed lift to within the backlash plus the elastic deflection of the
//!   drive.
//! - With zero backlash no drive contact opens by more than the elastic deflection of the
//!   drive; with a backlash `b` the closing cam contact opens by `b` (the backlash is
//!   crossed at every hand-over) and by no more than `b` plus that elastic deflection.
//!
//! The elastic allowance is taken from the run itself: the sum over the drive's
//! compliances (contacts, hubs, camshaft bearing) of its peak force over its stiffness,
//! an upper bound on how far the elastic drive can let the valve off its kinematic lift.

mod common;

use std::f64::consts::PI;

use valvetol::metrics::Status;
use valvetol::runner::RunOutput;

fn desmodromic(camshaft_rpm: f64, backlash_mm: f64) -> String {
    format!(
        r#"
[study]
name = "desmodromic test train"
topology = "desmodromic"
samples = 1
seed = 1
camshaft_rpm = {camshaft_rpm}
revolutions = 2
settling_revolutions = 1

[cam]
law = "polynomial_345"
base_radius_mm = 18
lift_mm = 12
open_deg = 70
opening_ramp_mm = 0.15
opening_ramp_deg = 15
rise_deg = 62
return_deg = 62
closing_ramp_mm = 0.15
closing_ramp_deg = 15
width_mm = 10

[opening_rocker]
inertia_kg_mm2 = 15
mass_g = 25
cam_arm_mm = 30
valve_arm_mm = 30
follower_radius_mm = 20
hub_n_per_mm = 4.1e5
hub_damping_n_s_per_m = 1226

[opening_cam_contact]
stiffness_n_per_mm = 2e4
damping_n_s_per_m = 200

[opening_adjuster]
stiffness_n_per_mm = 1e4
damping_n_s_per_m = 200

[closing_rocker]
inertia_kg_mm2 = 20
mass_g = 30
cam_arm_mm = 30
valve_arm_mm = 30
follower_radius_mm = 27.5
hub_n_per_mm = 2.8e5
hub_damping_n_s_per_m = 138

[closing_cam_contact]
stiffness_n_per_mm = 2.5e4
damping_n_s_per_m = 200

[closing_adjuster]
stiffness_n_per_mm = 1e4
damping_n_s_per_m = 200

[backlash]
clearance_mm = {backlash_mm}

[valve]
mass_g = 30
hold_force_n = 5

[camshaft]
mass_g = 300
vertical_bearing_n_per_mm = 2e5
bearing_damping_n_s_per_m = 400
"#
    )
}

fn metric(out: &RunOutput, name: &str) -> f64 {
    let i = out.layout.index(name).unwrap_or_else(|| panic!("{name}"));
    let r = &out.results[0][0];
    assert_eq!(r.status, Status::Ok);
    r.metrics[i]
}

/// Upper bound on the elastic deflection of the drive (m at the valve; arms 1:1): every
/// compliance's peak force over its stiffness, the hubs carrying their rocker's two
/// contact forces and the bearing the larger cam force.
fn elastic_allowance(out: &RunOutput) -> f64 {
    let f = |c: &str| metric(out, &format!("{c}_force_max_n"));
    let (oc, oa, ca, cc) = (
        f("opening_cam_contact"),
        f("opening_adjuster"),
        f("closing_adjuster"),
        f("closing_cam_contact"),
    );
    oc / 2e7
        + oa / 1e7
        + ca / 1e7
        + cc / 2.5e7
        + (oc + oa) / 4.1e8
        + (ca + cc) / 2.8e8
        + oc.max(cc) / 2e8
}

#[test]
fn no_spring_driven_jump_far_beyond_the_hold_force_jump_speed() {
    let slow = common::run(&desmodromic(500.0, 0.05));
    // Jump speed of the same train held by its 5 N hold force alone (no closing cam):
    // ω² = F / (m_eff · max(−h'')), m_eff = Σ m_j (κ_j/κ_v)² at the valve.
    let net = &slow.model.nominal;
    let kv = net.coordinates[net.valve].kinematic_ratio;
    let m_eff = net.effective_mass_at_valve();
    let decel = (0..7200)
        .map(|i| -slow.model.cam.evaluate(i as f64 * PI / 3600.0).d2 * kv)
        .fold(0.0f64, f64::max);
    let jump_rpm = (5.0 / (m_eff * decel)).sqrt() * 60.0 / (2.0 * PI);
    let fast_rpm = 6000.0;
    eprintln!("hold-force jump speed {jump_rpm:.0} rpm");
    assert!(
        fast_rpm > 15.0 * jump_rpm,
        "hold-force jump speed {jump_rpm:.0} rpm"
    );
    let fast = common::run(&desmodromic(fast_rpm, 0.05));
    for (out, rpm) in [(&slow, 500.0), (&fast, fast_rpm)] {
        let deviation = metric(out, "lift_deviation_max_mm") * 1e-3;
        let bound = 0.05e-3 + elastic_allowance(out);
        eprintln!(
            "{rpm} rpm: deviation {:.1} µm, bound {:.1} µm",
            deviation * 1e6,
            bound * 1e6
        );
        assert!(
            deviation <= bound,
            "{rpm} rpm: valve {:.1} µm off its lift, bound {:.1} µm",
            deviation * 1e6,
            bound * 1e6
        );
    }
    // The drive really works at 6000 rpm: the closing cam decelerates the valve with
    // hundreds of newtons (a spring would need that much; the hold force is 5 N) ...
    assert!(metric(&fast, "closing_cam_contact_force_max_n") > 200.0);
    // ... and without it (the closing rocker's fork given zero stiffness and damping) the
    // same train, held by its hold force alone, is thrown off its lift by millimetres
    // already at twice the hold force's jump speed (at 6000 rpm it flies so far, > 1 rad
    // of rocker swing, that the integrator marks it diverged).
    let unheld = common::run(&desmodromic(2.0 * jump_rpm, 0.05).replace(
        "[closing_adjuster]\nstiffness_n_per_mm = 1e4\ndamping_n_s_per_m = 200",
        "[closing_adjuster]\nstiffness_n_per_mm = 0\ndamping_n_s_per_m = 0",
    ));
    let thrown = metric(&unheld, "lift_deviation_max_mm");
    eprintln!("without the closing fork: deviation {thrown:.2} mm");
    assert!(
        thrown > 1.0,
        "without the closing fork the valve stayed within {thrown} mm"
    );
}

#[test]
fn drive_contacts_separate_only_through_the_backlash() {
    for rpm in [1000.0, 6000.0] {
        let tight = common::run(&desmodromic(rpm, 0.0));
        let allowance = elastic_allowance(&tight);
        for c in [
            "opening_cam_contact",
            "opening_adjuster",
            "closing_adjuster",
            "closing_cam_contact",
        ] {
            let gap = metric(&tight, &format!("{c}_max_gap_um")) * 1e-6;
            eprintln!(
                "{rpm} rpm, b = 0: {c} gap {:.1} µm, elastic {:.1} µm",
                gap * 1e6,
                allowance * 1e6
            );
            assert!(
                gap <= allowance,
                "{rpm} rpm, no backlash: {c} opened by {:.1} µm, elastic bound {:.1} µm",
                gap * 1e6,
                allowance * 1e6
            );
        }
        let b = 0.08e-3;
        let loose = common::run(&desmodromic(rpm, 0.08));
        let allowance = elastic_allowance(&loose);
        let gap = metric(&loose, "closing_cam_contact_max_gap_um") * 1e-6;
        eprintln!(
            "{rpm} rpm, b = 80 µm: closing cam gap {:.1} µm, elastic {:.1} µm",
            gap * 1e6,
            allowance * 1e6
        );
        // The backlash is crossed at the hand-over: the gap reaches b less the elastic
        // deflection; it never exceeds b plus it.
        assert!(
            gap >= b - allowance && gap <= b + allowance,
            "{rpm} rpm: closing cam gap {:.1} µm with an {:.0} µm backlash (elastic {:.1} µm)",
            gap * 1e6,
            b * 1e6,
            allowance * 1e6
        );
        let deviation = metric(&loose, "lift_deviation_max_mm") * 1e-3;
        assert!(
            deviation <= b + allowance,
            "{rpm} rpm: valve {:.1} µm off its lift",
            deviation * 1e6
        );
    }
}

#[test]
fn hand_over_between_the_cams_is_never_reported_as_contact_loss() {
    // Every drive contact opens on every event (measured: `…_separated` = 1 at 1000 rpm),
    // so none of them may carry a `…_loss` event that criteria or the report's event
    // table would read as a failure; their separations are counts.
    use valvetol::metrics::MetricKind;
    let out = common::run(&desmodromic(1000.0, 0.05));
    let layout = &out.layout;
    assert!(
        layout.metrics.iter().all(|m| !m.name.ends_with("_loss")),
        "a desmodromic train must not report contact loss"
    );
    for c in [
        "opening_cam_contact",
        "opening_adjuster",
        "closing_adjuster",
        "closing_cam_contact",
    ] {
        let i = layout.index(&format!("{c}_separated")).expect("separated");
        assert_eq!(layout.metrics[i].kind, MetricKind::Count);
        assert_eq!(
            metric(&out, &format!("{c}_separated")),
            1.0,
            "{c} never opened"
        );
    }
    // Without a seat the only event left is whether the valve followed its cams
    // (opened to half its kinematic lift), and here it did: nothing to misread.
    let events: Vec<&str> = layout
        .metrics
        .iter()
        .filter(|m| m.kind == MetricKind::Event)
        .map(|m| m.name.as_str())
        .collect();
    assert_eq!(events, ["valve_not_following_cam"]);
    assert_eq!(metric(&out, "valve_not_following_cam"), 0.0);
}
