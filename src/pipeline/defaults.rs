//! The defaults in force for a study: every key it left out that took a default value.
//!
//! Contract: [`defaults_in_force`] lists, for a validated study and its grid, each key
//! of the key schema (`study::schema`: the numeric tables of `[cam]` and of every section
//! the study has, and the `[study]`, `[cam]`, `[sensitivity]` and `[[criteria]]` keys of
//! `OTHER_KEYS`) that the study file does not give but that has a value in this run — with
//! that value, its unit and what it does (the schema's own text). The list is derived from
//! the schema, never written out by hand, so a new key with a default appears in it the
//! day it is added. `summary.json` (`defaults_in_force`), the report's method section and
//! `valvetol check` show it.

use serde::{Deserialize, Serialize};

use crate::model::plan::{SpeedPlan, StepRule};
use crate::study::schema::{self, SectionSpec};
use crate::study::{CriterionTarget, Study};

/// One key the study left out, and the value it took.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct DefaultInForce {
    /// `section.key` (`criteria[NAME].key` for a criterion's key).
    pub key: String,
    /// The value in force (a number in `unit`, or text where it is not one number).
    pub value: serde_json::Value,
    /// Unit of `value` (`-` when it has none).
    pub unit: String,
    /// What the key does (the schema's description).
    pub effect: String,
}

/// Defaults whose effect on the answer was measured (studies/README.md, "Defaults in
/// force"): appended to the schema's description so the report says it where it matters.
fn measured_effect(key: &str) -> Option<&'static str> {
    match key {
        "damping_depth_um" | "hold_force_n" => Some(
            "changes the answer: see studies/README.md, \"Defaults in force\", for the effect \
             of damping_depth_um and hold_force_n on a shipped train",
        ),
        _ => None,
    }
}

fn numeric_defaults(
    section: &str,
    spec: &SectionSpec,
    study: &Study,
    out: &mut Vec<DefaultInForce>,
) {
    let entries = if section == "cam" {
        Some(&study.cam)
    } else {
        study.components.get(section)
    };
    let Some(entries) = entries else {
        return;
    };
    for ps in &spec.params {
        let Some(e) = entries.get(ps.key) else {
            continue;
        };
        // Not given, or a key the schema requires that the cam law does not use (a lift
        // table makes lift_mm, rise_deg and return_deg moot): no default is in force.
        if e.given || ps.default.is_none() {
            continue;
        }
        let value = match e.spec.default {
            // NaN = "same as damping_n_s_per_m" (the schema's convention).
            Some(d) if d.is_nan() => {
                let same = entries
                    .get("damping_n_s_per_m")
                    .map_or(f64::NAN, |d| d.param.nominal());
                serde_json::json!(format!("= damping_n_s_per_m ({same})"))
            }
            _ => serde_json::json!(e.param.nominal()),
        };
        let mut effect = ps.doc.to_string();
        if let Some(m) = measured_effect(ps.key) {
            effect = format!("{effect}; {m}");
        }
        out.push(DefaultInForce {
            key: format!("{section}.{}", ps.key),
            value,
            unit: ps.unit.to_string(),
            effect,
        });
    }
}

/// The value a `[study]`/`[cam]`/`[sensitivity]` text key has in this run, and its unit;
/// `None` for keys without a value when left out (name, speeds, an optional limit).
fn study_key_value(
    study: &Study,
    plans: &[SpeedPlan],
    section: &str,
    key: &str,
) -> Option<(serde_json::Value, &'static str)> {
    use serde_json::json;
    Some(match (section, key) {
        ("study", "samples") => match study.auto_samples {
            Some(a) => (
                json!(format!(
                    "auto (rounds from {} up to {} variants)",
                    a.initial, a.max
                )),
                "-",
            ),
            None => (json!(study.samples), "-"),
        },
        ("study", "max_samples") => (json!(study.auto_samples?.max), "-"),
        ("study", "initial_samples") => (json!(study.auto_samples?.initial), "-"),
        ("study", "seed") => (json!(study.seed), "-"),
        ("study", "revolutions") => (json!(study.revolutions), "-"),
        ("study", "settling_revolutions") => (json!(study.settling_revolutions), "-"),
        ("study", "backend") => (json!("auto"), "-"),
        ("study", "step_us") => {
            let rule = StepRule::default();
            let steps: Vec<String> = plans
                .iter()
                .map(|p| {
                    format!(
                        "{:.4} µs ({} steps/rev) at {} rpm camshaft",
                        p.step * 1e6,
                        p.steps_per_revolution,
                        p.camshaft_rpm
                    )
                })
                .collect();
            (
                json!(format!(
                    "ω_max·Δt ≤ {}, at least {} steps per revolution and {} per profile-error wave: {}",
                    rule.omega_step,
                    rule.min_steps_per_revolution,
                    rule.steps_per_profile_wave,
                    steps.join("; ")
                )),
                "-",
            )
        }
        ("study", "orders") => (json!(study.orders), "-"),
        ("study", "confidence") => (json!(study.confidence), "-"),
        ("study", "sampling") => (
            json!(format!("{:?}", study.design.plan).to_lowercase()),
            "-",
        ),
        ("cam", "profile_error_order") => (json!(study.profile_error_order), "-"),
        ("sensitivity", "base_samples") => (json!(study.sobol_base_samples?), "-"),
        _ => return None,
    })
}

/// Whether the study file's `[section]` gives `key` (from the file as parsed).
fn file_has(study: &Study, section: &str, key: &str) -> Option<bool> {
    let sec = study.echo.get(section)?;
    Some(sec.get(key).is_some())
}

fn criterion_defaults(study: &Study, out: &mut Vec<DefaultInForce>) {
    let items = study.echo.get("criteria").and_then(|v| v.as_array());
    // A row of OTHER_KEYS may document several keys at once ("below / above, confidence,
    // camshaft_rpm" — "the limit, the confidence of the verdict, the speeds it applies
    // to"): the part of the text in the key's place.
    let doc = |key: &str| {
        schema::OTHER_KEYS
            .iter()
            .filter(|(sec, ..)| *sec == "criteria")
            .find_map(|(_, keys, _, _, d)| {
                let names: Vec<&str> = keys.split(", ").collect();
                let at = names
                    .iter()
                    .position(|n| n.split(" / ").any(|p| p.trim() == key))?;
                let parts: Vec<&str> = d.split(", ").collect();
                Some(if parts.len() == names.len() {
                    parts[at].to_string()
                } else {
                    d.to_string()
                })
            })
            .unwrap_or_default()
    };
    for (i, c) in study.criteria.iter().enumerate() {
        let given = |key: &str| {
            items
                .and_then(|a| a.get(i))
                .is_some_and(|t| t.get(key).is_some())
        };
        let mut push = |key: &str, value: serde_json::Value, effect: String| {
            out.push(DefaultInForce {
                key: format!("criteria[{}].{key}", c.name),
                value,
                unit: "-".into(),
                effect,
            });
        };
        if let (CriterionTarget::Quantile { quantile, .. }, false) = (&c.target, given("quantile"))
        {
            push("quantile", serde_json::json!(quantile), doc("quantile"));
        }
        if !given("confidence") {
            push(
                "confidence",
                serde_json::json!(c.confidence),
                format!("{} (from [study] confidence)", doc("confidence")),
            );
        }
        if !given("camshaft_rpm") && !given("engine_rpm") {
            push(
                "camshaft_rpm",
                serde_json::json!("every speed of the study"),
                doc("camshaft_rpm"),
            );
        }
    }
}

/// Every default in force for `study` run on `plans` (module contract), in schema order:
/// `[study]` keys, `[cam]` text keys, `[cam]`, each section of the topology, `[gas]`,
/// `[sensitivity]`, then each criterion's.
pub fn defaults_in_force(study: &Study, plans: &[SpeedPlan]) -> Vec<DefaultInForce> {
    let mut out = Vec::new();
    for (section, key, _ty, _default, doc) in schema::OTHER_KEYS {
        if !matches!(section, "study" | "cam" | "sensitivity") {
            continue;
        }
        // Keys of a section the study does not have are not in force.
        if file_has(study, section, key) != Some(false) {
            continue;
        }
        if let Some((value, unit)) = study_key_value(study, plans, section, key) {
            out.push(DefaultInForce {
                key: format!("{section}.{key}"),
                value,
                unit: unit.into(),
                effect: doc.to_string(),
            });
        }
    }
    numeric_defaults("cam", &schema::cam_section(), study, &mut out);
    for spec in study.topology.sections() {
        numeric_defaults(spec.name, &spec, study, &mut out);
    }
    numeric_defaults("gas", &schema::gas_section(), study, &mut out);
    criterion_defaults(study, &mut out);
    out
}
