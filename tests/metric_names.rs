//! A column name is one metric registry row.
//!
//! No two rows of the registry share an exact (non-template) name, and the rows that
//! share an element template (`{c}_force_max_n`…) all belong to element scopes, whose
//! columns carry the element's own name. The camshaft drive's columns in particular are
//! the same rows whether a `[rotation]` section or a `[camshaft_drive]` section brings
//! them: they were once two sets of rows under one set of names, and looking a name up
//! ([`registry::spec_of`]) found the rotation row for a drive-only study too.

use std::path::PathBuf;

use valvetol::metrics::registry::{self, Scope, REGISTRY};
use valvetol::model::Model;
use valvetol::study::Study;

fn study(file: &str, extra: &str) -> Model {
    let path = PathBuf::from(env!("CARGO_MANIFEST_DIR"))
        .join("studies")
        .join(file);
    let text = std::fs::read_to_string(&path).expect("shipped study") + extra;
    let study = Study::parse(&text, &path).expect("study parses");
    Model::new(&study).expect("model")
}

#[test]
fn no_two_registry_rows_share_an_exact_name() {
    let element_scopes = [
        Scope::Contact,
        Scope::CoilGap,
        Scope::DriveContact,
        Scope::Hydraulic,
    ];
    for (i, a) in REGISTRY.iter().enumerate() {
        for b in &REGISTRY[i + 1..] {
            if a.name != b.name {
                continue;
            }
            assert!(
                a.name.contains("{c}")
                    && element_scopes.contains(&a.scope)
                    && element_scopes.contains(&b.scope),
                "`{}` is the name of two rows, of scopes {:?} and {:?}",
                a.name,
                a.scope,
                b.scope
            );
        }
    }
}

/// Every exact-named column of the layouts that carry the camshaft drive — a drive-only
/// study and the rotation study — is found by name as the very row the layout made it
/// from, and the drive's columns are the same rows in both.
#[test]
fn the_camshaft_drive_columns_are_one_row_each_with_or_without_rotation() {
    let drive_only = study(
        "seed000_healthy.toml",
        "\n[camshaft_drive]\ncam_friction = 0.005\n",
    );
    let rotation = study("seed001_rotation.toml", "");
    let drive_columns = [
        "camshaft_torque_max_nm",
        "camshaft_torque_min_nm",
        "camshaft_torque_mean_nm",
        "cam_friction_power_mean_w",
    ];
    for (what, model) in [("drive only", &drive_only), ("rotation", &rotation)] {
        let layout = &model.layout;
        let mut exact = 0;
        for (m, c) in layout.metrics.iter().zip(&layout.columns) {
            if c.spec.name.contains('{') {
                continue;
            }
            let found = registry::spec_of(&m.name).expect("a registry row");
            assert_eq!(found, &c.spec, "{what}: `{}`", m.name);
            exact += 1;
        }
        assert!(exact > 10, "{what}: only {exact} exact-named columns");
        for name in drive_columns {
            let i = layout
                .index(name)
                .unwrap_or_else(|| panic!("{what}: no column `{name}`"));
            assert_eq!(
                layout.columns[i].spec.scope,
                Scope::CamshaftDrive,
                "{what}: {name}"
            );
        }
    }
    // The rotation study keeps its rotation and friction columns, in the order
    // variants.csv has always had them: the drive's between the two.
    let names: Vec<&str> = rotation
        .layout
        .metrics
        .iter()
        .map(|m| m.name.as_str())
        .collect();
    let at = |n: &str| names.iter().position(|x| *x == n).expect(n);
    assert!(at("valve_not_rotating") < at("camshaft_torque_max_nm"));
    assert!(at("cam_friction_power_mean_w") < at("friction_power_mean_w"));
    assert_eq!(drive_only.layout.index("friction_power_mean_w"), None);
    assert_eq!(drive_only.layout.index("tappet_rotation_deg_per_rev"), None);
}
