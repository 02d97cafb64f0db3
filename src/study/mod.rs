//! Study files: TOML → a validated [`Study`] (values kept in the file's units, with the
//! factor to SI beside each).
//!
//! Contract: [`Study::load`] either returns a study whose every value obeys its rule over
//! its whole distribution, or a [`StudyError`] naming the file, the line (where the key is
//! written), the key and what was expected. It never panics on any input. Unknown
//! sections and keys are rejected. The key reference is [`schema`].

pub mod design;
pub mod param;
pub mod schema;

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

pub use design::{Correlation, Design, RareEvent, SamplingPlan};
pub use param::{Distribution, Param, RawTolerance};
use schema::{ParamSpec, Rule, SectionSpec};

/// A bad study: where, which key, what was expected.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("{}{}: {key}: {message}", file, line.map(|l| format!(":{l}")).unwrap_or_default())]
pub struct StudyError {
    /// Study file as given.
    pub file: String,
    /// 1-based line of the key, when it could be found.
    pub line: Option<usize>,
    /// Section and key, e.g. `[valve] mass_g`.
    pub key: String,
    /// What is wrong and what was expected.
    pub message: String,
}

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
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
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
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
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

/// Variants of a study that gives no `samples` and has no criteria to decide.
pub const DEFAULT_SAMPLES: i64 = 1000;
/// `initial_samples` of the default `samples = "auto"`.
pub const DEFAULT_INITIAL_SAMPLES: u64 = 256;
/// `max_samples` of the default `samples = "auto"` (raised to what the criteria need).
pub const DEFAULT_MAX_SAMPLES: u64 = 100_000;

/// The sample count of a study whose file gives none: with criteria, one that can decide
/// them — `samples = "auto"` from [`DEFAULT_INITIAL_SAMPLES`] up to the larger of
/// [`DEFAULT_MAX_SAMPLES`] and the most any criterion needs before it can PASS at all
/// (`crate::preflight::min_samples_to_decide`: 2218 for P99.865 at 95 %, 2995 for an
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
        .filter_map(|c| crate::preflight::min_samples_to_decide(c).0)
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
    pub topology: String,
    /// Step override, s.
    pub step: Option<f64>,
    /// Camshaft orders of valve acceleration reported.
    pub orders: usize,
    /// Confidence of the reported intervals.
    pub confidence: f64,
    /// Engine speed the jump speed must stay above (`[study] overspeed_engine_rpm`): the
    /// summary gives the probability that a variant's jump speed is at or below it.
    pub overspeed_engine_rpm: Option<f64>,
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
    pub gas_pressure: Option<crate::model::gas::CylinderPressure>,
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
}

impl Ctx<'_> {
    fn err(&self, section: &str, key: &str, message: impl Into<String>) -> StudyError {
        let (line, key_text) = if key.is_empty() {
            (find_line(self.text, section, None), format!("[{section}]"))
        } else {
            (
                find_line(self.text, section, Some(key)),
                format!("[{section}] {key}"),
            )
        };
        StudyError {
            file: self.file.clone(),
            line,
            key: key_text,
            message: message.into(),
        }
    }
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

/// Reads a section's numeric keys against its spec.
fn read_section(
    ctx: &Ctx,
    spec: &SectionSpec,
    table: &toml::Table,
    skip: &[&str],
) -> Result<Section, StudyError> {
    let mut out = Section::new();
    for (k, v) in table {
        if skip.contains(&k.as_str()) {
            continue;
        }
        let Some(ps) = spec.params.iter().find(|p| p.key == k) else {
            let mut known: Vec<&str> = spec.params.iter().map(|p| p.key).collect();
            known.extend_from_slice(skip);
            return Err(ctx.err(
                spec.name,
                k,
                format!("unknown key; [{}] accepts: {}", spec.name, known.join(", ")),
            ));
        };
        out.insert(
            ps.key,
            Entry {
                param: read_param(ctx, spec.name, ps, v)?,
                spec: *ps,
                given: true,
            },
        );
    }
    for ps in &spec.params {
        if out.contains_key(ps.key) {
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
                return Err(ctx.err(
                    spec.name,
                    "",
                    format!(
                        "missing required key `{}` ({}, {})",
                        ps.key, ps.unit, ps.doc
                    ),
                ))
            }
        }
    }
    Ok(out)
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
        if !(s.is_finite() && *s > 0.0 && *s <= 100_000.0) {
            return Err(ctx.err(
                "study",
                key,
                format!("every speed must be in (0, 100000] rpm, got {s}"),
            ));
        }
    }
    Ok(list)
}

fn read_lift_table(
    ctx: &Ctx,
    study_file: &Path,
    name: &str,
) -> Result<(Vec<f64>, Vec<f64>), StudyError> {
    let (_, rows) = read_two_column_table(
        ctx,
        study_file,
        name,
        ("cam", "table_file"),
        ("lift table", "angle_deg, lift_mm"),
        |a, l| a.is_finite() && l.is_finite(),
    )?;
    Ok(rows
        .iter()
        .map(|&(_, a, l)| (a.to_radians(), l * 1e-3))
        .unzip())
}

/// One row of a two-column table file: its line number (from 1) and its two numbers.
type TableRow = (usize, f64, f64);

/// Reads a table file of two numbers per row beside the study file: comma, semicolon,
/// tab or space separated, `#` comments and blank lines skipped, the first other line
/// allowed to be a header. Returns the path and each row's line number (from 1) and two
/// numbers; a row that is not two numbers, or that `accept` refuses, is an error at
/// `key` naming the file, the line and the `columns` expected (`what` names the table).
fn read_two_column_table(
    ctx: &Ctx,
    study_file: &Path,
    name: &str,
    (section, key): (&str, &str),
    (what, columns): (&str, &str),
    accept: impl Fn(f64, f64) -> bool,
) -> Result<(PathBuf, Vec<TableRow>), StudyError> {
    let path = study_file.parent().unwrap_or(Path::new(".")).join(name);
    let text = std::fs::read_to_string(&path).map_err(|e| {
        ctx.err(
            section,
            key,
            format!("cannot read {what} {}: {e}", path.display()),
        )
    })?;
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
        let parsed: Option<Vec<f64>> = cols.iter().map(|c| c.parse::<f64>().ok()).collect();
        match parsed {
            Some(v) if v.len() == 2 && accept(v[0], v[1]) => rows.push((i + 1, v[0], v[1])),
            // One header line, the first that is not a comment.
            _ if rows.is_empty() && !header_seen => header_seen = true,
            _ => {
                return Err(ctx.err(
                    section,
                    key,
                    format!(
                        "{}:{}: expected two numbers `{columns}`, got `{line}`",
                        path.display(),
                        i + 1
                    ),
                ))
            }
        }
    }
    Ok((path, rows))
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
) -> Result<crate::model::gas::CylinderPressure, StudyError> {
    use crate::model::gas::CylinderPressure;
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
                ("cylinder-pressure table", "crank_deg, pressure_bar"),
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

impl Study {
    /// Reads and validates a study file.
    ///
    /// # Errors
    /// [`StudyError`] naming file, line, key and what was expected.
    pub fn load(path: &Path) -> Result<Study, StudyError> {
        let text = std::fs::read_to_string(path).map_err(|e| StudyError {
            file: path.display().to_string(),
            line: None,
            key: "(file)".into(),
            message: format!("cannot read the study file: {e}"),
        })?;
        Study::parse(&text, path)
    }

    /// Validates study text; `path` names it in errors and anchors relative table files.
    ///
    /// # Errors
    /// [`StudyError`] naming file, line, key and what was expected.
    pub fn parse(text: &str, path: &Path) -> Result<Study, StudyError> {
        let ctx = Ctx {
            file: path.display().to_string(),
            text,
        };
        let root: toml::Table = text.parse::<toml::Table>().map_err(|e| {
            let line = e
                .span()
                .map(|s| text[..s.start.min(text.len())].matches('\n').count() + 1);
            StudyError {
                file: ctx.file.clone(),
                line,
                key: "(syntax)".into(),
                message: format!("not valid TOML: {}", e.message()),
            }
        })?;

        let study_t = get_table(&ctx, &root, "study")?
            .ok_or_else(|| ctx.err("study", "", "missing [study] section"))?;
        const STUDY_KEYS: [&str; 17] = [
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
        ];
        for k in study_t.keys() {
            if !STUDY_KEYS.contains(&k.as_str()) {
                return Err(ctx.err(
                    "study",
                    k,
                    format!("unknown key; [study] accepts: {}", STUDY_KEYS.join(", ")),
                ));
            }
        }
        let name = get_string(&ctx, study_t, "study", "name")?
            .ok_or_else(|| ctx.err("study", "", "missing required key `name`"))?;
        let auto = matches!(study_t.get("samples"), Some(toml::Value::String(a)) if a == "auto");
        let samples_limit = |key: &str| get_integer(&ctx, study_t, "study", key, 1, 1_000_000_000);
        let (samples, auto_samples) = if auto {
            let max = samples_limit("max_samples")?.unwrap_or(100_000) as u64;
            let initial = samples_limit("initial_samples")?.unwrap_or(256) as u64;
            if initial > max {
                return Err(ctx.err(
                    "study",
                    "initial_samples",
                    format!("expected at most max_samples ({max}), got {initial}"),
                ));
            }
            (max, Some(AutoSamples { initial, max }))
        } else {
            if let Some(toml::Value::String(other)) = study_t.get("samples") {
                return Err(ctx.err(
                    "study",
                    "samples",
                    format!("expected an integer or \"auto\", got \"{other}\""),
                ));
            }
            for key in ["max_samples", "initial_samples"] {
                if study_t.contains_key(key) {
                    return Err(ctx.err(
                        "study",
                        key,
                        "only with samples = \"auto\" (a fixed sample count has no rounds)",
                    ));
                }
            }
            let n = samples_limit("samples")?.unwrap_or(DEFAULT_SAMPLES) as u64;
            (n, None)
        };
        let samples_given = study_t.contains_key("samples");
        let seed = get_integer(&ctx, study_t, "study", "seed", 0, i64::MAX)?.unwrap_or(1) as u64;
        let speeds = match (study_t.get("camshaft_rpm"), study_t.get("engine_rpm")) {
            (Some(v), None) => read_speeds(&ctx, "camshaft_rpm", v)?,
            (None, Some(v)) => read_speeds(&ctx, "engine_rpm", v)?.into_iter().map(|s| s / 2.0).collect(),
            (Some(_), Some(_)) => {
                return Err(ctx.err("study", "engine_rpm", "give either camshaft_rpm or engine_rpm, not both"))
            }
            (None, None) => {
                return Err(ctx.err(
                    "study",
                    "",
                    "missing speeds: give camshaft_rpm (or engine_rpm = 2 × camshaft) as a number, array or range",
                ))
            }
        };
        let revolutions =
            get_integer(&ctx, study_t, "study", "revolutions", 1, 1000)?.unwrap_or(3) as u32;
        let settling = get_integer(&ctx, study_t, "study", "settling_revolutions", 0, 999)?
            .unwrap_or(2) as u32;
        if settling >= revolutions {
            return Err(ctx.err(
                "study",
                "settling_revolutions",
                format!("must be less than revolutions ({revolutions}) so at least one revolution is measured, got {settling}"),
            ));
        }
        let backend = match get_string(&ctx, study_t, "study", "backend")?.as_deref() {
            None | Some("auto") => BackendChoice::Auto,
            Some("cpu") => BackendChoice::Cpu,
            Some("gpu") => BackendChoice::Gpu,
            Some(other) => {
                return Err(ctx.err(
                    "study",
                    "backend",
                    format!("expected \"cpu\", \"gpu\" or \"auto\", got \"{other}\""),
                ))
            }
        };
        let topology = get_string(&ctx, study_t, "study", "topology")?.ok_or_else(|| {
            ctx.err(
                "study",
                "",
                format!(
                    "missing required key `topology` (one of {})",
                    schema::TOPOLOGIES.join(", ")
                ),
            )
        })?;
        let Some(sections) = schema::topology_sections(&topology) else {
            return Err(ctx.err(
                "study",
                "topology",
                format!(
                    "unknown topology \"{topology}\"; expected one of {}",
                    schema::TOPOLOGIES.join(", ")
                ),
            ));
        };
        let step = match get_number(&ctx, study_t, "study", "step_us")? {
            None => None,
            Some(s) if s > 0.0 && s <= 1000.0 => Some(s * 1e-6),
            Some(s) => {
                return Err(ctx.err(
                    "study",
                    "step_us",
                    format!("expected a step in (0, 1000] µs, got {s}"),
                ))
            }
        };
        let orders = get_integer(&ctx, study_t, "study", "orders", 1, 200)?.unwrap_or(12) as usize;
        let overspeed_engine_rpm = match get_number(&ctx, study_t, "study", "overspeed_engine_rpm")?
        {
            None => None,
            Some(r) => {
                let lo = speeds.iter().copied().fold(f64::INFINITY, f64::min) * 2.0;
                let hi = speeds.iter().copied().fold(0.0, f64::max) * 2.0;
                if !(r.is_finite() && r >= lo && r <= hi) {
                    return Err(ctx.err(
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
        };
        let confidence = match get_number(&ctx, study_t, "study", "confidence")? {
            None => 0.95,
            Some(c) if c > 0.5 && c < 1.0 => c,
            Some(c) => {
                return Err(ctx.err(
                    "study",
                    "confidence",
                    format!("expected a confidence in (0.5, 1), got {c}"),
                ))
            }
        };
        if let Some(v) = study_t.get("description") {
            if !matches!(v, toml::Value::String(_)) {
                return Err(ctx.err(
                    "study",
                    "description",
                    format!("expected a string, got {}", type_name(v)),
                ));
            }
        }

        // [cam]
        let cam_t = get_table(&ctx, &root, "cam")?
            .ok_or_else(|| ctx.err("cam", "", "missing [cam] section"))?;
        let cam_spec = schema::cam_section();
        let law_name = get_string(&ctx, cam_t, "cam", "law")?.ok_or_else(|| {
            ctx.err(
                "cam",
                "",
                "missing required key `law` (\"cycloidal\", \"polynomial_345\" or \"table\")",
            )
        })?;
        let mut cam_spec_eff = cam_spec.clone();
        let cam_law = match law_name.as_str() {
            "cycloidal" => CamLawChoice::Cycloidal,
            "polynomial_345" => CamLawChoice::Polynomial345,
            "table" => {
                let file = get_string(&ctx, cam_t, "cam", "table_file")?
                    .ok_or_else(|| ctx.err("cam", "law", "law = \"table\" needs table_file = \"lift.csv\""))?;
                let (angles_rad, lift_m) = read_lift_table(&ctx, path, &file)?;
                // A measured table defines the lift and the event: those keys are not used.
                for ps in &mut cam_spec_eff.params {
                    if matches!(ps.key, "lift_mm" | "rise_deg" | "return_deg") {
                        ps.default = Some(0.0);
                        ps.rule = Rule::NonNegative;
                    }
                }
                CamLawChoice::Table { angles_rad, lift_m }
            }
            other => {
                return Err(ctx.err(
                    "cam",
                    "law",
                    format!("unknown cam law \"{other}\"; expected \"cycloidal\", \"polynomial_345\" or \"table\""),
                ))
            }
        };
        if !matches!(cam_law, CamLawChoice::Table { .. }) && cam_t.contains_key("table_file") {
            return Err(ctx.err(
                "cam",
                "table_file",
                "table_file is only used with law = \"table\"",
            ));
        }
        let profile_error_order =
            get_integer(&ctx, cam_t, "cam", "profile_error_order", 1, 1000)?.unwrap_or(30) as u32;
        let cam = read_section(
            &ctx,
            &cam_spec_eff,
            cam_t,
            &["law", "table_file", "profile_error_order"],
        )?;

        // Component sections.
        let mut components = BTreeMap::new();
        for spec in &sections {
            match get_table(&ctx, &root, spec.name)? {
                Some(t) => {
                    components.insert(spec.name.to_string(), read_section(&ctx, spec, t, &[])?);
                }
                None if spec.optional => {}
                None => {
                    return Err(ctx.err(
                        spec.name,
                        "",
                        format!(
                            "missing section [{}] ({}) required by topology {topology}",
                            spec.name, spec.doc
                        ),
                    ))
                }
            }
        }

        // [gas] (optional, any topology).
        let gas_pressure = match get_table(&ctx, &root, "gas")? {
            Some(t) => {
                let spec = schema::gas_section();
                let section = read_section(&ctx, &spec, t, &GAS_TABLE_KEYS)?;
                let pressure = read_gas_table(&ctx, path, t)?;
                components.insert("gas".to_string(), section);
                Some(pressure)
            }
            None => None,
        };

        // Criteria.
        let mut criteria = Vec::new();
        if let Some(v) = root.get("criteria") {
            let toml::Value::Array(items) = v else {
                return Err(ctx.err(
                    "criteria",
                    "",
                    "criteria are written as [[criteria]] tables",
                ));
            };
            for (i, item) in items.iter().enumerate() {
                let toml::Value::Table(t) = item else {
                    return Err(ctx.err("criteria", "", "each [[criteria]] entry must be a table"));
                };
                criteria.push(read_criterion(&ctx, t, i, confidence, &speeds)?);
            }
        }

        let sobol_base_samples = match get_table(&ctx, &root, "sensitivity")? {
            None => None,
            Some(t) => {
                for k in t.keys() {
                    if !["method", "base_samples"].contains(&k.as_str()) {
                        return Err(ctx.err(
                            "sensitivity",
                            k,
                            "unknown key; [sensitivity] accepts: method, base_samples",
                        ));
                    }
                }
                match get_string(&ctx, t, "sensitivity", "method")?.as_deref() {
                    Some("sobol") => {}
                    Some(other) => {
                        return Err(ctx.err(
                            "sensitivity",
                            "method",
                            format!("expected \"sobol\", got \"{other}\""),
                        ))
                    }
                    None => {
                        return Err(ctx.err(
                            "sensitivity",
                            "",
                            "missing required key `method` (\"sobol\")",
                        ))
                    }
                }
                Some(
                    get_integer(&ctx, t, "sensitivity", "base_samples", 2, 10_000_000)?
                        .unwrap_or(256) as u64,
                )
            }
        };

        // Unknown sections last, so a typo in a section name is reported as such.
        for k in root.keys() {
            const TOP: [&str; 7] = [
                "study",
                "cam",
                "gas",
                "criteria",
                "correlation",
                "rare_event",
                "sensitivity",
            ];
            let known = TOP.contains(&k.as_str()) || sections.iter().any(|s| s.name == k);
            if !known {
                let mut names: Vec<&str> = TOP.to_vec();
                names.extend(sections.iter().map(|s| s.name));
                return Err(ctx.err(
                    k,
                    "",
                    format!(
                        "unknown section for topology {topology}; expected: {}",
                        names.join(", ")
                    ),
                ));
            }
        }

        if auto_samples.is_some() && criteria.is_empty() {
            return Err(ctx.err(
                "study",
                "samples",
                "samples = \"auto\" samples until every criterion is decided, but the study has no [[criteria]]: give a sample count or add criteria",
            ));
        }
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
        // The design names toleranced parameters: read it once the sections are known.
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
        let ctx = Ctx {
            file: self.file.display().to_string(),
            text: &self.source,
        };
        ctx.err(section, key, message)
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
        for spec in schema::topology_sections(&self.topology).unwrap_or_default() {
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

fn read_criterion(
    ctx: &Ctx,
    t: &toml::Table,
    index: usize,
    default_confidence: f64,
    speeds: &[f64],
) -> Result<Criterion, StudyError> {
    const KEYS: [&str; 8] = [
        "name",
        "event",
        "metric",
        "quantile",
        "below",
        "above",
        "confidence",
        "camshaft_rpm",
    ];
    let line = nth_criteria_line(ctx.text, index);
    let here = |key: &str, m: String| StudyError {
        file: ctx.file.clone(),
        line,
        key: format!("[[criteria]] #{} {key}", index + 1),
        message: m,
    };
    for k in t.keys() {
        if !KEYS.contains(&k.as_str()) {
            return Err(here(
                k,
                format!("unknown key; [[criteria]] accepts: {}", KEYS.join(", ")),
            ));
        }
    }
    let s = |k: &str| -> Result<Option<String>, StudyError> {
        match t.get(k) {
            None => Ok(None),
            Some(toml::Value::String(s)) => Ok(Some(s.clone())),
            Some(o) => Err(here(k, format!("expected a string, got {}", type_name(o)))),
        }
    };
    let n = |k: &str| -> Result<Option<f64>, StudyError> {
        match t.get(k) {
            None => Ok(None),
            Some(v) => match value_as_f64(v) {
                Some(x) if x.is_finite() => Ok(Some(x)),
                _ => Err(here(
                    k,
                    format!("expected a finite number, got {}", type_name(v)),
                )),
            },
        }
    };
    let name = s("name")?.ok_or_else(|| here("name", "missing required key `name`".into()))?;
    let (limit, below) = match (n("below")?, n("above")?) {
        (Some(l), None) => (l, true),
        (None, Some(l)) => (l, false),
        _ => {
            return Err(here(
                "below",
                "give exactly one of `below = limit` or `above = limit`".into(),
            ))
        }
    };
    let confidence = match n("confidence")? {
        None => default_confidence,
        Some(c) if c > 0.5 && c < 1.0 => c,
        Some(c) => {
            return Err(here(
                "confidence",
                format!("expected a confidence in (0.5, 1), got {c}"),
            ))
        }
    };
    let target = match (s("event")?, s("metric")?) {
        (Some(event), None) => {
            if !below {
                return Err(here("above", "an event probability is judged with `below = limit`".into()));
            }
            if !(limit > 0.0 && limit < 1.0) {
                return Err(here("below", format!("a probability limit must be in (0, 1), got {limit}")));
            }
            if t.contains_key("quantile") {
                return Err(here("quantile", "`quantile` belongs to a `metric` criterion, not an `event` one".into()));
            }
            CriterionTarget::Probability { event }
        }
        (None, Some(metric)) => {
            let quantile = n("quantile")?.unwrap_or(0.99865);
            if !(quantile > 0.0 && quantile < 1.0) {
                return Err(here("quantile", format!("expected a probability level in (0, 1), got {quantile}")));
            }
            CriterionTarget::Quantile { metric, quantile }
        }
        _ => {
            return Err(here(
                "event",
                "give exactly one of `event = \"…_loss\"` (a probability) or `metric = \"…\"` (a quantile)".into(),
            ))
        }
    };
    let speeds_camshaft_rpm = match t.get("camshaft_rpm") {
        None => Vec::new(),
        Some(v) => {
            let list: Vec<f64> = match v {
                toml::Value::Array(a) => a.iter().filter_map(value_as_f64).collect(),
                o => value_as_f64(o).into_iter().collect(),
            };
            for s in &list {
                if !speeds.iter().any(|x| (x - s).abs() < 1e-9) {
                    return Err(here(
                        "camshaft_rpm",
                        format!("{s} rpm is not one of the study's speeds {speeds:?}"),
                    ));
                }
            }
            list
        }
    };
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

fn nth_criteria_line(text: &str, index: usize) -> Option<usize> {
    text.lines()
        .enumerate()
        .filter(|(_, l)| l.trim().starts_with("[[criteria]]"))
        .nth(index)
        .map(|(i, _)| i + 1)
}
