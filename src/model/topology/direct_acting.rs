//! `direct_acting`: cam → flat-faced bucket tappet → valve stem → valve, held by the
//! valve spring on the seat (seed 001, seed 003). Its typed parameters and builder; its
//! schema sections are [`crate::study::topology::direct_acting`].

use super::parts::{
    self, contact, contact_law, coord, element, spring, term, CamFace, CamshaftBearing,
    LashAdjuster, ValveSpring,
};
use crate::model::network::{ContactLaw, CoordinateKind, FollowerGeometry, Network, Role};
use crate::model::values::{MissingValue, Values};

/// One variant of a `direct_acting` train, SI.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Params {
    /// Tappet mass, kg.
    pub tappet_mass_kg: f64,
    /// Force holding the tappet on the stem between events, N.
    pub tappet_hold_force_n: f64,
    /// Valve mass, kg.
    pub valve_mass_kg: f64,
    /// Valve clearance between cam and tappet, m.
    pub valve_clearance_m: f64,
    /// The cam lobe.
    pub cam: CamFace,
    /// Cam–tappet contact.
    pub cam_contact: ContactLaw,
    /// Tappet (or plunger)–stem contact.
    pub stem_contact: ContactLaw,
    /// Valve seat.
    pub seat: ContactLaw,
    /// Valve spring.
    pub valve_spring: ValveSpring,
    /// Hydraulic tappet, when `[lash_adjuster]` is given.
    pub lash_adjuster: Option<LashAdjuster>,
    /// Camshaft bearing, when `[camshaft]` is given.
    pub camshaft: Option<CamshaftBearing>,
}

impl Params {
    /// Reads one variant's values.
    ///
    /// # Errors
    /// [`MissingValue`] for a key the schema lacks.
    pub fn read(v: &Values) -> Result<Params, MissingValue> {
        Ok(Params {
            tappet_mass_kg: v.section("tappet").si("mass_g")?,
            tappet_hold_force_n: v.section("tappet").si("hold_force_n")?,
            valve_mass_kg: v.section("valve").si("mass_g")?,
            valve_clearance_m: parts::valve_clearance_m(v)?,
            cam: CamFace::read(v)?,
            cam_contact: contact_law(v.section("cam_contact"))?,
            stem_contact: contact_law(v.section("stem_contact"))?,
            seat: contact_law(v.section("seat"))?,
            valve_spring: ValveSpring::read(v)?,
            lash_adjuster: LashAdjuster::read(v)?,
            camshaft: CamshaftBearing::read(v)?,
        })
    }
}

/// Cam → flat-faced bucket tappet (valve clearance between cam and tappet) → valve stem →
/// valve, held by the valve spring on the seat. With a `[lash_adjuster]` section the
/// tappet is hydraulic (seed 001, fig. 1a): a plunger coordinate sits between the bucket
/// and the stem, the HLA between bucket and plunger, `stem_contact` between plunger and
/// stem. A light hold force keeps the tappet on
/// the stem between events (without it the tappet drifts across the clearance after
/// seating: DESIGN §1, lessons).
pub fn build(p: &Params) -> Network {
    let lash = p.valve_clearance_m;
    let mut coordinates = vec![
        coord("tappet", CoordinateKind::Translation, p.tappet_mass_kg, 1.0),
        coord(
            "valve",
            CoordinateKind::Translation,
            p.valve_mass_kg + p.valve_spring.mass_on_valve_kg(),
            1.0,
        ),
    ];
    let (tappet, valve) = (0, 1);
    // The hydraulic tappet's plunger, index 2 when present.
    let plunger = p.lash_adjuster.map(|hla| {
        coordinates.push(coord(
            "plunger",
            CoordinateKind::Translation,
            hla.plunger_mass_kg,
            1.0,
        ));
        coordinates.len() - 1
    });
    let mut cam = contact(
        "cam_contact",
        vec![term(tappet, -1.0)],
        p.cam_contact,
        Role::CamContact,
    );
    cam.lift_coefficient = 1.0;
    cam.gap = lash;
    cam.hertz = Some(p.cam.hertz(0.0));
    let bearing = p.camshaft.map(|b| b.add(&mut coordinates));
    if let Some((cy, _)) = &bearing {
        cam.terms.push(term(*cy, 1.0));
    }
    let stem_side = plunger.unwrap_or(tappet);
    let mut elements = vec![
        cam,
        contact(
            "stem_contact",
            vec![term(stem_side, 1.0), term(valve, -1.0)],
            p.stem_contact,
            Role::Contact,
        ),
    ];
    if let (Some(pl), Some(hla)) = (plunger, p.lash_adjuster) {
        elements.push(hla.element(vec![term(tappet, 1.0), term(pl, -1.0)]));
    }
    elements.extend(p.valve_spring.elements(valve, &mut coordinates));
    elements.extend([
        contact("seat", vec![term(valve, -1.0)], p.seat, Role::Seat),
        element(
            "tappet_hold",
            vec![term(tappet, -1.0)],
            spring(p.tappet_hold_force_n, 0.0, 0.0),
            Role::Structure,
        ),
    ]);
    elements.extend(bearing.map(|(_, e)| e));
    Network {
        topology: super::Topology::DirectActing.name().into(),
        coordinates,
        elements,
        valve,
        valve_lash: lash,
        follower: FollowerGeometry::Flat,
        cam_drive: None,
    }
}
