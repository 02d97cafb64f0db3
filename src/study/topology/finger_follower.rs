//! `finger_follower` (seed 004): an end-pivot roller finger on a mechanical or hydraulic
//! pivot, cam on the roller between pivot and valve. Its schema sections: what a
//! `finger_follower` study file may contain; the builder is
//! [`crate::model::topology::finger_follower`].

use super::parts::{
    camshaft_line_of_lift, contact_section, lash_adjuster_section, mass_section, seat_section,
    valve_spring_section,
};
use crate::study::schema::{fixed, p, Rule, SectionSpec};

/// The sections of a `finger_follower` study.
pub fn sections() -> Vec<SectionSpec> {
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
        contact_section("cam_contact", "cam–roller contact along the line of action"),
        contact_section("finger_valve", "finger pad–valve tip contact at arm b"),
        mass_section("valve", "the valve (retainer and cotters included)"),
        valve_spring_section(),
        seat_section(),
        camshaft_line_of_lift(),
    ]
}
