//! `valvetol compare RUN_A RUN_B`: what changed between two finished runs (before and
//! after a tolerance change) — `compare.html` and `compare.md`.
//!
//! Contract: [`compare`] loads both folders as the report does (each checked against its
//! own `variants.csv` first, [`super::verify_folder`]) and reads only their summaries and
//! variants. Criteria are matched by name, speeds by camshaft rpm. For each criterion it
//! gives both verdicts and the difference B − A of the judged quantity with an interval:
//! for a probability Newcombe's hybrid score interval of the difference of two
//! independent proportions ([`stats::proportion_difference`]) at the criterion's
//! confidence; for a quantile the interval from the two runs' own two-sided
//! distribution-free intervals of that quantile, [lo_B − hi_A, hi_B − lo_A], whose
//! coverage is at least 1 − 2(1 − c) (Bonferroni) — wide, but it assumes nothing. The
//! decisive charts are overlaid: each quantile criterion's distribution functions of both
//! runs at the deciding speed with the limit, each probability criterion's estimate
//! against speed. A criterion or speed in only one run is listed as such.

use std::fmt::Write as _;
use std::path::{Path, PathBuf};

use super::charts::{self, colour, Line, LinePlot, Mark};
use super::data::{fin, verdict_word, CriterionInfo, RunFolder, SummaryFile};
use super::html::{both_speeds, esc, judged_quantity, num, num_sig, verdict_class};
use super::markdown::{code, text};
use crate::stats::{self, Verdict};

/// One criterion in both runs.
#[derive(Debug, Clone)]
pub struct CriterionChange {
    /// Criterion name.
    pub name: String,
    /// Verdict in A (None: not in A).
    pub verdict_a: Option<Verdict>,
    /// Verdict in B.
    pub verdict_b: Option<Verdict>,
    /// Judged quantity at A's deciding speed, in A.
    pub estimate_a: Option<f64>,
    /// The same speed, in B.
    pub estimate_b: Option<f64>,
    /// Camshaft speed compared (A's deciding speed).
    pub camshaft_rpm: f64,
    /// B − A with its interval `(difference, low, high)`.
    pub difference: Option<(f64, f64, f64)>,
    /// The interval's confidence.
    pub confidence: f64,
    /// What the interval is, in words.
    pub method: &'static str,
}

fn find<'a>(s: &'a SummaryFile, name: &str) -> Option<&'a CriterionInfo> {
    s.criteria.iter().find(|c| c.criterion.name == name)
}

fn at_speed(c: &CriterionInfo, rpm: f64) -> Option<&super::data::CriterionSpeed> {
    c.speeds
        .iter()
        .find(|x| (x.camshaft_rpm - rpm).abs() < 1e-9)
}

/// The criteria of both runs, A's order first, then those only in B.
pub fn criterion_changes(a: &SummaryFile, b: &SummaryFile) -> Vec<CriterionChange> {
    let mut names: Vec<String> = a
        .criteria
        .iter()
        .map(|c| c.criterion.name.clone())
        .collect();
    for c in &b.criteria {
        if !names.contains(&c.criterion.name) {
            names.push(c.criterion.name.clone());
        }
    }
    names
        .into_iter()
        .map(|name| {
            let ca = find(a, &name);
            let cb = find(b, &name);
            let rpm = ca
                .or(cb)
                .and_then(|c| c.deciding())
                .map_or(f64::NAN, |x| x.camshaft_rpm);
            let xa = ca.and_then(|c| at_speed(c, rpm));
            let xb = cb.and_then(|c| at_speed(c, rpm));
            let confidence = ca.or(cb).map_or(0.95, |c| c.criterion.confidence);
            let (difference, method) = match ca.or(cb) {
                Some(c) if c.is_probability() => {
                    let metric = c.metric_name();
                    let p = |s: &SummaryFile| {
                        s.speeds
                            .iter()
                            .find(|x| (x.camshaft_rpm - rpm).abs() < 1e-9)
                            .and_then(|x| x.metrics.get(metric))
                            .and_then(|m| m.probability.clone())
                    };
                    (
                        p(a).zip(p(b)).and_then(|(pa, pb)| {
                            stats::proportion_difference(pa.events, pa.n, pb.events, pb.n, confidence)
                        }),
                        "Newcombe hybrid score interval of the difference of two proportions",
                    )
                }
                Some(c) => {
                    let metric = c.metric_name();
                    let level = c.quantile_level().unwrap_or(f64::NAN);
                    let q = |s: &SummaryFile| {
                        s.speeds
                            .iter()
                            .find(|x| (x.camshaft_rpm - rpm).abs() < 1e-9)
                            .and_then(|x| x.metrics.get(metric))
                            .and_then(|m| m.quantile(level).cloned())
                    };
                    (
                        q(a).zip(q(b)).and_then(|(qa, qb)| {
                            let d = qb.value - qa.value;
                            match (qa.ci_low, qa.ci_high, qb.ci_low, qb.ci_high) {
                                (Some(la), Some(ha), Some(lb), Some(hb)) if d.is_finite() => {
                                    Some((d, lb - ha, hb - la))
                                }
                                _ => d.is_finite().then_some((d, f64::NAN, f64::NAN)),
                            }
                        }),
                        "both runs' distribution-free quantile intervals combined (coverage ≥ 1 − 2(1 − c))",
                    )
                }
                None => (None, ""),
            };
            CriterionChange {
                name,
                verdict_a: ca.map(|c| c.verdict),
                verdict_b: cb.map(|c| c.verdict),
                estimate_a: xa.and_then(|x| x.estimate()),
                estimate_b: xb.and_then(|x| x.estimate()),
                camshaft_rpm: rpm,
                difference,
                confidence,
                method,
            }
        })
        .collect()
}

fn word(v: Option<Verdict>) -> &'static str {
    v.map_or("—", verdict_word)
}

fn badge(v: Option<Verdict>) -> String {
    v.map_or("— (not in this run)".into(), |v| {
        format!(
            "<span class=\"verdict {}\">{}</span>",
            verdict_class(v),
            verdict_word(v)
        )
    })
}

/// The empirical distribution function of `values` as a step line.
fn ecdf(values: &[f64]) -> Vec<(f64, f64)> {
    let mut v: Vec<f64> = values.iter().copied().filter(|x| x.is_finite()).collect();
    v.sort_by(f64::total_cmp);
    let n = v.len() as f64;
    let mut pts = Vec::with_capacity(2 * v.len());
    for (i, x) in v.iter().enumerate() {
        pts.push((*x, i as f64 / n));
        pts.push((*x, (i + 1) as f64 / n));
    }
    pts
}

fn difference_text(c: &CriterionChange) -> String {
    match c.difference {
        Some((d, lo, hi)) if lo.is_finite() && hi.is_finite() => format!(
            "{} [{}, {}]",
            num_sig(Some(d), 3),
            num_sig(Some(lo), 3),
            num_sig(Some(hi), 3)
        ),
        Some((d, ..)) => format!("{} (no interval: a sample too small)", num_sig(Some(d), 3)),
        None => "—".into(),
    }
}

/// Writes `compare.html` and `compare.md` comparing run `a` (before) with run `b`
/// (after) into `out` (created); returns the paths written.
///
/// # Errors
/// A folder that is not a finished run (named), a chart that cannot be drawn, an I/O
/// error.
pub fn compare(a: &Path, b: &Path, out: &Path) -> anyhow::Result<Vec<PathBuf>> {
    for d in [a, b] {
        super::verify_folder(d, &d.join("summary.json"))?;
    }
    let fa = RunFolder::load(a)?;
    let fb = RunFolder::load(b)?;
    let changes = criterion_changes(&fa.summary, &fb.summary);
    let mut h = String::new();
    let mut m = String::new();
    write_heading(&mut h, &mut m, &fa.summary, &fb.summary);
    write_runs_table(&mut h, &mut m, &fa, &fb);
    write_criteria_table(&mut h, &mut m, &changes);
    write_overlays(&mut h, &fa, &fb)?;
    write_compare_files(out, &h, &m)
}

/// The page's head and title, and the Markdown heading: which study is A, which is B.
fn write_heading(h: &mut String, m: &mut String, sa: &SummaryFile, sb: &SummaryFile) {
    let _ = write!(
        h,
        "<!DOCTYPE html>\n<html lang=\"en\">\n<head>\n<meta charset=\"utf-8\">\n<title>valvetol compare — {} vs {}</title>\n\
         <style>{}</style>\n</head>\n<body>\n<main>\n<h1>Comparison: A = {} → B = {}</h1>\n",
        esc(&sa.study_name),
        esc(&sb.study_name),
        super::html::css(),
        esc(&sa.study_name),
        esc(&sb.study_name)
    );
    let _ = writeln!(
        m,
        "## valvetol compare: A {} → B {}\n",
        text(&sa.study_name),
        text(&sb.study_name)
    );
}

/// The two runs side by side: folder, study, samples, seed, command and overall verdict.
fn write_runs_table(h: &mut String, m: &mut String, fa: &RunFolder, fb: &RunFolder) {
    let _ = write!(
        h,
        "<table class=\"wide\" id=\"runs\"><thead><tr><th></th><th>Folder</th><th>Study</th><th>Samples</th><th>Seed</th><th>Command</th><th>Overall verdict</th></tr></thead><tbody>"
    );
    m.push_str("| Run | Folder | Samples | Seed | Overall verdict |\n|---|---|---:|---:|---|\n");
    for (tag, f) in [("A", fa), ("B", fb)] {
        let s = &f.summary;
        let _ = write!(
            h,
            "<tr><td><b>{tag}</b></td><td><code>{}</code></td><td><code>{}</code></td><td class=\"n\">{}</td><td class=\"n\">{}</td><td><code>{}</code></td>\
             <td><span class=\"verdict {}\" data-run=\"{tag}\">{}</span></td></tr>",
            esc(&f.dir.display().to_string()),
            esc(&s.study_file),
            s.samples,
            s.seed,
            esc(&s.command),
            verdict_class(s.overall_verdict),
            verdict_word(s.overall_verdict)
        );
        let _ = writeln!(
            m,
            "| {tag} | {} | {} | {} | {} |",
            code(&f.dir.display().to_string()),
            s.samples,
            s.seed,
            verdict_word(s.overall_verdict)
        );
    }
    h.push_str("</tbody></table>\n");
}

/// One row per criterion: both verdicts, both estimates and the difference B − A with its
/// interval, followed by how the intervals were computed.
fn write_criteria_table(h: &mut String, m: &mut String, changes: &[CriterionChange]) {
    h.push_str(
        "<h2>Criteria</h2><table class=\"wide\" id=\"criteria-compare\"><thead><tr><th>Criterion</th><th>Speed</th><th>Verdict A</th><th>Verdict B</th>\
         <th>Estimate A</th><th>Estimate B</th><th>B − A [interval]</th></tr></thead><tbody>\n",
    );
    m.push_str("\n| Criterion | Speed | A | B | Estimate A | Estimate B | B − A [interval] |\n|---|---|---|---|---:|---:|---:|\n");
    for c in changes {
        let _ = writeln!(
            h,
            "<tr class=\"criterion\" data-criterion=\"{}\" data-verdict-a=\"{}\" data-verdict-b=\"{}\"><td>{}</td><td>{}</td><td>{}</td><td>{}</td>\
             <td class=\"n\">{}</td><td class=\"n\">{}</td><td class=\"n\" title=\"{} at {} %\">{}</td></tr>",
            esc(&c.name),
            word(c.verdict_a),
            word(c.verdict_b),
            esc(&c.name),
            esc(&both_speeds(c.camshaft_rpm)),
            badge(c.verdict_a),
            badge(c.verdict_b),
            num(c.estimate_a),
            num(c.estimate_b),
            esc(c.method),
            charts::tick(c.confidence * 100.0),
            difference_text(c)
        );
        let _ = writeln!(
            m,
            "| {} | {} | {} | {} | {} | {} | {} |",
            text(&c.name),
            text(&both_speeds(c.camshaft_rpm)),
            word(c.verdict_a),
            word(c.verdict_b),
            num(c.estimate_a),
            num(c.estimate_b),
            difference_text(c)
        );
    }
    h.push_str("</tbody></table>\n<p class=\"muted\">The difference is taken at A's deciding speed. Probabilities: Newcombe's hybrid score \
                interval of the difference of two independent proportions at the criterion's confidence. Quantiles: from both runs' own \
                distribution-free intervals, [low_B − high_A, high_B − low_A], whose coverage is at least 1 − 2(1 − c); “no interval”: \
                a run too small for its quantile interval to exist.</p>\n");
    m.push_str("\nDifferences at A's deciding speed: probabilities with Newcombe's hybrid score interval; quantiles from both runs' distribution-free intervals (coverage ≥ 1 − 2(1 − c)).\n");
}

/// The decisive chart of every criterion in both runs, A over B, and the page's end (the
/// Markdown has no charts).
fn write_overlays(h: &mut String, fa: &RunFolder, fb: &RunFolder) -> anyhow::Result<()> {
    h.push_str("<h2>Decisive charts, overlaid</h2><div class=\"grid2\">\n");
    let mut n_charts = 0;
    for c in fa.summary.criteria.iter() {
        let Some(cb) = find(&fb.summary, &c.criterion.name) else {
            continue;
        };
        let svg = if c.is_probability() {
            probability_overlay(&fa.summary, &fb.summary, c, cb)?
        } else {
            quantile_overlay(fa, fb, c)?
        };
        let Some(svg) = svg else {
            continue;
        };
        let _ = writeln!(
            h,
            "<figure id=\"overlay-{n_charts}\">{}<figcaption>{} — A dashed, B solid; {}</figcaption></figure>",
            charts::inline(&svg, &format!("{} in A and B", c.criterion.name)),
            esc(&c.criterion.name),
            esc(&judged_quantity(c))
        );
        n_charts += 1;
    }
    let _ = writeln!(
        h,
        "</div>\n<p class=\"muted\" id=\"overlays\" data-charts=\"{n_charts}\">Rendered from both folders' summary.json and variants.csv.</p>\n</main>\n</body>\n</html>"
    );
    Ok(())
}

/// The criterion's limit as a dashed line on its chart.
fn limit_mark(c: &CriterionInfo) -> Mark {
    Mark {
        at: c.criterion.limit,
        label: format!("limit {}", charts::tick(c.criterion.limit)),
        colour: colour::LIMIT,
        dashed: true,
    }
}

/// A probability criterion's estimate against speed in A (`c`) and B (`cb`), with the
/// limit; None when neither run has a finite estimate at any speed.
fn probability_overlay(
    sa: &SummaryFile,
    sb: &SummaryFile,
    c: &CriterionInfo,
    cb: &CriterionInfo,
) -> anyhow::Result<Option<String>> {
    let metric = c.metric_name();
    let series = |s: &SummaryFile, cr: &CriterionInfo| -> Vec<(f64, f64)> {
        cr.speeds
            .iter()
            .filter_map(|x| {
                let sp = s
                    .speeds
                    .iter()
                    .find(|y| (y.camshaft_rpm - x.camshaft_rpm).abs() < 1e-9)?;
                let p = sp.metrics.get(metric)?.probability.as_ref()?;
                fin(p.estimate).map(|e| (x.camshaft_rpm, e))
            })
            .collect()
    };
    let (la, lb) = (series(sa, c), series(sb, cb));
    if la.is_empty() && lb.is_empty() {
        return Ok(None);
    }
    let svg = charts::line_plot(&LinePlot {
        title: format!("P({metric}) against speed"),
        x_desc: "camshaft speed (rpm); engine = 2 × camshaft".into(),
        y_desc: "probability (-)".into(),
        lines: vec![
            Line {
                label: "A".into(),
                segments: vec![la],
                colour: colour::NOMINAL,
                dashed: true,
            },
            Line {
                label: "B".into(),
                segments: vec![lb],
                colour: colour::MIN_MARGIN,
                dashed: false,
            },
        ],
        hmarks: vec![limit_mark(c)],
        size: (540, 300),
        ..Default::default()
    })?;
    Ok(Some(svg))
}

/// A quantile criterion's distribution functions in A and B at A's deciding speed, with
/// the limit; None when neither run has a value there.
fn quantile_overlay(
    fa: &RunFolder,
    fb: &RunFolder,
    c: &CriterionInfo,
) -> anyhow::Result<Option<String>> {
    let metric = c.metric_name();
    let rpm = c.deciding().map_or(f64::NAN, |x| x.camshaft_rpm);
    let va = fa.variants.ok_values(metric, rpm);
    let vb = fb.variants.ok_values(metric, rpm);
    if va.is_empty() && vb.is_empty() {
        return Ok(None);
    }
    let svg = charts::line_plot(&LinePlot {
        title: format!("{metric} at {}", both_speeds(rpm)),
        x_desc: format!(
            "{metric} ({})",
            fa.summary
                .metric(metric)
                .map_or("-".into(), |d| d.unit.clone())
        ),
        y_desc: "share of variants ≤ x (-)".into(),
        lines: vec![
            Line {
                label: "A".into(),
                segments: vec![ecdf(&va)],
                colour: colour::NOMINAL,
                dashed: true,
            },
            Line {
                label: "B".into(),
                segments: vec![ecdf(&vb)],
                colour: colour::MIN_MARGIN,
                dashed: false,
            },
        ],
        vmarks: vec![limit_mark(c)],
        x_range: Some(padded_range(&va, &vb, c.criterion.limit)),
        size: (540, 300),
        ..Default::default()
    })?;
    Ok(Some(svg))
}

/// The span of both runs' finite values and the limit, padded by 5 % on each side.
fn padded_range(va: &[f64], vb: &[f64], limit: f64) -> (f64, f64) {
    let all = va.iter().chain(vb).copied().chain([limit]);
    let (lo, hi) = all
        .filter(|x| x.is_finite())
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), x| {
            (a.min(x), b.max(x))
        });
    let pad = 0.05 * (hi - lo).max(1e-12);
    (lo - pad, hi + pad)
}

/// Creates `out` and writes `compare.html` and `compare.md` into it; returns their paths.
fn write_compare_files(out: &Path, h: &str, m: &str) -> anyhow::Result<Vec<PathBuf>> {
    std::fs::create_dir_all(out)
        .map_err(|e| anyhow::anyhow!("cannot create {}: {e}", out.display()))?;
    let mut written = Vec::new();
    for (name, bytes) in [("compare.html", h.as_bytes()), ("compare.md", m.as_bytes())] {
        let p = out.join(name);
        super::write_atomic(&p, bytes)?;
        written.push(p);
    }
    Ok(written)
}
