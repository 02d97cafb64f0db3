//! Output files of a run: `variants.csv` and `summary.json` — render, never compute.
//!
//! Contract: [`write_run`] writes each file to a temporary name in the output folder and
//! renames it into place, `summary.json` last, so a folder holding `summary.json` holds a
//! finished run, and an interrupted write never leaves a file that looks complete.

use std::io::Write;
use std::path::Path;

use serde_json::json;

use crate::analysis::Summary;
use crate::runner::RunOutput;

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
            w.write_record(&row)?;
        }
    }
    Ok(w.into_inner().map_err(|e| anyhow::anyhow!("csv: {e}"))?)
}

/// `summary.json` as a value.
pub fn summary_json(out: &RunOutput, summary: &Summary, command: &str) -> serde_json::Value {
    let model = &out.model;
    json!({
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
        "run_time_s": out.run_time_s,
        "integration": {
            "method": "classical RK4, fixed step, deviations from the kinematic motion",
            "precision": if out.backend == "cpu" { "f64" } else { "f32" },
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
    })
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
    std::fs::create_dir_all(dir)
        .map_err(|e| anyhow::anyhow!("cannot create {}: {e}", dir.display()))?;
    write_atomic(&dir.join("variants.csv"), &variants_csv(out)?)?;
    let json = serde_json::to_vec_pretty(&summary_json(out, summary, command))?;
    write_atomic(&dir.join("summary.json"), &json)?;
    Ok(())
}
