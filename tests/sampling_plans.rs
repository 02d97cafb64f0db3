//! Sampling plans and correlated tolerances (`[study] sampling`, `[[correlation]]`):
//! Latin-hypercube strata each used once, scrambled Sobol and LHS beating independent
//! draws on the mean of a smooth function, every draw inside its support, copula rank
//! correlations as requested, and the plan recorded in `summary.json`. Draws only (no
//! integration) except the one recording test.

mod common;

use std::f64::consts::PI;

use valvetol::sampling::{self, Sampler};
use valvetol::study::{SamplingPlan, Study};

const PLANS: [&str; 3] = ["random", "lhs", "sobol"];

/// The test train with five scattered parameters of four shapes: valve mass (drawing
/// form, truncated at ±tol), spring rate (uniform), preload (normal, truncated below),
/// the cam contact's stiffness (normal) and the seat's (triangular).
fn five_tolerances(plan: &str, samples: u64, seed: u64, extra: &str) -> String {
    common::stiff_direct_acting("1000", "{ mean = 200, sd = 20, lower = 150 }", extra)
        .replace(
            "samples = 16\nseed = 7",
            &format!("samples = {samples}\nseed = {seed}\nsampling = \"{plan}\""),
        )
        .replace("mass_g = 60", "mass_g = { nominal = 60, tol = 3 }")
        .replace(
            "rate_n_per_mm = 30",
            "rate_n_per_mm = { min = 27, max = 33 }",
        )
        .replacen(
            "stiffness_n_per_mm = 1e6",
            "stiffness_n_per_mm = { mean = 1e6, sd = 5e4 }",
            1,
        )
        .replace(
            "stiffness_n_per_mm = 1e5",
            "stiffness_n_per_mm = { min = 0.8e5, mode = 1e5, max = 1.3e5 }",
        )
}

fn study(plan: &str, samples: u64, seed: u64, extra: &str) -> Study {
    common::parse(&five_tolerances(plan, samples, seed, extra))
}

#[test]
fn latin_hypercube_uses_each_stratum_exactly_once_in_every_dimension() {
    // The plan's uniforms themselves (no round trip through a CDF): variant i's uniform
    // in dimension d lies in stratum floor(u·N), and over i = 0..N each stratum appears
    // once. N = 97 (prime, not a power of two) and 256, with the two phase dimensions.
    for n in [97u64, 256] {
        let s = study("lhs", n, 11, "");
        let tols = s.tolerances();
        assert_eq!(tols.len(), 5);
        let mut names: Vec<String> = tols.iter().map(|t| t.path.clone()).collect();
        names.push(sampling::ECCENTRICITY_PHASE.into());
        names.push(sampling::PROFILE_PHASE.into());
        for (d, name) in names.iter().enumerate() {
            let mut count = vec![0u32; n as usize];
            for i in 0..n {
                let u = sampling::plan_uniform(SamplingPlan::Lhs, s.seed, n, i, d, name);
                assert!(u > 0.0 && u < 1.0, "{name}: u = {u}");
                count[(u * n as f64) as usize] += 1;
            }
            assert!(
                count.iter().all(|c| *c == 1),
                "N = {n}, {name}: strata counts {count:?}"
            );
        }
        // The same strata seen through the drawn values of a uniform parameter (rate
        // 27…33: u = (x − 27)/6, exact to ~1e-15, far from the 1/N stratum width
        // except within 1e-13 of a border — none of these draws is, checked here).
        let sampler = Sampler::new(&s, &tols);
        let rate = tols
            .iter()
            .position(|t| t.path == "valve_spring.rate_n_per_mm")
            .unwrap();
        let mut count = vec![0u32; n as usize];
        for i in 0..n {
            let u = (sampler.draw(i).values[rate] - 27.0) / 6.0;
            let k = u * n as f64;
            assert!((k - k.round()).abs() > 1e-9, "draw {i} on a stratum border");
            count[k as usize] += 1;
        }
        assert!(count.iter().all(|c| *c == 1), "N = {n}, rate values");
    }
}

#[test]
fn a_variant_is_drawn_alone_the_same_as_in_a_run() {
    // Stateless plans: drawing indices in reverse, or one alone, gives the same bits.
    for plan in PLANS {
        let s = study(plan, 50, 3, "");
        let t = s.tolerances();
        let sampler = Sampler::new(&s, &t);
        let forward: Vec<_> = (0..50).map(|i| sampler.draw(i)).collect();
        for i in (0..50).rev() {
            assert_eq!(
                sampling::draw(&s, &t, i),
                forward[i as usize],
                "{plan} #{i}"
            );
        }
    }
}

#[test]
fn draws_lie_in_their_support_under_every_plan() {
    for plan in PLANS {
        for extra in ["", CORRELATED] {
            let s = study(plan, 300, 5, extra);
            let tols = s.tolerances();
            let sampler = Sampler::new(&s, &tols);
            for i in 0..300 {
                let d = sampler.draw(i);
                for (t, x) in tols.iter().zip(&d.values) {
                    let (lo, hi) = t.param.support();
                    assert!(
                        x.is_finite() && *x >= lo && *x <= hi,
                        "{plan} {}: {x}",
                        t.path
                    );
                }
                for ph in [d.eccentricity_phase, d.profile_phase] {
                    assert!((0.0..2.0 * PI).contains(&ph), "{plan}: phase {ph}");
                }
                assert_eq!(d.weight, 1.0);
            }
        }
    }
}

#[test]
fn lhs_and_sobol_estimate_a_smooth_mean_better_than_random_draws() {
    // g = Σ cᵢ uᵢ² + u₀u₁ + exp(u₂) with uᵢ = Fᵢ(xᵢ) the drawn value's own (truncated)
    // CDF, uniform under the tolerances: E[g] = Σcᵢ/3 + 1/4 + (e − 1) exactly. Its
    // variance is almost all additive (the only interaction, (u₀−½)(u₁−½), has variance
    // 1/144 against ≈ 0.37 in all), which LHS removes (Stein 1987) and scrambled Sobol
    // integrates at O(N^-1.5) (Owen 1997). The RMS error over 24 seeds at N = 64 is
    // expected ≈ 0.14× random's for LHS and smaller for Sobol; the assertion asks for
    // 0.5×, which leaves room for the ±15 % scatter of an RMS from 24 replicates
    // (1/√(2·24)) many times over.
    let c = [1.0, 0.7, 0.4, 1.3, 0.9];
    let exact = c.iter().sum::<f64>() / 3.0 + 0.25 + (std::f64::consts::E - 1.0);
    let n = 64u64;
    let mut rms = Vec::new();
    for plan in PLANS {
        let mut sq = 0.0;
        let seeds = 24;
        for seed in 0..seeds {
            let s = study(plan, n, 1000 + seed, "");
            let tols = s.tolerances();
            let sampler = Sampler::new(&s, &tols);
            let mean = (0..n)
                .map(|i| {
                    let d = sampler.draw(i);
                    let u: Vec<f64> = tols
                        .iter()
                        .zip(&d.values)
                        .map(|(t, x)| t.param.probability_below(*x))
                        .collect();
                    c.iter().zip(&u).map(|(c, u)| c * u * u).sum::<f64>() + u[0] * u[1] + u[2].exp()
                })
                .sum::<f64>()
                / n as f64;
            sq += (mean - exact).powi(2);
        }
        rms.push((sq / seeds as f64).sqrt());
    }
    eprintln!(
        "RMS error of the mean at N = {n}: random {:.2e}, lhs {:.2e}, sobol {:.2e}",
        rms[0], rms[1], rms[2]
    );
    assert!(rms[1] < 0.5 * rms[0], "lhs {} vs random {}", rms[1], rms[0]);
    assert!(
        rms[2] < 0.5 * rms[0],
        "sobol {} vs random {}",
        rms[2],
        rms[0]
    );
}

/// Two stiffnesses from one batch of material (normal scores correlated 0.8), and the
/// valve mass with the spring rate (−0.5).
const CORRELATED: &str = r#"
[[correlation]]
params = ["cam_contact.stiffness_n_per_mm", "seat.stiffness_n_per_mm"]
matrix = [[1, 0.8], [0.8, 1]]

[[correlation]]
params = ["valve.mass_g", "valve_spring.rate_n_per_mm"]
coefficient = -0.5
"#;

#[test]
fn correlated_pairs_have_the_requested_rank_correlation_under_every_plan() {
    // A Gaussian copula with normal-score correlation ρ gives Spearman's
    // ρ_s = (6/π)·asin(ρ/2) whatever the marginals: 0.7859 for 0.8, −0.4826 for −0.5.
    // At N = 2000 the sd of a sample Spearman coefficient is about
    // (1 − ρ_s²)·√(1.06/(N − 3)) ≤ 0.023·(1 − ρ_s²) (Fieller, Hartley & Pearson 1957):
    // 0.009 and 0.018; a tolerance of 0.05 is ≥ 2.8 of them for the weaker pair and
    // > 5 for the stronger, while a copula left out (ρ_s = 0) fails by 10 sd or more.
    let n = 2000u64;
    let rho_s = |rho: f64| 6.0 / PI * (rho / 2.0).asin();
    for plan in PLANS {
        let s = study(plan, n, 21, CORRELATED);
        let tols = s.tolerances();
        let sampler = Sampler::new(&s, &tols);
        let draws: Vec<_> = (0..n).map(|i| sampler.draw(i)).collect();
        let col = |p: &str| {
            let k = tols.iter().position(|t| t.path == p).unwrap();
            draws.iter().map(|d| d.values[k]).collect::<Vec<f64>>()
        };
        for (a, b, rho) in [
            (
                "cam_contact.stiffness_n_per_mm",
                "seat.stiffness_n_per_mm",
                0.8,
            ),
            ("valve.mass_g", "valve_spring.rate_n_per_mm", -0.5),
        ] {
            let got = valvetol::stats::spearman(&col(a), &col(b)).unwrap();
            eprintln!(
                "{plan}: {a} ~ {b}: Spearman {got:.4}, expected {:.4}",
                rho_s(rho)
            );
            assert!(
                (got - rho_s(rho)).abs() < 0.05,
                "{plan}: {got} vs {}",
                rho_s(rho)
            );
        }
        // Uncorrelated pairs stay so (sd of ρ_s at N = 2000 ≈ 0.022; 0.1 is 4.5 sd).
        let free = valvetol::stats::spearman(
            &col("valve_spring.preload_n"),
            &col("cam_contact.stiffness_n_per_mm"),
        )
        .unwrap();
        assert!(free.abs() < 0.1, "{plan}: uncorrelated pair {free}");
    }
}

#[test]
fn the_first_parameter_of_a_group_keeps_its_latin_hypercube_strata() {
    // L is lower-triangular with L₀₀ = 1, so the group's first score is unchanged: its
    // strata stay one per variant (the others' are mixed by the copula).
    let n = 128u64;
    let s = study("lhs", n, 9, CORRELATED);
    let tols = s.tolerances();
    let sampler = Sampler::new(&s, &tols);
    let k = tols
        .iter()
        .position(|t| t.path == "cam_contact.stiffness_n_per_mm")
        .unwrap();
    let mut count = vec![0u32; n as usize];
    for i in 0..n {
        let x = sampler.draw(i).values[k];
        // u from the normal CDF: round trip error ~1e-15, strata 1/128 wide.
        let u = tols[k].param.probability_below(x);
        count[((u * n as f64) as usize).min(n as usize - 1)] += 1;
    }
    assert!(count.iter().all(|c| *c == 1), "{count:?}");
}

#[test]
fn the_plan_is_recorded_in_summary_json() {
    let text = five_tolerances("lhs", 4, 2, CORRELATED);
    let out = common::run(&text);
    let summary = valvetol::analysis::analyse(&out);
    let json = valvetol::report::summary_json(&out, &summary, "test");
    let plan = &json["sampling"];
    assert_eq!(plan["plan"], "lhs");
    assert_eq!(plan["plan_samples"], 4);
    assert_eq!(plan["seed"], 2);
    assert_eq!(plan["weighted"], false);
    // 5 tolerances + 2 phases, in the documented order.
    let dims = plan["dimensions"].as_array().unwrap();
    assert_eq!(dims.len(), 7);
    assert_eq!(dims[5], sampling::ECCENTRICITY_PHASE);
    assert_eq!(plan["correlations"][0]["matrix"][0][1], 0.8);
    assert_eq!(plan["correlations"][1]["matrix"][1][0], -0.5);
}

#[test]
fn random_plan_is_the_default_and_draws_as_before() {
    // `sampling = "random"` and no key give the same bits, and those are the plain
    // counter-based draws F⁻¹(uniform(seed, i, name)) (what every earlier run drew).
    let with_key = study("random", 20, 4, "");
    let without =
        common::parse(&five_tolerances("random", 20, 4, "").replace("sampling = \"random\"\n", ""));
    assert_eq!(without.design.plan, SamplingPlan::Random);
    let t = with_key.tolerances();
    for i in 0..20 {
        let d = sampling::draw(&with_key, &t, i);
        assert_eq!(d, sampling::draw(&without, &t, i));
        for (tol, x) in t.iter().zip(&d.values) {
            let u = sampling::uniform(4, i, &tol.path);
            assert_eq!(x.to_bits(), tol.param.quantile(u).to_bits());
        }
    }
}

#[test]
fn sobol_refuses_more_dimensions_than_it_has() {
    // 256 dimensions in sobol_burley: 254 tolerances + 2 phases fit, 255 do not, and the
    // message says how many were needed and what to use instead.
    use valvetol::study::design::check_dimensions;
    assert!(check_dimensions(SamplingPlan::Sobol, 254).is_ok());
    let e = check_dimensions(SamplingPlan::Sobol, 255).unwrap_err();
    assert!(
        e.contains("at most 256") && e.contains("257") && e.contains("lhs"),
        "{e}"
    );
    assert!(check_dimensions(SamplingPlan::Lhs, 10_000).is_ok());
}
