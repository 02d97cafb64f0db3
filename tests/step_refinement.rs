//! Contract: the steps in which a contact switches are integrated again as substeps
//! (`plan::SUBSTEPS`), lane by lane, and loss durations are interpolated where a contact
//! opens (issue 12, item 4).
//!
//! - the substeps are chosen per variant from its own state, so a variant's results do
//!   not depend on the variants that share its block (bit for bit);
//! - the table holds the cam at every substep's stage times, so the substeps see the
//!   exact cam;
//! - a contact released by its damping opens where its force reaches zero, and a loss in
//!   progress where the lift crosses the event threshold starts or ends at the crossing.
//!   The accuracy these give at the default step is measured in `tests/trust_metrics.rs`
//!   (`default_step_accuracy_on_the_reference_train`) and the shader's copy of them in
//!   `tests/gpu_agreement.rs` (`gpu_matches_cpu_where_contacts_switch_inside_steps`).

mod common;

use valvetol::integrate::plan::{Excitation, StepDetail, SUBSTEPS};
use valvetol::integrate::{self, cpu};
use valvetol::metrics::{crossing_fraction, open_share, release_fraction};
use valvetol::model::Model;
use valvetol::runner;

/// The 8-DOF reference train at 3000 rpm with the default contact laws: contacts switch
/// about ten times a revolution, so a block of variants takes substeps often.
fn reference_train() -> valvetol::study::Study {
    let text = include_str!("data/direct_acting_8dof.toml")
        .replace("damping_depth_um = 0\n", "")
        .replace("hold_force_n = 0", "hold_force_n = 5")
        .replace("width_mm = 17.5", "width_mm = 17.5\neccentricity_um = 10")
        .replace("samples = 16", "samples = 19");
    common::parse(&text)
}

#[test]
fn a_variant_integrates_the_same_alone_and_in_any_block() {
    let study = reference_train();
    let model = Model::new(&study).expect("model");
    let layout = valvetol::metrics::MetricLayout::for_study(&study, &model).expect("layout");
    let plan = runner::plans(&study, &model).expect("plans").remove(0);
    let exc = model.excitation(&plan, study.profile_error_order);
    let tol = study.tolerances();
    let all = integrate::prepare(&study, &model, &tol, 0..19);
    let together = integrate::run_speed_cpu(&all, &exc, &layout, &|_| {});
    const { assert!(cpu::WIDE_LANES < 19, "the 19 variants must span two blocks") };
    // Each variant alone (its block padded with copies of it), and the last three
    // shifted into the first block's lanes.
    for i in [0usize, 3, 7, 15, 18] {
        let alone = integrate::run_speed_cpu(&all[i..=i], &exc, &layout, &|_| {});
        let bits = |r: &integrate::VariantResult| -> Vec<u64> {
            r.metrics.iter().map(|x| x.to_bits()).collect()
        };
        assert_eq!(bits(&alone[0]), bits(&together[i]), "variant {i}");
    }
    let shifted = integrate::run_speed_cpu(&all[16..], &exc, &layout, &|_| {});
    for (k, r) in shifted.iter().enumerate() {
        let a: Vec<u64> = r.metrics.iter().map(|x| x.to_bits()).collect();
        let b: Vec<u64> = together[16 + k]
            .metrics
            .iter()
            .map(|x| x.to_bits())
            .collect();
        assert_eq!(a, b, "variant {}", 16 + k);
    }
}

#[test]
fn the_table_holds_the_cam_at_every_substep_stage() {
    let study = reference_train();
    let model = Model::new(&study).expect("model");
    let plan = runner::plans(&study, &model).expect("plans").remove(0);
    let exc: Excitation = model.excitation(&plan, study.profile_error_order);
    let spr = plan.steps_per_revolution;
    assert_eq!(exc.points.len(), 2 * SUBSTEPS * spr + 1);
    // The substeps tile the step: the first starts at the step's start, the last ends at
    // its end, and the middle of the step is a substep boundary (SUBSTEPS is even).
    let mut scratch = StepDetail::default();
    for step in [0, 1, spr / 3, spr - 1] {
        let [s0, s1, s2] = exc.step_points(step);
        let detail = exc.step_detail(step, &mut scratch);
        assert_eq!(&detail[0], s0);
        assert_eq!(&detail[2 * SUBSTEPS], s2);
        assert_eq!(&detail[SUBSTEPS], s1);
    }
    // The lift at a substep's stage time is the cam's at that angle: the point halfway
    // through the first substep of step 1 lies a quarter substep-length (in angle) after
    // the step start, i.e. at θ_start + (1 + 1/(2·SUBSTEPS))·Δθ.
    let dtheta = plan.step_angle();
    let theta = plan.theta_start + (1.0 + 0.5 / SUBSTEPS as f64) * dtheta;
    let expected = model.cam.evaluate(theta).lift;
    let got = exc.step_detail(1, &mut scratch)[1].lift;
    assert!(
        (got - expected).abs() <= 1e-15,
        "lift {got} against the cam's {expected}"
    );
}

#[test]
fn a_contact_released_by_its_damping_opens_where_its_force_reaches_zero() {
    // A force falling linearly, 300 N then 100 N at the two samples before the step: zero
    // half a step after the second; the contact is open for the step's second half.
    assert!((release_fraction(300.0, 100.0) - 0.5).abs() < 1e-15);
    assert!((open_share(false, true, 2e-6, 1e-6, 300.0, 100.0) - 0.5).abs() < 1e-15);
    // A force that was not falling gives no extrapolation: half the step.
    assert_eq!(release_fraction(100.0, 300.0), 0.5);
    // Reaching zero beyond the step is clamped to the step's end.
    assert_eq!(release_fraction(101.0, 100.0), 1.0);
    // Where the deflection crosses zero inside the step, the crossing decides (a quarter
    // of the way from 1 µm to −3 µm): open for the last three quarters.
    assert!((open_share(false, true, 1e-6, -3e-6, 300.0, 100.0) - 0.75).abs() < 1e-15);
    // Closing: open until the deflection crosses zero.
    assert!((open_share(true, false, -1e-6, 3e-6, 0.0, 0.0) - 0.25).abs() < 1e-15);
    assert_eq!(open_share(true, true, -1e-6, -2e-6, 0.0, 0.0), 1.0);
    assert_eq!(open_share(false, false, 1e-6, 2e-6, 10.0, 20.0), 0.0);
    assert!((crossing_fraction(1.0, -1.0) - 0.5).abs() < 1e-15);
}
