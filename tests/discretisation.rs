//! Every run measures its own discretisation error (issue 12, item 5): the nominal
//! train and each criterion's deciding variants are integrated again at half the step;
//! a criterion whose deciding bound lies within that error of its limit is INCONCLUSIVE
//! and says why, one far from it is decided as the bounds say.

mod common;

use valvetol::analysis;
use valvetol::integrate::plan::SpeedPlan;
use valvetol::stats::Verdict;
use valvetol::study::{Criterion, CriterionTarget};

/// The stiff test train at 3000 rpm, its spring preload scattered, at a coarse 4 µs step
/// (so the discretisation error is well above rounding), with one quantile criterion on
/// the peak cam force.
fn run() -> valvetol::runner::RunOutput {
    let text = common::stiff_direct_acting(
        "3000",
        "{ nominal = 150, tol = 30 }",
        r#"
[[criteria]]
name = "peak cam force P50"
metric = "cam_contact_force_max_n"
quantile = 0.5
below = 1e6
"#,
    )
    .replace(
        "settling_revolutions = 1",
        "settling_revolutions = 1\nstep_us = 4",
    );
    common::run(&text)
}

fn force_criterion(out: &valvetol::runner::RunOutput, limit: f64) -> Criterion {
    let mut c = out.study.criteria[0].clone();
    c.limit = limit;
    assert!(matches!(c.target, CriterionTarget::Quantile { .. }));
    c
}

#[test]
fn a_criterion_far_from_its_limit_is_decided_and_the_error_is_reported() {
    let out = run();
    let s = analysis::analyse(&out);
    let c = &s.criteria[0];
    assert_eq!(
        c.verdict,
        Verdict::Pass,
        "1e6 N is far above any cam force here"
    );
    assert!(c.reason.is_none());
    let d = &s.discretisation.speeds[0];
    assert_eq!(d.step_s, out.plans[0].step);
    // Nominal first, then the order statistics at and next to the deciding bound.
    assert_eq!(d.trains[0].variant, None);
    assert_eq!(d.trains.len(), 4, "{:?}", d.trains);
    assert!(d.trains.iter().all(|t| t.status == "ok"));
    let e = &d.metrics["cam_contact_force_max_n"];
    assert!(e.error.is_finite() && e.error > 0.0, "{e:?}");
    assert!(e.factor >= 2.0 && e.factor <= 1.0 / (1.0 - 2f64.powf(-0.5)) + 1e-12);
    // The figure is a small fraction of the force at a 4 µs step on this stiff train,
    // and a real bound on its error: the nominal at h against h/16 (RK4 at h/16 is
    // converged far beyond the h error) lies within the estimate.
    let nominal_h = reintegrate_nominal(&out, 1);
    let nominal_fine = reintegrate_nominal(&out, 16);
    let mi = out.layout.index("cam_contact_force_max_n").unwrap();
    let true_error = (nominal_h[mi] - nominal_fine[mi]).abs();
    assert!(
        true_error <= e.error,
        "actual error {true_error} N above the estimate {} N",
        e.error
    );
    assert!(e.relative.is_some_and(|r| r < 0.05), "{e:?}");
}

/// The nominal train's metrics at the run's step divided by `k` (CPU, f64).
fn reintegrate_nominal(out: &valvetol::runner::RunOutput, k: usize) -> Vec<f64> {
    let p = &out.plans[0];
    let plan = SpeedPlan {
        steps_per_revolution: p.steps_per_revolution * k,
        step: p.step / k as f64,
        ..p.clone()
    };
    let exc = out.model.excitation(&plan, out.study.profile_error_order);
    let net = &out.model.nominal;
    let r = valvetol::integrate::cpu::integrate_block(
        &[net],
        &[Default::default()],
        &[out.model.equilibrium.u.as_slice()],
        &exc,
        &out.layout,
    );
    r[0].1.clone()
}

#[test]
fn a_bound_within_the_measured_error_of_the_limit_is_inconclusive_with_the_reason() {
    let mut out = run();
    let first = analysis::analyse(&out);
    let bound = first.criteria[0].speeds[0]
        .judgement
        .bound_high
        .expect("16 samples give a P50 upper bound");
    let err = first.discretisation.speeds[0].metrics["cam_contact_force_max_n"].error;
    assert!(err > 0.0);
    // A limit just above the bound, by half the error: the bounds alone say PASS …
    let limit = bound + 0.5 * err;
    let c = force_criterion(&out, limit);
    let by_bounds = analysis::judge_criteria(&out, std::slice::from_ref(&c));
    assert_eq!(
        by_bounds[0].verdict,
        Verdict::Pass,
        "bound {bound} < limit {limit}"
    );
    // … but the step's own error could carry the bound over the limit.
    out.study.criteria = vec![c];
    let s = analysis::analyse(&out);
    let r = &s.criteria[0];
    assert_eq!(r.verdict, Verdict::Inconclusive);
    let why = r.reason.as_deref().expect("says why");
    assert!(
        why.starts_with("within the estimated discretisation error")
            && why.ends_with("halve step_us"),
        "{why}"
    );
    assert_eq!(
        r.speeds[0].judgement.samples_needed, None,
        "more samples do not help"
    );
    assert_eq!(s.overall_verdict, Verdict::Inconclusive);
    // The same limit beyond twice the error is decided again.
    out.study.criteria = vec![force_criterion(&out, bound + 2.0 * err)];
    assert_eq!(analysis::analyse(&out).criteria[0].verdict, Verdict::Pass);
}

#[test]
fn events_that_change_with_the_step_are_inconclusive_not_fail() {
    // The reference train of the independent check with its plain laws at 1000 rpm: with
    // no hold force the tappet rattles free in the lash on the base circle, so whether the
    // stem contact opens on the event is sensitive to everything, the step included (see
    // the README, "Accuracy"). 9 of the 16 variants lose the stem contact at the default
    // step, so the bounds call P(loss) < 0.3 FAIL; the variants nearest the threshold,
    // integrated again at half the step, change their event, so the verdict is
    // INCONCLUSIVE, with why. (Until the contact-switch substeps, the same was shown with
    // a grid chosen from the nominal train alone, on which stiff variants lost contact
    // spuriously; the substeps integrate those accurately now.)
    let text = include_str!("data/direct_acting_8dof.toml")
        .replace("camshaft_rpm = [3000]", "camshaft_rpm = [1000]")
        .replace("width_mm = 17.5", "width_mm = 17.5\neccentricity_um = 10")
        + "\n[[criteria]]\nname = \"no stem loss\"\nevent = \"stem_contact_loss\"\nbelow = 0.3\n";
    let study = common::parse(&text);
    let out = valvetol::runner::run(study, &|_, _| {}).expect("run");
    let by_bounds = analysis::judge_criteria(&out, &out.study.criteria);
    assert_eq!(
        by_bounds[0].verdict,
        Verdict::Fail,
        "the losses fail the limit by the bounds"
    );
    let s = analysis::analyse(&out);
    let e = &s.discretisation.speeds[0].metrics["stem_contact_loss"];
    assert!(e.half_step_change >= 1.0, "{e:?}");
    let c = &s.criteria[0];
    assert_eq!(c.verdict, Verdict::Inconclusive);
    let why = c.reason.as_deref().unwrap();
    assert!(
        why.contains("event(s) may change with the step") && why.ends_with("halve step_us"),
        "{why}"
    );
}
