//! The study's measured cam lift table and the spline that interpolates it.
//!
//! Contract: a [`LiftTable`] is a validated table of `(angle, lift)` points (angles in rad,
//! lifts in m above the base circle; the study file gives degrees and millimetres) and the
//! C² cubic spline through them: periodic when the table covers the whole revolution,
//! joined to the base circle with zero lift, velocity and acceleration when it covers
//! only the event ([`LiftTable::new`] gives the rules). [`LiftTable::new`] says why a
//! table is refused with a [`LiftTableError`], and [`LiftTableError::in_file_units`]
//! rewords it in the file's lines, degrees and millimetres. Evaluation
//! ([`LiftTable::lift_and_derivatives`]) accepts any real angle, never panics and never
//! allocates.
//!
//! It is study data: the study reader builds the spline to check a table while the file's
//! lines are known, so a bad table is reported by line among the study's other errors;
//! the model's cam (`crate::model::cam`, which re-exports these items) reads the same
//! table as `CamProfile::Table` and wraps [`LiftTableError`] in its `CamError`.

use std::f64::consts::TAU;

/// Minimum number of points of a [`LiftTable`].
pub const LIFT_TABLE_MIN_POINTS: usize = 8;

/// Largest end-point lift of an event-only [`LiftTable`], as a fraction of its maximum lift.
pub const LIFT_TABLE_END_TOLERANCE: f64 = 0.01;

/// Why a lift table (or its event threshold) was rejected.
#[derive(Debug, thiserror::Error, PartialEq)]
pub enum LiftTableError {
    /// Angle and lift lists of different lengths.
    #[error("the lift table has {angles} angles but {lifts} lift values; they must pair up")]
    LengthMismatch {
        /// Number of angles.
        angles: usize,
        /// Number of lift values.
        lifts: usize,
    },
    /// Too few points.
    #[error("the lift table has {points} points; at least {min} are needed for a smooth spline")]
    TooFewPoints {
        /// Points given.
        points: usize,
        /// Minimum.
        min: usize,
    },
    /// NaN or infinite entry.
    #[error(
        "lift table point {index} is not a finite number (angle {angle_rad} rad, lift {lift_m} m)"
    )]
    NonFinite {
        /// Index of the point.
        index: usize,
        /// Angle given, rad.
        angle_rad: f64,
        /// Lift given, m.
        lift_m: f64,
    },
    /// Angles not strictly increasing.
    #[error(
        "lift table angles must be strictly increasing, but point {index} is at {angle_rad} rad, \
         not after the previous point at {previous_rad} rad"
    )]
    NotIncreasing {
        /// Index of the offending point.
        index: usize,
        /// Its angle, rad.
        angle_rad: f64,
        /// Previous angle, rad.
        previous_rad: f64,
    },
    /// The table spans more than one revolution.
    #[error(
        "the lift table spans {:.4}° but may cover at most one revolution (360°)",
        span_rad.to_degrees()
    )]
    SpanTooLarge {
        /// Last minus first angle, rad.
        span_rad: f64,
    },
    /// Negative lift.
    #[error("lift table point {index} has negative lift {lift_m} m; lift is measured above the base circle and must be 0 or more")]
    NegativeLift {
        /// Index of the point.
        index: usize,
        /// Lift given, m.
        lift_m: f64,
    },
    /// No lift at all.
    #[error("the lift table has no lift (all values are 0)")]
    NoLift,
    /// Event-only lift table whose ends are not on the base circle.
    #[error(
        "the lift table covers only part of a revolution, so its first and last points must be \
         on the base circle (lift at most {:.0} % of the maximum, {:.4} mm), but they are \
         {:.4} mm and {:.4} mm; give the whole revolution or extend the table to the base circle",
        LIFT_TABLE_END_TOLERANCE * 100.0, LIFT_TABLE_END_TOLERANCE * max_lift_m * 1e3,
        first_lift_m * 1e3, last_lift_m * 1e3
    )]
    EndsNotOnBaseCircle {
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
    PeriodMismatch {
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

impl LiftTableError {
    /// The error of a lift table read from a file, in the file's terms: angles in
    /// degrees, lifts in millimetres, and a point given as its 1-based line of the file
    /// (`line_of_point` maps a 0-based point index to that line). Errors that name no
    /// point read as [`std::fmt::Display`] gives them.
    pub fn in_file_units(&self, line_of_point: &dyn Fn(usize) -> usize) -> String {
        match self {
            LiftTableError::NonFinite {
                index,
                angle_rad,
                lift_m,
            } => format!(
                "line {}: not a finite number (angle {}°, lift {} mm)",
                line_of_point(*index),
                angle_rad.to_degrees(),
                lift_m * 1e3
            ),
            LiftTableError::NotIncreasing {
                index,
                angle_rad,
                previous_rad,
            } => format!(
                "line {}: angle {}° is not after the previous row's {}°: angles must be strictly increasing",
                line_of_point(*index),
                round_for_display(angle_rad.to_degrees()),
                round_for_display(previous_rad.to_degrees())
            ),
            LiftTableError::NegativeLift { index, lift_m } => format!(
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

/// The study's measured lift table, interpolated by a C² cubic spline.
///
/// Built with [`LiftTable::new`]; see there for the interpolation rules. The model reads
/// it as a cam profile (`crate::model::cam::CamProfile::Table`, whose `evaluate` packs
/// [`LiftTable::lift_and_derivatives`] into the model's cam point).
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
    ///
    /// # Errors
    /// A [`LiftTableError`] naming the first rule the points break (and the point, where
    /// one is at fault).
    pub fn new(angles_rad: &[f64], lift_m: &[f64]) -> Result<Self, LiftTableError> {
        if angles_rad.len() != lift_m.len() {
            return Err(LiftTableError::LengthMismatch {
                angles: angles_rad.len(),
                lifts: lift_m.len(),
            });
        }
        let n = angles_rad.len();
        if n < LIFT_TABLE_MIN_POINTS {
            return Err(LiftTableError::TooFewPoints {
                points: n,
                min: LIFT_TABLE_MIN_POINTS,
            });
        }
        for (index, (&a, &y)) in angles_rad.iter().zip(lift_m).enumerate() {
            if !a.is_finite() || !y.is_finite() {
                return Err(LiftTableError::NonFinite {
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
                return Err(LiftTableError::NotIncreasing {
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
            return Err(LiftTableError::SpanTooLarge { span_rad: span });
        }
        for (index, &y) in lift_m.iter().enumerate() {
            if y < 0.0 {
                return Err(LiftTableError::NegativeLift { index, lift_m: y });
            }
        }
        let data_max = lift_m.iter().fold(0.0_f64, |m, &y| m.max(y));
        if data_max <= 0.0 {
            return Err(LiftTableError::NoLift);
        }
        let gap = TAU - span;
        let start = wrap(a0);
        let rel: Vec<f64> = angles_rad.iter().map(|a| a - a0).collect();

        let (knots, values, second, periodic) = if gap <= 1.5 * max_spacing {
            let (mut x, mut y) = (rel, lift_m.to_vec());
            if gap < SAME_ANGLE {
                let (first, last) = (y[0], y[n - 1]);
                if (first - last).abs() > LIFT_TABLE_END_TOLERANCE * data_max {
                    return Err(LiftTableError::PeriodMismatch {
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
                return Err(LiftTableError::EndsNotOnBaseCircle {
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
    /// cam), `0 ≤ threshold < max lift`; see
    /// `crate::model::cam::CamProfile::event_threshold`.
    ///
    /// # Errors
    /// [`LiftTableError::InvalidThreshold`] when the threshold is outside `[0, max lift)`
    /// (or not a number).
    pub fn with_event_threshold(mut self, threshold_m: f64) -> Result<Self, LiftTableError> {
        if !(threshold_m >= 0.0 && threshold_m < self.max_lift) {
            return Err(LiftTableError::InvalidThreshold {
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

    /// Event threshold set with [`LiftTable::with_event_threshold`] (0 by default), m.
    pub fn event_threshold(&self) -> f64 {
        self.threshold
    }

    /// `(open, close)` of the non-zero lift, rad, open in `[0, 2π)` and close in
    /// `(open, open + 2π]`: the first and last angles of an event-only table; for a
    /// full-revolution table the points bounding its longest run of zero-lift points (the
    /// whole revolution when there is no such run).
    pub fn event_window(&self) -> (f64, f64) {
        self.window
    }

    /// `[h, dh/dθ, d²h/dθ², d³h/dθ³]` (m, m/rad, m/rad², m/rad³) of the spline at camshaft
    /// angle `theta` (any real, wrapped to one revolution). All zero outside an event-only
    /// table, all NaN for a non-finite angle; O(log n), no allocation.
    pub fn lift_and_derivatives(&self, theta: f64) -> [f64; 4] {
        if !theta.is_finite() {
            return [f64::NAN; 4];
        }
        let x = wrap(theta - self.start);
        if x.is_nan() {
            return [f64::NAN; 4];
        }
        if x > self.span || self.knots.len() < 2 {
            return [0.0; 4];
        }
        let last = self.knots.len() - 2;
        let i = self
            .knots
            .partition_point(|&k| k <= x)
            .saturating_sub(1)
            .min(last);
        self.piece(i, x)
    }

    /// Spline on interval `i` at relative angle `x`: `[h, h', h'', h''']`.
    fn piece(&self, i: usize, x: f64) -> [f64; 4] {
        let (x0, x1) = (self.knots[i], self.knots[i + 1]);
        let (y0, y1) = (self.values[i], self.values[i + 1]);
        let (m0, m1) = (self.second[i], self.second[i + 1]);
        let h = x1 - x0;
        let a = x1 - x;
        let b = x - x0;
        [
            (m0 * a * a * a + m1 * b * b * b) / (6.0 * h)
                + (y0 / h - m0 * h / 6.0) * a
                + (y1 / h - m1 * h / 6.0) * b,
            (m1 * b * b - m0 * a * a) / (2.0 * h) + (y1 - y0) / h - (m1 - m0) * h / 6.0,
            (m0 * a + m1 * b) / h,
            (m1 - m0) / h,
        ]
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
                    best = best.max(self.piece(i, x0 + r)[0]);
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

/// Wraps an angle to `[0, 2π)` (NaN stays NaN). The model's event cams wrap with it too,
/// so a table and an event cam put an angle on the same revolution.
pub(crate) fn wrap(theta: f64) -> f64 {
    let x = theta.rem_euclid(TAU);
    // rem_euclid may round a tiny negative input up to exactly 2π.
    if x >= TAU {
        0.0
    } else {
        x
    }
}
