//! `direct_acting`: cam → flat-faced bucket tappet → valve stem → valve, held by the
//! valve spring on the seat (seed 001, seed 003). Its schema sections: what a
//! `direct_acting` study file may contain; the builder is
//! [`crate::model::topology::direct_acting`].

use super::parts::{
    camshaft_line_of_lift, contact_params, lash_adjuster_section, lash_section, mass_section,
    seat_section, spring_params,
};
use crate::study::schema::{p, Rule, SectionSpec};

/// The sections of a `direct_acting` study.
pub fn sections() -> Vec<SectionSpec> {
    vec![
        SectionSpec {
            name: "tappet",
            doc: "flat-faced bucket tappet between cam and valve stem",
            optional: false,
            params: vec![
                p(
                    "mass_g",
                    "g",
                    1e-3,
                    Rule::Positive,
                    None,
                    "tappet mass (shim included)",
                ),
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
        lash_section("valve clearance between cam base circle and tappet"),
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
        super::friction::rotation_section(),
    ]
}
