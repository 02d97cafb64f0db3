//! What the rendered reports read back from an output folder: `summary.json`,
//! `variants.csv` and `traces/` (index plus one CSV per recorded history).
//!
//! Contract: [`RunFolder::load`] parses the files written by [`super::write_run`] and
//! [`super::traces::write_traces`] into plain structs; nothing is recomputed. Numbers that
//! `summary.json` writes as `null` (non-finite values) read as `None`. A missing
//! `traces/` folder is not an error: the report says the histories were not recorded.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use serde::Deserialize;

/// One coordinate of the network.
#[derive(Debug, Clone, Deserialize)]
pub struct CoordinateInfo {
    /// Name (`valve`, `rocker`…).
    pub name: String,
    /// `translation` or `rotation`.
    pub kind: String,
}

/// The model as echoed in `summary.json`.
#[derive(Debug, Clone, Deserialize)]
pub struct ModelInfo {
    /// Topology name.
    pub topology: String,
    /// Coordinates.
    pub coordinates: Vec<CoordinateInfo>,
    /// Natural frequencies, Hz, ascending.
    pub natural_frequencies_hz: Vec<Option<f64>>,
    /// Static forces of every element at the seated equilibrium, N.
    #[serde(default)]
    pub equilibrium_forces_n: BTreeMap<String, Option<f64>>,
}

/// Integration settings.
#[derive(Debug, Clone, Deserialize)]
pub struct IntegrationInfo {
    /// Method in words.
    pub method: String,
    /// `f64` or `f32`.
    pub precision: String,
    /// Revolutions per variant and speed.
    pub revolutions: u32,
    /// Leading revolutions discarded.
    pub settling_revolutions: u32,
    /// Highest natural frequency, Hz.
    pub highest_natural_frequency_hz: Option<f64>,
    /// Lift above which the cam is on its event, mm.
    pub event_threshold_mm: Option<f64>,
}

/// One scattered parameter.
#[derive(Debug, Clone, Deserialize)]
pub struct ToleranceInfo {
    /// Path, e.g. `valve.mass_g`.
    pub parameter: String,
    /// Unit.
    pub unit: String,
    /// The distribution as a tagged object (`distribution`: normal | uniform | …).
    pub distribution: serde_json::Value,
    /// In words.
    pub description: String,
    /// Nominal value.
    pub nominal: Option<f64>,
    /// Mean of the drawn values.
    pub sampled_mean: Option<f64>,
    /// Standard deviation of the drawn values.
    pub sampled_sd: Option<f64>,
}

/// One metric column.
#[derive(Debug, Clone, Deserialize)]
pub struct MetricInfo {
    /// Column name.
    pub name: String,
    /// Unit.
    pub unit: String,
    /// `continuous`, `event` or `count`.
    pub kind: String,
    /// Meaning.
    pub doc: String,
}

/// A quantile with its distribution-free interval.
#[derive(Debug, Clone, Deserialize)]
pub struct Quantile {
    /// Probability level.
    pub p: f64,
    /// Sample quantile.
    pub value: Option<f64>,
    /// Lower confidence bound.
    pub ci_low: Option<f64>,
    /// Upper confidence bound.
    pub ci_high: Option<f64>,
}

/// A proportion with its Clopper–Pearson interval.
#[derive(Debug, Clone, Deserialize)]
pub struct Probability {
    /// Events.
    pub events: u64,
    /// Trials.
    pub n: u64,
    /// Point estimate.
    pub estimate: Option<f64>,
    /// Lower end (two-sided).
    pub ci_low: Option<f64>,
    /// Upper end (two-sided).
    pub ci_high: Option<f64>,
    /// Confidence level.
    pub confidence: f64,
}

/// Capability indices.
#[derive(Debug, Clone, Deserialize)]
pub struct CapabilityInfo {
    /// Cp (two-sided limits only).
    pub cp: Option<f64>,
    /// Cpk.
    pub cpk: Option<f64>,
}

/// Statistics of one metric at one speed.
#[derive(Debug, Clone, Deserialize)]
pub struct MetricStats {
    /// Unit.
    pub unit: String,
    /// Kind.
    pub kind: String,
    /// Ok variants with a finite value.
    pub n: Option<usize>,
    /// Mean.
    pub mean: Option<f64>,
    /// Standard deviation.
    pub sd: Option<f64>,
    /// Minimum.
    pub min: Option<f64>,
    /// Maximum.
    pub max: Option<f64>,
    /// Quantiles.
    #[serde(default)]
    pub quantiles: Vec<Quantile>,
    /// Event probability.
    pub probability: Option<Probability>,
    /// Capability.
    pub capability: Option<CapabilityInfo>,
}

impl MetricStats {
    /// The quantile at level `p`.
    pub fn quantile(&self, p: f64) -> Option<&Quantile> {
        self.quantiles.iter().find(|q| (q.p - p).abs() < 1e-9)
    }
}

/// Sensitivity of a metric to one tolerance.
#[derive(Debug, Clone, Deserialize)]
pub struct InputSensitivity {
    /// Tolerance path.
    pub parameter: String,
    /// Spearman rank correlation.
    pub spearman: Option<f64>,
    /// Standardised regression coefficient.
    pub src: Option<f64>,
    /// Share of explained variance, %.
    pub contribution_pct: Option<f64>,
}

/// Sensitivity of one metric.
#[derive(Debug, Clone, Deserialize)]
pub struct Sensitivity {
    /// R² of the linear model.
    pub r_squared: Option<f64>,
    /// Per tolerance.
    pub inputs: Vec<InputSensitivity>,
}

/// Everything at one speed.
#[derive(Debug, Clone, Deserialize)]
pub struct SpeedStats {
    /// Camshaft speed, rpm.
    pub camshaft_rpm: f64,
    /// Engine speed, rpm.
    pub engine_rpm: f64,
    /// Step, s.
    pub step_s: f64,
    /// Steps per revolution.
    pub steps_per_revolution: usize,
    /// Ok variants.
    pub n_ok: usize,
    /// Diverged variants.
    pub n_diverged: usize,
    /// Variants that could not be set up.
    pub n_failed: usize,
    /// Per metric.
    pub metrics: BTreeMap<String, MetricStats>,
    /// Per metric.
    #[serde(default)]
    pub sensitivity: BTreeMap<String, Sensitivity>,
    /// Per metric, with `[sensitivity] method = "sobol"`.
    #[serde(default)]
    pub sobol: BTreeMap<String, SobolStats>,
}

/// Sobol indices of one metric (`analysis::MetricSobol`).
#[derive(Debug, Clone, Deserialize)]
pub struct SobolStats {
    /// Tolerance paths, in the order of `inputs`.
    pub parameters: Vec<String>,
    /// Design rows used.
    pub rows: usize,
    /// Confidence of the intervals.
    pub confidence: f64,
    /// Per tolerance.
    pub inputs: Vec<SobolInput>,
}

/// One tolerance's Sobol indices.
#[derive(Debug, Clone, Deserialize)]
pub struct SobolInput {
    /// First-order index.
    pub first_order: Option<f64>,
    /// Its bootstrap interval.
    pub first_order_interval: (Option<f64>, Option<f64>),
    /// Total index.
    pub total: Option<f64>,
    /// Its bootstrap interval.
    pub total_interval: (Option<f64>, Option<f64>),
}

impl SobolStats {
    /// Rows `(parameter, S1, S1 interval, ST, ST interval)`, largest total first.
    pub fn rows_by_total(&self) -> Vec<(&str, &SobolInput)> {
        let mut v: Vec<(&str, &SobolInput)> = self
            .parameters
            .iter()
            .map(String::as_str)
            .zip(&self.inputs)
            .collect();
        v.sort_by(|a, b| {
            b.1.total
                .unwrap_or(f64::NEG_INFINITY)
                .total_cmp(&a.1.total.unwrap_or(f64::NEG_INFINITY))
        });
        v
    }
}

/// What a criterion judges.
#[derive(Debug, Clone, Deserialize)]
pub struct Target {
    /// `probability` or `quantile`.
    pub kind: String,
    /// Event metric (probability criteria).
    pub event: Option<String>,
    /// Metric (quantile criteria).
    pub metric: Option<String>,
    /// Quantile level (quantile criteria).
    pub quantile: Option<f64>,
}

impl Target {
    /// The metric column judged.
    pub fn metric_name(&self) -> &str {
        self.event
            .as_deref()
            .or(self.metric.as_deref())
            .unwrap_or("")
    }
}

/// One criterion at one speed.
#[derive(Debug, Clone, Deserialize)]
pub struct CriterionSpeed {
    /// Camshaft speed, rpm.
    pub camshaft_rpm: f64,
    /// `PASS`, `FAIL`, `INCONCLUSIVE`.
    pub verdict: String,
    /// Point estimate.
    pub estimate: Option<f64>,
    /// One-sided lower bound.
    pub bound_low: Option<f64>,
    /// One-sided upper bound.
    pub bound_high: Option<f64>,
    /// Limit.
    pub limit: f64,
    /// Confidence.
    pub confidence: f64,
    /// Samples likely needed to decide.
    pub samples_needed: Option<u64>,
    /// Variants excluded (diverged or failed).
    #[serde(default)]
    pub excluded: usize,
    /// Ok variants without a value of the judged metric (its event did not happen),
    /// judged as failing.
    #[serde(default)]
    pub not_observed: usize,
    /// Why the bounds' verdict became INCONCLUSIVE (discretisation error); absent otherwise.
    #[serde(default)]
    pub reason: Option<String>,
}

/// A criterion and its verdict.
#[derive(Debug, Clone, Deserialize)]
pub struct CriterionInfo {
    /// Title.
    pub name: String,
    /// Target.
    pub target: Target,
    /// Limit.
    pub limit: f64,
    /// True: must stay below.
    pub below: bool,
    /// Confidence.
    pub confidence: f64,
    /// Speeds it applies to (empty: all).
    #[serde(default)]
    pub speeds_camshaft_rpm: Vec<f64>,
    /// Overall verdict.
    pub verdict: String,
    /// The deciding speed.
    pub worst_camshaft_rpm: Option<f64>,
    /// Samples likely needed.
    pub samples_needed: Option<u64>,
    /// Per speed.
    pub speeds: Vec<CriterionSpeed>,
    /// Why the bounds' verdict became INCONCLUSIVE (discretisation error); absent otherwise.
    #[serde(default)]
    pub reason: Option<String>,
}

impl CriterionInfo {
    /// The judgement at the deciding speed (else the first).
    pub fn deciding(&self) -> Option<&CriterionSpeed> {
        self.worst_camshaft_rpm
            .and_then(|w| {
                self.speeds
                    .iter()
                    .find(|s| (s.camshaft_rpm - w).abs() < 1e-9)
            })
            .or_else(|| self.speeds.first())
    }
}

/// `summary.json`.
#[derive(Debug, Clone, Deserialize)]
pub struct SummaryFile {
    /// Format number.
    pub format: u32,
    /// valvetol version that wrote it.
    pub valvetol_version: String,
    /// Study name.
    pub study_name: String,
    /// Study file.
    pub study_file: String,
    /// Command line as invoked.
    pub command: String,
    /// When the run finished (UTC, ISO 8601); absent in folders written before it existed.
    #[serde(default)]
    pub finished_at_utc: Option<String>,
    /// `cpu` or `gpu`.
    pub backend: String,
    /// Device in words.
    pub device: String,
    /// Samples.
    pub samples: u64,
    /// Seed.
    pub seed: u64,
    /// Integration wall time, s.
    pub run_time_s: Option<f64>,
    /// What went wrong during the run and was recovered from (GPU retries, CPU
    /// fall-back); absent in folders written before it existed.
    #[serde(default)]
    pub warnings: Vec<String>,
    /// Integration settings.
    pub integration: IntegrationInfo,
    /// Model.
    pub model: ModelInfo,
    /// Scattered parameters.
    pub tolerances: Vec<ToleranceInfo>,
    /// Metric columns.
    pub metrics: Vec<MetricInfo>,
    /// Per speed.
    pub speeds: Vec<SpeedStats>,
    /// Criteria.
    pub criteria: Vec<CriterionInfo>,
    /// `PASS`, `FAIL`, `INCONCLUSIVE`.
    pub overall_verdict: String,
    /// With `samples = "auto"`: the rounds run (`crate::rounds::Rounds`).
    #[serde(default)]
    pub sampling_rounds: Option<serde_json::Value>,
    /// The sampling plan (`crate::sampling::Sampler::describe`); absent in folders
    /// written before it existed.
    #[serde(default)]
    pub sampling: Option<serde_json::Value>,
    /// A merged run's shards (`crate::merge`).
    #[serde(default)]
    pub shards: Option<Vec<serde_json::Value>>,
    /// The jump speed across the speeds (`crate::jump::JumpSummary` as JSON); absent in
    /// folders written before it existed.
    #[serde(default)]
    pub jump_speed: Option<serde_json::Value>,
    /// The run's own discretisation error (`crate::discretisation::Discretisation` as
    /// JSON); absent in folders written before it existed.
    #[serde(default)]
    pub discretisation: Option<serde_json::Value>,
    /// Every key the study left out that took a default (`crate::defaults`); empty in
    /// folders written before it existed.
    #[serde(default)]
    pub defaults_in_force: Vec<crate::defaults::DefaultInForce>,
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
            } else {
                format!("max_samples {} reached", r["max_samples"])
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
}

impl SummaryFile {
    /// The metric definition by name.
    pub fn metric(&self, name: &str) -> Option<&MetricInfo> {
        self.metrics.iter().find(|m| m.name == name)
    }

    /// Names of the monitored contacts (those with a `{c}_force_min_n` metric), the cam
    /// contact first.
    pub fn contacts(&self) -> Vec<String> {
        let mut v: Vec<String> = self
            .metrics
            .iter()
            .filter_map(|m| m.name.strip_suffix("_force_min_n").map(str::to_string))
            .collect();
        if let Some(i) = v.iter().position(|c| c == "cam_contact") {
            let c = v.remove(i);
            v.insert(0, c);
        }
        v
    }

    /// The cam contact's name (the contact whose margin decides the worst variant).
    pub fn cam_contact(&self) -> Option<String> {
        self.contacts().into_iter().next()
    }
}

/// `variants.csv`, as numbers (the status as text).
#[derive(Debug, Clone, Default)]
pub struct VariantsTable {
    /// Column names.
    pub header: Vec<String>,
    /// Per row: camshaft rpm, status, every column parsed (NaN where empty or text).
    pub rows: Vec<VariantRow>,
}

/// One row of `variants.csv`.
#[derive(Debug, Clone)]
pub struct VariantRow {
    /// Variant index.
    pub variant: u64,
    /// Camshaft speed, rpm.
    pub camshaft_rpm: f64,
    /// `ok`, `diverged`, `failed`.
    pub status: String,
    /// Every column as a number (NaN where not numeric).
    pub values: Vec<f64>,
}

impl VariantsTable {
    /// Column index by name.
    pub fn column(&self, name: &str) -> Option<usize> {
        self.header.iter().position(|h| h == name)
    }

    /// Values of column `name` over the ok variants at `rpm`.
    pub fn ok_values(&self, name: &str, rpm: f64) -> Vec<f64> {
        let Some(c) = self.column(name) else {
            return Vec::new();
        };
        self.rows
            .iter()
            .filter(|r| r.status == "ok" && (r.camshaft_rpm - rpm).abs() < 1e-9)
            .map(|r| r.values[c])
            .collect()
    }
}

/// One recorded history listed in `traces/index.json`.
#[derive(Debug, Clone, Deserialize, serde::Serialize)]
pub struct TraceEntry {
    /// CSV file name inside `traces/`.
    pub file: String,
    /// Variant index; None for the nominal train.
    pub variant: Option<u64>,
    /// Camshaft speed, rpm.
    pub camshaft_rpm: f64,
    /// Why it was traced: `nominal`, `min_margin`, `peak_force` (several when one variant
    /// is both).
    pub roles: Vec<String>,
    /// `ok` / `diverged`.
    pub status: String,
    /// The trace's metrics, as a run reports them (None where non-finite).
    pub metrics: BTreeMap<String, Option<f64>>,
}

/// `traces/index.json`.
#[derive(Debug, Clone, Default, Deserialize, serde::Serialize)]
pub struct TraceIndex {
    /// The valve's coordinate (its `_position_mm` column is the dynamic lift).
    pub valve_coordinate: String,
    /// The cam contact.
    pub cam_contact: String,
    /// Every monitored contact.
    pub contacts: Vec<String>,
    /// Orders of valve acceleration in the metrics.
    pub orders: usize,
    /// Histories.
    pub traces: Vec<TraceEntry>,
}

/// A trace CSV as columns.
#[derive(Debug, Clone, Default)]
pub struct TraceTable {
    /// Column name → values.
    pub columns: BTreeMap<String, Vec<f64>>,
}

impl TraceTable {
    /// Parses a trace CSV.
    ///
    /// # Errors
    /// Unreadable file or malformed CSV.
    pub fn load(path: &Path) -> anyhow::Result<TraceTable> {
        let mut r = csv::Reader::from_path(path)
            .map_err(|e| anyhow::anyhow!("cannot read {}: {e}", path.display()))?;
        let header: Vec<String> = r.headers()?.iter().map(str::to_string).collect();
        let mut cols: Vec<Vec<f64>> = vec![Vec::new(); header.len()];
        for rec in r.records() {
            let rec = rec.map_err(|e| anyhow::anyhow!("{}: {e}", path.display()))?;
            for (i, f) in rec.iter().enumerate().take(header.len()) {
                cols[i].push(f.parse().unwrap_or(f64::NAN));
            }
        }
        Ok(TraceTable {
            columns: header.into_iter().zip(cols).collect(),
        })
    }

    /// A column by name.
    pub fn col(&self, name: &str) -> Option<&[f64]> {
        self.columns.get(name).map(Vec::as_slice)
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
    /// `traces/index.json` (empty when absent).
    pub traces: TraceIndex,
    /// The trace CSVs, in index order (None where a file is missing).
    pub trace_tables: Vec<Option<TraceTable>>,
    /// When `summary.json` was last written (fallback for the run date).
    pub summary_mtime_utc: Option<String>,
}

impl RunFolder {
    /// Loads an output folder.
    ///
    /// # Errors
    /// A missing or malformed `summary.json` or `variants.csv`, naming the file.
    pub fn load(dir: &Path) -> anyhow::Result<RunFolder> {
        Self::load_with_summary(dir, &dir.join("summary.json"))
    }

    /// Loads an output folder with its summary read from `sp` (a run renders its reports
    /// from the summary before it is renamed to `summary.json`: `super::write_run`).
    ///
    /// # Errors
    /// As [`RunFolder::load`].
    pub fn load_with_summary(dir: &Path, sp: &Path) -> anyhow::Result<RunFolder> {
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
        let mut rows = Vec::new();
        for rec in r.records() {
            let rec = rec.map_err(|e| anyhow::anyhow!("{}: {e}", vp.display()))?;
            let values: Vec<f64> = rec
                .iter()
                .map(|f| match f {
                    "inf" => f64::INFINITY,
                    "-inf" => f64::NEG_INFINITY,
                    _ => f.parse().unwrap_or(f64::NAN),
                })
                .collect();
            rows.push(VariantRow {
                variant: rec.get(iv).and_then(|s| s.parse().ok()).unwrap_or(0),
                camshaft_rpm: values.get(ir).copied().unwrap_or(f64::NAN),
                status: rec.get(is).unwrap_or("").to_string(),
                values,
            });
        }
        let ip = dir.join("traces").join("index.json");
        let traces: TraceIndex = match std::fs::read_to_string(&ip) {
            Ok(t) => {
                serde_json::from_str(&t).map_err(|e| anyhow::anyhow!("{}: {e}", ip.display()))?
            }
            Err(_) => TraceIndex::default(),
        };
        let trace_tables = traces
            .traces
            .iter()
            .map(|t| TraceTable::load(&dir.join("traces").join(&t.file)).ok())
            .collect();
        Ok(RunFolder {
            dir: dir.to_path_buf(),
            summary,
            variants: VariantsTable { header, rows },
            traces,
            trace_tables,
            summary_mtime_utc,
        })
    }
}
