//! Diverging variants: a variant whose integration blows up is marked `diverged`, keeps
//! its parameters in variants.csv, is excluded from the statistics but counted, and a
//! criterion whose verdict would change if those variants had failed is INCONCLUSIVE.

mod common;

use valvetol::analysis;
use valvetol::integrate::{self, plan};
use valvetol::metrics::Status;
use valvetol::model::Model;
use valvetol::report;
use valvetol::runner::RunOutput;
use valvetol::stats::Verdict;

#[test]
fn variants_beyond_the_step_stability_limit_are_marked_diverged_and_excluded() {
    // valvetol chooses the step from the stiffest variant the tolerances allow, so no
    // shipped study diverges. To exercise the diverged path, integrate on a grid chosen
    // from the nominal train only (ω_max·Δt = 0.25 for the 1e6 N/mm cam contact): a stem
    // contact scattered triangular (1e5, 1e5, 2e8) N/mm is then, in ~13 % of the
    // variants, more than ~128× stiffer than the cam contact, which takes ω·Δt past RK4's
    // stability limit 2.83 — those must diverge.
    let text = common::stiff_direct_acting("1000", "200", "")
        .replace("samples = 16", "samples = 64")
        .replacen(
            "[stem_contact]\nstiffness_n_per_mm = 1e6",
            "[stem_contact]\nstiffness_n_per_mm = { min = 1e5, mode = 1e5, max = 2e8 }",
            1,
        )
        + "\n[[criteria]]\nname = \"no contact loss\"\nevent = \"cam_contact_loss\"\nbelow = 0.1\n";
    assert!(text.contains("max = 2e8"));
    let study = common::parse(&text);
    let model = Model::new(&study).expect("model");
    let nominal_hz = model
        .modes
        .iter()
        .map(|m| m.frequency_hz)
        .fold(0.0, f64::max);
    assert!(
        model.highest_frequency_hz() > 10.0 * nominal_hz,
        "the stiff corner bounds the step"
    );
    let plan = plan::plan_speed(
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
    let exc = plan::Excitation::new(
        &plan,
        &model.cam,
        &model.geometry,
        study.profile_error_order,
    );
    let tolerances = study.tolerances();
    let variants = integrate::prepare(&study, &model, &tolerances, 0..study.samples);
    let layout = valvetol::metrics::MetricLayout::for_study(&study, &model).expect("layout");
    let results = integrate::run_speed_cpu(&variants, &exc, &layout, &|_| {});
    let out = RunOutput {
        study,
        model,
        layout,
        tolerances,
        plans: vec![plan],
        variants: variants.iter().map(|v| v.record()).collect(),
        results: vec![results],
        backend: "cpu".into(),
        device: "test".into(),
        run_time_s: 0.0,
        resumed_variants: 0,
        warnings: vec![],
        rounds: None,
        sobol: None,
        tables: Vec::new(),
    };
    let res = &out.results[0];
    let diverged = res.iter().filter(|r| r.status == Status::Diverged).count();
    let ok = res.iter().filter(|r| r.status == Status::Ok).count();
    assert!(
        diverged >= 2 && ok >= 40,
        "expected some diverged and mostly ok variants: {diverged} diverged, {ok} ok"
    );
    // A diverged result has no metrics: it carries only where it diverged (the step and
    // the state), which no statistic reads.
    for r in res.iter().filter(|r| r.status == Status::Diverged) {
        let (step, state) = integrate::divergence(r).expect("where it diverged");
        assert!(step < out.plans[0].total_steps(), "step {step}");
        // A state that left its bounds, or (the usual case here) the stem contact, which
        // closed beyond RK4's stability limit at this step
        // (`integrate::closed_contact_omega_step`): the contact-switch substeps would
        // otherwise integrate its chatter stably into wrong metrics.
        let stem = out
            .model
            .nominal
            .find_element("stem_contact")
            .expect("stem");
        assert!(
            state.is_some_and(|j| j < out.model.nominal.coordinates.len()
                || j == integrate::UNSTABLE_CONTACT_STATE + stem),
            "{state:?}"
        );
        assert!(r.metrics[2..].iter().all(|m| m.is_nan()));
    }

    let csv = String::from_utf8(report::variants_csv(&out).expect("csv")).expect("utf8");
    let rows: Vec<&str> = csv
        .lines()
        .skip(1)
        .filter(|l| l.contains(",diverged,"))
        .collect();
    assert_eq!(
        rows.len(),
        diverged,
        "every diverged variant has its row, marked"
    );
    // status_detail says where and which state, and the metric cells are empty.
    for r in &rows {
        assert!(
            r.contains("diverged at step")
                && (r.contains("left its bounds")
                    || r.contains("the contact `stem_contact` closed")
                        && r.contains("beyond RK4's stability limit 2.83")),
            "{r}"
        );
    }
    // Its sampled stiffness is in the row (column after the speeds), and large.
    let header: Vec<&str> = csv.lines().next().unwrap().split(',').collect();
    let col = header
        .iter()
        .position(|h| *h == "stem_contact.stiffness_n_per_mm")
        .expect("column");
    for r in &rows {
        let k: f64 = r.split(',').nth(col).unwrap().parse().expect("stiffness");
        assert!(
            k > 1e6,
            "a diverged variant should be a very stiff one, got {k} N/mm"
        );
    }

    let summary = analysis::analyse(&out);
    let s = &summary.speeds[0];
    assert_eq!(s.n_diverged, diverged);
    assert_eq!(s.n_ok, ok);
    assert_eq!(
        s.metrics["cam_contact_force_max_n"]
            .describe
            .as_ref()
            .expect("stats")
            .n,
        ok,
        "only ok variants enter"
    );
    // No ok variant loses contact here; the verdict on them alone is PASS or not by
    // their count, and it must stay PASS only if it would also pass with every diverged
    // variant counted as a loss.
    // The exclusion rule is judged on the bounds' verdict (`judge_criteria`); the run's own
    // discretisation check may then make it INCONCLUSIVE too (this grid is inaccurate for
    // the stiff variants: tests/discretisation.rs).
    let judged = analysis::judge_criteria(&out, &out.study.criteria);
    let c = &judged[0];
    let analysed = &summary.criteria[0];
    assert!(
        analysed.verdict == c.verdict
            || (analysed.verdict == Verdict::Inconclusive
                && analysed
                    .reason
                    .as_deref()
                    .is_some_and(|r| r.contains("discretisation"))),
        "{:?} against {:?}",
        analysed.verdict,
        c.verdict
    );
    let events_ok = out.results[0]
        .iter()
        .filter(|r| r.status == Status::Ok)
        .filter(|r| r.metrics[out.layout.index("cam_contact_loss").unwrap()] > 0.5)
        .count();
    let optimistic =
        valvetol::stats::judge_probability_below(events_ok as u64, ok as u64, 0.1, 0.95);
    let pessimistic =
        valvetol::stats::judge_probability_below((events_ok + diverged) as u64, 64, 0.1, 0.95);
    if pessimistic.verdict == optimistic.verdict {
        assert_eq!(c.verdict, optimistic.verdict);
    } else {
        assert_eq!(
            c.verdict,
            Verdict::Inconclusive,
            "excluded variants could change the verdict"
        );
    }
    assert_eq!(c.speeds[0].excluded, diverged);
}

#[test]
fn the_default_step_keeps_the_stiffest_variants_stable_and_accurate() {
    // Same scatter, the study's own grid: the step comes from the stiffest corner of the
    // tolerances, so nothing diverges and no variant shows the spurious contact loss that
    // a step chosen from the nominal train produced (13 of 64 variants lost contact on
    // the nominal grid while integrating stably but inaccurately).
    let text = common::stiff_direct_acting("1000", "200", "")
        .replace("samples = 16", "samples = 24")
        .replacen(
            "[stem_contact]\nstiffness_n_per_mm = 1e6",
            "[stem_contact]\nstiffness_n_per_mm = { min = 1e5, mode = 1e5, max = 2e8 }",
            1,
        );
    let out = common::run(&text);
    let loss = out.layout.index("cam_contact_loss").unwrap();
    for r in &out.results[0] {
        assert_eq!(r.status, Status::Ok);
        assert_eq!(
            r.metrics[loss], 0.0,
            "spurious contact loss on the corner-safe grid"
        );
    }
}
