//! Tests of `valvetol::stats` against closed forms, published values, hand
//! computations and coverage simulations.

use valvetol::stats::*;

/// splitmix64 (Steele, Lea & Flood 2014): a tiny deterministic generator so the
/// simulations are reproducible without depending on `rand`'s stream.
struct SplitMix64(u64);

impl SplitMix64 {
    fn next_u64(&mut self) -> u64 {
        self.0 = self.0.wrapping_add(0x9E37_79B9_7F4A_7C15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        z ^ (z >> 31)
    }
    /// Uniform in [0, 1) with 53 random bits.
    fn uniform(&mut self) -> f64 {
        (self.next_u64() >> 11) as f64 / (1u64 << 53) as f64
    }
}

fn sorted_uniform(rng: &mut SplitMix64, n: usize) -> Vec<f64> {
    let mut v: Vec<f64> = (0..n).map(|_| rng.uniform()).collect();
    v.sort_by(f64::total_cmp);
    v
}

// ---------------------------------------------------------------- Clopper–Pearson

#[test]
fn clopper_pearson_zero_events_matches_closed_form() {
    // With k = 0 the one-sided upper bound solves (1 − p)ⁿ = 0.05 exactly.
    for &n in &[1_u64, 10, 1000, 3000, 1_000_000] {
        let exact = 1.0 - 0.05_f64.powf(1.0 / n as f64);
        let got = clopper_pearson_upper(0, n, 0.95).unwrap();
        // `1 − powf` cancels ~log10(n) digits; 1e-9 relative still leaves room.
        assert!((got / exact - 1.0).abs() < 1e-9, "n={n}: {got} vs {exact}");
    }
    // Huge n (where `1 − powf` would cancel): bound = ln(20)/n · (1 − ln(20)/(2n) + …),
    // so ln(20)/n is right to 1.5e-10 relative.
    let n = 10_000_000_000_u64;
    let got = clopper_pearson_upper(0, n, 0.95).unwrap();
    assert!(
        (got / (20.0_f64.ln() / n as f64) - 1.0).abs() < 1e-9,
        "{got}"
    );
    // Published value (e.g. R binom.test one-sided): n = 1000 → 0.0029912.
    let u = clopper_pearson_upper(0, 1000, 0.95).unwrap();
    // 1e-7: the published figure has 5 significant digits.
    assert!((u - 0.0029912).abs() < 1e-7, "{u}");
    // Rule of three: ≈ 3/n.
    assert!((u * 1000.0 - 3.0).abs() < 0.01, "{u}");
}

#[test]
fn clopper_pearson_two_sided_published_values() {
    // k = 0, n = 10: upper = 1 − 0.025^(1/10) = 0.3084971 (R binom.test).
    let cp = clopper_pearson(0, 10, 0.95).unwrap();
    // Tolerance 1e-6: the published values are rounded to 7 decimals.
    assert_eq!(cp.ci_low, 0.0);
    assert!((cp.ci_high - 0.3084971).abs() < 1e-6, "{cp:?}");
    // k = 5, n = 10: (0.187086, 0.812914) (R binom.test, Clopper & Pearson tables).
    let cp = clopper_pearson(5, 10, 0.95).unwrap();
    assert!((cp.ci_low - 0.187086).abs() < 1e-6, "{cp:?}");
    assert!((cp.ci_high - 0.812914).abs() < 1e-6, "{cp:?}");
    assert_eq!(cp.estimate, 0.5);
    // k = n: lower = 0.025^(1/10) (closed form), upper = 1.
    let cp = clopper_pearson(10, 10, 0.95).unwrap();
    assert!((cp.ci_low - 0.025_f64.powf(0.1)).abs() < 1e-12, "{cp:?}");
    assert_eq!(cp.ci_high, 1.0);
}

#[test]
fn clopper_pearson_one_sided_bounds_are_consistent() {
    // Lower one-sided at 97.5 % equals the two-sided 95 % lower end by definition.
    let cp = clopper_pearson(7, 300, 0.95).unwrap();
    let lo = clopper_pearson_lower(7, 300, 0.975).unwrap();
    let hi = clopper_pearson_upper(7, 300, 0.975).unwrap();
    // Same computation; only solver termination differs (~1e-16 relative).
    assert!((cp.ci_low - lo).abs() < 1e-14 && (cp.ci_high - hi).abs() < 1e-14);
    assert!(lo < 7.0 / 300.0 && hi > 7.0 / 300.0);
    // Large counts: the bound approaches the normal limit k/n + z√(k(n−k)/n)/n.
    // 1e-3 relative allows the O(1/√k) skewness term of the exact bound.
    let (k, n) = (1_000_000_u64, 100_000_000_u64);
    let kf = k as f64;
    let nf = n as f64;
    let normal = (kf + 1.6448536 * (kf * (1.0 - kf / nf)).sqrt()) / nf;
    let exact = clopper_pearson_upper(k, n, 0.95).unwrap();
    assert!((exact / normal - 1.0).abs() < 1e-3, "{exact} vs {normal}");
    assert!(exact > kf / nf);
}

#[test]
fn clopper_pearson_invalid_inputs_give_none() {
    assert!(clopper_pearson(0, 0, 0.95).is_none());
    assert!(clopper_pearson(5, 4, 0.95).is_none());
    assert!(clopper_pearson(1, 10, 1.0).is_none());
    assert!(clopper_pearson(1, 10, f64::NAN).is_none());
    assert!(clopper_pearson_upper(0, 0, 0.95).is_none());
    assert!(clopper_pearson_lower(0, 10, 0.0).is_none());
}

/// Exact binomial pmf for small n, by the multiplicative recurrence.
fn binomial_pmf_table(n: u64, p: f64) -> Vec<f64> {
    let mut pmf = vec![(1.0 - p).powi(n as i32)];
    for k in 1..=n {
        let prev = pmf[(k - 1) as usize];
        pmf.push(prev * (n - k + 1) as f64 / k as f64 * p / (1.0 - p));
    }
    pmf
}

#[test]
fn clopper_pearson_coverage_by_simulation() {
    let (p, n, reps) = (0.03, 200_u64, 2000);
    let covers = |k: u64| {
        let cp = clopper_pearson(k, n, 0.95).unwrap();
        cp.ci_low <= p && p <= cp.ci_high
    };
    // Exact coverage: Σ over k of P(k) · [interval covers p]. CP guarantees ≥ 0.95.
    let exact: f64 = binomial_pmf_table(n, p)
        .iter()
        .enumerate()
        .filter(|(k, _)| covers(*k as u64))
        .map(|(_, w)| w)
        .sum();
    assert!(exact >= 0.95, "exact coverage {exact}");
    let mut rng = SplitMix64(0x5EED_0001);
    let hits = (0..reps)
        .filter(|_| {
            let k = (0..n).filter(|_| rng.uniform() < p).count() as u64;
            covers(k)
        })
        .count();
    let coverage = hits as f64 / reps as f64;
    // CP is conservative: ≥ 0.94 leaves 2 Monte-Carlo sd (≈ 0.005 at 2000 reps) below 0.95.
    assert!(coverage >= 0.94, "coverage {coverage}");
    // And the simulation agrees with the exact coverage within 4 sd (0.02): an
    // interval that is too wide (always covering) or wrongly placed would not.
    assert!(
        (coverage - exact).abs() < 0.02,
        "simulated {coverage} vs exact {exact}"
    );
}

// ---------------------------------------------------------------- quantiles

#[test]
fn quantile_sorted_matches_numpy_type7() {
    // numpy.quantile([1, 2, 3, 4, 10], q): 0.3 → 2.2, 0.9 → 7.6, 0.5 → 3, 0 → 1, 1 → 10.
    let x = [1.0, 2.0, 3.0, 4.0, 10.0];
    // 1e-12: a single interpolation step; only rounding error remains.
    for &(p, want) in &[
        (0.3, 2.2),
        (0.9, 7.6),
        (0.5, 3.0),
        (0.0, 1.0),
        (1.0, 10.0),
        (0.125, 1.5),
    ] {
        let got = quantile_sorted(&x, p);
        assert!((got - want).abs() < 1e-12, "p={p}: {got} vs {want}");
    }
    assert!(quantile_sorted(&[], 0.5).is_nan());
    assert!(quantile_sorted(&x, f64::NAN).is_nan());
    assert_eq!(quantile_sorted(&[4.0], 0.99), 4.0);
}

#[test]
fn describe_one_to_ten() {
    let v: Vec<f64> = (1..=10).map(f64::from).collect();
    let d = describe(&v, 0.95).unwrap();
    assert_eq!(d.n, 10);
    // mean and sd of 1..10: 5.5 and √(55/6) = 3.0276504 (printed to 8 digits, hence 1e-7).
    assert!((d.mean - 5.5).abs() < 1e-12);
    assert!((d.sd - 3.0276504).abs() < 1e-7, "{}", d.sd);
    assert_eq!((d.min, d.max), (1.0, 10.0));
    assert_eq!(d.quantiles.len(), REPORTED_QUANTILES.len());
    // Median by type 7 is 5.5; 10 samples give a 95 % interval [x(2), x(9)]
    // (P(2 ≤ Bin(10, ½) ≤ 8) = 0.979 ≥ 0.95 with tails 0.0107 ≤ 0.025 each).
    let median = &d.quantiles[2];
    assert!((median.value - 5.5).abs() < 1e-12);
    assert_eq!((median.ci_low, median.ci_high), (Some(2.0), Some(9.0)));
    // P99.865 cannot be bounded from 10 samples on either side at the top.
    assert_eq!(d.quantiles[5].ci_high, None);
}

#[test]
fn describe_skips_non_finite_and_handles_degenerate_input() {
    let d = describe(&[f64::NAN, 2.0, f64::INFINITY, 4.0], 0.95).unwrap();
    assert_eq!(d.n, 2);
    assert_eq!(d.mean, 3.0);
    assert!(describe(&[], 0.95).is_none());
    assert!(describe(&[f64::NAN], 0.95).is_none());
    let one = describe(&[7.0], 0.95).unwrap();
    assert_eq!((one.sd, one.min, one.max), (0.0, 7.0, 7.0));
    let constant = describe(&[1.0; 50], 0.95).unwrap();
    assert_eq!(constant.sd, 0.0);
    assert_eq!(constant.quantiles[2].ci_low, Some(1.0));
}

#[test]
fn quantile_bounds_rank_choice() {
    // Upper bound of the median from 10 samples at 95 %: smallest r with
    // P(Bin(10, ½) ≤ r − 1) ≥ 0.95 → r = 9 (P(≤ 7) = 0.9453, P(≤ 8) = 0.9893).
    let x: Vec<f64> = (1..=10).map(f64::from).collect();
    assert_eq!(quantile_upper_bound(&x, 0.5, 0.95), Some(9.0));
    assert_eq!(quantile_lower_bound(&x, 0.5, 0.95), Some(2.0));
    // 59 samples are the minimum for a 95 % upper bound of P95 (1 − 0.95⁵⁹ = 0.9515).
    let y: Vec<f64> = (1..=59).map(f64::from).collect();
    assert_eq!(quantile_upper_bound(&y, 0.95, 0.95), Some(59.0));
    assert_eq!(quantile_upper_bound(&y[..58], 0.95, 0.95), None);
    assert_eq!(quantile_upper_bound(&[], 0.5, 0.95), None);
    assert_eq!(quantile_interval(&x, 1.5, 0.95), (None, None));
}

#[test]
fn quantile_interval_coverage_by_simulation() {
    // Uniform(0, 1) data: the true 0.95-quantile is 0.95.
    let (p, n, reps) = (0.95, 300, 2000);
    let mut rng = SplitMix64(0x5EED_0002);
    let mut hits = 0;
    for _ in 0..reps {
        let x = sorted_uniform(&mut rng, n);
        if let (Some(lo), Some(hi)) = quantile_interval(&x, p, 0.95) {
            if lo <= p && p <= hi {
                hits += 1;
            }
        }
    }
    let coverage = f64::from(hits) / f64::from(reps);
    // Distribution-free interval has coverage ≥ 0.95; 0.94 allows 2 MC sd (0.005).
    assert!(coverage >= 0.94, "coverage {coverage}");
    // Equal tails ≤ 0.025 each, discreteness adds at most one pmf term (~0.015)
    // per tail, so true coverage ≤ ≈0.98; a degenerate (too wide) interval covers ~1.
    assert!(coverage <= 0.99, "coverage {coverage}");
}

// ---------------------------------------------------------------- capability

#[test]
fn capability_closed_form() {
    // mean 10, sd 0.5, LSL 8, USL 13: Cp = 5/3, Cpk = min(3, 2)/1.5 = 4/3.
    let c = capability(10.0, 0.5, Some(8.0), Some(13.0)).unwrap();
    // Exact arithmetic up to rounding: 1e-12.
    assert!((c.pp.unwrap() - 5.0 / 3.0).abs() < 1e-12);
    assert!((c.ppk - 4.0 / 3.0).abs() < 1e-12);
    let upper_only = capability(10.0, 0.5, None, Some(13.0)).unwrap();
    assert_eq!(upper_only.pp, None);
    assert!((upper_only.ppk - 2.0).abs() < 1e-12);
    let lower_only = capability(10.0, 0.5, Some(11.0), None).unwrap();
    assert!(
        (lower_only.ppk + 2.0 / 3.0).abs() < 1e-12,
        "mean below LSL gives negative Cpk"
    );
    assert!(capability(10.0, 0.0, Some(8.0), Some(13.0)).is_none());
    assert!(capability(10.0, f64::NAN, Some(8.0), None).is_none());
    assert!(capability(10.0, 0.5, None, None).is_none());
    assert!(capability(10.0, 0.5, Some(f64::NAN), None).is_none());
}

// ---------------------------------------------------------------- sensitivity

#[test]
fn spearman_monotone_nonlinear_is_one() {
    let x: Vec<f64> = (0..50).map(|i| f64::from(i) * 0.1 - 2.0).collect();
    let y: Vec<f64> = x.iter().map(|v| v.exp() + v * v * v).collect(); // strictly increasing
                                                                       // Identical ranks → correlation 1 up to rounding (1e-12).
    assert!((spearman(&x, &y).unwrap() - 1.0).abs() < 1e-12);
    let neg: Vec<f64> = y.iter().map(|v| -v).collect();
    assert!((spearman(&x, &neg).unwrap() + 1.0).abs() < 1e-12);
}

#[test]
fn spearman_with_ties_matches_hand_computation() {
    // Ranks x: [1, 2.5, 2.5, 4, 5], y: [1, 2, 3.5, 3.5, 5];
    // Σdxdy = 8.75, Σdx² = Σdy² = 9.5 → ρ = 8.75 / 9.5.
    let x = [1.0, 2.0, 2.0, 3.0, 4.0];
    let y = [10.0, 20.0, 30.0, 30.0, 50.0];
    let rho = spearman(&x, &y).unwrap();
    // Exact rational; 1e-12 covers rounding.
    assert!((rho - 8.75 / 9.5).abs() < 1e-12, "{rho}");
    assert!(spearman(&[1.0, 1.0, 1.0], &[1.0, 2.0, 3.0]).is_none());
    assert!(spearman(&[1.0, 2.0], &[1.0, 2.0]).is_none());
    assert!(spearman(&[1.0, 2.0, 3.0], &[1.0, 2.0]).is_none());
    // A NaN pair is dropped: what is left is perfectly monotone.
    let r = spearman(&[1.0, f64::NAN, 2.0, 3.0], &[1.0, 5.0, 2.0, 3.0]).unwrap();
    assert!((r - 1.0).abs() < 1e-12);
}

fn sample_sd(v: &[f64]) -> f64 {
    let n = v.len() as f64;
    let m = v.iter().sum::<f64>() / n;
    (v.iter().map(|x| (x - m) * (x - m)).sum::<f64>() / (n - 1.0)).sqrt()
}

#[test]
fn standardised_regression_exact_linear_model() {
    let mut rng = SplitMix64(0x5EED_0003);
    let n = 200;
    let x1: Vec<f64> = (0..n).map(|_| rng.uniform()).collect();
    let x2: Vec<f64> = (0..n).map(|_| 5.0 + 2.0 * rng.uniform()).collect();
    let x3: Vec<f64> = (0..n).map(|_| rng.uniform() - 0.5).collect();
    let y: Vec<f64> = (0..n)
        .map(|i| 3.0 * x1[i] - 2.0 * x2[i] + 0.0 * x3[i])
        .collect();
    let reg = standardised_regression(&[x1.clone(), x2.clone(), x3.clone()], &y).unwrap();
    assert_eq!(reg.n, n);
    // Noise-free linear model: the fit is exact up to SVD rounding (~1e-15).
    assert!((reg.r_squared - 1.0).abs() < 1e-12, "{}", reg.r_squared);
    let sy = sample_sd(&y);
    let want = [3.0 * sample_sd(&x1) / sy, -2.0 * sample_sd(&x2) / sy, 0.0];
    for (got, want) in reg.src.iter().zip(want) {
        // SRCs are O(1); a well-conditioned 200×3 least-squares solve is good to ~1e-13.
        assert!((got.unwrap() - want).abs() < 1e-10, "{got:?} vs {want}");
    }
    let c = contributions(&reg.src);
    let total = want[0] * want[0] + want[1] * want[1];
    // Percentages of O(1) quantities: 1e-8 absolute.
    assert!((c[0] - 100.0 * want[0] * want[0] / total).abs() < 1e-8);
    assert!((c.iter().sum::<f64>() - 100.0).abs() < 1e-9);
    assert!(c[2].abs() < 1e-8);

    // A constant column gets None and does not disturb the others.
    let constant = vec![1.5; n];
    let reg = standardised_regression(&[x1.clone(), constant, x2.clone()], &y).unwrap();
    assert_eq!(reg.src[1], None);
    assert!((reg.src[0].unwrap() - want[0]).abs() < 1e-10);
    assert!((reg.src[2].unwrap() - want[1]).abs() < 1e-10);
}

#[test]
fn standardised_regression_degenerate_inputs() {
    let x = vec![1.0, 2.0, 3.0, 4.0];
    assert!(
        standardised_regression(std::slice::from_ref(&x), &[1.0; 4]).is_none(),
        "constant y"
    );
    assert!(
        standardised_regression(std::slice::from_ref(&x), &[1.0, 2.0]).is_none(),
        "length mismatch"
    );
    assert!(
        standardised_regression(
            &[
                x.clone(),
                vec![4.0, 1.0, 3.0, 2.0],
                vec![0.0, 1.0, 0.0, 1.0]
            ],
            &[1.0, 3.0, 2.0, 5.0]
        )
        .is_none(),
        "n ≤ columns + 1"
    );
    assert!(standardised_regression(&[], &[]).is_none());
    assert_eq!(contributions(&[None, Some(0.0)]), vec![0.0, 0.0]);
}

// ---------------------------------------------------------------- verdicts

#[test]
fn judge_probability_rule_of_three() {
    // 0 events in 3000: upper = 1 − 0.05^(1/3000) = 9.98e-4 < 1e-3 → PASS.
    let j = judge_probability_below(0, 3000, 1e-3, 0.95);
    assert_eq!(j.verdict, Verdict::Pass);
    let ub = j.bound_high.unwrap();
    // Closed form again; 1e-12 for rounding.
    assert!(
        (ub - (1.0 - 0.05_f64.powf(1.0 / 3000.0))).abs() < 1e-12,
        "{ub}"
    );
    assert!(ub < 1e-3 && ub > 9.97e-4);
    assert_eq!(j.samples_needed, None);

    // 0 events in 2000: INCONCLUSIVE; smallest N with 1 − 0.05^(1/N) < 1e-3 is the
    // first integer above ln(0.05)/ln(0.999) = 2994.23.
    let j = judge_probability_below(0, 2000, 1e-3, 0.95);
    assert_eq!(j.verdict, Verdict::Inconclusive);
    let want = (0.05_f64.ln() / 0.999_f64.ln()).floor() as u64 + 1;
    assert_eq!(want, 2995);
    assert_eq!(j.samples_needed, Some(want));
    // And at that N the verdict is indeed PASS, one fewer it is not.
    assert_eq!(
        judge_probability_below(0, want, 1e-3, 0.95).verdict,
        Verdict::Pass
    );
    assert_eq!(
        judge_probability_below(0, want - 1, 1e-3, 0.95).verdict,
        Verdict::Inconclusive
    );

    // 10 events in 1000 at limit 1e-3: lower bound ≈ 5.4e-3 > 1e-3 → FAIL.
    let j = judge_probability_below(10, 1000, 1e-3, 0.95);
    assert_eq!(j.verdict, Verdict::Fail);
    assert!(j.bound_low.unwrap() > 5e-3);
}

#[test]
fn judge_probability_samples_needed_decides() {
    // 2 events in 1000 vs limit 1e-3 (rate above the limit): inconclusive now;
    // at the suggested N with the same rate the lower bound must exceed the limit.
    let j = judge_probability_below(2, 1000, 1e-3, 0.95);
    assert_eq!(j.verdict, Verdict::Inconclusive);
    let need = j.samples_needed.unwrap();
    assert!(need > 1000);
    let k = (0.002 * need as f64).round() as u64;
    assert_eq!(
        judge_probability_below(k, need, 1e-3, 0.95).verdict,
        Verdict::Fail
    );
    // Exactly at the limit it can never decide.
    assert_eq!(
        judge_probability_below(1, 1000, 1e-3, 0.95).samples_needed,
        None
    );
    // No samples: rule-of-three count for 0 events.
    let j = judge_probability_below(0, 0, 1e-3, 0.95);
    assert_eq!(j.verdict, Verdict::Inconclusive);
    assert!(j.estimate.is_nan());
    assert_eq!(j.samples_needed, Some(2995));
    // Invalid inputs.
    assert_eq!(
        judge_probability_below(5, 4, 1e-3, 0.95).samples_needed,
        None
    );
    assert_eq!(
        judge_probability_below(0, 10, 1e-3, 1.5).verdict,
        Verdict::Inconclusive
    );
}

#[test]
fn verdict_serialises_uppercase() {
    assert_eq!(
        serde_json::to_string(&Verdict::Inconclusive).unwrap(),
        "\"INCONCLUSIVE\""
    );
    assert_eq!(
        serde_json::from_str::<Verdict>("\"PASS\"").unwrap(),
        Verdict::Pass
    );
}

#[test]
fn min_samples_for_extreme_quantile() {
    // 1 − 0.99865ⁿ ≥ 0.95 first holds at ⌈ln 0.05 / ln 0.99865⌉ = ⌈2217.56⌉ = 2218.
    let want = (0.05_f64.ln() / 0.99865_f64.ln()).ceil() as u64;
    assert_eq!(want, 2218);
    assert_eq!(min_samples_for_quantile_bound(0.99865, 0.95), want);
    assert_eq!(min_samples_for_quantile_bound(0.95, 0.95), 59);
    assert_eq!(min_samples_for_quantile_lower_bound(0.05, 0.95), 59);
    assert_eq!(min_samples_for_quantile_bound(1.0, 0.95), u64::MAX);
    // Consistency with the bound itself: exists at 2218 samples, not at 2217.
    let x: Vec<f64> = (0..2218).map(f64::from).collect();
    assert!(quantile_upper_bound(&x, 0.99865, 0.95).is_some());
    assert!(quantile_upper_bound(&x[..2217], 0.99865, 0.95).is_none());
}

#[test]
fn judge_quantile_pass_fail_inconclusive() {
    let mut rng = SplitMix64(0x5EED_0004);
    let x = sorted_uniform(&mut rng, 1000);
    // P95 of Uniform(0,1) is 0.95; the 95 % bounds from 1000 samples are ≈ ±0.012.
    let pass = judge_quantile(&x, 0.95, 1.2, true, 0.95);
    assert_eq!(pass.verdict, Verdict::Pass);
    assert!(pass.bound_high.unwrap() < 1.0 && pass.bound_low.unwrap() < pass.estimate);
    assert_eq!(
        judge_quantile(&x, 0.95, 0.8, true, 0.95).verdict,
        Verdict::Fail
    );
    assert_eq!(
        judge_quantile(&x, 0.95, 0.8, false, 0.95).verdict,
        Verdict::Pass
    );
    assert_eq!(
        judge_quantile(&x, 0.95, 1.2, false, 0.95).verdict,
        Verdict::Fail
    );

    // Limit just above the estimate: straddled by the bounds.
    let limit = pass.estimate + 0.004;
    let j = judge_quantile(&x, 0.95, limit, true, 0.95);
    assert_eq!(j.verdict, Verdict::Inconclusive, "{j:?}");
    assert!(j.bound_low.unwrap() < limit && j.bound_high.unwrap() > limit);
    let need = j.samples_needed.unwrap();
    assert!(need > 1000, "{need}");
    // Gap ≈ 0.004 in probability: N ≈ 1.645² · 0.0475 / 0.004² ≈ 8000; an order of
    // magnitude either way would mean a wrong formula.
    assert!((1000..100_000).contains(&need), "{need}");
}

#[test]
fn judge_quantile_too_few_samples_for_extreme_quantile() {
    let mut rng = SplitMix64(0x5EED_0005);
    let x = sorted_uniform(&mut rng, 1000);
    let min_n = (0.05_f64.ln() / 0.99865_f64.ln()).ceil() as u64; // 2218
    let j = judge_quantile(&x, 0.99865, 10.0, true, 0.95);
    assert_eq!(j.verdict, Verdict::Inconclusive);
    assert_eq!(j.bound_high, None);
    assert!(j.samples_needed.unwrap() >= min_n, "{j:?}");
    // With enough samples the same criterion passes.
    let y = sorted_uniform(&mut rng, 3000);
    assert_eq!(
        judge_quantile(&y, 0.99865, 10.0, true, 0.95).verdict,
        Verdict::Pass
    );
    // No samples / invalid input never panic.
    let empty = judge_quantile(&[], 0.99865, 10.0, true, 0.95);
    assert_eq!(empty.samples_needed, Some(min_n));
    assert_eq!(
        judge_quantile(&x, 1.0, 10.0, true, 0.95).samples_needed,
        None
    );
}

#[test]
fn extreme_inputs_terminate_with_sane_values() {
    // statrs 0.18's Beta inverse does not return for Beta(1, 10⁷); ours must, at any n.
    for &(k, n) in &[
        (0_u64, 10_000_000_u64),
        (3, 1_000_000_000_000),
        (500_000_000_000, 1_000_000_000_000),
        (1, 1),
    ] {
        for &c in &[0.5, 0.95, 0.999_999] {
            let cp = clopper_pearson(k, n, c).unwrap();
            let rate = k as f64 / n as f64;
            assert!(cp.ci_low <= rate && rate <= cp.ci_high, "{cp:?}");
            assert!((0.0..=1.0).contains(&cp.ci_low) && (0.0..=1.0).contains(&cp.ci_high));
        }
    }
    // 3 events in 10¹²: the binomial bound equals the Poisson one, χ²₀.₉₅(8)/2 = 7.753657,
    // over n, up to O(k/n); 1e-4 relative covers the 7-digit reference value.
    let up = clopper_pearson_upper(3, 1_000_000_000_000, 0.95).unwrap();
    assert!((up * 1e12 / 7.753_657 - 1.0).abs() < 1e-4, "{up}");
    // A rate just below a loose limit needs many samples; the search stays bounded.
    let j = judge_probability_below(499_990, 1_000_000, 0.5, 0.95);
    assert_eq!(j.verdict, Verdict::Inconclusive);
    let need = j.samples_needed.unwrap();
    // z²·p(1−p)/gap² = 1.645² · 0.25 / 1e-10 ≈ 6.8e9.
    assert!((5_000_000_000..9_000_000_000).contains(&need), "{need}");
    let hopeless = judge_probability_below(4_999_999, 10_000_000, 0.5, 0.95);
    assert_eq!(hopeless.samples_needed, None, "needs > 10¹² samples");
}

// ---------------------------------------------------------------- difference of proportions

#[test]
fn newcombe_difference_matches_the_published_example() {
    // Newcombe (1998), Statistics in Medicine 17, table II, example (a): 56/70 − 48/80 =
    // 0.2000 with the hybrid score interval [0.0524, 0.3339] (method 10), printed to 4
    // decimals: a tolerance of 6e-5 covers the rounding.
    let (d, lo, hi) = valvetol::stats::proportion_difference(48, 80, 56, 70, 0.95).unwrap();
    assert!((d - 0.2).abs() < 1e-12, "{d}");
    assert!((lo - 0.0524).abs() < 6e-5, "{lo}");
    assert!((hi - 0.3339).abs() < 6e-5, "{hi}");
    // Zero events on one side (a contact loss removed by a tolerance change): the interval
    // stays inside [−1, 1], excludes 0 here, and the point estimate is the plain
    // difference; values from the closed form evaluated independently (−0.054804,
    // −0.016059).
    let (d, lo, hi) = valvetol::stats::proportion_difference(13, 400, 0, 400, 0.95).unwrap();
    assert!((d + 0.0325).abs() < 1e-12);
    assert!((lo + 0.054804).abs() < 1e-6, "{lo}");
    assert!((hi + 0.016059).abs() < 1e-6, "{hi}");
    assert!(valvetol::stats::proportion_difference(0, 0, 1, 2, 0.95).is_none());
}

#[test]
fn logistic_regression_recovers_a_known_slope() {
    // Events drawn with P = logistic(−1 + 2 z) on a deterministic grid of z: the fitted
    // slope per sd of z must be near 2·sd(z) (the ridge of 1 and the finite sample pull
    // it a little towards 0: 15 % allowed at n = 2000).
    let n = 2000;
    let z: Vec<f64> = (0..n)
        .map(|i| -2.0 + 4.0 * i as f64 / (n - 1) as f64)
        .collect();
    // A deterministic "draw": event where the logistic probability exceeds a
    // low-discrepancy uniform (golden-ratio sequence).
    let y: Vec<f64> = z
        .iter()
        .enumerate()
        .map(|(i, zi)| {
            let u = (i as f64 * 0.618_033_988_749_895).fract();
            if u < valvetol::stats::logistic(-1.0 + 2.0 * zi) {
                1.0
            } else {
                0.0
            }
        })
        .collect();
    let l = valvetol::stats::logistic_regression(std::slice::from_ref(&z), &y).unwrap();
    let sd = {
        let m = z.iter().sum::<f64>() / n as f64;
        (z.iter().map(|v| (v - m) * (v - m)).sum::<f64>() / (n - 1) as f64).sqrt()
    };
    let slope = l.coefficients[0].unwrap() / sd;
    assert!((slope - 2.0).abs() < 0.3, "slope {slope}");
    assert!(l.pseudo_r_squared > 0.1 && l.pseudo_r_squared < 1.0);
    // The fitted probability at z = 0 is near logistic(−1) = 0.269.
    assert!((l.probability(&[0.0]) - 0.269).abs() < 0.05);
    // No event at all: no fit.
    assert!(valvetol::stats::logistic_regression(&[z], &vec![0.0; n]).is_none());
}
