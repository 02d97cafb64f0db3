//! Saying before the run whether it can decide (issue 12, item 7): the smallest sample
//! count per criterion from the verdict's own bounds, the warning when the study has
//! fewer, the default sample count that can decide, the clearance-above-ramp warning,
//! the plausibility warnings (item 6) and the step count's rounding.

mod common;

use valvetol::integrate::plan::{self, StepRule};
use valvetol::model::Model;
use valvetol::preflight::{min_samples_to_decide, preflight};
use valvetol::stats::{self, Verdict};

/// `extra` criteria appended to the stiff test train, with `samples_line` in [study].
fn study_with(samples_line: &str, extra: &str) -> String {
    common::stiff_direct_acting("1000", "150", extra).replace("samples = 16\n", samples_line)
}

const P99865: &str = r#"
[[criteria]]
name = "force P99.865"
metric = "cam_contact_force_max_n"
quantile = 0.99865
below = 1e6
"#;

const LOSS_1E3: &str = r#"
[[criteria]]
name = "loss below 1e-3"
event = "cam_contact_loss"
below = 1e-3
"#;

#[test]
fn p99865_at_95_percent_needs_2218_samples_by_the_verdict_itself() {
    // N values all far below the limit: the only thing that can stop a PASS is the
    // existence of the order-statistic bound. 2218 = ⌈ln 0.05 / ln 0.99865⌉ (2217.4).
    let judge = |n: usize| {
        let sorted: Vec<f64> = (0..n).map(|i| i as f64).collect();
        stats::judge_quantile(&sorted, 0.99865, 1e12, true, 0.95).verdict
    };
    assert_eq!(
        judge(2217),
        Verdict::Inconclusive,
        "2217 samples cannot PASS"
    );
    assert_eq!(judge(2218), Verdict::Pass, "2218 samples can PASS");
    let s = common::parse(&study_with("samples = 16\n", P99865));
    assert_eq!(min_samples_to_decide(&s.criteria[0]).0, Some(2218));
}

#[test]
fn event_limit_1e3_at_95_percent_needs_2995_samples_by_the_verdict_itself() {
    // Zero events: the Clopper–Pearson upper bound 1 − 0.05^(1/N) falls below 1e-3 from
    // N = 2995 (2994.2); the verdict code decides it, not a re-derivation here.
    let judge = |n: u64| stats::judge_probability_below(0, n, 1e-3, 0.95).verdict;
    assert_eq!(
        judge(2994),
        Verdict::Inconclusive,
        "2994 samples cannot PASS"
    );
    assert_eq!(judge(2995), Verdict::Pass, "2995 samples can PASS");
    let s = common::parse(&study_with("samples = 16\n", LOSS_1E3));
    assert_eq!(min_samples_to_decide(&s.criteria[0]).0, Some(2995));
}

#[test]
fn a_study_with_too_few_samples_is_warned_per_criterion() {
    let s = common::parse(&study_with(
        "samples = 1000\n",
        &format!("{P99865}{LOSS_1E3}"),
    ));
    let m = Model::new(&s).expect("model");
    let p = preflight(&s, &m);
    assert_eq!(p.decidability.len(), 2);
    assert!(p
        .decidability
        .iter()
        .all(|d| !d.enough && d.study_samples == 1000));
    let w = p.warnings.join("\n");
    assert!(
        w.contains("\"force P99.865\" cannot PASS with 1000 samples: it needs at least 2218"),
        "{w}"
    );
    assert!(
        w.contains("\"loss below 1e-3\" cannot PASS with 1000 samples: it needs at least 2995"),
        "{w}"
    );
    // Enough samples: no decidability warning (the train's values are all plausible).
    let s = common::parse(&study_with(
        "samples = 3000\n",
        &format!("{P99865}{LOSS_1E3}"),
    ));
    let p = preflight(&s, &Model::new(&s).expect("model"));
    assert!(p.decidability.iter().all(|d| d.enough));
    assert!(p.warnings.is_empty(), "{:?}", p.warnings);
}

#[test]
fn the_default_sample_count_can_decide_the_criteria() {
    // No `samples`, criteria: rounds ("auto") that may reach what the criteria need.
    let s = common::parse(&study_with("", &format!("{P99865}{LOSS_1E3}")));
    let auto = s
        .auto_samples
        .expect("default is samples = \"auto\" with criteria");
    assert_eq!(auto.initial, 256);
    assert!(auto.max >= 2995 && s.samples == auto.max);
    let p = preflight(&s, &Model::new(&s).expect("model"));
    assert!(
        p.decidability.iter().all(|d| d.enough),
        "{:?}",
        p.decidability
    );
    // A criterion needing more than the default maximum raises it: 1e-5 needs 299 572.
    let tight = LOSS_1E3.replace("below = 1e-3", "below = 1e-5");
    let s = common::parse(&study_with("", &tight));
    assert_eq!(s.auto_samples.map(|a| a.max), Some(299_572));
    // A Latin hypercube cannot run in rounds: a fixed count that can decide.
    let s = common::parse(&study_with(
        "sampling = \"lhs\"\n",
        &format!("{P99865}{LOSS_1E3}"),
    ));
    assert_eq!((s.samples, s.auto_samples), (2995, None));
    // No criteria: nothing to decide, 1000 as before.
    let s = common::parse(&study_with("", ""));
    assert_eq!((s.samples, s.auto_samples), (1000, None));
}

#[test]
fn a_clearance_above_the_ramp_height_is_warned() {
    let ramps = |ramp_mm: f64, lash: &str| {
        common::stiff_direct_acting("1000", "150", &format!("[lash]\nclearance_mm = {lash}\n"))
            .replace(
                "width_mm = 15",
                &format!(
                    "width_mm = 15\nopening_ramp_mm = {ramp_mm}\nopening_ramp_deg = 20\nclosing_ramp_mm = {ramp_mm}\nclosing_ramp_deg = 20"
                ),
            )
    };
    let warnings = |text: String| {
        let s = common::parse(&text);
        preflight(&s, &Model::new(&s).expect("model")).warnings
    };
    let w = warnings(ramps(0.1, "0.2"));
    assert_eq!(w.len(), 2, "opening and closing: {w:?}");
    assert!(
        w[0].contains("exceeds the opening ramp height (0.100 mm"),
        "{w:?}"
    );
    assert!(w[1].contains("seats on the flank"), "{w:?}");
    // Clearance within the ramp: silent; a tolerance that reaches past it: warned.
    assert!(warnings(ramps(0.3, "0.2")).is_empty());
    let w = warnings(ramps(0.3, "{ nominal = 0.2, tol = 0.15 }"));
    assert_eq!(w.len(), 2, "{w:?}");
    assert!(w[0].contains("reaches 0.350 mm"), "{w:?}");
}

#[test]
fn implausible_masses_stiffnesses_and_preloads_are_warned_not_refused() {
    let text = common::stiff_direct_acting("1000", "150", "")
        .replace("[valve]\nmass_g = 60", "[valve]\nmass_g = 1e300");
    let s = common::parse(&text);
    let m = Model::new(&s);
    // The model may or may not accept such a train; preflight itself never refuses it.
    if let Ok(m) = m {
        let w = preflight(&s, &m).warnings;
        assert!(
            w.iter()
                .any(|x| x.starts_with("[valve] mass_g = 1e300 g is outside")),
            "{w:?}"
        );
    }
    let text = common::stiff_direct_acting("1000", "1", "")
        .replace("rate_n_per_mm = 30", "rate_n_per_mm = 0.1");
    let s = common::parse(&text);
    let w = preflight(&s, &Model::new(&s).expect("a weak spring is still a model")).warnings;
    assert_eq!(w.len(), 2, "{w:?}");
    assert!(w
        .iter()
        .any(|x| x
            .contains("[valve_spring] preload_n = 1 N is outside the physical range 20 – 9400 N")));
    assert!(w.iter().any(|x| x.contains(
        "[valve_spring] rate_n_per_mm = 0.1 N/mm is outside the physical range 2.5 – 940 N/mm"
    )));
}

#[test]
fn a_free_follower_with_abrupt_contact_damping_is_warned() {
    // The independent check's plain laws: no hold force, no damping fade-in.
    let plain = common::stiff_direct_acting("1000", "150", "")
        .replace("hold_force_n = 2", "hold_force_n = 0")
        .replace(
            "[cam_contact]\nstiffness_n_per_mm = 1e6",
            "[cam_contact]\ndamping_depth_um = 0\nstiffness_n_per_mm = 1e6",
        );
    assert!(
        plain.contains("damping_depth_um = 0"),
        "the template changed"
    );
    let s = common::parse(&plain);
    let w = preflight(&s, &Model::new(&s).expect("model")).warnings;
    let free: Vec<&String> = w.iter().filter(|x| x.contains("rattles freely")).collect();
    assert_eq!(free.len(), 1, "{w:?}");
    assert!(
        free[0].starts_with("[tappet] hold_force_n = 0 with [cam_contact] damping_depth_um = 0"),
        "{}",
        free[0]
    );
    // Either one alone is not warned: a hold force keeps the follower on the stem, a
    // fade-in depth makes the first touch continuous.
    for text in [
        plain.replace("hold_force_n = 0", "hold_force_n = 2"),
        plain.replace("damping_depth_um = 0", "damping_depth_um = 1"),
    ] {
        let s = common::parse(&text);
        let w = preflight(&s, &Model::new(&s).expect("model")).warnings;
        assert!(!w.iter().any(|x| x.contains("rattles freely")), "{w:?}");
    }
}

#[test]
fn every_shipped_study_is_plausible_and_has_its_ramps() {
    // The ranges are the seeds' values widened tenfold: the shipped studies, built from
    // those seeds, must give no warning other than "cannot PASS" ones.
    let dir = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("studies");
    let mut checked = 0;
    for e in std::fs::read_dir(&dir).expect("studies/") {
        let p = e.expect("entry").path();
        if p.extension().and_then(|x| x.to_str()) != Some("toml") {
            continue;
        }
        let s = valvetol::study::Study::load(&p).expect("shipped study parses");
        let m = Model::new(&s).expect("shipped study builds");
        let w: Vec<String> = preflight(&s, &m)
            .warnings
            .into_iter()
            .filter(|w| !w.contains("cannot PASS"))
            .collect();
        assert!(w.is_empty(), "{}: {w:?}", p.display());
        checked += 1;
    }
    assert!(checked >= 10, "found {checked} studies");
}

#[test]
fn a_step_that_divides_the_revolution_gives_exactly_that_many_steps() {
    // 1 µs at 4000 rpm: 60/4000/1e-6 = 15000.000000000002 in f64; ceil gave 15001.
    let plan = |rpm: f64, step_us: f64| {
        plan::plan_speed(
            rpm,
            1000.0,
            Some(step_us * 1e-6),
            &StepRule::default(),
            30,
            3,
            2,
            0.0,
        )
        .expect("stable step")
    };
    assert_eq!(plan(4000.0, 1.0).steps_per_revolution, 15000);
    assert!(
        (plan(4000.0, 1.0).step - 1e-6).abs() < 1e-15,
        "the step stays 1 µs"
    );
    // Not a divisor: still rounded up, so the step is never longer than asked.
    let p = plan(4000.0, 0.7);
    assert_eq!(
        p.steps_per_revolution, 21429,
        "15000/0.7 = 21428.57 → 21429"
    );
    assert!(p.step <= 0.7e-6);
    assert_eq!(
        plan::steps_for(1.0, 1.0 / 3.0),
        3,
        "1/(1/3) = 3 exactly, not 4"
    );
    assert_eq!(plan::steps_for(1.0, 0.3), 4, "3.33… → 4");
}
