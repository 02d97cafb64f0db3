//! The friction sections: the optional `[rotation]` section of `direct_acting` (seed 001:
//! tappet and valve rotation from friction) and the optional `[camshaft_drive]` section of
//! every topology (the camshaft drive torque's cam friction). The elements they give a
//! network are built in [`crate::model::friction`].

use crate::study::schema::{ParamSpec, Rule, SectionSpec};

const fn key(
    key: &'static str,
    unit: &'static str,
    to_si: f64,
    rule: Rule,
    default: f64,
    tolerable: bool,
    doc: &'static str,
) -> ParamSpec {
    ParamSpec {
        key,
        unit,
        to_si,
        rule,
        default: Some(default),
        tolerable,
        doc,
    }
}

/// The optional `[rotation]` section of `direct_acting` (seed 001). Every key has a
/// default; seed 001 prints its friction coefficients (table 1, §3.2) but not its offset,
/// inertias or radii, which are assumed (a 30 mm bucket, a 7 mm stem).
pub fn rotation_section() -> SectionSpec {
    SectionSpec {
        name: "rotation",
        doc: "tappet and valve rotation about their axes from friction (seed 001): cam offset, friction at cam, stem tip, tappet bore and valve guide",
        optional: true,
        params: vec![
            key("cam_offset_mm", "mm", 1e-3, Rule::Range(-10.0, 10.0), 1.0, true, "offset e of the cam's mid-plane from the tappet axis: the lever arm of the cam friction about the tappet axis (sign: direction of rotation)"),
            key("tappet_inertia_kg_mm2", "kg·mm²", 1e-6, Rule::Positive, 9.0, true, "moment of inertia of the tappet (bucket and shim) about its axis"),
            key("valve_inertia_kg_mm2", "kg·mm²", 1e-6, Rule::Positive, 4.0, true, "moment of inertia of the valve with retainer and cotters about its axis"),
            key("cam_static_friction", "—", 1.0, Rule::Range(0.0, 1.0), 0.23, true, "static friction coefficient, cam–tappet (seed 001 table 1, lubricated steel–steel)"),
            key("cam_dynamic_friction", "—", 1.0, Rule::Range(0.0, 1.0), 0.16, true, "dynamic friction coefficient, cam–tappet (seed 001 table 1)"),
            key("tip_static_friction", "—", 1.0, Rule::Range(0.0, 1.0), 0.23, true, "static friction coefficient, tappet–valve stem tip (seed 001 table 1)"),
            key("tip_dynamic_friction", "—", 1.0, Rule::Range(0.0, 1.0), 0.16, true, "dynamic friction coefficient, tappet–valve stem tip (seed 001 table 1)"),
            key("guide_static_friction", "—", 1.0, Rule::Range(0.0, 1.0), 0.11, true, "static friction coefficient of the valve in its guide and the tappet in its bore (table 1's static/dynamic ratio on the mixed-lubrication μ_d)"),
            key("guide_dynamic_friction", "—", 1.0, Rule::Range(0.0, 1.0), 0.075, true, "dynamic friction coefficient of the valve in its guide and the tappet in its bore (seed 001 §3.2: 0.05 full film, 0.075 mixed, 0.1 boundary lubrication)"),
            key("tappet_radius_mm", "mm", 1e-3, Rule::Positive, 15.0, false, "tappet outer radius: lever arm of the bore friction"),
            key("stem_radius_mm", "mm", 1e-3, Rule::Positive, 3.5, false, "valve stem radius: lever arm of the guide friction; the stem tip's flat contact turns at 2/3 of it (uniform pressure on a disc)"),
            key("guide_side_load_ratio", "—", 1.0, Rule::Range(0.0, 1.0), 0.05, true, "side load on the valve guide per newton of valve-spring force (the share of the spring's lateral force that follows its load: its end coils' off-axis resultant)"),
            key("spring_eccentricity_mm", "mm", 1e-3, Rule::Range(-10.0, 10.0), 0.0, true, "lateral offset the valve spring is forced through between its seats (seat eccentricity to the guide plus the spring's out-of-squareness over its length); its lateral force, `spring_lateral_rate_ratio × k × abs(e)`, adds to the guide's side load, so a stiffer spring presses the guide harder (seed 001 §3.4); 0 = none"),
            key("spring_lateral_rate_ratio", "—", 1.0, Rule::Range(0.0, 10.0), 1.0, true, "lateral rate of the valve spring per unit of its axial rate k (a helical spring as an equivalent column with parallel, guided ends: about 0.8–1.1 for seed 001's spring, D = 24 mm, between its 40 mm installed and 31 mm full-lift lengths)"),
            key("static_slip_mm_s", "mm/s", 1e-3, Rule::Positive, 1.0, false, "static transition slip speed v_s of the regularised Coulomb law (μ_s reached at v_s, μ_d from 2·v_s); sticking creeps at a fraction of it"),
        ],
    }
}

/// The optional `[camshaft_drive]` section of every topology: the camshaft drive torque
/// and the cam friction power reported per variant.
pub fn drive_section() -> SectionSpec {
    SectionSpec {
        name: "camshaft_drive",
        doc: "camshaft drive torque and friction power of the lobe (any topology with a cam contact): the contact force's moment about the camshaft plus the cam friction's",
        optional: true,
        params: vec![
            key(
                "cam_friction",
                "—",
                1.0,
                Rule::Range(0.0, 1.0),
                0.0,
                true,
                "Coulomb friction coefficient at the cam contact, on the contact force; default 0 (the loss-free torque of the normal force alone), because a typical value depends on the follower: about 0.05–0.1 sliding on a flat follower (seed 001 §3.2, full film to boundary lubrication), an order of magnitude less rolling on a roller",
            ),
            key(
                "closing_cam_radius_mm",
                "mm",
                1e-3,
                Rule::NonNegative,
                0.0,
                false,
                "desmodromic only: the closing cam's radius under its pad with the valve closed (its largest; the conjugate profile falls by s·h as the valve opens); its contact rubs with cam_friction at the lever (R_0 + r_c − s·h)·cos α_c − r_c. Required there when cam_friction > 0; 0 elsewhere",
            ),
        ],
    }
}
