//! Cam lift laws, ramps, lift tables and contact geometry (src/model/cam.rs, with the
//! lift table's spline in src/study/lift_table.rs).

use std::f64::consts::{PI, TAU};
use valvetol::model::cam::{
    flat_follower_curvature_radius, roller_curvature_radius, roller_pressure_angle, CamError,
    CamPoint, CamProfile, EventCam, LiftLaw, LiftTable, LiftTableError, Ramp, RAMP_BLEND_FRACTION,
};

const EPS: f64 = f64::EPSILON;

fn deg(d: f64) -> f64 {
    d.to_radians()
}

/// Seed paper 000, table 1: dwell 0–90°, rise 90–180°, return 180–270°, 6 mm.
fn seed000(law: LiftLaw) -> EventCam {
    EventCam::new(law, deg(90.0), deg(90.0), 0.0, deg(90.0), 6e-3).unwrap()
}

const RAMP_OPEN: Ramp = Ramp {
    height_m: 0.25e-3,
    duration_rad: 30.0 * PI / 180.0,
};
const RAMP_CLOSE: Ramp = Ramp {
    height_m: 0.30e-3,
    duration_rad: 35.0 * PI / 180.0,
};

/// A realistic valve cam with both ramps: open 60°, ramps 0.25 mm / 30° and 0.30 mm / 35°,
/// rise 70°, dwell 10°, return 75°, 9 mm total lift.
fn ramp_cam(law: LiftLaw) -> EventCam {
    EventCam::new(law, deg(60.0), deg(70.0), deg(10.0), deg(75.0), 9e-3)
        .unwrap()
        .with_ramps(Some(RAMP_OPEN), Some(RAMP_CLOSE))
        .unwrap()
}

/// Segment boundaries of `ramp_cam`, computed here from the documented layout (blend of
/// width RAMP_BLEND_FRACTION × duration centred on the nominal ramp start / end).
fn ramp_cam_boundaries() -> Vec<f64> {
    let bo = RAMP_BLEND_FRACTION * RAMP_OPEN.duration_rad;
    let bc = RAMP_BLEND_FRACTION * RAMP_CLOSE.duration_rad;
    let open = deg(60.0);
    let rise_start = open + RAMP_OPEN.duration_rad;
    let rise_end = rise_start + deg(70.0);
    let ret_start = rise_end + deg(10.0);
    let ret_end = ret_start + deg(75.0);
    let close = ret_end + RAMP_CLOSE.duration_rad;
    vec![
        open - bo / 2.0,
        open + bo / 2.0,
        rise_start,
        rise_end,
        ret_start,
        ret_end,
        close - bc / 2.0,
        close + bc / 2.0,
    ]
}

/// Upper bounds M[k] of |d^k h / dθ^k|, k = 0..=5, for `ramp_cam`, from the closed forms:
/// blends: d_k = v b^{1-k} g^{(k-1)}(t) with max|g|, |g'|, |g''|, |g'''|, |g''''| =
/// 1, 1.875, 10/√3, 60, 360; laws: d_k = s^{(k)}(u)/β^k with s = V q + c cyc (cycloidal,
/// |q'|..|q''''| ≤ 1, 1.5, 6, 12; |cyc^{(k)}| ≤ 2, 2π, 4π², 8π³, 16π⁴) or H P + V R (3-4-5,
/// |P^{(k)}| ≤ 1.875, 10/√3, 60, 360, 720; |R^{(k)}| bounded by the sums of |coefficients|
/// 66, 192, 408, 552, 360).
fn ramp_cam_bounds(law: LiftLaw) -> [f64; 6] {
    let g = [1.0, 1.875, 10.0 / 3f64.sqrt(), 60.0, 360.0];
    let mut m: [f64; 6] = [9e-3, 0.0, 0.0, 0.0, 0.0, 0.0];
    for ramp in [RAMP_OPEN, RAMP_CLOSE] {
        let v = ramp.height_m / ramp.duration_rad;
        let b = RAMP_BLEND_FRACTION * ramp.duration_rad;
        for k in 1..=5 {
            m[k] = m[k].max(v * b.powi(1 - k as i32) * g[k - 1]);
        }
    }
    for (ramp, beta) in [(RAMP_OPEN, deg(70.0)), (RAMP_CLOSE, deg(75.0))] {
        let big_v = ramp.height_m / ramp.duration_rad * beta;
        let h = 9e-3 - ramp.height_m;
        for k in 1..=5 {
            let s = match law {
                LiftLaw::Cycloidal => {
                    let q = [1.0, 1.5, 6.0, 12.0, 0.0][k - 1];
                    let cyc = [2.0, TAU, TAU.powi(2), TAU.powi(3), TAU.powi(4)][k - 1];
                    big_v * q + (h - big_v / 2.0).abs() * cyc
                }
                LiftLaw::Polynomial345 => {
                    let p = [1.875, 10.0 / 3f64.sqrt(), 60.0, 360.0, 720.0][k - 1];
                    let r = [66.0, 192.0, 408.0, 552.0, 360.0][k - 1];
                    h * p + big_v * r
                }
            };
            m[k] = m[k].max(s / beta.powi(k as i32));
        }
    }
    m
}

fn component(p: &CamPoint, k: usize) -> f64 {
    [p.lift, p.d1, p.d2, p.d3][k]
}

// ---------------------------------------------------------------------------------------
// Closed forms without ramps
// ---------------------------------------------------------------------------------------

#[test]
fn cycloidal_seed000_peak_acceleration_matches_closed_form() {
    let cam = CamProfile::Event(seed000(LiftLaw::Cycloidal));
    let beta = PI / 2.0;
    let h = 6e-3;
    // Rise: d2 = 2πh/β² sin(2πu), maximum at u = 1/4, i.e. θ = 90° + β/4.
    let peak = cam.evaluate(deg(90.0) + beta / 4.0).d2;
    let expected = TAU * h / (beta * beta);
    // Closed form evaluated at its maximum: only rounding of θ → u (≈1e-16) and of the
    // products remains; the sine is flat at its maximum, so 1e-9 relative is very loose
    // against rounding and very tight against any wrong law or scaling.
    assert!(
        ((peak - expected) / expected).abs() < 1e-9,
        "peak acceleration {peak} vs 2πh/β² = {expected}"
    );
    // Return: most negative acceleration at 180° + β/4 is −2πh/β² too.
    let neg = cam.evaluate(deg(180.0) + beta / 4.0).d2;
    assert!(((neg + expected) / expected).abs() < 1e-9, "{neg}");
    // No sampled acceleration exceeds it (would reveal a scaling error elsewhere on the
    // rise); 1e-12 relative allows rounding only.
    for i in 0..=3600 {
        let a = cam.evaluate(deg(i as f64 * 0.1)).d2.abs();
        assert!(a <= expected * (1.0 + 1e-12), "at {}°: {a}", i as f64 * 0.1);
    }
}

#[test]
fn cycloidal_seed000_max_lift_and_zero_end_conditions() {
    let cam = CamProfile::Event(seed000(LiftLaw::Cycloidal));
    // At 180° the cycloid reaches h exactly; 1e-15 m is a few ulps of 6 mm.
    let top = cam.evaluate(PI);
    assert!((top.lift - 6e-3).abs() < 1e-15, "{}", top.lift);
    assert!((cam.max_lift() - 6e-3).abs() < 1e-18);
    // Velocity and acceleration vanish at both ends of the event and at the top:
    // 1e-12 (m/rad, m/rad²) is rounding of terms of size ~1e-2 (plus u ≈ 1 − 1e-16).
    for a in [90.0, 180.0, 270.0] {
        for th in [deg(a) - 1e-13, deg(a), deg(a) + 1e-13] {
            let p = cam.evaluate(th);
            assert!(p.d1.abs() < 1e-12, "d1 {} at {a}°", p.d1);
            assert!(p.d2.abs() < 1e-12, "d2 {} at {a}°", p.d2);
        }
    }
    // Base circle: exactly zero.
    for a in [0.0, 45.0, 89.9, 270.1, 359.9] {
        assert_eq!(cam.evaluate(deg(a)), CamPoint::default(), "at {a}°");
    }
    assert_eq!(cam.event_threshold(), 0.0);
    let (o, c) = cam.event_window();
    // Window of a rampless cam = nominal angles; 1e-15 rad is rounding of the sums.
    assert!(
        (o - PI / 2.0).abs() < 1e-15 && (c - 1.5 * PI).abs() < 1e-15,
        "{o} {c}"
    );
}

#[test]
fn rampless_laws_are_exactly_the_plain_closed_forms() {
    let h = 6e-3;
    let beta = PI / 2.0;
    let cyc = seed000(LiftLaw::Cycloidal);
    let p345 = seed000(LiftLaw::Polynomial345);
    for i in 0..=200 {
        let u = i as f64 / 200.0;
        let th = deg(90.0) + u * beta;
        let c = cyc.evaluate(th);
        let ec = h * (u - (TAU * u).sin() / TAU);
        let p = p345.evaluate(th);
        let ep = h * (10.0 * u.powi(3) - 15.0 * u.powi(4) + 6.0 * u.powi(5));
        // Same formulas up to the rounding of θ → u (|h'| ≤ 2h/β ≈ 8e-3 m/rad times a few
        // 1e-16 rad) and of the products: 1e-17 m would already be too tight, 1e-16 m is
        // still 1e-14 relative to the lift — no other law can pass.
        assert!((c.lift - ec).abs() < 1e-16, "cyc u={u}: {} vs {ec}", c.lift);
        assert!((p.lift - ep).abs() < 1e-16, "345 u={u}: {} vs {ep}", p.lift);
    }
}

#[test]
fn polynomial345_boundary_conditions_and_peaks() {
    let cam = CamProfile::Event(seed000(LiftLaw::Polynomial345));
    let h = 6e-3;
    let beta = PI / 2.0;
    // s, s', s'' at both ends of the rise and of the return. Rounding only: 1e-15 m for
    // lift (ulps of 6 mm), 1e-12 for derivatives (terms ~1e-2 cancelling).
    for (a, lift) in [(90.0, 0.0), (180.0, h), (270.0, 0.0)] {
        for th in [deg(a) - 1e-13, deg(a) + 1e-13] {
            let p = cam.evaluate(th);
            assert!((p.lift - lift).abs() < 1e-15, "lift {} at {a}°", p.lift);
            assert!(p.d1.abs() < 1e-12, "d1 {} at {a}°", p.d1);
            assert!(p.d2.abs() < 1e-12, "d2 {} at {a}°", p.d2);
        }
    }
    // Peak velocity 15h/(8β) at mid-rise (u = 1/2 is a maximum of P', flat there).
    let v = cam.evaluate(deg(135.0)).d1;
    let ev = 15.0 * h / (8.0 * beta);
    assert!(((v - ev) / ev).abs() < 1e-9, "{v} vs {ev}");
    // Mid-return: −15h/(8β).
    let vr = cam.evaluate(deg(225.0)).d1;
    assert!(((vr + ev) / ev).abs() < 1e-9, "{vr}");
    // Peak acceleration (10/√3) h/β² at u = (1 − 1/√3)/2 (derived: P'' = 60u(1−u)(1−2u)).
    let u = (1.0 - 1.0 / 3f64.sqrt()) / 2.0;
    let a = cam.evaluate(deg(90.0) + u * beta).d2;
    let ea = 10.0 / 3f64.sqrt() * h / (beta * beta);
    assert!(((a - ea) / ea).abs() < 1e-9, "{a} vs {ea}");
    // Jerk at the rise start is 60h/β³ (the law's d3 is reported correctly).
    let j = cam.evaluate(deg(90.0) + 1e-12).d3;
    let ej = 60.0 * h / beta.powi(3);
    // d3 changes by 360h/β⁴ per unit u: over 1e-12 rad that is ~1e-9 relative.
    assert!(((j - ej) / ej).abs() < 1e-8, "{j} vs {ej}");
}

// ---------------------------------------------------------------------------------------
// Ramps
// ---------------------------------------------------------------------------------------

#[test]
fn ramps_have_constant_velocity_and_reach_their_height() {
    for law in [LiftLaw::Cycloidal, LiftLaw::Polynomial345] {
        let cam = ramp_cam(law);
        let vo = RAMP_OPEN.height_m / RAMP_OPEN.duration_rad;
        let vc = RAMP_CLOSE.height_m / RAMP_CLOSE.duration_rad;
        let open = deg(60.0);
        let close = deg(60.0 + 30.0 + 70.0 + 10.0 + 75.0 + 35.0);
        // Middle of the ramps: the velocity is the design value height/duration. The
        // straight part is exact (d1 = v), so 1e-9 relative only forgives rounding.
        let p = cam.evaluate(open + RAMP_OPEN.duration_rad / 2.0);
        assert!(
            ((p.d1 - vo) / vo).abs() < 1e-9,
            "{law:?} opening {} vs {vo}",
            p.d1
        );
        assert!(p.d2.abs() < 1e-15);
        let p = cam.evaluate(close - RAMP_CLOSE.duration_rad / 2.0);
        assert!(
            ((p.d1 + vc) / vc).abs() < 1e-9,
            "{law:?} closing {} vs {vc}",
            p.d1
        );
        // The whole straight part (after the blend) runs at that velocity and lies on
        // the line v·(θ − open): lift error 1e-15 m is rounding of v·Δθ.
        let bo = RAMP_BLEND_FRACTION * RAMP_OPEN.duration_rad;
        for i in 0..=100 {
            let th = open
                + bo / 2.0
                + 1e-9
                + (RAMP_OPEN.duration_rad - bo / 2.0 - 2e-9) * i as f64 / 100.0;
            let p = cam.evaluate(th);
            assert!(((p.d1 - vo) / vo).abs() < 1e-9, "{law:?} at {th}: {}", p.d1);
            assert!((p.lift - vo * (th - open)).abs() < 1e-15, "{law:?} at {th}");
        }
        // At the nominal opening angle the centred blend has lifted v·b·G(1/2) = 5·v·b/64
        // (documented price of the exact ramp velocity): rounding 1e-15 m.
        let at_open = cam.evaluate(open).lift;
        assert!(
            (at_open - 5.0 / 64.0 * vo * bo).abs() < 1e-15,
            "{law:?}: {at_open}"
        );
        // Ramp heights reached exactly at the nominal ramp ends (rounding: 1e-15 m).
        let end_open = cam.evaluate(open + RAMP_OPEN.duration_rad);
        assert!(
            (end_open.lift - RAMP_OPEN.height_m).abs() < 1e-15,
            "{}",
            end_open.lift
        );
        let start_close = cam.evaluate(close - RAMP_CLOSE.duration_rad);
        assert!((start_close.lift - RAMP_CLOSE.height_m).abs() < 1e-15);
        // Base circle outside the blends.
        let w = cam_window(&cam);
        assert_eq!(cam.evaluate(w.0 - 1e-9), CamPoint::default());
        assert_eq!(cam.evaluate(w.1 + 1e-9), CamPoint::default());
        // The lift never exceeds the total lift and never goes negative (monotone rise
        // and return): rounding allowance 1e-15 m.
        for i in 0..=36000 {
            let p = cam.evaluate(deg(i as f64 * 0.01));
            assert!(
                p.lift >= -1e-15 && p.lift <= 9e-3 + 1e-15,
                "{law:?} {i}: {}",
                p.lift
            );
        }
        let profile = CamProfile::Event(cam);
        assert_eq!(profile.event_threshold(), RAMP_OPEN.height_m);
        assert_eq!(profile.max_lift(), 9e-3);
    }
}

fn cam_window(cam: &EventCam) -> (f64, f64) {
    CamProfile::Event(cam.clone()).event_window()
}

#[test]
fn event_window_includes_the_ramp_blends_and_wraps() {
    let b = ramp_cam_boundaries();
    let (o, c) = cam_window(&ramp_cam(LiftLaw::Cycloidal));
    // Same sums in another order: 1e-14 rad.
    assert!(
        (o - b[0]).abs() < 1e-14 && (c - b[7]).abs() < 1e-14,
        "{o} {c} vs {b:?}"
    );
    // Opening at 350° with a ramp: open wrapped to [0, 2π), close beyond 2π.
    let cam = EventCam::new(
        LiftLaw::Polynomial345,
        deg(350.0),
        deg(60.0),
        0.0,
        deg(60.0),
        8e-3,
    )
    .unwrap()
    .with_ramps(Some(RAMP_OPEN), None)
    .unwrap();
    let (o, c) = cam_window(&cam);
    let bo = RAMP_BLEND_FRACTION * RAMP_OPEN.duration_rad;
    assert!((o - (deg(350.0) - bo / 2.0)).abs() < 1e-13, "{o}");
    assert!(
        (c - (o + bo / 2.0 + deg(30.0 + 120.0))).abs() < 1e-13,
        "{c}"
    );
    assert!(c > TAU && c <= o + TAU);
    // Ramp opening at 0: the blend starts before 0, reported as 2π − b/2.
    let cam = EventCam::new(LiftLaw::Cycloidal, 0.0, deg(60.0), 0.0, deg(60.0), 8e-3)
        .unwrap()
        .with_ramps(Some(RAMP_OPEN), None)
        .unwrap();
    let (o, _) = cam_window(&cam);
    assert!((o - (TAU - bo / 2.0)).abs() < 1e-13, "{o}");
    // Lift right after `o` is non-zero and the point just before is base circle.
    assert!(cam.evaluate(o + 1e-3).lift > 0.0);
    assert_eq!(cam.evaluate(o - 1e-3).lift, 0.0);
}

#[test]
fn derivatives_agree_with_central_finite_differences() {
    // Central difference (f(θ+δ) − f(θ−δ))/2δ differs from f'(θ) by at most δ²/6·max|f'''|
    // on a smooth segment, plus rounding ≈ (|f| ε + |f'| |θ| ε)/δ. With δ = 1e-5 rad and
    // the analytic derivative bounds M of the cam, that is the tolerance used; points are
    // kept 3δ away from segment boundaries, where d3 (and so the next derivatives) jump.
    let delta = 1e-5;
    for law in [LiftLaw::Cycloidal, LiftLaw::Polynomial345] {
        let cam = ramp_cam(law);
        let m = ramp_cam_bounds(law);
        let bounds = ramp_cam_boundaries();
        let mut angles: Vec<f64> = (0..2000)
            .map(|i| TAU * (i as f64 + 0.37) / 2000.0)
            .collect();
        // Points inside both blends (t = 0.1 … 0.9) and the straight ramp parts.
        for (s, e) in [
            (bounds[0], bounds[1]),
            (bounds[6], bounds[7]),
            (bounds[1], bounds[2]),
            (bounds[5], bounds[6]),
        ] {
            for t in [0.1, 0.3, 0.5, 0.7, 0.9] {
                angles.push(s + t * (e - s));
            }
        }
        let mut checked = 0;
        for &th in &angles {
            if bounds.iter().any(|b| (th - b).abs() < 3.0 * delta) {
                continue;
            }
            let p = cam.evaluate(th);
            let lo = cam.evaluate(th - delta);
            let hi = cam.evaluate(th + delta);
            for k in 0..3 {
                let fd = (component(&hi, k) - component(&lo, k)) / (2.0 * delta);
                let exact = component(&p, k + 1);
                let tol = delta * delta / 6.0 * m[k + 3]
                    + 16.0 * EPS * (m[k] + 2.0 * TAU * m[k + 1]) / delta;
                assert!(
                    (fd - exact).abs() <= tol,
                    "{law:?} θ = {th}: d/dθ of derivative {k}: fd {fd} vs {exact} (tol {tol})"
                );
            }
            checked += 1;
        }
        assert!(checked > 1900, "{checked}");
    }
}

#[test]
fn lift_velocity_acceleration_continuous_across_segment_boundaries() {
    // |f(b+ε) − f(b−ε)| ≤ 2ε·max|f'| for a continuous f with bounded slope; with ε = 1e-9
    // rad and the analytic bounds M, plus rounding 16ε_mach(M_k + 2π M_{k+1}).
    // A true discontinuity (e.g. a ramp 1 % off its height, or an acceleration jump of
    // 1e-6 m/rad²) would exceed this by orders of magnitude.
    let e = 1e-9;
    // The bounds below need a blend of finite width (design: 15–25 % of the ramp).
    assert!((0.15..=0.25).contains(&RAMP_BLEND_FRACTION));
    for law in [LiftLaw::Cycloidal, LiftLaw::Polynomial345] {
        let cam = ramp_cam(law);
        let m = ramp_cam_bounds(law);
        for &b in &ramp_cam_boundaries() {
            let lo = cam.evaluate(b - e);
            let hi = cam.evaluate(b + e);
            for k in 0..3 {
                let jump = (component(&hi, k) - component(&lo, k)).abs();
                let tol = 2.0 * e * m[k + 1] + 16.0 * EPS * (m[k] + TAU * m[k + 1]);
                assert!(
                    jump <= tol,
                    "{law:?} at {b} rad: derivative {k} jumps {jump} (tol {tol})"
                );
            }
        }
    }
    // Seed cam boundaries (no ramps), same rule with its own bounds:
    // |h'| ≤ 2h/β, |h''| ≤ 2πh/β², |h'''| ≤ 4π²h/β³.
    let cam = seed000(LiftLaw::Cycloidal);
    let (h, beta) = (6e-3, PI / 2.0);
    let m = [
        h,
        2.0 * h / beta,
        TAU * h / beta.powi(2),
        TAU * TAU * h / beta.powi(3),
    ];
    for a in [90.0, 180.0, 270.0] {
        let (lo, hi) = (cam.evaluate(deg(a) - e), cam.evaluate(deg(a) + e));
        for k in 0..3 {
            let jump = (component(&hi, k) - component(&lo, k)).abs();
            let tol = 2.0 * e * m[k + 1] + 16.0 * EPS * (m[k] + TAU * m[k + 1]);
            assert!(jump <= tol, "seed at {a}°: derivative {k} jumps {jump}");
        }
    }
}

#[test]
fn ramp_velocity_limits_keep_the_law_monotone() {
    // Lift 2 mm, opening ramp 0.5 mm, rise 40°: H = 1.5 mm. Choose the ramp duration so
    // that V = v·β is a given multiple of H.
    let (lift, hr, beta) = (2e-3, 0.5e-3, deg(40.0));
    let make = |law, ratio: f64| {
        let v = ratio * (lift - hr) / beta;
        EventCam::new(law, deg(100.0), beta, 0.0, deg(60.0), lift)
            .unwrap()
            .with_ramps(
                Some(Ramp {
                    height_m: hr,
                    duration_rad: hr / v,
                }),
                None,
            )
    };
    for (law, limit) in [(LiftLaw::Cycloidal, 2.0), (LiftLaw::Polynomial345, 2.5)] {
        let ok = make(law, limit * 0.999).unwrap();
        // Just below the limit the rise is still monotone: d1 ≥ 0 (rounding 1e-15 m/rad)
        // and the lift stays within [ramp height, lift] (rounding 1e-15 m).
        let start = deg(100.0) + hr / (limit * 0.999 * (lift - hr) / beta);
        for i in 0..=1000 {
            let p = ok.evaluate(start + beta * i as f64 / 1000.0);
            assert!(p.d1 >= -1e-15, "{law:?} {i}: d1 {}", p.d1);
            assert!(
                p.lift >= hr - 1e-15 && p.lift <= lift + 1e-15,
                "{law:?} {i}: {}",
                p.lift
            );
        }
        let err = make(law, limit * 1.01).unwrap_err();
        assert!(matches!(err, CamError::RampTooFast { .. }), "{err:?}");
        let msg = err.to_string();
        assert!(
            msg.contains("opening ramp velocity") && msg.contains("at most"),
            "{msg}"
        );
    }
    // Beyond the 3-4-5 limit the unconstrained quintic would indeed overshoot: its slope
    // (1−u)²(V + 2Vu + (30H − 15V)u²) is negative near u = 1 for V = 2.6H.
    let (h, v) = (1.0, 2.6);
    let u: f64 = 0.99;
    assert!((1.0 - u).powi(2) * (v + 2.0 * v * u + (30.0 * h - 15.0 * v) * u * u) < 0.0);
}

// ---------------------------------------------------------------------------------------
// Validation of event cams
// ---------------------------------------------------------------------------------------

#[test]
fn event_cam_rejects_bad_descriptions_with_clear_errors() {
    let c = LiftLaw::Cycloidal;
    let e = EventCam::new(c, 0.0, 0.0, 0.0, 1.0, 6e-3).unwrap_err();
    assert!(
        matches!(e, CamError::NonPositiveDuration { what: "rise", .. }),
        "{e:?}"
    );
    assert!(
        e.to_string()
            .contains("rise duration must be greater than 0"),
        "{e}"
    );
    let e = EventCam::new(c, 0.0, 1.0, 0.0, -1.0, 6e-3).unwrap_err();
    assert!(
        matches!(e, CamError::NonPositiveDuration { what: "return", .. }),
        "{e:?}"
    );
    let e = EventCam::new(c, 0.0, 1.0, -0.1, 1.0, 6e-3).unwrap_err();
    assert!(matches!(e, CamError::NegativeDwell { .. }), "{e:?}");
    let e = EventCam::new(c, 0.0, 1.0, 0.0, 1.0, 0.0).unwrap_err();
    assert!(matches!(e, CamError::NonPositiveLift { .. }), "{e:?}");
    let e = EventCam::new(c, f64::NAN, 1.0, 0.0, 1.0, 6e-3).unwrap_err();
    assert!(e.to_string().contains("finite"), "{e}");
    let e = EventCam::new(c, 0.0, 3.0, 0.5, 3.0, 6e-3).unwrap_err();
    assert!(matches!(e, CamError::EventTooLong { .. }), "{e:?}");
    assert!(e.to_string().contains("shorter than one revolution"), "{e}");
    // Ramps count in the event length, including their blends: 150 + 150 + 2·25° ramps
    // = 350° nominal, +5° of blends = 355° < 360° is accepted; 160 + 150 + 50 + 5 is not.
    let r = Ramp {
        height_m: 0.2e-3,
        duration_rad: deg(25.0),
    };
    assert!(EventCam::new(c, 0.0, deg(150.0), 0.0, deg(150.0), 6e-3)
        .unwrap()
        .with_ramps(Some(r), Some(r))
        .is_ok());
    let e = EventCam::new(c, 0.0, deg(160.0), 0.0, deg(150.0), 6e-3)
        .unwrap()
        .with_ramps(Some(r), Some(r))
        .unwrap_err();
    assert!(matches!(e, CamError::EventTooLong { .. }), "{e:?}");
    let base = seed000(c);
    let e = base
        .clone()
        .with_ramps(
            None,
            Some(Ramp {
                height_m: 6e-3,
                duration_rad: 0.3,
            }),
        )
        .unwrap_err();
    assert!(matches!(e, CamError::RampTooHigh { .. }), "{e:?}");
    assert!(e.to_string().contains("closing ramp height"), "{e}");
    let e = base
        .clone()
        .with_ramps(
            Some(Ramp {
                height_m: 0.0,
                duration_rad: 0.3,
            }),
            None,
        )
        .unwrap_err();
    assert!(matches!(e, CamError::NonPositiveRampHeight { .. }), "{e:?}");
    let e = base
        .with_ramps(
            Some(Ramp {
                height_m: 1e-4,
                duration_rad: -0.3,
            }),
            None,
        )
        .unwrap_err();
    assert!(
        matches!(
            e,
            CamError::NonPositiveDuration {
                what: "opening ramp",
                ..
            }
        ),
        "{e:?}"
    );
}

#[test]
fn evaluate_is_periodic_and_total_for_any_input() {
    let cam = CamProfile::Event(ramp_cam(LiftLaw::Polynomial345));
    for th in [f64::NAN, f64::INFINITY, f64::NEG_INFINITY] {
        let p = cam.evaluate(th);
        assert!(p.lift.is_nan() && p.d1.is_nan() && p.d2.is_nan() && p.d3.is_nan());
    }
    for th in [1e300, -1e300, 1e-320, -1e-320, -0.0, TAU, -TAU, 1e16] {
        let p = cam.evaluate(th);
        assert!(p.lift.is_finite() && p.d1.is_finite() && p.d2.is_finite() && p.d3.is_finite());
        assert!(p.lift >= 0.0 && p.lift <= 9e-3 + 1e-15);
    }
    // Periodicity: θ + 2πk gives the same point up to the rounding of θ + 2πk
    // (|Δθ| ≤ 4ε·|θ|, so |Δh| ≤ M1·4ε·40 ≈ 1e-17 m for k ≤ 5).
    for i in 0..360 {
        let th = deg(i as f64 + 0.5);
        let p = cam.evaluate(th);
        for k in [-5.0, -1.0, 1.0, 5.0] {
            let q = cam.evaluate(th + k * TAU);
            assert!((p.lift - q.lift).abs() < 1e-15, "{i}° k={k}");
        }
    }
}

// ---------------------------------------------------------------------------------------
// Lift tables
// ---------------------------------------------------------------------------------------

/// Lift of the rampless 3-4-5 seed cam and max|h''''| = 360 h/β⁴ (from P'''' = 720u − 360).
fn p345_fourth_derivative_bound() -> f64 {
    360.0 * 6e-3 / (PI / 2.0).powi(4)
}

#[test]
fn event_table_reproduces_a_smooth_cam() {
    let cam = seed000(LiftLaw::Polynomial345);
    let spacing = deg(1.0);
    let angles: Vec<f64> = (90..=270).map(|d| deg(d as f64)).collect();
    let lifts: Vec<f64> = angles.iter().map(|&a| cam.evaluate(a).lift).collect();
    let table = LiftTable::new(&angles, &lifts).unwrap();
    assert!(!table.is_periodic());
    let prof = CamProfile::Table(table);
    // Spline interpolation error: ‖s − f‖ ≤ (5/384) Δ⁴ max|f''''| ≈ 4.3e-10 m here
    // (Hall & Meyer, for a clamped spline of a C⁴ function; our end conditions
    // h = h' = h'' = 0 are those of the cam and its jerk jumps sit on knots, so the same
    // bound is expected to hold — measured ≈ 0.3 of it).
    // Acceleration: ‖s'' − f''‖ ≤ (3/8) Δ² max|f''''| ≈ 4e-5 m/rad² (0.3 % of the peak).
    let m4 = p345_fourth_derivative_bound();
    let lift_tol = 5.0 / 384.0 * spacing.powi(4) * m4;
    let acc_tol = 3.0 / 8.0 * spacing.powi(2) * m4;
    let peak_acc = 10.0 / 3f64.sqrt() * 6e-3 / (PI / 2.0).powi(2);
    assert!(
        acc_tol < 0.01 * peak_acc,
        "acceleration tolerance must be a few % at most"
    );
    let (mut worst_lift, mut worst_acc): (f64, f64) = (0.0, 0.0);
    for i in 0..=36000 {
        let th = deg(i as f64 * 0.01);
        let (p, q) = (prof.evaluate(th), cam.evaluate(th));
        worst_lift = worst_lift.max((p.lift - q.lift).abs());
        worst_acc = worst_acc.max((p.d2 - q.d2).abs());
    }
    assert!(
        worst_lift <= lift_tol,
        "lift error {worst_lift} > {lift_tol}"
    );
    assert!(
        worst_acc <= acc_tol,
        "acceleration error {worst_acc} > {acc_tol}"
    );
    // Max lift of the spline is within the interpolation error of 6 mm.
    assert!(
        (prof.max_lift() - 6e-3).abs() <= lift_tol,
        "{}",
        prof.max_lift()
    );
    // Window = table span (same arithmetic as deg(): 1e-15 rad).
    let (o, c) = prof.event_window();
    assert!(
        (o - deg(90.0)).abs() < 1e-15 && (c - deg(270.0)).abs() < 1e-14,
        "{o} {c}"
    );
    // Joins the base circle with continuous lift, velocity and acceleration (the reason
    // for the extra end knots): jump over ±1e-9 rad ≤ 2e-9·max|next derivative| with
    // max|h'| ≈ 7.2e-3, |h''| ≈ 0.014, |h'''| ≈ 0.093 (times 2 for spline overshoot).
    let m = [6e-3, 7.2e-3, 0.014, 0.093];
    for a in [90.0, 270.0] {
        let (lo, hi) = (prof.evaluate(deg(a) - 1e-9), prof.evaluate(deg(a) + 1e-9));
        for k in 0..3 {
            let jump = (component(&hi, k) - component(&lo, k)).abs();
            assert!(
                jump <= 2.0 * 2e-9 * m[k + 1] + 1e-16,
                "at {a}°: derivative {k} jumps {jump}"
            );
        }
    }
    assert_eq!(prof.evaluate(deg(30.0)), CamPoint::default());
    assert_eq!(prof.event_threshold(), 0.0);
}

#[test]
fn periodic_table_reproduces_a_smooth_cam_across_the_wrap() {
    let cam = seed000(LiftLaw::Cycloidal);
    // max|h''''| of the cycloid: h·8π³/β⁴.
    let m4 = 6e-3 * 8.0 * PI.powi(3) / (PI / 2.0).powi(4);
    let spacing = deg(1.0);
    // Same (5/384)Δ⁴ and (3/8)Δ² max|f''''| bounds as for the event table (the cycloid's
    // jerk jumps at 90°, 180°, 270° are on knots; measured ≈ 0.2 and 0.2 of them).
    let lift_tol = 5.0 / 384.0 * spacing.powi(4) * m4;
    let acc_tol = 3.0 / 8.0 * spacing.powi(2) * m4;
    // Three ways to give one revolution: 0..359° (wrap interval = spacing), 0..360° with
    // the end point repeated, and a table starting mid-rise at 135° (non-zero lift across
    // the wrap).
    let cases: Vec<Vec<f64>> = vec![
        (0..360).map(|d| deg(d as f64)).collect(),
        (0..=360).map(|d| deg(d as f64)).collect(),
        (0..360).map(|d| deg(135.0 + d as f64)).collect(),
    ];
    for angles in cases {
        let lifts: Vec<f64> = angles.iter().map(|&a| cam.evaluate(a).lift).collect();
        let table = LiftTable::new(&angles, &lifts).unwrap();
        assert!(table.is_periodic());
        let (mut wl, mut wa): (f64, f64) = (0.0, 0.0);
        for i in 0..=7200 {
            let th = deg(i as f64 * 0.05 - 360.0);
            let (p, q) = (table.evaluate(th), cam.evaluate(th));
            wl = wl.max((p.lift - q.lift).abs());
            wa = wa.max((p.d2 - q.d2).abs());
        }
        assert!(
            wl <= lift_tol,
            "start {}: lift error {wl} > {lift_tol}",
            angles[0]
        );
        assert!(
            wa <= acc_tol,
            "start {}: acceleration error {wa} > {acc_tol}",
            angles[0]
        );
        // C² across the table's own start (the wrap), bound as in the event test with
        // max|h'| = 2h/β, |h''| = 2πh/β², |h'''| = 4π²h/β³, ×2 for the spline.
        let beta = PI / 2.0;
        let m = [
            6e-3,
            2.0 * 6e-3 / beta,
            TAU * 6e-3 / beta.powi(2),
            TAU * TAU * 6e-3 / beta.powi(3),
        ];
        let (lo, hi) = (
            table.evaluate(angles[0] - 1e-9),
            table.evaluate(angles[0] + 1e-9),
        );
        for k in 0..3 {
            let jump = (component(&hi, k) - component(&lo, k)).abs();
            assert!(
                jump <= 2.0 * 2e-9 * m[k + 1] + 1e-16,
                "wrap: derivative {k} jumps {jump}"
            );
        }
        // Window: bounded by the zero-lift points at 90° and 270° (1e-12 rad rounding).
        let (o, c) = CamProfile::Table(table).event_window();
        assert!(
            (o - deg(90.0)).abs() < 1e-12 && (c - deg(270.0)).abs() < 1e-12,
            "{o} {c}"
        );
    }
}

#[test]
fn lift_table_rejects_bad_tables_naming_the_problem() {
    let angles: Vec<f64> = (0..20).map(|d| deg(90.0 + 9.0 * d as f64)).collect();
    let cam = seed000(LiftLaw::Polynomial345);
    let lifts: Vec<f64> = angles.iter().map(|&a| cam.evaluate(a).lift).collect();
    assert!(LiftTable::new(&angles, &lifts).is_ok());

    let mut bad = angles.clone();
    bad.swap(5, 6);
    let e = LiftTable::new(&bad, &lifts).unwrap_err();
    assert!(
        matches!(e, LiftTableError::NotIncreasing { index: 6, .. }),
        "{e:?}"
    );
    assert!(
        e.to_string().contains("strictly increasing") && e.to_string().contains("point 6"),
        "{e}"
    );
    // The model's CamError carries the table's error with its message unchanged.
    let wrapped = CamError::from(LiftTable::new(&bad, &lifts).unwrap_err());
    assert!(matches!(wrapped, CamError::Table(_)), "{wrapped:?}");
    assert_eq!(wrapped.to_string(), e.to_string());
    let mut dup = angles.clone();
    dup[3] = dup[2];
    assert!(matches!(
        LiftTable::new(&dup, &lifts),
        Err(LiftTableError::NotIncreasing { index: 3, .. })
    ));

    let e = LiftTable::new(&angles[..5], &lifts[..5]).unwrap_err();
    assert_eq!(e, LiftTableError::TooFewPoints { points: 5, min: 8 });
    assert!(
        e.to_string().contains("5 points") && e.to_string().contains("at least 8"),
        "{e}"
    );

    let e = LiftTable::new(&angles, &lifts[..19]).unwrap_err();
    assert!(
        matches!(
            e,
            LiftTableError::LengthMismatch {
                angles: 20,
                lifts: 19
            }
        ),
        "{e:?}"
    );

    let mut neg = lifts.clone();
    neg[4] = -1e-6;
    assert!(matches!(
        LiftTable::new(&angles, &neg),
        Err(LiftTableError::NegativeLift { index: 4, .. })
    ));
    let mut nan = lifts.clone();
    nan[7] = f64::NAN;
    assert!(matches!(
        LiftTable::new(&angles, &nan),
        Err(LiftTableError::NonFinite { index: 7, .. })
    ));
    assert!(matches!(
        LiftTable::new(&angles, &[0.0; 20]),
        Err(LiftTableError::NoLift)
    ));

    let wide: Vec<f64> = (0..20).map(|d| deg(20.0 * d as f64)).collect();
    let e = LiftTable::new(&wide, &lifts).unwrap_err();
    assert!(matches!(e, LiftTableError::SpanTooLarge { .. }), "{e:?}");
    assert!(e.to_string().contains("at most one revolution"), "{e}");

    // Part of a revolution whose ends are not on the base circle (100°..270°: the first
    // point is at 0.4 % … here well above 1 % of the lift).
    let part: Vec<f64> = (0..18).map(|d| deg(100.0 + 10.0 * d as f64)).collect();
    let pl: Vec<f64> = part.iter().map(|&a| cam.evaluate(a).lift).collect();
    assert!(pl[0] > 0.01 * 6e-3);
    let e = LiftTable::new(&part, &pl).unwrap_err();
    assert!(
        matches!(e, LiftTableError::EndsNotOnBaseCircle { .. }),
        "{e:?}"
    );
    assert!(e.to_string().contains("base circle"), "{e}");

    // A full revolution repeating the first angle must repeat its lift.
    let full: Vec<f64> = (0..=36).map(|d| deg(10.0 * d as f64)).collect();
    let mut fl: Vec<f64> = full.iter().map(|&a| cam.evaluate(a).lift).collect();
    fl[36] = 1e-3;
    assert!(matches!(
        LiftTable::new(&full, &fl),
        Err(LiftTableError::PeriodMismatch { .. })
    ));

    // Threshold must be within [0, max lift).
    let t = LiftTable::new(&angles, &lifts).unwrap();
    assert!(t.clone().with_event_threshold(0.2e-3).is_ok());
    assert!(matches!(
        t.with_event_threshold(7e-3),
        Err(LiftTableError::InvalidThreshold { .. })
    ));
}

#[test]
fn table_evaluate_is_total() {
    let angles: Vec<f64> = (0..=36).map(|d| deg(10.0 * d as f64)).collect();
    let cam = seed000(LiftLaw::Cycloidal);
    let lifts: Vec<f64> = angles.iter().map(|&a| cam.evaluate(a).lift).collect();
    let t = LiftTable::new(&angles, &lifts).unwrap();
    assert!(t.evaluate(f64::NAN).lift.is_nan());
    assert!(t.evaluate(f64::INFINITY).d2.is_nan());
    for th in [1e300, -1e300, -1e-320, TAU, 0.0, 1e16] {
        assert!(t.evaluate(th).lift.is_finite());
    }
}

// ---------------------------------------------------------------------------------------
// Contact geometry
// ---------------------------------------------------------------------------------------

#[test]
fn base_circle_geometry() {
    let p = CamPoint::default();
    let (rb, rr) = (0.018, 0.0075);
    // Exact arithmetic: rb + 0 + 0; R³/R² − rr = rb up to rounding (1e-15 m).
    assert_eq!(flat_follower_curvature_radius(rb, &p), rb);
    assert_eq!(roller_pressure_angle(rb, rr, &p), 0.0);
    assert!((roller_curvature_radius(rb, rr, &p) - rb).abs() < 1e-15);
}

/// Flat-faced follower: the cam contour is the envelope p(φ) = (r_b + h) e_r + h' e_φ.
/// Its radius of curvature from central differences of p (which uses only lift and d1)
/// must equal r_b + h + h''.
#[test]
fn flat_follower_radius_matches_envelope_curvature() {
    let cam = seed000(LiftLaw::Cycloidal);
    let rb = 0.018;
    let contour = |phi: f64| {
        let p = cam.evaluate(phi);
        let (s, c) = phi.sin_cos();
        let r = rb + p.lift;
        (r * c - p.d1 * s, r * s + p.d1 * c)
    };
    // δ = 1e-4: truncation δ²/12·|p''''| ≈ 1e-8·(0.3 m) relative to ρ ≈ 0.02 m → 1e-8,
    // rounding ε|p|/δ² ≈ 7e-10 m → 3e-8 relative; 1e-6 relative leaves margin and still
    // catches any sign or term error in the formula (the terms h, h'' are ≥ 1e-3 of ρ).
    let d = 1e-4;
    for a in [100.0, 112.5, 135.0, 150.0, 175.0, 185.0, 225.0, 260.0] {
        let phi = deg(a);
        let (x0, y0) = contour(phi);
        let (xm, ym) = contour(phi - d);
        let (xp, yp) = contour(phi + d);
        let (dx, dy) = ((xp - xm) / (2.0 * d), (yp - ym) / (2.0 * d));
        let (ddx, ddy) = (
            (xp - 2.0 * x0 + xm) / (d * d),
            (yp - 2.0 * y0 + ym) / (d * d),
        );
        let rho_fd = (dx * dx + dy * dy).powf(1.5) / (dx * ddy - dy * ddx);
        let rho = flat_follower_curvature_radius(rb, &cam.evaluate(phi));
        assert!(
            ((rho - rho_fd) / rho).abs() < 1e-6,
            "{a}°: {rho} vs {rho_fd}"
        );
        // Between the extreme values r_b + h ± 2πh/β² (all positive for this cam).
        let amax = TAU * 6e-3 / (PI / 2.0).powi(2);
        assert!(rho > rb - amax && rho < rb + 6e-3 + amax, "{a}°: {rho}");
    }
}

/// In-line roller follower: the pitch curve is c(φ) = R(φ) e_r, R = r_b + r_r + h. Its
/// radius of curvature and the angle between its normal and the follower axis, computed
/// from central differences of c (lift only), must match the closed forms.
#[test]
fn roller_geometry_matches_pitch_curve() {
    let cam = ramp_cam(LiftLaw::Polynomial345);
    let (rb, rr) = (0.015, 0.009);
    let pitch = |phi: f64| {
        let r = rb + rr + cam.evaluate(phi).lift;
        (r * phi.cos(), r * phi.sin())
    };
    // Same step and error budget as the flat-follower test (|c''''| ≲ 0.1 m with the
    // lift derivatives of this cam away from the blends). The flanks of this cam are
    // concave (ρ_p changes sign through ∞), so the curvature κ = 1/ρ_p is compared, with
    // an absolute tolerance of 1e-6/R (1e-6 of the base-circle curvature); the pressure
    // angle to 1e-7 rad.
    let d = 1e-4;
    let mut concave = false;
    for a in [
        100.0, 110.0, 125.0, 140.0, 155.0, 175.0, 190.0, 210.0, 230.0,
    ] {
        let phi = deg(a);
        let (x0, y0) = pitch(phi);
        let (xm, ym) = pitch(phi - d);
        let (xp, yp) = pitch(phi + d);
        let (dx, dy) = ((xp - xm) / (2.0 * d), (yp - ym) / (2.0 * d));
        let (ddx, ddy) = (
            (xp - 2.0 * x0 + xm) / (d * d),
            (yp - 2.0 * y0 + ym) / (d * d),
        );
        let kappa_fd = (dx * ddy - dy * ddx) / (dx * dx + dy * dy).powf(1.5);
        let p = cam.evaluate(phi);
        let rho_c = roller_curvature_radius(rb, rr, &p);
        let kappa = 1.0 / (rho_c + rr);
        let scale = 1.0 / (rb + rr);
        assert!(
            (kappa - kappa_fd).abs() < 1e-6 * scale,
            "{a}°: κ {kappa} vs {kappa_fd}"
        );
        concave |= rho_c < 0.0;
        // Pressure angle: tangent component along e_r over component along e_φ.
        let (s, c) = phi.sin_cos();
        let along_r = dx * c + dy * s;
        let along_phi = -dx * s + dy * c;
        let alpha_fd = (along_r / along_phi).atan();
        let alpha = roller_pressure_angle(rb, rr, &p);
        assert!(
            (alpha - alpha_fd).abs() < 1e-7,
            "{a}°: {alpha} vs {alpha_fd}"
        );
    }
    // Sign convention: convex nose (ρ_c > 0), concave flank (ρ_c < 0) where h'' exceeds
    // about R + 2h'²/R (peak h'' ≈ 0.034 m/rad² > R ≈ 0.027 m on this cam's rise).
    assert!(roller_curvature_radius(rb, rr, &cam.evaluate(deg(165.0))) > 0.0);
    assert!(concave, "the test cam should have a concave flank");
}
