//! Defaults that change the answer are visible (issue 12, item 8): every key a study
//! leaves out that takes a default is listed — derived from the key schema — in
//! `summary.json`'s `defaults_in_force`, in the report's method section, and (for the
//! shipped studies) in studies/README.md.

mod common;

use std::path::Path;

use valvetol::defaults::defaults_in_force;
use valvetol::model::Model;
use valvetol::runner;
use valvetol::study::{schema, Study};

fn listed(study: &Study) -> Vec<valvetol::defaults::DefaultInForce> {
    let model = Model::new(study).expect("model");
    let plans = runner::plans(study, &model).expect("plans");
    defaults_in_force(study, &plans)
}

#[test]
fn the_contact_damping_depth_and_hold_force_defaults_are_named_with_their_values() {
    // The test train gives hold_force_n = 2 and no damping_depth_um anywhere.
    let s = common::parse(&common::stiff_direct_acting("1000", "150", ""));
    let d = listed(&s);
    let get = |k: &str| d.iter().find(|x| x.key == k);
    for contact in ["cam_contact", "stem_contact", "seat"] {
        let x = get(&format!("{contact}.damping_depth_um")).expect("damping depth listed");
        assert_eq!(x.value, serde_json::json!(1.0));
        assert_eq!(x.unit, "µm");
        assert!(x.effect.contains("damping fades in") && x.effect.contains("changes the answer"));
    }
    // Given keys are not defaults.
    assert!(get("tappet.hold_force_n").is_none(), "the study gives it");
    assert!(get("valve.mass_g").is_none());
    assert!(get("study.revolutions").is_none() && get("study.settling_revolutions").is_none());
    // [study] keys left out: their values in this run.
    assert_eq!(
        get("study.orders").expect("orders").value,
        serde_json::json!(12)
    );
    assert_eq!(
        get("study.confidence").expect("confidence").value,
        serde_json::json!(0.95)
    );
    assert_eq!(
        get("study.sampling").expect("plan").value,
        serde_json::json!("random")
    );
    let step = get("study.step_us").expect("step rule");
    assert!(
        step.value
            .as_str()
            .unwrap()
            .contains("steps/rev) at 1000 rpm camshaft"),
        "{step:?}"
    );
    // Leaving hold_force_n out lists its default of 5 N.
    let s = common::parse(
        &common::stiff_direct_acting("1000", "150", "").replace("hold_force_n = 2\n", ""),
    );
    let h = listed(&s);
    let x = h
        .iter()
        .find(|x| x.key == "tappet.hold_force_n")
        .expect("hold force listed");
    assert_eq!(
        (x.value.clone(), x.unit.as_str()),
        (serde_json::json!(5.0), "N")
    );
}

#[test]
fn every_schema_default_left_out_is_listed_and_nothing_given_is() {
    // Against the schema directly: for each section the study has, each key with a
    // default is listed exactly when the file does not give it.
    let s = common::parse(&common::stiff_direct_acting("1000", "150", ""));
    let d = listed(&s);
    let mut sections = vec![schema::cam_section()];
    sections.extend(s.topology.sections());
    for spec in sections {
        let Some(entries) = (if spec.name == "cam" {
            Some(&s.cam)
        } else {
            s.components.get(spec.name)
        }) else {
            continue;
        };
        for p in &spec.params {
            let key = format!("{}.{}", spec.name, p.key);
            let is_listed = d.iter().any(|x| x.key == key);
            let given = entries.get(p.key).is_some_and(|e| e.given);
            assert_eq!(is_listed, p.default.is_some() && !given, "{key}");
        }
    }
}

#[test]
fn summary_and_report_name_every_default_in_force() {
    let out = common::run(
        &common::stiff_direct_acting("1000", "150", "").replace("samples = 16", "samples = 8"),
    );
    let summary = valvetol::analysis::analyse(&out);
    let dir = Path::new(env!("CARGO_TARGET_TMPDIR")).join("defaults_visible");
    std::fs::remove_dir_all(&dir).ok();
    std::fs::create_dir_all(&dir).unwrap();
    let histories = valvetol::pipeline::histories::record(&out).expect("histories");
    valvetol::report::write_run(&out, &summary, &histories, &dir, "test").expect("write");
    let json: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(dir.join("summary.json")).unwrap()).unwrap();
    let keys: Vec<&str> = json["defaults_in_force"]
        .as_array()
        .expect("defaults_in_force in summary.json")
        .iter()
        .map(|x| x["key"].as_str().unwrap())
        .collect();
    assert_eq!(keys.len(), summary.defaults_in_force.len());
    assert!(keys.contains(&"seat.damping_depth_um"));
    valvetol::report::write_reports(&dir).expect("render");
    let html = std::fs::read_to_string(dir.join("report.html")).unwrap();
    let method = &html[html.find("<section id=\"method\"").expect("method section")..];
    let table = &method[method
        .find("id=\"defaults-table\"")
        .expect("defaults table")..];
    for k in keys {
        assert!(
            table.contains(&format!("<code>{k}</code>")),
            "{k} not in the method section"
        );
    }
    assert!(method.contains("id=\"discretisation-table\""));
}

#[test]
fn studies_readme_names_every_default_in_force_of_every_shipped_study() {
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    let readme = std::fs::read_to_string(root.join("studies/README.md")).unwrap();
    let start = readme
        .find("## Defaults in force")
        .expect("a Defaults in force section");
    let section = &readme[start..];
    let section = &section[..section[3..].find("\n## ").map_or(section.len(), |i| i + 3)];
    for e in std::fs::read_dir(root.join("studies")).unwrap() {
        let p = e.unwrap().path();
        if p.extension().and_then(|x| x.to_str()) != Some("toml") {
            continue;
        }
        let s = Study::load(&p).unwrap();
        for d in listed(&s) {
            // Named by its key (`[section] key`), or for a criterion's key by the key.
            let key = d.key.rsplit('.').next().unwrap();
            assert!(
                section.contains(&format!("`{key}`")),
                "{}: default {} is not named in studies/README.md's Defaults in force",
                p.display(),
                d.key
            );
        }
    }
}
