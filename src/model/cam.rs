//! Cam lift laws: the follower lift `h(θ)` imposed by the cam, with its first three
//! derivatives with respect to the camshaft angle.
//!
//! # Contract
//!
//! * Units are SI: angles in rad, lift in m, derivatives in m/rad, m/rad², m/rad³.
//!   Multiply `d1` by ω, `d2` by ω², `d3` by ω³ to get velocity, acceleration and jerk
//!   in time at a constant camshaft speed ω (rad/s).
//! * [`CamProfile::evaluate`] accepts any real angle; it is wrapped to one revolution
//!   (`[0, 2π)`), so every profile is 2π-periodic. Lift, `d1` and `d2` are continuous
//!   everywhere (the profile is C²); `d3` (jerk) is piecewise continuous and may jump at
//!   segment boundaries or spline knots. A non-finite angle gives an all-NaN point.
//!   `evaluate` is pure, never panics and never allocates.
//! * Lift is measured above the base circle: 0 on the base circle, never negative for an
//!   [`EventCam`] (the constructor rejects laws that would undershoot or overshoot).
//!
//! # Event cams
//!
//! An [`EventCam`] is, in order of camshaft angle: an optional constant-velocity opening
//! ramp, the main rise, an optional dwell at full lift, the main return, an optional
//! closing ramp, and the base circle for the rest of the revolution.
//!
//! *Ramps.* A ramp of height `h_r` and duration `L_r` has the constant velocity
//! `v_r = h_r / L_r` exactly. Starting a constant velocity abruptly from the base circle
//! would need an infinite acceleration, so the start of the opening ramp (and the end of
//! the closing ramp) is blended into the base circle over a width
//! `b = RAMP_BLEND_FRACTION · L_r` **centred on the nominal ramp start**: the velocity goes
//! from 0 to `v_r` with the quintic smooth-step `g(t) = 10t³ − 15t⁴ + 6t⁵`, which keeps
//! velocity, acceleration and jerk continuous. Because that blend is antisymmetric about
//! its midpoint, the lift after the blend lies exactly on the straight line
//! `v_r · (θ − θ_open)`: the ramp has exactly the velocity `h_r / L_r` over the last
//! `1 − RAMP_BLEND_FRACTION / 2` (90 %) of its nominal duration and reaches exactly `h_r`
//! at its nominal end. The price is that the lift leaves the base circle `b/2` before the
//! nominal `open_rad` (by `5·v_r·b/64`, a few µm, at `open_rad` itself); likewise the
//! lift returns to the base circle `b/2` after the nominal end of the closing ramp.
//! [`CamProfile::event_window`] reports this true support of non-zero lift.
//!
//! *Main rise and return.* With `H` the main lift (total lift minus ramp height), `β` the
//! duration, `u ∈ [0, 1]` the normalised angle and `V = v_r β`, the rise `s(u)` (lift above
//! the ramp height) satisfies `s(0) = 0, s'(0) = V, s''(0) = 0, s(1) = H, s'(1) = s''(1) = 0`:
//!
//! * [`LiftLaw::Cycloidal`]: `s = V·q(u) + (H − V/2)·cyc(u)` with `q = u − u³ + u⁴/2` and
//!   `cyc = u − sin(2πu)/2π`. It is monotone (no overshoot, no undershoot) when
//!   `V ≤ 2H`, which keeps the cycloidal coefficient non-negative; the constructor
//!   rejects faster ramps.
//! * [`LiftLaw::Polynomial345`]: `s = H·(10u³ − 15u⁴ + 6u⁵) + V·(u − 6u³ + 8u⁴ − 3u⁵)`,
//!   whose slope is `(1 − u)²·(V + 2Vu + (30H − 15V)u²)`: monotone exactly when
//!   `V ≤ 2.5H`; the constructor rejects faster ramps.
//!
//! The return is the mirror image of a rise onto the closing ramp (it ends at the
//! closing-ramp height with velocity `−v_close`). Without ramps the laws reduce exactly to
//! the plain cycloidal `H·cyc(u)` and 3-4-5 `H·(10u³ − 15u⁴ + 6u⁵)` laws.
//!
//! # Lift tables
//!
//! A [`LiftTable`] interpolates measured `(angle, lift)` points with a C² cubic spline
//! (see [`LiftTable::new`] for the full-revolution / event-only rules and end conditions).
//!
//! # Contact geometry
//!
//! [`flat_follower_curvature_radius`], [`roller_pressure_angle`] and
//! [`roller_curvature_radius`] give the cam radius of curvature and pressure angle needed
//! for the contact (Hertz) model from a [`CamPoint`].

use std::f64::consts::{PI, TAU};

/// Width of the base-circle blend of a ramp, as a fraction of the ramp's nominal duration.
/// The blend is centred on the nominal ramp start (opening) or end (closing).
pub const RAMP_BLEND_FRACTION: f64 = 0.2;

/// Largest `V / H` (ramp velocity × rise duration over main lift) accepted for
/// [`LiftLaw::Cycloidal`]: above it the cycloidal part of the law would turn negative.
pub const CYCLOIDAL_MAX_RAMP_RATIO: f64 = 2.0;

/// Largest `V / H` accepted for [`LiftLaw::Polynomial345`]: above it the law is no longer
/// monotone and overshoots the full lift (exact limit, see the module documentation).
pub const POLY345_MAX_RAMP_RATIO: f64 = 2.5;

/// Minimum number of points of a [`LiftTable`].
pub const LIFT_TABLE_MIN_POINTS: usize = 8;

/// Largest end-point lift of an event-only [`LiftTable`], as a fraction of its maximum lift.
pub const LIFT_TABLE_END_TOLERANCE: f64 = 0.01;

/// Shape of the main rise and return of an [`EventCam`].
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum LiftLaw {
    /// Cycloidal law: peak acceleration `2πH/β²` without ramps.
    Cycloidal,
    /// 3-4-5 polynomial law: peak velocity `15H/(8β)`, peak acceleration `(10/√3)·H/β²`
    /// without ramps.
    Polynomial345,
}

/// Constant-velocity ramp (lash take-up) before the rise or after the return.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Ramp {
    /// Lift gained (opening) or lost (closing) over the ramp, m.
    pub height_m: f64,
    /// Nominal duration of the ramp, rad.
    pub duration_rad: f64,
}

impl Ramp {
    /// Constant ramp velocity `height / duration`, m/rad (always positive; the closing
    /// ramp runs at `−velocity`).
    pub fn velocity(&self) -> f64 {
        self.height_m / self.duration_rad
    }

    /// Width of the base-circle blend, rad.
    pub fn blend_width(&self) -> f64 {
        RAMP_BLEND_FRACTION * self.duration_rad
    }
}

/// Cam described by its event: ramps, rise, dwell at full lift, return.
///
/// Build it with [`EventCam::new`] (and [`EventCam::with_ramps`]); a value written as a
/// struct literal should be checked with [`EventCam::validate`].
#[derive(Debug, Clone, PartialEq)]
pub struct EventCam {
    /// Lift law of the main rise and return.
    pub law: LiftLaw,
    /// Angle where the opening ramp (or, with no ramp, the rise) nominally starts, rad.
    pub open_rad: f64,
    /// Duration of the main rise (after the opening ramp), rad.
    pub rise_rad: f64,
    /// Dwell at full lift, rad (may be 0).
    pub dwell_top_rad: f64,
    /// Duration of the main return (before the closing ramp), rad.
    pub return_rad: f64,
    /// Total lift above the base circle, ramps included, m.
    pub lift_m: f64,
    /// Opening ramp, if any.
    pub opening_ramp: Option<Ramp>,
    /// Closing ramp, if any.
    pub closing_ramp: Option<Ramp>,
}

/// Angles (relative to the start of the non-zero lift) where the segments of an event cam
/// begin and end, and the constants of its ramps and laws.
#[derive(Debug, Clone, Copy)]
struct Layout {
    /// Start of non-zero lift: `open_rad − b_open/2`, wrapped to `[0, 2π)`.
    start: f64,
    /// Segment ends relative to `start`: opening blend, opening ramp, rise, dwell, return,
    /// closing ramp (straight part), closing blend (= end of the support).
    ends: [f64; 7],
    b_open: f64,
    v_open: f64,
    h_open: f64,
    b_close: f64,
    v_close: f64,
    h_close: f64,
}

impl EventCam {
    /// Event cam without ramps; see [`EventCam::with_ramps`] to add them.
    ///
    /// Checks that every value is finite, the rise and return durations and the lift are
    /// positive, the dwell is not negative and the event is shorter than one revolution.
    pub fn new(
        law: LiftLaw,
        open_rad: f64,
        rise_rad: f64,
        dwell_top_rad: f64,
        return_rad: f64,
        lift_m: f64,
    ) -> Result<Self, CamError> {
        let cam = EventCam {
            law,
            open_rad,
            rise_rad,
            dwell_top_rad,
            return_rad,
            lift_m,
            opening_ramp: None,
            closing_ramp: None,
        };
        cam.validate()?;
        Ok(cam)
    }

    /// The same cam with the given ramps (`None` = no ramp), validated again: ramp heights
    /// and durations must be positive, heights smaller than the lift, and the ramp velocity
    /// low enough for the main law to stay monotone.
    pub fn with_ramps(
        mut self,
        opening: Option<Ramp>,
        closing: Option<Ramp>,
    ) -> Result<Self, CamError> {
        self.opening_ramp = opening;
        self.closing_ramp = closing;
        self.validate()?;
        Ok(self)
    }

    /// Checks every rule listed in [`EventCam::new`] and [`EventCam::with_ramps`].
    pub fn validate(&self) -> Result<(), CamError> {
        finite("opening angle", self.open_rad)?;
        positive_duration("rise", self.rise_rad)?;
        positive_duration("return", self.return_rad)?;
        finite("dwell at full lift", self.dwell_top_rad)?;
        if self.dwell_top_rad < 0.0 {
            return Err(CamError::NegativeDwell {
                dwell_rad: self.dwell_top_rad,
            });
        }
        finite("lift", self.lift_m)?;
        if self.lift_m <= 0.0 {
            return Err(CamError::NonPositiveLift {
                lift_m: self.lift_m,
            });
        }
        for (which, ramp, duration) in [
            (RampSide::Opening, self.opening_ramp, self.rise_rad),
            (RampSide::Closing, self.closing_ramp, self.return_rad),
        ] {
            let Some(r) = ramp else { continue };
            finite(which.height_name(), r.height_m)?;
            finite(which.duration_name(), r.duration_rad)?;
            if r.height_m <= 0.0 {
                return Err(CamError::NonPositiveRampHeight {
                    which,
                    height_m: r.height_m,
                });
            }
            if r.duration_rad <= 0.0 {
                return Err(CamError::NonPositiveDuration {
                    what: which.duration_name(),
                    duration_rad: r.duration_rad,
                });
            }
            if r.height_m >= self.lift_m {
                return Err(CamError::RampTooHigh {
                    which,
                    height_m: r.height_m,
                    lift_m: self.lift_m,
                });
            }
            let main_lift = self.lift_m - r.height_m;
            let max_ratio = match self.law {
                LiftLaw::Cycloidal => CYCLOIDAL_MAX_RAMP_RATIO,
                LiftLaw::Polynomial345 => POLY345_MAX_RAMP_RATIO,
            };
            let v_beta = r.velocity() * duration;
            if v_beta > max_ratio * main_lift {
                return Err(CamError::RampTooFast {
                    which,
                    law: self.law,
                    velocity_m_per_rad: r.velocity(),
                    max_velocity_m_per_rad: max_ratio * main_lift / duration,
                });
            }
        }
        let l = self.layout();
        let support = l.ends[6];
        if support >= TAU {
            return Err(CamError::EventTooLong {
                support_rad: support,
            });
        }
        Ok(())
    }

    fn layout(&self) -> Layout {
        let (b_open, v_open, h_open, l_open) = ramp_constants(self.opening_ramp);
        let (b_close, v_close, h_close, l_close) = ramp_constants(self.closing_ramp);
        let e0 = b_open;
        let e1 = 0.5 * b_open + l_open;
        let e2 = e1 + self.rise_rad;
        let e3 = e2 + self.dwell_top_rad;
        let e4 = e3 + self.return_rad;
        let e5 = e4 + l_close - 0.5 * b_close;
        let e6 = e5 + b_close;
        Layout {
            start: wrap(self.open_rad - 0.5 * b_open),
            ends: [e0, e1, e2, e3, e4, e5, e6],
            b_open,
            v_open,
            h_open,
            b_close,
            v_close,
            h_close,
        }
    }

    /// Angles (rad, increasing, the first in `[0, 2π)`, the last within one revolution of
    /// it) of the segment boundaries: start of lift, end of the opening blend, end of the
    /// opening ramp, end of the rise, end of the dwell, end of the return, start of the
    /// closing blend, end of lift. Coincident values mean absent segments.
    pub fn segment_boundaries(&self) -> [f64; 8] {
        let l = self.layout();
        let mut out = [l.start; 8];
        for (o, e) in out[1..].iter_mut().zip(l.ends) {
            *o = l.start + e;
        }
        out
    }

    /// Lift and derivatives at camshaft angle `theta` (any real, wrapped).
    pub fn evaluate(&self, theta: f64) -> CamPoint {
        if !theta.is_finite() {
            return CamPoint::nan();
        }
        let l = self.layout();
        let x = wrap(theta - l.start);
        let [e0, e1, e2, e3, e4, e5, e6] = l.ends;
        if x.is_nan() {
            return CamPoint::nan();
        }
        if x < e0 {
            // Opening blend: velocity v·g(t), t = x / b.
            let t = x / l.b_open;
            let [g0, g1, g2, g3] = blend(t);
            let b = l.b_open;
            CamPoint {
                lift: l.v_open * b * g0,
                d1: l.v_open * g1,
                d2: l.v_open / b * g2,
                d3: l.v_open / (b * b) * g3,
            }
        } else if x < e1 {
            CamPoint {
                lift: l.v_open * (x - 0.5 * l.b_open),
                d1: l.v_open,
                d2: 0.0,
                d3: 0.0,
            }
        } else if x < e2 {
            let beta = self.rise_rad;
            let u = (x - e1) / beta;
            let s = law(self.law, self.lift_m - l.h_open, l.v_open * beta, u);
            CamPoint {
                lift: l.h_open + s[0],
                d1: s[1] / beta,
                d2: s[2] / (beta * beta),
                d3: s[3] / (beta * beta * beta),
            }
        } else if x < e3 {
            CamPoint {
                lift: self.lift_m,
                d1: 0.0,
                d2: 0.0,
                d3: 0.0,
            }
        } else if x < e4 {
            // Mirror image of a rise: w runs from 1 (top) to 0 (closing ramp).
            let beta = self.return_rad;
            let w = (e4 - x) / beta;
            let s = law(self.law, self.lift_m - l.h_close, l.v_close * beta, w);
            CamPoint {
                lift: l.h_close + s[0],
                d1: -s[1] / beta,
                d2: s[2] / (beta * beta),
                d3: -s[3] / (beta * beta * beta),
            }
        } else if x < e5 {
            CamPoint {
                lift: l.v_close * (e6 - 0.5 * l.b_close - x),
                d1: -l.v_close,
                d2: 0.0,
                d3: 0.0,
            }
        } else if x < e6 {
            let t = (e6 - x) / l.b_close;
            let [g0, g1, g2, g3] = blend(t);
            let b = l.b_close;
            CamPoint {
                lift: l.v_close * b * g0,
                d1: -l.v_close * g1,
                d2: l.v_close / b * g2,
                d3: -l.v_close / (b * b) * g3,
            }
        } else {
            CamPoint::default()
        }
    }
}

/// (blend width, velocity, height, nominal duration) of an optional ramp; zeros if absent.
fn ramp_constants(r: Option<Ramp>) -> (f64, f64, f64, f64) {
    match r {
        Some(r) => (r.blend_width(), r.velocity(), r.height_m, r.duration_rad),
        None => (0.0, 0.0, 0.0, 0.0),
    }
}

/// Ramp blend: `G(t) = ∫g`, `g = 10t³ − 15t⁴ + 6t⁵`, and `g'`, `g''` (t clamped to [0, 1]).
/// `G(1) = 1/2`, `g(1) = 1`, `g'(0) = g'(1) = g''(0) = g''(1) = 0`.
fn blend(t: f64) -> [f64; 4] {
    let t = t.clamp(0.0, 1.0);
    let t2 = t * t;
    let t3 = t2 * t;
    [
        t2 * t2 * (2.5 - 3.0 * t + t2),
        t3 * (10.0 - 15.0 * t + 6.0 * t2),
        30.0 * t2 * (1.0 - t) * (1.0 - t),
        60.0 * t * (1.0 - 3.0 * t + 2.0 * t2),
    ]
}

/// Rise law `s(u)` and its derivatives with respect to `u` (u clamped to [0, 1]):
/// `s(0) = 0, s'(0) = v, s''(0) = 0, s(1) = h, s'(1) = s''(1) = 0`.
fn law(kind: LiftLaw, h: f64, v: f64, u: f64) -> [f64; 4] {
    let u = u.clamp(0.0, 1.0);
    let u2 = u * u;
    let u3 = u2 * u;
    match kind {
        LiftLaw::Cycloidal => {
            let c = h - 0.5 * v;
            let (sn, cs) = (TAU * u).sin_cos();
            let q = [
                u - u3 + 0.5 * u2 * u2,
                1.0 - 3.0 * u2 + 2.0 * u3,
                6.0 * u * (u - 1.0),
                12.0 * u - 6.0,
            ];
            let cyc = [u - sn / TAU, 1.0 - cs, TAU * sn, TAU * TAU * cs];
            [
                v * q[0] + c * cyc[0],
                v * q[1] + c * cyc[1],
                v * q[2] + c * cyc[2],
                v * q[3] + c * cyc[3],
            ]
        }
        LiftLaw::Polynomial345 => {
            let p = [
                u3 * (10.0 - 15.0 * u + 6.0 * u2),
                30.0 * u2 * (1.0 - u) * (1.0 - u),
                60.0 * u * (1.0 - 3.0 * u + 2.0 * u2),
                60.0 - 360.0 * u + 360.0 * u2,
            ];
            let r = [
                u - 6.0 * u3 + 8.0 * u2 * u2 - 3.0 * u2 * u3,
                1.0 - 18.0 * u2 + 32.0 * u3 - 15.0 * u2 * u2,
                -36.0 * u + 96.0 * u2 - 60.0 * u3,
                -36.0 + 192.0 * u - 180.0 * u2,
            ];
            [
                h * p[0] + v * r[0],
                h * p[1] + v * r[1],
                h * p[2] + v * r[2],
                h * p[3] + v * r[3],
            ]
        }
    }
}

/// Wraps an angle to `[0, 2π)` (NaN stays NaN).
fn wrap(theta: f64) -> f64 {
    let x = theta.rem_euclid(TAU);
    // rem_euclid may round a tiny negative input up to exactly 2π.
    if x >= TAU {
        0.0
    } else {
        x
    }
}

fn finite(what: &'static str, value: f64) -> Result<(), CamError> {
    if value.is_finite() {
        Ok(())
    } else {
        Err(CamError::NonFinite { what, value })
    }
}

fn positive_duration(what: &'static str, duration_rad: f64) -> Result<(), CamError> {
    finite(what, duration_rad)?;
    if duration_rad > 0.0 {
        Ok(())
    } else {
        Err(CamError::NonPositiveDuration { what, duration_rad })
    }
}

/// Which ramp an error is about.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum RampSide {
    /// Opening ramp (before the rise).
    Opening,
    /// Closing ramp (after the return).
    Closing,
}

impl RampSide {
    fn height_name(self) -> &'static str {
        match self {
            RampSide::Opening => "opening ramp height",
            RampSide::Closing => "closing ramp height",
        }
    }
    fn duration_name(self) -> &'static str {
        match self {
            RampSide::Opening => "opening ramp",
            RampSide::Closing => "closing ramp",
        }
    }
}

impl std::fmt::Display for RampSide {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(match self {
            RampSide::Opening => "opening",
            RampSide::Closing => "closing",
        })
    }
}

/// A cam profile: an analytic event cam or an interpolated lift table.
#[derive(Debug, Clone, PartialEq)]
pub enum CamProfile {
    /// Analytic event cam.
    Event(EventCam),
    /// Measured or computed lift table.
    Table(LiftTable),
}

/// Lift and its derivatives with respect to the camshaft angle at one angle.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct CamPoint {
    /// Lift above the base circle `h`, m.
    pub lift: f64,
    /// `dh/dθ`, m/rad.
    pub d1: f64,
    /// `d²h/dθ²`, m/rad².
    pub d2: f64,
    /// `d³h/dθ³`, m/rad³.
    pub d3: f64,
}

impl CamPoint {
    fn nan() -> Self {
        CamPoint {
            lift: f64::NAN,
            d1: f64::NAN,
            d2: f64::NAN,
            d3: f64::NAN,
        }
    }
}

/// Why a cam description was rejected.
#[derive(Debug, thiserror::Error, PartialEq)]
pub enum CamError {
    /// A value is NaN or infinite.
    #[error("the {what} must be a finite number, got {value}")]
    NonFinite {
        /// Which quantity.
        what: &'static str,
        /// The value given.
        value: f64,
    },
    /// A duration that must be positive is not.
    #[error(
        "the {what} duration must be greater than 0, got {duration_rad} rad ({:.3}°)",
        duration_rad.to_degrees()
    )]
    NonPositiveDuration {
        /// Which duration.
        what: &'static str,
        /// The value given, rad.
        duration_rad: f64,
    },
    /// Negative dwell at full lift.
    #[error(
        "the dwell at full lift must be 0 or more, got {dwell_rad} rad ({:.3}°)",
        dwell_rad.to_degrees()
    )]
    NegativeDwell {
        /// The value given, rad.
        dwell_rad: f64,
    },
    /// Lift not positive.
    #[error("the cam lift must be greater than 0, got {lift_m} m")]
    NonPositiveLift {
        /// The value given, m.
        lift_m: f64,
    },
    /// Ramp height not positive.
    #[error(
        "the {which} ramp height must be greater than 0 (leave the ramp out for no ramp), \
         got {height_m} m"
    )]
    NonPositiveRampHeight {
        /// Which ramp.
        which: RampSide,
        /// The value given, m.
        height_m: f64,
    },
    /// Ramp as high as the whole lift.
    #[error(
        "the {which} ramp height ({:.4} mm) must be smaller than the total lift ({:.4} mm)",
        height_m * 1e3, lift_m * 1e3
    )]
    RampTooHigh {
        /// Which ramp.
        which: RampSide,
        /// Ramp height, m.
        height_m: f64,
        /// Total lift, m.
        lift_m: f64,
    },
    /// Ramp so fast that the main law would overshoot the full lift or dip below the ramp.
    #[error(
        "the {which} ramp velocity ({:.5} mm/°) is too high for the {law:?} main law over its \
         duration: the lift would not rise (or fall) monotonically; it must be at most \
         {:.5} mm/° (lengthen or lower the ramp, or lengthen the main event)",
        velocity_m_per_rad * 1e3 * PI / 180.0, max_velocity_m_per_rad * 1e3 * PI / 180.0
    )]
    RampTooFast {
        /// Which ramp.
        which: RampSide,
        /// Main law.
        law: LiftLaw,
        /// Ramp velocity given, m/rad.
        velocity_m_per_rad: f64,
        /// Largest admissible ramp velocity, m/rad.
        max_velocity_m_per_rad: f64,
    },
    /// Event (ramps with their blends, rise, dwell, return) not shorter than a revolution.
    #[error(
        "the event lasts {:.3}° (ramps with their base-circle blends, rise, dwell at full \
         lift and return) but must be shorter than one revolution (360°)",
        support_rad.to_degrees()
    )]
    EventTooLong {
        /// Angle over which the lift is non-zero, rad.
        support_rad: f64,
    },
    /// Lift table: angle and lift lists of different lengths.
    #[error("the lift table has {angles} angles but {lifts} lift values; they must pair up")]
    TableLengthMismatch {
        /// Number of angles.
        angles: usize,
        /// Number of lift values.
        lifts: usize,
    },
    /// Lift table: too few points.
    #[error("the lift table has {points} points; at least {min} are needed for a smooth spline")]
    TableTooFewPoints {
        /// Points given.
        points: usize,
        /// Minimum.
        min: usize,
    },
    /// Lift table: NaN or infinite entry.
    #[error(
        "lift table point {index} is not a finite number (angle {angle_rad} rad, lift {lift_m} m)"
    )]
    TableNonFinite {
        /// Index of the point.
        index: usize,
        /// Angle given, rad.
        angle_rad: f64,
        /// Lift given, m.
        lift_m: f64,
    },
    /// Lift table: angles not strictly increasing.
    #[error(
        "lift table angles must be strictly increasing, but point {index} is at {angle_rad} rad, \
         not after the previous point at {previous_rad} rad"
    )]
    TableNotIncreasing {
        /// Index of the offending point.
        index: usize,
        /// Its angle, rad.
        angle_rad: f64,
        /// Previous angle, rad.
        previous_rad: f64,
    },
    /// Lift table spans more than one revolution.
    #[error(
        "the lift table spans {:.4}° but may cover at most one revolution (360°)",
        span_rad.to_degrees()
    )]
    TableSpanTooLarge {
        /// Last minus first angle, rad.
        span_rad: f64,
    },
    /// Lift table: negative lift.
    #[error("lift table point {index} has negative lift {lift_m} m; lift is measured above the base circle and must be 0 or more")]
    TableNegativeLift {
        /// Index of the point.
        index: usize,
        /// Lift given, m.
        lift_m: f64,
    },
    /// Lift table: no lift at all.
    #[error("the lift table has no lift (all values are 0)")]
    TableNoLift,
    /// Event-only lift table whose ends are not on the base circle.
    #[error(
        "the lift table covers only part of a revolution, so its first and last points must be \
         on the base circle (lift at most {:.0} % of the maximum, {:.4} mm), but they are \
         {:.4} mm and {:.4} mm; give the whole revolution or extend the table to the base circle",
        LIFT_TABLE_END_TOLERANCE * 100.0, LIFT_TABLE_END_TOLERANCE * max_lift_m * 1e3,
        first_lift_m * 1e3, last_lift_m * 1e3
    )]
    TableEndsNotOnBaseCircle {
        /// Lift at the first point, m.
        first_lift_m: f64,
        /// Lift at the last point, m.
        last_lift_m: f64,
        /// Largest lift in the table, m.
        max_lift_m: f64,
    },
    /// Full-revolution table whose last point repeats the first angle with another lift.
    #[error(
        "the lift table's last point is one revolution after its first, so it must repeat its \
         lift (within {:.0} % of the maximum), but the lifts are {:.4} mm and {:.4} mm",
        LIFT_TABLE_END_TOLERANCE * 100.0, first_lift_m * 1e3, last_lift_m * 1e3
    )]
    TablePeriodMismatch {
        /// Lift at the first point, m.
        first_lift_m: f64,
        /// Lift at the last point, m.
        last_lift_m: f64,
    },
    /// Event threshold outside `[0, max lift)`.
    #[error("the event threshold must be at least 0 and below the maximum lift ({:.4} mm), got {threshold_m} m", max_lift_m * 1e3)]
    InvalidThreshold {
        /// Threshold given, m.
        threshold_m: f64,
        /// Maximum lift, m.
        max_lift_m: f64,
    },
}

impl CamError {
    /// The error of a lift table read from a file, in the file's terms: angles in
    /// degrees, lifts in millimetres, and a point given as its 1-based line of the file
    /// (`line_of_point` maps a 0-based point index to that line). Errors that name no
    /// point read as [`std::fmt::Display`] gives them.
    pub fn in_file_units(&self, line_of_point: &dyn Fn(usize) -> usize) -> String {
        match self {
            CamError::TableNonFinite {
                index,
                angle_rad,
                lift_m,
            } => format!(
                "line {}: not a finite number (angle {}°, lift {} mm)",
                line_of_point(*index),
                angle_rad.to_degrees(),
                lift_m * 1e3
            ),
            CamError::TableNotIncreasing {
                index,
                angle_rad,
                previous_rad,
            } => format!(
                "line {}: angle {}° is not after the previous row's {}°: angles must be strictly increasing",
                line_of_point(*index),
                round_for_display(angle_rad.to_degrees()),
                round_for_display(previous_rad.to_degrees())
            ),
            CamError::TableNegativeLift { index, lift_m } => format!(
                "line {}: lift {} mm is negative; lift is measured above the base circle and must be 0 or more",
                line_of_point(*index),
                round_for_display(lift_m * 1e3)
            ),
            other => other.to_string(),
        }
    }
}

/// A value converted back to the file's unit, rounded to 12 significant digits so that
/// the degree → radian → degree round trip prints what the file says (`10`, not
/// `10.000000000000002`).
fn round_for_display(x: f64) -> f64 {
    if x == 0.0 || !x.is_finite() {
        return x;
    }
    let digits = 12 - x.abs().log10().ceil() as i32;
    if !(-290..=290).contains(&digits) {
        return x;
    }
    let scale = 10f64.powi(digits);
    (x * scale).round() / scale
}

/// Lift table interpolated by a C² cubic spline.
///
/// Built with [`LiftTable::new`]; see there for the interpolation rules.
#[derive(Debug, Clone, PartialEq)]
pub struct LiftTable {
    /// First table angle wrapped to `[0, 2π)`; knots are relative to it.
    start: f64,
    /// Spline knots relative to `start`, increasing from 0. For a periodic table the last
    /// knot is at 2π and repeats the first.
    knots: Vec<f64>,
    /// Lift at the knots.
    values: Vec<f64>,
    /// Second derivative at the knots.
    second: Vec<f64>,
    periodic: bool,
    /// Last knot (end of the support for an event table, 2π for a periodic one).
    span: f64,
    max_lift: f64,
    window: (f64, f64),
    threshold: f64,
}

impl LiftTable {
    /// Builds a lift table from `(angle, lift)` points.
    ///
    /// Requirements: equal lengths, at least [`LIFT_TABLE_MIN_POINTS`] points, finite
    /// values, strictly increasing angles (any start), a span of at most 2π, lift ≥ 0 and
    /// not all zero.
    ///
    /// *Full revolution (periodic).* When the gap left to close the revolution,
    /// `2π − span`, is at most 1.5 × the largest table spacing, the table is taken as the
    /// whole revolution and interpolated by a periodic cubic spline (C² everywhere,
    /// including across the wrap). If the last point is exactly one revolution after the
    /// first (gap < 1e-9 rad) it is the same cam point: its lift must agree with the first
    /// within [`LIFT_TABLE_END_TOLERANCE`] of the maximum and the two are averaged.
    ///
    /// *Event only.* Otherwise the lift is 0 outside the table. Its first and last lifts
    /// must be at most [`LIFT_TABLE_END_TOLERANCE`] (1 %) of the maximum and are then set
    /// to exactly 0. So that the lift joins the base circle with continuous velocity *and*
    /// acceleration (h = h' = h'' = 0 at both ends, which neither a natural nor a clamped
    /// spline gives alone), one extra spline knot with a free value is placed at the middle
    /// of the first and of the last interval; the free values are chosen so that the slope
    /// is 0 at both ends of a natural spline (h'' = 0 there).
    ///
    /// Interpolation error for a smooth lift `f` sampled at spacing `Δ`: about
    /// `(5/384)·Δ⁴·max|f⁗|` in lift and `(3/8)·Δ²·max|f⁗|` in acceleration. A spline can
    /// undershoot slightly between points near the ends of the event (by the same order).
    /// [`LiftTable::max_lift`] is the maximum of the spline, not of the data.
    pub fn new(angles_rad: &[f64], lift_m: &[f64]) -> Result<Self, CamError> {
        if angles_rad.len() != lift_m.len() {
            return Err(CamError::TableLengthMismatch {
                angles: angles_rad.len(),
                lifts: lift_m.len(),
            });
        }
        let n = angles_rad.len();
        if n < LIFT_TABLE_MIN_POINTS {
            return Err(CamError::TableTooFewPoints {
                points: n,
                min: LIFT_TABLE_MIN_POINTS,
            });
        }
        for (index, (&a, &y)) in angles_rad.iter().zip(lift_m).enumerate() {
            if !a.is_finite() || !y.is_finite() {
                return Err(CamError::TableNonFinite {
                    index,
                    angle_rad: a,
                    lift_m: y,
                });
            }
        }
        let mut max_spacing: f64 = 0.0;
        for i in 1..n {
            let d = angles_rad[i] - angles_rad[i - 1];
            if d <= 0.0 {
                return Err(CamError::TableNotIncreasing {
                    index: i,
                    angle_rad: angles_rad[i],
                    previous_rad: angles_rad[i - 1],
                });
            }
            max_spacing = max_spacing.max(d);
        }
        let a0 = angles_rad[0];
        let span = angles_rad[n - 1] - a0;
        const SAME_ANGLE: f64 = 1e-9;
        if span > TAU + SAME_ANGLE {
            return Err(CamError::TableSpanTooLarge { span_rad: span });
        }
        for (index, &y) in lift_m.iter().enumerate() {
            if y < 0.0 {
                return Err(CamError::TableNegativeLift { index, lift_m: y });
            }
        }
        let data_max = lift_m.iter().fold(0.0_f64, |m, &y| m.max(y));
        if data_max <= 0.0 {
            return Err(CamError::TableNoLift);
        }
        let gap = TAU - span;
        let start = wrap(a0);
        let rel: Vec<f64> = angles_rad.iter().map(|a| a - a0).collect();

        let (knots, values, second, periodic) = if gap <= 1.5 * max_spacing {
            let (mut x, mut y) = (rel, lift_m.to_vec());
            if gap < SAME_ANGLE {
                let (first, last) = (y[0], y[n - 1]);
                if (first - last).abs() > LIFT_TABLE_END_TOLERANCE * data_max {
                    return Err(CamError::TablePeriodMismatch {
                        first_lift_m: first,
                        last_lift_m: last,
                    });
                }
                x.pop();
                y.pop();
                y[0] = 0.5 * (first + last);
            }
            let m = periodic_spline(&x, &y);
            // Closing knot at 2π repeating the first, so every angle falls in an interval.
            x.push(TAU);
            y.push(y[0]);
            let mut m = m;
            m.push(m[0]);
            (x, y, m, true)
        } else {
            let (first, last) = (lift_m[0], lift_m[n - 1]);
            let limit = LIFT_TABLE_END_TOLERANCE * data_max;
            if first > limit || last > limit {
                return Err(CamError::TableEndsNotOnBaseCircle {
                    first_lift_m: first,
                    last_lift_m: last,
                    max_lift_m: data_max,
                });
            }
            let (x, y, m) = event_spline(&rel, lift_m);
            (x, y, m, false)
        };

        let span = *knots.last().unwrap_or(&0.0);
        let mut table = LiftTable {
            start,
            knots,
            values,
            second,
            periodic,
            span,
            max_lift: 0.0,
            window: (0.0, 0.0),
            threshold: 0.0,
        };
        table.max_lift = table.spline_max();
        table.window = table.support_window();
        Ok(table)
    }

    /// The same table with an event threshold (e.g. the opening ramp height of a measured
    /// cam), `0 ≤ threshold < max lift`; see [`CamProfile::event_threshold`].
    pub fn with_event_threshold(mut self, threshold_m: f64) -> Result<Self, CamError> {
        if !(threshold_m >= 0.0 && threshold_m < self.max_lift) {
            return Err(CamError::InvalidThreshold {
                threshold_m,
                max_lift_m: self.max_lift,
            });
        }
        self.threshold = threshold_m;
        Ok(self)
    }

    /// Whether the table was taken as a whole revolution (periodic spline).
    pub fn is_periodic(&self) -> bool {
        self.periodic
    }

    /// Largest lift of the spline, m.
    pub fn max_lift(&self) -> f64 {
        self.max_lift
    }

    /// Lift and derivatives at camshaft angle `theta` (any real, wrapped). O(log n).
    pub fn evaluate(&self, theta: f64) -> CamPoint {
        if !theta.is_finite() {
            return CamPoint::nan();
        }
        let x = wrap(theta - self.start);
        if x.is_nan() {
            return CamPoint::nan();
        }
        if x > self.span || self.knots.len() < 2 {
            return CamPoint::default();
        }
        let last = self.knots.len() - 2;
        let i = self
            .knots
            .partition_point(|&k| k <= x)
            .saturating_sub(1)
            .min(last);
        self.piece(i, x)
    }

    /// Spline on interval `i` at relative angle `x`.
    fn piece(&self, i: usize, x: f64) -> CamPoint {
        let (x0, x1) = (self.knots[i], self.knots[i + 1]);
        let (y0, y1) = (self.values[i], self.values[i + 1]);
        let (m0, m1) = (self.second[i], self.second[i + 1]);
        let h = x1 - x0;
        let a = x1 - x;
        let b = x - x0;
        CamPoint {
            lift: (m0 * a * a * a + m1 * b * b * b) / (6.0 * h)
                + (y0 / h - m0 * h / 6.0) * a
                + (y1 / h - m1 * h / 6.0) * b,
            d1: (m1 * b * b - m0 * a * a) / (2.0 * h) + (y1 - y0) / h - (m1 - m0) * h / 6.0,
            d2: (m0 * a + m1 * b) / h,
            d3: (m1 - m0) / h,
        }
    }

    /// Maximum of the spline: knot values and interior stationary points of each piece.
    fn spline_max(&self) -> f64 {
        let mut best = self.values.iter().fold(0.0_f64, |m, &y| m.max(y));
        for i in 0..self.knots.len() - 1 {
            let (x0, x1) = (self.knots[i], self.knots[i + 1]);
            let h = x1 - x0;
            let (y0, y1) = (self.values[i], self.values[i + 1]);
            let (m0, m1) = (self.second[i], self.second[i + 1]);
            // s'(x0 + b) = A b² + B b + C with a = h − b.
            let qa = (m1 - m0) / (2.0 * h);
            let qb = m0;
            let qc = -m0 * h / 2.0 + (y1 - y0) / h - (m1 - m0) * h / 6.0;
            let mut roots = [f64::NAN; 2];
            if qa.abs() > 1e-300 {
                let disc = qb * qb - 4.0 * qa * qc;
                if disc >= 0.0 {
                    let sq = disc.sqrt();
                    roots = [(-qb + sq) / (2.0 * qa), (-qb - sq) / (2.0 * qa)];
                }
            } else if qb.abs() > 1e-300 {
                roots[0] = -qc / qb;
            }
            for r in roots {
                if r > 0.0 && r < h {
                    best = best.max(self.piece(i, x0 + r).lift);
                }
            }
        }
        best
    }

    /// (open, close) of the non-zero lift, open in `[0, 2π)`.
    fn support_window(&self) -> (f64, f64) {
        if !self.periodic {
            return (self.start, self.start + self.span);
        }
        // Longest circular run of base-circle knots (lift ≤ 1e-9 of the maximum).
        let n = self.knots.len() - 1; // distinct knots
        let zero = |i: usize| self.values[i % n] <= 1e-9 * self.max_lift;
        let mut best: Option<(usize, usize)> = None; // (first zero index, run length)
        let mut i = 0;
        while i < n {
            if zero(i) && !zero(i + n - 1) {
                let mut len = 0;
                while len < n && zero(i + len) {
                    len += 1;
                }
                if best.is_none_or(|(_, l)| len > l) {
                    best = Some((i, len));
                }
            }
            i += 1;
        }
        match best {
            Some((first, len)) if len >= 2 => {
                let last_zero = (first + len - 1) % n;
                let open = wrap(self.start + self.knots[last_zero]);
                let mut close = wrap(self.start + self.knots[first]);
                while close <= open {
                    close += TAU;
                }
                (open, close)
            }
            _ => (self.start, self.start + TAU),
        }
    }
}

/// Solves a tridiagonal system (sub `a`, diagonal `b`, super `c`, right side `d`) in place
/// of `d`. `a[0]` and `c[n−1]` are ignored. The matrices used here are diagonally dominant.
fn thomas(a: &[f64], b: &[f64], c: &[f64], d: &mut [f64]) {
    let n = d.len();
    if n == 0 {
        return;
    }
    let mut cp = vec![0.0; n];
    let mut beta = b[0];
    d[0] /= beta;
    for i in 1..n {
        cp[i - 1] = c[i - 1] / beta;
        beta = b[i] - a[i] * cp[i - 1];
        d[i] = (d[i] - a[i] * d[i - 1]) / beta;
    }
    for i in (0..n - 1).rev() {
        d[i] -= cp[i] * d[i + 1];
    }
}

/// Second derivatives of the natural cubic spline (`M = 0` at both ends) through `(x, y)`.
fn natural_spline(x: &[f64], y: &[f64]) -> Vec<f64> {
    let n = x.len();
    let mut m = vec![0.0; n];
    if n < 3 {
        return m;
    }
    let k = n - 2;
    let (mut a, mut b, mut c, mut d) = (vec![0.0; k], vec![0.0; k], vec![0.0; k], vec![0.0; k]);
    for j in 0..k {
        let i = j + 1;
        let h0 = x[i] - x[i - 1];
        let h1 = x[i + 1] - x[i];
        a[j] = h0;
        b[j] = 2.0 * (h0 + h1);
        c[j] = h1;
        d[j] = 6.0 * ((y[i + 1] - y[i]) / h1 - (y[i] - y[i - 1]) / h0);
    }
    thomas(&a, &b, &c, &mut d);
    m[1..n - 1].copy_from_slice(&d);
    m
}

/// Slopes of a spline at its first and last knots.
fn end_slopes(x: &[f64], y: &[f64], m: &[f64]) -> (f64, f64) {
    let n = x.len();
    let h0 = x[1] - x[0];
    let hn = x[n - 1] - x[n - 2];
    (
        (y[1] - y[0]) / h0 - h0 * (2.0 * m[0] + m[1]) / 6.0,
        (y[n - 1] - y[n - 2]) / hn + hn * (m[n - 2] + 2.0 * m[n - 1]) / 6.0,
    )
}

/// Event-table spline: zero lift, slope and curvature at both ends, through the data.
/// Returns (knots, values, second derivatives) including the two free mid-interval knots.
fn event_spline(x: &[f64], y: &[f64]) -> (Vec<f64>, Vec<f64>, Vec<f64>) {
    let n = x.len();
    let mut kx = Vec::with_capacity(n + 2);
    let mut ky = Vec::with_capacity(n + 2);
    kx.push(x[0]);
    ky.push(0.0);
    kx.push(0.5 * (x[0] + x[1]));
    ky.push(0.0);
    for i in 1..n - 1 {
        kx.push(x[i]);
        ky.push(y[i]);
    }
    kx.push(0.5 * (x[n - 2] + x[n - 1]));
    ky.push(0.0);
    kx.push(x[n - 1]);
    ky.push(0.0);
    let (p1, p2) = (1, kx.len() - 2);

    // The natural spline is linear in the knot values: find the two free values that
    // make both end slopes zero by superposition.
    let base = end_slopes(&kx, &ky, &natural_spline(&kx, &ky));
    let unit = |p: usize| {
        let mut e = vec![0.0; kx.len()];
        e[p] = 1.0;
        end_slopes(&kx, &e, &natural_spline(&kx, &e))
    };
    let (a00, a10) = unit(p1);
    let (a01, a11) = unit(p2);
    let det = a00 * a11 - a01 * a10;
    let v1 = (-base.0 * a11 + base.1 * a01) / det;
    let v2 = (-base.1 * a00 + base.0 * a10) / det;
    ky[p1] = v1;
    ky[p2] = v2;
    let m = natural_spline(&kx, &ky);
    (kx, ky, m)
}

/// Second derivatives of the periodic cubic spline through `(x, y)` with period 2π
/// (x relative, starting at 0, last < 2π).
fn periodic_spline(x: &[f64], y: &[f64]) -> Vec<f64> {
    let n = x.len();
    let h = |i: usize| {
        if i + 1 < n {
            x[i + 1] - x[i]
        } else {
            TAU - x[n - 1] + x[0]
        }
    };
    let yy = |i: usize| y[i % n];
    let (mut a, mut b, mut c, mut d) = (vec![0.0; n], vec![0.0; n], vec![0.0; n], vec![0.0; n]);
    for i in 0..n {
        let hp = h((i + n - 1) % n);
        let hi = h(i);
        a[i] = hp;
        b[i] = 2.0 * (hp + hi);
        c[i] = hi;
        d[i] = 6.0 * ((yy(i + 1) - y[i]) / hi - (y[i] - yy(i + n - 1)) / hp);
    }
    // Cyclic tridiagonal (Sherman–Morrison): corners A[0][n−1] = a[0], A[n−1][0] = c[n−1].
    let top_right = a[0];
    let bottom_left = c[n - 1];
    let gamma = -b[0];
    let mut bb = b.clone();
    bb[0] -= gamma;
    bb[n - 1] -= bottom_left * top_right / gamma;
    thomas(&a, &bb, &c, &mut d);
    let mut z = vec![0.0; n];
    z[0] = gamma;
    z[n - 1] = bottom_left;
    thomas(&a, &bb, &c, &mut z);
    let fact = (d[0] + top_right * d[n - 1] / gamma) / (1.0 + z[0] + top_right * z[n - 1] / gamma);
    for (di, zi) in d.iter_mut().zip(&z) {
        *di -= fact * zi;
    }
    d
}

impl CamProfile {
    /// Lift and derivatives at camshaft angle `theta` (any real; wrapped to `[0, 2π)`).
    /// Continuous lift, `d1`, `d2` everywhere; NaN in, NaN out; no allocation.
    pub fn evaluate(&self, theta: f64) -> CamPoint {
        match self {
            CamProfile::Event(c) => c.evaluate(theta),
            CamProfile::Table(t) => t.evaluate(theta),
        }
    }

    /// Largest lift above the base circle, m.
    pub fn max_lift(&self) -> f64 {
        match self {
            CamProfile::Event(c) => c.lift_m,
            CamProfile::Table(t) => t.max_lift(),
        }
    }

    /// `(open, close)`: the angles (rad) between which the lift is non-zero, open in
    /// `[0, 2π)` and close in `(open, open + 2π]`.
    ///
    /// For an event cam this includes the ramps and their base-circle blends, so `open` is
    /// `open_rad − RAMP_BLEND_FRACTION·ramp duration/2` (wrapped). For an event-only table
    /// it is the first and last table angles; for a full-revolution table, the table
    /// points bounding the longest run of zero-lift points (the whole revolution when
    /// there is no such run).
    pub fn event_window(&self) -> (f64, f64) {
        match self {
            CamProfile::Event(c) => {
                let l = c.layout();
                (l.start, l.start + l.ends[6])
            }
            CamProfile::Table(t) => t.window,
        }
    }

    /// Lift above which the follower is "on the event" (main lift, above the ramps): the
    /// opening ramp height (0 without ramp). For a table, the value set with
    /// [`LiftTable::with_event_threshold`] (0 by default).
    pub fn event_threshold(&self) -> f64 {
        match self {
            CamProfile::Event(c) => c.opening_ramp.map_or(0.0, |r| r.height_m),
            CamProfile::Table(t) => t.threshold,
        }
    }
}

/// Radius of curvature of the cam surface under a flat-faced follower:
/// `r_base + h + h''` (h'' in m/rad²). Negative would mean the follower cannot follow
/// (cusp); the follower face must be wide enough for the contact offset `h'`.
pub fn flat_follower_curvature_radius(base_radius_m: f64, p: &CamPoint) -> f64 {
    base_radius_m + p.lift + p.d2
}

/// Pressure angle (rad) of an in-line roller follower: `atan(h' / R)` with the pitch
/// radius `R = r_base + r_roller + h`. Positive while the lift rises.
pub fn roller_pressure_angle(base_radius_m: f64, roller_radius_m: f64, p: &CamPoint) -> f64 {
    let r = base_radius_m + roller_radius_m + p.lift;
    (p.d1 / r).atan()
}

/// Radius of curvature of the cam surface under an in-line roller follower:
/// `ρ_p − r_roller`, with the pitch-curve radius
/// `ρ_p = (R² + h'²)^{3/2} / (R² + 2h'² − R h'')`, `R = r_base + r_roller + h`.
/// Negative means a concave flank (the roller must be smaller than `|ρ_p|` there);
/// infinite at an inflection of the pitch curve.
pub fn roller_curvature_radius(base_radius_m: f64, roller_radius_m: f64, p: &CamPoint) -> f64 {
    let r = base_radius_m + roller_radius_m + p.lift;
    let h1 = p.d1;
    let num = (r * r + h1 * h1).powf(1.5);
    let den = r * r + 2.0 * h1 * h1 - r * p.d2;
    num / den - roller_radius_m
}
