//! Monte-Carlo statistics against an exact probability (DESIGN §5): contact loss driven by
//! one normally distributed parameter through a known threshold.

mod common;

use statrs::distribution::{ContinuousCDF, Normal};

#[test]
fn contact_loss_probability_interval_covers_the_exact_value() {
    // At a fixed speed the follower jumps iff the spring preload is below the quasi-static
    // critical preload F_crit = max over the deceleration of (m_eff ω² (−h'') + H − k h).
    // With preload ~ N(mean, sd) the exact probability is Φ((F_crit − mean)/sd), at the
    // speed where a 150 N preload is critical (common::critical_speed).
    let (rpm, f_crit) = common::critical_speed();
    let (mean, sd) = (f_crit + 37.0, 50.0);
    // Truncated below at 1 N (a preload must be positive): the exact probability is the
    // truncated normal's, (Φ(z_c) − Φ(z_1)) / (1 − Φ(z_1)).
    let phi = |x: f64| Normal::new(0.0, 1.0).unwrap().cdf((x - mean) / sd);
    let exact = (phi(f_crit) - phi(1.0)) / (1.0 - phi(1.0));
    let text = common::stiff_direct_acting(
        &format!("{rpm}"),
        &format!("{{ mean = {mean}, sd = {sd}, lower = 1 }}"),
        "",
    )
    .replace("samples = 16", "samples = 400");
    let out = common::run(&text);
    let summary = valvetol::analysis::analyse(&out);
    let p = summary.speeds[0].metrics["cam_contact_loss"]
        .probability
        .clone()
        .expect("probability");
    // The exact 95 % Clopper–Pearson interval must cover the exact value. The dynamic
    // threshold differs from the quasi-static one by ~3 N (residual ringing of the stiff,
    // damped train; measured), moving the probability by ≈ φ(z)·3/50 ≈ 0.02, inside the
    // interval's ±0.04 half-width at n = 400.
    assert!(
        p.ci_low <= exact && exact <= p.ci_high,
        "exact {exact:.4} outside [{:.4}, {:.4}] (estimate {:.4}, {} of {})",
        p.ci_low,
        p.ci_high,
        p.estimate,
        p.events,
        p.n
    );
    assert!(p.events > 0 && p.events < p.n);
}
