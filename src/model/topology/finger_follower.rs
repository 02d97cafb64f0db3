//! `finger_follower` (seed 004): an end-pivot roller finger on a mechanical or hydraulic
//! pivot, cam on the roller between pivot and valve. Its typed parameters and builder;
//! its schema sections are [`crate::study::topology::finger_follower`].

use super::parts::{
    contact, contact_law, coord, cos_term, term, CamFace, CamshaftBearing, LashAdjuster,
    ValveSpring,
};
use crate::model::network::{
    ContactLaw, CoordinateKind, Element, FollowerGeometry, Network, Projection, Role,
};
use crate::model::values::{MissingValue, Values};

/// The finger's mechanical pivot support (`[pivot]`), SI.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct MechanicalPivot {
    /// Plunger mass moving with the pivot, kg.
    pub mass_kg: f64,
    /// Support stiffness, N/m.
    pub stiffness_n_per_m: f64,
    /// Support damping, N·s/m.
    pub damping_n_s_per_m: f64,
    /// Plunger spring force, N.
    pub preload_n: f64,
    /// Penetration over which the damping fades in, m.
    pub damping_depth_m: f64,
}

/// What holds the finger's pivot: exactly one of `[pivot]` and `[lash_adjuster]`
/// ([`crate::model::Model::new`] rejects a study with both or neither).
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum PivotSupport {
    /// A stiff one-sided support with the plunger spring's preload.
    Mechanical(MechanicalPivot),
    /// A hydraulic lash adjuster (seed 004's layout).
    Hydraulic(LashAdjuster),
}

/// One variant of a `finger_follower` train, SI.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Params {
    /// Finger inertia about its pivot, roller included, kg·m².
    pub finger_inertia_kg_m2: f64,
    /// Arm a from the pivot to the roller axis, m.
    pub cam_arm_m: f64,
    /// Arm b from the pivot to the valve-tip pad, m.
    pub valve_arm_m: f64,
    /// Roller radius, m.
    pub roller_radius_m: f64,
    /// The pivot's support.
    pub pivot: PivotSupport,
    /// Valve mass, kg.
    pub valve_mass_kg: f64,
    /// The cam lobe.
    pub cam: CamFace,
    /// Cam–roller contact.
    pub cam_contact: ContactLaw,
    /// Finger pad–valve tip contact.
    pub finger_valve: ContactLaw,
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
    /// [`MissingValue`] for a key the schema lacks (or a `[pivot]` section missing where
    /// no `[lash_adjuster]` is given).
    pub fn read(v: &Values) -> Result<Params, MissingValue> {
        let finger = v.section("finger");
        // With `[lash_adjuster]` the pivot is the HLA plunger (seed 004's layout).
        let pivot = match LashAdjuster::read(v)? {
            Some(hla) => PivotSupport::Hydraulic(hla),
            None => {
                let s = v.section("pivot");
                PivotSupport::Mechanical(MechanicalPivot {
                    mass_kg: s.si("mass_g")?,
                    stiffness_n_per_m: s.si("stiffness_n_per_mm")?,
                    damping_n_s_per_m: s.si("damping_n_s_per_m")?,
                    preload_n: s.si("preload_n")?,
                    damping_depth_m: s.si("damping_depth_um")?,
                })
            }
        };
        Ok(Params {
            finger_inertia_kg_m2: finger.si("inertia_kg_mm2")?,
            cam_arm_m: finger.si("cam_arm_mm")?,
            valve_arm_m: finger.si("valve_arm_mm")?,
            roller_radius_m: finger.si("roller_radius_mm")?,
            pivot,
            valve_mass_kg: v.section("valve").si("mass_g")?,
            cam: CamFace::read(v)?,
            cam_contact: contact_law(v.section("cam_contact"))?,
            finger_valve: contact_law(v.section("finger_valve"))?,
            seat: contact_law(v.section("seat"))?,
            valve_spring: ValveSpring::read(v)?,
            camshaft: CamshaftBearing::read(v)?,
        })
    }
}

/// End-pivot roller finger follower (seed 004, §3.4, figs 12–15: "the overhead cam
/// pushes the roller in the middle of the rocker, with the HLA as the pivot point"): the
/// finger turns about its pivot at one end, the cam acts on its roller at arm `a` from the
/// pivot, the valve tip sits under its pad at arm `b`. The cam law is the lift at the
/// roller; the valve moves `b/a` times it.
///
/// Coordinates: the finger rotation θ (inertia about the pivot, roller included), the
/// pivot translation p (the lash-adjuster plunger, positive down into its body, moving the
/// whole finger with it), the valve y_v (and the camshaft y_c with `[camshaft]`). A point of
/// the finger at arm x moves `p + x·θ`. Deflections (compression positive):
///
/// - cam–roller, along the line of action at pressure angle α (as in
///   [`super::rocker_roller::build`], seed 000 eq 10): `δ = (h (+ y_c) − p − a θ)·cos α`;
///   the side component `sin α` would load the finger along its length, which the pivot
///   takes without a coordinate;
/// - finger–valve tip: `δ = p + b θ − y_v` (no clearance: a lash adjuster takes it up);
/// - pivot support: a stiff one-sided contact from the head on the plunger,
///   `δ = p + F0/k`, i.e. `F = F0 + k p` while positive: the plunger spring's preload F0
///   keeps the finger on cam and valve tip at zero lash, and the support never pulls.
///   This stands in for the hydraulic lash adjuster (seed 004, eqs 14–16), whose element
///   can replace it on the same coordinate.
///
/// Statics at a fixed lift: moments about the pivot give the valve-tip force
/// `F_v = F_c·a/b` for a cam force F_c (cos α = 1), and the pivot carries `F_c − F_v`.
pub fn build(p: &Params) -> Network {
    let a = p.cam_arm_m;
    let b = p.valve_arm_m;
    let t = CoordinateKind::Translation;
    let mut coordinates = vec![
        coord(
            "finger",
            CoordinateKind::Rotation,
            p.finger_inertia_kg_m2,
            1.0 / a,
        ),
        coord(
            "pivot",
            t,
            match p.pivot {
                PivotSupport::Hydraulic(hla) => hla.plunger_mass_kg,
                PivotSupport::Mechanical(m) => m.mass_kg,
            },
            0.0,
        ),
        coord(
            "valve",
            t,
            p.valve_mass_kg + p.valve_spring.mass_on_valve_kg(),
            b / a,
        ),
    ];
    let (finger, pivot, valve) = (0, 1, 2);
    let mut cam = contact(
        "cam_contact",
        vec![cos_term(finger, -a), cos_term(pivot, -1.0)],
        p.cam_contact,
        Role::CamContact,
    );
    cam.lift_coefficient = 1.0;
    cam.lift_projection = Projection::CosPressureAngle;
    let roller_radius = p.roller_radius_m;
    cam.hertz = Some(p.cam.hertz(roller_radius));
    let bearing = p.camshaft.map(|b| b.add(&mut coordinates));
    if let Some((cy, _)) = &bearing {
        cam.terms.push(cos_term(*cy, 1.0));
    }
    let support = match p.pivot {
        // Plunger compression = the pivot's travel in the valve-opening direction.
        PivotSupport::Hydraulic(hla) => hla.element(vec![term(pivot, 1.0)]),
        PivotSupport::Mechanical(m) => mechanical_pivot(&m, pivot),
    };
    let mut elements = vec![
        cam,
        contact(
            "finger_valve",
            vec![term(finger, b), term(pivot, 1.0), term(valve, -1.0)],
            p.finger_valve,
            Role::Contact,
        ),
        support,
    ];
    elements.extend(p.valve_spring.elements(valve, &mut coordinates));
    elements.push(contact("seat", vec![term(valve, -1.0)], p.seat, Role::Seat));
    elements.extend(bearing.map(|(_, e)| e));
    Network {
        topology: super::Topology::FingerFollower.name().into(),
        coordinates,
        elements,
        valve,
        valve_lash: 0.0,
        follower: FollowerGeometry::Roller {
            radius: roller_radius,
        },
        cam_drive: None,
    }
}

/// The `[pivot]` section's mechanical support of the finger: a stiff one-sided contact on
/// the pivot coordinate with the plunger spring's preload.
fn mechanical_pivot(m: &MechanicalPivot, pivot: usize) -> Element {
    let k_pivot = m.stiffness_n_per_m;
    let damping = m.damping_n_s_per_m;
    let mut support = contact(
        "pivot",
        vec![term(pivot, 1.0)],
        ContactLaw {
            linear: k_pivot,
            quadratic: 0.0,
            hertz: 0.0,
            hertz_exponent: 1.5,
            penetration_damping: damping,
            separation_damping: damping,
            damping_depth: m.damping_depth_m,
        },
        Role::Contact,
    );
    // A negative gap: the support is already compressed by F0/k with the plunger at p = 0.
    support.gap = -m.preload_n / k_pivot;
    support
}
