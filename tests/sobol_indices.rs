//! Sobol indices of the pick-freeze design against analytic values (src/stats/sobol.rs).
//!
//! These lived in the module's own tests; they draw the design's inputs with the
//! variants' uniform (`sampling::uniform`), a layer above the statistics, so they sit
//! here, where every layer is visible.

use valvetol::sampling::uniform;
use valvetol::stats::sobol_indices;

/// Ishigami function, a = 7, b = 0.1, on x ∈ [−π, π]³ (Ishigami & Homma 1990).
fn ishigami(x: [f64; 3]) -> f64 {
    x[0].sin() + 7.0 * x[1].sin().powi(2) + 0.1 * x[2].powi(4) * x[0].sin()
}

/// Runs the pick-freeze design of `n` rows of `f` on U(−π, π)^3.
fn design(n: u64, f: impl Fn([f64; 3]) -> f64) -> (Vec<f64>, Vec<f64>, Vec<Vec<f64>>) {
    let pi = std::f64::consts::PI;
    let row = |m: &str, j: u64| -> [f64; 3] {
        let u = |k: usize| -pi + 2.0 * pi * uniform(11, j, &format!("{m}.x{k}"));
        [u(0), u(1), u(2)]
    };
    let mut fa = Vec::new();
    let mut fb = Vec::new();
    let mut fab = vec![Vec::new(); 3];
    for j in 0..n {
        let (a, b) = (row("A", j), row("B", j));
        fa.push(f(a));
        fb.push(f(b));
        for (i, out) in fab.iter_mut().enumerate() {
            let mut x = a;
            x[i] = b[i];
            out.push(f(x));
        }
    }
    (fa, fb, fab)
}

#[test]
fn ishigami_indices_match_the_analytic_values() {
    // Analytic values (Saltelli et al. 2008, "Global sensitivity analysis: the primer",
    // §4.6; a = 7, b = 0.1).
    let s1 = [0.3139, 0.4424, 0.0];
    let st = [0.5576, 0.4424, 0.2437];
    // N = 2^14 base rows (5·N evaluations). The estimators' standard errors shrink as
    // 1/√N: at 2^13 the bootstrap gave 0.016 for S1 and ST1, so about 0.011 here. Each
    // estimate must lie within 4 of its bootstrap SE of the exact value (a Gaussian
    // error leaves that band with probability 6e-5), and every SE must be below 0.015,
    // so the band is at most ±0.06 and the test has teeth.
    let (fa, fb, fab) = design(1 << 14, ishigami);
    let r = sobol_indices(&fa, &fb, &fab, 0.95, 5).expect("indices");
    assert_eq!(r.rows, 1 << 14);
    // Var f = a²/8 + b π⁴/5 + b² π⁸/18 + 1/2 = 13.8446.
    assert!(
        (r.variance - 13.8446).abs() < 0.4,
        "variance {}",
        r.variance
    );
    for i in 0..3 {
        let x = &r.inputs[i];
        eprintln!(
            "x{}: S1 {:.4} ± {:.4} [{:.4}, {:.4}]  ST {:.4} ± {:.4} [{:.4}, {:.4}]",
            i + 1,
            x.first_order,
            x.first_order_se,
            x.first_order_interval.0,
            x.first_order_interval.1,
            x.total,
            x.total_se,
            x.total_interval.0,
            x.total_interval.1
        );
        assert!(x.first_order_se < 0.015 && x.total_se < 0.015, "{x:?}");
        assert!(
            (x.first_order - s1[i]).abs() < 4.0 * x.first_order_se,
            "S{}: {} vs {}",
            i + 1,
            x.first_order,
            s1[i]
        );
        assert!(
            (x.total - st[i]).abs() < 4.0 * x.total_se,
            "ST{}: {} vs {}",
            i + 1,
            x.total,
            st[i]
        );
        // The intervals hold the estimate.
        assert!(x.first_order_interval.0 <= x.first_order);
        assert!(x.first_order <= x.first_order_interval.1);
    }
}

#[test]
fn an_additive_model_has_equal_first_order_and_total_indices() {
    // f = x1 + 2 x2 + 3 x3 on U(−π, π)^3: S_i = S_Ti = c_i² / Σ c² = 1/14, 4/14, 9/14.
    // N = 2^11: the SEs are ≤ 0.03 here; 4 SE as above.
    let (fa, fb, fab) = design(1 << 11, |x| x[0] + 2.0 * x[1] + 3.0 * x[2]);
    let r = sobol_indices(&fa, &fb, &fab, 0.95, 5).expect("indices");
    for (i, c2) in [1.0, 4.0, 9.0].iter().enumerate() {
        let exact = c2 / 14.0;
        let x = &r.inputs[i];
        assert!(
            (x.first_order - exact).abs() < 4.0 * x.first_order_se,
            "{x:?}"
        );
        assert!((x.total - exact).abs() < 4.0 * x.total_se, "{x:?}");
    }
}

#[test]
fn degenerate_designs_give_none() {
    assert!(sobol_indices(&[1.0, 1.0], &[1.0, 1.0], &[vec![1.0, 1.0]], 0.95, 1).is_none());
    assert!(sobol_indices(&[1.0, 2.0], &[1.0], &[vec![1.0, 2.0]], 0.95, 1).is_none());
    assert!(sobol_indices(&[1.0, f64::NAN], &[2.0, 3.0], &[vec![1.0, 2.0]], 0.95, 1).is_none());
}
