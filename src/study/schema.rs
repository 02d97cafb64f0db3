//! The keys a study file may hold, with units, defaults and meaning.
//!
//! Contract: one table per section lists every numeric key the section accepts: its unit
//! (in the key's name, as engineers write it), the factor to SI, the rule its values must
//! obey, its default, and whether it may carry a tolerance. The parser, the validator and
//! the key reference in `studies/README.md` (`valvetol keys`) all read these tables, so
//! they cannot disagree.

/// What a numeric value must satisfy.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Rule {
    /// Strictly positive (masses, stiffnesses, radii).
    Positive,
    /// Zero or positive (damping, clearance, preload).
    NonNegative,
    /// Within `[lo, hi]`.
    Range(f64, f64),
}

impl Rule {
    /// True when `x` obeys the rule.
    pub fn admits(&self, x: f64) -> bool {
        x.is_finite()
            && match *self {
                Rule::Positive => x > 0.0,
                Rule::NonNegative => x >= 0.0,
                Rule::Range(lo, hi) => (lo..=hi).contains(&x),
            }
    }

    /// What the rule expects, in words.
    pub fn expectation(&self) -> String {
        match *self {
            Rule::Positive => "a value > 0".into(),
            Rule::NonNegative => "a value ≥ 0".into(),
            Rule::Range(lo, hi) => format!("a value in [{lo}, {hi}]"),
        }
    }
}

/// One numeric key.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ParamSpec {
    /// Key as written in the file.
    pub key: &'static str,
    /// Unit as written (for messages and docs).
    pub unit: &'static str,
    /// Factor from the file's unit to SI.
    pub to_si: f64,
    /// Constraint on every value the parameter can take.
    pub rule: Rule,
    /// Default when absent; `None` = required.
    pub default: Option<f64>,
    /// Whether a distribution is allowed (false: geometry fixed by the drawing).
    pub tolerable: bool,
    /// Meaning, for the key reference.
    pub doc: &'static str,
}

/// One section of numeric keys.
#[derive(Debug, Clone, PartialEq)]
pub struct SectionSpec {
    /// Section name, `[name]`.
    pub name: &'static str,
    /// What the section describes.
    pub doc: &'static str,
    /// Whether the section may be left out entirely (its element is then absent).
    pub optional: bool,
    /// Its keys.
    pub params: Vec<ParamSpec>,
}

const fn p(
    key: &'static str,
    unit: &'static str,
    to_si: f64,
    rule: Rule,
    default: Option<f64>,
    doc: &'static str,
) -> ParamSpec {
    ParamSpec {
        key,
        unit,
        to_si,
        rule,
        default,
        tolerable: true,
        doc,
    }
}

const fn fixed(
    key: &'static str,
    unit: &'static str,
    to_si: f64,
    rule: Rule,
    default: Option<f64>,
    doc: &'static str,
) -> ParamSpec {
    ParamSpec {
        key,
        unit,
        to_si,
        rule,
        default,
        tolerable: false,
        doc,
    }
}

/// Keys of a one-sided contact (`F = k1 δ + k2 δ² + kh δ^p + damping`, never pulling).
pub fn contact_params(default_stiffness: Option<f64>, default_damping: f64) -> Vec<ParamSpec> {
    vec![
        ParamSpec {
            default: default_stiffness,
            ..p(
                "stiffness_n_per_mm",
                "N/mm",
                1e3,
                Rule::NonNegative,
                None,
                "linear contact stiffness k1",
            )
        },
        p(
            "quadratic_n_per_mm2",
            "N/mm²",
            1e6,
            Rule::NonNegative,
            Some(0.0),
            "quadratic stiffness k2",
        ),
        p(
            "hertz_n_per_mm_pow",
            "N/mm^p",
            1.0, // N/mm^p → N/m^p needs the exponent: the builder multiplies by 1000^p
            Rule::NonNegative,
            Some(0.0),
            "Hertzian coefficient kh of kh·δ^p, with δ in mm",
        ),
        fixed(
            "hertz_exponent",
            "-",
            1.0,
            Rule::Range(1.0, 3.0),
            Some(1.5),
            "Hertzian exponent p (1.5 point contact, about 1.1 line contact)",
        ),
        ParamSpec {
            default: Some(default_damping),
            ..p(
                "damping_n_s_per_m",
                "N·s/m",
                1.0,
                Rule::NonNegative,
                None,
                "damping while the contact closes",
            )
        },
        p(
            "separation_damping_n_s_per_m",
            "N·s/m",
            1.0,
            Rule::NonNegative,
            Some(f64::NAN), // NaN = "same as damping_n_s_per_m", resolved by the builder
            "damping while the contact opens",
        ),
        fixed(
            "damping_depth_um",
            "µm",
            1e-6,
            Rule::NonNegative,
            Some(1.0),
            "penetration over which the damping fades in (continuous force at first touch)",
        ),
    ]
}

fn spring_params(rate: Option<f64>, preload: Option<f64>) -> Vec<ParamSpec> {
    let mut v = vec![
        ParamSpec {
            // 0 = not given: derived from the wire geometry (checked by the model).
            default: rate.or(Some(0.0)),
            ..p(
                "rate_n_per_mm",
                "N/mm",
                1e3,
                Rule::Positive,
                None,
                "spring rate; leave out to derive it from the wire geometry, k = G d⁴/(8 D³ n) (seed 003, eq 14)",
            )
        },
        ParamSpec {
            default: preload,
            ..p(
                "preload_n",
                "N",
                1.0,
                Rule::NonNegative,
                None,
                "installed force with the valve closed",
            )
        },
        p(
            "damping_n_s_per_m",
            "N·s/m",
            1.0,
            Rule::NonNegative,
            Some(0.0),
            "viscous damping of the spring",
        ),
        p(
            "mass_g",
            "g",
            1e-3,
            Rule::NonNegative,
            Some(0.0),
            "spring mass; one third of it moves with the valve",
        ),
    ];
    v.extend(spring_chain_params());
    v
}

/// Valve-spring keys for coil surge and clash and for the wire geometry (every topology
/// with a `[valve_spring]`); all default to today's single lumped spring.
fn spring_chain_params() -> Vec<ParamSpec> {
    vec![
        fixed(
            "coil_masses",
            "-",
            1.0,
            Rule::Range(0.0, 14.0),
            Some(0.0),
            "coil masses N of a spring that can surge (seed 004, eq 13): N masses joined by N+1 segments of rate (N+1)·k; 0 = one lumped spring",
        ),
        p(
            "coil_gap_mm",
            "mm",
            1e-3,
            Rule::NonNegative,
            Some(0.0),
            "travel from the installed length (valve closed) to solid, shared evenly by the N+1 segments; with coil_masses > 0 adjacent coils clash when it is used up; 0 = no clash contacts",
        ),
        fixed(
            "wire_diameter_mm",
            "mm",
            1e-3,
            Rule::NonNegative,
            Some(0.0),
            "wire diameter d (0 = not given)",
        ),
        fixed(
            "mean_diameter_mm",
            "mm",
            1e-3,
            Rule::NonNegative,
            Some(0.0),
            "mean coil diameter D (0 = not given)",
        ),
        fixed(
            "active_coils",
            "-",
            1.0,
            Rule::NonNegative,
            Some(0.0),
            "active coils n (0 = not given)",
        ),
        fixed(
            "shear_modulus_gpa",
            "GPa",
            1e9,
            Rule::Positive,
            Some(79.3),
            "shear modulus G of the wire (79.3 GPa: spring steel)",
        ),
    ]
}

/// The optional 1-D camshaft bearing of `direct_acting`, `pushrod`, `desmodromic` and
/// `finger_follower`: the cam lobe as a mass on a bearing spring-damper along the line of
/// lift (seed 002, table 1; seed 000: M_c, K_vs). Absent = a rigid camshaft.
fn camshaft_line_of_lift() -> SectionSpec {
    SectionSpec {
        name: "camshaft",
        doc: "camshaft at the lobe on its bearing, along the line of lift (seed 002 table 1: 2e8 N/m, 400 N·s/m); leave out for a rigid camshaft",
        optional: true,
        params: vec![
            p("mass_g", "g", 1e-3, Rule::Positive, None, "camshaft mass at the lobe"),
            p("vertical_bearing_n_per_mm", "N/mm", 1e3, Rule::Positive, None, "bearing stiffness along the line of lift"),
            p("bearing_damping_n_s_per_m", "N·s/m", 1.0, Rule::NonNegative, Some(0.0), "bearing damping"),
        ],
    }
}

/// Keys of a rocker of a desmodromic train, which sits on a compliant hub (seed 002,
/// table 5: the hub as a bushing).
fn desmodromic_rocker(name: &'static str, doc: &'static str) -> SectionSpec {
    SectionSpec {
        name,
        doc,
        optional: false,
        params: vec![
            p("inertia_kg_mm2", "kg·mm²", 1e-6, Rule::Positive, None, "polar moment of inertia about the hub"),
            p("mass_g", "g", 1e-3, Rule::Positive, None, "rocker mass moving with its hub's compliance"),
            p("cam_arm_mm", "mm", 1e-3, Rule::Positive, None, "arm from the hub to the cam contact"),
            p("valve_arm_mm", "mm", 1e-3, Rule::Positive, None, "arm from the hub to the valve adjuster"),
            fixed("follower_radius_mm", "mm", 1e-3, Rule::Positive, None, "radius of the rocker's pad on the cam (seed 002 table 3: 20 mm opening, 27.5 mm closing)"),
            p("hub_n_per_mm", "N/mm", 1e3, Rule::Positive, None, "hub bushing stiffness along the line of the loads"),
            p("hub_damping_n_s_per_m", "N·s/m", 1.0, Rule::NonNegative, Some(0.0), "hub bushing damping"),
        ],
    }
}

fn mass_section(name: &'static str, doc: &'static str) -> SectionSpec {
    SectionSpec {
        name,
        doc,
        optional: false,
        params: vec![p("mass_g", "g", 1e-3, Rule::Positive, None, "moving mass")],
    }
}

/// The valve seat, a stiff one-sided contact with seed 001's defaults.
fn seat_section() -> SectionSpec {
    SectionSpec {
        name: "seat",
        doc: "valve seat: stiff one-sided contact (seed 001, table 2: 1e8 N/m, 520 N·s/m)",
        optional: false,
        params: contact_params(Some(1.0e5), 520.0),
    }
}

/// The valve spring of the newer topologies, lumped or as a chain of coil masses.
fn valve_spring_section() -> SectionSpec {
    SectionSpec {
        name: "valve_spring",
        doc: "valve spring, lumped or as a chain of coil masses",
        optional: false,
        params: spring_params(None, None),
    }
}

/// The `[cam]` section's numeric keys (law, table_file and profile_error_order are read apart).
pub fn cam_section() -> SectionSpec {
    SectionSpec {
        name: "cam",
        doc: "cam lobe geometry, material and its manufacturing errors",
        optional: false,
        params: vec![
            fixed("base_radius_mm", "mm", 1e-3, Rule::Positive, None, "base-circle radius"),
            fixed("lift_mm", "mm", 1e-3, Rule::Positive, None, "total lift at the follower, ramps included"),
            fixed("open_deg", "deg", 1.0, Rule::Range(0.0, 360.0), Some(90.0), "cam angle where the event starts"),
            fixed("rise_deg", "deg", 1.0, Rule::Range(0.0, 360.0), None, "duration of the main rise"),
            fixed("dwell_top_deg", "deg", 1.0, Rule::Range(0.0, 360.0), Some(0.0), "dwell at full lift"),
            fixed("return_deg", "deg", 1.0, Rule::Range(0.0, 360.0), None, "duration of the main return"),
            fixed("opening_ramp_mm", "mm", 1e-3, Rule::NonNegative, Some(0.0), "height of the opening ramp"),
            fixed("opening_ramp_deg", "deg", 1.0, Rule::NonNegative, Some(0.0), "duration of the opening ramp"),
            fixed("closing_ramp_mm", "mm", 1e-3, Rule::NonNegative, Some(0.0), "height of the closing ramp"),
            fixed("closing_ramp_deg", "deg", 1.0, Rule::NonNegative, Some(0.0), "duration of the closing ramp"),
            fixed("width_mm", "mm", 1e-3, Rule::Positive, None, "lobe width W of the line contact (Hertz stress)"),
            fixed("youngs_modulus_gpa", "GPa", 1e9, Rule::Positive, Some(205.0), "cam material Young's modulus"),
            fixed("poisson_ratio", "-", 1.0, Rule::Range(0.0, 0.5), Some(0.3), "cam material Poisson ratio"),
            fixed(
                "follower_youngs_modulus_gpa",
                "GPa",
                1e9,
                Rule::Positive,
                Some(205.0),
                "follower material Young's modulus",
            ),
            fixed("follower_poisson_ratio", "-", 1.0, Rule::Range(0.0, 0.5), Some(0.3), "follower Poisson ratio"),
            p(
                "eccentricity_um",
                "µm",
                1e-6,
                Rule::NonNegative,
                Some(0.0),
                "camshaft eccentricity (runout) magnitude e; its phase is drawn uniformly per variant (seed 000, eqs 9–10)",
            ),
            p(
                "profile_tolerance_um",
                "µm",
                1e-6,
                Rule::NonNegative,
                Some(0.0),
                "profile tolerance t_p: error (t_p/3)·sin(nθ + φ), φ drawn uniformly per variant (seed 000, eq 11)",
            ),
        ],
    }
}

/// The optional `[gas]` section's numeric keys (any topology): gas force on the valve
/// head from a cylinder-pressure table (`pressure_table`, or `crank_deg` and
/// `pressure_bar`, are read apart). Conventions in [`crate::model::gas`].
pub fn gas_section() -> SectionSpec {
    SectionSpec {
        name: "gas",
        doc: "gas force (p_cyl − p_port)·π d²/4 on the valve head, closing it; cylinder pressure from a table over crank angle",
        optional: true,
        params: vec![
            p(
                "valve_head_diameter_mm",
                "mm",
                1e-3,
                Rule::Positive,
                None,
                "diameter d the pressure difference acts on (the valve head)",
            ),
            fixed(
                "port_pressure_bar",
                "bar",
                1e5,
                Rule::NonNegative,
                Some(1.0),
                "absolute pressure behind the head (intake or exhaust port)",
            ),
            fixed(
                "peak_lift_crank_deg",
                "deg",
                1.0,
                Rule::Range(0.0, 720.0),
                None,
                "crank angle (after firing TDC, 0–720) at which the cam is at its peak lift (middle of a top dwell); the camshaft turns at half crank speed",
            ),
        ],
    }
}

/// The optional `[lash_adjuster]` section's numeric keys: a hydraulic lash adjuster
/// (HLA) with a chamber pressure of its own (seed 004, eqs 14–16; law in
/// [`crate::model::network::HydraulicLaw`], built by
/// [`crate::model::topology::hydraulic_lash_adjuster`]). Seed 004 prints the equations
/// but no values; the defaults are a typical passenger-car HLA (assumed). The keys that
/// set the pressure equation's fastest rate (volume, bulk modulus, check valve, laminar
/// transition) are fixed, so the nominal network's rate sets every variant's step (the
/// leakage, which may scatter, is 6e-5 of that rate).
pub fn lash_adjuster_section() -> SectionSpec {
    SectionSpec {
        name: "lash_adjuster",
        doc: "hydraulic lash adjuster: plunger on an oil chamber refilled by a check valve, drained by leakage (seed 004, eqs 14–16); takes up the valve clearance",
        optional: true,
        params: vec![
            p("plunger_mass_g", "g", 1e-3, Rule::Positive, Some(10.0), "plunger mass (a coordinate of its own between the tappet and the valve stem)"),
            p("plunger_diameter_mm", "mm", 1e-3, Rule::Positive, Some(11.0), "plunger diameter d: area A = π d²/4, leakage perimeter π d"),
            fixed("chamber_volume_mm3", "mm³", 1e-9, Rule::Positive, Some(400.0), "high-pressure chamber volume V0 at zero compression"),
            fixed("bulk_modulus_mpa", "MPa", 1e6, Rule::Positive, Some(1000.0), "effective bulk modulus β of the oil, entrained air included (hydraulic stiffness β·A²/V0)"),
            p("supply_pressure_bar", "bar", 1e5, Rule::NonNegative, Some(3.0), "gallery pressure p_s behind the check valve, gauge"),
            p("spring_preload_n", "N", 1.0, Rule::NonNegative, Some(10.0), "plunger spring preload F_s (the force never falls below it)"),
            fixed("check_valve_area_mm2", "mm²", 1e-6, Rule::Positive, Some(0.25), "check valve flow area S at its open lift"),
            fixed("discharge_coefficient", "—", 1.0, Rule::Range(0.01, 1.0), Some(0.7), "check valve discharge coefficient C_d"),
            fixed("oil_density_kg_m3", "kg/m³", 1.0, Rule::Positive, Some(850.0), "oil density ρ"),
            fixed("laminar_below_bar", "bar", 1e5, Rule::Positive, Some(0.5), "check-valve pressure drop Δp_t below which the flow is laminar (C¹ cubic from zero flow and slope instead of the orifice square root, whose infinite slope at 0 RK4 cannot integrate)"),
            p("radial_clearance_um", "µm", 1e-6, Rule::Positive, Some(4.0), "radial clearance c between plunger and housing (leakage ∝ c³)"),
            p("leakage_length_mm", "mm", 1e-3, Rule::Positive, Some(6.0), "leakage length L along the plunger"),
            p("viscosity_mpa_s", "mPa·s", 1e-3, Rule::Positive, Some(10.0), "dynamic viscosity μ of the oil at running temperature"),
        ],
    }
}

/// Topologies valvetol can build.
pub const TOPOLOGIES: [&str; 5] = [
    "direct_acting",
    "rocker_roller",
    "pushrod",
    "desmodromic",
    "finger_follower",
];

/// The component sections of a topology, or `None` for an unknown topology.
pub fn topology_sections(topology: &str) -> Option<Vec<SectionSpec>> {
    match topology {
        "direct_acting" => Some(vec![
            SectionSpec {
                name: "tappet",
                doc: "flat-faced bucket tappet between cam and valve stem",
                optional: false,
                params: vec![
                    p("mass_g", "g", 1e-3, Rule::Positive, None, "tappet mass (shim included)"),
                    p(
                        "hold_force_n",
                        "N",
                        1.0,
                        Rule::NonNegative,
                        Some(5.0),
                        "light force holding the tappet on the stem between events (gravity, oil film)",
                    ),
                ],
            },
            SectionSpec {
                name: "lash",
                doc: "valve clearance between cam base circle and tappet",
                optional: true,
                params: vec![p("clearance_mm", "mm", 1e-3, Rule::NonNegative, Some(0.0), "valve clearance (lash)")],
            },
            lash_adjuster_section(),
            SectionSpec {
                name: "cam_contact",
                doc: "cam–tappet contact",
                optional: false,
                params: contact_params(None, 0.0),
            },
            SectionSpec {
                name: "stem_contact",
                doc: "tappet–valve stem contact",
                optional: false,
                params: contact_params(Some(2.0e5), 200.0),
            },
            mass_section("valve", "the valve (retainer and cotters included)"),
            SectionSpec {
                name: "valve_spring",
                doc: "valve spring as one rate with preload",
                optional: false,
                params: spring_params(None, None),
            },
            seat_section(),
            camshaft_line_of_lift(),
        ]),
        "rocker_roller" => Some(vec![
            SectionSpec {
                name: "camshaft",
                doc: "camshaft mass on its bearings (seed 000: M_c, K_hs, K_vs)",
                optional: false,
                params: vec![
                    p("mass_g", "g", 1e-3, Rule::Positive, None, "camshaft mass at the lobe"),
                    p("horizontal_bearing_n_per_mm", "N/mm", 1e3, Rule::Positive, None, "horizontal bearing stiffness"),
                    p("vertical_bearing_n_per_mm", "N/mm", 1e3, Rule::Positive, None, "vertical bearing stiffness"),
                    p("bearing_damping_n_s_per_m", "N·s/m", 1.0, Rule::NonNegative, Some(0.0), "bearing damping"),
                ],
            },
            SectionSpec {
                name: "roller",
                doc: "follower roller (seed 000: M_r, K_rb)",
                optional: false,
                params: vec![
                    p("mass_g", "g", 1e-3, Rule::Positive, None, "roller mass"),
                    fixed("radius_mm", "mm", 1e-3, Rule::Positive, None, "roller radius"),
                    p("bearing_n_per_mm", "N/mm", 1e3, Rule::Positive, None, "roller bearing stiffness (both axes)"),
                    p("bearing_damping_n_s_per_m", "N·s/m", 1.0, Rule::NonNegative, Some(0.0), "roller bearing damping"),
                ],
            },
            SectionSpec {
                name: "cam_contact",
                doc: "cam–roller contact along the line of action",
                optional: false,
                params: contact_params(None, 0.0),
            },
            SectionSpec {
                name: "follower",
                doc: "follower as two masses joined by a spring-damper (seed 000)",
                optional: false,
                params: vec![
                    p("lower_mass_g", "g", 1e-3, Rule::Positive, None, "follower body carrying the roller"),
                    p("upper_mass_g", "g", 1e-3, Rule::Positive, None, "follower end at the rocker"),
                    p("link_n_per_mm", "N/mm", 1e3, Rule::Positive, None, "stiffness between the two masses"),
                    p("link_damping_n_s_per_m", "N·s/m", 1.0, Rule::NonNegative, Some(0.0), "damping between them"),
                ],
            },
            SectionSpec {
                name: "follower_rocker",
                doc: "follower–rocker contact at arm L1",
                optional: false,
                params: contact_params(None, 0.0),
            },
            SectionSpec {
                name: "rocker",
                doc: "rigid rocker arm on its pivot",
                optional: false,
                params: vec![
                    p("inertia_kg_mm2", "kg·mm²", 1e-6, Rule::Positive, None, "polar moment of inertia about the pivot"),
                    p("follower_arm_mm", "mm", 1e-3, Rule::Positive, None, "arm L1 from pivot to follower"),
                    p("valve_arm_mm", "mm", 1e-3, Rule::Positive, None, "arm L2 from pivot to valve"),
                ],
            },
            SectionSpec {
                name: "rocker_valve",
                doc: "rocker–valve contact at arm L2 (seed 000 eq 12: F_c1 = K_h2 (y5 − L2 θs))",
                optional: false,
                params: contact_params(None, 0.0),
            },
            SectionSpec {
                name: "lash",
                doc: "valve clearance at the rocker–valve contact",
                optional: true,
                params: vec![p("clearance_mm", "mm", 1e-3, Rule::NonNegative, Some(0.0), "valve clearance (lash)")],
            },
            mass_section("valve", "the valve (retainer and cotters included)"),
            SectionSpec {
                name: "valve_spring",
                doc: "valve spring (seed 000: K_rs with initial deformation δ_rs)",
                optional: false,
                params: spring_params(None, None),
            },
            SectionSpec {
                name: "seat",
                doc: "valve seat; leave the section out for a train held on the cam by the spring alone (seed 000)",
                optional: true,
                params: contact_params(Some(1.0e5), 520.0),
            },
        ]),
        "pushrod" => Some(pushrod_sections()),
        "desmodromic" => Some(desmodromic_sections()),
        "finger_follower" => Some(finger_follower_sections()),
        _ => None,
    }
}

/// Sections of the `pushrod` (OHV) topology: cam → lifter → pushrod → rocker → valve.
fn pushrod_sections() -> Vec<SectionSpec> {
    vec![
        SectionSpec {
            name: "lifter",
            doc: "flat or roller lifter (tappet) in its bore in the block",
            optional: false,
            params: vec![
                p("mass_g", "g", 1e-3, Rule::Positive, None, "lifter mass"),
                fixed("roller_radius_mm", "mm", 1e-3, Rule::NonNegative, Some(0.0), "roller radius; 0 = flat-faced lifter"),
            ],
        },
        SectionSpec {
            name: "cam_contact",
            doc: "cam–lifter contact",
            optional: false,
            params: contact_params(None, 0.0),
        },
        SectionSpec {
            name: "lifter_pushrod",
            doc: "lifter–pushrod ball-end contact",
            optional: false,
            params: contact_params(None, 0.0),
        },
        SectionSpec {
            name: "pushrod",
            doc: "pushrod as two end masses joined by its axial stiffness",
            optional: false,
            params: vec![
                p("mass_g", "g", 1e-3, Rule::Positive, None, "pushrod mass, half at each end"),
                p("stiffness_n_per_mm", "N/mm", 1e3, Rule::Positive, None, "axial stiffness E·A/L"),
                p("damping_n_s_per_m", "N·s/m", 1.0, Rule::NonNegative, Some(0.0), "axial damping"),
            ],
        },
        SectionSpec {
            name: "pushrod_rocker",
            doc: "pushrod–rocker contact at arm L1",
            optional: false,
            params: contact_params(None, 0.0),
        },
        SectionSpec {
            name: "rocker",
            doc: "rigid rocker arm on its shaft or stud",
            optional: false,
            params: vec![
                p("inertia_kg_mm2", "kg·mm²", 1e-6, Rule::Positive, None, "polar moment of inertia about the pivot"),
                p("follower_arm_mm", "mm", 1e-3, Rule::Positive, None, "arm L1 from pivot to pushrod"),
                p("valve_arm_mm", "mm", 1e-3, Rule::Positive, None, "arm L2 from pivot to valve"),
                p(
                    "hold_force_n",
                    "N",
                    1.0,
                    Rule::NonNegative,
                    Some(5.0),
                    "light force at the pushrod end holding rocker, pushrod and lifter on the cam between events (oil film, gravity)",
                ),
            ],
        },
        SectionSpec {
            name: "rocker_valve",
            doc: "rocker–valve tip contact at arm L2",
            optional: false,
            params: contact_params(None, 0.0),
        },
        SectionSpec {
            name: "lash",
            doc: "valve clearance at the rocker–valve contact",
            optional: true,
            params: vec![p("clearance_mm", "mm", 1e-3, Rule::NonNegative, Some(0.0), "valve clearance (lash)")],
        },
        mass_section("valve", "the valve (retainer and cotters included)"),
        valve_spring_section(),
        seat_section(),
        camshaft_line_of_lift(),
    ]
}

/// Sections of the `finger_follower` topology (seed 004): an end-pivot roller finger on a
/// lash-adjuster pivot, cam on the roller between pivot and valve.
fn finger_follower_sections() -> Vec<SectionSpec> {
    vec![
        SectionSpec {
            name: "finger",
            doc: "roller finger follower turning about its end pivot (seed 004, fig. 12)",
            optional: false,
            params: vec![
                p("inertia_kg_mm2", "kg·mm²", 1e-6, Rule::Positive, None, "moment of inertia about the pivot, roller included"),
                fixed("cam_arm_mm", "mm", 1e-3, Rule::Positive, None, "arm a from the pivot to the roller axis"),
                fixed("valve_arm_mm", "mm", 1e-3, Rule::Positive, None, "arm b from the pivot to the valve-tip pad (ratio b/a)"),
                fixed("roller_radius_mm", "mm", 1e-3, Rule::Positive, None, "roller radius"),
            ],
        },
        SectionSpec {
            name: "pivot",
            doc: "finger pivot on a mechanical support: a stiff one-sided support with the plunger spring's preload (give this or [lash_adjuster])",
            optional: true,
            params: vec![
                p("mass_g", "g", 1e-3, Rule::Positive, None, "plunger mass moving with the pivot"),
                p("stiffness_n_per_mm", "N/mm", 1e3, Rule::Positive, None, "support stiffness (oil column and body)"),
                p("damping_n_s_per_m", "N·s/m", 1.0, Rule::NonNegative, Some(0.0), "support damping"),
                p("preload_n", "N", 1.0, Rule::NonNegative, Some(20.0), "plunger spring force pressing the finger onto cam and valve (zero lash)"),
                fixed("damping_depth_um", "µm", 1e-6, Rule::NonNegative, Some(1.0), "penetration over which the damping fades in"),
            ],
        },
        SectionSpec {
            doc: "finger pivot on a hydraulic lash adjuster (seed 004's layout), the plunger a coordinate of its own; give this or [pivot]",
            ..lash_adjuster_section()
        },
        SectionSpec {
            name: "cam_contact",
            doc: "cam–roller contact along the line of action",
            optional: false,
            params: contact_params(None, 0.0),
        },
        SectionSpec {
            name: "finger_valve",
            doc: "finger pad–valve tip contact at arm b",
            optional: false,
            params: contact_params(None, 0.0),
        },
        mass_section("valve", "the valve (retainer and cotters included)"),
        valve_spring_section(),
        seat_section(),
        camshaft_line_of_lift(),
    ]
}

/// Sections of the `desmodromic` topology (seed 002): an opening cam and its rocker open
/// the valve, a conjugate closing cam and its rocker close it; no closing spring.
fn desmodromic_sections() -> Vec<SectionSpec> {
    vec![
        desmodromic_rocker("opening_rocker", "opening (positive) rocker on its hub (seed 002, table 5: 4.1e8 N/m, 1226 N·s/m)"),
        SectionSpec {
            name: "opening_cam_contact",
            doc: "opening cam–rocker contact (seed 002, table 3: 2e7 N/m, 200 N·s/m)",
            optional: false,
            params: contact_params(None, 0.0),
        },
        SectionSpec {
            name: "opening_adjuster",
            doc: "opening rocker–valve adjuster contact (seed 002, table 4: 1e7 N/m, 200 N·s/m)",
            optional: false,
            params: contact_params(None, 0.0),
        },
        desmodromic_rocker("closing_rocker", "closing (negative) rocker on its hub (seed 002, table 5: 2.8e8 N/m, 138 N·s/m)"),
        SectionSpec {
            name: "closing_cam_contact",
            doc: "closing (conjugate) cam–rocker contact (seed 002, table 3: 2.5e7 N/m, 200 N·s/m); the backlash is its gap",
            optional: false,
            params: contact_params(None, 0.0),
        },
        SectionSpec {
            name: "closing_adjuster",
            doc: "closing rocker fork–valve collar contact (seed 002, table 4: 1e7 N/m, 200 N·s/m)",
            optional: false,
            params: contact_params(None, 0.0),
        },
        SectionSpec {
            name: "backlash",
            doc: "backlash of the positive drive, taken up at the closing cam",
            optional: true,
            params: vec![p("clearance_mm", "mm", 1e-3, Rule::NonNegative, Some(0.0), "backlash between the opening and the closing side, at the closing cam")],
        },
        SectionSpec {
            name: "valve",
            doc: "the valve with its adjuster and collets",
            optional: false,
            params: vec![
                p("mass_g", "g", 1e-3, Rule::Positive, None, "moving mass"),
                p(
                    "hold_force_n",
                    "N",
                    1.0,
                    Rule::NonNegative,
                    Some(5.0),
                    "light force toward closing (gas on the head, oil film; no spring in seed 002) keeping the opening side closed between events",
                ),
            ],
        },
        SectionSpec {
            name: "seat",
            doc: "valve seat; seed 002 (table 2) runs with it deactivated: leave it out",
            optional: true,
            params: contact_params(Some(1.0e5), 520.0),
        },
        camshaft_line_of_lift(),
    ]
}

/// Non-numeric and `[study]` keys, for the reference: (section, key, type, default, meaning).
pub const OTHER_KEYS: [(&str, &str, &str, &str, &str); 35] = [
    ("study", "name", "string", "required", "study title shown in every output"),
    ("study", "description", "string", "none", "free text"),
    ("study", "topology", "string", "required", "`direct_acting`, `rocker_roller`, `pushrod`, `desmodromic` or `finger_follower`"),
    ("study", "samples", "integer or \"auto\"", "\"auto\" with criteria (1000 without; with sampling = \"lhs\" the most the criteria need, at least 1000)", "number of variants; `\"auto\"`: rounds doubling from initial_samples until every criterion is decided or max_samples is reached; left out with criteria it is `\"auto\"` with max_samples raised to the most any criterion needs before it can PASS (`valvetol check` names it)"),
    ("study", "max_samples", "integer", "100000", "with samples = \"auto\": the most variants the run may take"),
    ("study", "initial_samples", "integer", "256", "with samples = \"auto\": variants of the first round"),
    ("study", "seed", "integer", "1", "seed of every variant's random stream"),
    ("study", "camshaft_rpm", "number, array or { from, to, step }", "—", "camshaft speeds (give this or engine_rpm)"),
    ("study", "engine_rpm", "number, array or { from, to, step }", "—", "engine speeds; camshaft = engine / 2"),
    ("study", "revolutions", "integer", "3", "camshaft revolutions simulated per variant and speed"),
    ("study", "settling_revolutions", "integer", "2", "leading revolutions discarded (start-up transient)"),
    ("study", "backend", "string", "auto", "`cpu`, `gpu` or `auto`"),
    ("study", "step_us", "number", "from the highest natural frequency", "integration step override, µs, in [0.01, 1000]; at most 2e6 steps per revolution"),
    ("study", "orders", "integer", "12", "camshaft orders of valve acceleration reported"),
    ("study", "confidence", "number", "0.95", "confidence of reported intervals and default of criteria"),
    ("study", "overspeed_engine_rpm", "number", "none", "engine speed within the study's speeds: the summary gives P(jump speed ≤ it) from each variant's jump speed across the speeds"),
    ("study", "sampling", "string", "random", "`random` (independent draws), `lhs` (Latin hypercube) or `sobol` (Owen-scrambled Sobol): how the variants' uniforms are placed"),
    ("sensitivity", "method", "string", "none", "`sobol`: first-order and total Sobol indices from a pick-freeze design run beside the Monte-Carlo variants"),
    ("sensitivity", "base_samples", "integer", "256", "rows N of the design: (tolerances + 2) × N extra variants per speed"),
    ("cam", "law", "string", "required", "`cycloidal`, `polynomial_345` or `table`"),
    ("cam", "table_file", "string", "—", "with law = \"table\": CSV `angle_deg, lift_mm`; a relative path is resolved against the study's folder; a regular file of at most 16 MiB"),
    ("cam", "profile_error_order", "integer", "30", "harmonic number n of the profile error (seed 000, eq 11)"),
    ("gas", "pressure_table", "string", "—", "CSV `crank_deg, pressure_bar` beside the study (resolved against its folder; at most 16 MiB): absolute cylinder pressure over one 720° cycle, 0° = firing TDC (give this or the two arrays)"),
    ("gas", "crank_deg, pressure_bar", "arrays of numbers", "—", "the same table inline: crank angles (strictly increasing, covering 720°) and absolute pressures, bar"),
    ("criteria", "name", "string", "required", "title of the criterion"),
    ("criteria", "event / metric", "string", "one required", "an event (`…_loss`, `valve_bounce`) whose probability is judged, or a metric whose quantile is judged"),
    ("criteria", "quantile", "number", "0.99865", "probability level of the judged quantile (metric criteria)"),
    ("criteria", "below / above, confidence, camshaft_rpm / engine_rpm", "number", "one of below/above required; confidence from [study]; all speeds", "the limit, the confidence of the verdict, the speeds it applies to (either convention: engine = 2 × camshaft)"),
    ("correlation", "params", "array of \"section.key\"", "required", "two or more toleranced parameters correlated through their normal scores"),
    ("correlation", "matrix / coefficient", "array of arrays / number", "one required", "the normal-score correlation matrix (symmetric, unit diagonal, positive definite), or for two parameters the coefficient ρ"),
    ("rare_event", "method", "string", "required", "`importance`: variants drawn from a proposal, each weighted f/g"),
    ("rare_event", "event", "string", "cam_contact_loss", "the event whose probability is estimated"),
    ("rare_event", "scale", "number in [1, 10]", "1", "factor on the normal-score sd of each proposal parameter"),
    ("rare_event", "shift", "{ \"section.key\" = sd, … }", "none", "shift of a parameter's normal score in the proposal, in sd"),
    ("rare_event", "params", "array of \"section.key\"", "all toleranced", "parameters drawn from the proposal"),
];

/// The key reference in Markdown: every key of every section, its unit, default, whether
/// it may carry a tolerance, and its meaning. `studies/README.md` embeds this text.
pub fn key_reference() -> String {
    let mut s = String::new();
    s += "### [study], [cam] text keys, [[criteria]], [[correlation]], [rare_event]\n\n| section | key | type | default | meaning |\n|---|---|---|---|---|\n";
    for (sec, key, ty, def, doc) in OTHER_KEYS {
        s += &format!("| {sec} | `{key}` | {ty} | {def} | {doc} |\n");
    }
    let table = |spec: &SectionSpec| {
        let mut t = format!(
            "\n### [{}]{} — {}\n\n| key | unit | default | tolerance | meaning |\n|---|---|---|---|---|\n",
            spec.name,
            if spec.optional { " (optional)" } else { "" },
            spec.doc
        );
        for p in &spec.params {
            let def = match p.default {
                None => "required".to_string(),
                Some(d) if d.is_nan() => "= damping_n_s_per_m".to_string(),
                Some(d) => format!("{d}"),
            };
            t += &format!(
                "| `{}` | {} | {} | {} | {} |\n",
                p.key,
                p.unit,
                def,
                if p.tolerable { "yes" } else { "fixed" },
                p.doc
            );
        }
        t
    };
    s += &table(&cam_section());
    s += &table(&gas_section());
    for topo in TOPOLOGIES {
        s += &format!("\n## Topology `{topo}`\n");
        for spec in topology_sections(topo).unwrap_or_default() {
            s += &table(&spec);
        }
    }
    s
}
