//! The schema sections several topologies share — contacts, the valve spring, the
//! camshaft bearing, the valve clearance, the hydraulic lash adjuster — as the
//! [`SectionSpec`]s and [`ParamSpec`]s a study file may contain. Their typed parameters
//! and the elements they add to a network are in [`crate::model::topology::parts`], which
//! reads only these keys.

use crate::study::schema::{fixed, p, ParamSpec, Rule, SectionSpec};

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

/// A contact section with no default stiffness or damping.
pub fn contact_section(name: &'static str, doc: &'static str) -> SectionSpec {
    SectionSpec {
        name,
        doc,
        optional: false,
        params: contact_params(None, 0.0),
    }
}

/// Keys of a valve spring: rate (or wire geometry), preload, damping, mass, coil chain.
pub fn spring_params(rate: Option<f64>, preload: Option<f64>) -> Vec<ParamSpec> {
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
pub fn camshaft_line_of_lift() -> SectionSpec {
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

/// A section holding one moving mass, `mass_g`.
pub fn mass_section(name: &'static str, doc: &'static str) -> SectionSpec {
    SectionSpec {
        name,
        doc,
        optional: false,
        params: vec![p("mass_g", "g", 1e-3, Rule::Positive, None, "moving mass")],
    }
}

/// The valve seat, a stiff one-sided contact with seed 001's defaults.
pub fn seat_section() -> SectionSpec {
    SectionSpec {
        name: "seat",
        doc: "valve seat: stiff one-sided contact (seed 001, table 2: 1e8 N/m, 520 N·s/m)",
        optional: false,
        params: contact_params(Some(1.0e5), 520.0),
    }
}

/// The valve spring of the newer topologies, lumped or as a chain of coil masses.
pub fn valve_spring_section() -> SectionSpec {
    SectionSpec {
        name: "valve_spring",
        doc: "valve spring, lumped or as a chain of coil masses",
        optional: false,
        params: spring_params(None, None),
    }
}

/// The optional `[lash]` section: the valve clearance at `doc`'s place.
pub fn lash_section(doc: &'static str) -> SectionSpec {
    SectionSpec {
        name: "lash",
        doc,
        optional: true,
        params: vec![p(
            "clearance_mm",
            "mm",
            1e-3,
            Rule::NonNegative,
            Some(0.0),
            "valve clearance (lash)",
        )],
    }
}

/// The optional `[lash_adjuster]` section's numeric keys: a hydraulic lash adjuster
/// (HLA) with a chamber pressure of its own (seed 004, eqs 14–16; law in
/// [`crate::model::network::HydraulicLaw`], built by
/// [`LashAdjuster`](crate::model::topology::parts::LashAdjuster)). Seed 004 prints
/// the equations but no values; the defaults are a typical passenger-car HLA (assumed).
/// The keys that set the pressure equation's fastest rate (volume, bulk modulus, check
/// valve, laminar transition) are fixed, so the nominal network's rate sets every
/// variant's step (the leakage, which may scatter, is 6e-5 of that rate).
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
