//! `desmodromic` (seed 002): an opening cam and its rocker open the valve, a conjugate
//! closing cam and its rocker close it; no closing spring. Its typed parameters and
//! builder; its schema sections are [`crate::study::topology::desmodromic`].

use super::parts::{contact, contact_law, coord, element, spring, term, CamFace, CamshaftBearing};
use crate::model::network::{ContactLaw, CoordinateKind, FollowerGeometry, Network, Role, Term};
use crate::model::values::{MissingValue, SectionValues, Values};

/// One rocker of a desmodromic train on its compliant hub, SI.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Rocker {
    /// Inertia about the hub, kg·m².
    pub inertia_kg_m2: f64,
    /// Mass moving with the hub's compliance, kg.
    pub mass_kg: f64,
    /// Arm from the hub to the cam contact, m.
    pub cam_arm_m: f64,
    /// Arm from the hub to the valve adjuster, m.
    pub valve_arm_m: f64,
    /// Radius of the rocker's pad on the cam, m.
    pub follower_radius_m: f64,
    /// Hub stiffness, N/m.
    pub hub_n_per_m: f64,
    /// Hub damping, N·s/m.
    pub hub_damping_n_s_per_m: f64,
}

impl Rocker {
    fn read(s: SectionValues) -> Result<Rocker, MissingValue> {
        Ok(Rocker {
            inertia_kg_m2: s.si("inertia_kg_mm2")?,
            mass_kg: s.si("mass_g")?,
            cam_arm_m: s.si("cam_arm_mm")?,
            valve_arm_m: s.si("valve_arm_mm")?,
            follower_radius_m: s.si("follower_radius_mm")?,
            hub_n_per_m: s.si("hub_n_per_mm")?,
            hub_damping_n_s_per_m: s.si("hub_damping_n_s_per_m")?,
        })
    }
}

/// One variant of a `desmodromic` train, SI.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Params {
    /// The opening rocker.
    pub opening_rocker: Rocker,
    /// The closing rocker.
    pub closing_rocker: Rocker,
    /// Opening cam–rocker contact.
    pub opening_cam_contact: ContactLaw,
    /// Opening rocker–valve adjuster contact.
    pub opening_adjuster: ContactLaw,
    /// Closing cam–rocker contact.
    pub closing_cam_contact: ContactLaw,
    /// Closing rocker fork–valve collar contact.
    pub closing_adjuster: ContactLaw,
    /// Backlash of the drive at the closing cam, m (0 without `[backlash]`).
    pub backlash_m: f64,
    /// Valve mass, kg.
    pub valve_mass_kg: f64,
    /// Force towards closing on the valve, N.
    pub valve_hold_force_n: f64,
    /// The cam lobe.
    pub cam: CamFace,
    /// Valve seat, when `[seat]` is given.
    pub seat: Option<ContactLaw>,
    /// Camshaft bearing, when `[camshaft]` is given.
    pub camshaft: Option<CamshaftBearing>,
}

impl Params {
    /// Reads one variant's values.
    ///
    /// # Errors
    /// [`MissingValue`] for a key the schema lacks.
    pub fn read(v: &Values) -> Result<Params, MissingValue> {
        let valve = v.section("valve");
        Ok(Params {
            opening_rocker: Rocker::read(v.section("opening_rocker"))?,
            closing_rocker: Rocker::read(v.section("closing_rocker"))?,
            opening_cam_contact: contact_law(v.section("opening_cam_contact"))?,
            opening_adjuster: contact_law(v.section("opening_adjuster"))?,
            closing_cam_contact: contact_law(v.section("closing_cam_contact"))?,
            closing_adjuster: contact_law(v.section("closing_adjuster"))?,
            backlash_m: v
                .optional_section("backlash")
                .map_or(Ok(0.0), |s| s.si("clearance_mm"))?,
            valve_mass_kg: valve.si("mass_g")?,
            valve_hold_force_n: valve.si("hold_force_n")?,
            cam: CamFace::read(v)?,
            seat: v.optional_section("seat").map(contact_law).transpose()?,
            camshaft: CamshaftBearing::read(v)?,
        })
    }
}

/// Desmodromic train (seed 002, fig. 1b, tables 1–5): the opening cam drives the opening
/// rocker, which pushes the valve open through its adjuster; the conjugate closing cam
/// drives the closing rocker, whose fork pulls the valve shut under its collar. There is
/// no closing spring. The cam law is the lift at the opening rocker's pad; the valve
/// moves `L2o/L1o` times it.
///
/// Coordinates: opening rocker rotation θo and its hub translation po, closing rocker
/// θc and pc, the valve y_v (and the camshaft y_c with `[camshaft]`). Each rocker sits on
/// a compliant hub (seed 002, table 5): the hub yields by p along the line of its loads,
/// which relieves both its contacts. Deflections (compression positive):
///
/// - opening cam: `δ = h (+ y_c) − L1o θo − po`;
/// - opening adjuster: `δ = L2o θo − po − y_v`;
/// - closing adjuster: `δ = y_v − L2c θc − pc` (the valve running ahead of the closing
///   rocker presses its collar on the fork);
/// - closing cam: `δ = L1c θc − pc (− y_c) − s·h − b`, with `s = L1c·L2o/(L2c·L1o)`: the
///   conjugate profile holds the closing rocker to the same kinematic lift, acting in the
///   opposite sense, with the backlash b as its gap. The two cams' reactions are taken
///   to load the camshaft bearing in opposite senses (the closing rocker's pad is on the
///   far side of the shaft, as seed 002 fig. 1b draws it).
/// - a light hold force on the valve towards closing (`[valve] hold_force_n`): seed 002
///   has no spring; without any force the valve floats in the backlash between events.
///   It keeps the opening side closed at rest, so the backlash sits at the closing cam.
///
/// All four drive contacts have the role `DriveContact`: each opens whenever the other
/// cam takes over (the opening side on the deceleration, the closing side on the
/// acceleration), which is the normal working of a positive drive, not a contact loss.
/// What fails in a desmodromic train is the valve leaving its prescribed lift by more
/// than the backlash: `lift_deviation_max_mm` judges that.
pub fn build(p: &Params) -> Network {
    let (opening, closing) = (&p.opening_rocker, &p.closing_rocker);
    let l1o = opening.cam_arm_m;
    let l2o = opening.valve_arm_m;
    let l1c = closing.cam_arm_m;
    let l2c = closing.valve_arm_m;
    let ratio = l2o / l1o;
    let backlash = p.backlash_m;
    let t = CoordinateKind::Translation;
    let r = CoordinateKind::Rotation;
    let mut coordinates = vec![
        coord("opening_rocker", r, opening.inertia_kg_m2, 1.0 / l1o),
        coord("opening_hub", t, opening.mass_kg, 0.0),
        coord("closing_rocker", r, closing.inertia_kg_m2, ratio / l2c),
        coord("closing_hub", t, closing.mass_kg, 0.0),
        coord("valve", t, p.valve_mass_kg, ratio),
    ];
    let (theta_o, hub_o, theta_c, hub_c, valve) = (0, 1, 2, 3, 4);
    let drive = |name: &str, terms: Vec<Term>, law: ContactLaw| {
        contact(name, terms, law, Role::DriveContact)
    };
    let mut opening_cam = drive(
        "opening_cam_contact",
        vec![term(theta_o, -l1o), term(hub_o, -1.0)],
        p.opening_cam_contact,
    );
    opening_cam.lift_coefficient = 1.0;
    let pad = opening.follower_radius_m;
    opening_cam.hertz = Some(p.cam.hertz(pad));
    let mut closing_cam = drive(
        "closing_cam_contact",
        vec![term(theta_c, l1c), term(hub_c, -1.0)],
        p.closing_cam_contact,
    );
    closing_cam.lift_coefficient = -l1c * ratio / l2c;
    closing_cam.gap = backlash;
    let bearing = p.camshaft.map(|b| b.add(&mut coordinates));
    if let Some((cy, _)) = &bearing {
        opening_cam.terms.push(term(*cy, 1.0));
        closing_cam.terms.push(term(*cy, -1.0));
    }
    let hub = |name: &str, rocker: &Rocker, c: usize| {
        element(
            name,
            vec![term(c, 1.0)],
            spring(0.0, rocker.hub_n_per_m, rocker.hub_damping_n_s_per_m),
            Role::Structure,
        )
    };
    let mut elements = vec![
        opening_cam,
        drive(
            "opening_adjuster",
            vec![term(theta_o, l2o), term(hub_o, -1.0), term(valve, -1.0)],
            p.opening_adjuster,
        ),
        drive(
            "closing_adjuster",
            vec![term(valve, 1.0), term(theta_c, -l2c), term(hub_c, -1.0)],
            p.closing_adjuster,
        ),
        closing_cam,
        hub("opening_hub", opening, hub_o),
        hub("closing_hub", closing, hub_c),
        element(
            "valve_hold",
            vec![term(valve, 1.0)],
            spring(p.valve_hold_force_n, 0.0, 0.0),
            Role::Structure,
        ),
    ];
    if let Some(seat) = p.seat {
        elements.push(contact("seat", vec![term(valve, -1.0)], seat, Role::Seat));
    }
    elements.extend(bearing.map(|(_, e)| e));
    Network {
        topology: super::Topology::Desmodromic.name().into(),
        coordinates,
        elements,
        valve,
        valve_lash: 0.0,
        follower: FollowerGeometry::Roller { radius: pad },
        cam_drive: None,
    }
}
