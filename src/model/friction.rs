//! Friction elements and the rotation of the tappet and the valve about their axes
//! (seed 001: a direct-acting valve rotates because the cam is offset from the tappet's
//! axis; the tappet drags the valve by friction at the stem tip, the guides resist).
//!
//! Contract: [`FrictionLaw`] is a regularised Coulomb law whose normal force is another
//! element's force, evaluated by [`super::law::Friction`] (where every element law is
//! written, once, for one value and for a block's lanes); [`add_rotation`] appends to a
//! direct-acting network, when the study has a `[rotation]` section
//! ([`crate::study::topology::friction::rotation_section`]), two rotational coordinates
//! (`tappet_rotation`, `valve_rotation`) and four friction elements (`cam_friction`,
//! `bore_friction`, `tip_friction`, `guide_friction`), after every other coordinate and
//! element, so a study without the section builds exactly the network it built before.
//! [`crate::study::topology::friction::drive_section`] is the optional `[camshaft_drive]`
//! section of every topology, its values a network's [`CamDrive`] (the camshaft drive
//! torque's cam friction). The two sections are the study side's
//! ([`crate::study::topology::friction`]); this module builds what they describe.
//!
//! A friction element's "deflection rate" is a slip speed along the direction its force
//! turns a coordinate: `s = Σ c_m·q̇_m + ω·(r_b + h)·[cam drive]` (the lever arm `c_m`, in
//! m/rad, times the rotational speed; the cam surface slides under a flat tappet at
//! `ω·(r_b + h)`, the distance from the cam centre to the tappet face). Its force
//! `F = N·μ(|S|)·s/|S|` acts on each term's coordinate with `−c_m·F` (the network's
//! virtual-work convention), `|S| = sqrt(s² + w²)`, where `w` is the slip across that
//! direction: the axial sliding speed of the tappet in its bore and of the valve in its
//! guide (combined slip: while a valve slides axially at metres per second, the guide's
//! friction resists its rotation only by the share `s/|S|` of `μN`).
//!
//! Rotation does not feed back into the axial motion here: no axial element reads a
//! rotational coordinate, and the friction elements act on rotational coordinates only.
//! The neglected axial share of the guide and bore friction, `μN·w/|S|`, is at most
//! `μ·side load` (a few newtons against spring forces of hundreds, seed 001 §3.4: with the
//! spring's lateral force of seed 001's study some 6–8 N, 1.4–2.6 % of its load), and the
//! cam friction of a flat tappet acts in the face's plane, with no axial component.

use serde::Serialize;

use super::law::Friction;
use super::network::{
    Coordinate, CoordinateKind, Element, ElementLaw, Network, Projection, Role, Term,
};
use super::topology::parts::ValveSpring;
use super::values::{MissingValue, Values};

/// Ratio of the dynamic to the static transition slip speed, `v_d = 2·v_s`.
pub const DYNAMIC_VELOCITY_RATIO: f64 = 2.0;

/// A regularised Coulomb friction law with static and dynamic coefficients.
///
/// The coefficient is a C¹ function of the slip speed `x = |S|` (the transition of the
/// ADAMS and LMS friction elements, which seed 001 §2 used): it rises from 0 at `x = 0`
/// to the static coefficient `μ_s` at the static transition speed `v_s` along
/// `μ_s·y(3 − y²)/2` (`y = x/v_s`: slope `1.5·μ_s/v_s` at rest, zero at `v_s`), falls to
/// the dynamic coefficient `μ_d` at `v_d = 2·v_s` along a cubic step, and stays there.
/// Below `v_s` the friction is a very stiff viscous law: "sticking" is a creep at a
/// fraction of `v_s` (the regularisation), which RK4 integrates stably while
/// `1.5·μ_s·N/v_s · Σ c²/J · Δt < 2.79` ([`FrictionLaw::largest_rate`]).
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct FrictionLaw {
    /// Element whose force is the normal force (evaluated before this one).
    pub normal_element: usize,
    /// Normal force per unit of that element's force (a side-load ratio; 1 for a contact
    /// that presses the surfaces together directly).
    pub normal_ratio: f64,
    /// Normal force added to `normal_ratio × |that force|`, N, whatever the load: the
    /// valve spring's lateral force from the eccentricity it is forced through
    /// (`spring_lateral_rate_ratio × k × |spring_eccentricity_mm|` on the guide); 0 for
    /// every other element.
    pub normal_offset: f64,
    /// Static coefficient μ_s.
    pub static_coefficient: f64,
    /// Dynamic coefficient μ_d.
    pub dynamic_coefficient: f64,
    /// Static transition slip speed v_s, m/s.
    pub static_velocity: f64,
    /// For the cam contact: the cam's base radius r_b, m — the cam surface slides under a
    /// flat tappet at `ω·(r_b + h)`; `None` for friction between two train parts.
    pub cam_drive_radius: Option<f64>,
    /// For the cam contact: the cam width b, m. The contact line runs across the tappet
    /// face at `x_c = h'(θ)` from the axis (a flat tappet) over the width, so a spinning
    /// tappet also slips across the cam's sliding direction; that slip, `ρ·φ̇` with
    /// `ρ² = h'² + b²/12` (the contact line's second moment about the axis, less the
    /// offset's), resists the spin with the moment `ρ·N·μ(|S|)/|S|·ρφ̇`, which is what
    /// bounds a free tappet's speed. 0 for other elements.
    pub cam_width: f64,
    /// Coordinate (a translation) whose absolute speed is the slip across the force's
    /// direction (axial sliding in a bore or guide).
    pub axial: Option<usize>,
}

impl FrictionLaw {
    /// The friction coefficient at slip speed `x ≥ 0` ([`Friction::coefficient`]).
    pub fn coefficient(&self, x: f64) -> f64 {
        Friction::of(self).coefficient(x)
    }

    /// `μ(x)/x`, 1/(m/s): finite at `x = 0` (`1.5·μ_s/v_s`), so `F = N·s·μ(x)/x` has no
    /// division by a vanishing slip ([`Friction::coefficient_per_slip`]).
    pub fn coefficient_per_slip(&self, x: f64) -> f64 {
        Friction::of(self).coefficient_per_slip(x)
    }

    /// Force along the lever direction, N, for normal force `n`, slip `s` along it and
    /// `w` across it ([`Friction::force`], the integrators' law).
    pub fn force(&self, n: f64, s: f64, w: f64) -> f64 {
        Friction::of(self).force(n, s, w)
    }

    /// Largest rate `1.5·μ_s·N/v_s · Σ c²/J` (1/s) of the linearised slip equation for a
    /// normal force up to `n`: RK4 is stable for `rate·Δt < 2.79` (treated, like the
    /// hydraulic relaxation rate, as an angular frequency by the step rule).
    pub fn largest_rate(&self, n: f64, reduced_inverse_inertia: f64) -> f64 {
        1.5 * self.static_coefficient.max(self.dynamic_coefficient) * n / self.static_velocity
            * reduced_inverse_inertia
    }
}

/// Degrees per camshaft revolution below which the valve counts as not rotating (the
/// `valve_not_rotating` event): one turn in 3600 revolutions.
pub const ROTATING_DEG_PER_REV: f64 = 0.1;

fn rotation_coordinate(name: &str, inertia: f64) -> Coordinate {
    Coordinate {
        name: name.into(),
        kind: CoordinateKind::Rotation,
        mass: inertia,
        kinematic_ratio: 0.0,
    }
}

fn friction_element(name: &str, terms: &[(usize, f64)], law: FrictionLaw) -> Element {
    Element {
        name: name.into(),
        terms: terms
            .iter()
            .map(|&(coordinate, coefficient)| Term {
                coordinate,
                coefficient,
                projection: Projection::One,
            })
            .collect(),
        lift_coefficient: 0.0,
        lift_projection: Projection::One,
        gap: 0.0,
        law: ElementLaw::Friction(law),
        role: Role::Structure,
        hertz: None,
    }
}

/// Appends the tappet and valve rotations and their friction elements to a direct-acting
/// network (see the module contract; keys from
/// [`crate::study::topology::friction::rotation_section`], SI values).
///
/// Sign convention: both rotations are positive in the direction the cam friction drives
/// the tappet for a positive offset. Slips:
/// - `cam_friction`: `s = ω(r_b + h) − e·φ̇_t`, across it `ρ·φ̇_t` (see
///   [`FrictionLaw::cam_width`]), normal force the cam contact's;
/// - `bore_friction`: `s = R_t·φ̇_t`, across it the tappet's axial speed; normal force
///   the cam friction's (the side force the bore reacts);
/// - `tip_friction`: `s = (2/3)·r_s·(φ̇_t − φ̇_v)`, normal force the stem contact's;
/// - `guide_friction`: `s = r_s·φ̇_v`, across it the valve's axial speed; normal force
///   `guide_side_load_ratio` × the valve spring's, plus the spring's lateral force
///   `spring_lateral_rate_ratio × k × |spring_eccentricity_mm|`.
///
/// # Errors
/// When the network lacks the elements the friction presses on (not a direct-acting
/// train).
pub fn add_rotation(net: &mut Network, v: &Values) -> Result<(), MissingValue> {
    let get = |k: &str| v.si("rotation", k);
    // The elements and coordinates the friction presses on: a direct-acting train has
    // them all (the only topology whose schema offers `[rotation]`).
    let missing = |what: &str| MissingValue {
        section: "rotation".into(),
        key: format!("(the train's {what})"),
    };
    let cam = net
        .find_element("cam_contact")
        .ok_or_else(|| missing("cam_contact"))?;
    let stem = net
        .find_element("stem_contact")
        .ok_or_else(|| missing("stem_contact"))?;
    let spring = net
        .find_role(Role::ValveSpring)
        .ok_or_else(|| missing("valve spring"))?;
    let tappet = net
        .coordinates
        .iter()
        .position(|c| c.name == "tappet")
        .ok_or_else(|| missing("tappet"))?;
    let valve = net.valve;
    net.coordinates.push(rotation_coordinate(
        "tappet_rotation",
        get("tappet_inertia_kg_mm2")?,
    ));
    let tr = net.coordinates.len() - 1;
    net.coordinates.push(rotation_coordinate(
        "valve_rotation",
        get("valve_inertia_kg_mm2")?,
    ));
    let vr = net.coordinates.len() - 1;
    let v_s = get("static_slip_mm_s")?;
    let law = |normal_element: usize,
               normal_ratio: f64,
               which: &str|
     -> Result<FrictionLaw, MissingValue> {
        Ok(FrictionLaw {
            normal_element,
            normal_ratio,
            normal_offset: 0.0,
            static_coefficient: get(&format!("{which}_static_friction"))?,
            dynamic_coefficient: get(&format!("{which}_dynamic_friction"))?,
            static_velocity: v_s,
            cam_drive_radius: None,
            cam_width: 0.0,
            axial: None,
        })
    };
    let r_stem = get("stem_radius_mm")?;
    let cam_friction = net.elements.len();
    net.elements.push(friction_element(
        "cam_friction",
        &[(tr, -get("cam_offset_mm")?)],
        FrictionLaw {
            cam_drive_radius: Some(v.si("cam", "base_radius_mm")?),
            cam_width: v.si("cam", "width_mm")?,
            ..law(cam, 1.0, "cam")?
        },
    ));
    net.elements.push(friction_element(
        "bore_friction",
        &[(tr, get("tappet_radius_mm")?)],
        FrictionLaw {
            axial: Some(tappet),
            ..law(cam_friction, 1.0, "guide")?
        },
    ));
    net.elements.push(friction_element(
        "tip_friction",
        &[(tr, 2.0 / 3.0 * r_stem), (vr, -2.0 / 3.0 * r_stem)],
        law(stem, 1.0, "tip")?,
    ));
    // The spring's lateral force from the eccentricity it is bent through: its lateral
    // rate grows with its axial rate (the same wire and coil diameters set both), so
    // this share of the guide's side load grows with the rate while the spring's load
    // share does not change with it (seed 001 §3.4: a stiffer spring, larger guide
    // reactions, less rotation).
    let lateral = get("spring_lateral_rate_ratio")?
        * ValveSpring::read(v)?.rate_n_per_m
        * get("spring_eccentricity_mm")?.abs();
    net.elements.push(friction_element(
        "guide_friction",
        &[(vr, r_stem)],
        FrictionLaw {
            axial: Some(valve),
            normal_offset: lateral,
            ..law(spring, get("guide_side_load_ratio")?, "guide")?
        },
    ));
    Ok(())
}

/// A friction element whose references the integrators cannot follow.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum FrictionError {
    /// The normal force comes from the element itself or one evaluated after it.
    #[error(
        "friction element `{element}` takes its normal force from element {normal_element} (expected an element before it)"
    )]
    NormalNotBefore {
        /// The friction element's name.
        element: String,
        /// Index of the element it takes its normal force from.
        normal_element: usize,
    },
    /// The axial coordinate is not in the network.
    #[error("friction element `{element}` names a missing axial coordinate")]
    MissingAxial {
        /// The friction element's name.
        element: String,
    },
    /// The slip scale is not a positive finite velocity.
    #[error("friction element `{element}` has slip scale {static_velocity}")]
    SlipScale {
        /// The friction element's name.
        element: String,
        /// The slip scale found, m/s.
        static_velocity: f64,
    },
}

/// Checks the friction elements' references: every normal force comes from an element
/// evaluated before (the integrators compute the elements in order) and every axial
/// coordinate exists.
///
/// # Errors
/// [`FrictionError`] naming the first element at fault.
pub fn check(net: &Network) -> Result<(), FrictionError> {
    for (i, e) in net.elements.iter().enumerate() {
        if let ElementLaw::Friction(f) = e.law {
            if f.normal_element >= i {
                return Err(FrictionError::NormalNotBefore {
                    element: e.name.clone(),
                    normal_element: f.normal_element,
                });
            }
            if f.axial.is_some_and(|a| a >= net.coordinates.len()) {
                return Err(FrictionError::MissingAxial {
                    element: e.name.clone(),
                });
            }
            if !f.static_velocity.is_finite() || f.static_velocity <= 0.0 {
                return Err(FrictionError::SlipScale {
                    element: e.name.clone(),
                    static_velocity: f.static_velocity,
                });
            }
        }
    }
    Ok(())
}

/// Whether the network has any friction element.
pub fn has_friction(net: &Network) -> bool {
    net.elements
        .iter()
        .any(|e| matches!(e.law, ElementLaw::Friction(_)))
}

/// Coordinates touched by friction elements alone: they carry no stiffness, so the
/// static equilibrium leaves them at 0 and the modal analysis leaves them out (their
/// rigid-body "mode" at 0 Hz is no vibration).
pub fn free_coordinates(net: &Network) -> Vec<bool> {
    let mut held = vec![false; net.coordinates.len()];
    for e in &net.elements {
        if !matches!(e.law, ElementLaw::Friction(_)) {
            for t in &e.terms {
                held[t.coordinate] = true;
            }
        }
    }
    held.iter().map(|h| !h).collect()
}

/// Fastest friction rate of the network (1/s, 0 without friction), for normal forces up
/// to `normal_bound` on the train's contacts (a friction element pressed by another
/// friction element's force sees that one's `μ·bound`).
pub fn fastest_rate(net: &Network, normal_bound: f64) -> f64 {
    let mut bound = vec![normal_bound; net.elements.len()];
    let mut fastest: f64 = 0.0;
    for (i, e) in net.elements.iter().enumerate() {
        if let ElementLaw::Friction(f) = e.law {
            let n = f.normal_ratio * bound[f.normal_element] + f.normal_offset;
            let inv_j: f64 = e
                .terms
                .iter()
                .map(|t| t.coefficient * t.coefficient / net.coordinates[t.coordinate].mass)
                .sum();
            fastest = fastest.max(f.largest_rate(n, inv_j));
            bound[i] = n * f.static_coefficient.max(f.dynamic_coefficient);
        }
    }
    fastest
}

/// Fastest friction rate any variant of `study` can have, as a frequency (Hz, `rate/2π`:
/// RK4's bound for a first-order mode, `rate·Δt < 2.79`, is the oscillator's to 1.5 %,
/// as for the hydraulic relaxation rate), or 0 without a `[rotation]` section.
///
/// The rate `1.5·μ_s·N/v_s · Σ c²/J` is taken at every friction coefficient and side-load
/// ratio at the top of its tolerance and every inertia at its bottom (a normal tail counted
/// to 4 sd, as [`super::stiffest_corner`] does for masses), for a normal force bound
/// `N = F(h_max) + m_eff·ω_max²·max|h''|`: the nominal train's largest static element force
/// at full lift plus the train's inertia force reduced to the valve at the highest speed's
/// largest kinematic acceleration.
pub fn step_rate_hz(study: &crate::study::Study, cam: &super::cam::CamProfile) -> f64 {
    if !study.components.contains_key("rotation") {
        return 0.0;
    }
    let mut v = super::stiffest_corner(study);
    for t in study.tolerances() {
        if !t.path.starts_with("rotation.") || t.spec.unit.starts_with("kg") {
            continue;
        }
        let (_, hi) = t.param.support();
        let x = hi.min(t.param.nominal() + 4.0 * t.param.spread_sd());
        if t.path.ends_with("_friction") || t.path.ends_with("_ratio") {
            v.map.insert(t.path.clone(), x * t.spec.to_si);
        } else if t.path == "rotation.spring_eccentricity_mm" {
            // The side load grows with |e|: the larger magnitude of either end.
            let (lo, _) = t.param.support();
            let lo = lo.max(t.param.nominal() - 4.0 * t.param.spread_sd());
            v.map
                .insert(t.path.clone(), x.abs().max(lo.abs()) * t.spec.to_si);
        }
    }
    let Ok(net) = study.topology.build(&v) else {
        return 0.0;
    };
    let max_lift = cam.max_lift();
    let full_lift = super::statics::CamState {
        lift: max_lift,
        ..super::statics::CamState::BASE_CIRCLE
    };
    let static_force = super::statics::equilibrium(&net, &full_lift)
        .map(|s| s.forces.iter().fold(0.0f64, |m, f| m.max(f.abs())))
        .unwrap_or(0.0);
    let accel = (0..3600)
        .map(|i| {
            cam.evaluate(i as f64 * 2.0 * std::f64::consts::PI / 3600.0)
                .d2
                .abs()
        })
        .fold(0.0f64, f64::max);
    let omega_max = study
        .speeds_camshaft_rpm
        .iter()
        .fold(0.0f64, |m, r| m.max(*r))
        * 2.0
        * std::f64::consts::PI
        / 60.0;
    let normal_bound = static_force + net.effective_mass_at_valve() * omega_max * omega_max * accel;
    fastest_rate(&net, normal_bound) / (2.0 * std::f64::consts::PI)
}

/// The backend a study runs on: its own choice. The shader integrates the friction law
/// and the rotation metrics from the same element table as the CPU
/// (`shaders/integrate.wgsl`, section "friction and rotation"), so `auto` no longer
/// forces the CPU for a `[rotation]` study.
pub fn backend_choice(study: &crate::study::Study) -> crate::study::BackendChoice {
    study.backend
}

/// The friction of the camshaft drive torque at the cam contact (`[camshaft_drive]`, any
/// topology): a Coulomb coefficient on the contact's normal force at the friction lever
/// of the cam geometry ([`crate::integrate::rotation`] has the formulas).
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct CamDrive {
    /// Friction coefficient at the cam contact (sliding for a flat follower, the
    /// equivalent rolling and roller-bearing coefficient for a roller).
    pub friction_coefficient: f64,
    /// Cam base-circle radius r_b, m.
    pub base_radius: f64,
    /// A desmodromic train's closing cam, whose contact the same coefficient rubs.
    pub closing: Option<ClosingCamDrive>,
}

/// The geometry of a desmodromic closing cam for its friction lever about the camshaft:
/// its pad's centre is `R(θ) = R_0 + r_c − s·h(θ)` from the camshaft axis (the conjugate
/// profile takes the closing pad towards the shaft by `s·h` as the valve opens, `s` the
/// closing cam's lift ratio, `L1c·L2o/(L2c·L1o)`), its pressure angle
/// `tan α_c = s·|h'|/R` and its friction lever `R·cos α_c − r_c` (the lobe's formula,
/// [`crate::integrate::rotation::drive_friction_lever`], with the closing geometry).
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct ClosingCamDrive {
    /// The closing cam contact element.
    pub element: usize,
    /// Its pad centre's distance from the camshaft axis with the valve closed,
    /// `R_0 + r_c`, m.
    pub centre_distance: f64,
    /// The closing pad's radius r_c, m.
    pub pad_radius: f64,
    /// The closing pad's travel per metre of lobe lift, s.
    pub lift_ratio: f64,
}

/// The `[camshaft_drive]` values of one variant; a desmodromic train's closing cam
/// (`net`'s `closing_cam_contact`, its lift coefficient `−s`, the `[closing_rocker]`
/// pad) when the train has one.
///
/// # Errors
/// When `[cam]` lacks its base radius (never for a parsed study).
pub fn cam_drive(v: &Values, net: &Network) -> Result<CamDrive, MissingValue> {
    let closing = match net.find_element("closing_cam_contact") {
        Some(element) if v.has("camshaft_drive") => {
            // The closing cam's lift coefficient is −s (the desmodromic builder's).
            let lift_ratio = net.elements[element].lift_coefficient.abs();
            let pad_radius = v.si("closing_rocker", "follower_radius_mm")?;
            Some(ClosingCamDrive {
                element,
                centre_distance: v.si("camshaft_drive", "closing_cam_radius_mm")? + pad_radius,
                pad_radius,
                lift_ratio,
            })
        }
        _ => None,
    };
    Ok(CamDrive {
        friction_coefficient: v.si("camshaft_drive", "cam_friction")?,
        base_radius: v.si("cam", "base_radius_mm")?,
        closing,
    })
}

/// Checks a desmodromic closing cam's `[camshaft_drive]` geometry: with cam friction its
/// radius must be given, and the conjugate profile must keep a positive radius at full
/// lift (`R_0 − s·L > 0`, `max_lift` = L).
///
/// # Errors
/// A [`crate::study::StudyError`] naming `[camshaft_drive] closing_cam_radius_mm`.
pub fn check_closing_cam(
    study: &crate::study::Study,
    closing: &ClosingCamDrive,
    max_lift: f64,
) -> Result<(), crate::study::StudyError> {
    let key = "closing_cam_radius_mm";
    let rubs = study
        .entry("camshaft_drive", "cam_friction")
        .is_some_and(|e| e.param.support().1 > 0.0);
    let radius = closing.centre_distance - closing.pad_radius;
    if rubs && radius <= 0.0 {
        return Err(study.error(
            "camshaft_drive",
            key,
            "a desmodromic train's closing cam rubs with cam_friction too: expected its radius under the closing pad with the valve closed (mm, > 0)",
        ));
    }
    let at_full_lift = radius - closing.lift_ratio * max_lift;
    if rubs && at_full_lift <= 0.0 {
        return Err(study.error(
            "camshaft_drive",
            key,
            format!(
                "{:.2} mm leaves the closing cam no radius at full lift ({:.2} mm less {:.3} × {:.2} mm of lift): expected more than {:.2} mm",
                radius * 1e3,
                radius * 1e3,
                closing.lift_ratio,
                max_lift * 1e3,
                closing.lift_ratio * max_lift * 1e3
            ),
        ));
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The typed errors print the sentences the check used to format, byte for byte.
    #[test]
    fn friction_errors_print_the_former_sentences() {
        let name = "tip_friction";
        let cases = [
            (
                FrictionError::NormalNotBefore {
                    element: name.into(),
                    normal_element: 7,
                },
                format!(
                    "friction element `{}` takes its normal force from element {} (expected an element before it)",
                    name, 7
                ),
            ),
            (
                FrictionError::MissingAxial {
                    element: name.into(),
                },
                format!("friction element `{}` names a missing axial coordinate", name),
            ),
            (
                FrictionError::SlipScale {
                    element: name.into(),
                    static_velocity: f64::NAN,
                },
                format!("friction element `{}` has slip scale {}", name, f64::NAN),
            ),
            (
                FrictionError::SlipScale {
                    element: name.into(),
                    static_velocity: -0.0,
                },
                format!("friction element `{}` has slip scale {}", name, -0.0),
            ),
        ];
        for (e, former) in cases {
            assert_eq!(e.to_string(), former);
        }
    }
}
