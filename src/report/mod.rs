//! Output files of a run — render, never compute.
//!
//! Contract: [`write_run`] writes `variants.csv` and `summary.json`, each to a temporary
//! name in the output folder then renamed into place, `summary.json` last, so a folder
//! holding `summary.json` holds a finished run, and an interrupted write never leaves a
//! file that looks complete. [`finish_run`] then records the histories the report shows
//! (`traces/`, see [`traces`]) and calls [`write_reports`], which renders `report.html`,
//! `summary.md` and `criteria.xml` from the folder's files alone — the same path
//! `valvetol report DIR` takes, so a re-render is identical to the first render.

use std::io::Write;
use std::path::Path;

use serde_json::json;

use crate::analysis::Summary;
use crate::runner::RunOutput;

pub mod charts;
pub mod data;
pub mod html;
pub mod junit;
pub mod markdown;
pub mod traces;

/// Format of `summary.json` (bumped when a field changes meaning).
pub const SUMMARY_FORMAT: u32 = 1;

/// Writes `path` atomically: temporary file in the same folder, then rename.
///
/// # Errors
/// Any I/O error, with the path.
pub fn write_atomic(path: &Path, bytes: &[u8]) -> anyhow::Result<()> {
    let tmp = path.with_extension(format!(
        "{}.partial",
        path.extension().and_then(|e| e.to_str()).unwrap_or("out")
    ));
    {
        let mut f = std::fs::File::create(&tmp)
            .map_err(|e| anyhow::anyhow!("cannot create {}: {e}", tmp.display()))?;
        f.write_all(bytes)
            .map_err(|e| anyhow::anyhow!("cannot write {}: {e}", tmp.display()))?;
        f.sync_all().ok();
    }
    std::fs::rename(&tmp, path).map_err(|e| {
        anyhow::anyhow!("cannot rename {} to {}: {e}", tmp.display(), path.display())
    })?;
    Ok(())
}

fn fmt(x: f64) -> String {
    if x.is_finite() {
        // Shortest representation that reads back to the same f64: deterministic.
        format!("{x}")
    } else if x.is_nan() {
        String::new()
    } else if x > 0.0 {
        "inf".into()
    } else {
        "-inf".into()
    }
}

/// Column names of `variants.csv`.
pub fn csv_header(out: &RunOutput) -> Vec<String> {
    let mut h = vec![
        "variant".to_string(),
        "camshaft_rpm".into(),
        "engine_rpm".into(),
    ];
    h.extend(out.tolerances.iter().map(|t| t.path.clone()));
    if has_phases(out) {
        h.push("cam.eccentricity_phase_deg".into());
        h.push("cam.profile_phase_deg".into());
    }
    h.extend(out.model.layout.metrics.iter().map(|m| m.name.clone()));
    h.push("status".into());
    h.push("status_detail".into());
    if out.study.design.rare_event.is_some() {
        h.push("weight".into());
    }
    h
}

fn has_phases(out: &RunOutput) -> bool {
    ["eccentricity_um", "profile_tolerance_um"].iter().any(|k| {
        out.study
            .entry("cam", k)
            .is_some_and(|e| !(e.param.is_fixed() && e.param.nominal() == 0.0))
    })
}

/// `variants.csv`: one row per variant and speed, variant-major (so the first rows of a
/// run with fewer samples are the same rows).
pub fn variants_csv(out: &RunOutput) -> anyhow::Result<Vec<u8>> {
    let mut w = csv::Writer::from_writer(Vec::new());
    w.write_record(csv_header(out))?;
    let phases = has_phases(out);
    for (vi, v) in out.variants.iter().enumerate() {
        for (si, plan) in out.plans.iter().enumerate() {
            let r = &out.results[si][vi];
            let mut row = vec![
                v.draw.index.to_string(),
                fmt(plan.camshaft_rpm),
                fmt(2.0 * plan.camshaft_rpm),
            ];
            row.extend(v.draw.values.iter().map(|x| fmt(*x)));
            if phases {
                row.push(fmt(v.draw.eccentricity_phase.to_degrees()));
                row.push(fmt(v.draw.profile_phase.to_degrees()));
            }
            row.extend(r.metrics.iter().map(|x| fmt(*x)));
            row.push(r.status.as_str().into());
            row.push(v.setup_error.clone().unwrap_or_default());
            if out.study.design.rare_event.is_some() {
                // Likelihood ratio f/g: what the row counts for under the tolerances.
                row.push(fmt(v.draw.weight));
            }
            w.write_record(&row)?;
        }
    }
    w.into_inner().map_err(|e| anyhow::anyhow!("csv: {e}"))
}

/// `summary.json` as a value.
pub fn summary_json(out: &RunOutput, summary: &Summary, command: &str) -> serde_json::Value {
    let model = &out.model;
    let mut v = json!({
        "format": SUMMARY_FORMAT,
        "valvetol_version": env!("CARGO_PKG_VERSION"),
        "study_name": out.study.name,
        "study_file": out.study.file.display().to_string(),
        "command": command,
        "study": out.study.echo,
        "backend": out.backend,
        "device": out.device,
        "samples": out.study.samples,
        "seed": out.study.seed,
        "sampling": crate::sampling::Sampler::new(&out.study, &out.tolerances).describe(&out.study),
        "run_time_s": out.run_time_s,
        "warnings": out.warnings,
        "integration": {
            "method": "classical RK4, fixed step, deviations from the kinematic motion",
            "precision": match out.backend.as_str() {
                "cpu" => "f64",
                "gpu" => "f32",
                _ => "f32 on the GPU, f64 on the CPU after the fall-back",
            },
            "revolutions": out.study.revolutions,
            "settling_revolutions": out.study.settling_revolutions,
            "highest_natural_frequency_hz": model.highest_frequency_hz(),
            "event_threshold_mm": model.geometry.event_threshold * 1e3,
        },
        "model": {
            "topology": model.nominal.topology,
            "coordinates": model.nominal.coordinates,
            "natural_frequencies_hz": model.modes.iter().map(|m| m.frequency_hz).collect::<Vec<_>>(),
            "equilibrium_forces_n": model.nominal.elements.iter().zip(&model.equilibrium.forces)
                .map(|(e, f)| (e.name.clone(), *f)).collect::<std::collections::BTreeMap<_, _>>(),
        },
        "tolerances": out.tolerances.iter().map(|t| json!({
            "parameter": t.path,
            "unit": t.spec.unit,
            "distribution": t.param,
            "description": t.param.describe(t.spec.unit),
            "nominal": t.param.nominal(),
            "sampled_mean": mean(out.variants.iter().map(|v| v.draw.values[idx(out, &t.path)])),
            "sampled_sd": sd(out.variants.iter().map(|v| v.draw.values[idx(out, &t.path)])),
        })).collect::<Vec<_>>(),
        "metrics": model.layout.metrics,
        "speeds": summary.speeds,
        "criteria": summary.criteria,
        "overall_verdict": summary.overall_verdict,
        "jump_speed": summary.jump_speed,
        "discretisation": summary.discretisation,
        "defaults_in_force": summary.defaults_in_force,
    });
    if let Some(r) = &out.rounds {
        v["sampling_rounds"] = serde_json::to_value(r).unwrap_or_default();
    }
    v
}

fn idx(out: &RunOutput, path: &str) -> usize {
    out.tolerances
        .iter()
        .position(|t| t.path == path)
        .unwrap_or(0)
}

fn mean(it: impl Iterator<Item = f64>) -> f64 {
    let v: Vec<f64> = it.collect();
    v.iter().sum::<f64>() / v.len().max(1) as f64
}

fn sd(it: impl Iterator<Item = f64>) -> f64 {
    let v: Vec<f64> = it.collect();
    if v.len() < 2 {
        return 0.0;
    }
    let m = v.iter().sum::<f64>() / v.len() as f64;
    (v.iter().map(|x| (x - m) * (x - m)).sum::<f64>() / (v.len() - 1) as f64).sqrt()
}

/// Writes `variants.csv` and `summary.json` into `dir` (created if missing).
///
/// # Errors
/// I/O errors, naming the path.
pub fn write_run(
    out: &RunOutput,
    summary: &Summary,
    dir: &Path,
    command: &str,
) -> anyhow::Result<()> {
    write_run_with(out, summary, dir, command, serde_json::Map::new())
}

/// [`write_run`] with `extra` top-level fields in `summary.json` (a merge's `shards`).
///
/// # Errors
/// I/O errors, naming the path.
pub fn write_run_with(
    out: &RunOutput,
    summary: &Summary,
    dir: &Path,
    command: &str,
    extra: serde_json::Map<String, serde_json::Value>,
) -> anyhow::Result<()> {
    std::fs::create_dir_all(dir)
        .map_err(|e| anyhow::anyhow!("cannot create {}: {e}", dir.display()))?;
    write_atomic(&dir.join("variants.csv"), &variants_csv(out)?)?;
    let mut value = summary_json(out, summary, command);
    for (k, v) in extra {
        value[k] = v;
    }
    value["finished_at_utc"] = serde_json::Value::String(utc_string(std::time::SystemTime::now()));
    let json = serde_json::to_vec_pretty(&value)?;
    write_atomic(&dir.join("summary.json"), &json)?;
    Ok(())
}

/// A time as ISO 8601 UTC, to the second (`2025-01-31T12:00:00Z`).
pub fn utc_string(t: std::time::SystemTime) -> String {
    let secs = t
        .duration_since(std::time::UNIX_EPOCH)
        .map_or(0, |d| d.as_secs()) as i64;
    let (days, rem) = (secs.div_euclid(86_400), secs.rem_euclid(86_400));
    // Civil date from days since 1970-01-01 (H. Hinnant, "chrono-compatible low-level
    // date algorithms", days_from_civil inverse).
    let z = days + 719_468;
    let era = z.div_euclid(146_097);
    let doe = z.rem_euclid(146_097);
    let yoe = (doe - doe / 1460 + doe / 36_524 - doe / 146_096) / 365;
    let doy = doe - (365 * yoe + yoe / 4 - yoe / 100);
    let mp = (5 * doy + 2) / 153;
    let d = doy - (153 * mp + 2) / 5 + 1;
    let m = if mp < 10 { mp + 3 } else { mp - 9 };
    let y = yoe + era * 400 + i64::from(m <= 2);
    format!(
        "{y:04}-{m:02}-{d:02}T{:02}:{:02}:{:02}Z",
        rem / 3600,
        (rem / 60) % 60,
        rem % 60
    )
}

/// Renders `report.html`, `summary.md` and `criteria.xml` into `dir` from its
/// `summary.json`, `variants.csv` and `traces/` (no re-run); returns the paths written.
///
/// # Errors
/// A missing or malformed input file (named), or an I/O error.
pub fn write_reports(dir: &Path) -> anyhow::Result<Vec<std::path::PathBuf>> {
    let folder = data::RunFolder::load(dir)?;
    let now = utc_string(std::time::SystemTime::now());
    let page = html::render(&folder, &now)?;
    let md = markdown::render(&folder);
    let xml = junit::render(&folder);
    let mut written = Vec::new();
    for (name, bytes) in [
        ("summary.md", md.as_bytes()),
        ("criteria.xml", xml.as_bytes()),
        ("report.html", page.as_bytes()),
    ] {
        let p = dir.join(name);
        write_atomic(&p, bytes)?;
        written.push(p);
    }
    Ok(written)
}

/// After [`write_run`]: records the report's time histories into `dir/traces/` and
/// renders the reports; returns the report paths.
///
/// # Errors
/// A trace that cannot be recorded, or what [`write_reports`] reports.
pub fn finish_run(out: &RunOutput, dir: &Path) -> anyhow::Result<Vec<std::path::PathBuf>> {
    traces::write_traces(out, dir)?;
    write_reports(dir)
}
