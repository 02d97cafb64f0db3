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
//! [`CamProfile::Table`] reads the study's measured [`LiftTable`]: `(angle, lift)` points
//! interpolated by a C² cubic spline. The table, its spline and its [`LiftTableError`]
//! are study data, defined in `crate::study::lift_table` (the study checks a table with
//! that spline while the file's lines are known) and re-exported here; see
//! [`LiftTable::new`] for the full-revolution / event-only rules and end conditions.
//! [`LiftTable::evaluate`] gives the spline as a [`CamPoint`], and [`CamError::Table`]
//! carries a table's error with its message unchanged.
//!
//! # Contact geometry
//!
//! [`flat_follower_curvature_radius`], [`roller_pressure_angle`] and
//! [`roller_curvature_radius`] give the cam radius of curvature and pressure angle needed
//! for the contact (Hertz) model from a [`CamPoint`].

use std::f64::consts::{PI, TAU};

use crate::study::lift_table::wrap;
pub use crate::study::lift_table::{
    LiftTable, LiftTableError, LIFT_TABLE_END_TOLERANCE, LIFT_TABLE_MIN_POINTS,
};

/// Width of the base-circle blend of a ramp, as a fraction of the ramp's nominal duration.
/// The blend is centred on the nominal ramp start (opening) or end (closing).
pub const RAMP_BLEND_FRACTION: f64 = 0.2;

/// Largest `V / H` (ramp velocity × rise duration over main lift) accepted for
/// [`LiftLaw::Cycloidal`]: above it the cycloidal part of the law would turn negative.
pub const CYCLOIDAL_MAX_RAMP_RATIO: f64 = 2.0;

/// Largest `V / H` accepted for [`LiftLaw::Polynomial345`]: above it the law is no longer
/// monotone and overshoots the full lift (exact limit, see the module documentation).
pub const POLY345_MAX_RAMP_RATIO: f64 = 2.5;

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
    /// A lift table (or its event threshold) was rejected: the table's own error, whose
    /// message is shown unchanged.
    #[error(transparent)]
    Table(#[from] LiftTableError),
}

impl LiftTable {
    /// Lift and derivatives at camshaft angle `theta` (any real, wrapped). O(log n).
    pub fn evaluate(&self, theta: f64) -> CamPoint {
        let [lift, d1, d2, d3] = self.lift_and_derivatives(theta);
        CamPoint { lift, d1, d2, d3 }
    }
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
            CamProfile::Table(t) => t.event_window(),
        }
    }

    /// Lift above which the follower is "on the event" (main lift, above the ramps): the
    /// opening ramp height (0 without ramp). For a table, the value set with
    /// [`LiftTable::with_event_threshold`] (0 by default).
    pub fn event_threshold(&self) -> f64 {
        match self {
            CamProfile::Event(c) => c.opening_ramp.map_or(0.0, |r| r.height_m),
            CamProfile::Table(t) => t.event_threshold(),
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
