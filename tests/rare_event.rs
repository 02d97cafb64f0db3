//! Importance sampling of a rare event (`[rare_event] method = "importance"`): the
//! weighted estimate and its normal interval against exact truncated-normal
//! probabilities — on draws alone (a threshold on one parameter, many seeds, every plan)
//! and on integrated variants whose contact loss depends on the spring preload through
//! a known quasi-static threshold (as in `tests/probability.rs`) — and against plain
//! Monte Carlo on a moderately likely case.

mod common;

use statrs::distribution::{ContinuousCDF, Normal};
use valvetol::sampling::Sampler;
use valvetol::stats::{self, Verdict};

fn phi(z: f64) -> f64 {
    Normal::new(0.0, 1.0).unwrap().cdf(z)
}

/// Exact probability that preload ~ N(mean, sd) truncated below at 1 N is below `x`.
fn exact_below(x: f64, mean: f64, sd: f64) -> f64 {
    let p = |v: f64| phi((v - mean) / sd);
    (p(x) - p(1.0)) / (1.0 - p(1.0))
}

#[test]
fn weighted_estimate_covers_an_exact_tail_probability_under_every_plan() {
    // Draws only. Preload ~ N(500, 100) truncated at 1 N; event: preload < 180 N
    // (z = −3.2, p = 6.9e-4). Proposal: its normal score shifted by −3 sd. The preload
    // is the second parameter of a correlated pair (ρ = 0.6 with the cam contact's
    // stiffness): the proposal takes the pair whole (the stiffness moves by its
    // conditional mean, −1.8) and the copula mixes the scores, so the interval covers
    // only if the weight is the right f/g. (Shifting the preload's independent score
    // alone instead measured 82 % coverage with 4.5× wider intervals: heavy weights.)
    // 100 seeds × 400 variants: the 95 % interval must cover p in at least 89 % of them
    // (binomial sd of a 95 % coverage over 100 runs is 2.2 %: 89 % is 2.7 sd below). LHS
    // and Sobol place the same uniforms better, so their coverage is no lower.
    let extra = r#"
[[correlation]]
params = ["cam_contact.stiffness_n_per_mm", "valve_spring.preload_n"]
coefficient = 0.6

[rare_event]
method = "importance"
params = ["valve_spring.preload_n"]
shift = { "valve_spring.preload_n" = -3.0 }
"#;
    let (mean, sd, threshold) = (500.0, 100.0, 180.0);
    let exact = exact_below(threshold, mean, sd);
    for plan in ["random", "lhs", "sobol"] {
        let (mut covered, mut width) = (0, 0.0);
        for seed in 0..100u64 {
            let text = common::stiff_direct_acting(
                "1000",
                &format!("{{ mean = {mean}, sd = {sd}, lower = 1 }}"),
                extra,
            )
            .replace(
                "samples = 16\nseed = 7",
                &format!("samples = 400\nseed = {seed}\nsampling = \"{plan}\""),
            )
            .replacen(
                "stiffness_n_per_mm = 1e6",
                "stiffness_n_per_mm = { mean = 1e6, sd = 5e4 }",
                1,
            );
            let s = common::parse(&text);
            let tols = s.tolerances();
            let k = tols
                .iter()
                .position(|t| t.path == "valve_spring.preload_n")
                .unwrap();
            let sampler = Sampler::new(&s, &tols);
            let terms: Vec<(f64, bool)> = (0..400)
                .map(|i| {
                    let d = sampler.draw(i);
                    (d.weight, d.values[k] < threshold)
                })
                .collect();
            let est = stats::importance_estimate(&terms, 0.95).unwrap();
            if est.ci_low <= exact && exact <= est.ci_high {
                covered += 1;
            }
            width += (est.ci_high - est.ci_low) / 100.0;
        }
        eprintln!("{plan}: exact {exact:.3e}, coverage {covered} %, mean width {width:.2e}");
        assert!(covered >= 89, "{plan}: coverage {covered} of 100");
        // Plain Monte Carlo at N = 400 sees 0 events 76 % of the time; its narrowest
        // possible interval (0 events) is 9.2e-3 wide. The weighted one is > 10× narrower.
        let plain = stats::clopper_pearson(0, 400, 0.95).unwrap();
        assert!(
            width < 0.1 * plain.ci_high,
            "{plan}: width {width} vs {}",
            plain.ci_high
        );
    }
}

#[test]
fn mean_weight_of_a_widened_proposal_is_one() {
    // E_g[f/g] = 1. With the normal score widened ×2 and no shift the weight is
    // w = 2·exp(−z²·3/8) ≤ 2 with variance 4/√7 − 1 = 0.51; over 40 000 draws the mean
    // has sd 0.0036: 0.02 is 5.5 sd.
    let text = common::stiff_direct_acting(
        "1000",
        "{ nominal = 200, tol = 30 }",
        "[rare_event]\nmethod = \"importance\"\nscale = 2.0\n",
    )
    .replace("samples = 16", "samples = 40000");
    let s = common::parse(&text);
    let sampler = Sampler::new(&s, &s.tolerances());
    let mean = (0..40_000).map(|i| sampler.draw(i).weight).sum::<f64>() / 40_000.0;
    assert!((mean - 1.0).abs() < 0.02, "mean weight {mean}");
    let wmax = (0..1000)
        .map(|i| sampler.draw(i).weight)
        .fold(0.0, f64::max);
    assert!(wmax <= 2.0 + 1e-12, "weight bound 2 (= scale), got {wmax}");
}

/// The train of tests/probability.rs at its critical speed, preload N(mean, sd) ≥ 1 N.
fn train(rpm: f64, mean: f64, sd: f64, samples: u64, extra: &str) -> String {
    common::stiff_direct_acting(
        &format!("{rpm}"),
        &format!("{{ mean = {mean}, sd = {sd}, lower = 1 }}"),
        extra,
    )
    .replace("samples = 16", &format!("samples = {samples}"))
}

#[test]
fn importance_estimate_of_a_rare_contact_loss_covers_the_exact_probability() {
    // Integrated variants. Preload ~ N(f_crit + 3.09·150, 150) ≥ 1 N: contact is lost
    // with probability ≈ 1e-3 (exact from the quasi-static threshold). The dynamic
    // threshold sits ~3 N from the quasi-static one (tests/probability.rs, measured):
    // 0.02 sd, moving p by ≈ 6 %, inside the weighted interval's ≈ ±20 % at N = 400.
    let (rpm, f_crit) = common::critical_speed();
    let (mean, sd) = (f_crit + 3.09 * 150.0, 150.0);
    let exact = exact_below(f_crit, mean, sd);
    let extra = r#"
[rare_event]
method = "importance"
shift = { "valve_spring.preload_n" = -3.0 }

[[criteria]]
name = "contact loss below 0.5 %"
event = "cam_contact_loss"
below = 0.005
"#;
    let out = common::run(&train(rpm, mean, sd, 400, extra));
    let summary = valvetol::analysis::analyse(&out);
    let m = &summary.speeds[0].metrics["cam_contact_loss"];
    assert!(
        m.probability.is_none(),
        "the unweighted proportion is withheld"
    );
    let est = m.importance.clone().expect("importance estimate");
    eprintln!(
        "exact {exact:.3e}; IS {:.3e} [{:.3e}, {:.3e}], {} events, ESS {:.0}, effective events {:.0}",
        est.estimate, est.ci_low, est.ci_high, est.events, est.effective_sample_size, est.effective_events
    );
    assert!(
        est.ci_low <= exact && exact <= est.ci_high,
        "exact {exact:.3e} outside [{:.3e}, {:.3e}]",
        est.ci_low,
        est.ci_high
    );
    // Narrower than any plain Monte-Carlo interval at N = 400 (0 events: 9.2e-3 wide).
    let plain = stats::clopper_pearson(0, 400, 0.95).unwrap();
    assert!(est.ci_high - est.ci_low < 0.25 * (plain.ci_high - plain.ci_low));
    // The criterion is judged from the weighted estimate: PASS (upper bound ~1.3e-3),
    // where plain MC with 0 events of 400 could only say INCONCLUSIVE (one-sided upper
    // bound 7.5e-3 > 5e-3).
    assert_eq!(summary.criteria[0].verdict, Verdict::Pass);
    let plain_j = stats::judge_probability_below(0, 400, 0.005, 0.95);
    assert_eq!(plain_j.verdict, Verdict::Inconclusive);
    // The weights are written beside each row, and the run says it was weighted.
    let json = valvetol::report::summary_json(&out, &summary, "test");
    assert_eq!(json["sampling"]["weighted"], true);
    assert_eq!(
        json["sampling"]["rare_event"]["shift"]["valve_spring.preload_n"],
        -3.0
    );
    let csv = String::from_utf8(valvetol::report::variants_csv(&out).unwrap()).unwrap();
    assert!(csv.lines().next().unwrap().ends_with(",weight"));
}

#[test]
fn importance_and_plain_estimates_agree_on_a_likely_contact_loss() {
    // Preload ~ N(f_crit + 150, 150): p ≈ 0.16. Plain MC (Clopper–Pearson) and importance
    // sampling (score widened ×1.5) at N = 120 each: their 95 % intervals must overlap,
    // and each must cover the exact value (±0.07 wide at this N against a ≈ 0.005 shift
    // of the dynamic threshold).
    let (rpm, f_crit) = common::critical_speed();
    let (mean, sd) = (f_crit + 150.0, 150.0);
    let exact = exact_below(f_crit, mean, sd);
    let plain = common::run(&train(rpm, mean, sd, 120, ""));
    let p = valvetol::analysis::analyse(&plain).speeds[0].metrics["cam_contact_loss"]
        .probability
        .clone()
        .unwrap();
    let is = common::run(&train(
        rpm,
        mean,
        sd,
        120,
        "[rare_event]\nmethod = \"importance\"\nscale = 1.5\n",
    ));
    let w = valvetol::analysis::analyse(&is).speeds[0].metrics["cam_contact_loss"]
        .importance
        .clone()
        .unwrap();
    eprintln!(
        "exact {exact:.3}; plain {:.3} [{:.3}, {:.3}]; IS {:.3} [{:.3}, {:.3}]",
        p.estimate, p.ci_low, p.ci_high, w.estimate, w.ci_low, w.ci_high
    );
    assert!(
        p.ci_low <= w.ci_high && w.ci_low <= p.ci_high,
        "intervals do not overlap"
    );
    assert!(p.ci_low <= exact && exact <= p.ci_high);
    assert!(w.ci_low <= exact && exact <= w.ci_high);
}

#[test]
fn estimator_on_known_weights() {
    // Four variants, weights 2, 0.5, 1, 0.5, events on the first two:
    // p̂ = (2 + 0.5)/4 = 0.625; terms 2, 0.5, 0, 0 → se = √(Σ(t − p̂)²/(4·3)).
    let e = stats::importance_estimate(
        &[(2.0, true), (0.5, true), (1.0, false), (0.5, false)],
        0.95,
    )
    .unwrap();
    let ss: f64 = [2.0f64, 0.5, 0.0, 0.0]
        .iter()
        .map(|t| (t - 0.625).powi(2))
        .sum();
    assert!((e.estimate - 0.625).abs() < 1e-15);
    assert!((e.standard_error - (ss / 12.0).sqrt()).abs() < 1e-15);
    // Kish: (Σw)²/Σw² = 16/5.5; events: 2.5²/4.25.
    assert!((e.effective_sample_size - 16.0 / 5.5).abs() < 1e-12);
    assert!((e.effective_events - 6.25 / 4.25).abs() < 1e-12);
    // Too few effective events to trust the interval: INCONCLUSIVE whatever the limit.
    let j = stats::judge_importance(&e, 0.99, 0.95);
    assert_eq!(j.verdict, Verdict::Inconclusive);
    assert!(stats::importance_estimate(&[(1.0, true)], 0.95).is_none());
    assert!(stats::importance_estimate(&[(f64::NAN, true), (1.0, false)], 0.95).is_none());
}
