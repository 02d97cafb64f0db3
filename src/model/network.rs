//! The valve train as a one-dimensional mechanical network (DESIGN §1).
//!
//! Contract: a [`Network`] is a list of coordinates (translations in m or rotations in
//! rad, each with a mass or inertia) and a list of elements. Every element acts on a
//! deflection that is linear in the coordinates,
//!
//! `δ = Σ_m c_m(θ)·q_{j_m} + s(θ)·h(θ) − g`,
//!
//! where `h(θ)` is the cam lift, `c_m` are lever coefficients (constant, or scaled by the
//! cosine / sine of the cam pressure angle for a contact that acts along the line of
//! action), `s` the lift coefficient and `g` a gap (valve clearance). The element force
//! `F(δ, δ̇)` acts on each coordinate `q_j` of its terms with the generalised force
//! `−c_m·F` (virtual work), so a compressive force pushes its coordinates apart.
//!
//! Every coordinate also has a kinematic ratio `κ_j`: the motion it would have if every
//! part were rigid, `q_j = κ_j·h(θ)`. The integrators work on the deviation
//! `u_j = q_j − κ_j·h` (absolute positions of ~10 mm changed by nanometres lose the digits
//! that carry contact deflections in f32), so each element's deflection is written as
//! `δ = Σ c_m u_m + E(θ)·h − g` with the kinematic excitation
//! `E(θ) = Σ c_m(θ) κ_m + s(θ)`, which vanishes for an element inside a rigid chain.
//!
//! The network knows nothing of files, samples or backends.

use serde::Serialize;

use super::law::{Contact, Hydraulic};

/// Most coordinates a network may have (keeps per-lane state in fixed arrays).
pub const MAX_COORDINATES: usize = 16;
/// Most coordinate terms in one element's deflection.
pub const MAX_TERMS: usize = 4;

/// Whether a coordinate is a translation or a rotation (units of `q`, `m`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum CoordinateKind {
    /// Position in m, mass in kg.
    Translation,
    /// Angle in rad, inertia in kg·m².
    Rotation,
}

/// One degree of freedom.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Coordinate {
    /// Engineer's name: `valve`, `tappet`, `rocker`…
    pub name: String,
    /// Translation or rotation.
    pub kind: CoordinateKind,
    /// Mass (kg) or inertia about its axis (kg·m²).
    pub mass: f64,
    /// Rigid-body motion per metre of cam lift (m/m or rad/m).
    pub kinematic_ratio: f64,
}

/// How a lever coefficient depends on the cam angle.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum Projection {
    /// Constant coefficient.
    One,
    /// Multiplied by the cosine of the pressure angle (contact along the line of action).
    CosPressureAngle,
    /// Multiplied by the sine of the pressure angle.
    SinPressureAngle,
}

/// One coordinate's share of an element's deflection.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Term {
    /// Index into [`Network::coordinates`].
    pub coordinate: usize,
    /// Lever coefficient `c` (m/m, or m/rad for a rotation: a lever arm).
    pub coefficient: f64,
    /// Angle dependence of the coefficient.
    pub projection: Projection,
}

/// A linear spring-damper with preload: `F = F0 + k δ + c δ̇` (it can pull).
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct SpringLaw {
    /// Force at zero deflection, N.
    pub preload: f64,
    /// Rate, N/m.
    pub stiffness: f64,
    /// Viscous damping, N·s/m.
    pub damping: f64,
}

/// A one-sided contact: for `δ > 0`,
/// `F = max(0, k1 δ + k2 δ² + kh δ^p + c·STEP(δ, 0, d)·δ̇)`, else 0. It never pulls.
///
/// The damping is faded in over the penetration depth `d` with a cubic step (the
/// ADAMS `IMPACT` convention), so the force is continuous at first touch: a damping term
/// that jumps from 0 to `c δ̇` at impact drops fixed-step RK4 to first order (DESIGN §1,
/// lessons). `c` is `penetration_damping` while `δ̇ > 0` and `separation_damping`
/// otherwise (seed 002, eqs 1–2).
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct ContactLaw {
    /// Linear stiffness k1, N/m.
    pub linear: f64,
    /// Quadratic stiffness k2, N/m².
    pub quadratic: f64,
    /// Hertzian coefficient kh, N/m^p.
    pub hertz: f64,
    /// Hertzian exponent p (3/2 point contact, about 1 for line contact).
    pub hertz_exponent: f64,
    /// Damping while closing, N·s/m.
    pub penetration_damping: f64,
    /// Damping while opening, N·s/m.
    pub separation_damping: f64,
    /// Penetration over which the damping fades in, m.
    pub damping_depth: f64,
}

/// Gas force on the valve head: `F = A·Δp(θ)`, with `Δp = p_cyl(φ(θ)) − p_port` the
/// pressure difference across the head tabulated over cam angle next to the lift
/// ([`crate::model::plan::ExcitationPoint::gas_pressure`]). It depends on the cam
/// angle alone, never on the deflection: an external force (DESIGN §1; seed 003, eq 10;
/// seed 004, fig. 8). With the term `+1·valve` a positive `Δp` pushes the valve onto its
/// seat, as cylinder pressure does on both intake and exhaust valves (they open into the
/// cylinder).
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct GasLaw {
    /// Area the pressure difference acts on, m² (`π d²/4` of the valve head).
    pub area: f64,
}

/// A hydraulic lash adjuster (HLA): a high-pressure oil chamber under a plunger, refilled
/// from the oil gallery through a check valve and drained by leakage past the plunger
/// (seed 004, eqs 14–16). Its chamber pressure `P` (gauge, Pa) is a state of its own:
///
/// - `dP/dt = β/V · (A·ẋ + Q_cv + Q_l)` (seed 004, eq 14, with `−dV/dt = A·ẋ`),
///   `V = V0 − A·x`, the plunger compression `x` being the element's deflection `δ`;
/// - check valve, into the chamber only: `Q_cv = C_d·S·sqrt(2Δp/ρ)`, `Δp = p_s − P > 0`
///   (seed 004, eq 15), with a C¹ laminar branch below `Δp_t` (see
///   [`HydraulicLaw::check_valve_flow`]);
/// - leakage past the plunger: `Q_l = π·d·c³·(p_s − P)/(12·μ·L)` (seed 004, eq 16;
///   out of the chamber while `P > p_s`);
/// - force `F = F_s + A·max(P, 0)`: the plunger spring's preload plus the oil's push; it
///   never pulls and never falls below what the spring gives (oil cannot pull the plunger
///   down, a chamber under vacuum only stops pushing).
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct HydraulicLaw {
    /// Plunger area `A = π d²/4`, m².
    pub area: f64,
    /// Chamber volume `V0` at zero deflection, m³.
    pub volume: f64,
    /// Effective bulk modulus β of the oil (entrained air included), Pa.
    pub bulk_modulus: f64,
    /// Gallery (supply) pressure `p_s`, gauge, Pa.
    pub supply_pressure: f64,
    /// Plunger spring preload `F_s`, N.
    pub spring_preload: f64,
    /// Check-valve orifice coefficient `C_d·S·sqrt(2/ρ)`, m³/(s·√Pa).
    pub check_valve_coefficient: f64,
    /// Pressure drop below which the check-valve flow follows the laminar branch, Pa.
    pub laminar_pressure: f64,
    /// Leakage conductance `π·d·c³/(12·μ·L)`, m³/(s·Pa).
    pub leakage_conductance: f64,
}

impl HydraulicLaw {
    /// Check-valve flow into the chamber for a pressure drop `dp = p_s − P` (m³/s); 0 for
    /// `dp ≤ 0` (the valve closes against a higher chamber pressure).
    ///
    /// Above `Δp_t` the orifice law `Q_t·sqrt(dp/Δp_t)`; below it the cubic
    /// `Q_t·s²·(5 − 3s)/2`, `s = dp/Δp_t`, which matches the orifice law's value and slope
    /// at `Δp_t` and starts from zero flow with zero slope at `dp = 0` (C¹ throughout; its
    /// largest slope is `25/18·Q_t/Δp_t`, at `s = 5/9`). Why: the square root's infinite
    /// slope at `dp = 0` makes the pressure equation infinitely stiff at the valve's
    /// opening, which explicit RK4 cannot integrate; the orifice law is not valid there
    /// anyway (at `Δp_t` of half a bar the Reynolds number in the valve's gap is ~100,
    /// laminar flow); and a spring-loaded ball opens progressively, its flow area growing
    /// with `dp` from zero, so the flow starts with zero slope rather than with a kink
    /// (a kink would also cost RK4 its order at every opening).
    pub fn check_valve_flow(&self, dp: f64) -> f64 {
        Hydraulic::of(self).check_valve_flow(dp)
    }

    /// Leakage flow into the chamber at chamber pressure `p` (m³/s; negative while
    /// `p > p_s`).
    pub fn leakage_flow(&self, p: f64) -> f64 {
        Hydraulic::of(self).leakage_flow(self.supply_pressure - p)
    }

    /// Chamber volume at compression `x`, m³ (floored at 1 % of `V0`: a chamber squeezed
    /// empty is a diverged integration that the pressure bound then reports).
    pub fn chamber_volume(&self, x: f64) -> f64 {
        Hydraulic::of(self).chamber_volume(x)
    }

    /// `dP/dt` (Pa/s) at pressure `p`, compression `x` and compression rate `x_rate`.
    pub fn pressure_rate(&self, p: f64, x: f64, x_rate: f64) -> f64 {
        Hydraulic::of(self).pressure_rate(p, x, x_rate)
    }

    /// Element force at chamber pressure `p`, N.
    pub fn force(&self, p: f64) -> f64 {
        Hydraulic::of(self).force(p)
    }

    /// The pressure at rest: no motion, so check-valve and leakage flows must balance,
    /// which they do only at `P = p_s` (both vanish there, and both push `P` towards it).
    pub fn static_pressure(&self) -> f64 {
        self.supply_pressure
    }

    /// Hydraulic stiffness of the trapped oil `β·A²/V0`, N/m (what the plunger feels
    /// while the check valve is shut).
    pub fn stiffness(&self) -> f64 {
        self.bulk_modulus * self.area * self.area / self.volume
    }

    /// Fastest relaxation rate of the pressure equation, 1/s: `β/V0 · (∂Q/∂(p_s−P))`
    /// at its largest, the check valve's steepest laminar slope plus the leakage.
    /// A first-order mode `−λ` is RK4-stable for `λ·Δt < 2.79` (the oscillator's bound is
    /// 2.83), so the step rule treats `λ` like an angular frequency.
    pub fn relaxation_rate(&self) -> f64 {
        let qt = self.check_valve_coefficient * self.laminar_pressure.sqrt();
        self.bulk_modulus / self.volume
            * (25.0 / 18.0 * qt / self.laminar_pressure + self.leakage_conductance)
    }
}

/// The force law of an element.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
#[serde(tag = "law", rename_all = "snake_case")]
pub enum ElementLaw {
    /// Linear spring-damper with preload.
    Spring(SpringLaw),
    /// One-sided contact.
    Contact(ContactLaw),
    /// Gas pressure on the valve head (an external force in cam angle).
    Gas(GasLaw),
    /// Hydraulic lash adjuster: force from a chamber pressure that is a state of its own.
    Hydraulic(HydraulicLaw),
    /// Regularised Coulomb friction on a slip speed, pressed by another element's force
    /// ([`super::friction`]).
    Friction(super::friction::FrictionLaw),
}

/// What an element is to the metrics (which figures are reported for it).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum Role {
    /// Plain structural element (bearing, link, spring): forces not reported.
    Structure,
    /// A contact that must stay closed on the cam event: loss and forces reported.
    Contact,
    /// The cam–follower contact: as `Contact`, plus Hertz stress.
    CamContact,
    /// The valve seat: bounce and seating velocity.
    Seat,
    /// The valve spring: force reported.
    ValveSpring,
    /// A coil-clash contact between adjacent coil masses of a valve spring chain: open in
    /// normal running; its force is reported, and any force at all is a coil clash.
    CoilClash,
    /// A contact of a positive drive (desmodromic: opening and closing cam, their
    /// rockers and the valve adjuster) that opens by design whenever the drive hands over
    /// from one cam to the other: its forces and separations are reported, but its
    /// opening is not a contact loss (seed 002).
    DriveContact,
}

/// Geometry for the Hertz line-contact stress at the cam (seed 003, eqs 15–16):
/// `σ = sqrt(F·E*/(π·W·R))`, `1/E* = (1−ν_f²)/E_f + (1−ν_c²)/E_c`,
/// `1/R = 1/ρ_cam + 1/r_roller` (flat follower: `1/R = 1/ρ_cam`).
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct HertzGeometry {
    /// Contact width W, m.
    pub width: f64,
    /// Contact modulus E*, Pa.
    pub contact_modulus: f64,
    /// Roller radius, m (0 for a flat-faced follower).
    pub roller_radius: f64,
}

/// One element of the network.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Element {
    /// Engineer's name: `cam_contact`, `valve_spring`, `seat`…
    pub name: String,
    /// Coordinate terms of the deflection (at most [`MAX_TERMS`]).
    pub terms: Vec<Term>,
    /// Coefficient of the cam lift in the deflection.
    pub lift_coefficient: f64,
    /// Angle dependence of the lift coefficient.
    pub lift_projection: Projection,
    /// Gap subtracted from the deflection (valve clearance), m.
    pub gap: f64,
    /// Force law.
    pub law: ElementLaw,
    /// What the metrics make of it.
    pub role: Role,
    /// Hertz geometry for the cam contact.
    pub hertz: Option<HertzGeometry>,
}

/// How the follower meets the cam: decides the pressure angle and curvature radius.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
#[serde(tag = "kind", rename_all = "snake_case")]
pub enum FollowerGeometry {
    /// Flat-faced follower: pressure angle 0, cam radius of curvature `r_b + h + h''`.
    Flat,
    /// In-line roller follower of the given radius (m).
    Roller {
        /// Roller radius, m.
        radius: f64,
    },
}

/// A valve train ready to integrate.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Network {
    /// Topology name (`direct_acting`, `rocker_roller`…).
    pub topology: String,
    /// Degrees of freedom.
    pub coordinates: Vec<Coordinate>,
    /// Springs, dampers and contacts.
    pub elements: Vec<Element>,
    /// Index of the valve coordinate (lift and acceleration metrics).
    pub valve: usize,
    /// Valve lift lost to the clearance in the rigid train, m: kinematic valve lift is
    /// `max(0, κ_valve·h − valve_lash)`.
    pub valve_lash: f64,
    /// Follower geometry at the cam.
    pub follower: FollowerGeometry,
    /// The camshaft drive torque's friction at the cam (a `[camshaft_drive]` section;
    /// [`super::friction::CamDrive`]), `None` without one.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub cam_drive: Option<super::friction::CamDrive>,
}

impl Element {
    /// Kinematic excitation split by projection: `(E_one, E_cos, E_sin)` with
    /// `E(θ) = E_one + E_cos·cos α + E_sin·sin α`.
    pub fn kinematic_excitation(&self, coordinates: &[Coordinate]) -> [f64; 3] {
        let mut e = [0.0; 3];
        let slot = |p: Projection| match p {
            Projection::One => 0,
            Projection::CosPressureAngle => 1,
            Projection::SinPressureAngle => 2,
        };
        for t in &self.terms {
            e[slot(t.projection)] += t.coefficient * coordinates[t.coordinate].kinematic_ratio;
        }
        e[slot(self.lift_projection)] += self.lift_coefficient;
        // Exact cancellations (a rigid chain) must read as exactly zero, not 1e-17.
        for v in &mut e {
            if v.abs() < 1e-12 {
                *v = 0.0;
            }
        }
        e
    }

    /// True for one-sided contacts.
    pub fn is_contact(&self) -> bool {
        matches!(self.law, ElementLaw::Contact(_))
    }
}

impl ContactLaw {
    /// Elastic part of the contact force at deflection `delta` (N; 0 while open).
    pub fn elastic_force(&self, delta: f64) -> f64 {
        Contact::of(self).elastic_force(delta)
    }

    /// Tangent stiffness of the elastic part at `delta` (N/m; 0 while open).
    pub fn tangent_stiffness(&self, delta: f64) -> f64 {
        Contact::of(self).tangent_stiffness(delta)
    }

    /// Full contact force, damping included (N); never negative.
    pub fn force(&self, delta: f64, delta_rate: f64) -> f64 {
        Contact::of(self).force(delta, delta_rate)
    }

    /// The penetration at which the elastic force equals `force` (N), by bisection.
    pub fn deflection_at(&self, force: f64) -> f64 {
        if force <= 0.0 {
            return 0.0;
        }
        let law = Contact::of(self);
        let mut hi = 1e-9;
        while law.elastic_force(hi) < force && hi < 1.0 {
            hi *= 2.0;
        }
        let mut lo = 0.0;
        for _ in 0..200 {
            let mid = 0.5 * (lo + hi);
            if law.elastic_force(mid) < force {
                lo = mid;
            } else {
                hi = mid;
            }
        }
        0.5 * (lo + hi)
    }
}

/// Error in the structure of a network (a builder's defect, not a user's).
#[derive(Debug, thiserror::Error, PartialEq)]
pub enum NetworkError {
    /// Too many coordinates or terms, or an index out of range.
    #[error("network `{0}`: {1}")]
    Malformed(String, String),
    /// A friction element's references cannot be followed.
    #[error("network `{0}`: {1}")]
    Friction(String, super::friction::FrictionError),
}

impl Network {
    /// Checks the structural limits the integrators rely on.
    ///
    /// # Errors
    /// [`NetworkError::Malformed`] naming what is out of range, [`NetworkError::Friction`]
    /// for a friction element whose references cannot be followed.
    pub fn check(&self) -> Result<(), NetworkError> {
        let bad = |m: String| Err(NetworkError::Malformed(self.topology.clone(), m));
        if self.coordinates.is_empty() || self.coordinates.len() > MAX_COORDINATES {
            return bad(format!(
                "{} coordinates (1..={MAX_COORDINATES} allowed)",
                self.coordinates.len()
            ));
        }
        if self.valve >= self.coordinates.len() {
            return bad("valve coordinate out of range".into());
        }
        for c in &self.coordinates {
            if !(c.mass > 0.0 && c.mass.is_finite()) {
                return bad(format!("coordinate `{}` has mass {}", c.name, c.mass));
            }
        }
        for e in &self.elements {
            if e.terms.is_empty() || e.terms.len() > MAX_TERMS {
                return bad(format!("element `{}` has {} terms", e.name, e.terms.len()));
            }
            if e.terms
                .iter()
                .any(|t| t.coordinate >= self.coordinates.len())
            {
                return bad(format!("element `{}` names a missing coordinate", e.name));
            }
        }
        super::friction::check(self)
            .map_err(|e| NetworkError::Friction(self.topology.clone(), e))?;
        Ok(())
    }

    /// Fastest pressure relaxation rate of the hydraulic elements, 1/s (0 without any).
    pub fn fastest_relaxation_rate(&self) -> f64 {
        self.elements
            .iter()
            .filter_map(|e| match e.law {
                ElementLaw::Hydraulic(h) => Some(h.relaxation_rate()),
                _ => None,
            })
            .fold(0.0, f64::max)
    }

    /// Index of the first element with the given role.
    pub fn find_role(&self, role: Role) -> Option<usize> {
        self.elements.iter().position(|e| e.role == role)
    }

    /// The train's mass reduced to the valve, `Σ m_j (κ_j/κ_v)²`: the mass whose inertia
    /// force at the valve's kinematic acceleration is the whole train's.
    pub fn effective_mass_at_valve(&self) -> f64 {
        let kv = self.coordinates[self.valve].kinematic_ratio;
        self.coordinates
            .iter()
            .map(|c| c.mass * (c.kinematic_ratio / kv).powi(2))
            .sum()
    }

    /// Index of the element with the given name.
    pub fn find_element(&self, name: &str) -> Option<usize> {
        self.elements.iter().position(|e| e.name == name)
    }

    /// A string that is equal for two networks exactly when they have the same
    /// structure (coordinates, element terms, laws and roles; not the numbers that
    /// tolerances scatter). Variants of one study must share it to be integrated in one
    /// block.
    pub fn structure_signature(&self) -> String {
        let mut s = format!("{}|{}|", self.topology, self.valve);
        for c in &self.coordinates {
            s += &format!("{}:{:?};", c.name, c.kind);
        }
        for e in &self.elements {
            s += &format!("{}:{:?}:{:?}:", e.name, e.role, e.lift_projection);
            for t in &e.terms {
                s += &format!("{}/{:?},", t.coordinate, t.projection);
            }
            s += &match e.law {
                ElementLaw::Spring(_) => "S;".to_string(),
                // The exponent picks the integrator's fast path: part of the structure.
                ElementLaw::Contact(c) => format!("C{};", c.hertz_exponent),
                ElementLaw::Gas(_) => "G;".to_string(),
                ElementLaw::Hydraulic(_) => "H;".to_string(),
                // Normal force source, axial coordinate and cam drive: structure.
                ElementLaw::Friction(f) => format!(
                    "F{}:{:?}:{};",
                    f.normal_element,
                    f.axial,
                    f.cam_drive_radius.is_some()
                ),
            };
        }
        s
    }
}
