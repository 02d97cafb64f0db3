//! `rocker_roller`: the 8-degree-of-freedom cam–roller–follower–rocker–valve train of
//! seed 000 (fig. 2, table 2). Its schema sections: what a `rocker_roller` study file may
//! contain; the builder is [`crate::model::topology::rocker_roller`].

use super::parts::{self, contact_params, mass_section, spring_params};
use crate::study::schema::{fixed, p, Rule, SectionSpec};

/// The sections of a `rocker_roller` study.
pub fn sections() -> Vec<SectionSpec> {
    vec![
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
        parts::lash_section("valve clearance at the rocker–valve contact"),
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
    ]
}
