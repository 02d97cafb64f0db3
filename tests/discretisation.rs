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
    let mi = out.model.layout.index("cam_contact_force_max_n").unwrap();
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
        &out.model.layout,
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
fn spurious_contact_loss_of_an_inaccurate_grid_is_inconclusive_not_fail() {
    // tests/divergence.rs's setup: a grid chosen from the nominal train only, on which
    // the stiffest stem-contact variants integrate stably but inaccurately and lose
    // contact spuriously (none does on the study's own, corner-safe grid). The bounds
    // call the loss probability FAIL; the variants nearest the loss, integrated again
    // at half the step, change their event, so the verdict is INCONCLUSIVE, with why.
    use valvetol::integrate::{self, plan};
    use valvetol::model::Model;
    let text = common::stiff_direct_acting("1000", "200", "")
        .replace("samples = 16", "samples = 64")
        .replacen(
            "[stem_contact]\nstiffness_n_per_mm = 1e6",
            "[stem_contact]\nstiffness_n_per_mm = { min = 1e5, mode = 1e5, max = 2e8 }",
            1,
        )
        + "\n[[criteria]]\nname = \"no contact loss\"\nevent = \"cam_contact_loss\"\nbelow = 0.1\n";
    let study = common::parse(&text);
    let model = Model::new(&study).expect("model");
    let nominal_hz = model
        .modes
        .iter()
        .map(|m| m.frequency_hz)
        .fold(0.0, f64::max);
    let p = plan::plan_speed(
        1000.0,
        nominal_hz,
        None,
        &plan::StepRule::default(),
        study.profile_error_order,
        study.revolutions,
        study.settling_revolutions,
        model.theta_start,
    )
    .expect("plan");
    let exc = model.excitation(&p, study.profile_error_order);
    let tolerances = study.tolerances();
    let variants = integrate::prepare(&study, &model, &tolerances, 0..study.samples);
    let results = integrate::run_speed_cpu(&variants, &exc, &model.layout, &|_| {});
    let out = valvetol::runner::RunOutput {
        study,
        model,
        tolerances,
        plans: vec![p],
        variants,
        results: vec![results],
        backend: "cpu".into(),
        device: "test".into(),
        run_time_s: 0.0,
        resumed_variants: 0,
        warnings: vec![],
        rounds: None,
        sobol: None,
    };
    let by_bounds = analysis::judge_criteria(&out, &out.study.criteria);
    assert_eq!(
        by_bounds[0].verdict,
        Verdict::Fail,
        "the spurious losses fail the limit"
    );
    let s = analysis::analyse(&out);
    let e = &s.discretisation.speeds[0].metrics["cam_contact_loss"];
    assert!(e.half_step_change >= 1.0, "{e:?}");
    let c = &s.criteria[0];
    assert_eq!(c.verdict, Verdict::Inconclusive);
    let why = c.reason.as_deref().unwrap();
    assert!(
        why.contains("event(s) may change with the step") && why.ends_with("halve step_us"),
        "{why}"
    );
}
