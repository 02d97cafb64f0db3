//! The parts several topologies share — contacts, the valve spring, the camshaft bearing,
//! the hydraulic lash adjuster, the valve clearance, the gas force — each as its typed
//! parameters (read once from a variant's [`Values`], SI units in the field names) and
//! the elements it adds to a network. Their schema sections are
//! [`crate::study::topology::parts`] (the `[gas]` section [`crate::study::schema`]).
//!
//! Contract: a part reads only its own section's keys, and a key its schema lacks is a
//! [`MissingValue`] error. Sign convention as in [`crate::model::network`]: a deflection
//! is positive in compression and its force acts on each term's coordinate as `−c·F`.

use crate::model::network::{
    ContactLaw, Coordinate, CoordinateKind, Element, ElementLaw, GasLaw, HertzGeometry,
    HydraulicLaw, Network, Projection, Role, SpringLaw, Term,
};
use crate::model::spring::WireGeometry;
use crate::model::values::{MissingValue, SectionValues, Values};
// ---- network pieces ----

/// A coordinate.
pub fn coord(name: &str, kind: CoordinateKind, mass: f64, kinematic_ratio: f64) -> Coordinate {
    Coordinate {
        name: name.into(),
        kind,
        mass,
        kinematic_ratio,
    }
}

/// A term `coefficient · coordinate` of a deflection, not projected.
pub fn term(coordinate: usize, coefficient: f64) -> Term {
    Term {
        coordinate,
        coefficient,
        projection: Projection::One,
    }
}

/// A term projected on the cam's line of action (`cos α`).
pub fn cos_term(coordinate: usize, coefficient: f64) -> Term {
    Term {
        coordinate,
        coefficient,
        projection: Projection::CosPressureAngle,
    }
}

/// A term projected across the cam's line of action (`sin α`).
pub fn sin_term(coordinate: usize, coefficient: f64) -> Term {
    Term {
        coordinate,
        coefficient,
        projection: Projection::SinPressureAngle,
    }
}

/// An element with no lift, no gap and no Hertz geometry.
pub fn element(name: &str, terms: Vec<Term>, law: ElementLaw, role: Role) -> Element {
    Element {
        name: name.into(),
        terms,
        lift_coefficient: 0.0,
        lift_projection: Projection::One,
        gap: 0.0,
        law,
        role,
        hertz: None,
    }
}

/// A spring-damper law `F = F0 + k·δ + c·δ̇`.
pub fn spring(preload: f64, stiffness: f64, damping: f64) -> ElementLaw {
    ElementLaw::Spring(SpringLaw {
        preload,
        stiffness,
        damping,
    })
}

/// A contact element of `law` and `role`.
pub fn contact(name: &str, terms: Vec<Term>, law: ContactLaw, role: Role) -> Element {
    element(name, terms, ElementLaw::Contact(law), role)
}

// ---- typed parts ----

/// The contact law of a contact section (its keys from
/// [`crate::study::topology::parts::contact_params`]).
///
/// # Errors
/// [`MissingValue`] when the section lacks one of its keys.
pub fn contact_law(s: SectionValues) -> Result<ContactLaw, MissingValue> {
    let exponent = s.si("hertz_exponent")?;
    let damping = s.si("damping_n_s_per_m")?;
    // NaN is the schema's default for "same as damping_n_s_per_m".
    let separation = s.si("separation_damping_n_s_per_m")?;
    Ok(ContactLaw {
        linear: s.si("stiffness_n_per_mm")?,
        quadratic: s.si("quadratic_n_per_mm2")?,
        // kh given for δ in mm: F = kh·δ_mm^p = kh·1000^p·δ_m^p.
        hertz: s.si("hertz_n_per_mm_pow")? * 1000f64.powf(exponent),
        hertz_exponent: exponent,
        penetration_damping: damping,
        separation_damping: if separation.is_nan() {
            damping
        } else {
            separation
        },
        damping_depth: s.si("damping_depth_um")?,
    })
}

/// The cam lobe as one body of a Hertz line contact (`[cam]` width and materials).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CamFace {
    /// Lobe width W, m.
    pub width_m: f64,
    /// Contact modulus E* of cam and follower, Pa.
    pub contact_modulus_pa: f64,
}

impl CamFace {
    /// Reads `[cam]`.
    ///
    /// # Errors
    /// [`MissingValue`] when `[cam]` lacks one of its keys.
    pub fn read(v: &Values) -> Result<CamFace, MissingValue> {
        let cam = v.section("cam");
        // seed 003, eq 15: 1/E_m = (1 − ν_f²)/E_f + (1 − ν_c²)/E_c
        let (ec, nc) = (cam.si("youngs_modulus_gpa")?, cam.si("poisson_ratio")?);
        let (ef, nf) = (
            cam.si("follower_youngs_modulus_gpa")?,
            cam.si("follower_poisson_ratio")?,
        );
        Ok(CamFace {
            width_m: cam.si("width_mm")?,
            contact_modulus_pa: 1.0 / ((1.0 - nf * nf) / ef + (1.0 - nc * nc) / ec),
        })
    }

    /// The Hertz geometry against a follower of `roller_radius_m` (0: flat).
    pub fn hertz(&self, roller_radius_m: f64) -> HertzGeometry {
        HertzGeometry {
            width: self.width_m,
            contact_modulus: self.contact_modulus_pa,
            roller_radius: roller_radius_m,
        }
    }
}

/// The `[lash]` section's valve clearance, m (0 without the section).
///
/// # Errors
/// [`MissingValue`] when `[lash]` is given without its key.
pub fn valve_clearance_m(v: &Values) -> Result<f64, MissingValue> {
    v.optional_section("lash")
        .map_or(Ok(0.0), |s| s.si("clearance_mm"))
}

/// The valve spring (`[valve_spring]`), lumped or as a chain of coil masses.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ValveSpring {
    /// Installed force with the valve closed, N.
    pub preload_n: f64,
    /// Rate, N/m: `rate_n_per_mm` when given, else from the wire geometry (seed 003,
    /// eq 14, in its usual form `k = G d⁴/(8 D³ n)`); NaN with neither, which
    /// [`crate::model::spring::check`] rejects before any network is used.
    pub rate_n_per_m: f64,
    /// Viscous damping, N·s/m.
    pub damping_n_s_per_m: f64,
    /// Spring mass, kg.
    pub mass_kg: f64,
    /// Coil masses N of the chain (0: one lumped spring).
    pub coil_masses: usize,
    /// Travel to solid, m (0: no coil-clash contacts).
    pub coil_gap_m: f64,
}

impl ValveSpring {
    /// Reads `[valve_spring]`.
    ///
    /// # Errors
    /// [`MissingValue`] when the section lacks one of its keys.
    pub fn read(v: &Values) -> Result<ValveSpring, MissingValue> {
        let s = v.section("valve_spring");
        let rate = s.si("rate_n_per_mm")?;
        let rate_n_per_m = if rate > 0.0 {
            rate
        } else {
            WireGeometry::read(s)?.map_or(f64::NAN, |g| g.rate())
        };
        let n = s.si("coil_masses")?;
        Ok(ValveSpring {
            preload_n: s.si("preload_n")?,
            rate_n_per_m,
            damping_n_s_per_m: s.si("damping_n_s_per_m")?,
            mass_kg: s.si("mass_g")?,
            coil_masses: if n.is_finite() && n > 0.0 {
                n.round() as usize
            } else {
                0
            },
            coil_gap_m: s.si("coil_gap_mm")?,
        })
    }

    /// The share of the spring's mass that moves with the valve coordinate, kg: one third
    /// for a lumped spring (Rayleigh), half a segment's mass, `m_s/(2(N+1))`, for a chain
    /// of N coil masses (the rest sits on the coil masses and on the head).
    pub fn mass_on_valve_kg(&self) -> f64 {
        let m = self.mass_kg;
        match self.coil_masses {
            0 => m / 3.0,
            n => m / (2.0 * (n as f64 + 1.0)),
        }
    }

    /// The valve spring between the cylinder head and `valve`, appending its coil masses
    /// to `coordinates`.
    ///
    /// - `coil_masses = 0`: one spring `F = F0 + k·δ + c·δ̇`, δ the valve lift (role
    ///   `ValveSpring`).
    /// - `coil_masses = N > 0` (seed 004, eq 13: the spring split into discrete coil
    ///   elements in series): the spring is cut into N+1 equal segments, each of rate
    ///   (N+1)·k, damping (N+1)·c and the full preload F0 (in series they give back k, c
    ///   and F0); each segment's mass `m_s/(N+1)` is split between its two end nodes, so
    ///   the N coil masses carry `m_s/(N+1)` each and the valve half a segment. Coil `j`
    ///   moves rigidly by `j/(N+1)` of the valve lift. This lumping converges on the
    ///   fixed–fixed surge frequency `½·sqrt(k/m_s)` as `sinc(π/(2(N+1)))`, from below.
    ///   The valve-end segment has the `ValveSpring` role (the force on the retainer).
    /// - with `coil_gap_mm = g > 0` as well: each segment gets a one-sided coil-clash
    ///   contact in parallel that closes once the segment is compressed by `g/(N+1)`
    ///   beyond its installed length (uniform pitch), with a stiffness of 10× the segment
    ///   rate — coil on coil is far stiffer than the spring, but a stiffer law would set
    ///   the integration step for an event the design must avoid anyway.
    pub fn elements(&self, valve: usize, coordinates: &mut Vec<Coordinate>) -> Vec<Element> {
        let preload = self.preload_n;
        let rate = self.rate_n_per_m;
        let damping = self.damping_n_s_per_m;
        let n = self.coil_masses;
        if n == 0 {
            return vec![element(
                "valve_spring",
                vec![term(valve, 1.0)],
                spring(preload, rate, damping),
                Role::ValveSpring,
            )];
        }
        let segments = n as f64 + 1.0;
        let coil_mass = self.mass_kg / segments;
        let kappa_valve = coordinates[valve].kinematic_ratio;
        let first = coordinates.len();
        for j in 1..=n {
            coordinates.push(coord(
                &format!("coil_{j}"),
                CoordinateKind::Translation,
                coil_mass,
                kappa_valve * j as f64 / segments,
            ));
        }
        // Node i of the chain: 0 the head (fixed), 1..=n the coils, n+1 the valve.
        let node = |i: usize| -> Option<usize> {
            if i == 0 {
                None
            } else if i <= n {
                Some(first + i - 1)
            } else {
                Some(valve)
            }
        };
        let segment_terms = |i: usize| -> Vec<Term> {
            let mut t = vec![term(node(i).unwrap_or(valve), 1.0)];
            if let Some(lower) = node(i - 1) {
                t.push(term(lower, -1.0));
            }
            t
        };
        let gap = self.coil_gap_m;
        let mut out = Vec::new();
        for i in 1..=n + 1 {
            let role = if i == n + 1 {
                Role::ValveSpring
            } else {
                Role::Structure
            };
            let name = if i == n + 1 {
                "valve_spring".to_string()
            } else {
                format!("spring_segment_{i}")
            };
            out.push(element(
                &name,
                segment_terms(i),
                spring(preload, rate * segments, damping * segments),
                role,
            ));
        }
        if gap > 0.0 {
            for i in 1..=n + 1 {
                let mut clash = contact(
                    &format!("coil_gap_{i}"),
                    segment_terms(i),
                    ContactLaw {
                        linear: 10.0 * rate * segments,
                        quadratic: 0.0,
                        hertz: 0.0,
                        hertz_exponent: 1.5,
                        penetration_damping: 0.0,
                        separation_damping: 0.0,
                        damping_depth: 1e-6,
                    },
                    Role::CoilClash,
                );
                clash.gap = gap / segments;
                out.push(clash);
            }
        }
        out
    }
}

/// The optional camshaft bearing along the line of lift (`[camshaft]`,
/// [`crate::study::topology::parts::camshaft_line_of_lift`]).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CamshaftBearing {
    /// Camshaft mass at the lobe, kg.
    pub mass_kg: f64,
    /// Bearing stiffness along the line of lift, N/m.
    pub stiffness_n_per_m: f64,
    /// Bearing damping, N·s/m.
    pub damping_n_s_per_m: f64,
}

impl CamshaftBearing {
    /// Reads `[camshaft]`; `None` without the section (a rigid camshaft).
    ///
    /// # Errors
    /// [`MissingValue`] when the section lacks one of its keys.
    pub fn read(v: &Values) -> Result<Option<CamshaftBearing>, MissingValue> {
        v.optional_section("camshaft")
            .map(|s| {
                Ok(CamshaftBearing {
                    mass_kg: s.si("mass_g")?,
                    stiffness_n_per_m: s.si("vertical_bearing_n_per_mm")?,
                    damping_n_s_per_m: s.si("bearing_damping_n_s_per_m")?,
                })
            })
            .transpose()
    }

    /// Appends the camshaft coordinate (no rigid motion) and returns its index with the
    /// bearing element. A cam contact adds the term `+1·y_c` (the lobe displaced towards
    /// its follower compresses the contact); its reaction pushes the shaft back onto the
    /// bearing.
    pub fn add(&self, coordinates: &mut Vec<Coordinate>) -> (usize, Element) {
        let cy = coordinates.len();
        coordinates.push(coord(
            "camshaft",
            CoordinateKind::Translation,
            self.mass_kg,
            0.0,
        ));
        (
            cy,
            element(
                "camshaft_bearing",
                vec![term(cy, 1.0)],
                spring(0.0, self.stiffness_n_per_m, self.damping_n_s_per_m),
                Role::Structure,
            ),
        )
    }
}

/// A hydraulic lash adjuster (`[lash_adjuster]`,
/// [`crate::study::topology::parts::lash_adjuster_section`]).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LashAdjuster {
    /// Plunger mass, kg.
    pub plunger_mass_kg: f64,
    /// Its law.
    pub law: HydraulicLaw,
}

impl LashAdjuster {
    /// Reads `[lash_adjuster]`; `None` without the section: seed 004, eqs 14–16.
    ///
    /// # Errors
    /// [`MissingValue`] when the section lacks one of its keys.
    pub fn read(v: &Values) -> Result<Option<LashAdjuster>, MissingValue> {
        v.optional_section("lash_adjuster")
            .map(|s| {
                let d = s.si("plunger_diameter_mm")?;
                let c = s.si("radial_clearance_um")?;
                let law = HydraulicLaw {
                    area: std::f64::consts::PI * d * d / 4.0,
                    volume: s.si("chamber_volume_mm3")?,
                    bulk_modulus: s.si("bulk_modulus_mpa")?,
                    supply_pressure: s.si("supply_pressure_bar")?,
                    spring_preload: s.si("spring_preload_n")?,
                    // seed 004, eq 15: Q = C_d·S·sqrt(2Δp/ρ) = [C_d·S·sqrt(2/ρ)]·sqrt(Δp).
                    check_valve_coefficient: s.si("discharge_coefficient")?
                        * s.si("check_valve_area_mm2")?
                        * (2.0 / s.si("oil_density_kg_m3")?).sqrt(),
                    laminar_pressure: s.si("laminar_below_bar")?,
                    // seed 004, eq 16: Q = π·d·c³·Δp/(12·μ·L).
                    leakage_conductance: std::f64::consts::PI * d * c * c * c
                        / (12.0 * s.si("viscosity_mpa_s")? * s.si("leakage_length_mm")?),
                };
                Ok(LashAdjuster {
                    plunger_mass_kg: s.si("plunger_mass_g")?,
                    law,
                })
            })
            .transpose()
    }

    /// The element named `lash_adjuster`, acting on the deflection `Σ terms` (plunger
    /// compression, positive when the chamber is squeezed: e.g. `+1·tappet − 1·plunger`
    /// for a plunger below its housing in the valve-opening direction). Role
    /// `Structure`: it always pushes (at least the plunger spring's preload), so it has
    /// no contact loss of its own. The caller adds the plunger coordinate (mass
    /// [`LashAdjuster::plunger_mass_kg`]) and the contact the plunger pushes on.
    pub fn element(&self, terms: Vec<Term>) -> Element {
        element(
            "lash_adjuster",
            terms,
            ElementLaw::Hydraulic(self.law),
            Role::Structure,
        )
    }
}

/// The `[gas]` section's force on the valve head, for any topology: one element on the
/// valve coordinate, `F = (π d²/4)·Δp(θ)`, closing the valve for `Δp > 0` (see
/// [`crate::model::network::GasLaw`]).
///
/// # Errors
/// [`MissingValue`] when `[gas]` lacks the head diameter.
pub fn add_gas_force(net: &mut Network, v: &Values) -> Result<(), MissingValue> {
    let d = v.section("gas").si("valve_head_diameter_mm")?;
    let valve = net.valve;
    net.elements.push(element(
        "gas_force",
        vec![term(valve, 1.0)],
        ElementLaw::Gas(GasLaw {
            area: std::f64::consts::PI * d * d / 4.0,
        }),
        Role::Structure,
    ));
    Ok(())
}
