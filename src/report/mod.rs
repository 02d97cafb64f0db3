//! Output files of a run — render, never compute.
//!
//! Contract: [`write_run`] writes a finished run into its output folder in an order that
//! makes `summary.json` the proof that everything is there: `variants.csv`, the time
//! histories the run recorded (`traces/`, see [`crate::pipeline::histories`]),
//! `summary.json` under a staged name ([`STAGED_SUMMARY`]), the reports rendered from
//! those (`report.html`, `summary.md`, `criteria.xml`, the workbook `results.xlsx`, by
//! [`write_reports`]; the histories handed over in memory, not read back), and last the
//! rename of the staged summary to `summary.json`. Each file goes to a temporary name and
//! is renamed into place; a write that fails (a full disk) removes its temporary. A
//! folder holding `summary.json` therefore holds a finished run, and a run killed at any
//! point before that rename keeps its `partial/` chunks (the caller removes them only
//! after [`write_run`] returns), so `--resume` writes the whole set again.
//!
//! `summary.json` records `variants_csv`: the row count and the SHA-256 of
//! `variants.csv`. [`write_reports`] — also what `valvetol report DIR` runs — checks them,
//! and that the overall verdict and each criterion's verdict follow from the per-speed
//! verdicts recorded, and refuses a folder where they do not (a file cut, edited or taken
//! from another run), naming the file. A re-render is identical to the first render
//! (the workbook's creation time aside). Rendering integrates nothing and computes no
//! statistic: a folder renders on a machine that could not run its study.

use std::io::Write;
use std::path::Path;

use serde_json::json;

use crate::analysis::Summary;
use crate::runner::RunOutput;

pub mod charts;
pub mod compare;
pub mod data;
pub mod html;
pub mod junit;
pub mod markdown;
pub mod traces;
pub mod xlsx;

pub use crate::analysis::SUMMARY_FORMAT;

// The run folder's file helpers live with the output folder (the pipeline writes them
// too); the report uses them from there.
pub use crate::pipeline::outdir::{utc_string, write_atomic, write_atomic_with, STAGED_SUMMARY};

/// A number of `variants.csv`: the shortest text that reads back to the same f64 —
/// positional (`0.25`, `4000`) for magnitudes from 1e-5 to below 1e16, where that is
/// also short, and scientific (`1e300`, `3.5e-9`) outside, where positional notation
/// would take up to 300 digits; empty for NaN, `inf`/`-inf`. Deterministic, so a merge of
/// shards writes the single run's bytes.
pub fn fmt(x: f64) -> String {
    if x.is_finite() {
        let a = x.abs();
        if a == 0.0 || (1e-5..1e16).contains(&a) {
            format!("{x}")
        } else {
            format!("{x:e}")
        }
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
    h.extend(out.layout.metrics.iter().map(|m| m.name.clone()));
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
    let mut bytes = Vec::new();
    write_variants_csv(out, &mut bytes)?;
    Ok(bytes)
}

/// [`variants_csv`] written row by row into `sink` (a run's file, through
/// [`CsvRecordWriter`]), never held whole in memory; returns the data rows written.
///
/// # Errors
/// The sink's I/O errors.
pub fn write_variants_csv<W: Write>(out: &RunOutput, sink: W) -> anyhow::Result<u64> {
    let mut rows = 0u64;
    let mut w = csv::Writer::from_writer(sink);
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
            if r.status == crate::metrics::Status::Ok {
                row.extend(r.metrics.iter().map(|x| fmt(*x)));
            } else {
                // A variant that diverged or was not set up has no metrics.
                row.extend(r.metrics.iter().map(|_| String::new()));
            }
            row.push(r.status.as_str().into());
            row.push(v.setup_error.clone().unwrap_or_else(|| {
                match r.status {
                    crate::metrics::Status::Ok => {
                        crate::metrics::following_detail(&out.layout, &r.metrics)
                            .unwrap_or_default()
                    }
                    crate::metrics::Status::Diverged => {
                        // The network is set up again for the (few) diverged rows only.
                        crate::integrate::divergence_detail(r, &out.prepared(vi).network, plan)
                    }
                    crate::metrics::Status::Failed => String::new(),
                }
            }));
            if out.study.design.rare_event.is_some() {
                // Likelihood ratio f/g: what the row counts for under the tolerances.
                row.push(fmt(v.draw.weight));
            }
            w.write_record(&row)?;
            rows += 1;
        }
    }
    w.flush()?;
    Ok(rows)
}

/// A sink that passes bytes on and keeps their SHA-256 ([`sha256_hex`]): the
/// `variants_csv` record of a file written a row at a time.
pub struct CsvRecordWriter<W: Write> {
    inner: W,
    hash: sha2::Sha256,
}

impl<W: Write> CsvRecordWriter<W> {
    /// Wraps `inner`.
    pub fn new(inner: W) -> Self {
        use sha2::Digest;
        CsvRecordWriter {
            inner,
            hash: sha2::Sha256::new(),
        }
    }

    /// The SHA-256 of everything written, hexadecimal, and the sink.
    pub fn finish(self) -> (String, W) {
        use sha2::Digest;
        (hex(&self.hash.finalize()), self.inner)
    }
}

impl<W: Write> Write for CsvRecordWriter<W> {
    fn write(&mut self, buf: &[u8]) -> std::io::Result<usize> {
        use sha2::Digest;
        let n = self.inner.write(buf)?;
        self.hash.update(&buf[..n]);
        Ok(n)
    }
    fn flush(&mut self) -> std::io::Result<()> {
        self.inner.flush()
    }
}

/// Writes `variants.csv` into `path` as [`write_atomic`] writes a file (a temporary name,
/// synced, then renamed), a row at a time; returns its `variants_csv` record.
fn write_variants_file(out: &RunOutput, path: &Path) -> anyhow::Result<serde_json::Value> {
    crate::pipeline::outdir::write_atomic_with(path, |buffered| -> anyhow::Result<_> {
        let mut sink = CsvRecordWriter::new(buffered);
        let rows = write_variants_csv(out, &mut sink)?;
        let (sha256, _) = sink.finish();
        Ok(json!({ "rows": rows, "sha256": sha256 }))
    })
}

/// `summary.json` as a value: [`crate::analysis::SummaryFile`] of the run, without the
/// `variants_csv` record and finishing time the writer adds.
pub fn summary_json(out: &RunOutput, summary: &Summary, command: &str) -> serde_json::Value {
    let file = crate::analysis::SummaryFile::new(out, summary.clone(), command);
    serde_json::to_value(&file).unwrap_or_default()
}

/// Writes a finished run into `dir` (created if missing): `variants.csv`, `traces/` (the
/// time histories the run recorded, [`crate::pipeline::histories::record`]), the reports
/// rendered with those histories as they are in memory, and, last, `summary.json` (see
/// the module contract).
///
/// # Errors
/// I/O errors, naming the path;
/// [`crate::interrupt::Interrupted`] when a signal asked the run to stop (checked between
/// the files).
pub fn write_run(
    out: &RunOutput,
    summary: &Summary,
    histories: &crate::pipeline::histories::Histories,
    dir: &Path,
    command: &str,
) -> anyhow::Result<()> {
    write_run_with(
        out,
        summary,
        histories,
        dir,
        command,
        serde_json::Map::new(),
    )
}

/// [`write_run`] with `extra` top-level fields in `summary.json` (a merge's `shards`).
///
/// # Errors
/// As [`write_run`].
pub fn write_run_with(
    out: &RunOutput,
    summary: &Summary,
    histories: &crate::pipeline::histories::Histories,
    dir: &Path,
    command: &str,
    extra: serde_json::Map<String, serde_json::Value>,
) -> anyhow::Result<()> {
    std::fs::create_dir_all(dir)
        .map_err(|e| anyhow::anyhow!("cannot create {}: {e}", dir.display()))?;
    // While the files are rewritten the folder must not look finished (a `--force` run
    // over an old one; the caller removes it too).
    remove_if_present(&dir.join("summary.json"))?;
    let csv = crate::pipeline::timing::phase("report: variants.csv");
    let csv_record = write_variants_file(out, &dir.join("variants.csv"))?;
    drop(csv);
    crate::interrupt::check()?;
    // Histories of an earlier run in this folder (trace CSVs of an older valvetol too)
    // must not be read as this run's.
    remove_old_traces(dir)?;
    let traces = crate::pipeline::timing::phase("report: traces");
    histories.write(dir)?;
    drop(traces);
    crate::interrupt::check()?;
    let mut value = summary_json(out, summary, command);
    for (k, v) in extra {
        value[k] = v;
    }
    value["variants_csv"] = csv_record;
    value["finished_at_utc"] = serde_json::Value::String(utc_string(std::time::SystemTime::now()));
    let json = serde_json::to_vec_pretty(&value)?;
    let staged = dir.join(STAGED_SUMMARY);
    write_atomic(&staged, &json)?;
    render_reports(dir, &staged, Some(histories.clone()))?;
    crate::interrupt::check()?;
    let done = dir.join("summary.json");
    std::fs::rename(&staged, &done).map_err(|e| {
        anyhow::anyhow!(
            "cannot rename {} to {}: {e}",
            staged.display(),
            done.display()
        )
    })?;
    Ok(())
}

/// Removes what an earlier run recorded in `dir/traces/`: the histories' two files and
/// the trace CSVs an older valvetol listed in its `index.json`.
fn remove_old_traces(dir: &Path) -> anyhow::Result<()> {
    let tdir = dir.join("traces");
    let ip = tdir.join("index.json");
    if let Ok(old) = std::fs::read_to_string(&ip) {
        if let Ok(v) = serde_json::from_str::<serde_json::Value>(&old) {
            for t in v["traces"].as_array().into_iter().flatten() {
                if let Some(f) = t["file"].as_str() {
                    if !f.contains('/') && !f.contains('\\') && f.ends_with(".csv") {
                        remove_if_present(&tdir.join(f))?;
                    }
                }
            }
        }
    }
    remove_if_present(&ip)?;
    remove_if_present(&tdir.join("series.f32"))
}

fn remove_if_present(p: &Path) -> anyhow::Result<()> {
    match std::fs::remove_file(p) {
        Ok(()) => Ok(()),
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => Ok(()),
        Err(e) => Err(anyhow::anyhow!("cannot remove {}: {e}", p.display())),
    }
}

/// `summary.json`'s `variants_csv` of the file at `path`, read a block at a time: its
/// data rows (its CSV records after the header; a record that does not parse counts as
/// one: the hash decides anyway) and its SHA-256.
fn file_record(path: &Path) -> std::io::Result<(u64, String)> {
    struct Hashing<R> {
        inner: R,
        hash: sha2::Sha256,
    }
    impl<R: std::io::Read> std::io::Read for Hashing<R> {
        fn read(&mut self, buf: &mut [u8]) -> std::io::Result<usize> {
            use sha2::Digest;
            let n = self.inner.read(buf)?;
            self.hash.update(&buf[..n]);
            Ok(n)
        }
    }
    use sha2::Digest;
    let mut reader = Hashing {
        inner: std::fs::File::open(path)?,
        hash: sha2::Sha256::new(),
    };
    let mut records = csv::Reader::from_reader(&mut reader);
    let rows = records.records().count() as u64;
    drop(records);
    // The reader stops at the last record; whatever follows is hashed too.
    std::io::copy(&mut reader, &mut std::io::sink())?;
    Ok((rows, hex(&reader.hash.finalize())))
}

/// Bytes in lower-case hexadecimal.
fn hex(bytes: &[u8]) -> String {
    bytes.iter().map(|b| format!("{b:02x}")).collect()
}

/// SHA-256 of `bytes` in hexadecimal, as `sha256sum` prints it: a user can check a
/// `variants.csv` against its summary by hand. A cryptographic hash rather than a CRC
/// because the file it guards may be swapped for another run's on purpose as well as by
/// mistake.
pub fn sha256_hex(bytes: &[u8]) -> String {
    use sha2::Digest;
    hex(&sha2::Sha256::digest(bytes))
}

/// Renders `report.html`, `summary.md`, `criteria.xml` and `results.xlsx` into `dir` from its
/// `summary.json`, `variants.csv` and `traces/` (no re-run); returns the paths written.
///
/// # Errors
/// A missing, malformed or inconsistent input file (named, see [`verify_folder`]), or an
/// I/O error.
pub fn write_reports(dir: &Path) -> anyhow::Result<Vec<std::path::PathBuf>> {
    let sp = dir.join("summary.json");
    if !sp.exists()
        && (dir.join(STAGED_SUMMARY).exists() || dir.join("partial").join("manifest.json").exists())
    {
        anyhow::bail!(
            "{}: no summary.json: the run was stopped while its files were written; finish it with `valvetol run … --resume`",
            dir.display()
        );
    }
    render_reports(dir, &sp, None)
}

fn render_reports(
    dir: &Path,
    summary: &Path,
    histories: Option<crate::pipeline::histories::Histories>,
) -> anyhow::Result<Vec<std::path::PathBuf>> {
    let loading = crate::pipeline::timing::phase("report: verify and load");
    verify_folder(dir, summary)?;
    let folder = data::RunFolder::load_with_summary(dir, summary, histories)?;
    drop(loading);
    let now = utc_string(std::time::SystemTime::now());
    let rendering = crate::pipeline::timing::phase("report: report.html");
    let page = html::render(&folder, &now)?;
    drop(rendering);
    let md = markdown::render(&folder);
    let xml = junit::render(&folder);
    let mut written = Vec::new();
    for (name, bytes) in [
        ("summary.md", md.as_bytes()),
        ("criteria.xml", xml.as_bytes()),
    ] {
        let p = dir.join(name);
        write_atomic(&p, bytes)?;
        written.push(p);
    }
    let p = dir.join("results.xlsx");
    let workbook = crate::pipeline::timing::phase("report: results.xlsx");
    xlsx::write_workbook(&folder, &p)?;
    drop(workbook);
    written.push(p);
    let p = dir.join("report.html");
    write_atomic(&p, page.as_bytes())?;
    written.push(p);
    Ok(written)
}

/// Checks that a run folder's files belong together before anything is rendered from
/// them: `variants.csv` has the rows and the SHA-256 that `summary` records, and the
/// overall verdict and each criterion's verdict are those that follow from the per-speed
/// verdicts (FAIL if any is FAIL, else INCONCLUSIVE if any is — or if there is no
/// criterion at all, for the overall verdict — else PASS).
///
/// # Errors
/// Naming the file and what does not match.
pub fn verify_folder(dir: &Path, summary: &Path) -> anyhow::Result<()> {
    let text = std::fs::read_to_string(summary).map_err(|e| {
        anyhow::anyhow!(
            "cannot read {}: {e} (is this a run folder?)",
            summary.display()
        )
    })?;
    let v: serde_json::Value =
        serde_json::from_str(&text).map_err(|e| anyhow::anyhow!("{}: {e}", summary.display()))?;
    let vp = dir.join("variants.csv");
    let rec = &v["variants_csv"];
    let (Some(rows), Some(sha)) = (rec["rows"].as_u64(), rec["sha256"].as_str()) else {
        anyhow::bail!(
            "{}: no variants_csv record (rows and sha256 of variants.csv), so {} cannot be checked against it: a summary.json written by an older valvetol, or edited; rerun the study",
            summary.display(),
            vp.display()
        );
    };
    let (found_rows, found_sha) =
        file_record(&vp).map_err(|e| anyhow::anyhow!("cannot read {}: {e}", vp.display()))?;
    if found_rows != rows || found_sha != sha {
        anyhow::bail!(
            "{} does not belong to {}: it has {found_rows} rows and SHA-256 {found_sha}, the summary was made from {rows} rows with SHA-256 {sha} (the file was cut, edited or copied from another run): restore the run's variants.csv or rerun the study",
            vp.display(),
            summary.display()
        );
    }
    let verdict = |x: &serde_json::Value| x.as_str().unwrap_or("").to_string();
    let combine = |verdicts: &[String], none: &str| -> String {
        if verdicts.iter().any(|x| x == "FAIL") {
            "FAIL".into()
        } else if verdicts.is_empty() || verdicts.iter().any(|x| x == "INCONCLUSIVE") {
            none.into()
        } else {
            "PASS".into()
        }
    };
    let criteria = v["criteria"].as_array().cloned().unwrap_or_default();
    let mut overall = Vec::new();
    for c in &criteria {
        let speeds: Vec<String> = c["speeds"]
            .as_array()
            .map(|a| a.iter().map(|s| verdict(&s["verdict"])).collect())
            .unwrap_or_default();
        let recorded = verdict(&c["verdict"]);
        let derived = combine(&speeds, "INCONCLUSIVE");
        if recorded != derived {
            anyhow::bail!(
                "{}: criterion {:?} says {recorded}, but its per-speed verdicts ({}) make it {derived}: the file was edited; rerun the study or restore its summary.json",
                summary.display(),
                c["name"].as_str().unwrap_or("?"),
                speeds.join(", ")
            );
        }
        overall.push(recorded);
    }
    let recorded = verdict(&v["overall_verdict"]);
    let derived = combine(&overall, "INCONCLUSIVE");
    if recorded != derived {
        anyhow::bail!(
            "{}: overall_verdict says {recorded}, but its criteria ({}) make it {derived}: the file was edited; rerun the study or restore its summary.json",
            summary.display(),
            if overall.is_empty() {
                "none".to_string()
            } else {
                overall.join(", ")
            }
        );
    }
    Ok(())
}
