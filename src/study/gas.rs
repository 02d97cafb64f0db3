//! The `[gas]` section's cylinder-pressure table: absolute cylinder pressure against crank
//! angle over one four-stroke cycle, as the study gives it.
//!
//! Contract: a [`CylinderPressure`] is a validated table (at least 2 rows, finite
//! non-negative pressures, strictly increasing crank angles covering the 720° cycle), read
//! periodically with linear interpolation; [`CylinderPressure::new`] says why a table is
//! refused, by row ([`TableError`]), and the study reader turns that into an error naming
//! the CSV line or the array entry. It is study data: the model's gas load
//! (`crate::model::gas::GasLoad`) places it on the cam.
//!
//! Conventions: crank angle φ in degrees, 0 at firing TDC, one cycle 720°; pressures
//! absolute, in bar in the study, Pa in the table.
//!
//! Linear interpolation (not a spline): a measured pressure trace rises steeply at
//! combustion and a spline through it overshoots; the force enters the equations as an
//! external load, so a kink between rows costs RK4 nothing but local smoothness.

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
