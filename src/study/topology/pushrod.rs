//! `pushrod` (OHV): cam → lifter → pushrod → rocker → valve. Its schema sections: what a
//! `pushrod` study file may contain; the builder is [`crate::model::topology::pushrod`].

use super::parts::{
    self, camshaft_line_of_lift, contact_section, mass_section, seat_section, valve_spring_section,
};
use crate::study::schema::{fixed, p, Rule, SectionSpec};

/// The sections of a `pushrod` study.
pub fn sections() -> Vec<SectionSpec> {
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
        contact_section("cam_contact", "cam–lifter contact"),
        contact_section("lifter_pushrod", "lifter–pushrod ball-end contact"),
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
        contact_section("pushrod_rocker", "pushrod–rocker contact at arm L1"),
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
        contact_section("rocker_valve", "rocker–valve tip contact at arm L2"),
        parts::lash_section("valve clearance at the rocker–valve contact"),
        mass_section("valve", "the valve (retainer and cotters included)"),
        valve_spring_section(),
        seat_section(),
        camshaft_line_of_lift(),
    ]
}
