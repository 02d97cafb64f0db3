//! Valve spring geometry: rate and wire shear stress from the wire and coil dimensions
//! (seed 003, eqs 11–14), and the checks a `[valve_spring]` section must pass.
//!
//! Contract: [`WireGeometry`] turns d, D, n and G into the rate `k = G d⁴/(8 D³ n)` and
//! the Wahl-corrected shear stress per newton `τ/F = K_w·8 D/(π d³)`,
//! `K_w = (4C − 1)/(4C − 4) + 0.615/C`, `C = D/d`. Seed 003 prints these with its symbols
//! garbled (its eq 14, `k = G D/(8 C⁴ N)`, only agrees with the textbook form when its D
//! is read as the wire diameter and C⁴ as C³); the textbook forms are used. [`check`]
//! rejects a spring the builders cannot make: no rate and no geometry, a rate that
//! disagrees with its geometry, a coil count that is not a whole number or does not fit
//! the network's coordinate limit.

use std::f64::consts::PI;

use super::network::MAX_COORDINATES;
use super::values::{MissingValue, SectionValues};
use crate::study::{Study, StudyError};

/// A given rate and the rate from the wire geometry must agree to within this fraction:
/// ±10 % is the usual production tolerance on a valve spring's rate, so a larger
/// difference means one of the two numbers is wrong, not that the spring scatters.
pub const RATE_TOLERANCE: f64 = 0.10;

/// Wire and coil dimensions of a helical compression spring, SI.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct WireGeometry {
    /// Wire diameter d, m.
    pub wire_diameter: f64,
    /// Mean coil diameter D, m.
    pub mean_diameter: f64,
    /// Active coils n.
    pub active_coils: f64,
    /// Shear modulus G, Pa.
    pub shear_modulus: f64,
}

impl WireGeometry {
    /// The geometry in a variant's `[valve_spring]` values, when all of d, D and n are
    /// given (> 0).
    ///
    /// # Errors
    /// [`MissingValue`] when the section lacks one of the geometry's keys.
    pub fn read(s: SectionValues) -> Result<Option<WireGeometry>, MissingValue> {
        let g = WireGeometry {
            wire_diameter: s.si("wire_diameter_mm")?,
            mean_diameter: s.si("mean_diameter_mm")?,
            active_coils: s.si("active_coils")?,
            shear_modulus: s.si("shear_modulus_gpa")?,
        };
        Ok((g.wire_diameter > 0.0 && g.mean_diameter > 0.0 && g.active_coils > 0.0).then_some(g))
    }

    /// Spring index C = D/d.
    pub fn index(&self) -> f64 {
        self.mean_diameter / self.wire_diameter
    }

    /// Rate k = G d⁴/(8 D³ n), N/m.
    pub fn rate(&self) -> f64 {
        self.shear_modulus * self.wire_diameter.powi(4)
            / (8.0 * self.mean_diameter.powi(3) * self.active_coils)
    }

    /// Wahl factor K_w = (4C − 1)/(4C − 4) + 0.615/C (seed 003, eq 12).
    pub fn wahl_factor(&self) -> f64 {
        let c = self.index();
        (4.0 * c - 1.0) / (4.0 * c - 4.0) + 0.615 / c
    }

    /// Peak wire shear stress per newton of spring force, Pa/N: K_w·8 D/(π d³)
    /// (seed 003, eq 11).
    pub fn shear_stress_per_newton(&self) -> f64 {
        self.wahl_factor() * 8.0 * self.mean_diameter / (PI * self.wire_diameter.powi(3))
    }
}

/// Checks the study's `[valve_spring]` for the `topology`'s network.
///
/// # Errors
/// A [`StudyError`] naming the key: a coil count that is not a whole number or needs more
/// coordinates than a network may have, incomplete or impossible wire geometry, no rate
/// at all, or a rate more than [`RATE_TOLERANCE`] off the geometry's.
pub fn check(study: &Study, base_coordinates: usize) -> Result<(), StudyError> {
    let Some(section) = study.components.get("valve_spring") else {
        return Ok(());
    };
    let nominal = |k: &str| {
        section
            .get(k)
            .map_or(0.0, |e| e.param.nominal() * e.spec.to_si)
    };
    let n = nominal("coil_masses");
    if n.fract() != 0.0 {
        return Err(study.error(
            "valve_spring",
            "coil_masses",
            format!("expected a whole number of coil masses, got {n}"),
        ));
    }
    let needed = base_coordinates + n as usize;
    if needed > MAX_COORDINATES {
        return Err(study.error(
            "valve_spring",
            "coil_masses",
            format!(
                "{n} coil masses make a {needed}-coordinate network; at most {MAX_COORDINATES} are allowed \
                 (expected coil_masses ≤ {})",
                MAX_COORDINATES - base_coordinates
            ),
        ));
    }
    if n > 0.0 && nominal("mass_g") <= 0.0 {
        return Err(study.error(
            "valve_spring",
            "mass_g",
            format!("{n} coil masses share the spring's mass: expected mass_g > 0"),
        ));
    }
    let (d, dm, coils) = (
        nominal("wire_diameter_mm"),
        nominal("mean_diameter_mm"),
        nominal("active_coils"),
    );
    let given = [d, dm, coils].iter().filter(|x| **x > 0.0).count();
    if given != 0 && given != 3 {
        return Err(study.error(
            "valve_spring",
            if d == 0.0 {
                "wire_diameter_mm"
            } else if dm == 0.0 {
                "mean_diameter_mm"
            } else {
                "active_coils"
            },
            "the wire geometry needs all of wire_diameter_mm, mean_diameter_mm and active_coils (or none)",
        ));
    }
    let rate_entry = section.get("rate_n_per_mm");
    let rate_given = rate_entry.is_some_and(|e| e.given);
    if given == 0 {
        if !rate_given {
            return Err(study.error(
                "valve_spring",
                "",
                "missing the spring rate: give rate_n_per_mm, or wire_diameter_mm, mean_diameter_mm and active_coils to derive it",
            ));
        }
        return Ok(());
    }
    if dm <= 1.5 * d {
        return Err(study.error(
            "valve_spring",
            "mean_diameter_mm",
            format!(
                "expected a mean coil diameter well above the wire diameter (spring index D/d > 1.5), got D = {:.2} mm, d = {:.2} mm",
                dm * 1e3,
                d * 1e3
            ),
        ));
    }
    let geometry = WireGeometry {
        wire_diameter: d,
        mean_diameter: dm,
        active_coils: coils,
        shear_modulus: nominal("shear_modulus_gpa"),
    };
    if let Some(e) = rate_entry.filter(|e| e.given) {
        let k = e.param.nominal() * e.spec.to_si;
        let k_geometry = geometry.rate();
        if ((k - k_geometry) / k_geometry).abs() > RATE_TOLERANCE {
            return Err(study.error(
                "valve_spring",
                "rate_n_per_mm",
                format!(
                    "{:.2} N/mm disagrees with the {:.2} N/mm of the wire geometry (G d⁴/(8 D³ n), seed 003 eq 14) by more than {:.0} %: \
                     correct one of them, or leave rate_n_per_mm out to use the geometry's",
                    k * 1e-3,
                    k_geometry * 1e-3,
                    RATE_TOLERANCE * 100.0
                ),
            ));
        }
    }
    Ok(())
}

/// The shear stress per newton of the study's nominal spring geometry, when it is given.
pub fn shear_stress_per_newton(study: &Study) -> Option<f64> {
    let v = super::nominal_values(study);
    let spring = v.optional_section("valve_spring")?;
    WireGeometry::read(spring)
        .ok()
        .flatten()
        .map(|g| g.shear_stress_per_newton())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn rate_and_wahl_factor_match_a_hand_calculation() {
        // d = 4 mm, D = 24 mm, n = 6, G = 79.3 GPa: k = 79.3e9·(4e-3)⁴/(8·(24e-3)³·6)
        // = 79.3e9·2.56e-10/(8·1.3824e-5·6) = 20.30 /0.00066355 = 30.60 N/mm;
        // C = 6: K_w = 23/20 + 0.1025 = 1.2525. Exact arithmetic: 1e-12 relative.
        let g = WireGeometry {
            wire_diameter: 4e-3,
            mean_diameter: 24e-3,
            active_coils: 6.0,
            shear_modulus: 79.3e9,
        };
        let k = 79.3e9 * 2.56e-10 / (8.0 * 1.3824e-5 * 6.0);
        assert!((g.rate() / k - 1.0).abs() < 1e-12, "{} vs {k}", g.rate());
        assert!((g.rate() * 1e-3 - 30.60).abs() < 0.01, "{}", g.rate());
        assert!((g.wahl_factor() - 1.2525).abs() < 1e-12);
        // τ per N = 1.2525·8·0.024/(π·6.4e-8) = 1.196 MPa/N.
        let t = g.shear_stress_per_newton();
        assert!(
            (t / (1.2525 * 8.0 * 0.024 / (PI * 6.4e-8)) - 1.0).abs() < 1e-12,
            "{t}"
        );
    }
}
