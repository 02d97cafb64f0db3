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
    HertzGeometry, HydraulicLaw, Network, Projection, Role, SpringLaw, Term,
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

/// The `[lash]` section's valve clearance, m (0 without the section).
fn valve_clearance(v: &Values) -> f64 {
    if v.has("lash") {
        v.get("lash", "clearance_mm")
    } else {
        0.0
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
        "pushrod" => pushrod(v),
        "desmodromic" => desmodromic(v),
        "finger_follower" => finger_follower(v),
        other => return Err(format!("unknown topology `{other}`")),
    };
    if v.has("gas") {
        add_gas_force(&mut net, v);
    }
    // Seed 001: tappet and valve rotation, appended after every other element.
    if v.has("rotation") {
        super::friction::add_rotation(&mut net, v)?;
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

/// The hydraulic law of a lash adjuster section (`[lash_adjuster]` keys, SI values; see
/// [`crate::study::schema::lash_adjuster_section`]): seed 004, eqs 14–16.
pub fn hydraulic_lash_adjuster_law(v: &Values, section: &str) -> HydraulicLaw {
    let d = v.get(section, "plunger_diameter_mm");
    let c = v.get(section, "radial_clearance_um");
    HydraulicLaw {
        area: std::f64::consts::PI * d * d / 4.0,
        volume: v.get(section, "chamber_volume_mm3"),
        bulk_modulus: v.get(section, "bulk_modulus_mpa"),
        supply_pressure: v.get(section, "supply_pressure_bar"),
        spring_preload: v.get(section, "spring_preload_n"),
        // seed 004, eq 15: Q = C_d·S·sqrt(2Δp/ρ) = [C_d·S·sqrt(2/ρ)]·sqrt(Δp).
        check_valve_coefficient: v.get(section, "discharge_coefficient")
            * v.get(section, "check_valve_area_mm2")
            * (2.0 / v.get(section, "oil_density_kg_m3")).sqrt(),
        laminar_pressure: v.get(section, "laminar_below_bar"),
        // seed 004, eq 16: Q = π·d·c³·Δp/(12·μ·L).
        leakage_conductance: std::f64::consts::PI * d * c * c * c
            / (12.0 * v.get(section, "viscosity_mpa_s") * v.get(section, "leakage_length_mm")),
    }
}

/// A hydraulic lash adjuster element named `lash_adjuster` from the keys of `section`
/// (normally `lash_adjuster`), acting on the deflection `Σ terms` (plunger compression,
/// positive when the chamber is squeezed: e.g. `+1·tappet − 1·plunger` for a plunger
/// below its housing in the valve-opening direction). Role `Structure`: it always
/// pushes (at least the plunger spring's preload), so it has no contact loss of its own.
/// For any topology that carries an HLA (the caller adds the plunger coordinate, mass
/// `plunger_mass_g`, and the contact the plunger pushes on).
pub fn hydraulic_lash_adjuster(v: &Values, section: &str, terms: Vec<Term>) -> Element {
    element(
        "lash_adjuster",
        terms,
        ElementLaw::Hydraulic(hydraulic_lash_adjuster_law(v, section)),
        Role::Structure,
    )
}

/// Cam → flat-faced bucket tappet (valve clearance between cam and tappet) → valve stem →
/// valve, held by the valve spring on the seat. With a `[lash_adjuster]` section the
/// tappet is hydraulic (seed 001, fig. 1a): a plunger coordinate sits between the bucket
/// and the stem, the HLA between bucket and plunger, `stem_contact` between plunger and
/// stem. A light hold force keeps the tappet on
/// the stem between events (without it the tappet drifts across the clearance after
/// seating: DESIGN §1, lessons).
pub fn direct_acting(v: &Values) -> Network {
    let lash = valve_clearance(v);
    let mut coordinates = vec![
        coord(
            "tappet",
            CoordinateKind::Translation,
            v.get("tappet", "mass_g"),
            1.0,
        ),
        coord(
            "valve",
            CoordinateKind::Translation,
            v.get("valve", "mass_g") + valve_spring_mass_on_valve(v),
            1.0,
        ),
    ];
    let (tappet, valve) = (0, 1);
    // The hydraulic tappet's plunger, index 2 when present.
    let plunger = v.has("lash_adjuster").then(|| {
        coordinates.push(coord(
            "plunger",
            CoordinateKind::Translation,
            v.get("lash_adjuster", "plunger_mass_g"),
            1.0,
        ));
        coordinates.len() - 1
    });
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
    let bearing = camshaft_bearing(v, &mut coordinates);
    if let Some((cy, _)) = &bearing {
        cam.terms.push(term(*cy, 1.0));
    }
    let stem_side = plunger.unwrap_or(tappet);
    let mut elements = vec![
        cam,
        element(
            "stem_contact",
            vec![term(stem_side, 1.0), term(valve, -1.0)],
            ElementLaw::Contact(contact_law(v, "stem_contact")),
            Role::Contact,
        ),
    ];
    if let Some(p) = plunger {
        elements.push(hydraulic_lash_adjuster(
            v,
            "lash_adjuster",
            vec![term(tappet, 1.0), term(p, -1.0)],
        ));
    }
    elements.extend(valve_spring(v, valve, &mut coordinates));
    elements.extend([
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
    ]);
    elements.extend(bearing.map(|(_, e)| e));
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
    let lash = valve_clearance(v);
    let l1 = v.get("rocker", "follower_arm_mm");
    let l2 = v.get("rocker", "valve_arm_mm");
    let ratio = l2 / l1;
    let m_cam = v.get("camshaft", "mass_g");
    let m_roller = v.get("roller", "mass_g");
    let mut coordinates = vec![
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
            v.get("valve", "mass_g") + valve_spring_mass_on_valve(v),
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
    ];
    elements.extend(valve_spring(v, valve, &mut coordinates));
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

/// Valve spring rate, N/m: `rate_n_per_mm` when given, else from the wire geometry
/// (seed 003, eq 14, in its usual form `k = G d⁴/(8 D³ n)`).
fn valve_spring_rate(v: &Values) -> f64 {
    let rate = v.get("valve_spring", "rate_n_per_mm");
    if rate > 0.0 {
        return rate;
    }
    super::spring::WireGeometry::from_values(v).map_or(f64::NAN, |g| g.rate())
}

fn coil_masses(v: &Values) -> usize {
    let n = v.get("valve_spring", "coil_masses");
    if n.is_finite() && n > 0.0 {
        n.round() as usize
    } else {
        0
    }
}

/// The share of the spring's mass that moves with the valve coordinate: one third for a
/// lumped spring (Rayleigh), half a segment's mass, `m_s/(2(N+1))`, for a chain of N coil
/// masses (the rest sits on the coil masses and on the head).
fn valve_spring_mass_on_valve(v: &Values) -> f64 {
    let m = v.get("valve_spring", "mass_g");
    match coil_masses(v) {
        0 => m / 3.0,
        n => m / (2.0 * (n as f64 + 1.0)),
    }
}

/// The valve spring between the cylinder head and `valve`, appending its coil masses to
/// `coordinates`.
///
/// - `coil_masses = 0`: one spring `F = F0 + k·δ + c·δ̇`, δ the valve lift (role
///   `ValveSpring`).
/// - `coil_masses = N > 0` (seed 004, eq 13: the spring split into discrete coil
///   elements in series): the spring is cut into N+1 equal segments, each of rate
///   (N+1)·k, damping (N+1)·c and the full preload F0 (in series they give back k, c and
///   F0); each segment's mass `m_s/(N+1)` is split between its two end nodes, so the N
///   coil masses carry `m_s/(N+1)` each and the valve half a segment. Coil `j` moves
///   rigidly by `j/(N+1)` of the valve lift. This lumping converges on the fixed–fixed
///   surge frequency `½·sqrt(k/m_s)` as `sinc(π/(2(N+1)))`, from below. The valve-end
///   segment has the `ValveSpring` role (the force on the retainer).
/// - with `coil_gap_mm = g > 0` as well: each segment gets a one-sided coil-clash
///   contact in parallel that closes once the segment is compressed by `g/(N+1)` beyond
///   its installed length (uniform pitch), with a stiffness of 10× the segment rate —
///   coil on coil is far stiffer than the spring, but a stiffer law would set the
///   integration step for an event the design must avoid anyway.
fn valve_spring(v: &Values, valve: usize, coordinates: &mut Vec<Coordinate>) -> Vec<Element> {
    let preload = v.get("valve_spring", "preload_n");
    let rate = valve_spring_rate(v);
    let damping = v.get("valve_spring", "damping_n_s_per_m");
    let n = coil_masses(v);
    if n == 0 {
        return vec![element(
            "valve_spring",
            vec![term(valve, 1.0)],
            spring(preload, rate, damping),
            Role::ValveSpring,
        )];
    }
    let segments = n as f64 + 1.0;
    let coil_mass = v.get("valve_spring", "mass_g") / segments;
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
    let gap = v.get("valve_spring", "coil_gap_mm");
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
            let mut clash = element(
                &format!("coil_gap_{i}"),
                segment_terms(i),
                ElementLaw::Contact(ContactLaw {
                    linear: 10.0 * rate * segments,
                    quadratic: 0.0,
                    hertz: 0.0,
                    hertz_exponent: 1.5,
                    penetration_damping: 0.0,
                    separation_damping: 0.0,
                    damping_depth: 1e-6,
                }),
                Role::CoilClash,
            );
            clash.gap = gap / segments;
            out.push(clash);
        }
    }
    out
}

/// The optional camshaft bearing along the line of lift (`[camshaft]`): appends the
/// camshaft coordinate (no rigid motion) and returns its index with the bearing element.
/// A cam contact adds the term `+1·y_c` (the lobe displaced towards its follower
/// compresses the contact); its reaction pushes the shaft back onto the bearing.
fn camshaft_bearing(v: &Values, coordinates: &mut Vec<Coordinate>) -> Option<(usize, Element)> {
    if !v.has("camshaft") {
        return None;
    }
    let cy = coordinates.len();
    coordinates.push(coord(
        "camshaft",
        CoordinateKind::Translation,
        v.get("camshaft", "mass_g"),
        0.0,
    ));
    Some((
        cy,
        element(
            "camshaft_bearing",
            vec![term(cy, 1.0)],
            spring(
                0.0,
                v.get("camshaft", "vertical_bearing_n_per_mm"),
                v.get("camshaft", "bearing_damping_n_s_per_m"),
            ),
            Role::Structure,
        ),
    ))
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
pub fn pushrod(v: &Values) -> Network {
    let lash = valve_clearance(v);
    let l1 = v.get("rocker", "follower_arm_mm");
    let l2 = v.get("rocker", "valve_arm_mm");
    let half_rod = 0.5 * v.get("pushrod", "mass_g");
    let t = CoordinateKind::Translation;
    let mut coordinates = vec![
        coord("lifter", t, v.get("lifter", "mass_g"), 1.0),
        coord("pushrod_lower", t, half_rod, 1.0),
        coord("pushrod_upper", t, half_rod, 1.0),
        coord(
            "rocker",
            CoordinateKind::Rotation,
            v.get("rocker", "inertia_kg_mm2"),
            1.0 / l1,
        ),
        coord(
            "valve",
            t,
            v.get("valve", "mass_g") + valve_spring_mass_on_valve(v),
            l2 / l1,
        ),
    ];
    let (lifter, lower, upper, rocker, valve) = (0, 1, 2, 3, 4);
    let roller_radius = v.get("lifter", "roller_radius_mm");
    let mut cam = element(
        "cam_contact",
        vec![term(lifter, -1.0)],
        ElementLaw::Contact(contact_law(v, "cam_contact")),
        Role::CamContact,
    );
    cam.lift_coefficient = 1.0;
    cam.hertz = Some(HertzGeometry {
        width: v.get("cam", "width_mm"),
        contact_modulus: contact_modulus(v),
        roller_radius: roller_radius.max(0.0),
    });
    let bearing = camshaft_bearing(v, &mut coordinates);
    if let Some((cy, _)) = &bearing {
        cam.terms.push(term(*cy, 1.0));
    }
    let mut rocker_valve = element(
        "rocker_valve",
        vec![term(rocker, l2), term(valve, -1.0)],
        ElementLaw::Contact(contact_law(v, "rocker_valve")),
        Role::Contact,
    );
    rocker_valve.gap = lash;
    let mut elements = vec![
        cam,
        element(
            "lifter_pushrod",
            vec![term(lifter, 1.0), term(lower, -1.0)],
            ElementLaw::Contact(contact_law(v, "lifter_pushrod")),
            Role::Contact,
        ),
        element(
            "pushrod",
            vec![term(lower, 1.0), term(upper, -1.0)],
            spring(
                0.0,
                v.get("pushrod", "stiffness_n_per_mm"),
                v.get("pushrod", "damping_n_s_per_m"),
            ),
            Role::Structure,
        ),
        element(
            "pushrod_rocker",
            vec![term(upper, 1.0), term(rocker, -l1)],
            ElementLaw::Contact(contact_law(v, "pushrod_rocker")),
            Role::Contact,
        ),
        rocker_valve,
    ];
    elements.extend(valve_spring(v, valve, &mut coordinates));
    elements.push(element(
        "seat",
        vec![term(valve, -1.0)],
        ElementLaw::Contact(contact_law(v, "seat")),
        Role::Seat,
    ));
    // Generalised force −L1·F on θ: a torque turning the rocker's pushrod end onto the rod.
    elements.push(element(
        "rocker_hold",
        vec![term(rocker, l1)],
        spring(v.get("rocker", "hold_force_n"), 0.0, 0.0),
        Role::Structure,
    ));
    elements.extend(bearing.map(|(_, e)| e));
    Network {
        topology: "pushrod".into(),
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
pub fn desmodromic(v: &Values) -> Network {
    let l1o = v.get("opening_rocker", "cam_arm_mm");
    let l2o = v.get("opening_rocker", "valve_arm_mm");
    let l1c = v.get("closing_rocker", "cam_arm_mm");
    let l2c = v.get("closing_rocker", "valve_arm_mm");
    let ratio = l2o / l1o;
    let backlash = if v.has("backlash") {
        v.get("backlash", "clearance_mm")
    } else {
        0.0
    };
    let t = CoordinateKind::Translation;
    let r = CoordinateKind::Rotation;
    let mut coordinates = vec![
        coord(
            "opening_rocker",
            r,
            v.get("opening_rocker", "inertia_kg_mm2"),
            1.0 / l1o,
        ),
        coord("opening_hub", t, v.get("opening_rocker", "mass_g"), 0.0),
        coord(
            "closing_rocker",
            r,
            v.get("closing_rocker", "inertia_kg_mm2"),
            ratio / l2c,
        ),
        coord("closing_hub", t, v.get("closing_rocker", "mass_g"), 0.0),
        coord("valve", t, v.get("valve", "mass_g"), ratio),
    ];
    let (theta_o, hub_o, theta_c, hub_c, valve) = (0, 1, 2, 3, 4);
    let contact = |name: &str, terms: Vec<Term>| {
        element(
            name,
            terms,
            ElementLaw::Contact(contact_law(v, name)),
            Role::DriveContact,
        )
    };
    let mut opening_cam = contact(
        "opening_cam_contact",
        vec![term(theta_o, -l1o), term(hub_o, -1.0)],
    );
    opening_cam.lift_coefficient = 1.0;
    let pad = v.get("opening_rocker", "follower_radius_mm");
    opening_cam.hertz = Some(HertzGeometry {
        width: v.get("cam", "width_mm"),
        contact_modulus: contact_modulus(v),
        roller_radius: pad,
    });
    let mut closing_cam = contact(
        "closing_cam_contact",
        vec![term(theta_c, l1c), term(hub_c, -1.0)],
    );
    closing_cam.lift_coefficient = -l1c * ratio / l2c;
    closing_cam.gap = backlash;
    let bearing = camshaft_bearing(v, &mut coordinates);
    if let Some((cy, _)) = &bearing {
        opening_cam.terms.push(term(*cy, 1.0));
        closing_cam.terms.push(term(*cy, -1.0));
    }
    let hub = |name: &str, section: &str, c: usize| {
        element(
            name,
            vec![term(c, 1.0)],
            spring(
                0.0,
                v.get(section, "hub_n_per_mm"),
                v.get(section, "hub_damping_n_s_per_m"),
            ),
            Role::Structure,
        )
    };
    let mut elements = vec![
        opening_cam,
        contact(
            "opening_adjuster",
            vec![term(theta_o, l2o), term(hub_o, -1.0), term(valve, -1.0)],
        ),
        contact(
            "closing_adjuster",
            vec![term(valve, 1.0), term(theta_c, -l2c), term(hub_c, -1.0)],
        ),
        closing_cam,
        hub("opening_hub", "opening_rocker", hub_o),
        hub("closing_hub", "closing_rocker", hub_c),
        element(
            "valve_hold",
            vec![term(valve, 1.0)],
            spring(v.get("valve", "hold_force_n"), 0.0, 0.0),
            Role::Structure,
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
    elements.extend(bearing.map(|(_, e)| e));
    Network {
        topology: "desmodromic".into(),
        coordinates,
        elements,
        valve,
        valve_lash: 0.0,
        follower: FollowerGeometry::Roller { radius: pad },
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
/// - cam–roller, along the line of action at pressure angle α (as in [`rocker_roller`],
///   seed 000 eq 10): `δ = (h (+ y_c) − p − a θ)·cos α`; the side component `sin α` would
///   load the finger along its length, which the pivot takes without a coordinate;
/// - finger–valve tip: `δ = p + b θ − y_v` (no clearance: a lash adjuster takes it up);
/// - pivot support: a stiff one-sided contact from the head on the plunger,
///   `δ = p + F0/k`, i.e. `F = F0 + k p` while positive: the plunger spring's preload F0
///   keeps the finger on cam and valve tip at zero lash, and the support never pulls.
///   This stands in for the hydraulic lash adjuster (seed 004, eqs 14–16), whose element
///   can replace it on the same coordinate.
///
/// Statics at a fixed lift: moments about the pivot give the valve-tip force
/// `F_v = F_c·a/b` for a cam force F_c (cos α = 1), and the pivot carries `F_c − F_v`.
pub fn finger_follower(v: &Values) -> Network {
    let a = v.get("finger", "cam_arm_mm");
    let b = v.get("finger", "valve_arm_mm");
    let t = CoordinateKind::Translation;
    // With `[lash_adjuster]` the pivot is the HLA plunger (seed 004's layout).
    let hla = v.has("lash_adjuster");
    let mut coordinates = vec![
        coord(
            "finger",
            CoordinateKind::Rotation,
            v.get("finger", "inertia_kg_mm2"),
            1.0 / a,
        ),
        coord(
            "pivot",
            t,
            if hla {
                v.get("lash_adjuster", "plunger_mass_g")
            } else {
                v.get("pivot", "mass_g")
            },
            0.0,
        ),
        coord(
            "valve",
            t,
            v.get("valve", "mass_g") + valve_spring_mass_on_valve(v),
            b / a,
        ),
    ];
    let (finger, pivot, valve) = (0, 1, 2);
    let cos = |c: usize, k: f64| Term {
        coordinate: c,
        coefficient: k,
        projection: Projection::CosPressureAngle,
    };
    let mut cam = element(
        "cam_contact",
        vec![cos(finger, -a), cos(pivot, -1.0)],
        ElementLaw::Contact(contact_law(v, "cam_contact")),
        Role::CamContact,
    );
    cam.lift_coefficient = 1.0;
    cam.lift_projection = Projection::CosPressureAngle;
    let roller_radius = v.get("finger", "roller_radius_mm");
    cam.hertz = Some(HertzGeometry {
        width: v.get("cam", "width_mm"),
        contact_modulus: contact_modulus(v),
        roller_radius,
    });
    let bearing = camshaft_bearing(v, &mut coordinates);
    if let Some((cy, _)) = &bearing {
        cam.terms.push(cos(*cy, 1.0));
    }
    let support = if hla {
        // Plunger compression = the pivot's travel in the valve-opening direction.
        hydraulic_lash_adjuster(v, "lash_adjuster", vec![term(pivot, 1.0)])
    } else {
        mechanical_pivot(v, pivot)
    };
    let mut elements = vec![
        cam,
        element(
            "finger_valve",
            vec![term(finger, b), term(pivot, 1.0), term(valve, -1.0)],
            ElementLaw::Contact(contact_law(v, "finger_valve")),
            Role::Contact,
        ),
        support,
    ];
    elements.extend(valve_spring(v, valve, &mut coordinates));
    elements.push(element(
        "seat",
        vec![term(valve, -1.0)],
        ElementLaw::Contact(contact_law(v, "seat")),
        Role::Seat,
    ));
    elements.extend(bearing.map(|(_, e)| e));
    Network {
        topology: "finger_follower".into(),
        coordinates,
        elements,
        valve,
        valve_lash: 0.0,
        follower: FollowerGeometry::Roller {
            radius: roller_radius,
        },
    }
}

/// The `[pivot]` section's mechanical support of the finger: a stiff one-sided contact on
/// the pivot coordinate with the plunger spring's preload.
fn mechanical_pivot(v: &Values, pivot: usize) -> Element {
    let k_pivot = v.get("pivot", "stiffness_n_per_mm");
    let damping = v.get("pivot", "damping_n_s_per_m");
    let mut support = element(
        "pivot",
        vec![term(pivot, 1.0)],
        ElementLaw::Contact(ContactLaw {
            linear: k_pivot,
            quadratic: 0.0,
            hertz: 0.0,
            hertz_exponent: 1.5,
            penetration_damping: damping,
            separation_damping: damping,
            damping_depth: v.get("pivot", "damping_depth_um"),
        }),
        Role::Contact,
    );
    // A negative gap: the support is already compressed by F0/k with the plunger at p = 0.
    support.gap = -v.get("pivot", "preload_n") / k_pivot;
    support
}

/// How many coordinates `topology` has besides the valve spring's coil masses (for the
/// coordinate-limit check of `coil_masses`); 0 for an unknown topology.
pub fn coordinates_without_coils(topology: &str, v: &Values) -> usize {
    let mut v = v.clone();
    v.map.insert("valve_spring.coil_masses".into(), 0.0);
    build(topology, &v).map_or(0, |n| n.coordinates.len())
}
