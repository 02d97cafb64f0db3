//! `rocker_roller`: the 8-degree-of-freedom cam–roller–follower–rocker–valve train of
//! seed 000 (fig. 2, table 2). Its typed parameters and builder; its schema sections are
//! [`crate::study::topology::rocker_roller`].

use super::parts::{
    self, contact, contact_law, coord, cos_term, element, sin_term, spring, term, CamFace,
    ValveSpring,
};
use crate::model::network::{
    ContactLaw, CoordinateKind, FollowerGeometry, Network, Projection, Role,
};
use crate::model::values::{MissingValue, Values};

/// One variant of a `rocker_roller` train, SI.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Params {
    /// Camshaft mass at the lobe, kg.
    pub camshaft_mass_kg: f64,
    /// Horizontal camshaft bearing stiffness, N/m.
    pub camshaft_horizontal_n_per_m: f64,
    /// Vertical camshaft bearing stiffness, N/m.
    pub camshaft_vertical_n_per_m: f64,
    /// Camshaft bearing damping, N·s/m.
    pub camshaft_damping_n_s_per_m: f64,
    /// Roller mass, kg.
    pub roller_mass_kg: f64,
    /// Roller radius, m.
    pub roller_radius_m: f64,
    /// Roller bearing stiffness (both axes), N/m.
    pub roller_bearing_n_per_m: f64,
    /// Roller bearing damping, N·s/m.
    pub roller_damping_n_s_per_m: f64,
    /// Follower body carrying the roller, kg.
    pub follower_lower_mass_kg: f64,
    /// Follower end at the rocker, kg.
    pub follower_upper_mass_kg: f64,
    /// Stiffness between the follower's two masses, N/m.
    pub follower_link_n_per_m: f64,
    /// Damping between them, N·s/m.
    pub follower_link_damping_n_s_per_m: f64,
    /// Rocker inertia about its pivot, kg·m².
    pub rocker_inertia_kg_m2: f64,
    /// Arm L1 from pivot to follower, m.
    pub follower_arm_m: f64,
    /// Arm L2 from pivot to valve, m.
    pub valve_arm_m: f64,
    /// Valve mass, kg.
    pub valve_mass_kg: f64,
    /// Valve clearance at the rocker–valve contact, m.
    pub valve_clearance_m: f64,
    /// The cam lobe.
    pub cam: CamFace,
    /// Cam–roller contact.
    pub cam_contact: ContactLaw,
    /// Follower–rocker contact.
    pub follower_rocker: ContactLaw,
    /// Rocker–valve contact.
    pub rocker_valve: ContactLaw,
    /// Valve spring.
    pub valve_spring: ValveSpring,
    /// Valve seat, when `[seat]` is given.
    pub seat: Option<ContactLaw>,
}

impl Params {
    /// Reads one variant's values.
    ///
    /// # Errors
    /// [`MissingValue`] for a key the schema lacks.
    pub fn read(v: &Values) -> Result<Params, MissingValue> {
        let camshaft = v.section("camshaft");
        let roller = v.section("roller");
        let follower = v.section("follower");
        let rocker = v.section("rocker");
        Ok(Params {
            camshaft_mass_kg: camshaft.si("mass_g")?,
            camshaft_horizontal_n_per_m: camshaft.si("horizontal_bearing_n_per_mm")?,
            camshaft_vertical_n_per_m: camshaft.si("vertical_bearing_n_per_mm")?,
            camshaft_damping_n_s_per_m: camshaft.si("bearing_damping_n_s_per_m")?,
            roller_mass_kg: roller.si("mass_g")?,
            roller_radius_m: roller.si("radius_mm")?,
            roller_bearing_n_per_m: roller.si("bearing_n_per_mm")?,
            roller_damping_n_s_per_m: roller.si("bearing_damping_n_s_per_m")?,
            follower_lower_mass_kg: follower.si("lower_mass_g")?,
            follower_upper_mass_kg: follower.si("upper_mass_g")?,
            follower_link_n_per_m: follower.si("link_n_per_mm")?,
            follower_link_damping_n_s_per_m: follower.si("link_damping_n_s_per_m")?,
            rocker_inertia_kg_m2: rocker.si("inertia_kg_mm2")?,
            follower_arm_m: rocker.si("follower_arm_mm")?,
            valve_arm_m: rocker.si("valve_arm_mm")?,
            valve_mass_kg: v.section("valve").si("mass_g")?,
            valve_clearance_m: parts::valve_clearance_m(v)?,
            cam: CamFace::read(v)?,
            cam_contact: contact_law(v.section("cam_contact"))?,
            follower_rocker: contact_law(v.section("follower_rocker"))?,
            rocker_valve: contact_law(v.section("rocker_valve"))?,
            valve_spring: ValveSpring::read(v)?,
            seat: v.optional_section("seat").map(contact_law).transpose()?,
        })
    }
}

/// The 8-degree-of-freedom cam–roller–follower–rocker–valve train of seed 000 (fig. 2,
/// table 2). Its equations of motion are not printed in the seed; this reconstruction:
///
/// - coordinates: camshaft horizontal `x_c` and vertical `y_c` (mass M_c on bearings
///   K_hs, K_vs), roller `x_r`, `y_r` (mass M_r on its bearing K_rb, both axes), follower
///   lower and upper masses (joined by a spring-damper), rocker rotation `θ_s` (inertia
///   about the pivot), valve `y_v`;
/// - the cam–roller contact acts along the line of action at pressure angle α (seed 000,
///   eq 10): `δ = (h + y_c − y_r)·cos α + (x_c − x_r)·sin α`;
/// - follower–rocker contact at arm L1: `δ = y_fu − L1 θ_s`; rocker–valve contact at arm
///   L2: `δ = L2 θ_s − y_v − lash` (seed 000, eq 12, up to sign);
/// - the valve spring K_rs with preload `K_rs·δ_rs` on the valve; the seat is optional
///   (seed 000 has none: the spring holds the chain on the cam).
pub fn build(p: &Params) -> Network {
    let lash = p.valve_clearance_m;
    let l1 = p.follower_arm_m;
    let l2 = p.valve_arm_m;
    let ratio = l2 / l1;
    let m_cam = p.camshaft_mass_kg;
    let m_roller = p.roller_mass_kg;
    let t = CoordinateKind::Translation;
    let mut coordinates = vec![
        coord("camshaft_x", t, m_cam, 0.0),
        coord("camshaft_y", t, m_cam, 0.0),
        coord("roller_x", t, m_roller, 0.0),
        coord("roller_y", t, m_roller, 1.0),
        coord("follower_lower", t, p.follower_lower_mass_kg, 1.0),
        coord("follower_upper", t, p.follower_upper_mass_kg, 1.0),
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
            ratio,
        ),
    ];
    let (cx, cy, rx, ry, fl, fu, rocker, valve) = (0, 1, 2, 3, 4, 5, 6, 7);
    let bearing_c = p.camshaft_damping_n_s_per_m;
    let roller_c = p.roller_damping_n_s_per_m;
    let k_roller = p.roller_bearing_n_per_m;
    let mut cam = contact(
        "cam_contact",
        vec![
            cos_term(ry, -1.0),
            cos_term(cy, 1.0),
            sin_term(rx, -1.0),
            sin_term(cx, 1.0),
        ],
        p.cam_contact,
        Role::CamContact,
    );
    cam.lift_coefficient = 1.0;
    cam.lift_projection = Projection::CosPressureAngle;
    let roller_radius = p.roller_radius_m;
    cam.hertz = Some(p.cam.hertz(roller_radius));
    let mut rocker_valve = contact(
        "rocker_valve",
        vec![term(rocker, l2), term(valve, -1.0)],
        p.rocker_valve,
        Role::Contact,
    );
    rocker_valve.gap = lash;
    let mut elements = vec![
        element(
            "camshaft_bearing_x",
            vec![term(cx, 1.0)],
            spring(0.0, p.camshaft_horizontal_n_per_m, bearing_c),
            Role::Structure,
        ),
        element(
            "camshaft_bearing_y",
            vec![term(cy, 1.0)],
            spring(0.0, p.camshaft_vertical_n_per_m, bearing_c),
            Role::Structure,
        ),
        cam,
        element(
            "roller_bearing_x",
            vec![term(rx, 1.0)],
            spring(0.0, k_roller, roller_c),
            Role::Structure,
        ),
        element(
            "roller_bearing_y",
            vec![term(ry, 1.0), term(fl, -1.0)],
            spring(0.0, k_roller, roller_c),
            Role::Structure,
        ),
        element(
            "follower_link",
            vec![term(fl, 1.0), term(fu, -1.0)],
            spring(
                0.0,
                p.follower_link_n_per_m,
                p.follower_link_damping_n_s_per_m,
            ),
            Role::Structure,
        ),
        contact(
            "follower_rocker",
            vec![term(fu, 1.0), term(rocker, -l1)],
            p.follower_rocker,
            Role::Contact,
        ),
        rocker_valve,
    ];
    elements.extend(p.valve_spring.elements(valve, &mut coordinates));
    if let Some(seat) = p.seat {
        elements.push(contact("seat", vec![term(valve, -1.0)], seat, Role::Seat));
    }
    Network {
        topology: super::Topology::RockerRoller.name().into(),
        coordinates,
        elements,
        valve,
        valve_lash: lash,
        follower: FollowerGeometry::Roller {
            radius: roller_radius,
        },
        cam_drive: None,
    }
}
