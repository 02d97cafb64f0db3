//! What the rendered reports read back from an output folder: `summary.json`,
//! `variants.csv` and `traces/` (the time histories the run recorded, see
//! [`crate::pipeline::histories`]).
//!
//! Contract: [`RunFolder::load`] parses the files written by [`super::write_run`] into
//! plain structs; nothing is recomputed. Numbers that
//! `summary.json` writes as `null` (non-finite values) read as `None`. A missing
//! `traces/` folder is not an error: the report says the histories were not recorded.

use std::path::{Path, PathBuf};

pub use crate::analysis::{
    CoordinateInfo, CriterionAtSpeed as CriterionSpeed, CriterionResult as CriterionInfo,
    InputSensitivity, IntegrationInfo, MetricInfo, MetricSensitivity as Sensitivity,
    MetricSobol as SobolStats, MetricSummary as MetricStats, ModelInfo, SpeedSummary as SpeedStats,
    SummaryFile, ToleranceInfo,
};
use crate::metrics::MetricKind;
pub use crate::pipeline::histories::{Histories, SpeedHistories, TrainHistory, TrainRole};
use crate::stats::{QuantileEstimate, Verdict};
use crate::study::CriterionTarget;

/// The reading side of a metric's statistics.
impl MetricStats {
    /// The quantile at level `p` (None for an event or without data).
    pub fn quantile(&self, p: f64) -> Option<&QuantileEstimate> {
        self.describe
            .as_ref()?
            .quantiles
            .iter()
            .find(|q| (q.p - p).abs() < 1e-9)
    }

    /// Ok variants with a finite value (0 for an event or without data).
    pub fn n(&self) -> usize {
        self.describe.as_ref().map_or(0, |d| d.n)
    }

    /// Mean, where there are data.
    pub fn mean(&self) -> Option<f64> {
        self.describe.as_ref().map(|d| d.mean)
    }

    /// Sample standard deviation.
    pub fn sd(&self) -> Option<f64> {
        self.describe.as_ref().map(|d| d.sd)
    }

    /// Smallest value.
    pub fn min(&self) -> Option<f64> {
        self.describe.as_ref().map(|d| d.min)
    }

    /// Largest value.
    pub fn max(&self) -> Option<f64> {
        self.describe.as_ref().map(|d| d.max)
    }

    /// The value of the quantile at level `p` where finite.
    pub fn q(&self, p: f64) -> Option<f64> {
        self.quantile(p).map(|q| q.value).filter(|v| v.is_finite())
    }
}

impl CriterionSpeed {
    /// Point estimate, where finite.
    pub fn estimate(&self) -> Option<f64> {
        Some(self.judgement.estimate).filter(|v| v.is_finite())
    }

    /// One-sided lower bound.
    pub fn bound_low(&self) -> Option<f64> {
        self.judgement.bound_low
    }

    /// One-sided upper bound.
    pub fn bound_high(&self) -> Option<f64> {
        self.judgement.bound_high
    }

    /// The verdict at this speed.
    pub fn verdict(&self) -> Verdict {
        self.judgement.verdict
    }
}

impl SobolStats {
    /// Rows `(parameter, indices)`, largest total first.
    pub fn rows_by_total(&self) -> Vec<(&str, &crate::stats::SobolIndex)> {
        let mut v: Vec<(&str, &crate::stats::SobolIndex)> = self
            .parameters
            .iter()
            .map(String::as_str)
            .zip(&self.indices.inputs)
            .collect();
        v.sort_by(|a, b| {
            let t = |x: f64| if x.is_finite() { x } else { f64::NEG_INFINITY };
            t(b.1.total).total_cmp(&t(a.1.total))
        });
        v
    }
}

/// A finite number, else None (what a table shows as "—").
pub fn fin(x: f64) -> Option<f64> {
    Some(x).filter(|v| v.is_finite())
}

/// The judged metric of a criterion and whether it is a probability.
pub fn judged_metric(c: &CriterionInfo) -> (&str, bool) {
    match &c.criterion.target {
        CriterionTarget::Probability { event } => (event, true),
        CriterionTarget::Quantile { metric, .. } => (metric, false),
    }
}

impl CriterionInfo {
    /// The judgement at the deciding speed (else the first).
    pub fn deciding(&self) -> Option<&CriterionSpeed> {
        Some(self.worst_camshaft_rpm)
            .filter(|w| w.is_finite())
            .and_then(|w| {
                self.speeds
                    .iter()
                    .find(|s| (s.camshaft_rpm - w).abs() < 1e-9)
            })
            .or_else(|| self.speeds.first())
    }

    /// The judged metric's name.
    pub fn metric_name(&self) -> &str {
        judged_metric(self).0
    }

    /// True for a probability criterion.
    pub fn is_probability(&self) -> bool {
        judged_metric(self).1
    }

    /// The quantile level of a quantile criterion.
    pub fn quantile_level(&self) -> Option<f64> {
        match self.criterion.target {
            CriterionTarget::Quantile { quantile, .. } => Some(quantile),
            CriterionTarget::Probability { .. } => None,
        }
    }
}

/// A verdict as written (`PASS`, `FAIL`, `INCONCLUSIVE`).
pub fn verdict_word(v: Verdict) -> &'static str {
    match v {
        Verdict::Pass => "PASS",
        Verdict::Fail => "FAIL",
        Verdict::Inconclusive => "INCONCLUSIVE",
    }
}

/// True for an event metric.
pub fn is_event(m: &MetricInfo) -> bool {
    m.kind == MetricKind::Event
}

impl SummaryFile {
    /// How the sample was reached, in words, when it was not one fixed run: the rounds of
    /// `samples = "auto"` and why they stopped, the shards merged.
    pub fn sampling_note(&self) -> Option<String> {
        let mut parts = Vec::new();
        if let Some(p) = &self.sampling {
            match p["plan"].as_str() {
                Some("lhs") => parts.push("Latin hypercube (sampling = \"lhs\")".to_string()),
                Some("sobol") => {
                    parts.push("scrambled Sobol points (sampling = \"sobol\")".to_string())
                }
                _ => {}
            }
            if let Some(c) = p["correlations"].as_array().filter(|c| !c.is_empty()) {
                parts.push(format!("{} correlated group(s) of tolerances", c.len()));
            }
            if p["weighted"].as_bool() == Some(true) {
                parts.push(
                    "importance sampling ([rare_event]): variants come from the proposal, each weighted; \
                     the judged event's probability is the weighted estimate, every other statistic is \
                     of the proposal's sample"
                        .to_string(),
                );
            }
        }
        if let Some(r) = &self.sampling_rounds {
            let sizes: Vec<String> = r["rounds"]
                .as_array()
                .map(|a| a.iter().map(|x| x["samples"].to_string()).collect())
                .unwrap_or_default();
            let why = if r["stopped"] == "decided" {
                "every criterion decided at the stopping confidence 1 − (1 − c)/K".to_string()
            } else if self
                .criteria
                .iter()
                .all(|c| c.verdict != Verdict::Inconclusive)
            {
                // Decided at their own confidence, but not at the stricter one that may
                // stop the rounds early: the full max_samples were run.
                format!(
                    "max_samples {} reached: every criterion is decided at its own confidence, but not all at the \
                     stricter stopping confidence 1 − (1 − c)/K that ends the rounds early",
                    r["max_samples"]
                )
            } else {
                format!(
                    "max_samples {} reached with a criterion still undecided",
                    r["max_samples"]
                )
            };
            parts.push(format!(
                "sampled until decided (samples = \"auto\"): rounds {} of at most {} planned, stopped: {why}",
                sizes.join(" → "),
                r["planned_rounds"]
            ));
        }
        if let Some(s) = &self.shards {
            parts.push(format!("merged from {} shards", s.len()));
        }
        (!parts.is_empty()).then(|| parts.join("; "))
    }

    /// The metric definition by name.
    pub fn metric(&self, name: &str) -> Option<&MetricInfo> {
        self.metrics.iter().find(|m| m.name == name)
    }

    /// The cam contact's name (the contact the cam drives the train through, whose
    /// forces the report shows first), as the run's model named it. A summary written
    /// before format 3 does not name it: there, the contact named `cam_contact` where a
    /// contact row has one, else the first contact row's element.
    pub fn cam_contact(&self) -> Option<String> {
        if let Some(c) = &self.model.cam_contact {
            return Some(c.clone());
        }
        let contacts: Vec<&str> = self
            .metrics
            .iter()
            .filter(|m| m.spec() == Some(&crate::metrics::registry::CONTACT_FORCE_MIN))
            .filter_map(|m| crate::metrics::registry::CONTACT_FORCE_MIN.element_of(&m.name))
            .collect();
        contacts
            .iter()
            .find(|c| **c == "cam_contact")
            .or(contacts.first())
            .map(|c| c.to_string())
    }
}

/// `variants.csv`, as numbers (the status as text), held flat: a row costs its numbers
/// and a status byte, so that the table of a large run stays within the run's memory
/// budget (`crate::pipeline::memory`).
#[derive(Debug, Clone, Default)]
pub struct VariantsTable {
    /// Column names.
    pub header: Vec<String>,
    /// Every row's variant index.
    variant: Vec<u64>,
    /// Every row's status, an index into `statuses`.
    status: Vec<u8>,
    /// The distinct status texts, in order of first appearance.
    statuses: Vec<String>,
    /// Every column of every row as a number (NaN where empty or text), row after row.
    values: Vec<f64>,
    /// Position of `camshaft_rpm` in a row.
    rpm_column: usize,
}

/// One row of `variants.csv`, borrowed from its [`VariantsTable`].
#[derive(Debug, Clone, Copy)]
pub struct VariantRow<'a> {
    /// Variant index.
    pub variant: u64,
    /// Camshaft speed, rpm.
    pub camshaft_rpm: f64,
    /// `ok`, `diverged`, `failed`.
    pub status: &'a str,
    /// Every column as a number (NaN where not numeric).
    pub values: &'a [f64],
}

impl VariantsTable {
    /// An empty table of `header`, its speed in column `rpm_column`.
    fn new(header: Vec<String>, rpm_column: usize) -> VariantsTable {
        VariantsTable {
            header,
            rpm_column,
            ..Default::default()
        }
    }

    /// Room for `rows` more rows.
    fn reserve(&mut self, rows: usize) {
        self.variant.reserve_exact(rows);
        self.status.reserve_exact(rows);
        self.values
            .reserve_exact(rows.saturating_mul(self.header.len()));
    }

    /// Appends a row (`values` as wide as the header).
    fn push(&mut self, variant: u64, status: &str, values: &[f64]) {
        let code = match self.statuses.iter().position(|s| s == status) {
            Some(k) => k,
            None => {
                self.statuses.push(status.to_string());
                self.statuses.len() - 1
            }
        };
        self.variant.push(variant);
        // A status column holds `ok`, `diverged` or `failed`; more than 256 distinct
        // texts would be a file not of valvetol's, and the last one stands for the rest.
        self.status.push(code.min(255) as u8);
        self.values.extend_from_slice(values);
    }

    /// Rows.
    pub fn len(&self) -> usize {
        self.variant.len()
    }

    /// No rows.
    pub fn is_empty(&self) -> bool {
        self.variant.is_empty()
    }

    /// Row `k`.
    pub fn row(&self, k: usize) -> VariantRow<'_> {
        let w = self.header.len();
        let values = &self.values[k * w..(k + 1) * w];
        VariantRow {
            variant: self.variant[k],
            camshaft_rpm: values.get(self.rpm_column).copied().unwrap_or(f64::NAN),
            status: &self.statuses[usize::from(self.status[k])],
            values,
        }
    }

    /// Every row, in file order.
    pub fn rows(&self) -> impl Iterator<Item = VariantRow<'_>> + '_ {
        (0..self.len()).map(|k| self.row(k))
    }

    /// Column index by name.
    pub fn column(&self, name: &str) -> Option<usize> {
        self.header.iter().position(|h| h == name)
    }

    /// Values of column `name` over the ok variants at `rpm`.
    pub fn ok_values(&self, name: &str, rpm: f64) -> Vec<f64> {
        let Some(c) = self.column(name) else {
            return Vec::new();
        };
        self.rows()
            .filter(|r| r.status == "ok" && (r.camshaft_rpm - rpm).abs() < 1e-9)
            .map(|r| r.values[c])
            .collect()
    }
}

/// Everything in an output folder.
#[derive(Debug, Clone)]
pub struct RunFolder {
    /// The folder.
    pub dir: PathBuf,
    /// `summary.json`.
    pub summary: SummaryFile,
    /// `variants.csv`.
    pub variants: VariantsTable,
    /// The time histories the run recorded (`traces/`; None when the folder holds none).
    pub histories: Option<Histories>,
    /// When `summary.json` was last written (fallback for the run date).
    pub summary_mtime_utc: Option<String>,
}

impl RunFolder {
    /// Loads an output folder.
    ///
    /// # Errors
    /// A missing or malformed `summary.json` or `variants.csv`, naming the file.
    pub fn load(dir: &Path) -> anyhow::Result<RunFolder> {
        Self::load_with_summary(dir, &dir.join("summary.json"), None)
    }

    /// Loads an output folder with its summary read from `sp` (a run renders its reports
    /// from the summary before it is renamed to `summary.json`: `super::write_run`) and,
    /// where given, the histories the run holds in memory (else read from `traces/`).
    ///
    /// # Errors
    /// As [`RunFolder::load`]; malformed or mismatched history files.
    pub fn load_with_summary(
        dir: &Path,
        sp: &Path,
        histories: Option<Histories>,
    ) -> anyhow::Result<RunFolder> {
        let sp = sp.to_path_buf();
        let text = std::fs::read_to_string(&sp).map_err(|e| {
            anyhow::anyhow!("cannot read {}: {e} (is this a run folder?)", sp.display())
        })?;
        let summary: SummaryFile =
            serde_json::from_str(&text).map_err(|e| anyhow::anyhow!("{}: {e}", sp.display()))?;
        let summary_mtime_utc = std::fs::metadata(&sp)
            .and_then(|m| m.modified())
            .ok()
            .map(super::utc_string);
        let vp = dir.join("variants.csv");
        let mut r = csv::Reader::from_path(&vp)
            .map_err(|e| anyhow::anyhow!("cannot read {}: {e}", vp.display()))?;
        let header: Vec<String> = r.headers()?.iter().map(str::to_string).collect();
        let ci = |n: &str| header.iter().position(|h| h == n);
        let (iv, ir, is) = match (ci("variant"), ci("camshaft_rpm"), ci("status")) {
            (Some(a), Some(b), Some(c)) => (a, b, c),
            _ => anyhow::bail!(
                "{}: missing variant, camshaft_rpm or status column",
                vp.display()
            ),
        };
        let mut table = VariantsTable::new(header, ir);
        // The rows the summary records (checked against the file by
        // `super::verify_folder` before a report is rendered): the table is allocated once
        // rather than grown by doubling, which would hold up to three times its size.
        if let Some(rec) = &summary.variants_csv {
            let rows = usize::try_from(rec.rows).unwrap_or(0).min(1 << 28);
            table.reserve(rows);
        }
        let mut values: Vec<f64> = Vec::new();
        let mut rec = csv::StringRecord::new();
        while r
            .read_record(&mut rec)
            .map_err(|e| anyhow::anyhow!("{}: {e}", vp.display()))?
        {
            values.clear();
            values.extend(rec.iter().map(|f| match f {
                "inf" => f64::INFINITY,
                "-inf" => f64::NEG_INFINITY,
                _ => f.parse().unwrap_or(f64::NAN),
            }));
            values.resize(table.header.len(), f64::NAN);
            let variant = rec.get(iv).and_then(|s| s.parse().ok()).unwrap_or(0);
            table.push(variant, rec.get(is).unwrap_or(""), &values);
        }
        let histories = match histories {
            Some(h) => Some(h),
            None => Histories::read(dir)?,
        };
        Ok(RunFolder {
            dir: dir.to_path_buf(),
            summary,
            variants: table,
            histories,
            summary_mtime_utc,
        })
    }
}
