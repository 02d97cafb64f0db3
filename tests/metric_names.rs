//! A column name is one metric registry row.
//!
//! No two rows of the registry share an exact (non-template) name, and the rows that
//! share an element template (`{c}_force_max_n`…) all belong to element scopes, whose
//! columns carry the element's own name. The camshaft drive's columns in particular are
//! the same rows whether a `[rotation]` section or a `[camshaft_drive]` section brings
//! them: they were once two sets of rows under one set of names, and looking a name up
//! ([`registry::spec_of`]) found the rotation row for a drive-only study too.

use std::path::PathBuf;

use valvetol::analysis::MetricInfo;
use valvetol::metrics::registry::{self, Scope, REGISTRY};
use valvetol::model::Model;
use valvetol::study::Study;

/// The shipped studies' file names, sorted.
fn shipped_studies() -> Vec<String> {
    let dir = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("studies");
    let mut files: Vec<String> = std::fs::read_dir(&dir)
        .expect("studies folder")
        .filter_map(|e| {
            let name = e.ok()?.file_name().into_string().ok()?;
            name.ends_with(".toml").then_some(name)
        })
        .collect();
    files.sort();
    assert!(files.len() >= 10, "{files:?}");
    files
}

/// A shipped study's train, as far as these tests need it: its metric columns.
struct Train {
    layout: valvetol::metrics::MetricLayout,
}

fn study(file: &str, extra: &str) -> Train {
    let path = PathBuf::from(env!("CARGO_MANIFEST_DIR"))
        .join("studies")
        .join(file);
    let text = std::fs::read_to_string(&path).expect("shipped study") + extra;
    let study = Study::parse(&text, &path).expect("study parses");
    let model = Model::new(&study).expect("model");
    Train {
        layout: valvetol::metrics::MetricLayout::for_study(&study, &model).expect("layout"),
    }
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

/// Every column of every shipped study's layout (and of a drive-only variant) maps,
/// through its layout, to the very registry row that made it; the name alone does not
/// (a lash adjuster's `{c}_force_max_n` reads as the contact row), which is why the
/// callers that hold a layout ask it and not [`registry::spec_of`].
#[test]
fn every_column_maps_through_its_layout_to_the_row_that_made_it() {
    let files = shipped_studies();
    let mut models: Vec<(String, Train)> =
        files.iter().map(|f| (f.clone(), study(f, ""))).collect();
    models.push((
        "seed002_desmodromic_medium.toml + [camshaft_drive]".into(),
        study(
            "seed002_desmodromic_medium.toml",
            "\n[camshaft_drive]\ncam_friction = 0.05\nclosing_cam_radius_mm = 30\n",
        ),
    ));
    let mut misread_by_name = Vec::new();
    let mut columns = 0;
    for (what, model) in &models {
        let layout = &model.layout;
        for (i, (m, c)) in layout.metrics.iter().zip(&layout.columns).enumerate() {
            let row = layout.spec_of(&m.name).expect("the layout's own column");
            assert!(
                std::ptr::eq(row, &c.spec),
                "{what}: `{}` maps to another column's row",
                m.name
            );
            assert_eq!(
                layout.column_of(row, c.instance),
                Some(i),
                "{what}: `{}`",
                m.name
            );
            // The name is the row's, expanded for its instance.
            assert!(
                row.names(&m.name),
                "{what}: `{}` is not a name of {}",
                m.name,
                row.name
            );
            columns += 1;
            if registry::spec_of(&m.name) != Some(row) {
                misread_by_name.push(format!("{what}: {}", m.name));
            }
        }
    }
    assert!(columns > 300, "{columns}");
    // The name alone misreads every lash adjuster's shared templates, and only those
    // of element scopes other than the contacts'.
    assert!(
        misread_by_name
            .iter()
            .any(|m| m.starts_with("seed001_direct_acting_hla") && m.ends_with("_force_max_n")),
        "{misread_by_name:?}"
    );
    for m in &misread_by_name {
        let name = m.rsplit(": ").next().unwrap_or_default();
        let shared = REGISTRY
            .iter()
            .filter(|s| s.name.contains("{c}") && s.names(name))
            .count();
        assert!(shared > 1, "{m}: misread by name without a shared template");
    }
}

/// `summary.json` names each column's registry row (scope and template), so the report,
/// `compare` and the merge, which hold no layout, read a column's row back exactly: every
/// column of every shipped study, through the summary's JSON, is the row that made it.
/// Without the row (a summary written before format 3) the name alone misreads the lash
/// adjusters' shared templates, which is what the recorded row is for.
#[test]
fn the_summary_names_each_columns_row() {
    let files = shipped_studies();
    let mut columns = 0;
    let mut misread_without_row = Vec::new();
    for f in &files {
        let model = study(f, "");
        let layout = &model.layout;
        let json = serde_json::to_string(&MetricInfo::of_layout(layout)).expect("serialises");
        let read: Vec<MetricInfo> = serde_json::from_str(&json).expect("reads back");
        assert_eq!(read.len(), layout.columns.len(), "{f}");
        for (info, c) in read.iter().zip(&layout.columns) {
            assert_eq!(info.spec(), Some(&c.spec), "{f}: `{}`", info.name);
            if c.spec.name.contains("{c}") {
                let element = info
                    .element
                    .as_deref()
                    .expect("a per-element row's element");
                assert_eq!(c.spec.of(element), info.name, "{f}");
            }
            let rowless = MetricInfo {
                scope: None,
                row: None,
                ..info.clone()
            };
            if rowless.spec() != Some(&c.spec) {
                misread_without_row.push(format!("{f}: {}", info.name));
            }
            columns += 1;
        }
    }
    assert!(columns > 300, "{columns}");
    assert!(
        misread_without_row
            .iter()
            .any(|m| m.starts_with("seed001_direct_acting_hla") && m.ends_with("_force_max_n")),
        "{misread_without_row:?}"
    );
}
