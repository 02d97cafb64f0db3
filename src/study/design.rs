//! The sampling design of a study: `[study] sampling`, `[[correlation]]` groups and the
//! `[rare_event]` importance-sampling proposal.
//!
//! Contract: `read_design` either returns a [`Design`] whose every correlation matrix is
//! symmetric, has a unit diagonal, entries in [−1, 1] and is positive definite (it has a
//! Cholesky factor), whose parameters are toleranced keys of the study each in at most one
//! group, and whose importance proposal names toleranced keys with a scale in [1, 10] — or a
//! [`StudyError`] naming the file, the line, the key and what was expected. What the
//! design does to the draws is [`crate::sampling`]'s.

use std::collections::BTreeMap;

use super::{type_name, value_as_f64, Criterion, CriterionTarget, Ctx, StudyError, Tolerance};

/// How the variants' uniforms are placed (`[study] sampling`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, serde::Serialize)]
#[serde(rename_all = "snake_case")]
pub enum SamplingPlan {
    /// Independent counter-based draws (the default).
    #[default]
    Random,
    /// Latin hypercube: each dimension's N strata used once.
    Lhs,
    /// Owen-scrambled Sobol points.
    Sobol,
}

impl SamplingPlan {
    /// The name written in a study file.
    pub fn as_str(&self) -> &'static str {
        match self {
            SamplingPlan::Random => "random",
            SamplingPlan::Lhs => "lhs",
            SamplingPlan::Sobol => "sobol",
        }
    }
}

/// One `[[correlation]]` group: a correlation matrix on the normal scores of its
/// parameters (a Gaussian copula).
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct Correlation {
    /// Tolerance paths, e.g. `cam_contact.stiffness_n_per_mm`, in matrix order.
    pub params: Vec<String>,
    /// Normal-score correlation matrix (row-major, symmetric, unit diagonal).
    pub matrix: Vec<Vec<f64>>,
}

impl Correlation {
    /// The lower Cholesky factor (row-major) of the group's matrix — `L` of the Gaussian
    /// copula, `u' = Φ(L·Φ⁻¹(u))` (`crate::sampling::copula`); `None` when the matrix is
    /// not positive definite, which a validated study's never is.
    pub fn cholesky(&self) -> Option<Vec<Vec<f64>>> {
        cholesky(&self.matrix)
    }
}

/// The lower Cholesky factor (row-major) of a symmetric matrix, or None when the matrix
/// is not positive definite.
pub fn cholesky(m: &[Vec<f64>]) -> Option<Vec<Vec<f64>>> {
    let n = m.len();
    let a = nalgebra::DMatrix::from_fn(n, n, |i, j| m[i][j]);
    let l = a.cholesky()?.l();
    // nalgebra accepts a matrix whose pivots are tiny but positive; a correlation of ±1
    // (or a set of them that is singular) must be rejected: it would make one parameter
    // a function of the others, which is not a tolerance. 1e-10 on a unit diagonal.
    if (0..n).any(|i| l[(i, i)].is_nan() || l[(i, i)] <= 1e-10) {
        return None;
    }
    Some(
        (0..n)
            .map(|i| (0..n).map(|j| l[(i, j)]).collect())
            .collect(),
    )
}

/// The `[rare_event]` section: an importance-sampling proposal for one event.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct RareEvent {
    /// Estimator: only `importance`.
    pub method: String,
    /// Event metric whose probability is estimated, e.g. `cam_contact_loss`.
    pub event: String,
    /// Factor on the normal score's standard deviation in the proposal.
    pub scale: f64,
    /// Shift of the proposal's normal score per parameter, in standard deviations.
    pub shift: BTreeMap<String, f64>,
    /// Parameters drawn from the proposal (all toleranced parameters when not given).
    pub params: Vec<String>,
}

/// The sampling design of a study.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct Design {
    /// `[study] sampling`.
    pub plan: SamplingPlan,
    /// `[[correlation]]` groups.
    pub correlations: Vec<Correlation>,
    /// `[rare_event]`.
    pub rare_event: Option<RareEvent>,
}

/// Dimensions a Sobol plan can give (`sobol_burley::NUM_DIMENSIONS`).
pub const SOBOL_MAX_DIMENSIONS: usize = sobol_burley::NUM_DIMENSIONS as usize;

/// Checks that a plan has enough dimensions for `tolerances` toleranced parameters plus
/// the two phase draws.
///
/// # Errors
/// A sentence naming the limit.
pub fn check_dimensions(plan: SamplingPlan, tolerances: usize) -> Result<(), String> {
    let needed = tolerances + 2;
    if plan == SamplingPlan::Sobol && needed > SOBOL_MAX_DIMENSIONS {
        return Err(format!(
            "sampling = \"sobol\" gives at most {SOBOL_MAX_DIMENSIONS} dimensions, and this study needs {needed} ({tolerances} tolerances + 2 phases); use \"lhs\" or \"random\""
        ));
    }
    Ok(())
}

/// Line of `key = …` inside the `n`-th `[[name]]` table (0-based), else its header line.
fn nth_table_key_line(text: &str, name: &str, n: usize, key: &str) -> Option<usize> {
    let header = format!("[[{name}]]");
    let mut seen = None;
    let mut header_line = None;
    for (i, raw) in text.lines().enumerate() {
        let line = raw.trim();
        if line.starts_with('[') {
            if line.starts_with(&header) {
                let k = seen.map_or(0, |s: usize| s + 1);
                seen = Some(k);
                if k == n {
                    header_line = Some(i + 1);
                } else if k > n {
                    break;
                }
            } else if header_line.is_some() {
                break;
            }
            continue;
        }
        if header_line.is_some() {
            if let Some((k, _)) = line.split_once('=') {
                if k.trim().trim_matches('"') == key {
                    return Some(i + 1);
                }
            }
        }
    }
    header_line
}

/// Reads the sampling design; `tolerances` are the study's scattered parameters and
/// `is_key` tells whether `section.key` is a numeric key of the study.
pub(super) fn read_design(
    ctx: &Ctx,
    root: &toml::Table,
    study_t: &toml::Table,
    tolerances: &[Tolerance],
    is_key: &dyn Fn(&str) -> bool,
    criteria: &[Criterion],
) -> Result<Design, StudyError> {
    let plan = read_plan(ctx, study_t)?;
    check_dimensions(plan, tolerances.len()).map_err(|m| ctx.err("study", "sampling", m))?;
    let toleranced = |p: &str| toleranced_key(tolerances, is_key, p);
    let correlations = read_correlations(ctx, root, &toleranced)?;
    let rare_event = read_rare_event_section(ctx, root, &toleranced, criteria)?;
    Ok(Design {
        plan,
        correlations,
        rare_event,
    })
}

/// Reads `[study] sampling` (random when absent).
fn read_plan(ctx: &Ctx, study_t: &toml::Table) -> Result<SamplingPlan, StudyError> {
    Ok(match study_t.get("sampling") {
        None => SamplingPlan::Random,
        Some(toml::Value::String(s)) => match s.as_str() {
            "random" => SamplingPlan::Random,
            "lhs" => SamplingPlan::Lhs,
            "sobol" => SamplingPlan::Sobol,
            other => {
                return Err(ctx.err(
                    "study",
                    "sampling",
                    format!("expected \"random\", \"lhs\" or \"sobol\", got \"{other}\""),
                ))
            }
        },
        Some(other) => {
            return Err(ctx.err(
                "study",
                "sampling",
                format!(
                    "expected \"random\", \"lhs\" or \"sobol\", got {}",
                    type_name(other)
                ),
            ))
        }
    })
}

/// Whether `p` is a toleranced key, or why not (with `{}` left for what it cannot be).
fn toleranced_key(
    tolerances: &[Tolerance],
    is_key: &dyn Fn(&str) -> bool,
    p: &str,
) -> Result<(), String> {
    if tolerances.iter().any(|t| t.path == p) {
        Ok(())
    } else if is_key(p) {
        Err(format!(
            "`{p}` has no tolerance (it is a single number): only scattered parameters can be {{}}"
        ))
    } else {
        Err(format!(
            "unknown parameter `{p}`; expected `section.key` of a toleranced key, one of: {}",
            tolerances
                .iter()
                .map(|t| t.path.as_str())
                .collect::<Vec<_>>()
                .join(", ")
        ))
    }
}

/// Reads the `[[correlation]]` groups, in file order.
fn read_correlations(
    ctx: &Ctx,
    root: &toml::Table,
    toleranced: &dyn Fn(&str) -> Result<(), String>,
) -> Result<Vec<Correlation>, StudyError> {
    let mut correlations = Vec::new();
    if let Some(v) = root.get("correlation") {
        let toml::Value::Array(items) = v else {
            return Err(ctx.err(
                "correlation",
                "",
                "correlations are written as [[correlation]] tables",
            ));
        };
        for (gi, item) in items.iter().enumerate() {
            let group = read_correlation(ctx, gi, item, toleranced, &correlations)?;
            correlations.push(group);
        }
    }
    Ok(correlations)
}

/// Reads `[[correlation]]` entry `gi`, given the groups read before it.
fn read_correlation(
    ctx: &Ctx,
    gi: usize,
    item: &toml::Value,
    toleranced: &dyn Fn(&str) -> Result<(), String>,
    earlier: &[Correlation],
) -> Result<Correlation, StudyError> {
    let here = |key: &str, m: String| {
        StudyError::new(
            ctx.file.clone(),
            nth_table_key_line(ctx.text, "correlation", gi, key),
            format!("[[correlation]] #{} {key}", gi + 1),
            m,
        )
    };
    let toml::Value::Table(t) = item else {
        return Err(here(
            "",
            "each [[correlation]] entry must be a table".into(),
        ));
    };
    for k in t.keys() {
        if !["params", "matrix", "coefficient"].contains(&k.as_str()) {
            return Err(here(
                k,
                "unknown key; [[correlation]] accepts: params, matrix, coefficient".into(),
            ));
        }
    }
    let params = correlation_params(t, &here, toleranced, earlier)?;
    let matrix = correlation_matrix(t, params.len(), &here)?;
    let key = if t.contains_key("matrix") {
        "matrix"
    } else {
        "coefficient"
    };
    check_correlation_matrix(&matrix).map_err(|m| here(key, m))?;
    Ok(Correlation { params, matrix })
}

/// Reads and checks a correlation group's `params`: two or more toleranced keys, none
/// listed twice or already in an `earlier` group.
fn correlation_params(
    t: &toml::Table,
    here: &dyn Fn(&str, String) -> StudyError,
    toleranced: &dyn Fn(&str) -> Result<(), String>,
    earlier: &[Correlation],
) -> Result<Vec<String>, StudyError> {
    let params: Vec<String> = match t.get("params") {
        Some(toml::Value::Array(a)) => a
            .iter()
            .map(|x| match x {
                toml::Value::String(s) => Ok(s.clone()),
                o => Err(here(
                    "params",
                    format!("expected parameter names as strings, got {}", type_name(o)),
                )),
            })
            .collect::<Result<_, _>>()?,
        _ => {
            return Err(here(
                "params",
                "expected params = [\"section.key\", \"section.key\", …] (two or more toleranced parameters)".into(),
            ))
        }
    };
    if params.len() < 2 {
        return Err(here(
            "params",
            format!(
                "a correlation needs at least two parameters, got {}",
                params.len()
            ),
        ));
    }
    for (i, p) in params.iter().enumerate() {
        toleranced(p).map_err(|m| here("params", m.replace("{}", "correlated")))?;
        if params[..i].contains(p) {
            return Err(here("params", format!("`{p}` is listed twice")));
        }
        for (gj, g) in earlier.iter().enumerate() {
            if g.params.contains(p) {
                return Err(here(
                    "params",
                    format!(
                        "`{p}` is already in [[correlation]] #{}: a parameter belongs to at most one group (merge the groups into one matrix)",
                        gj + 1
                    ),
                ));
            }
        }
    }
    Ok(params)
}

/// Reads a correlation group's `matrix` (or the `coefficient` of a pair) for `n`
/// parameters, before its correlation checks.
fn correlation_matrix(
    t: &toml::Table,
    n: usize,
    here: &dyn Fn(&str, String) -> StudyError,
) -> Result<Vec<Vec<f64>>, StudyError> {
    match (t.get("matrix"), t.get("coefficient")) {
        (Some(m), None) => matrix_rows(m, n, here),
        (None, Some(c)) => {
            if n != 2 {
                return Err(here(
                    "coefficient",
                    format!("`coefficient` is for two parameters; give `matrix` for {n}"),
                ));
            }
            let c = value_as_f64(c).filter(|x| x.is_finite()).ok_or_else(|| {
                here(
                    "coefficient",
                    format!("expected a number in [-1, 1], got {}", type_name(c)),
                )
            })?;
            Ok(vec![vec![1.0, c], vec![c, 1.0]])
        }
        _ => Err(here(
            "matrix",
            "give exactly one of `matrix = [[…], …]` or `coefficient = ρ` (two parameters)".into(),
        )),
    }
}

/// Reads `matrix = [[…], …]` as `n` rows of `n` finite numbers.
fn matrix_rows(
    m: &toml::Value,
    n: usize,
    here: &dyn Fn(&str, String) -> StudyError,
) -> Result<Vec<Vec<f64>>, StudyError> {
    let rows = match m {
        toml::Value::Array(rows) => rows,
        o => {
            return Err(here(
                "matrix",
                format!("expected an {n}×{n} array of arrays, got {}", type_name(o)),
            ))
        }
    };
    let mut out = Vec::with_capacity(n);
    for r in rows {
        let toml::Value::Array(r) = r else {
            return Err(here(
                "matrix",
                format!("expected an {n}×{n} array of arrays"),
            ));
        };
        let row: Option<Vec<f64>> = r.iter().map(value_as_f64).collect();
        match row {
            Some(row) if row.len() == n && row.iter().all(|x| x.is_finite()) => out.push(row),
            _ => {
                return Err(here(
                    "matrix",
                    format!("expected an {n}×{n} array of finite numbers (one row per parameter)"),
                ))
            }
        }
    }
    if out.len() != n {
        return Err(here(
            "matrix",
            format!("expected {n} rows (one per parameter), got {}", out.len()),
        ));
    }
    Ok(out)
}

/// Reads the `[rare_event]` table, if the study has one.
fn read_rare_event_section(
    ctx: &Ctx,
    root: &toml::Table,
    toleranced: &dyn Fn(&str) -> Result<(), String>,
    criteria: &[Criterion],
) -> Result<Option<RareEvent>, StudyError> {
    match root.get("rare_event") {
        None => Ok(None),
        Some(toml::Value::Table(t)) => Ok(Some(read_rare_event(ctx, t, toleranced, criteria)?)),
        Some(o) => Err(ctx.err(
            "rare_event",
            "",
            format!("expected a table [rare_event], got {}", type_name(o)),
        )),
    }
}

/// A correlation matrix must be symmetric, have ones on the diagonal, entries in
/// [−1, 1], and be positive definite (Cholesky succeeds).
///
/// # Errors
/// A sentence naming the first entry that is wrong.
#[allow(clippy::needless_range_loop)] // m[i][j] against m[j][i]: indices read clearer
pub fn check_correlation_matrix(m: &[Vec<f64>]) -> Result<(), String> {
    let n = m.len();
    for i in 0..n {
        if m[i][i] != 1.0 {
            return Err(format!(
                "the diagonal must be 1 (a parameter's correlation with itself), got {} at row {}",
                m[i][i],
                i + 1
            ));
        }
        for j in 0..n {
            if m[i][j].abs() > 1.0 {
                return Err(format!(
                    "a correlation must be in [-1, 1], got {} at row {}, column {}",
                    m[i][j],
                    i + 1,
                    j + 1
                ));
            }
            if m[i][j] != m[j][i] {
                return Err(format!(
                    "the matrix must be symmetric: row {}, column {} is {} but row {}, column {} is {}",
                    i + 1,
                    j + 1,
                    m[i][j],
                    j + 1,
                    i + 1,
                    m[j][i]
                ));
            }
        }
    }
    if cholesky(m).is_none() {
        return Err(
            "the matrix is not positive definite (no Cholesky factor): the correlations contradict each other, or ±1 makes two parameters one"
                .into(),
        );
    }
    Ok(())
}

fn read_rare_event(
    ctx: &Ctx,
    t: &toml::Table,
    toleranced: &dyn Fn(&str) -> Result<(), String>,
    criteria: &[Criterion],
) -> Result<RareEvent, StudyError> {
    const KEYS: [&str; 5] = ["method", "event", "scale", "shift", "params"];
    for k in t.keys() {
        if !KEYS.contains(&k.as_str()) {
            return Err(ctx.err(
                "rare_event",
                k,
                format!("unknown key; [rare_event] accepts: {}", KEYS.join(", ")),
            ));
        }
    }
    let method = match t.get("method") {
        Some(toml::Value::String(s)) if s == "importance" => s.clone(),
        Some(toml::Value::String(s)) => {
            return Err(ctx.err(
                "rare_event",
                "method",
                format!("expected \"importance\", got \"{s}\""),
            ))
        }
        Some(o) => {
            return Err(ctx.err(
                "rare_event",
                "method",
                format!("expected \"importance\", got {}", type_name(o)),
            ))
        }
        None => {
            return Err(ctx.err(
                "rare_event",
                "",
                "missing required key `method` (\"importance\")",
            ))
        }
    };
    let event = match t.get("event") {
        None => "cam_contact_loss".to_string(),
        Some(toml::Value::String(s)) => s.clone(),
        Some(o) => {
            return Err(ctx.err(
                "rare_event",
                "event",
                format!("expected an event metric name, got {}", type_name(o)),
            ))
        }
    };
    let scale = match t.get("scale") {
        None => 1.0,
        Some(v) => match value_as_f64(v) {
            // Below 1 the proposal is narrower than the tolerances: it never helps find a
            // rare event, and below 1/√2 the weights' variance is infinite.
            Some(s) if s.is_finite() && (1.0..=10.0).contains(&s) => s,
            _ => {
                return Err(ctx.err(
                    "rare_event",
                    "scale",
                    "expected a number in [1, 10]: the factor on each parameter's normal-score sd in the proposal (a narrower proposal gives weights of unbounded variance)",
                ))
            }
        },
    };
    let mut shift = BTreeMap::new();
    match t.get("shift") {
        None => {}
        Some(toml::Value::Table(s)) => {
            for (p, v) in s {
                toleranced(p)
                    .map_err(|m| ctx.err("rare_event", "shift", m.replace("{}", "shifted")))?;
                match value_as_f64(v) {
                    Some(x) if x.is_finite() && x.abs() <= 10.0 => {
                        shift.insert(p.clone(), x);
                    }
                    _ => {
                        return Err(ctx.err(
                            "rare_event",
                            "shift",
                            format!("`{p}`: expected a shift in [-10, 10] standard deviations of its normal score"),
                        ))
                    }
                }
            }
        }
        Some(o) => {
            return Err(ctx.err(
                "rare_event",
                "shift",
                format!(
                    "expected a table {{ \"section.key\" = shift_sd, … }}, got {}",
                    type_name(o)
                ),
            ))
        }
    }
    let params: Vec<String> = match t.get("params") {
        None => Vec::new(),
        Some(toml::Value::Array(a)) => {
            let mut out = Vec::new();
            for x in a {
                let toml::Value::String(p) = x else {
                    return Err(ctx.err(
                        "rare_event",
                        "params",
                        "expected parameter names as strings",
                    ));
                };
                toleranced(p)
                    .map_err(|m| ctx.err("rare_event", "params", m.replace("{}", "widened")))?;
                out.push(p.clone());
            }
            out
        }
        Some(o) => {
            return Err(ctx.err(
                "rare_event",
                "params",
                format!("expected an array of \"section.key\", got {}", type_name(o)),
            ))
        }
    };
    for p in shift.keys() {
        if !params.is_empty() && !params.contains(p) {
            return Err(ctx.err(
                "rare_event",
                "shift",
                format!("`{p}` is shifted but not in `params`: add it there"),
            ));
        }
    }
    if scale == 1.0 && shift.values().all(|s| *s == 0.0) {
        return Err(ctx.err(
            "rare_event",
            "",
            "the proposal equals the tolerances: give `scale` ≠ 1 and/or a `shift`",
        ));
    }
    // The variants come from the proposal, not the tolerances: a criterion on anything
    // else than the estimated event would be judged on a distorted sample.
    for (i, c) in criteria.iter().enumerate() {
        let judged_here =
            matches!(&c.target, CriterionTarget::Probability { event: e } if *e == event);
        if !judged_here {
            return Err(StudyError::new(
                ctx.file.clone(),
                c.line,
                format!("[[criteria]] #{}", i + 1),
                format!(
                    "with [rare_event] the variants are drawn from the importance proposal, so only a criterion on the event `{event}` can be judged (from the weighted estimate); judge `{}` in a study without [rare_event]",
                    c.name
                ),
            ));
        }
    }
    Ok(RareEvent {
        method,
        event,
        scale,
        shift,
        params,
    })
}
