//! Topology builders: a study's components (in SI, one variant's values) → a [`Network`].
//!
//! Contract: each builder reads only its own sections' keys from a [`Values`] map and
//! emits coordinates (positive in the valve-opening direction) and elements; a new
//! topology is a new function here, never a change to an integrator or the shader.
//! Sign convention: a deflection is positive in compression and its force acts on each
//! term's coordinate as `−c·F` (see [`super::network`]).

use std::collections::BTreeMap;

use super::network::{
    ContactLaw, Coordinate, CoordinateKind, Element, ElementLaw, FollowerGeometry, GasLaw,
    HertzGeometry, Network, Projection, Role, SpringLaw, Term,
};

/// One variant's parameter values in SI, keyed `section.key` (the study's key names).
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Values {
    /// `section.key` → SI value.
    pub map: BTreeMap<String, f64>,
    /// Sections present in the study.
    pub sections: Vec<String>,
}

impl Values {
    /// The SI value of `section.key`; NaN when absent (the study validator guarantees
    /// presence, so NaN only shows a builder asking for a key its schema lacks, and it
    /// propagates to a failed [`Network::check`]).
    pub fn get(&self, section: &str, key: &str) -> f64 {
        self.map
            .get(&format!("{section}.{key}"))
            .copied()
            .unwrap_or(f64::NAN)
    }

    /// Whether an optional section was given.
    pub fn has(&self, section: &str) -> bool {
        self.sections.iter().any(|s| s == section)
    }
}

fn contact_law(v: &Values, section: &str) -> ContactLaw {
    let exponent = v.get(section, "hertz_exponent");
    let damping = v.get(section, "damping_n_s_per_m");
    let separation = v.get(section, "separation_damping_n_s_per_m");
    ContactLaw {
        linear: v.get(section, "stiffness_n_per_mm"),
        quadratic: v.get(section, "quadratic_n_per_mm2"),
        // kh given for δ in mm: F = kh·δ_mm^p = kh·1000^p·δ_m^p.
        hertz: v.get(section, "hertz_n_per_mm_pow") * 1000f64.powf(exponent),
        hertz_exponent: exponent,
        penetration_damping: damping,
        separation_damping: if separation.is_nan() {
            damping
        } else {
            separation
        },
        damping_depth: v.get(section, "damping_depth_um"),
    }
}

fn contact_modulus(v: &Values) -> f64 {
    // seed 003, eq 15: 1/E_m = (1 − ν_f²)/E_f + (1 − ν_c²)/E_c
    let (ec, nc) = (
        v.get("cam", "youngs_modulus_gpa"),
        v.get("cam", "poisson_ratio"),
    );
    let (ef, nf) = (
        v.get("cam", "follower_youngs_modulus_gpa"),
        v.get("cam", "follower_poisson_ratio"),
    );
    1.0 / ((1.0 - nf * nf) / ef + (1.0 - nc * nc) / ec)
}

fn coord(name: &str, kind: CoordinateKind, mass: f64, kinematic_ratio: f64) -> Coordinate {
    Coordinate {
        name: name.into(),
        kind,
        mass,
        kinematic_ratio,
    }
}

fn term(coordinate: usize, coefficient: f64) -> Term {
    Term {
        coordinate,
        coefficient,
        projection: Projection::One,
    }
}

fn element(name: &str, terms: Vec<Term>, law: ElementLaw, role: Role) -> Element {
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

fn spring(preload: f64, stiffness: f64, damping: f64) -> ElementLaw {
    ElementLaw::Spring(SpringLaw {
        preload,
        stiffness,
        damping,
    })
}

/// Builds the network of `topology` from one variant's values.
///
/// # Errors
/// An unknown topology name (the study validator already rejects those).
pub fn build(topology: &str, v: &Values) -> Result<Network, String> {
    let mut net = match topology {
        "direct_acting" => direct_acting(v),
        "rocker_roller" => rocker_roller(v),
        other => return Err(format!("unknown topology `{other}`")),
    };
    if v.has("gas") {
        add_gas_force(&mut net, v);
    }
    Ok(net)
}

/// The `[gas]` section's force on the valve head, for any topology: one element on the
/// valve coordinate, `F = (π d²/4)·Δp(θ)`, closing the valve for `Δp > 0` (see
/// [`super::network::GasLaw`]).
pub fn add_gas_force(net: &mut Network, v: &Values) {
    let d = v.get("gas", "valve_head_diameter_mm");
    let valve = net.valve;
    net.elements.push(element(
        "gas_force",
        vec![term(valve, 1.0)],
        ElementLaw::Gas(GasLaw {
            area: std::f64::consts::PI * d * d / 4.0,
        }),
        Role::Structure,
    ));
}

/// Cam → flat-faced bucket tappet (valve clearance between cam and tappet) → valve stem →
/// valve, held by the valve spring on the seat. A light hold force keeps the tappet on
/// the stem between events (without it the tappet drifts across the clearance after
/// seating: DESIGN §1, lessons).
pub fn direct_acting(v: &Values) -> Network {
    let lash = if v.has("lash") {
        v.get("lash", "clearance_mm")
    } else {
        0.0
    };
    let spring_mass = v.get("valve_spring", "mass_g");
    let coordinates = vec![
        coord(
            "tappet",
            CoordinateKind::Translation,
            v.get("tappet", "mass_g"),
            1.0,
        ),
        // One third of the spring's mass moves with the valve (Rayleigh).
        coord(
            "valve",
            CoordinateKind::Translation,
            v.get("valve", "mass_g") + spring_mass / 3.0,
            1.0,
        ),
    ];
    let (tappet, valve) = (0, 1);
    let mut cam = element(
        "cam_contact",
        vec![term(tappet, -1.0)],
        ElementLaw::Contact(contact_law(v, "cam_contact")),
        Role::CamContact,
    );
    cam.lift_coefficient = 1.0;
    cam.gap = lash;
    cam.hertz = Some(HertzGeometry {
        width: v.get("cam", "width_mm"),
        contact_modulus: contact_modulus(v),
        roller_radius: 0.0,
    });
    let elements = vec![
        cam,
        element(
            "stem_contact",
            vec![term(tappet, 1.0), term(valve, -1.0)],
            ElementLaw::Contact(contact_law(v, "stem_contact")),
            Role::Contact,
        ),
        element(
            "valve_spring",
            vec![term(valve, 1.0)],
            spring(
                v.get("valve_spring", "preload_n"),
                v.get("valve_spring", "rate_n_per_mm"),
                v.get("valve_spring", "damping_n_s_per_m"),
            ),
            Role::ValveSpring,
        ),
        element(
            "seat",
            vec![term(valve, -1.0)],
            ElementLaw::Contact(contact_law(v, "seat")),
            Role::Seat,
        ),
        element(
            "tappet_hold",
            vec![term(tappet, -1.0)],
            spring(v.get("tappet", "hold_force_n"), 0.0, 0.0),
            Role::Structure,
        ),
    ];
    Network {
        topology: "direct_acting".into(),
        coordinates,
        elements,
        valve,
        valve_lash: lash,
        follower: FollowerGeometry::Flat,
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
pub fn rocker_roller(v: &Values) -> Network {
    let lash = if v.has("lash") {
        v.get("lash", "clearance_mm")
    } else {
        0.0
    };
    let l1 = v.get("rocker", "follower_arm_mm");
    let l2 = v.get("rocker", "valve_arm_mm");
    let ratio = l2 / l1;
    let m_cam = v.get("camshaft", "mass_g");
    let m_roller = v.get("roller", "mass_g");
    let spring_mass = v.get("valve_spring", "mass_g");
    let coordinates = vec![
        coord("camshaft_x", CoordinateKind::Translation, m_cam, 0.0),
        coord("camshaft_y", CoordinateKind::Translation, m_cam, 0.0),
        coord("roller_x", CoordinateKind::Translation, m_roller, 0.0),
        coord("roller_y", CoordinateKind::Translation, m_roller, 1.0),
        coord(
            "follower_lower",
            CoordinateKind::Translation,
            v.get("follower", "lower_mass_g"),
            1.0,
        ),
        coord(
            "follower_upper",
            CoordinateKind::Translation,
            v.get("follower", "upper_mass_g"),
            1.0,
        ),
        coord(
            "rocker",
            CoordinateKind::Rotation,
            v.get("rocker", "inertia_kg_mm2"),
            1.0 / l1,
        ),
        coord(
            "valve",
            CoordinateKind::Translation,
            v.get("valve", "mass_g") + spring_mass / 3.0,
            ratio,
        ),
    ];
    let (cx, cy, rx, ry, fl, fu, rocker, valve) = (0, 1, 2, 3, 4, 5, 6, 7);
    let cos = |c: usize, k: f64| Term {
        coordinate: c,
        coefficient: k,
        projection: Projection::CosPressureAngle,
    };
    let sin = |c: usize, k: f64| Term {
        coordinate: c,
        coefficient: k,
        projection: Projection::SinPressureAngle,
    };
    let bearing_c = v.get("camshaft", "bearing_damping_n_s_per_m");
    let roller_c = v.get("roller", "bearing_damping_n_s_per_m");
    let k_roller = v.get("roller", "bearing_n_per_mm");
    let mut cam = element(
        "cam_contact",
        vec![cos(ry, -1.0), cos(cy, 1.0), sin(rx, -1.0), sin(cx, 1.0)],
        ElementLaw::Contact(contact_law(v, "cam_contact")),
        Role::CamContact,
    );
    cam.lift_coefficient = 1.0;
    cam.lift_projection = Projection::CosPressureAngle;
    let roller_radius = v.get("roller", "radius_mm");
    cam.hertz = Some(HertzGeometry {
        width: v.get("cam", "width_mm"),
        contact_modulus: contact_modulus(v),
        roller_radius,
    });
    let mut rocker_valve = element(
        "rocker_valve",
        vec![term(rocker, l2), term(valve, -1.0)],
        ElementLaw::Contact(contact_law(v, "rocker_valve")),
        Role::Contact,
    );
    rocker_valve.gap = lash;
    let mut elements = vec![
        element(
            "camshaft_bearing_x",
            vec![term(cx, 1.0)],
            spring(
                0.0,
                v.get("camshaft", "horizontal_bearing_n_per_mm"),
                bearing_c,
            ),
            Role::Structure,
        ),
        element(
            "camshaft_bearing_y",
            vec![term(cy, 1.0)],
            spring(
                0.0,
                v.get("camshaft", "vertical_bearing_n_per_mm"),
                bearing_c,
            ),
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
                v.get("follower", "link_n_per_mm"),
                v.get("follower", "link_damping_n_s_per_m"),
            ),
            Role::Structure,
        ),
        element(
            "follower_rocker",
            vec![term(fu, 1.0), term(rocker, -l1)],
            ElementLaw::Contact(contact_law(v, "follower_rocker")),
            Role::Contact,
        ),
        rocker_valve,
        element(
            "valve_spring",
            vec![term(valve, 1.0)],
            spring(
                v.get("valve_spring", "preload_n"),
                v.get("valve_spring", "rate_n_per_mm"),
                v.get("valve_spring", "damping_n_s_per_m"),
            ),
            Role::ValveSpring,
        ),
    ];
    if v.has("seat") {
        elements.push(element(
            "seat",
            vec![term(valve, -1.0)],
            ElementLaw::Contact(contact_law(v, "seat")),
            Role::Seat,
        ));
    }
    Network {
        topology: "rocker_roller".into(),
        coordinates,
        elements,
        valve,
        valve_lash: lash,
        follower: FollowerGeometry::Roller {
            radius: roller_radius,
        },
    }
}
