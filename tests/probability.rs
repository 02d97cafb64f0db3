//! Monte-Carlo statistics against an exact probability (DESIGN §5): contact loss driven by
//! one normally distributed parameter through a known threshold.

mod common;

use std::f64::consts::PI;

use statrs::distribution::{ContinuousCDF, Normal};

#[test]
fn contact_loss_probability_interval_covers_the_exact_value() {
    // At a fixed speed the follower jumps iff the spring preload is below the quasi-static
    // critical preload F_crit = max over the deceleration of (m_eff ω² (−h'') + H − k h).
    // With preload ~ N(mean, sd) the exact probability is Φ((F_crit − mean)/sd).
    let critical_preload = |rpm: f64| {
        let w = rpm * 2.0 * PI / 60.0;
        let (lift, beta, k, hold, m_eff) = (8e-3, 70f64.to_radians(), 30e3, 2.0, 0.100);
        let mut f_crit = f64::NEG_INFINITY;
        for i in 1..20000 {
            let u = i as f64 / 20000.0;
            let h = lift * (u - (2.0 * PI * u).sin() / (2.0 * PI));
            let h2 = 2.0 * PI * lift / (beta * beta) * (2.0 * PI * u).sin();
            if h2 < 0.0 {
                f_crit = f_crit.max(m_eff * w * w * -h2 + hold - k * h);
            }
        }
        f_crit
    };
    // The speed at which a 150 N preload is critical (bisection).
    let (mut lo, mut hi) = (500.0, 20000.0);
    for _ in 0..60 {
        let mid = 0.5 * (lo + hi);
        if critical_preload(mid) < 150.0 {
            lo = mid;
        } else {
            hi = mid;
        }
    }
    let rpm = (0.5 * (lo + hi)).round();
    let f_crit = critical_preload(rpm);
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
