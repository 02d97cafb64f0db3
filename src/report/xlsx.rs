//! `results.xlsx`: the run's results as a workbook, for the engineers who open them in a
//! spreadsheet — render, never compute.
//!
//! Contract: [`workbook`] writes, from a loaded run folder only (`summary.json` and
//! `variants.csv`), four sheets: `Criteria` (each criterion at each speed: verdict,
//! estimate, deciding bounds, limit, Ppk, out-of-spec share), `Statistics` (per speed and
//! metric: n, mean, sd, min, max and every quantile with its interval; events: count,
//! probability and its interval), `Tolerances` (as drawn and as sampled) and `Variants`
//! (`variants.csv` as numbers, a frozen header row, its first [`VARIANT_ROWS`] rows). Numbers stay numbers (non-finite
//! ones are left blank); the document's creation time is the run's finishing time, so
//! rendering a folder twice gives the same bytes. Written with `rust_xlsxwriter`.

use rust_xlsxwriter::{DocProperties, ExcelDateTime, Format, Workbook, Worksheet, XlsxError};

use std::path::Path;

use super::data::{RunFolder, SummaryFile};

/// Rows of `variants.csv` copied into the `Variants` sheet, at most.
pub const VARIANT_ROWS: usize = 50_000;

fn err(e: XlsxError) -> anyhow::Error {
    anyhow::anyhow!("results.xlsx: {e}")
}

/// A cell value: a number where finite, else blank.
fn number(ws: &mut Worksheet, row: u32, col: u16, x: Option<f64>) -> anyhow::Result<()> {
    if let Some(x) = x.filter(|x| x.is_finite()) {
        ws.write_number(row, col, x).map_err(err)?;
    }
    Ok(())
}

fn verdict_str(v: crate::stats::Verdict) -> &'static str {
    match v {
        crate::stats::Verdict::Pass => "PASS",
        crate::stats::Verdict::Fail => "FAIL",
        crate::stats::Verdict::Inconclusive => "INCONCLUSIVE",
    }
}

fn text(ws: &mut Worksheet, row: u32, col: u16, s: &str) -> anyhow::Result<()> {
    ws.write_string(row, col, s).map_err(err)?;
    Ok(())
}

fn header(ws: &mut Worksheet, names: &[&str], bold: &Format) -> anyhow::Result<()> {
    for (c, n) in names.iter().enumerate() {
        ws.write_string_with_format(0, c as u16, *n, bold)
            .map_err(err)?;
    }
    ws.set_freeze_panes(1, 0).map_err(err)?;
    Ok(())
}

/// The workbook of `f`, as bytes.
///
/// # Errors
/// A sheet the writer refuses (none expected).
pub fn workbook(f: &RunFolder) -> anyhow::Result<Vec<u8>> {
    build(f)?.save_to_buffer().map_err(err)
}

/// The workbook of `f` written into `path` as `super::write_atomic` writes a file (a
/// temporary name, synced, then renamed), zipped straight into the file rather than
/// held whole in memory first (about 0.5 KB a variants row).
///
/// # Errors
/// A sheet the writer refuses, or an I/O error naming the path.
pub fn write_workbook(f: &RunFolder, path: &Path) -> anyhow::Result<()> {
    let mut wb = build(f)?;
    super::write_atomic_with(path, |sink| wb.save_to_writer(sink))
}

/// The workbook of `f`: its properties, then its four sheets in order.
fn build(f: &RunFolder) -> anyhow::Result<Workbook> {
    let s = &f.summary;
    let mut wb = Workbook::new();
    wb.set_properties(&doc_properties(f));
    let bold = Format::new().set_bold();
    criteria_sheet(&mut wb, s, &bold)?;
    statistics_sheet(&mut wb, s, &bold)?;
    tolerances_sheet(&mut wb, s, &bold)?;
    variants_sheet(&mut wb, f, &bold)?;
    Ok(wb)
}

/// The document's properties: title, comment and the run's finishing time.
fn doc_properties(f: &RunFolder) -> DocProperties {
    let s = &f.summary;
    let props = DocProperties::new()
        .set_title(format!("valvetol results: {}", s.study_name))
        .set_comment(format!(
            "{} variants, seed {}, overall verdict {}",
            s.samples,
            s.seed,
            verdict_str(s.overall_verdict)
        ));
    // The run's own time, not the rendering's: a re-render writes the same bytes.
    let when = s
        .finished_at_utc
        .as_deref()
        .or(f.summary_mtime_utc.as_deref())
        .and_then(|t| ExcelDateTime::parse_from_str(t.trim_end_matches('Z')).ok())
        .unwrap_or_else(|| {
            ExcelDateTime::from_ymd(2000, 1, 1).unwrap_or_else(|_| ExcelDateTime::default())
        });
    props.set_creation_datetime(&when)
}

/// What a criterion judges, as the `judges` column writes it (`P(event)`, `P99.9 of m`).
fn criterion_judges(target: &crate::study::CriterionTarget) -> String {
    match target {
        crate::study::CriterionTarget::Probability { event } => format!("P({event})"),
        crate::study::CriterionTarget::Quantile { metric, quantile } => format!(
            "P{} of {metric}",
            crate::stats::quantile_key(*quantile)
                .trim_start_matches('p')
                .replace('_', ".")
        ),
    }
}

/// The `Criteria` sheet: each criterion at each speed.
fn criteria_sheet(wb: &mut Workbook, s: &SummaryFile, bold: &Format) -> anyhow::Result<()> {
    let ws = wb.add_worksheet();
    ws.set_name("Criteria").map_err(err)?;
    header(
        ws,
        &[
            "criterion",
            "judges",
            "camshaft_rpm",
            "engine_rpm",
            "verdict",
            "estimate",
            "bound_low",
            "bound_high",
            "limit",
            "below",
            "confidence",
            "ok_variants_excluded",
            "ppk",
            "out_of_spec_share",
            "out_of_spec_ci_low",
            "out_of_spec_ci_high",
            "samples_needed",
            "reason",
        ],
        bold,
    )?;
    let mut row = 1u32;
    for c in &s.criteria {
        let judges = criterion_judges(&c.criterion.target);
        for sp in &c.speeds {
            let j = &sp.judgement;
            text(ws, row, 0, &c.criterion.name)?;
            text(ws, row, 1, &judges)?;
            number(ws, row, 2, Some(sp.camshaft_rpm))?;
            number(ws, row, 3, Some(sp.engine_rpm))?;
            text(ws, row, 4, verdict_str(j.verdict))?;
            number(ws, row, 5, Some(j.estimate))?;
            number(ws, row, 6, j.bound_low)?;
            number(ws, row, 7, j.bound_high)?;
            number(ws, row, 8, Some(j.limit))?;
            ws.write_boolean(row, 9, c.criterion.below).map_err(err)?;
            number(ws, row, 10, Some(j.confidence))?;
            number(ws, row, 11, Some(sp.excluded as f64))?;
            number(ws, row, 12, sp.ppk)?;
            if let Some(o) = &sp.out_of_spec {
                number(ws, row, 13, Some(o.estimate))?;
                number(ws, row, 14, Some(o.ci_low))?;
                number(ws, row, 15, Some(o.ci_high))?;
            }
            number(ws, row, 16, j.samples_needed.map(|n| n as f64))?;
            text(
                ws,
                row,
                17,
                sp.reason.as_deref().or(c.reason.as_deref()).unwrap_or(""),
            )?;
            row += 1;
        }
    }
    ws.autofit();
    Ok(())
}

/// Every quantile level any metric was described at, in first-seen order.
fn quantile_levels(s: &SummaryFile) -> Vec<f64> {
    s.speeds
        .iter()
        .flat_map(|sp| sp.metrics.values())
        .filter_map(|m| m.describe.as_ref())
        .flat_map(|d| d.quantiles.iter().map(|q| q.p))
        .fold(Vec::new(), |mut v, p| {
            if !v.iter().any(|x: &f64| (x - p).abs() < 1e-12) {
                v.push(p);
            }
            v
        })
}

/// The `Statistics` sheet's column names: the fixed ones, then each quantile `levels`
/// with its interval.
fn statistics_columns(levels: &[f64]) -> Vec<String> {
    let mut names: Vec<String> = [
        "camshaft_rpm",
        "engine_rpm",
        "metric",
        "unit",
        "kind",
        "n",
        "mean",
        "sd",
        "min",
        "max",
        "events",
        "probability",
        "probability_ci_low",
        "probability_ci_high",
    ]
    .iter()
    .map(|x| x.to_string())
    .collect();
    for p in levels {
        let k = crate::stats::quantile_key(*p);
        names.push(k.clone());
        names.push(format!("{k}_ci_low"));
        names.push(format!("{k}_ci_high"));
    }
    names
}

/// The `Statistics` sheet: per speed and metric, its description or its event count.
fn statistics_sheet(wb: &mut Workbook, s: &SummaryFile, bold: &Format) -> anyhow::Result<()> {
    let ws = wb.add_worksheet();
    ws.set_name("Statistics").map_err(err)?;
    let levels = quantile_levels(s);
    let names = statistics_columns(&levels);
    let refs: Vec<&str> = names.iter().map(String::as_str).collect();
    header(ws, &refs, bold)?;
    let mut row = 1u32;
    for sp in &s.speeds {
        for (name, m) in &sp.metrics {
            number(ws, row, 0, Some(sp.camshaft_rpm))?;
            number(ws, row, 1, Some(sp.engine_rpm))?;
            text(ws, row, 2, name)?;
            text(ws, row, 3, &m.unit)?;
            text(ws, row, 4, &format!("{:?}", m.kind).to_lowercase())?;
            if let Some(d) = &m.describe {
                number(ws, row, 5, Some(d.n as f64))?;
                number(ws, row, 6, Some(d.mean))?;
                number(ws, row, 7, Some(d.sd))?;
                number(ws, row, 8, Some(d.min))?;
                number(ws, row, 9, Some(d.max))?;
                for q in &d.quantiles {
                    if let Some(i) = levels.iter().position(|p| (p - q.p).abs() < 1e-12) {
                        let c = 14 + 3 * i as u16;
                        number(ws, row, c, Some(q.value))?;
                        number(ws, row, c + 1, q.ci_low)?;
                        number(ws, row, c + 2, q.ci_high)?;
                    }
                }
            }
            if let Some(p) = &m.probability {
                number(ws, row, 5, Some(p.n as f64))?;
                number(ws, row, 10, Some(p.events as f64))?;
                number(ws, row, 11, Some(p.estimate))?;
                number(ws, row, 12, Some(p.ci_low))?;
                number(ws, row, 13, Some(p.ci_high))?;
            }
            row += 1;
        }
    }
    ws.autofit();
    Ok(())
}

/// The `Tolerances` sheet: each scattered parameter as drawn and as sampled.
fn tolerances_sheet(wb: &mut Workbook, s: &SummaryFile, bold: &Format) -> anyhow::Result<()> {
    let ws = wb.add_worksheet();
    ws.set_name("Tolerances").map_err(err)?;
    header(
        ws,
        &[
            "parameter",
            "unit",
            "as_drawn",
            "distribution",
            "nominal",
            "sampled_mean",
            "sampled_sd",
        ],
        bold,
    )?;
    for (i, t) in s.tolerances.iter().enumerate() {
        let row = 1 + i as u32;
        text(ws, row, 0, &t.parameter)?;
        text(ws, row, 1, &t.unit)?;
        text(ws, row, 2, &t.as_written)?;
        text(ws, row, 3, &t.description)?;
        number(ws, row, 4, t.nominal)?;
        number(ws, row, 5, t.sampled_mean)?;
        number(ws, row, 6, t.sampled_sd)?;
    }
    ws.autofit();
    Ok(())
}

/// The `Variants` sheet: the first [`VARIANT_ROWS`] rows of `variants.csv`.
fn variants_sheet(wb: &mut Workbook, f: &RunFolder, bold: &Format) -> anyhow::Result<()> {
    // Variants: numbers as numbers, the status as text; at most VARIANT_ROWS rows (the
    // whole table is variants.csv, which a spreadsheet of a large run could not hold).
    // The sheet is written in constant-memory mode: each row goes to a temporary file as
    // soon as the next is started (rows in order, inline strings), so that its cost does
    // not grow with the rows (cells held in memory cost about 8 KB a row of 45 columns,
    // more than the whole run holds per variant: `crate::pipeline::memory`).
    let ws = wb.add_worksheet_with_constant_memory();
    ws.set_name("Variants").map_err(err)?;
    let v = &f.variants;
    let cols: Vec<usize> = (0..v.header.len())
        .filter(|&c| v.header[c] != "status_detail")
        .collect();
    let refs: Vec<&str> = cols.iter().map(|&c| v.header[c].as_str()).collect();
    header(ws, &refs, bold)?;
    for (k, r) in v.rows().take(VARIANT_ROWS).enumerate() {
        let row = 1 + k as u32;
        for (col, &c) in cols.iter().enumerate() {
            if v.header[c] == "status" {
                text(ws, row, col as u16, r.status)?;
            } else {
                number(ws, row, col as u16, r.values.get(c).copied())?;
            }
        }
    }
    if v.len() > VARIANT_ROWS {
        text(
            ws,
            1 + VARIANT_ROWS as u32,
            0,
            &format!(
                "the first {VARIANT_ROWS} of {} rows; variants.csv holds them all",
                v.len()
            ),
        )?;
    }
    Ok(())
}
