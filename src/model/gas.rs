//! Cylinder pressure against crank angle, and its timing against the cam.
//!
//! Contract: a [`CylinderPressure`] is a validated table of absolute cylinder pressure
//! over one four-stroke cycle (720° of crank), read periodically with linear
//! interpolation; a [`GasLoad`] places it on the cam: it turns a cam angle θ of the
//! model's frame into a crank angle φ and returns the pressure difference across the
//! valve head, `Δp = p_cyl(φ) − p_port` (Pa), which the excitation table carries and
//! the gas-force element ([`super::network::GasLaw`]) multiplies by its area.
//!
//! Conventions (written for the study author in `studies/README.md`):
//! - crank angle φ in degrees, 0 at top dead centre of the compression stroke (firing
//!   TDC), increasing with rotation; one cycle is 720° (seed 004, fig. 8 uses this origin);
//! - the camshaft turns at half the crank speed, so `φ = φ_peak + 2·(θ − θ_peak)` where
//!   θ_peak is the cam angle of the cam's peak lift and φ_peak the crank angle the study
//!   gives for it (`[gas] peak_lift_crank_deg`, e.g. about 460° for an intake valve whose
//!   peak lift is 100° after the gas-exchange TDC at 360°);
//! - pressures are absolute, in bar in the study, Pa here.
//!
//! Linear interpolation (not a spline): a measured pressure trace rises steeply at
//! combustion and a spline through it overshoots; the force enters the equations as an
//! external load, so a kink between rows costs RK4 nothing but local smoothness.

use std::f64::consts::PI;

use super::cam::CamProfile;

/// One cycle's absolute cylinder pressure against crank angle.
#[derive(Debug, Clone, PartialEq)]
pub struct CylinderPressure {
    crank_deg: Vec<f64>,
    pressure_pa: Vec<f64>,
}

/// Why a pressure table was rejected: the 0-based row it concerns (when one row is at
/// fault) and what was expected.
#[derive(Debug, Clone, PartialEq)]
pub struct TableError {
    /// Row (0-based) at fault, if one is.
    pub row: Option<usize>,
    /// True when the pressure column is at fault (false: the crank angles, or the
    /// table as a whole).
    pub in_pressure: bool,
    /// What is wrong and what was expected.
    pub message: String,
}

impl std::fmt::Display for TableError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self.row {
            Some(r) => write!(f, "row {}: {}", r + 1, self.message),
            None => write!(f, "{}", self.message),
        }
    }
}

fn whole(message: String) -> TableError {
    TableError {
        row: None,
        in_pressure: false,
        message,
    }
}

fn at_row(row: usize, message: String) -> TableError {
    TableError {
        row: Some(row),
        in_pressure: false,
        message,
    }
}

/// Degrees of crank in one four-stroke cycle.
pub const CYCLE_DEG: f64 = 720.0;

impl CylinderPressure {
    /// Validates a table of crank angles (deg) and absolute pressures (bar).
    ///
    /// # Errors
    /// A sentence saying what is wrong and what was expected: fewer than 2 rows, lengths
    /// that differ, a non-finite or negative value, angles that do not strictly
    /// increase, a table that does not cover the 720° cycle (its span, plus the closing
    /// step from the last row back to the first, must be 720° with no step longer than
    /// the longest step inside the table), or a closed table (span exactly 720°) whose
    /// first and last pressures disagree.
    pub fn new(crank_deg: &[f64], pressure_bar: &[f64]) -> Result<CylinderPressure, TableError> {
        if crank_deg.len() != pressure_bar.len() {
            return Err(whole(format!(
                "{} crank angles but {} pressures: expected one pressure per angle",
                crank_deg.len(),
                pressure_bar.len()
            )));
        }
        if crank_deg.len() < 2 {
            return Err(whole(format!(
                "{} row(s): expected at least 2 rows `crank_deg, pressure_bar`",
                crank_deg.len()
            )));
        }
        for (i, (a, p)) in crank_deg.iter().zip(pressure_bar).enumerate() {
            if !a.is_finite() || !p.is_finite() {
                return Err(TableError {
                    in_pressure: a.is_finite(),
                    ..at_row(
                        i,
                        format!("crank {a}, pressure {p}: expected finite numbers"),
                    )
                });
            }
            if *p < 0.0 {
                return Err(TableError {
                    in_pressure: true,
                    ..at_row(
                        i,
                        format!("pressure {p} bar: expected an absolute pressure ≥ 0"),
                    )
                });
            }
        }
        let mut longest: f64 = 0.0;
        for (i, w) in crank_deg.windows(2).enumerate() {
            if w[1] <= w[0] {
                return Err(at_row(
                    i + 1,
                    format!(
                        "crank angle {} after {}: expected strictly increasing crank angles",
                        w[1], w[0]
                    ),
                ));
            }
            longest = longest.max(w[1] - w[0]);
        }
        let span = crank_deg[crank_deg.len() - 1] - crank_deg[0];
        const CLOSED: f64 = 1e-6;
        if span > CYCLE_DEG + CLOSED {
            return Err(whole(format!(
                "the crank angles span {span}°: expected one 720° cycle (last − first ≤ 720)"
            )));
        }
        let closing = CYCLE_DEG - span;
        if closing > longest + CLOSED {
            return Err(whole(format!(
                "the crank angles span only {span}° of the 720° cycle: the step from the last row back \
                 to the first ({closing}°) is longer than any step in the table ({longest}°); \
                 expected a table covering the whole cycle"
            )));
        }
        if closing <= CLOSED {
            let (p0, p1) = (pressure_bar[0], pressure_bar[pressure_bar.len() - 1]);
            let peak = pressure_bar.iter().fold(0.0f64, |m, p| m.max(*p));
            if (p0 - p1).abs() > 0.01 * peak {
                return Err(TableError {
                    in_pressure: true,
                    ..whole(format!(
                        "the first and last rows are the same crank position (720° apart) but give \
                         {p0} and {p1} bar: expected equal pressures (within 1 % of the peak)"
                    ))
                });
            }
        }
        Ok(CylinderPressure {
            crank_deg: crank_deg.to_vec(),
            pressure_pa: pressure_bar.iter().map(|p| p * 1e5).collect(),
        })
    }

    /// Absolute pressure (Pa) at crank angle `crank_deg` (any value: read modulo 720°).
    pub fn at(&self, crank_deg: f64) -> f64 {
        let (a, p) = (&self.crank_deg, &self.pressure_pa);
        let n = a.len();
        let x = a[0] + (crank_deg - a[0]).rem_euclid(CYCLE_DEG);
        // Index of the last row at or before x.
        let i = a.partition_point(|v| *v <= x).saturating_sub(1);
        let (x0, p0, x1, p1) = if i + 1 < n {
            (a[i], p[i], a[i + 1], p[i + 1])
        } else {
            // Closing step: from the last row to the first row one cycle later.
            (a[n - 1], p[n - 1], a[0] + CYCLE_DEG, p[0])
        };
        if x1 - x0 <= 0.0 {
            return p0;
        }
        p0 + (p1 - p0) * (x - x0) / (x1 - x0)
    }

    /// Largest pressure in the table, Pa.
    pub fn peak(&self) -> f64 {
        self.pressure_pa.iter().fold(0.0f64, |m, p| m.max(*p))
    }
}

/// The pressure table placed on the cam.
#[derive(Debug, Clone, PartialEq)]
pub struct GasLoad {
    /// Cylinder pressure over the cycle.
    pub pressure: CylinderPressure,
    /// Absolute pressure behind the valve head (intake or exhaust port), Pa.
    pub port_pressure: f64,
    /// Crank angle at the cam's peak lift, deg after firing TDC.
    pub peak_lift_crank_deg: f64,
    /// Cam angle of the cam's peak lift in the model's frame, rad.
    pub peak_lift_cam_rad: f64,
}

impl GasLoad {
    /// Places `pressure` on `cam`: the cam's peak lift (the middle of its top dwell where
    /// it has one) is at crank angle `peak_lift_crank_deg`.
    pub fn new(
        pressure: CylinderPressure,
        port_pressure: f64,
        peak_lift_crank_deg: f64,
        cam: &CamProfile,
    ) -> GasLoad {
        GasLoad {
            pressure,
            port_pressure,
            peak_lift_crank_deg,
            peak_lift_cam_rad: peak_lift_angle(cam),
        }
    }

    /// Crank angle (deg, in [0, 720)) at cam angle `theta` (rad).
    pub fn crank_angle_deg(&self, theta: f64) -> f64 {
        (self.peak_lift_crank_deg + 2.0 * (theta - self.peak_lift_cam_rad).to_degrees())
            .rem_euclid(CYCLE_DEG)
    }

    /// Pressure difference across the valve head at cam angle `theta`, Pa: positive
    /// pushes the valve onto its seat.
    pub fn pressure_difference(&self, theta: f64) -> f64 {
        self.pressure.at(self.crank_angle_deg(theta)) - self.port_pressure
    }
}

/// Cam angle (rad, in [0, 2π)) of the cam's peak lift: the middle of the samples within
/// 1e-9 of the largest lift on a 0.01° grid (a dwell at the top gives its middle; a cam
/// with one peak gives the peak to 0.005°, 0.01° of crank).
pub fn peak_lift_angle(cam: &CamProfile) -> f64 {
    const N: usize = 36_000;
    let lifts: Vec<f64> = (0..N)
        .map(|i| cam.evaluate(i as f64 * 2.0 * PI / N as f64).lift)
        .collect();
    let max = lifts.iter().fold(f64::NEG_INFINITY, |m, x| m.max(*x));
    let near = |h: f64| h >= max - 1e-9 * max.abs().max(1e-12);
    // The top is one run of samples; it may wrap through angle 0.
    let first = lifts.iter().position(|h| near(*h)).unwrap_or(0);
    let mut start = first;
    while near(lifts[(start + N - 1) % N]) && (start + N - 1) % N != first {
        start = (start + N - 1) % N;
    }
    let mut len = 0;
    while len < N && near(lifts[(start + len) % N]) {
        len += 1;
    }
    let mid = start as f64 + 0.5 * (len.max(1) - 1) as f64;
    (mid * 2.0 * PI / N as f64).rem_euclid(2.0 * PI)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn periodic_linear_interpolation() {
        // Open table (0..630 step 90, closing step 90 back to 720 ≡ 0).
        let a: Vec<f64> = (0..8).map(|i| i as f64 * 90.0).collect();
        let p: Vec<f64> = (0..8).map(|i| i as f64).collect();
        let t = CylinderPressure::new(&a, &p).unwrap();
        // Exact arithmetic on these values: 1e-9 Pa covers rounding of 1e5-scale sums.
        assert!((t.at(45.0) - 0.5e5).abs() < 1e-9);
        assert!((t.at(675.0) - 3.5e5).abs() < 1e-9); // halfway 7 bar → 0 bar
        assert!((t.at(-45.0) - 3.5e5).abs() < 1e-9);
        assert!((t.at(765.0) - 0.5e5).abs() < 1e-9);
    }

    #[test]
    fn rejects_bad_tables() {
        assert!(CylinderPressure::new(&[0.0], &[1.0]).is_err());
        assert!(CylinderPressure::new(&[0.0, 0.0], &[1.0, 1.0]).is_err());
        assert!(CylinderPressure::new(&[0.0, 360.0], &[1.0, 1.0]).is_ok());
        assert!(CylinderPressure::new(&[0.0, 300.0], &[1.0, 1.0]).is_err());
        assert!(CylinderPressure::new(&[0.0, 800.0], &[1.0, 1.0]).is_err());
        assert!(CylinderPressure::new(&[0.0, 360.0, 720.0], &[1.0, 5.0, 2.0]).is_err());
        assert!(CylinderPressure::new(&[0.0, 360.0], &[f64::NAN, 1.0]).is_err());
        assert!(CylinderPressure::new(&[0.0, 360.0], &[-1.0, 1.0]).is_err());
    }
}
