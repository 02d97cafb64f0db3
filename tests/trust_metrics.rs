//! Contract: the metrics mean what their names say (issue 12, items 1–3 and 6).
//!
//! - contact loss is judged from each variant's own rigid-train engagement — its own lift
//!   with eccentricity and profile error, its own clearance — so a quasi-static train with
//!   large cam errors loses no contact, while a real loss at speed is still found;
//! - the seating velocity is the valve's speed at the located first seat contact after
//!   the lift peak, from the pre-impact side, also where the seat is met while the
//!   nominal lift is still above clearance + 10 µm;
//! - every variant starts at rest in its own static equilibrium;
//! - a metric whose event did not happen is not observed (NaN, empty in variants.csv), a
//!   criterion cannot pass on it, and a train that does not follow its cam is flagged per
//!   variant and refused by `check`.

mod common;

use std::path::Path;

use valvetol::integrate::trace;
use valvetol::metrics::Status;
use valvetol::model::Model;
use valvetol::runner::RunOutput;
use valvetol::stats::Verdict;
use valvetol::study::Study;

/// The 8-degree-of-freedom reference train of the independent check.
const TRAIN: &str = include_str!("data/direct_acting_8dof.toml");

/// The reference train at `camshaft_rpm`, with `cam_extra` appended to `[cam]` and
/// `extra` at the end (further sections or criteria).
fn train(camshaft_rpm: f64, cam_extra: &str, extra: &str) -> String {
    TRAIN
        .replace(
            "camshaft_rpm = [3000]",
            &format!("camshaft_rpm = [{camshaft_rpm}]"),
        )
        .replace("width_mm = 17.5", &format!("width_mm = 17.5\n{cam_extra}"))
        + extra
}

fn column(out: &RunOutput, name: &str) -> Vec<f64> {
    let i = out
        .layout
        .index(name)
        .unwrap_or_else(|| panic!("no metric {name}"));
    out.results[0]
        .iter()
        .map(|r| {
            assert_eq!(r.status, Status::Ok, "a variant is not ok");
            r.metrics[i]
        })
        .collect()
}

#[test]
fn a_quasi_static_train_with_large_cam_errors_loses_no_contact() {
    // 300 rpm camshaft: inertia forces are 1 % of those at 3000 rpm, so the rigid train's
    // contacts stay closed wherever the cam has taken up the clearance. 30 µm of
    // eccentricity and 12 µm of profile tolerance move the lift by up to 34 µm near the
    // event edges: judged against the nominal lift (as before), 10 of 16 variants were
    // flagged there. Judged against each variant's own lift and clearance, none may be.
    let out = common::run(&train(
        300.0,
        "eccentricity_um = 30\nprofile_tolerance_um = 12\nprofile_error_order = 8",
        "",
    ));
    for c in ["cam_contact", "stem_contact"] {
        let loss = column(&out, &format!("{c}_loss"));
        assert_eq!(loss.len(), 16);
        assert!(loss.iter().all(|x| *x == 0.0), "{c} loss flagged: {loss:?}");
        let dur = column(&out, &format!("{c}_loss_duration_deg"));
        assert!(dur.iter().all(|x| *x == 0.0), "{c} loss duration: {dur:?}");
    }
    // The variants did see their cam errors: the largest valve lift scatters by the
    // eccentricity (±30 µm at the nose), so the test is not of a cam without errors.
    let lift = column(&out, "valve_lift_max_mm");
    let spread = lift.iter().cloned().fold(f64::MIN, f64::max)
        - lift.iter().cloned().fold(f64::MAX, f64::min);
    assert!(
        spread > 0.02,
        "lift spread {spread} mm: the cam errors did not act"
    );
}

#[test]
fn a_real_loss_at_speed_is_still_found() {
    // At 3000 rpm camshaft the follower leaves the cam over the nose (5.7° per revolution
    // without cam errors, measured at step_us = 0.25); with the same cam errors as above
    // every variant must still show it.
    let out = common::run(&train(
        3000.0,
        "eccentricity_um = 30\nprofile_tolerance_um = 12\nprofile_error_order = 8",
        "",
    ));
    let loss = column(&out, "cam_contact_loss");
    assert!(loss.iter().all(|x| *x == 1.0), "loss missed: {loss:?}");
    let dur = column(&out, "cam_contact_loss_duration_deg");
    // 5.7° without cam errors; the profile error's curvature (1 − n²)·e_p at the nose
    // moves it a lot (measured 1.8–7.1° over the 16 variants), but every variant loses
    // contact for at least a degree, far above the interpolation's resolution.
    assert!(
        dur.iter().all(|d| (1.0..10.0).contains(d)),
        "loss durations {dur:?}"
    );
}

/// The study, model and a copy of the study whose step is `1/refine` of the default.
fn refined(text: &str, refine: f64) -> (Study, Model, Study, Model) {
    let study = common::parse(text);
    let model = Model::new(&study).expect("model");
    let plan =
        valvetol::integrate::plan::plan_for_study(&study, &model, study.speeds_camshaft_rpm[0])
            .expect("plan");
    let mut fine = study.clone();
    fine.step = Some(plan.step / refine);
    let fine_model = Model::new(&fine).expect("model");
    (study, model, fine, fine_model)
}

/// The first seat contact after the lift peak in a trace recorded at every step: the
/// valve speed at the last open sample (m/s) and the cam angle there (deg since the
/// start of the measured revolutions).
fn impact(t: &trace::Trace) -> (f64, f64) {
    let r = &t.recording;
    let seat = t.network.find_element("seat").expect("seat");
    let lifts = &r.cam_lift;
    let peak = (0..lifts.len())
        .max_by(|a, b| lifts[*a].total_cmp(&lifts[*b]))
        .expect("samples");
    let k = (peak..r.force.len())
        .find(|&k| r.force[k][seat] > 0.0)
        .expect("the valve seats");
    (
        r.velocity[k - 1][t.network.valve].abs(),
        r.cam_angle_deg[k - 1],
    )
}

#[test]
fn the_seating_velocity_is_the_speed_at_the_located_impact() {
    // The reference: the same variants recorded at a sixteenth of the default step, the
    // speed read at the last sample before the seat contact (an error of at most one fine
    // step's acceleration, ≈ 500 m/s² × 0.28 µs = 1.4e-4 m/s, 0.02 %). The metric at the
    // default step must agree within 0.5 % (the accuracy goal of issue 12, item 4): before
    // the impact was located it read the speed 1–18 steps inside the contact, 0.2–38 %
    // low. 10 µm of eccentricity and the train compressed under the closing load make the
    // valve meet its seat while the lift is still above clearance + 10 µm, where the old
    // nominal-lift window had not yet begun.
    let text = train(3000.0, "eccentricity_um = 10", "");
    let (study, model, fine, fine_model) = refined(&text, 16.0);
    let mut early = 0;
    for variant in 0..4u64 {
        let coarse = trace::trace(&study, &model, Some(variant), 3000.0, 1).expect("trace");
        let reported = coarse.metrics[valvetol::metrics::MetricLayout::of_model(&study, &model)
            .index("seating_velocity_m_s")
            .unwrap()];
        let reference = trace::trace(&fine, &fine_model, Some(variant), 3000.0, 1).expect("trace");
        let (speed, angle) = impact(&reference);
        let nominal_lift = model
            .cam
            .evaluate(model.theta_start + angle.to_radians())
            .lift;
        let rel = (reported - speed).abs() / speed;
        assert!(
            rel < 5e-3,
            "variant {variant}: seating velocity {reported} m/s against {speed} m/s at the impact ({rel:.2e})"
        );
        // The old window: on the event while the nominal lift was above the clearance
        // plus 10 µm, the seat impact looked for only after it.
        if nominal_lift > 0.2e-3 + 10e-6 {
            early += 1;
        }
    }
    assert!(
        early > 0,
        "no variant met its seat while the nominal lift was above clearance + 10 µm: the case is not tested"
    );
}

#[test]
fn every_variant_starts_at_rest() {
    // With 30 µm of eccentricity the cam lift moves at e·ω ≈ 9 mm/s on the base circle at
    // 3000 rpm; the start must still be at rest (absolute velocities zero to rounding),
    // not moving with the cam (20.7 mm/s in one variant before).
    let text = train(3000.0, "eccentricity_um = 30", "")
        .replace("settling_revolutions = 1", "settling_revolutions = 0");
    let study = common::parse(&text);
    let model = Model::new(&study).expect("model");
    let mut fastest = 0.0f64;
    for variant in 0..4u64 {
        let t = trace::trace(&study, &model, Some(variant), 3000.0, 1).expect("trace");
        let v0 = &t.recording.velocity[0];
        let rate = (t.recording.cam_lift[1] - t.recording.cam_lift[0]).abs()
            / (t.recording.time[1] - t.recording.time[0]);
        fastest = fastest.max(rate);
        for (j, v) in v0.iter().enumerate() {
            assert!(
                v.abs() < 1e-12,
                "variant {variant}, coordinate {j} starts at {v} m/s"
            );
        }
    }
    // The eccentricity's phase is random: at least one of the four starts where the cam
    // moves at several mm/s, or the test would not test the start.
    assert!(
        fastest > 3e-3,
        "the cam barely moves at the start: {fastest} m/s"
    );
}

const SEAT_CRITERIA: &str = r#"
[[criteria]]
name = "seating velocity"
metric = "seating_velocity_m_s"
below = 0.75

[[criteria]]
name = "no bounce"
event = "valve_bounce"
below = 0.5
"#;

#[test]
fn a_valve_that_cannot_open_is_not_signed_off() {
    // A valve of 1e300 kg never leaves its seat: it has no seating impact, so no seating
    // velocity and no bounce (not 0), it is flagged as not following its cam, and no seat
    // criterion can pass on it.
    let text = train(3000.0, "", SEAT_CRITERIA).replace("mass_g = 63.5", "mass_g = 1e303");
    // 8 variants: enough for the Clopper–Pearson lower bound of 8 events in 8 (0.69 at
    // 95 %) to lie above the bounce criterion's 0.5, so the verdict is FAIL, not
    // INCONCLUSIVE.
    let out = common::run(&text.replace("samples = 16", "samples = 8"));
    assert!(column(&out, "valve_not_following_cam")
        .iter()
        .all(|x| *x == 1.0));
    for m in ["seating_velocity_m_s", "bounce_count", "valve_bounce"] {
        assert!(column(&out, m).iter().all(|x| x.is_nan()), "{m} observed");
    }
    let summary = valvetol::analysis::analyse(&out);
    assert_eq!(
        summary.speeds[0].metrics["seating_velocity_m_s"].not_observed,
        8
    );
    for c in &summary.criteria {
        assert_eq!(
            c.verdict,
            Verdict::Fail,
            "{} is {:?}",
            c.criterion.name,
            c.verdict
        );
        assert_eq!(c.speeds[0].not_observed, 8);
    }
    assert_eq!(summary.overall_verdict, Verdict::Fail);
    // variants.csv: empty cells for what was not observed, and the reason per row.
    let csv = String::from_utf8(valvetol::report::variants_csv(&out).expect("csv")).unwrap();
    let mut rows = csv.lines();
    let head: Vec<&str> = rows.next().unwrap().split(',').collect();
    let row: Vec<&str> = rows.next().unwrap().split(',').collect();
    let at = |name: &str| head.iter().position(|h| *h == name).unwrap();
    assert_eq!(row[at("seating_velocity_m_s")], "");
    assert!(
        row[at("status_detail")].contains("did not follow its cam"),
        "{}",
        row[at("status_detail")]
    );
}

#[test]
fn a_valve_that_never_seats_has_no_seat_metrics() {
    // 1 N of preload on a 0.1 N/mm spring at 3000 rpm: thrown off the cam, the valve does
    // not return to its seat within the run. Its seat metrics are not observed (they read
    // 0 before, and the seat criteria passed).
    let text = train(3000.0, "", SEAT_CRITERIA)
        .replace("rate_n_per_mm = 25", "rate_n_per_mm = 0.1")
        .replace("preload_n = 200", "preload_n = 1")
        .replace("samples = 16", "samples = 8");
    let out = common::run(&text);
    assert!(column(&out, "seating_velocity_m_s")
        .iter()
        .all(|x| x.is_nan()));
    assert!(column(&out, "valve_not_following_cam")
        .iter()
        .all(|x| *x == 1.0));
    let summary = valvetol::analysis::analyse(&out);
    assert!(summary.criteria.iter().all(|c| c.verdict == Verdict::Fail));
}

#[test]
fn check_refuses_a_nominal_train_that_does_not_follow_its_cam() {
    let dir = std::env::temp_dir().join(format!("valvetol-follow-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let bad = dir.join("heavy_valve.toml");
    std::fs::write(
        &bad,
        train(3000.0, "", "").replace("mass_g = 63.5", "mass_g = 1e303"),
    )
    .unwrap();
    let good = dir.join("reference.toml");
    std::fs::write(&good, train(1000.0, "", "")).unwrap();
    let check = |p: &Path| {
        std::process::Command::new(env!("CARGO_BIN_EXE_valvetol"))
            .arg("check")
            .arg(p)
            .output()
            .expect("valvetol runs")
    };
    let out = check(&bad);
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(1), "{err}");
    assert!(
        err.contains("does not work") && err.contains("3000 rpm camshaft"),
        "{err}"
    );
    let out = check(&good);
    assert_eq!(
        out.status.code(),
        Some(0),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    std::fs::remove_dir_all(&dir).ok();
}

/// Largest relative difference per metric between two runs of the same variants, with
/// metrics near zero compared against `floor` (their own scale) instead of themselves.
fn worst_difference(a: &RunOutput, b: &RunOutput) -> Vec<(String, f64)> {
    let layout = &a.layout;
    let mut worst = Vec::new();
    for (mi, def) in layout.metrics.iter().enumerate() {
        let mut w = 0.0f64;
        for (ra, rb) in a.results[0].iter().zip(&b.results[0]) {
            let (x, y) = (ra.metrics[mi], rb.metrics[mi]);
            if x.is_nan() && y.is_nan() {
                continue;
            }
            // The scale a difference is judged against: the metric's own size, but for
            // the smallest force on the event (a margin that may be near 0 N) the peak
            // force of the same contact, and for gaps and loss durations fixed floors.
            let scale = if def.name.ends_with("_force_min_n") {
                let peak = def.name.replace("_force_min_n", "_force_max_n");
                rb.metrics[layout.index(&peak).expect("peak")].abs()
            } else if def.name.ends_with("_duration_deg") {
                // Loss durations: within 0.05° of cam (a small fraction of a degree).
                0.05 / 5e-3
            } else if def.name.ends_with("_gap_um") || def.name.ends_with("height_um") {
                // Gaps and bounce heights: within 0.5 µm.
                (y.abs()).max(0.5 / 5e-3)
            } else if def.name.starts_with("order_") {
                // Camshaft orders: against the largest order amplitude.
                (1..=a.layout.orders)
                    .map(|k| rb.metrics[layout.index(&format!("order_{k}_accel_m_s2")).unwrap()])
                    .fold(0.0, f64::max)
            } else {
                y.abs()
            };
            let d = if x.is_nan() != y.is_nan() {
                f64::INFINITY
            } else {
                (x - y).abs() / scale.max(1e-300)
            };
            w = w.max(d);
        }
        worst.push((def.name.clone(), w));
    }
    worst
}

/// Cam errors of the accuracy test (an environment variable overrides them, to measure
/// other cases by hand: `VALVETOL_ACCURACY_CAM="eccentricity_um = 10"`).
const PROFILE: &str = "eccentricity_um = 10";

#[test]
fn default_step_accuracy_on_the_reference_train() {
    // Issue 12, item 4: at default settings (contact damping faded in over 1 µm, 5 N
    // hold force, the default step 0.25/ω_max = 4.5 µs here) every reported metric of
    // the reference train against the converged solution: the same variants at a
    // sixteenth of the step (measured changes from a quarter to a sixteenth of the step
    // are below 5e-4). 1000 and 3000 rpm: below and above the speed where the follower
    // starts to leave the cam over the nose (4000 rpm is chaotic: the jump's landing is
    // sensitive to everything, and no step converges it).
    //
    // The goal is 0.5 % on every metric. The steps in which a contact switches are
    // integrated again as substeps (plan.rs `SUBSTEPS`), which brought the valve
    // acceleration peak from 0.62 % to 0.08 % and the seat force peaks from 0.59 % to
    // under 0.1 % at 3000 rpm (largest now: 0.17 %, the acceleration peak at 1000 rpm).
    // Not reached on the separation counts (a chattering tappet re-contacts one time
    // more or less) and so on loss durations either: the one separation more or less lasts
    // a few hundredths of a degree (0.06° measured at 3000 rpm); those are held at 0.1°
    // and a count of one in two, so that they cannot get worse unseen.
    let goal = 5e-3;
    let held = |name: &str| -> Option<f64> {
        if name.ends_with("_count") {
            // Separations are counted: one more or less of two or three.
            Some(0.5)
        } else if name.ends_with("_duration_deg") {
            // 0.1° (the scale of durations is 0.05° per 0.5 %, see worst_difference).
            Some(1e-2)
        } else {
            None
        }
    };
    // By hand: VALVETOL_ACCURACY_RPM="1000,2000" for other speeds, VALVETOL_ACCURACY_PLAIN=1
    // for the plain laws of the independent check (no damping fade-in, no hold force).
    let speeds: Vec<f64> = std::env::var("VALVETOL_ACCURACY_RPM")
        .map(|s| {
            s.split(',')
                .map(|x| x.trim().parse().expect("rpm"))
                .collect()
        })
        .unwrap_or(vec![1000.0, 3000.0]);
    let plain = std::env::var("VALVETOL_ACCURACY_PLAIN").is_ok();
    for rpm in speeds {
        let cam = std::env::var("VALVETOL_ACCURACY_CAM").unwrap_or(PROFILE.into());
        let mut text =
            train(rpm, &cam.replace("\\n", "\n"), "").replace("samples = 16", "samples = 4");
        if !plain {
            text = text
                .replace("damping_depth_um = 0\n", "")
                .replace("hold_force_n = 0", "hold_force_n = 5");
        }
        let (study, _, fine, _) = refined(&text, 16.0);
        let coarse = valvetol::runner::run(study, &|_, _| {}).expect("run");
        let converged = valvetol::runner::run(fine, &|_, _| {}).expect("run");
        let worst = worst_difference(&coarse, &converged);
        for (name, w) in &worst {
            eprintln!("{rpm} rpm  {name:40} {w:.2e}");
        }
        let bad: Vec<_> = worst
            .iter()
            .filter(|(name, w)| *w > held(name).unwrap_or(goal))
            .collect();
        assert!(bad.is_empty(), "at {rpm} rpm, beyond the bound: {bad:?}");
    }
}
