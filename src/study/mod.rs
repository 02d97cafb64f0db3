//! Study files: TOML → a validated [`Study`] (values kept in the file's units, with the
//! factor to SI beside each).
//!
//! Contract: [`Study::load`] either returns a study whose every value obeys its rule over
//! its whole distribution, or a [`StudyError`] naming the file, the line (where the key is
//! written), the key and what was expected — every independent error of the study at
//! once, in file order ([`StudyError::also`]). It never panics on any input. Unknown
//! sections and keys are rejected, with a suggestion for a near miss ([`did_you_mean`]).
//! Files are read only when they are regular files within a size cap
//! ([`read_text_file`]); table files are resolved against the study's folder, and an
//! error quotes at most the offending value of a file, never a whole line. The key
//! reference is [`schema`]; the bound on the work a study asks for is `crate::model::work`
//! (it counts the time grid's steps), the step's own bounds are [`MIN_STEP_US`] and
//! [`MAX_STEP_US`].

pub mod design;
pub mod gas;
pub mod lift_table;
pub mod param;
pub mod schema;
pub mod topology;

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

pub use design::{Correlation, Design, RareEvent, SamplingPlan};
pub use param::{Distribution, Param, RawTolerance};
use schema::{ParamSpec, Rule, SectionSpec};
use topology::Topology;

/// A bad study: where, which key, what was expected — and every further error found in
/// the same study (a study is checked whole, so the engineer fixes all in one pass).
#[derive(Debug, Clone, PartialEq)]
pub struct StudyError {
    /// Study file as given.
    pub file: String,
    /// 1-based line of the key, when it could be found.
    pub line: Option<usize>,
    /// Section and key, e.g. `[valve] mass_g`.
    pub key: String,
    /// What is wrong and what was expected.
    pub message: String,
    /// Further errors of the same study, in file order; each is printed on a line of its
    /// own after this one.
    pub also: Vec<StudyError>,
}

impl StudyError {
    /// An error about `key` at `line` of `file`.
    pub fn new(
        file: impl Into<String>,
        line: Option<usize>,
        key: impl Into<String>,
        message: impl Into<String>,
    ) -> StudyError {
        StudyError {
            file: file.into(),
            line,
            key: key.into(),
            message: message.into(),
            also: Vec::new(),
        }
    }

    /// This error and the further ones, in order.
    pub fn all(&self) -> impl Iterator<Item = &StudyError> {
        std::iter::once(self).chain(self.also.iter())
    }

    /// Number of errors this value carries (1 + the further ones).
    pub fn count(&self) -> usize {
        1 + self.also.len()
    }

    /// One error from several (sorted by line, errors without a line last; the order of
    /// discovery is kept among equals). `None` for an empty list.
    pub fn combine(mut errors: Vec<StudyError>) -> Option<StudyError> {
        let mut flat = Vec::with_capacity(errors.len());
        for mut e in errors.drain(..) {
            let also = std::mem::take(&mut e.also);
            flat.push(e);
            flat.extend(also);
        }
        flat.sort_by_key(|e| e.line.unwrap_or(usize::MAX));
        let mut it = flat.into_iter();
        let mut first = it.next()?;
        first.also = it.collect();
        Some(first)
    }
}

impl std::fmt::Display for StudyError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        for (i, e) in self.all().enumerate() {
            if i > 0 {
                writeln!(f)?;
            }
            write!(
                f,
                "{}{}: {}: {}",
                e.file,
                e.line.map(|l| format!(":{l}")).unwrap_or_default(),
                e.key,
                e.message
            )?;
        }
        Ok(())
    }
}

impl std::error::Error for StudyError {}

/// Which backend integrates the variants.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize)]
#[serde(rename_all = "snake_case")]
pub enum BackendChoice {
    /// The f64 CPU reference.
    Cpu,
    /// A wgpu adapter.
    Gpu,
    /// A hardware GPU if there is one, else the CPU.
    Auto,
}

/// The cam law named in `[cam] law`.
#[derive(Debug, Clone, PartialEq)]
pub enum CamLawChoice {
    /// Cycloidal rise and return (seed 000, table 1).
    Cycloidal,
    /// 3-4-5 polynomial rise and return.
    Polynomial345,
    /// Measured lift table: angles (rad) and lifts (m).
    Table {
        /// Cam angles, rad.
        angles_rad: Vec<f64>,
        /// Lift, m.
        lift_m: Vec<f64>,
    },
}

/// A parameter as the study gave it, with its key spec.
#[derive(Debug, Clone, PartialEq)]
pub struct Entry {
    /// The value or distribution in the file's unit.
    pub param: Param,
    /// The key it belongs to.
    pub spec: ParamSpec,
    /// Whether the file gave it (false: the default).
    pub given: bool,
}

/// The numeric keys of one section.
pub type Section = BTreeMap<&'static str, Entry>;

/// What a criterion judges.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(tag = "kind", rename_all = "snake_case")]
pub enum CriterionTarget {
    /// Probability of an event (a 0/1 metric such as `cam_contact_loss`) below a limit.
    Probability {
        /// Event metric name.
        event: String,
    },
    /// A quantile of a metric below or above a limit.
    Quantile {
        /// Metric name.
        metric: String,
        /// Probability level, e.g. 0.99865.
        quantile: f64,
    },
}

/// One sign-off criterion from `[[criteria]]`.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct Criterion {
    /// Title shown in the report.
    pub name: String,
    /// What is judged.
    pub target: CriterionTarget,
    /// The limit (metric units, or a probability).
    pub limit: f64,
    /// True when the value must stay below the limit.
    pub below: bool,
    /// Confidence at which the verdict is given.
    pub confidence: f64,
    /// Camshaft speeds (rpm) the criterion applies to; empty = all.
    pub speeds_camshaft_rpm: Vec<f64>,
    /// Line of the `[[criteria]]` header.
    #[serde(skip)]
    pub line: Option<usize>,
}

/// `[study] samples = "auto"`: rounds of variants, doubling from `initial_samples`, until
/// every criterion is decided or `max_samples` is reached (see `crate::rounds`).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct AutoSamples {
    /// Variants of the first round.
    pub initial: u64,
    /// Most variants the run may take (also [`Study::samples`]).
    pub max: u64,
}

/// Smallest `step_us`, µs. RK4 at `ω·Δt = 0.25` (the automatic step) resolves a mode of
/// `0.25 / (2π · 10 ns) ≈ 4 MHz`; a valve train's highest natural frequencies are tens
/// of kHz (seed 000, table 3: 20 168 Hz), so a smaller step only multiplies the work
/// (`step_us = 1e-6` asked for 6e10 steps per revolution at 1000 rpm and a 12 TB table).
pub const MIN_STEP_US: f64 = 0.01;

/// Largest `step_us`, µs.
pub const MAX_STEP_US: f64 = 1000.0;

/// Variants of a study that gives no `samples` and has no criteria to decide.
pub const DEFAULT_SAMPLES: i64 = 1000;
/// `initial_samples` of the default `samples = "auto"`.
pub const DEFAULT_INITIAL_SAMPLES: u64 = 256;
/// `max_samples` of the default `samples = "auto"` (raised to what the criteria need).
pub const DEFAULT_MAX_SAMPLES: u64 = 100_000;

/// The smallest sample count at which criterion `c` can PASS at all, and the bound that
/// sets it: for a quantile below a limit the count from which the one-sided
/// distribution-free upper bound of the quantile exists at the criterion's confidence
/// (`stats::min_samples_for_quantile_bound`: 2218 for P99.865 at 95 %), above a limit the
/// lower bound's; for an event probability the count whose Clopper–Pearson upper bound
/// with zero events is below the limit (`stats::min_samples_for_event_pass`: 2995 for
/// 1e-3 at 95 %). These are the functions `stats::judge_quantile` and
/// `stats::judge_probability_below` decide with, so a run of that size can PASS and one
/// sample fewer cannot.
pub fn min_samples_to_decide(c: &Criterion) -> (Option<u64>, String) {
    let conf = c.confidence;
    match &c.target {
        CriterionTarget::Quantile { quantile, .. } => {
            let n = if c.below {
                crate::stats::min_samples_for_quantile_bound(*quantile, conf)
            } else {
                crate::stats::min_samples_for_quantile_lower_bound(*quantile, conf)
            };
            let side = if c.below { "upper" } else { "lower" };
            let basis = format!(
                "the one-sided {side} bound of {} at {} % confidence exists from this many order statistics",
                crate::stats::plevel(*quantile),
                100.0 * conf
            );
            ((n != u64::MAX).then_some(n), basis)
        }
        CriterionTarget::Probability { .. } => (
            crate::stats::min_samples_for_event_pass(c.limit, conf),
            format!(
                "the Clopper–Pearson upper bound at {} % confidence with no event falls below {} from this many samples",
                100.0 * conf,
                c.limit
            ),
        ),
    }
}

/// The sample count of a study whose file gives none: with criteria, one that can decide
/// them — `samples = "auto"` from [`DEFAULT_INITIAL_SAMPLES`] up to the larger of
/// [`DEFAULT_MAX_SAMPLES`] and the most any criterion needs before it can PASS at all
/// ([`min_samples_to_decide`]: 2218 for P99.865 at 95 %, 2995 for an
/// event below 1e-3) — or, with `sampling = "lhs"` (which cannot run in rounds), a fixed
/// count of at least [`DEFAULT_SAMPLES`] and that most; without criteria
/// [`DEFAULT_SAMPLES`].
fn default_sample_count(study: &mut Study) {
    if study.criteria.is_empty() {
        return;
    }
    let needed = study
        .criteria
        .iter()
        .filter_map(|c| min_samples_to_decide(c).0)
        .max()
        .unwrap_or(0)
        .min(1_000_000_000);
    if study.design.plan == design::SamplingPlan::Lhs {
        study.samples = needed.max(DEFAULT_SAMPLES as u64);
        return;
    }
    let max = needed.max(DEFAULT_MAX_SAMPLES);
    study.samples = max;
    study.auto_samples = Some(AutoSamples {
        initial: DEFAULT_INITIAL_SAMPLES.min(max),
        max,
    });
}

/// A validated study.
#[derive(Debug, Clone, PartialEq)]
pub struct Study {
    /// The file it came from.
    pub file: PathBuf,
    /// Study name.
    pub name: String,
    /// Number of variants (with `samples = "auto"`: the most it may take, `max_samples`).
    pub samples: u64,
    /// `samples = "auto"`: sample in rounds until every criterion is decided.
    pub auto_samples: Option<AutoSamples>,
    /// `[sensitivity] method = "sobol"`: base rows N of the pick-freeze design.
    pub sobol_base_samples: Option<u64>,
    /// Seed of every variant's random stream.
    pub seed: u64,
    /// Camshaft speeds, rpm, in the order given.
    pub speeds_camshaft_rpm: Vec<f64>,
    /// Camshaft revolutions simulated per variant and speed.
    pub revolutions: u32,
    /// Leading revolutions discarded (start-up transient).
    pub settling_revolutions: u32,
    /// Backend asked for.
    pub backend: BackendChoice,
    /// Topology name.
    pub topology: Topology,
    /// Step override, s.
    pub step: Option<f64>,
    /// Camshaft orders of valve acceleration reported.
    pub orders: usize,
    /// Confidence of the reported intervals.
    pub confidence: f64,
    /// Engine speed the jump speed must stay above (`[study] overspeed_engine_rpm`): the
    /// summary gives the probability that a variant's jump speed is at or below it.
    pub overspeed_engine_rpm: Option<f64>,
    /// Camshaft speeds whose time histories the run records (`[study]
    /// history_camshaft_rpm` or `history_engine_rpm`, each one of the study's speeds);
    /// None: the default choice of `crate::pipeline::histories::history_speeds`.
    pub history_camshaft_rpm: Option<Vec<f64>>,
    /// Variants in the P1–P99 band of the time histories (`[study]
    /// history_band_variants`; 0: no band); None: the default.
    pub history_band_variants: Option<usize>,
    /// Cam law.
    pub cam_law: CamLawChoice,
    /// Profile error harmonic number n (seed 000, eq 11).
    pub profile_error_order: u32,
    /// `[cam]` numeric keys.
    pub cam: Section,
    /// Component sections present, by name.
    pub components: BTreeMap<String, Section>,
    /// Sign-off criteria.
    pub criteria: Vec<Criterion>,
    /// Sampling plan, correlations and rare-event proposal (see [`design`]).
    pub design: Design,
    /// Cylinder pressure of the `[gas]` section, validated (its numeric keys are in
    /// `components["gas"]`); `None` without gas force.
    pub gas_pressure: Option<gas::CylinderPressure>,
    /// The study file as JSON (echoed into `summary.json`).
    pub echo: serde_json::Value,
    /// The study text (for locating keys in later errors).
    pub source: String,
}

/// A scattered parameter of the study: what a variant draws.
#[derive(Debug, Clone, PartialEq)]
pub struct Tolerance {
    /// `section.key`, e.g. `valve.mass_g`.
    pub path: String,
    /// Distribution in the file's unit.
    pub param: Param,
    /// Its key spec (unit, factor to SI).
    pub spec: ParamSpec,
}

struct Ctx<'a> {
    file: String,
    text: &'a str,
    /// Errors found so far that did not stop the validation (see [`Ctx::keep`]).
    errors: std::cell::RefCell<Vec<StudyError>>,
}

impl<'a> Ctx<'a> {
    fn new(path: &Path, text: &'a str) -> Ctx<'a> {
        Ctx {
            file: path.display().to_string(),
            text,
            errors: std::cell::RefCell::new(Vec::new()),
        }
    }

    fn err(&self, section: &str, key: &str, message: impl Into<String>) -> StudyError {
        let (line, key_text) = if key.is_empty() {
            (find_line(self.text, section, None), format!("[{section}]"))
        } else {
            (
                find_line(self.text, section, Some(key)),
                format!("[{section}] {key}"),
            )
        };
        StudyError::new(self.file.clone(), line, key_text, message)
    }

    /// Records an error and goes on validating the rest of the study.
    fn push(&self, e: StudyError) {
        self.errors.borrow_mut().push(e);
    }

    /// The value, or `None` after recording the error (validation goes on).
    fn keep<T>(&self, r: Result<T, StudyError>) -> Option<T> {
        match r {
            Ok(v) => Some(v),
            Err(e) => {
                self.push(e);
                None
            }
        }
    }

    /// Whether any error has been recorded.
    fn failed(&self) -> bool {
        !self.errors.borrow().is_empty()
    }

    /// Every recorded error as one, if there are any.
    fn take_errors(&self) -> Option<StudyError> {
        StudyError::combine(std::mem::take(&mut *self.errors.borrow_mut()))
    }
}

/// The candidate a misspelt name most likely meant: the same name in another case, a
/// name that only adds a unit suffix (`mass` → `mass_g`), or the closest name within a
/// small edit distance (optimal string alignment: a swap of two letters is one edit).
/// Up to 2 edits for names of up to 8 letters, 3 for longer ones: enough for a typo,
/// few enough that unrelated short names are not offered.
pub fn did_you_mean<'c>(word: &str, candidates: &[&'c str]) -> Option<&'c str> {
    let w = word.to_lowercase();
    if w.is_empty() {
        return None;
    }
    if let Some(c) = candidates.iter().find(|c| c.to_lowercase() == w) {
        return Some(*c);
    }
    if w.len() >= 3 {
        if let Some(c) = candidates
            .iter()
            .find(|c| c.to_lowercase().starts_with(&format!("{w}_")))
        {
            return Some(*c);
        }
    }
    let limit = if w.chars().count() <= 8 { 2 } else { 3 };
    candidates
        .iter()
        .map(|c| (strsim::osa_distance(&w, &c.to_lowercase()), *c))
        .filter(|(d, _)| *d <= limit)
        .min_by_key(|(d, _)| *d)
        .map(|(_, c)| c)
}

/// `"; did you mean `x`?"` when a candidate is near `word`, else empty.
fn suggestion(word: &str, candidates: &[&str], bracket: bool) -> String {
    match did_you_mean(word, candidates) {
        Some(c) if bracket => format!("; did you mean [{c}]?"),
        Some(c) => format!("; did you mean `{c}`?"),
        None => String::new(),
    }
}

/// A key of `table` that is not in `known` and looks like a misspelling of `wanted`
/// (for "missing required key" errors).
fn misspelt_as<'t>(table: &'t toml::Table, wanted: &str, known: &[&str]) -> Option<&'t str> {
    table
        .keys()
        .map(String::as_str)
        .filter(|k| !known.contains(k))
        .find(|k| did_you_mean(k, &[wanted]).is_some())
}

/// Files a study reads are read whole into memory: refuse anything larger than this
/// (a study of 100 000 criteria is about 15 MB; 64 MiB leaves room and stops `/dev/zero`
/// or a wrong file from filling the memory).
pub const MAX_STUDY_FILE_BYTES: u64 = 64 << 20;

/// Largest table file (lift table, cylinder-pressure table): a lift table every 0.01°
/// of one revolution is 36 000 rows, under 1 MB; 16 MiB is twenty times that.
pub const MAX_TABLE_FILE_BYTES: u64 = 16 << 20;

/// Reads a text file of at most `max_bytes`, refusing what is not a regular file (a
/// FIFO or a device would block or never end) before opening it. The error is a
/// sentence naming `what` and the path.
pub fn read_text_file(path: &Path, what: &str, max_bytes: u64) -> Result<String, String> {
    use std::io::Read;
    // `metadata` follows links and does not open the file: a FIFO is not blocked on.
    let meta = std::fs::metadata(path)
        .map_err(|e| format!("cannot read {what} {}: {e}", path.display()))?;
    let ft = meta.file_type();
    if !ft.is_file() {
        let kind = if ft.is_dir() {
            "a folder"
        } else {
            "not a regular file (a device, FIFO or socket)"
        };
        return Err(format!(
            "cannot read {what} {}: it is {kind}; expected a text file",
            path.display()
        ));
    }
    let limit = |n: u64| {
        format!(
            "{what} {} is larger than the limit of {} MiB (read {} bytes); is it the right file?",
            path.display(),
            max_bytes >> 20,
            n
        )
    };
    if meta.len() > max_bytes {
        return Err(limit(meta.len()));
    }
    let file = std::fs::File::open(path)
        .map_err(|e| format!("cannot read {what} {}: {e}", path.display()))?;
    // The size on disk may be 0 (files under /proc) or grow while read: cap the read.
    let mut bytes = Vec::new();
    file.take(max_bytes + 1)
        .read_to_end(&mut bytes)
        .map_err(|e| format!("cannot read {what} {}: {e}", path.display()))?;
    if bytes.len() as u64 > max_bytes {
        return Err(limit(bytes.len() as u64));
    }
    String::from_utf8(bytes).map_err(|e| {
        format!(
            "{what} {} is not UTF-8 text (byte {} is not valid): is it the right file?",
            path.display(),
            e.utf8_error().valid_up_to() + 1
        )
    })
}

/// A value from a file, quoted for an error message: at most 24 characters, control
/// characters escaped, so an error never echoes a whole line of an unrelated file.
fn quote_value(v: &str) -> String {
    const MAX: usize = 24;
    let mut out: String = v
        .chars()
        .take(MAX)
        .flat_map(|c| {
            if c.is_control() {
                c.escape_default().collect::<Vec<_>>()
            } else {
                vec![c]
            }
        })
        .collect();
    if v.chars().count() > MAX {
        out.push('…');
    }
    format!("`{out}`")
}

/// Line (1-based) of `key` in `[section]` (or of the section header when `key` is None),
/// by scanning the text: headers `[a]`, `[[a]]`, dotted keys `a.key`, inline tables. A
/// section written as a top-level value (`valve = 5`) is found at that line.
pub fn find_line(text: &str, section: &str, key: Option<&str>) -> Option<usize> {
    let section = section.split('#').next().unwrap_or(section); // "criteria#2" → "criteria"
    let mut current = String::new();
    let mut header_line = None;
    let mut root_value_line = None;
    for (i, raw) in text.lines().enumerate() {
        let line = raw.trim();
        if line.starts_with('[') {
            let name = line
                .trim_start_matches('[')
                .split(']')
                .next()
                .unwrap_or("")
                .trim()
                .to_string();
            current = name;
            if current == section && header_line.is_none() {
                header_line = Some(i + 1);
                if key.is_none() {
                    return header_line;
                }
            }
            continue;
        }
        if !line.contains('=') {
            continue;
        }
        let lhs = line
            .split('=')
            .next()
            .unwrap_or("")
            .trim()
            .trim_matches('"');
        if let Some(key) = key {
            if current == section && lhs == key {
                return Some(i + 1);
            }
            if current.is_empty() && lhs == format!("{section}.{key}") {
                return Some(i + 1);
            }
        }
        if current.is_empty() && root_value_line.is_none() && lhs == section {
            root_value_line = Some(i + 1);
        }
    }
    header_line.or(root_value_line)
}

fn value_as_f64(v: &toml::Value) -> Option<f64> {
    match v {
        toml::Value::Integer(i) => Some(*i as f64),
        toml::Value::Float(f) => Some(*f),
        _ => None,
    }
}

fn type_name(v: &toml::Value) -> &'static str {
    match v {
        toml::Value::String(_) => "a string",
        toml::Value::Integer(_) => "an integer",
        toml::Value::Float(_) => "a number",
        toml::Value::Boolean(_) => "a boolean",
        toml::Value::Datetime(_) => "a date",
        toml::Value::Array(_) => "an array",
        toml::Value::Table(_) => "a table",
    }
}

/// Reads one numeric key (fixed value or tolerance table).
fn read_param(
    ctx: &Ctx,
    section: &str,
    spec: &ParamSpec,
    v: &toml::Value,
) -> Result<Param, StudyError> {
    let param = match v {
        toml::Value::Integer(_) | toml::Value::Float(_) => {
            let x = value_as_f64(v).unwrap_or(f64::NAN);
            if !x.is_finite() {
                return Err(ctx.err(
                    section,
                    spec.key,
                    format!("expected a finite number in {}, got {x}", spec.unit),
                ));
            }
            Param::fixed(x)
        }
        toml::Value::Table(t) => {
            if !spec.tolerable {
                return Err(ctx.err(
                    section,
                    spec.key,
                    format!("is fixed by the drawing: expected a single number in {}, got a tolerance table", spec.unit),
                ));
            }
            let mut raw = RawTolerance::default();
            for (k, val) in t {
                if k == "truncate" {
                    match val {
                        toml::Value::Boolean(b) => raw.truncate = Some(*b),
                        other => {
                            return Err(ctx.err(
                                section,
                                spec.key,
                                format!(
                                    "`truncate` must be true or false, got {}",
                                    type_name(other)
                                ),
                            ))
                        }
                    }
                    continue;
                }
                let slot = match k.as_str() {
                    "mean" => &mut raw.mean,
                    "sd" => &mut raw.sd,
                    "min" => &mut raw.min,
                    "max" => &mut raw.max,
                    "mode" => &mut raw.mode,
                    "nominal" => &mut raw.nominal,
                    "tol" => &mut raw.tol,
                    "cp" => &mut raw.cp,
                    "lower" => &mut raw.lower,
                    "upper" => &mut raw.upper,
                    other => {
                        return Err(ctx.err(
                            section,
                            spec.key,
                            format!(
                                "unknown tolerance key `{other}`; expected {}",
                                param::TOLERANCE_KEYS.join(", ")
                            ),
                        ))
                    }
                };
                *slot = Some(value_as_f64(val).ok_or_else(|| {
                    ctx.err(
                        section,
                        spec.key,
                        format!("`{k}` must be a number, got {}", type_name(val)),
                    )
                })?);
            }
            raw.classify().map_err(|m| ctx.err(section, spec.key, m))?
        }
        other => {
            return Err(ctx.err(
                section,
                spec.key,
                format!(
                    "expected a number in {} or a tolerance table, got {}",
                    spec.unit,
                    type_name(other)
                ),
            ))
        }
    };
    check_rule(ctx, section, spec, &param)?;
    Ok(param)
}

/// Every value the parameter can take must obey its rule; a normal tail that crosses the
/// rule's bound is rejected unless it is truncated or lies more than 6 sd away.
fn check_rule(ctx: &Ctx, section: &str, spec: &ParamSpec, param: &Param) -> Result<(), StudyError> {
    let (lo, hi) = param.support();
    let nominal = param.nominal();
    let bad_nominal = !spec.rule.admits(nominal);
    let (lo_eff, hi_eff) = match param.distribution {
        Distribution::Normal { mean, sd } => (
            if lo.is_finite() { lo } else { mean - 6.0 * sd },
            if hi.is_finite() { hi } else { mean + 6.0 * sd },
        ),
        _ => (lo, hi),
    };
    if bad_nominal || !spec.rule.admits(lo_eff) || !spec.rule.admits(hi_eff) {
        let what = if param.is_fixed() {
            format!("got {nominal} {}", spec.unit)
        } else {
            format!(
                "{} reaches [{lo_eff:.6}, {hi_eff:.6}] {}; truncate it (lower = / upper =) or narrow it",
                param.describe(spec.unit),
                spec.unit
            )
        };
        let rule = match spec.rule {
            Rule::Positive if spec.unit == "g" => "a mass > 0".to_string(),
            r => r.expectation(),
        };
        return Err(ctx.err(section, spec.key, format!("expected {rule}; {what}")));
    }
    Ok(())
}

/// Reads a section's numeric keys against its spec. Every bad key of the section is
/// recorded in `ctx` (unknown keys with a suggestion, bad values, missing required
/// keys); the entries that could be read are returned.
fn read_section(ctx: &Ctx, spec: &SectionSpec, table: &toml::Table, skip: &[&str]) -> Section {
    let mut out = Section::new();
    let mut known: Vec<&str> = spec.params.iter().map(|p| p.key).collect();
    known.extend_from_slice(skip);
    for (k, v) in table {
        if skip.contains(&k.as_str()) {
            continue;
        }
        let Some(ps) = spec.params.iter().find(|p| p.key == k) else {
            ctx.push(ctx.err(
                spec.name,
                k,
                format!(
                    "unknown key{}; [{}] accepts: {}",
                    suggestion(k, &known, false),
                    spec.name,
                    known.join(", ")
                ),
            ));
            continue;
        };
        if let Some(param) = ctx.keep(read_param(ctx, spec.name, ps, v)) {
            out.insert(
                ps.key,
                Entry {
                    param,
                    spec: *ps,
                    given: true,
                },
            );
        }
    }
    for ps in &spec.params {
        if table.contains_key(ps.key) {
            continue;
        }
        match ps.default {
            Some(d) => {
                out.insert(
                    ps.key,
                    Entry {
                        param: Param::fixed(d),
                        spec: *ps,
                        given: false,
                    },
                );
            }
            None => {
                let hint = misspelt_as(table, ps.key, &known)
                    .map(|k| format!("; `{k}` is written instead: a misspelling of `{}`?", ps.key))
                    .unwrap_or_default();
                ctx.push(ctx.err(
                    spec.name,
                    "",
                    format!(
                        "missing required key `{}` ({}, {}){hint}",
                        ps.key, ps.unit, ps.doc
                    ),
                ))
            }
        }
    }
    out
}

fn get_table<'a>(
    ctx: &Ctx,
    root: &'a toml::Table,
    name: &str,
) -> Result<Option<&'a toml::Table>, StudyError> {
    match root.get(name) {
        None => Ok(None),
        Some(toml::Value::Table(t)) => Ok(Some(t)),
        Some(other) => Err(ctx.err(
            name,
            "",
            format!("expected a table [{name}], got {}", type_name(other)),
        )),
    }
}

fn get_string(
    ctx: &Ctx,
    t: &toml::Table,
    section: &str,
    key: &str,
) -> Result<Option<String>, StudyError> {
    match t.get(key) {
        None => Ok(None),
        Some(toml::Value::String(s)) => Ok(Some(s.clone())),
        Some(other) => Err(ctx.err(
            section,
            key,
            format!("expected a string, got {}", type_name(other)),
        )),
    }
}

fn get_integer(
    ctx: &Ctx,
    t: &toml::Table,
    section: &str,
    key: &str,
    min: i64,
    max: i64,
) -> Result<Option<i64>, StudyError> {
    match t.get(key) {
        None => Ok(None),
        Some(toml::Value::Integer(i)) if (min..=max).contains(i) => Ok(Some(*i)),
        Some(toml::Value::Integer(i)) => Err(ctx.err(
            section,
            key,
            format!("expected an integer in [{min}, {max}], got {i}"),
        )),
        Some(other) => Err(ctx.err(
            section,
            key,
            format!("expected an integer, got {}", type_name(other)),
        )),
    }
}

fn get_number(
    ctx: &Ctx,
    t: &toml::Table,
    section: &str,
    key: &str,
) -> Result<Option<f64>, StudyError> {
    match t.get(key) {
        None => Ok(None),
        Some(v) => match value_as_f64(v) {
            Some(x) if x.is_finite() => Ok(Some(x)),
            Some(x) => Err(ctx.err(section, key, format!("expected a finite number, got {x}"))),
            None => Err(ctx.err(
                section,
                key,
                format!("expected a number, got {}", type_name(v)),
            )),
        },
    }
}

/// Highest speed a study or `valvetol trace --speed` may name, rpm.
pub const MAX_RPM: f64 = 100_000.0;

/// The first pair of equal speeds `(earlier, later)` (0-based), sorting a copy: linear
/// after the sort, so long lists stay cheap.
fn first_repeat(list: &[f64]) -> Option<(usize, usize)> {
    let mut order: Vec<usize> = (0..list.len()).collect();
    order.sort_by(|&a, &b| list[a].total_cmp(&list[b]).then(a.cmp(&b)));
    order
        .windows(2)
        .filter(|w| list[w[0]] == list[w[1]])
        .map(|w| (w[0], w[1]))
        .min_by_key(|&(_, later)| later)
}

/// Speeds: a number, an array of numbers, or `{ from, to, step }`.
fn read_speeds(ctx: &Ctx, key: &str, v: &toml::Value) -> Result<Vec<f64>, StudyError> {
    let list = match v {
        toml::Value::Array(a) => a
            .iter()
            .map(|x| {
                value_as_f64(x).ok_or_else(|| {
                    ctx.err(
                        "study",
                        key,
                        format!("expected numbers in rpm, found {}", type_name(x)),
                    )
                })
            })
            .collect::<Result<Vec<_>, _>>()?,
        toml::Value::Table(t) => {
            let from = get_number(ctx, t, "study", key)?;
            let (Some(from), Some(to), Some(step)) = (
                from.or_else(|| t.get("from").and_then(value_as_f64)),
                t.get("to").and_then(value_as_f64),
                t.get("step").and_then(value_as_f64),
            ) else {
                return Err(ctx.err(
                    "study",
                    key,
                    "a speed range needs { from = …, to = …, step = … } in rpm",
                ));
            };
            if step.is_nan() || step <= 0.0 || to < from || ((to - from) / step) > 10_000.0 {
                return Err(ctx.err(
                    "study",
                    key,
                    format!("range needs step > 0, to ≥ from and at most 10 000 speeds (from {from}, to {to}, step {step})"),
                ));
            }
            let n = ((to - from) / step + 1e-9).floor() as usize;
            (0..=n).map(|i| from + step * i as f64).collect()
        }
        other => vec![value_as_f64(other).ok_or_else(|| {
            ctx.err(
                "study",
                key,
                format!(
                    "expected rpm as a number, an array or a range, got {}",
                    type_name(other)
                ),
            )
        })?],
    };
    if list.is_empty() {
        return Err(ctx.err("study", key, "expected at least one speed"));
    }
    for s in &list {
        if !(s.is_finite() && *s > 0.0 && *s <= MAX_RPM) {
            return Err(ctx.err(
                "study",
                key,
                format!("every speed must be in (0, {MAX_RPM}] rpm, got {s}"),
            ));
        }
    }
    if let Some((i, j)) = first_repeat(&list) {
        return Err(ctx.err(
            "study",
            key,
            format!(
                "{} rpm is listed twice (entries {} and {}): each speed is integrated and judged once, remove the repeat",
                list[j],
                i + 1,
                j + 1
            ),
        ));
    }
    Ok(list)
}

fn read_lift_table(
    ctx: &Ctx,
    study_file: &Path,
    name: &str,
) -> Result<(Vec<f64>, Vec<f64>), StudyError> {
    use lift_table::{LiftTable, LIFT_TABLE_MIN_POINTS};
    let (path, rows) = read_two_column_table(
        ctx,
        study_file,
        name,
        ("cam", "table_file"),
        ("lift table", "angle_deg, lift_mm", LIFT_TABLE_MIN_POINTS),
        |a, l| a.is_finite() && l.is_finite(),
    )?;
    let (angles_rad, lift_m): (Vec<f64>, Vec<f64>) = rows
        .iter()
        .map(|&(_, a, l)| (a.to_radians(), l * 1e-3))
        .unzip();
    // Checked here, where the file's lines are known, so that an error names the line
    // and the values as written (degrees, millimetres); the model builds the same table.
    if let Err(e) = LiftTable::new(&angles_rad, &lift_m) {
        let line_of = |point: usize| rows.get(point).map_or(0, |r| r.0);
        return Err(ctx.err(
            "cam",
            "table_file",
            format!(
                "lift table {} rejected: {}",
                path.display(),
                e.in_file_units(&line_of)
            ),
        ));
    }
    Ok((angles_rad, lift_m))
}

/// One row of a two-column table file: its line number (from 1) and its two numbers.
type TableRow = (usize, f64, f64);

/// Reads a table file of two numbers per row beside the study file (a relative name is
/// resolved against the study's folder): comma, semicolon, tab or space separated, `#`
/// comments and blank lines skipped, the first other line allowed to be a header.
/// Returns the path and each row's line number (from 1) and two numbers. The file must
/// be a regular file of at most [`MAX_TABLE_FILE_BYTES`]. A row that is not two numbers,
/// or that `accept` refuses, is an error at `key` naming the file, the line, the
/// offending value (never the whole line) and the `columns` expected; so is a file with
/// no rows (`what` names the table, `min_rows` is how many it needs).
fn read_two_column_table(
    ctx: &Ctx,
    study_file: &Path,
    name: &str,
    (section, key): (&str, &str),
    (what, columns, min_rows): (&str, &str, usize),
    accept: impl Fn(f64, f64) -> bool,
) -> Result<(PathBuf, Vec<TableRow>), StudyError> {
    let path = study_file.parent().unwrap_or(Path::new(".")).join(name);
    let text =
        read_text_file(&path, what, MAX_TABLE_FILE_BYTES).map_err(|m| ctx.err(section, key, m))?;
    let mut rows = Vec::new();
    let mut header_seen = false;
    for (i, line) in text.lines().enumerate() {
        let line = line.trim();
        if line.is_empty() || line.starts_with('#') {
            continue;
        }
        let cols: Vec<&str> = line
            .split([',', ';', '\t', ' '])
            .filter(|s| !s.is_empty())
            .collect();
        let parsed: Vec<Option<f64>> = cols.iter().map(|c| c.parse::<f64>().ok()).collect();
        let numbers: Option<Vec<f64>> = parsed.iter().copied().collect();
        match numbers {
            Some(v) if v.len() == 2 && accept(v[0], v[1]) => rows.push((i + 1, v[0], v[1])),
            // One header line, the first that is not a comment.
            _ if rows.is_empty() && !header_seen => header_seen = true,
            _ => {
                let found = if cols.len() != 2 {
                    format!("{} field(s)", cols.len())
                } else {
                    let bad = parsed
                        .iter()
                        .zip(&cols)
                        .find(|(p, _)| !p.is_some_and(f64::is_finite))
                        .map_or(cols[0], |(_, c)| *c);
                    format!("{} where a finite number belongs", quote_value(bad))
                };
                return Err(ctx.err(
                    section,
                    key,
                    format!(
                        "{}:{}: expected two numbers `{columns}`, found {found}",
                        path.display(),
                        i + 1
                    ),
                ));
            }
        }
    }
    if rows.is_empty() {
        return Err(ctx.err(
            section,
            key,
            format!(
                "{what} {} holds no rows of two numbers `{columns}` (at least {min_rows} are needed; \
                 the first line that is not a comment may be a header): is it the right file?",
                path.display()
            ),
        ));
    }
    Ok((path, rows))
}

/// Keys of `[study]`.
const STUDY_KEYS: [&str; 20] = [
    "name",
    "samples",
    "max_samples",
    "initial_samples",
    "seed",
    "camshaft_rpm",
    "engine_rpm",
    "revolutions",
    "settling_revolutions",
    "backend",
    "topology",
    "step_us",
    "orders",
    "confidence",
    "description",
    "overspeed_engine_rpm",
    "sampling",
    "history_camshaft_rpm",
    "history_engine_rpm",
    "history_band_variants",
];

/// Sections every topology may hold besides its own.
const COMMON_SECTIONS: [&str; 7] = [
    "study",
    "cam",
    "gas",
    "criteria",
    "correlation",
    "rare_event",
    "sensitivity",
];

/// Most variants a study (`samples`, `max_samples`) or `--samples` may ask for.
pub const MAX_SAMPLES: u64 = 1_000_000_000;

/// Largest seed: the study file's integers are signed 64-bit (TOML), so the command line
/// is held to the same cap.
pub const MAX_SEED: u64 = i64::MAX as u64;

/// The one check of a seed, for the study file and `--seed` alike.
///
/// # Errors
/// A sentence naming the accepted range.
pub fn check_seed(seed: u64) -> Result<u64, String> {
    if seed <= MAX_SEED {
        Ok(seed)
    } else {
        Err(format!(
            "expected an integer in [0, {MAX_SEED}], got {seed}"
        ))
    }
}

/// The one check of a sample count, for the study file and `--samples` alike.
///
/// # Errors
/// A sentence naming the accepted range.
pub fn check_samples(samples: u64) -> Result<u64, String> {
    if (1..=MAX_SAMPLES).contains(&samples) {
        Ok(samples)
    } else {
        Err(format!(
            "expected an integer in [1, {MAX_SAMPLES}], got {samples}"
        ))
    }
}

/// `"; [valve_sprng] in the file looks like a misspelling of it"` when an unknown
/// top-level name is near `wanted`, else empty.
fn misspelt_section(root: &toml::Table, wanted: &str) -> String {
    let known = |k: &str| {
        COMMON_SECTIONS.contains(&k)
            || Topology::ALL
                .iter()
                .any(|t| t.sections().iter().any(|s| s.name == k))
    };
    root.keys()
        .filter(|k| !known(k))
        .find(|k| did_you_mean(k, &[wanted]).is_some())
        .map(|k| format!("; [{k}] in the file looks like a misspelling of it"))
        .unwrap_or_default()
}

/// Every top-level name that is no section of this study is an error: a key written
/// above the first header (it belongs to no section), or an unknown section, with a
/// suggestion. `known` is the topology's sections and its name (None when the topology
/// is not known: then the sections of every topology are accepted here).
fn check_root_keys(ctx: &Ctx, root: &toml::Table, known: Option<(&[SectionSpec], &str)>) {
    let all_topologies: Vec<SectionSpec> =
        Topology::ALL.iter().flat_map(|t| t.sections()).collect();
    let sections: &[SectionSpec] = match known {
        Some((s, _)) => s,
        None => &all_topologies,
    };
    let mut names: Vec<&str> = COMMON_SECTIONS.to_vec();
    for s in sections {
        if !names.contains(&s.name) {
            names.push(s.name);
        }
    }
    for (k, v) in root {
        if names.contains(&k.as_str()) {
            continue;
        }
        if !matches!(v, toml::Value::Table(_) | toml::Value::Array(_)) {
            // `samples = 16` above `[study]`: TOML reads it as a top-level key.
            let owner = if STUDY_KEYS.contains(&k.as_str()) {
                Some("study".to_string())
            } else {
                std::iter::once(schema::cam_section())
                    .chain(sections.iter().cloned())
                    .find(|s| s.params.iter().any(|p| p.key == k))
                    .map(|s| s.name.to_string())
            };
            let line = find_line(ctx.text, k, None);
            let advice = match owner {
                Some(s) => format!("move it under [{s}]"),
                None => format!("keys belong under a section header ({})", names.join(", ")),
            };
            ctx.push(StudyError::new(
                ctx.file.clone(),
                line,
                format!("`{k}`"),
                format!(
                    "is written above the first [section] header, where it belongs to no section: {advice}"
                ),
            ));
            continue;
        }
        let (what, hint) = match known {
            Some((_, topology)) => {
                let other = Topology::ALL
                    .iter()
                    .find(|t| t.sections().iter().any(|s| s.name == k))
                    .filter(|_| did_you_mean(k, &names).is_none());
                (
                    format!("unknown section for topology {topology}"),
                    match other {
                        Some(t) => format!(" (it belongs to topology {t})"),
                        None => suggestion(k, &names, true),
                    },
                )
            }
            None => ("unknown section".to_string(), suggestion(k, &names, true)),
        };
        ctx.push(ctx.err(
            k,
            "",
            format!("{what}{hint}; expected: {}", names.join(", ")),
        ));
    }
}

/// Lines (1-based) of every header `header` (e.g. `[[criteria]]`), in order: one pass.
fn header_lines(lines: &[&str], header: &str) -> Vec<usize> {
    lines
        .iter()
        .enumerate()
        .filter(|(_, l)| l.trim().starts_with(header))
        .map(|(i, _)| i + 1)
        .collect()
}

/// Line (1-based) of `key = …` in the block that starts at the header `line` (up to the
/// next header); the header's line when the key is not written there.
fn key_line_in_block(lines: &[&str], line: Option<usize>, key: &str) -> Option<usize> {
    let start = line?;
    lines
        .iter()
        .enumerate()
        .skip(start)
        .take_while(|(_, l)| !l.trim_start().starts_with('['))
        .find(|(_, l)| {
            l.split_once('=')
                .is_some_and(|(k, _)| k.trim().trim_matches('"') == key)
        })
        .map(|(i, _)| i + 1)
        .or(line)
}

/// The header on a line, if it is one: (name, is an array-of-tables header).
fn parse_header(line: &str) -> Option<(String, bool)> {
    let l = line.trim();
    let array = l.starts_with("[[");
    let inner = l.strip_prefix(if array { "[[" } else { "[" })?;
    let name = inner.split(']').next()?.trim();
    let name: String = name
        .split('.')
        .map(|p| p.trim().trim_matches('"'))
        .collect::<Vec<_>>()
        .join(".");
    (!name.is_empty()).then_some((name, array))
}

/// A TOML syntax error, explained where the common mistakes can be recognised: a
/// section opened twice, a table and an array of tables of one name, a key with no
/// value, a key written twice.
fn syntax_error(ctx: &Ctx, e: &toml::de::Error) -> StudyError {
    let text = ctx.text;
    let line = e
        .span()
        .map(|s| text[..s.start.min(text.len())].matches('\n').count() + 1);
    let lines: Vec<&str> = text.lines().collect();
    let at = |l: usize| StudyError::new(ctx.file.clone(), Some(l), "(syntax)", String::new());
    let explained = line.and_then(|l| {
        let raw = lines.get(l - 1)?;
        // Headers seen before the error line: first line of each name and kind.
        let mut tables: BTreeMap<String, usize> = BTreeMap::new();
        let mut arrays: BTreeMap<String, usize> = BTreeMap::new();
        let mut current = String::new();
        let mut keys: BTreeMap<(String, String), usize> = BTreeMap::new();
        for (i, text_line) in lines.iter().enumerate().take(l - 1) {
            if let Some((name, array)) = parse_header(text_line) {
                if array {
                    arrays.entry(name.clone()).or_insert(i + 1);
                } else {
                    tables.entry(name.clone()).or_insert(i + 1);
                }
                current = name;
            } else if let Some((k, _)) = text_line.split_once('=') {
                let k = k.trim().trim_matches('"').to_string();
                if !k.starts_with('#') {
                    keys.entry((current.clone(), k)).or_insert(i + 1);
                }
            }
        }
        if let Some((name, array)) = parse_header(raw) {
            let root = name.split('.').next().unwrap_or(&name).to_string();
            let message = if !array {
                if let Some(first) = tables.get(&name) {
                    format!("section [{name}] is opened twice (lines {first} and {l}): write its keys under one [{name}] header")
                } else if let Some(first) = arrays.get(&root) {
                    format!("[{name}] cannot follow [[{root}]] (line {first}): `{root}` is a list of tables, so each entry is written under its own [[{root}]] header")
                } else if let Some((sub, first)) =
                    tables.iter().find(|(t, _)| t.starts_with(&format!("{name}.")))
                {
                    format!("[{name}] is opened after [{sub}] (line {first}) already created it: write [{name}] before its sub-tables, once")
                } else {
                    return None;
                }
            } else if let Some(first) = tables.get(&name) {
                format!("[[{name}]] cannot follow [{name}] (line {first}): write `{name}` either as one table [{name}] or as a list of [[{name}]] entries, not both")
            } else {
                return None;
            };
            let mut err = at(l);
            err.message = message;
            return Some(err);
        }
        let (k, v) = raw.split_once('=')?;
        let key = k.trim().trim_matches('"');
        let v = v.trim();
        let mut err = at(l);
        err.key = if current.is_empty() {
            format!("`{key}`")
        } else {
            format!("[{current}] {key}")
        };
        let digits = v.trim_start_matches(['+', '-']).replace('_', "");
        if !digits.is_empty()
            && digits.bytes().all(|b| b.is_ascii_digit())
            && v.replace('_', "").parse::<i64>().is_err()
        {
            // A study file's integers are signed 64-bit (TOML).
            err.message = format!(
                "expected an integer in [0, {MAX_SEED}], got {v}: a study file's integers stop at 2^63 − 1"
            );
            return Some(err);
        }
        if v.is_empty() || v.starts_with('#') {
            err.message = format!(
                "`{key}` has no value after `=`: give a number, a \"string\", an array [ … ] or a table {{ … }}"
            );
            return Some(err);
        }
        if let Some(first) = keys.get(&(current.clone(), key.to_string())) {
            err.message =
                format!("`{key}` is written twice in [{current}] (lines {first} and {l}): keep one");
            return Some(err);
        }
        None
    });
    explained.unwrap_or_else(|| {
        StudyError::new(
            ctx.file.clone(),
            line,
            "(syntax)",
            format!("not valid TOML: {}", e.message().trim()),
        )
    })
}

/// The `[gas]` keys that give the pressure table rather than a number.
const GAS_TABLE_KEYS: [&str; 3] = ["pressure_table", "crank_deg", "pressure_bar"];

fn number_array(ctx: &Ctx, key: &str, v: &toml::Value) -> Result<Vec<f64>, StudyError> {
    let toml::Value::Array(items) = v else {
        return Err(ctx.err(
            "gas",
            key,
            format!("expected an array of numbers, got {}", type_name(v)),
        ));
    };
    items
        .iter()
        .enumerate()
        .map(|(i, x)| {
            value_as_f64(x).ok_or_else(|| {
                ctx.err(
                    "gas",
                    key,
                    format!("entry {}: expected a number, got {}", i + 1, type_name(x)),
                )
            })
        })
        .collect()
}

/// The `[gas]` cylinder-pressure table: a CSV file (`pressure_table`) or two inline
/// arrays (`crank_deg`, `pressure_bar`), validated; errors name the CSV line or the
/// array entry.
fn read_gas_table(
    ctx: &Ctx,
    study_file: &Path,
    t: &toml::Table,
) -> Result<gas::CylinderPressure, StudyError> {
    use gas::CylinderPressure;
    let (file, crank, bar) = (
        t.get("pressure_table"),
        t.get("crank_deg"),
        t.get("pressure_bar"),
    );
    match (file, crank, bar) {
        (Some(_), None, None) => {
            let name = get_string(ctx, t, "gas", "pressure_table")?.unwrap_or_default();
            let (path, rows) = read_two_column_table(
                ctx,
                study_file,
                &name,
                ("gas", "pressure_table"),
                ("cylinder-pressure table", "crank_deg, pressure_bar", 2),
                // Non-finite values are CylinderPressure::new's to refuse, by row.
                |_, _| true,
            )?;
            let angles: Vec<f64> = rows.iter().map(|r| r.1).collect();
            let pressures: Vec<f64> = rows.iter().map(|r| r.2).collect();
            let lines: Vec<usize> = rows.iter().map(|r| r.0).collect();
            CylinderPressure::new(&angles, &pressures).map_err(|e| {
                let at = match e.row.and_then(|r| lines.get(r)) {
                    Some(l) => format!("{}:{l}", path.display()),
                    None => path.display().to_string(),
                };
                ctx.err(
                    "gas",
                    "pressure_table",
                    format!("cylinder-pressure table rejected: {at}: {}", e.message),
                )
            })
        }
        (None, Some(c), Some(b)) => {
            let angles = number_array(ctx, "crank_deg", c)?;
            let pressures = number_array(ctx, "pressure_bar", b)?;
            CylinderPressure::new(&angles, &pressures).map_err(|e| {
                let key = if e.in_pressure {
                    "pressure_bar"
                } else {
                    "crank_deg"
                };
                let at = e.row.map(|r| format!("entry {}: ", r + 1)).unwrap_or_default();
                ctx.err(
                    "gas",
                    key,
                    format!("cylinder-pressure table rejected: {at}{}", e.message),
                )
            })
        }
        (Some(_), _, _) => Err(ctx.err(
            "gas",
            "pressure_table",
            "give either pressure_table or the arrays crank_deg and pressure_bar, not both",
        )),
        (None, Some(_), None) => Err(ctx.err(
            "gas",
            "crank_deg",
            "crank_deg needs pressure_bar: one absolute pressure (bar) per crank angle",
        )),
        (None, None, Some(_)) => Err(ctx.err(
            "gas",
            "pressure_bar",
            "pressure_bar needs crank_deg: the crank angle (deg after firing TDC) of each pressure",
        )),
        (None, None, None) => Err(ctx.err(
            "gas",
            "",
            "missing the cylinder pressure: give pressure_table = \"p.csv\" (crank_deg, pressure_bar) or the arrays crank_deg and pressure_bar",
        )),
    }
}

/// The keys of `[study]`, read and checked (errors pushed to the context).
struct StudyKeys {
    /// `name`.
    name: String,
    /// `samples` (the most with `"auto"`).
    samples: u64,
    /// the rounds of `samples = "auto"`.
    auto_samples: Option<AutoSamples>,
    /// whether `samples` is written.
    samples_given: bool,
    /// `seed`.
    seed: u64,
    /// camshaft speeds, rpm (`None` when invalid).
    speeds: Option<Vec<f64>>,
    /// `revolutions`.
    revolutions: u32,
    /// `settling_revolutions`.
    settling: u32,
    /// `backend`.
    backend: BackendChoice,
    /// `topology` as written.
    topology: Option<String>,
    /// the topology it names.
    kind: Option<Topology>,
    /// that topology's sections.
    sections: Option<Vec<SectionSpec>>,
    /// `step_us`, s.
    step: Option<f64>,
    /// `orders`.
    orders: usize,
    /// `overspeed_engine_rpm`.
    overspeed_engine_rpm: Option<f64>,
    /// `history_camshaft_rpm` / `history_engine_rpm`, camshaft rpm.
    history_camshaft_rpm: Option<Vec<f64>>,
    /// `history_band_variants`.
    history_band_variants: Option<usize>,
    /// `confidence`.
    confidence: f64,
}

/// Reads and checks the `[study]` table, one group of keys after another (errors are
/// recorded in the order the keys are read).
fn read_study_keys(ctx: &Ctx, study_t: &toml::Table) -> StudyKeys {
    check_study_key_names(ctx, study_t);
    let name = read_study_name(ctx, study_t);
    let (samples, auto_samples) = read_samples(ctx, study_t);
    let samples_given = study_t.contains_key("samples");
    let seed = read_seed(ctx, study_t);
    let speeds = read_study_speeds(ctx, study_t);
    let (revolutions, settling) = read_revolutions(ctx, study_t);
    let backend = read_backend(ctx, study_t);
    let (topology, kind, sections) = read_topology(ctx, study_t);
    let step = read_step(ctx, study_t);
    let orders = read_orders(ctx, study_t);
    let overspeed_engine_rpm = read_overspeed(ctx, study_t, speeds.as_deref());
    let (history_camshaft_rpm, history_band_variants) =
        read_histories(ctx, study_t, speeds.as_deref());
    let confidence = read_confidence(ctx, study_t);
    check_description(ctx, study_t);

    StudyKeys {
        name,
        samples,
        auto_samples,
        samples_given,
        seed,
        speeds,
        revolutions,
        settling,
        backend,
        topology,
        kind,
        sections,
        step,
        orders,
        overspeed_engine_rpm,
        history_camshaft_rpm,
        history_band_variants,
        confidence,
    }
}

/// Checks that every key of `[study]` is one it accepts (suggesting the nearest for a typo).
fn check_study_key_names(ctx: &Ctx, study_t: &toml::Table) {
    for k in study_t.keys() {
        if !STUDY_KEYS.contains(&k.as_str()) {
            ctx.push(ctx.err(
                "study",
                k,
                format!(
                    "unknown key{}; [study] accepts: {}",
                    suggestion(k, &STUDY_KEYS, false),
                    STUDY_KEYS.join(", ")
                ),
            ));
        }
    }
}

/// The error for a required `[study]` key left out (`what` follows its name), naming a
/// misspelt key written in its place.
fn missing_study_key(ctx: &Ctx, study_t: &toml::Table, key: &str, what: String) -> StudyError {
    let hint = misspelt_as(study_t, key, &STUDY_KEYS)
        .map(|k| format!("; `{k}` is written instead: a misspelling of `{key}`?"))
        .unwrap_or_default();
    ctx.err(
        "study",
        "",
        format!("missing required key `{key}`{what}{hint}"),
    )
}

/// Reads `name` (required, not blank).
fn read_study_name(ctx: &Ctx, study_t: &toml::Table) -> String {
    match ctx.keep(get_string(ctx, study_t, "study", "name")) {
        Some(Some(n)) if n.trim().is_empty() => {
            ctx.push(ctx.err(
                "study",
                "name",
                "expected a study title, got an empty string: every output is titled with it",
            ));
            String::new()
        }
        Some(Some(n)) => n,
        Some(None) => {
            ctx.push(missing_study_key(ctx, study_t, "name", String::new()));
            String::new()
        }
        None => String::new(),
    }
}

/// Reads `samples` (a count or `"auto"`) and, with `"auto"` only, `max_samples` and
/// `initial_samples`: the sample count (the most with `"auto"`) and the rounds.
fn read_samples(ctx: &Ctx, study_t: &toml::Table) -> (u64, Option<AutoSamples>) {
    let auto = matches!(study_t.get("samples"), Some(toml::Value::String(a)) if a == "auto");
    let samples_limit = |key: &str| get_integer(ctx, study_t, "study", key, 1, MAX_SAMPLES as i64);
    if auto {
        let max = ctx
            .keep(samples_limit("max_samples"))
            .flatten()
            .unwrap_or(100_000) as u64;
        let initial = ctx
            .keep(samples_limit("initial_samples"))
            .flatten()
            .unwrap_or(256) as u64;
        if initial > max {
            ctx.push(ctx.err(
                "study",
                "initial_samples",
                format!("expected at most max_samples ({max}), got {initial}"),
            ));
        }
        (max, Some(AutoSamples { initial, max }))
    } else {
        if let Some(toml::Value::String(other)) = study_t.get("samples") {
            ctx.push(ctx.err(
                "study",
                "samples",
                format!("expected an integer or \"auto\", got \"{other}\""),
            ));
        }
        for key in ["max_samples", "initial_samples"] {
            if study_t.contains_key(key) {
                ctx.push(ctx.err(
                    "study",
                    key,
                    "only with samples = \"auto\" (a fixed sample count has no rounds)",
                ));
            }
        }
        let n = if matches!(study_t.get("samples"), Some(toml::Value::String(_))) {
            1000
        } else {
            ctx.keep(samples_limit("samples"))
                .flatten()
                .unwrap_or(DEFAULT_SAMPLES) as u64
        };
        (n, None)
    }
}

/// Reads `seed` (0 to `MAX_SEED`, 1 when left out).
fn read_seed(ctx: &Ctx, study_t: &toml::Table) -> u64 {
    ctx.keep(get_integer(
        ctx,
        study_t,
        "study",
        "seed",
        0,
        MAX_SEED as i64,
    ))
    .flatten()
    .unwrap_or(1) as u64
}

/// Reads the speeds, `camshaft_rpm` or `engine_rpm` (one of them, required), as camshaft
/// rpm (`None` when invalid).
fn read_study_speeds(ctx: &Ctx, study_t: &toml::Table) -> Option<Vec<f64>> {
    match (study_t.get("camshaft_rpm"), study_t.get("engine_rpm")) {
        (Some(v), None) => ctx.keep(read_speeds(ctx, "camshaft_rpm", v)),
        (None, Some(v)) => ctx
            .keep(read_speeds(ctx, "engine_rpm", v))
            .map(|l| l.into_iter().map(|s| s / 2.0).collect()),
        (Some(_), Some(_)) => {
            ctx.push(ctx.err(
                "study",
                "engine_rpm",
                "give either camshaft_rpm or engine_rpm, not both",
            ));
            None
        }
        (None, None) => {
            ctx.push(ctx.err(
                    "study",
                    "",
                    "missing speeds: give camshaft_rpm (or engine_rpm = 2 × camshaft) as a number, array or range",
                ));
            None
        }
    }
}

/// Reads `revolutions` and `settling_revolutions` and checks that at least one revolution
/// is left to measure.
fn read_revolutions(ctx: &Ctx, study_t: &toml::Table) -> (u32, u32) {
    let revolutions = ctx
        .keep(get_integer(ctx, study_t, "study", "revolutions", 1, 1000))
        .flatten()
        .unwrap_or(3) as u32;
    let settling = ctx
        .keep(get_integer(
            ctx,
            study_t,
            "study",
            "settling_revolutions",
            0,
            999,
        ))
        .flatten()
        .unwrap_or(2) as u32;
    if settling >= revolutions {
        ctx.push(ctx.err(
                "study",
                "settling_revolutions",
                format!("must be less than revolutions ({revolutions}) so at least one revolution is measured, got {settling}"),
            ));
    }
    (revolutions, settling)
}

/// Reads `backend` (`"cpu"`, `"gpu"` or `"auto"`, the default).
fn read_backend(ctx: &Ctx, study_t: &toml::Table) -> BackendChoice {
    match ctx
        .keep(get_string(ctx, study_t, "study", "backend"))
        .flatten()
        .as_deref()
    {
        None | Some("auto") => BackendChoice::Auto,
        Some("cpu") => BackendChoice::Cpu,
        Some("gpu") => BackendChoice::Gpu,
        Some(other) => {
            ctx.push(ctx.err(
                "study",
                "backend",
                format!(
                    "expected \"cpu\", \"gpu\" or \"auto\", got \"{other}\"{}",
                    suggestion(other, &["cpu", "gpu", "auto"], false)
                ),
            ));
            BackendChoice::Auto
        }
    }
}

/// The topology as written, the topology it names and that topology's sections.
type TopologyKeys = (Option<String>, Option<Topology>, Option<Vec<SectionSpec>>);

/// Reads `topology` (required, one of the known topologies).
fn read_topology(ctx: &Ctx, study_t: &toml::Table) -> TopologyKeys {
    let topology = match ctx.keep(get_string(ctx, study_t, "study", "topology")) {
        Some(Some(t)) => Some(t),
        Some(None) => {
            ctx.push(missing_study_key(
                ctx,
                study_t,
                "topology",
                format!(" (one of {})", Topology::names().join(", ")),
            ));
            None
        }
        None => None,
    };
    let kind = topology.as_deref().and_then(Topology::from_name);
    let sections = topology.as_deref().and_then(|topology| {
        let s = Topology::from_name(topology).map(Topology::sections);
        if s.is_none() {
            ctx.push(ctx.err(
                "study",
                "topology",
                format!(
                    "unknown topology \"{topology}\"{}; expected one of {}",
                    suggestion(topology, &Topology::names(), false),
                    Topology::names().join(", ")
                ),
            ));
        }
        s
    });
    (topology, kind, sections)
}

/// Reads `step_us` (optional, within [`MIN_STEP_US`, `MAX_STEP_US`]) as the step in s.
fn read_step(ctx: &Ctx, study_t: &toml::Table) -> Option<f64> {
    match ctx
        .keep(get_number(ctx, study_t, "study", "step_us"))
        .flatten()
    {
        None => None,
        Some(s) if (MIN_STEP_US..=MAX_STEP_US).contains(&s) => Some(s * 1e-6),
        Some(s) => {
            ctx.push(ctx.err(
                    "study",
                    "step_us",
                    format!(
                        "expected a step in [{}, {}] µs, got {s}{}",
                        MIN_STEP_US,
                        MAX_STEP_US,
                        if s > 0.0 && s < MIN_STEP_US {
                            " (a valve train's highest natural frequencies, tens of kHz, need steps of about 0.1–2 µs; leave step_us out to have it chosen from the network)"
                        } else {
                            ""
                        }
                    ),
                ));
            None
        }
    }
}

/// Reads `orders` (1 to 200, 12 when left out).
fn read_orders(ctx: &Ctx, study_t: &toml::Table) -> usize {
    ctx.keep(get_integer(ctx, study_t, "study", "orders", 1, 200))
        .flatten()
        .unwrap_or(12) as usize
}

/// Reads `overspeed_engine_rpm` (optional) and checks that it lies within the study's
/// `speeds` (camshaft rpm); no overspeed without valid speeds.
fn read_overspeed(ctx: &Ctx, study_t: &toml::Table, speeds: Option<&[f64]>) -> Option<f64> {
    match (
        ctx.keep(get_number(ctx, study_t, "study", "overspeed_engine_rpm"))
            .flatten(),
        speeds,
    ) {
        (Some(r), Some(speeds)) => {
            let lo = speeds.iter().copied().fold(f64::INFINITY, f64::min) * 2.0;
            let hi = speeds.iter().copied().fold(0.0, f64::max) * 2.0;
            if !(r.is_finite() && r >= lo && r <= hi) {
                ctx.push(ctx.err(
                        "study",
                        "overspeed_engine_rpm",
                        format!(
                            "expected an engine speed within the study's speeds ({lo} to {hi} rpm engine), \
                             so that each variant's jump speed is bracketed there; found {r}"
                        ),
                    ));
            }
            Some(r)
        }
        _ => None,
    }
}

/// Reads the time-history keys: the speeds to record (see [`read_history_speeds`]) and
/// `history_band_variants` (0 to 4096).
fn read_histories(
    ctx: &Ctx,
    study_t: &toml::Table,
    speeds: Option<&[f64]>,
) -> (Option<Vec<f64>>, Option<usize>) {
    let history_camshaft_rpm = read_history_speeds(ctx, study_t, speeds);
    let history_band_variants = ctx
        .keep(get_integer(
            ctx,
            study_t,
            "study",
            "history_band_variants",
            0,
            4096,
        ))
        .flatten()
        .map(|n| n as usize);
    (history_camshaft_rpm, history_band_variants)
}

/// Reads `confidence` (in (0.5, 1), 0.95 when left out or invalid).
fn read_confidence(ctx: &Ctx, study_t: &toml::Table) -> f64 {
    match ctx
        .keep(get_number(ctx, study_t, "study", "confidence"))
        .flatten()
    {
        None => 0.95,
        Some(c) if c > 0.5 && c < 1.0 => c,
        Some(c) => {
            ctx.push(ctx.err(
                "study",
                "confidence",
                format!("expected a confidence in (0.5, 1), got {c}"),
            ));
            0.95
        }
    }
}

/// Checks that `description` (optional free text) is a string.
fn check_description(ctx: &Ctx, study_t: &toml::Table) {
    if let Some(v) = study_t.get("description") {
        if !matches!(v, toml::Value::String(_)) {
            ctx.push(ctx.err(
                "study",
                "description",
                format!("expected a string, got {}", type_name(v)),
            ));
        }
    }
}

/// `[study] history_camshaft_rpm` or `history_engine_rpm` (= 2 × camshaft): the speeds
/// whose time histories the run records, each one of the study's `speeds` (camshaft rpm).
fn read_history_speeds(
    ctx: &Ctx,
    study_t: &toml::Table,
    speeds: Option<&[f64]>,
) -> Option<Vec<f64>> {
    let (key, factor, v) = match (
        study_t.get("history_camshaft_rpm"),
        study_t.get("history_engine_rpm"),
    ) {
        (None, None) => return None,
        (Some(_), Some(_)) => {
            ctx.push(ctx.err(
                "study",
                "history_engine_rpm",
                "give either history_camshaft_rpm or history_engine_rpm, not both",
            ));
            return None;
        }
        (Some(v), None) => ("history_camshaft_rpm", 1.0, v),
        (None, Some(v)) => ("history_engine_rpm", 0.5, v),
    };
    let items: Vec<&toml::Value> = match v {
        toml::Value::Array(a) => a.iter().collect(),
        o => vec![o],
    };
    let mut out = Vec::new();
    for (i, x) in items.iter().enumerate() {
        let Some(r) = value_as_f64(x).filter(|r| r.is_finite()) else {
            ctx.push(ctx.err(
                "study",
                key,
                format!(
                    "entry {}: expected a speed in rpm, got {}",
                    i + 1,
                    type_name(x)
                ),
            ));
            return None;
        };
        let cam = r * factor;
        if let Some(list) = speeds {
            if !list.iter().any(|s| (s - cam).abs() < 1e-9) {
                let shown: Vec<String> = list.iter().map(|s| format!("{}", s / factor)).collect();
                ctx.push(ctx.err(
                    "study",
                    key,
                    format!(
                        "entry {}: {r} rpm is not one of the study's speeds ({} rpm {}): histories are recorded at speeds the run integrates",
                        i + 1,
                        shown.join(", "),
                        if factor == 1.0 { "camshaft" } else { "engine" }
                    ),
                ));
                return None;
            }
        }
        if !out.iter().any(|s: &f64| (s - cam).abs() < 1e-9) {
            out.push(cam);
        }
    }
    Some(out)
}

/// Reads and checks the `[cam]` section: the lift law, the profile-error order and the
/// numeric keys (a lift table is read relative to the study file `path`).
fn read_cam(ctx: &Ctx, root: &toml::Table, path: &Path) -> (CamLawChoice, u32, Section) {
    let mut cam_law = CamLawChoice::Cycloidal;
    let mut profile_error_order = 30;
    let mut cam = Section::new();
    match ctx.keep(get_table(ctx, root, "cam")) {
        None => {}
        Some(None) => {
            let hint = misspelt_section(root, "cam");
            ctx.push(ctx.err("cam", "", format!("missing [cam] section{hint}")));
        }
        Some(Some(cam_t)) => {
            let cam_spec = schema::cam_section();
            let cam_text_keys = ["law", "table_file", "profile_error_order"];
            let mut cam_known: Vec<&str> = cam_spec.params.iter().map(|p| p.key).collect();
            cam_known.extend_from_slice(&cam_text_keys);
            let mut cam_spec_eff = cam_spec.clone();
            match ctx.keep(get_string(ctx, cam_t, "cam", "law")) {
                    None => {}
                    Some(None) => {
                        let hint = misspelt_as(cam_t, "law", &cam_known)
                            .map(|k| format!("; `{k}` is written instead: a misspelling of `law`?"))
                            .unwrap_or_default();
                        ctx.push(ctx.err(
                            "cam",
                            "",
                            format!("missing required key `law` (\"cycloidal\", \"polynomial_345\" or \"table\"){hint}"),
                        ));
                    }
                    Some(Some(law_name)) => match law_name.as_str() {
                        "cycloidal" => cam_law = CamLawChoice::Cycloidal,
                        "polynomial_345" => cam_law = CamLawChoice::Polynomial345,
                        "table" => {
                            // A measured table defines the lift and the event: those keys are not used.
                            for ps in &mut cam_spec_eff.params {
                                if matches!(ps.key, "lift_mm" | "rise_deg" | "return_deg") {
                                    ps.default = Some(0.0);
                                    ps.rule = Rule::NonNegative;
                                }
                            }
                            match ctx.keep(get_string(ctx, cam_t, "cam", "table_file")) {
                                None => {}
                                Some(None) => ctx.push(ctx.err(
                                    "cam",
                                    "law",
                                    "law = \"table\" needs table_file = \"lift.csv\"",
                                )),
                                Some(Some(file)) => {
                                    if let Some((angles_rad, lift_m)) =
                                        ctx.keep(read_lift_table(ctx, path, &file))
                                    {
                                        cam_law = CamLawChoice::Table { angles_rad, lift_m };
                                    }
                                }
                            }
                        }
                        other => ctx.push(ctx.err(
                            "cam",
                            "law",
                            format!(
                                "unknown cam law \"{other}\"{}; expected \"cycloidal\", \"polynomial_345\" or \"table\"",
                                suggestion(other, &["cycloidal", "polynomial_345", "table"], false)
                            ),
                        )),
                    },
                }
            let table_law =
                matches!(cam_t.get("law"), Some(toml::Value::String(l)) if l == "table");
            if !table_law && cam_t.contains_key("table_file") {
                ctx.push(ctx.err(
                    "cam",
                    "table_file",
                    "table_file is only used with law = \"table\"",
                ));
            }
            profile_error_order = ctx
                .keep(get_integer(
                    ctx,
                    cam_t,
                    "cam",
                    "profile_error_order",
                    1,
                    1000,
                ))
                .flatten()
                .unwrap_or(30) as u32;
            cam = read_section(ctx, &cam_spec_eff, cam_t, &cam_text_keys);
        }
    }

    (cam_law, profile_error_order, cam)
}

/// Reads and checks the component sections of the study's topology (`sections`; none
/// when the topology is unknown).
fn read_components(
    ctx: &Ctx,
    root: &toml::Table,
    sections: Option<&[SectionSpec]>,
    topology: Option<&str>,
) -> BTreeMap<String, Section> {
    // Component sections.
    let mut components = BTreeMap::new();
    for spec in sections.into_iter().flatten() {
        match ctx.keep(get_table(ctx, root, spec.name)) {
            None => {}
            Some(Some(t)) => {
                components.insert(spec.name.to_string(), read_section(ctx, spec, t, &[]));
            }
            Some(None) if spec.optional => {}
            Some(None) => {
                let hint = misspelt_section(root, spec.name);
                ctx.push(ctx.err(
                    spec.name,
                    "",
                    format!(
                        "missing section [{}] ({}) required by topology {}{hint}",
                        spec.name,
                        spec.doc,
                        topology.unwrap_or_default()
                    ),
                ))
            }
        }
    }

    components
}

/// Reads and checks the `[[criteria]]` (`confidence` is the study's default, `speeds`
/// its camshaft speeds when valid).
fn read_criteria(
    ctx: &Ctx,
    root: &toml::Table,
    text: &str,
    confidence: f64,
    speeds: Option<&[f64]>,
) -> Vec<Criterion> {
    // Criteria.
    let mut criteria = Vec::new();
    if let Some(v) = root.get("criteria") {
        match v {
                toml::Value::Array(items) => {
                    let lines: Vec<&str> = text.lines().collect();
                    let headers = header_lines(&lines, "[[criteria]]");
                    for (i, item) in items.iter().enumerate() {
                        let line = headers.get(i).copied();
                        let toml::Value::Table(t) = item else {
                            ctx.push(StudyError::new(
                                ctx.file.clone(),
                                line,
                                format!("[[criteria]] #{}", i + 1),
                                "each [[criteria]] entry must be a table",
                            ));
                            continue;
                        };
                        let c = read_criterion(
                            ctx,
                            t,
                            (i, line, lines.as_slice()),
                            confidence,
                            speeds,
                        );
                        if let Some(c) = ctx.keep(c) {
                            criteria.push(c);
                        }
                    }
                }
                _ => ctx.push(StudyError::new(
                    ctx.file.clone(),
                    text.lines()
                        .position(|l| l.trim_start().starts_with("[criteria"))
                        .map(|i| i + 1),
                    "[criteria]",
                    "criteria are written as [[criteria]] tables (one [[criteria]] header per criterion), not as a [criteria] or [criteria.name] table",
                )),
            }
    }

    criteria
}

/// Reads and checks `[sensitivity]`: the Sobol design's base rows, `None` without one.
fn read_sensitivity(ctx: &Ctx, root: &toml::Table) -> Option<u64> {
    let sobol_base_samples = match ctx.keep(get_table(ctx, root, "sensitivity")).flatten() {
        None => None,
        Some(t) => {
            const KEYS: [&str; 2] = ["method", "base_samples"];
            for k in t.keys() {
                if !KEYS.contains(&k.as_str()) {
                    ctx.push(ctx.err(
                        "sensitivity",
                        k,
                        format!(
                            "unknown key{}; [sensitivity] accepts: method, base_samples",
                            suggestion(k, &KEYS, false)
                        ),
                    ));
                }
            }
            match ctx.keep(get_string(ctx, t, "sensitivity", "method")) {
                None | Some(Some(_)) => {}
                Some(None) => ctx.push(ctx.err(
                    "sensitivity",
                    "",
                    "missing required key `method` (\"sobol\")",
                )),
            }
            if let Some(toml::Value::String(other)) = t.get("method") {
                if other != "sobol" {
                    ctx.push(ctx.err(
                        "sensitivity",
                        "method",
                        format!("expected \"sobol\", got \"{other}\""),
                    ));
                }
            }
            Some(
                ctx.keep(get_integer(
                    ctx,
                    t,
                    "sensitivity",
                    "base_samples",
                    2,
                    10_000_000,
                ))
                .flatten()
                .unwrap_or(256) as u64,
            )
        }
    };

    sobol_base_samples
}

impl Study {
    /// Reads and validates a study file: a regular file of at most
    /// [`MAX_STUDY_FILE_BYTES`].
    ///
    /// # Errors
    /// [`StudyError`] naming file, line, key and what was expected (every error of the
    /// study, see [`StudyError::also`]).
    pub fn load(path: &Path) -> Result<Study, StudyError> {
        let text = read_text_file(path, "the study file", MAX_STUDY_FILE_BYTES)
            .map_err(|m| StudyError::new(path.display().to_string(), None, "(file)", m))?;
        Study::parse(&text, path)
    }

    /// Validates study text; `path` names it in errors and anchors relative table files.
    ///
    /// # Errors
    /// [`StudyError`] naming file, line, key and what was expected. Every independent
    /// error is reported at once (see [`StudyError::also`]): each section's keys, every
    /// criterion, every unknown section; checks that need a valid earlier part (the
    /// sampling design needs the toleranced keys) run once that part is valid.
    pub fn parse(text: &str, path: &Path) -> Result<Study, StudyError> {
        let ctx = Ctx::new(path, text);
        let root: toml::Table = text
            .parse::<toml::Table>()
            .map_err(|e| syntax_error(&ctx, &e))?;
        let fail = |ctx: &Ctx| {
            ctx.take_errors()
                .unwrap_or_else(|| ctx.err("study", "", "invalid study"))
        };

        let study_t = match ctx.keep(get_table(&ctx, &root, "study")) {
            Some(Some(t)) => t,
            found => {
                if found.is_some() {
                    let hint = misspelt_section(&root, "study");
                    ctx.push(ctx.err("study", "", format!("missing [study] section{hint}")));
                }
                check_root_keys(&ctx, &root, None);
                return Err(fail(&ctx));
            }
        };
        let StudyKeys {
            name,
            samples,
            auto_samples,
            samples_given,
            seed,
            speeds,
            revolutions,
            settling,
            backend,
            topology,
            kind,
            sections,
            step,
            orders,
            overspeed_engine_rpm,
            history_camshaft_rpm,
            history_band_variants,
            confidence,
        } = read_study_keys(&ctx, study_t);

        let (cam_law, profile_error_order, cam) = read_cam(&ctx, &root, path);

        let mut components = read_components(&ctx, &root, sections.as_deref(), topology.as_deref());

        // [gas] (optional, any topology).
        let gas_pressure = match ctx.keep(get_table(&ctx, &root, "gas")).flatten() {
            Some(t) => {
                let spec = schema::gas_section();
                let section = read_section(&ctx, &spec, t, &GAS_TABLE_KEYS);
                components.insert("gas".to_string(), section);
                ctx.keep(read_gas_table(&ctx, path, t))
            }
            None => None,
        };

        let criteria = read_criteria(&ctx, &root, text, confidence, speeds.as_deref());

        let sobol_base_samples = read_sensitivity(&ctx, &root);

        // Unknown sections last, so a typo in a section name is reported as such.
        check_root_keys(&ctx, &root, sections.as_deref().zip(topology.as_deref()));

        if auto_samples.is_some() && root.get("criteria").is_none() {
            ctx.push(ctx.err(
                "study",
                "samples",
                "samples = \"auto\" samples until every criterion is decided, but the study has no [[criteria]]: give a sample count or add criteria",
            ));
        }
        let (Some(speeds), Some(topology), false) = (speeds, kind, ctx.failed()) else {
            return Err(fail(&ctx));
        };
        let echo = serde_json::to_value(&root).unwrap_or(serde_json::Value::Null);
        let mut study = Study {
            file: path.to_path_buf(),
            name,
            samples,
            auto_samples,
            sobol_base_samples,
            seed,
            speeds_camshaft_rpm: speeds,
            revolutions,
            settling_revolutions: settling,
            backend,
            topology,
            step,
            orders,
            confidence,
            overspeed_engine_rpm,
            history_camshaft_rpm,
            history_band_variants,
            cam_law,
            profile_error_order,
            cam,
            components,
            criteria,
            design: Design::default(),
            gas_pressure,
            echo,
            source: text.to_string(),
        };
        // The design names toleranced parameters: read it once the sections are valid.
        let tolerances = study.tolerances();
        let is_key = |p: &str| {
            p.split_once('.')
                .is_some_and(|(sec, key)| study.entry(sec, key).is_some())
        };
        study.design =
            design::read_design(&ctx, &root, study_t, &tolerances, &is_key, &study.criteria)?;
        if study.auto_samples.is_some() && study.design.plan == design::SamplingPlan::Lhs {
            // Rounds extend one index sequence; a Latin hypercube's strata depend on N, so
            // a larger final N would redraw the variants already run.
            return Err(ctx.err(
                "study",
                "sampling",
                "`lhs` cannot be combined with samples = \"auto\" (its strata depend on the \
                 final sample count); use `random` or `sobol`, or a fixed sample count",
            ));
        }
        if !samples_given {
            default_sample_count(&mut study);
        }
        Ok(study)
    }

    /// Builds a [`StudyError`] about a key of this study (for checks made after parsing).
    pub fn error(&self, section: &str, key: &str, message: impl Into<String>) -> StudyError {
        Ctx::new(&self.file, &self.source).err(section, key, message)
    }

    /// Every scattered parameter, in a fixed order (schema order: cam first, then the
    /// topology's sections), which is also the column order in `variants.csv`.
    pub fn tolerances(&self) -> Vec<Tolerance> {
        let mut out = Vec::new();
        let mut push = |section: &str, s: &Section, order: &[ParamSpec]| {
            for ps in order {
                if let Some(e) = s.get(ps.key) {
                    if !e.param.is_fixed() {
                        out.push(Tolerance {
                            path: format!("{section}.{}", ps.key),
                            param: e.param,
                            spec: e.spec,
                        });
                    }
                }
            }
        };
        push("cam", &self.cam, &schema::cam_section().params);
        for spec in self.topology.sections() {
            if let Some(s) = self.components.get(spec.name) {
                push(spec.name, s, &spec.params);
            }
        }
        if let Some(s) = self.components.get("gas") {
            push("gas", s, &schema::gas_section().params);
        }
        out
    }

    /// A section's entry, or None if the section is absent.
    pub fn entry(&self, section: &str, key: &str) -> Option<&Entry> {
        if section == "cam" {
            return self.cam.get(key);
        }
        self.components.get(section).and_then(|s| s.get(key))
    }
}

/// Reads the `index`-th `[[criteria]]` table (0-based) whose header is at `line`;
/// `lines` is the study text split into lines (for the line of each key), `speeds` the
/// study's speeds when they are valid. Unknown keys are recorded in `ctx` and reading
/// goes on; the first other error is returned.
fn read_criterion(
    ctx: &Ctx,
    t: &toml::Table,
    (index, line, lines): (usize, Option<usize>, &[&str]),
    default_confidence: f64,
    speeds: Option<&[f64]>,
) -> Result<Criterion, StudyError> {
    let table = CriterionTable {
        ctx,
        t,
        index,
        line,
        lines,
    };
    table.record_unknown_keys();
    let name = table.name()?;
    let (limit, below) = table.limit()?;
    let confidence = table.confidence(default_confidence)?;
    let target = table.target(limit, below)?;
    let speeds_camshaft_rpm = table.speeds_camshaft_rpm(speeds)?;
    Ok(Criterion {
        name,
        target,
        limit,
        below,
        confidence,
        speeds_camshaft_rpm,
        line,
    })
}

/// The keys a `[[criteria]]` table accepts.
const CRITERION_KEYS: [&str; 9] = [
    "name",
    "event",
    "metric",
    "quantile",
    "below",
    "above",
    "confidence",
    "camshaft_rpm",
    "engine_rpm",
];

/// One `[[criteria]]` table being read, with what its errors are located by.
struct CriterionTable<'a> {
    ctx: &'a Ctx<'a>,
    t: &'a toml::Table,
    /// Position among the `[[criteria]]` tables, 0-based.
    index: usize,
    /// Line of the table's header.
    line: Option<usize>,
    /// The study text split into lines.
    lines: &'a [&'a str],
}

impl CriterionTable<'_> {
    /// An error at `key` of this criterion, on the key's line.
    fn here(&self, key: &str, m: String) -> StudyError {
        StudyError::new(
            self.ctx.file.clone(),
            key_line_in_block(self.lines, self.line, key),
            format!("[[criteria]] #{} {key}", self.index + 1),
            m,
        )
    }

    /// A string key, None when absent.
    fn string(&self, k: &str) -> Result<Option<String>, StudyError> {
        match self.t.get(k) {
            None => Ok(None),
            Some(toml::Value::String(s)) => Ok(Some(s.clone())),
            Some(o) => Err(self.here(k, format!("expected a string, got {}", type_name(o)))),
        }
    }

    /// A finite number key, None when absent.
    fn number(&self, k: &str) -> Result<Option<f64>, StudyError> {
        match self.t.get(k) {
            None => Ok(None),
            Some(v) => match value_as_f64(v) {
                Some(x) if x.is_finite() => Ok(Some(x)),
                Some(x) => Err(self.here(k, format!("expected a finite number, got {x}"))),
                None => Err(self.here(k, format!("expected a number, got {}", type_name(v)))),
            },
        }
    }

    /// Records every key a criterion does not take (a sub-table most likely meant as the
    /// next criterion) in the context, so reading goes on.
    fn record_unknown_keys(&self) {
        for (k, v) in self.t {
            if CRITERION_KEYS.contains(&k.as_str()) {
                continue;
            }
            let message = if matches!(v, toml::Value::Table(_)) {
                format!(
                    "is a table: a [criteria.{k}] header after [[criteria]] adds it to the criterion above; \
                     a criterion holds only keys ({}), and each new criterion starts with its own [[criteria]] header",
                    CRITERION_KEYS.join(", ")
                )
            } else {
                format!(
                    "unknown key{}; [[criteria]] accepts: {}",
                    suggestion(k, &CRITERION_KEYS, false),
                    CRITERION_KEYS.join(", ")
                )
            };
            self.ctx.push(self.here(k, message));
        }
    }

    /// The criterion's title, required and not blank (the report and JUnit name it so).
    fn name(&self) -> Result<String, StudyError> {
        match self.string("name")? {
            None => {
                let hint = misspelt_as(self.t, "name", &CRITERION_KEYS)
                    .map(|k| format!("; `{k}` is written instead: a misspelling of `name`?"))
                    .unwrap_or_default();
                Err(self.here("name", format!("missing required key `name` (the criterion's title in the report){hint}")))
            }
            Some(n) if n.trim().is_empty() => Err(self.here(
                "name",
                "expected the criterion's title, got an empty string: the report and the JUnit file name each criterion by it".into(),
            )),
            Some(n) => Ok(n),
        }
    }

    /// The limit and its side: `(limit, true)` for `below`, `(limit, false)` for `above`.
    fn limit(&self) -> Result<(f64, bool), StudyError> {
        match (self.number("below")?, self.number("above")?) {
            (Some(l), None) => Ok((l, true)),
            (None, Some(l)) => Ok((l, false)),
            _ => Err(self.here(
                "below",
                "give exactly one of `below = limit` or `above = limit`".into(),
            )),
        }
    }

    /// The confidence the verdict needs, in (0.5, 1); the study's default when absent.
    fn confidence(&self, default_confidence: f64) -> Result<f64, StudyError> {
        match self.number("confidence")? {
            None => Ok(default_confidence),
            Some(c) if c > 0.5 && c < 1.0 => Ok(c),
            Some(c) => Err(self.here(
                "confidence",
                format!("expected a confidence in (0.5, 1), got {c}"),
            )),
        }
    }

    /// What is judged: an event's probability (below a limit in (0, 1)) or a metric's
    /// quantile (level 0.99865 unless given).
    fn target(&self, limit: f64, below: bool) -> Result<CriterionTarget, StudyError> {
        match (self.string("event")?, self.string("metric")?) {
            (Some(event), None) => {
                if !below {
                    return Err(self.here("above", "an event probability is judged with `below = limit`".into()));
                }
                if !(limit > 0.0 && limit < 1.0) {
                    return Err(self.here("below", format!("a probability limit must be in (0, 1), got {limit}")));
                }
                if self.t.contains_key("quantile") {
                    return Err(self.here("quantile", "`quantile` belongs to a `metric` criterion, not an `event` one".into()));
                }
                Ok(CriterionTarget::Probability { event })
            }
            (None, Some(metric)) => {
                let quantile = self.number("quantile")?.unwrap_or(0.99865);
                if !(quantile > 0.0 && quantile < 1.0) {
                    return Err(self.here("quantile", format!("expected a probability level in (0, 1), got {quantile}")));
                }
                Ok(CriterionTarget::Quantile { metric, quantile })
            }
            _ => Err(self.here(
                "event",
                "give exactly one of `event = \"…_loss\"` (a probability) or `metric = \"…\"` (a quantile)".into(),
            )),
        }
    }

    /// The speeds the criterion is judged at, camshaft rpm (empty: every speed), each one
    /// of the study's `speeds` when those are valid.
    fn speeds_camshaft_rpm(&self, speeds: Option<&[f64]>) -> Result<Vec<f64>, StudyError> {
        // The speeds, in either convention (as `[study]` takes them): `engine_rpm` is twice
        // the camshaft's on a four-stroke engine, and the criterion keeps camshaft rpm.
        let (speed_key, factor) = match (self.t.get("camshaft_rpm"), self.t.get("engine_rpm")) {
            (Some(_), Some(_)) => {
                return Err(self.here(
                    "engine_rpm",
                    "give the criterion's speeds as either camshaft_rpm or engine_rpm (= 2 × camshaft), not both".into(),
                ))
            }
            (None, Some(_)) => ("engine_rpm", 0.5),
            _ => ("camshaft_rpm", 1.0),
        };
        let Some(v) = self.t.get(speed_key) else {
            return Ok(Vec::new());
        };
        let list = self.speed_list(speed_key, factor, v)?;
        if let Some(speeds) = speeds {
            for s in &list {
                if !speeds.iter().any(|x| (x - s).abs() < 1e-9) {
                    let given: Vec<f64> = speeds.iter().map(|x| x / factor).collect();
                    return Err(self.here(
                        speed_key,
                        format!(
                            "{} rpm is not one of the study's speeds {given:?} ({})",
                            s / factor,
                            speed_key.replace('_', " ")
                        ),
                    ));
                }
            }
        }
        Ok(list)
    }

    /// The speeds listed under `speed_key` (one number or a non-empty list, none twice),
    /// times `factor` to camshaft rpm.
    fn speed_list(
        &self,
        speed_key: &str,
        factor: f64,
        v: &toml::Value,
    ) -> Result<Vec<f64>, StudyError> {
        let items: Vec<&toml::Value> = match v {
            toml::Value::Array(a) => a.iter().collect(),
            o => vec![o],
        };
        if items.is_empty() {
            return Err(self.here(
                speed_key,
                format!("expected one or more of the study's speeds, got an empty list: leave {speed_key} out to judge the criterion at every speed"),
            ));
        }
        let mut list = Vec::with_capacity(items.len());
        for (i, x) in items.iter().enumerate() {
            match value_as_f64(x) {
                Some(s) if s.is_finite() => list.push(s * factor),
                _ => {
                    return Err(self.here(
                        speed_key,
                        format!(
                            "entry {}: expected a speed in rpm, got {}",
                            i + 1,
                            type_name(x)
                        ),
                    ))
                }
            }
        }
        if let Some((i, j)) = first_repeat(&list) {
            return Err(self.here(
                speed_key,
                format!(
                    "{} rpm is listed twice (entries {} and {})",
                    list[j] / factor,
                    i + 1,
                    j + 1
                ),
            ));
        }
        Ok(list)
    }
}
