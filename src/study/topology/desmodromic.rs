//! `desmodromic` (seed 002): an opening cam and its rocker open the valve, a conjugate
//! closing cam and its rocker close it; no closing spring. Its schema sections: what a
//! `desmodromic` study file may contain; the builder is
//! [`crate::model::topology::desmodromic`].

use super::parts::{camshaft_line_of_lift, contact_params, contact_section};
use crate::study::schema::{fixed, p, Rule, SectionSpec};

/// Keys of a rocker of a desmodromic train, which sits on a compliant hub (seed 002,
/// table 5: the hub as a bushing).
fn rocker_section(name: &'static str, doc: &'static str) -> SectionSpec {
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

/// The sections of a `desmodromic` study.
pub fn sections() -> Vec<SectionSpec> {
    vec![
        rocker_section("opening_rocker", "opening (positive) rocker on its hub (seed 002, table 5: 4.1e8 N/m, 1226 N·s/m)"),
        contact_section("opening_cam_contact", "opening cam–rocker contact (seed 002, table 3: 2e7 N/m, 200 N·s/m)"),
        contact_section("opening_adjuster", "opening rocker–valve adjuster contact (seed 002, table 4: 1e7 N/m, 200 N·s/m)"),
        rocker_section("closing_rocker", "closing (negative) rocker on its hub (seed 002, table 5: 2.8e8 N/m, 138 N·s/m)"),
        contact_section("closing_cam_contact", "closing (conjugate) cam–rocker contact (seed 002, table 3: 2.5e7 N/m, 200 N·s/m); the backlash is its gap"),
        contact_section("closing_adjuster", "closing rocker fork–valve collar contact (seed 002, table 4: 1e7 N/m, 200 N·s/m)"),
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
