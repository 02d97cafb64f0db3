//! Private numeric core: binomial probabilities and their inversion.
//!
//! statrs 0.18's `Beta::inverse_cdf` (AS 64/109 with a 140-term continued
//! fraction) loses accuracy from n ≈ 10⁶ and does not terminate for
//! `Beta(1, 10⁷)`, so the Clopper–Pearson bounds are computed here from the
//! binomial tail instead (the identity I_p(k+1, n−k) = P(X > k), X ~ Bin(n, p)):
//!
//! * the probability mass uses Loader's saddle-point form (Loader 2000,
//!   "Fast and accurate computation of binomial probabilities"; R's `dbinom`),
//!   accurate for any n up to 2⁵³;
//! * the tail is summed exactly term by term from the cut point outwards while
//!   the variance n·p·q ≤ [`EXACT_VARIANCE_LIMIT`] (at most ≈ 10 standard deviations
//!   of terms), beyond that the Peizer–Pratt normal approximation (Peizer & Pratt 1968,
//!   as given in Johnson, Kemp & Kotz, *Univariate Discrete Distributions*) is used,
//!   whose absolute error there is below 1e-10 (checked against the exact sum in the tests);
//! * bounds are inverted by bracketed bisection (geometric once the bracket is away
//!   from 0, so tiny probabilities keep their relative precision).

use std::f64::consts::PI;

/// Above this variance the tail is approximated (Peizer–Pratt) instead of summed.
pub(crate) const EXACT_VARIANCE_LIMIT: f64 = 1.0e6;

/// Stirling-formula error ln(n!) − ln(√(2πn) (n/e)ⁿ), n ≥ 1 (Loader 2000).
fn stirlerr(n: f64) -> f64 {
    const S0: f64 = 1.0 / 12.0;
    const S1: f64 = 1.0 / 360.0;
    const S2: f64 = 1.0 / 1260.0;
    const S3: f64 = 1.0 / 1680.0;
    const S4: f64 = 1.0 / 1188.0;
    if n <= 15.0 {
        // ln(n!) summed directly: exact to a few ulps for these small n.
        let mut ln_fact = 0.0;
        let mut i = 2.0;
        while i <= n {
            ln_fact += f64::ln(i);
            i += 1.0;
        }
        return ln_fact - (n + 0.5) * n.ln() + n - 0.5 * (2.0 * PI).ln();
    }
    let nn = n * n;
    if n > 500.0 {
        (S0 - S1 / nn) / n
    } else if n > 80.0 {
        (S0 - (S1 - S2 / nn) / nn) / n
    } else if n > 35.0 {
        (S0 - (S1 - (S2 - S3 / nn) / nn) / nn) / n
    } else {
        (S0 - (S1 - (S2 - (S3 - S4 / nn) / nn) / nn) / nn) / n
    }
}

/// Deviance term x ln(x/m) + m − x, computed without cancellation (Loader 2000).
fn bd0(x: f64, m: f64) -> f64 {
    if (x - m).abs() < 0.1 * (x + m) {
        let mut v = (x - m) / (x + m);
        let mut s = (x - m) * v;
        let mut ej = 2.0 * x * v;
        v *= v;
        for j in 1..1000 {
            ej *= v;
            let s1 = s + ej / f64::from(2 * j + 1);
            if s1 == s {
                return s1;
            }
            s = s1;
        }
        s
    } else {
        x * (x / m).ln() + m - x
    }
}

/// P(X = k) for X ~ Bin(n, p), 0 ≤ k ≤ n, 0 < p < 1.
pub(crate) fn pmf(k: u64, n: u64, p: f64) -> f64 {
    let q = 1.0 - p;
    let (kf, nf) = (k as f64, n as f64);
    if k == 0 {
        return (nf * (-p).ln_1p()).exp();
    }
    if k == n {
        return (nf * p.ln()).exp();
    }
    let lc =
        stirlerr(nf) - stirlerr(kf) - stirlerr(nf - kf) - bd0(kf, nf * p) - bd0(nf - kf, nf * q);
    let lf = (2.0 * PI).ln() + kf.ln() + (-kf / nf).ln_1p();
    (lc - 0.5 * lf).exp()
}

/// P(X ≤ k), X ~ Bin(n, p), by summing the shorter side of the tail exactly.
pub(crate) fn cdf_exact(k: u64, n: u64, p: f64) -> f64 {
    if k >= n || p <= 0.0 {
        return 1.0;
    }
    if p >= 1.0 {
        return 0.0;
    }
    let q = 1.0 - p;
    let ratio_down = q / p;
    let nf = n as f64;
    const MAX_TERMS: u64 = 50_000_000;
    if (k as f64) <= nf * p {
        // Terms decrease going down from k (k is at or below the mean).
        let mut t = pmf(k, n, p);
        let mut s = t;
        let mut j = k;
        let mut steps = 0;
        while j > 0 && steps < MAX_TERMS {
            let jf = j as f64;
            t *= jf / (nf - jf + 1.0) * ratio_down;
            s += t;
            if t <= s * 1e-17 {
                break;
            }
            j -= 1;
            steps += 1;
        }
        s.min(1.0)
    } else {
        // Upper tail P(X ≥ k+1): terms decrease going up from k+1 (past the mode).
        let mut j = k + 1;
        let mut t = pmf(j, n, p);
        let mut s = t;
        let mut steps = 0;
        while j < n && steps < MAX_TERMS {
            let jf = j as f64;
            t *= (nf - jf) / (jf + 1.0) / ratio_down;
            s += t;
            if t <= s * 1e-17 {
                break;
            }
            j += 1;
            steps += 1;
        }
        (1.0 - s).max(0.0)
    }
}

/// g(x) = (1 − x² + 2x ln x)/(1 − x)², g(1) = 0 (Peizer & Pratt 1968).
fn pp_g(x: f64) -> f64 {
    let e = x - 1.0;
    if e.abs() < 0.1 {
        // Series Σ_{j≥3} 2(−1)^j e^{j−2} / (j(j−1)); avoids the cancellation near 1.
        let mut sum = 0.0;
        let mut pow = e;
        for j in 3..40 {
            let jf = f64::from(j);
            let sign = if j % 2 == 0 { 1.0 } else { -1.0 };
            sum += sign * 2.0 * pow / (jf * (jf - 1.0));
            pow *= e;
        }
        sum
    } else if x <= 0.0 {
        1.0
    } else {
        (1.0 - x * x + 2.0 * x * x.ln()) / (e * e)
    }
}

/// Standard normal CDF.
pub(crate) fn phi(z: f64) -> f64 {
    0.5 * statrs::function::erf::erfc(-z / std::f64::consts::SQRT_2)
}

/// P(X ≤ k), Peizer–Pratt approximation; 0 ≤ k < n, 0 < p < 1.
pub(crate) fn cdf_peizer_pratt(k: u64, n: u64, p: f64) -> f64 {
    let q = 1.0 - p;
    let (kf, nf) = (k as f64, n as f64);
    let d = kf + 2.0 / 3.0 - (nf + 1.0 / 3.0) * p
        + 0.02 * (q / (kf + 1.0) - p / (nf - kf) + (q - 0.5) / (nf + 1.0));
    let s = kf + 0.5;
    let t = nf - kf - 0.5;
    let num = 1.0 + q * pp_g(s / (nf * p)) + p * pp_g(t / (nf * q));
    let z = d * (num / ((nf + 1.0 / 6.0) * p * q)).sqrt();
    phi(z)
}

/// P(X ≤ k), X ~ Bin(n, p): exact sum, or Peizer–Pratt when n·p·q is huge.
pub(crate) fn cdf(k: u64, n: u64, p: f64) -> f64 {
    if k >= n || p <= 0.0 {
        return 1.0;
    }
    if p >= 1.0 {
        return 0.0;
    }
    if k == 0 {
        return (n as f64 * (-p).ln_1p()).exp();
    }
    if k == n - 1 {
        return -(n as f64 * p.ln()).exp_m1();
    }
    let var = n as f64 * p * (1.0 - p);
    if var > EXACT_VARIANCE_LIMIT {
        cdf_peizer_pratt(k, n, p)
    } else {
        cdf_exact(k, n, p)
    }
}

/// Solves f(p) = target on (0, 1) for f decreasing in p, by bisection.
fn solve_decreasing(f: impl Fn(f64) -> f64, target: f64) -> f64 {
    let (mut lo, mut hi) = (0.0_f64, 1.0_f64);
    for _ in 0..400 {
        let mid = if lo > 0.0 && hi > 2.0 * lo {
            (lo * hi).sqrt()
        } else {
            0.5 * (lo + hi)
        };
        if mid <= lo || mid >= hi {
            break;
        }
        if f(mid) > target {
            lo = mid;
        } else {
            hi = mid;
        }
        if hi - lo <= 2.0 * f64::EPSILON * hi {
            break;
        }
    }
    0.5 * (lo + hi)
}

/// One-sided upper Clopper–Pearson bound: the p with P(X ≤ k; n, p) = 1 − c
/// (equivalently the Beta(k+1, n−k) quantile at c); 1 when k ≥ n. Requires n ≥ 1, 0 < c < 1.
pub(crate) fn cp_upper(k: u64, n: u64, c: f64) -> f64 {
    if k >= n {
        return 1.0;
    }
    let alpha = 1.0 - c;
    if k == 0 {
        // Closed form: (1 − p)ⁿ = α.
        return -(alpha.ln() / n as f64).exp_m1();
    }
    solve_decreasing(|p| cdf(k, n, p), alpha)
}

/// One-sided lower Clopper–Pearson bound: the p with P(X ≥ k; n, p) = 1 − c
/// (the Beta(k, n−k+1) quantile at 1 − c); 0 when k = 0. Requires n ≥ 1, 0 < c < 1.
pub(crate) fn cp_lower(k: u64, n: u64, c: f64) -> f64 {
    if k == 0 {
        return 0.0;
    }
    let alpha = 1.0 - c;
    if k >= n {
        // Closed form: pⁿ = α.
        return (alpha.ln() / n as f64).exp();
    }
    // P(X ≥ k) = 1 − P(X ≤ k−1) increases in p; solve P(X ≤ k−1) = c.
    solve_decreasing(|p| cdf(k - 1, n, p), c)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn pmf_matches_direct_product() {
        // Bin(20, 0.3) at 6: C(20,6) 0.3^6 0.7^14 = 38760 * 0.3^6 * 0.7^14.
        let direct = 38760.0 * 0.3_f64.powi(6) * 0.7_f64.powi(14);
        // Loader's form is accurate to a few ulps; 1e-13 relative leaves room.
        assert!((pmf(6, 20, 0.3) / direct - 1.0).abs() < 1e-13);
    }

    #[test]
    fn exact_cdf_sums_to_direct_values() {
        // P(X ≤ 2) for Bin(10, 0.5) = (1 + 10 + 45)/1024 exactly.
        assert!((cdf_exact(2, 10, 0.5) - 56.0 / 1024.0).abs() < 1e-15);
        // Upper-side branch: P(X ≤ 8) = 1 − (10 + 1)/1024.
        assert!((cdf_exact(8, 10, 0.5) - (1.0 - 11.0 / 1024.0)).abs() < 1e-15);
    }

    #[test]
    fn peizer_pratt_agrees_with_exact_sum_at_large_variance() {
        // At n·p·q ≈ 10⁶ (the switch-over) both are computable. Observed error is
        // ≤ 1.5e-11 there and shrinks with n·p·q; 1e-10 fails for any wrong term of
        // the formula (the plain normal limit is off by ~1e-4 here).
        for &(n, p) in &[(4_000_000_u64, 0.3), (40_000_000, 0.05), (10_000_000, 0.5)] {
            let sd = (n as f64 * p * (1.0 - p)).sqrt();
            for &z in &[-3.0, -1.645, 0.0, 1.0, 2.5] {
                let k = (n as f64 * p + z * sd).floor() as u64;
                let exact = cdf_exact(k, n, p);
                let approx = cdf_peizer_pratt(k, n, p);
                assert!(
                    (exact - approx).abs() < 1e-10,
                    "n={n} p={p} k={k}: exact {exact} vs PP {approx}"
                );
            }
        }
    }
}
