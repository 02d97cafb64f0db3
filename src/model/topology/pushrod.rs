//! `pushrod` (OHV): cam → lifter → pushrod → rocker → valve. Its typed parameters and
//! builder; its schema sections are [`crate::study::topology::pushrod`].

use super::parts::{
    self, contact, contact_law, coord, element, spring, term, CamFace, CamshaftBearing, ValveSpring,
};
use crate::model::network::{ContactLaw, CoordinateKind, FollowerGeometry, Network, Role};
use crate::model::values::{MissingValue, Values};

/// One variant of a `pushrod` train, SI.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Params {
    /// Lifter mass, kg.
    pub lifter_mass_kg: f64,
    /// Lifter roller radius, m (0: flat-faced).
    pub lifter_roller_radius_m: f64,
    /// Pushrod mass, kg (half at each end).
    pub pushrod_mass_kg: f64,
    /// Pushrod axial stiffness, N/m.
    pub pushrod_stiffness_n_per_m: f64,
    /// Pushrod axial damping, N·s/m.
    pub pushrod_damping_n_s_per_m: f64,
    /// Rocker inertia about its pivot, kg·m².
    pub rocker_inertia_kg_m2: f64,
    /// Arm L1 from pivot to pushrod, m.
    pub pushrod_arm_m: f64,
    /// Arm L2 from pivot to valve, m.
    pub valve_arm_m: f64,
    /// Force at the pushrod end holding the chain on the cam between events, N.
    pub rocker_hold_force_n: f64,
    /// Valve mass, kg.
    pub valve_mass_kg: f64,
    /// Valve clearance at the rocker–valve tip, m.
    pub valve_clearance_m: f64,
    /// The cam lobe.
    pub cam: CamFace,
    /// Cam–lifter contact.
    pub cam_contact: ContactLaw,
    /// Lifter–pushrod contact.
    pub lifter_pushrod: ContactLaw,
    /// Pushrod–rocker contact.
    pub pushrod_rocker: ContactLaw,
    /// Rocker–valve tip contact.
    pub rocker_valve: ContactLaw,
    /// Valve seat.
    pub seat: ContactLaw,
    /// Valve spring.
    pub valve_spring: ValveSpring,
    /// Camshaft bearing, when `[camshaft]` is given.
    pub camshaft: Option<CamshaftBearing>,
}

impl Params {
    /// Reads one variant's values.
    ///
    /// # Errors
    /// [`MissingValue`] for a key the schema lacks.
    pub fn read(v: &Values) -> Result<Params, MissingValue> {
        let lifter = v.section("lifter");
        let pushrod = v.section("pushrod");
        let rocker = v.section("rocker");
        Ok(Params {
            lifter_mass_kg: lifter.si("mass_g")?,
            lifter_roller_radius_m: lifter.si("roller_radius_mm")?,
            pushrod_mass_kg: pushrod.si("mass_g")?,
            pushrod_stiffness_n_per_m: pushrod.si("stiffness_n_per_mm")?,
            pushrod_damping_n_s_per_m: pushrod.si("damping_n_s_per_m")?,
            rocker_inertia_kg_m2: rocker.si("inertia_kg_mm2")?,
            pushrod_arm_m: rocker.si("follower_arm_mm")?,
            valve_arm_m: rocker.si("valve_arm_mm")?,
            rocker_hold_force_n: rocker.si("hold_force_n")?,
            valve_mass_kg: v.section("valve").si("mass_g")?,
            valve_clearance_m: parts::valve_clearance_m(v)?,
            cam: CamFace::read(v)?,
            cam_contact: contact_law(v.section("cam_contact"))?,
            lifter_pushrod: contact_law(v.section("lifter_pushrod"))?,
            pushrod_rocker: contact_law(v.section("pushrod_rocker"))?,
            rocker_valve: contact_law(v.section("rocker_valve"))?,
            seat: contact_law(v.section("seat"))?,
            valve_spring: ValveSpring::read(v)?,
            camshaft: CamshaftBearing::read(v)?,
        })
    }
}

/// Pushrod (OHV) train: cam → lifter (flat, or roller when `roller_radius_mm > 0`) →
/// pushrod (two end masses, half its mass each, joined by its axial stiffness) → rocker
/// (rotation θ, pushrod arm L1, valve arm L2) → valve, with the valve clearance at the
/// rocker–valve tip, the valve spring (lumped or coil chain), the seat and optionally the
/// camshaft bearing. Deflections (compression positive):
///
/// - cam–lifter `δ = h (+ y_c) − y_l`; lifter–pushrod `δ = y_l − y_pl`; pushrod
///   `δ = y_pl − y_pu`; pushrod–rocker `δ = y_pu − L1 θ`; rocker–valve
///   `δ = L2 θ − y_v − lash` (seed 000 eq 12 for the lever terms);
/// - a light hold force at the pushrod end of the rocker (`[rocker] hold_force_n`) keeps
///   rocker, pushrod and lifter on the cam while the clearance is open (DESIGN §1,
///   lessons: without it they drift across the clearance between events).
///
/// The cam contact acts along the lifter axis: for a roller lifter the pressure angle
/// enters the cam geometry (curvature, Hertz stress) but the side load it puts on the
/// lifter bore is not modelled.
pub fn build(p: &Params) -> Network {
    let lash = p.valve_clearance_m;
    let l1 = p.pushrod_arm_m;
    let l2 = p.valve_arm_m;
    let half_rod = 0.5 * p.pushrod_mass_kg;
    let t = CoordinateKind::Translation;
    let mut coordinates = vec![
        coord("lifter", t, p.lifter_mass_kg, 1.0),
        coord("pushrod_lower", t, half_rod, 1.0),
        coord("pushrod_upper", t, half_rod, 1.0),
        coord(
            "rocker",
            CoordinateKind::Rotation,
            p.rocker_inertia_kg_m2,
            1.0 / l1,
        ),
        coord(
            "valve",
            t,
            p.valve_mass_kg + p.valve_spring.mass_on_valve_kg(),
            l2 / l1,
        ),
    ];
    let (lifter, lower, upper, rocker, valve) = (0, 1, 2, 3, 4);
    let roller_radius = p.lifter_roller_radius_m;
    let mut cam = contact(
        "cam_contact",
        vec![term(lifter, -1.0)],
        p.cam_contact,
        Role::CamContact,
    );
    cam.lift_coefficient = 1.0;
    cam.hertz = Some(p.cam.hertz(roller_radius.max(0.0)));
    let bearing = p.camshaft.map(|b| b.add(&mut coordinates));
    if let Some((cy, _)) = &bearing {
        cam.terms.push(term(*cy, 1.0));
    }
    let mut rocker_valve = contact(
        "rocker_valve",
        vec![term(rocker, l2), term(valve, -1.0)],
        p.rocker_valve,
        Role::Contact,
    );
    rocker_valve.gap = lash;
    let mut elements = vec![
        cam,
        contact(
            "lifter_pushrod",
            vec![term(lifter, 1.0), term(lower, -1.0)],
            p.lifter_pushrod,
            Role::Contact,
        ),
        element(
            "pushrod",
            vec![term(lower, 1.0), term(upper, -1.0)],
            spring(
                0.0,
                p.pushrod_stiffness_n_per_m,
                p.pushrod_damping_n_s_per_m,
            ),
            Role::Structure,
        ),
        contact(
            "pushrod_rocker",
            vec![term(upper, 1.0), term(rocker, -l1)],
            p.pushrod_rocker,
            Role::Contact,
        ),
        rocker_valve,
    ];
    elements.extend(p.valve_spring.elements(valve, &mut coordinates));
    elements.push(contact("seat", vec![term(valve, -1.0)], p.seat, Role::Seat));
    // Generalised force −L1·F on θ: a torque turning the rocker's pushrod end onto the rod.
    elements.push(element(
        "rocker_hold",
        vec![term(rocker, l1)],
        spring(p.rocker_hold_force_n, 0.0, 0.0),
        Role::Structure,
    ));
    elements.extend(bearing.map(|(_, e)| e));
    Network {
        topology: super::Topology::Pushrod.name().into(),
        coordinates,
        elements,
        valve,
        valve_lash: lash,
        follower: if roller_radius > 0.0 {
            FollowerGeometry::Roller {
                radius: roller_radius,
            }
        } else {
            FollowerGeometry::Flat
        },
        cam_drive: None,
    }
}
