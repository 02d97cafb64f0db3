//! `report.html`: the sign-off page, one self-contained file — render, never compute.
//!
//! Contract: [`render`] turns a loaded output folder ([`RunFolder`]) into HTML with inline
//! CSS and inline SVG only: no script, no web font, no URL. Statistics come from
//! `summary.json`, per-variant values (histograms) from `variants.csv`, histories from the
//! trace CSVs. The page prints to A4 with one major section per page. Sections carry ids
//! (`header`, `verdicts`, `tolerances`, `distributions`, `quantiles`, `probabilities`,
//! `sensitivity`, `time-histories`, `spectrum`, `method`) and a `data-charts` count of the
//! charts they hold, so tests can check that every promised figure is there. Every number
//! that restates `summary.json` carries the exact value in a `data-v` attribute.

use std::fmt::Write as _;

use super::charts::{
    self, colour, Histogram, Line, LinePlot, Mark, OrderSeries, ProbabilityPoint, TornadoBar,
};
use super::data::{
    fin, verdict_word, CriterionInfo, MetricInfo, MetricStats, RunFolder, SpeedStats, SummaryFile,
};
use super::traces::{history_charts, rpm_label, styles};
use crate::analysis::remedy::{ActionKind, Remedy};
use crate::metrics::registry as metric;
use crate::metrics::MetricKind;
use crate::stats::Verdict;
use crate::study::param::short_number;

/// Escapes text for HTML element content and attribute values.
pub fn esc(s: &str) -> String {
    let mut o = String::with_capacity(s.len());
    for c in s.chars() {
        match c {
            '&' => o.push_str("&amp;"),
            '<' => o.push_str("&lt;"),
            '>' => o.push_str("&gt;"),
            '"' => o.push_str("&quot;"),
            '\'' => o.push_str("&#39;"),
            _ => o.push(c),
        }
    }
    o
}

/// A number with `sig` significant digits; scientific notation outside 1e-3…1e6; "—" for
/// a missing value.
pub fn num_sig(x: Option<f64>, sig: usize) -> String {
    let Some(x) = x else {
        return "—".into();
    };
    if x.is_nan() {
        return "—".into();
    }
    if x.is_infinite() {
        return if x > 0.0 {
            "∞".into()
        } else {
            "−∞".into()
        };
    }
    if x == 0.0 {
        return "0".into();
    }
    let a = x.abs();
    if !(1e-3..1e6).contains(&a) {
        return format!("{:.*e}", sig.saturating_sub(1), x);
    }
    let digits = a.log10().floor() as i32;
    let decimals = (sig as i32 - 1 - digits).max(0) as usize;
    format!("{x:.decimals$}")
}

/// [`num_sig`] with 4 significant digits.
pub fn num(x: Option<f64>) -> String {
    num_sig(x, 4)
}

/// A table cell holding a number, with the exact value in `data-v`.
fn td(x: Option<f64>) -> String {
    match x {
        Some(v) if v.is_finite() => format!("<td class=\"n\" data-v=\"{v}\">{}</td>", num(x)),
        _ => format!("<td class=\"n\">{}</td>", num(x)),
    }
}

/// An inline number with the exact value in `data-v`.
fn span(x: Option<f64>) -> String {
    match x {
        Some(v) if v.is_finite() => format!("<span class=\"n\" data-v=\"{v}\">{}</span>", num(x)),
        _ => num(x),
    }
}

/// CSS class of a verdict.
pub fn verdict_class(v: Verdict) -> &'static str {
    match v {
        Verdict::Pass => "pass",
        Verdict::Fail => "fail",
        Verdict::Inconclusive => "inconclusive",
    }
}

fn badge(v: Verdict) -> String {
    format!(
        "<span class=\"verdict {}\">{}</span>",
        verdict_class(v),
        verdict_word(v)
    )
}

/// A speed in both conventions, labelled: `3000 rpm camshaft (6000 rpm engine)`.
pub fn both_speeds(camshaft_rpm: f64) -> String {
    if camshaft_rpm.is_finite() {
        format!(
            "{} rpm camshaft ({} rpm engine)",
            rpm_label(camshaft_rpm),
            rpm_label(2.0 * camshaft_rpm)
        )
    } else {
        "—".into()
    }
}

/// One line of a remedy, in words, with the `--set` arguments that write it.
#[derive(Debug, Clone)]
pub struct RemedyLine {
    /// The change and its predicted effect.
    pub text: String,
    /// `section.key.field=value` arguments for `valvetol run … --set`.
    pub set: Vec<String>,
    /// True when the change is predicted to pass.
    pub passes: bool,
}

/// A remedy's changes in words (shared by the HTML and the Markdown report).
pub fn remedy_lines(r: &Remedy) -> Vec<RemedyLine> {
    if r.samples_only {
        return vec![RemedyLine {
            text: format!(
                "No tolerance change needed yet: run more samples{}",
                r.samples_needed
                    .map_or(String::new(), |n| format!(" (≈ {n} estimated to decide)"))
            ),
            set: Vec::new(),
            passes: false,
        }];
    }
    r.actions
        .iter()
        .map(|a| {
            let what = match a.kind {
                ActionKind::Tighten if a.passes => format!(
                    "Tighten {} to {} % of its spread: {}",
                    a.parameter,
                    num_sig(a.spread_factor.map(|k| 100.0 * k), 2),
                    a.proposed
                ),
                ActionKind::Tighten => format!(
                    "Tightening {} alone cannot pass (even with no spread at all the predicted estimate is {})",
                    a.parameter,
                    num(fin(a.predicted_estimate))
                ),
                ActionKind::MoveNominal if a.passes => format!(
                    "Move the nominal of {} by {} {} (from {} to {}): {}",
                    a.parameter,
                    num_sig(a.shift, 3),
                    a.unit,
                    num(Some(a.nominal)),
                    num(a.shift.map(|d| a.nominal + d)),
                    a.proposed
                ),
                ActionKind::MoveNominal => format!(
                    "Moving the nominal of {} by up to {} {} does not pass",
                    a.parameter,
                    num_sig(a.shift, 3),
                    a.unit
                ),
            };
            let effect = if a.passes {
                format!(
                    " — predicted estimate {}, deciding bound {}{}",
                    num(fin(a.predicted_estimate)),
                    num(a.predicted_bound),
                    if a.extrapolated {
                        "; beyond the sampled range, so extrapolated"
                    } else {
                        ""
                    }
                )
            } else {
                String::new()
            };
            RemedyLine {
                text: format!("{what}{effect}"),
                set: if a.passes { a.set.clone() } else { Vec::new() },
                passes: a.passes,
            }
        })
        .collect()
}

fn same_rpm(a: f64, b: f64) -> bool {
    (a - b).abs() < 1e-9
}

/// The metrics the report charts (histograms and tornado charts): every metric a
/// quantile criterion judges, then the cam contact's smallest and peak force, Hertz
/// stress, seating velocity, bounce height, peak valve acceleration, lift deviation and
/// spring safety factor — those the network has — at most 8 unless criteria need more.
pub fn key_metrics(s: &SummaryFile) -> Vec<String> {
    let mut v: Vec<String> = Vec::new();
    for c in &s.criteria {
        if !c.is_probability() {
            let m = c.metric_name().to_string();
            if s.metric(&m).is_some() && !v.contains(&m) {
                v.push(m);
            }
        }
    }
    let cam = s.cam_contact().unwrap_or_default();
    let preferred = [
        metric::CONTACT_FORCE_MIN.of(&cam),
        metric::CONTACT_FORCE_MAX.of(&cam),
        metric::CAM_HERTZ_STRESS_MAX.named().into(),
        metric::SEATING_VELOCITY.named().into(),
        metric::BOUNCE_HEIGHT.named().into(),
        metric::VALVE_ACCEL_PEAK.named().into(),
        metric::LIFT_DEVIATION_MAX.named().into(),
        metric::SPRING_SAFETY_FACTOR.named().into(),
    ];
    for m in preferred {
        if v.len() >= 8 {
            break;
        }
        if s.metric(&m).is_some_and(|d| d.kind != MetricKind::Event) && !v.contains(&m) {
            v.push(m);
        }
    }
    v
}

/// Event metrics (contact losses, valve bounce), in column order.
pub fn event_metrics(s: &SummaryFile) -> Vec<String> {
    s.metrics
        .iter()
        .filter(|m| m.kind == MetricKind::Event)
        .map(|m| m.name.clone())
        .collect()
}

/// True where a small value is the bad tail (forces' minimum, safety factors, or a
/// criterion asking to stay above a limit).
fn low_is_bad(s: &SummaryFile, metric: &str) -> bool {
    is_force_min(s, metric)
        || metric == metric::SPRING_SAFETY_FACTOR.named()
        || s.criteria
            .iter()
            .any(|c| c.metric_name() == metric && !c.criterion.below)
}

/// True for the smallest force of a contact that must stay closed or of a lash adjuster
/// (their `{c}_force_min_n` rows): below 0 N it has opened. A coil-clash gap's or a
/// positive drive's contact's smallest force is not: those open in normal running. The
/// row is the one the summary wrote with the column ([`MetricInfo::spec`]), not a match
/// of the name, which the four scopes share.
fn is_force_min(s: &SummaryFile, metric: &str) -> bool {
    s.metric(metric)
        .and_then(MetricInfo::spec)
        .is_some_and(|r| *r == metric::CONTACT_FORCE_MIN || *r == metric::HYDRAULIC_FORCE_MIN)
}

/// The bound that decides a criterion at its deciding speed, and which side it is: a
/// FAIL is shown by the bound beyond the limit (the lower one for `below`), a PASS or an
/// undecided criterion by the one that has to come inside it (the upper one for `below`).
pub fn deciding_bound(c: &CriterionInfo) -> (Option<f64>, &'static str) {
    let upper = c.criterion.below != (c.verdict == Verdict::Fail);
    let d = c.deciding();
    if upper {
        (d.and_then(|x| x.bound_high()), "upper")
    } else {
        (d.and_then(|x| x.bound_low()), "lower")
    }
}

/// What a criterion judges, in words: `P(cam_contact_loss)`, `P99.865 of …`.
pub fn judged_quantity(c: &CriterionInfo) -> String {
    match c.quantile_level() {
        None => format!("P({})", c.metric_name()),
        Some(q) => format!("{} of {}", plevel(q), c.metric_name()),
    }
}

/// A quantile level as engineers write it (defined with the statistics, which the
/// preflight's words use too).
pub use crate::stats::plevel;

/// Breaks a long identifier after underscores and dots when a column is narrow.
fn wbr(s: &str) -> String {
    esc(s).replace('_', "_<wbr>").replace('.', ".<wbr>")
}

fn unit_of(s: &SummaryFile, c: &CriterionInfo) -> String {
    if c.is_probability() {
        return String::new();
    }
    s.metric(c.metric_name())
        .map(|m| m.unit.clone())
        .filter(|u| u != "-")
        .unwrap_or_default()
}

const CSS: &str = r#"
:root { --pass:#1b7f3b; --pass-bg:#e3f4e8; --fail:#b00020; --fail-bg:#fde7ea; --inc:#8a5a00; --inc-bg:#fff3d6; --line:#d0d4da; --muted:#5b6470; }
* { box-sizing: border-box; }
body { font-family: system-ui, -apple-system, "Segoe UI", Roboto, "DejaVu Sans", Arial, sans-serif; color:#1d232b; margin:0; background:#f6f7f9; font-size:14px; line-height:1.4; }
main { max-width:1120px; margin:0 auto; padding:18px 22px 40px; background:#fff; }
h1 { font-size:22px; margin:4px 0 10px; }
h2 { font-size:18px; margin:26px 0 8px; padding-bottom:4px; border-bottom:2px solid #1d232b; }
h3 { font-size:15px; margin:18px 0 6px; }
p, li { max-width:80em; }
.muted { color:var(--muted); }
code, .mono { font-family: "DejaVu Sans Mono", Menlo, Consolas, monospace; font-size:12.5px; }
pre.cmd { background:#f1f3f6; border:1px solid var(--line); padding:6px 8px; white-space:pre-wrap; word-break:break-all; margin:2px 0; font-size:12.5px; }
table { border-collapse:collapse; margin:6px 0 12px; font-size:13px; }
th, td { border:1px solid var(--line); padding:3px 7px; vertical-align:top; text-align:left; }
th { background:#eef1f5; font-weight:600; }
td.n { text-align:right; font-variant-numeric: tabular-nums; white-space:nowrap; }
table.wide { width:100%; }
table.dense { font-size:11.5px; }
table.dense th, table.dense td { padding:2px 5px; }
tr.key td:first-child { font-weight:700; }
dl.meta { display:grid; grid-template-columns: max-content 1fr; gap:2px 14px; margin:8px 0; }
dl.meta dt { font-weight:600; color:var(--muted); }
dl.meta dd { margin:0; }
.verdict { display:inline-block; font-weight:700; padding:1px 8px; border-radius:3px; border:1px solid; letter-spacing:.02em; }
.verdict.pass { color:var(--pass); background:var(--pass-bg); border-color:var(--pass); }
.verdict.fail { color:var(--fail); background:var(--fail-bg); border-color:var(--fail); }
.verdict.inconclusive { color:var(--inc); background:var(--inc-bg); border-color:var(--inc); border-style:dashed; }
.overall { display:flex; align-items:center; gap:14px; padding:10px 14px; margin:10px 0; border:2px solid; border-radius:4px; }
.overall.pass { border-color:var(--pass); background:var(--pass-bg); }
.overall.fail { border-color:var(--fail); background:var(--fail-bg); }
.overall.inconclusive { border-color:var(--inc); background:var(--inc-bg); border-style:dashed; }
.overall .word { font-size:24px; font-weight:800; }
.overall.pass .word { color:var(--pass); } .overall.fail .word { color:var(--fail); } .overall.inconclusive .word { color:var(--inc); }
.warn { border-left:4px solid var(--inc); background:var(--inc-bg); padding:6px 10px; margin:8px 0; }
figure { margin:8px 0 14px; break-inside:avoid; page-break-inside:avoid; }
figcaption { font-size:12px; color:var(--muted); margin-top:2px; }
svg.chart { width:100%; height:auto; display:block; border:1px solid #e4e7eb; background:#fff; }
.grid2 { display:grid; grid-template-columns: repeat(2, minmax(0, 1fr)); gap:10px 14px; }
.grid3 { display:grid; grid-template-columns: repeat(3, minmax(0, 1fr)); gap:8px 12px; }
.grid1 { display:grid; grid-template-columns: minmax(0, 1fr); }
.swatch { display:inline-block; width:12px; height:12px; border-radius:2px; vertical-align:-1px; margin-right:4px; }
.scroll { overflow-x:auto; max-width:100%; }
td.decides { font-weight:700; }
th.crit, td.crit { min-width:16em; }
nav.toc { font-size:13px; margin:6px 0 0; }
nav.toc a { color:#1d4f91; margin-right:12px; text-decoration:none; }
.cards { display:grid; grid-template-columns: minmax(0, 1fr); gap:12px; margin:10px 0; }
article.card { border:1px solid var(--line); border-left:6px solid; border-radius:4px; padding:8px 12px 10px; break-inside:avoid; page-break-inside:avoid; }
article.card.pass { border-left-color:var(--pass); } article.card.fail { border-left-color:var(--fail); } article.card.inconclusive { border-left-color:var(--inc); }
article.card h3 { margin:2px 0 6px; display:flex; gap:10px; align-items:baseline; flex-wrap:wrap; }
.card-body { display:grid; grid-template-columns: minmax(0, 1.15fr) minmax(0, 1fr); gap:12px; }
.card-body figure { margin:0; }
table.facts { margin:0 0 6px; width:100%; }
table.facts th { width:42%; font-weight:600; background:#f6f7f9; }
.cause { background:#fbfbfc; border:1px solid var(--line); padding:6px 10px; margin:6px 0 0; }
.cause h4 { margin:0 0 4px; font-size:13.5px; }
.cause ul { margin:2px 0 4px 18px; padding:0; }
.cause li.nopass { color:var(--muted); }
details.fold { border-top:1px solid var(--line); margin:4px 0; }
details.fold > summary { cursor:pointer; list-style:none; padding:6px 0; }
details.fold > summary::-webkit-details-marker { display:none; }
details.fold > summary h2 { display:inline; border:none; font-size:16px; margin:0; }
details.fold > summary::before { content:"▸ "; color:var(--muted); }
details.fold[open] > summary::before { content:"▾ "; }
@page { size: A4; margin: 12mm 11mm; }
@media print {
  body { background:#fff; font-size:10pt; }
  main { max-width:none; padding:0; }
  nav.toc { display:none; }
  section { break-before:auto; page-break-before:auto; }
  details.fold:not([open]) { display:none; }
  .card-body { grid-template-columns: minmax(0, 1fr) minmax(0, 1fr); }
  h2, h3 { break-after:avoid; page-break-after:avoid; }
  tr, figure, .overall { break-inside:avoid; page-break-inside:avoid; }
  thead { display:table-header-group; }
  table { font-size:9pt; }
  table.dense { font-size:7.5pt; }
  .grid2 { gap:6px 10px; }
  .scroll { overflow:visible; }
  * { -webkit-print-color-adjust:exact; print-color-adjust:exact; }
}
"#;

/// The page's style sheet (shared with `compare.html`).
pub fn css() -> &'static str {
    CSS
}

struct Page<'a> {
    f: &'a RunFolder,
    s: &'a SummaryFile,
    key: Vec<String>,
    html: String,
    /// Sections written, for the contents line: (id, title).
    toc: Vec<(String, String)>,
}

/// Renders `report.html`: the decision first (the verdict and one card per criterion),
/// then every other part folded (`<details>`), listed in a contents line that names only
/// the parts the page has.
///
/// # Errors
/// A chart that cannot be drawn.
pub fn render(f: &RunFolder, rendered_utc: &str) -> anyhow::Result<String> {
    let mut p = Page {
        f,
        s: &f.summary,
        key: key_metrics(&f.summary),
        html: String::with_capacity(1 << 20),
        toc: Vec::new(),
    };
    let s = p.s;
    let _ = write!(
        p.html,
        "<!DOCTYPE html>\n<html lang=\"en\">\n<head>\n<meta charset=\"utf-8\">\n\
         <meta name=\"viewport\" content=\"width=device-width, initial-scale=1\">\n\
         <title>{} — {} — valvetol sign-off report</title>\n<style>{CSS}</style>\n</head>\n<body>\n<main>\n",
        verdict_word(s.overall_verdict),
        esc(&s.study_name)
    );
    p.header();
    p.decision()?;
    p.run_details(rendered_utc);
    p.verdicts();
    p.tolerances();
    p.distributions()?;
    p.quantiles();
    p.against_speed()?;
    p.probabilities()?;
    p.jump_speed()?;
    p.sensitivity()?;
    p.histories()?;
    p.spectrum()?;
    p.method();
    p.html.push_str("</main>\n</body>\n</html>\n");
    let links: String = p
        .toc
        .iter()
        .map(|(id, t)| format!("<a href=\"#{id}\">{}</a>", esc(t)))
        .collect();
    let html = p.html.replacen(
        TOC_PLACEHOLDER,
        &format!("<nav class=\"toc\">{links}</nav>\n"),
        1,
    );
    Ok(html)
}

/// Where the contents line goes, once the sections are known.
const TOC_PLACEHOLDER: &str = "<!--toc-->";

/// Dashed limit lines of the criteria of `kind` (`quantile`, `probability`) on `metric`,
/// for a chart against speed (every speed the criterion applies to shares the line).
fn limit_marks(s: &SummaryFile, kind: &str, metric: &str) -> Vec<Mark> {
    s.criteria
        .iter()
        .filter(|c| c.is_probability() == (kind == "probability") && c.metric_name() == metric)
        .map(|c| Mark {
            at: c.criterion.limit,
            label: format!("limit {}", charts::tick(c.criterion.limit)),
            colour: colour::LIMIT,
            dashed: true,
        })
        .collect()
}

fn figure(id: &str, svg: &str, label: &str, caption: &str) -> String {
    format!(
        "<figure id=\"{}\">{}<figcaption>{}</figcaption></figure>\n",
        esc(id),
        charts::inline(svg, label),
        caption
    )
}

fn slug(s: &str) -> String {
    s.chars()
        .map(|c| if c.is_ascii_alphanumeric() { c } else { '-' })
        .collect()
}

impl Page<'_> {
    /// A folded section: its title is the `<summary>`, its body opens on a click.
    fn section(&mut self, id: &str, title: &str, charts: usize, body: &str) {
        let _ = write!(
            self.html,
            "<section id=\"{id}\" data-charts=\"{charts}\">\n<details class=\"fold\"><summary><h2>{}</h2></summary>\n{body}</details></section>\n",
            esc(title)
        );
        self.toc.push((id.to_string(), title.to_string()));
    }

    fn speed(&self, rpm: f64) -> Option<&SpeedStats> {
        self.s.speeds.iter().find(|x| same_rpm(x.camshaft_rpm, rpm))
    }

    /// The title, the overall verdict, what was run in one line, and the run's warnings.
    fn header(&mut self) {
        let s = self.s;
        let mut b = String::new();
        let _ = writeln!(
            b,
            "<h1>Valve-train tolerance sign-off: {}</h1>",
            esc(&s.study_name)
        );
        let v = s.overall_verdict;
        let n_crit = s.criteria.len();
        let count = |w: Verdict| s.criteria.iter().filter(|c| c.verdict == w).count();
        let _ = writeln!(
            b,
            "<div class=\"overall {}\" id=\"overall\" data-verdict=\"{}\"><span>Overall verdict</span><span class=\"word\">{}</span>\
             <span>{} criteria: {} PASS, {} FAIL, {} INCONCLUSIVE{}</span></div>",
            verdict_class(v),
            verdict_word(v),
            verdict_word(v),
            n_crit,
            count(Verdict::Pass),
            count(Verdict::Fail),
            count(Verdict::Inconclusive),
            if n_crit == 0 {
                " — the study has no criteria, so nothing was judged"
            } else {
                ""
            }
        );
        let speeds: Vec<String> = s.speeds.iter().map(|x| rpm_label(x.camshaft_rpm)).collect();
        let _ = writeln!(
            b,
            "<p class=\"muted\" id=\"run-line\"><code>{}</code> · {} variants · seed {} · {} on {} · camshaft {} rpm (engine = 2 × camshaft) · valvetol {}</p>",
            esc(&s.study_file),
            s.samples,
            s.seed,
            esc(&s.backend),
            esc(&s.device),
            esc(&speeds.join(", ")),
            esc(&s.valvetol_version)
        );
        b.push_str(TOC_PLACEHOLDER);
        if !s.warnings.is_empty() {
            let items: String = s
                .warnings
                .iter()
                .map(|w| format!("<li>{}</li>", esc(w)))
                .collect();
            let _ = writeln!(
                b,
                "<div class=\"warn\" id=\"run-warnings\"><b>Run warnings.</b> The run recovered from these failures; \
                 results computed after a fall-back come from the f64 CPU reference.<ul>{items}</ul></div>"
            );
        }
        let excluded: Vec<String> = s
            .speeds
            .iter()
            .filter(|x| x.n_diverged + x.n_failed > 0)
            .map(|x| {
                format!(
                    "{}: {} diverged, {} could not be set up",
                    both_speeds(x.camshaft_rpm),
                    x.n_diverged,
                    x.n_failed
                )
            })
            .collect();
        if !excluded.is_empty() {
            let _ = writeln!(
                b,
                "<div class=\"warn\"><b>Excluded variants.</b> {}. They are left out of every statistic; \
                 a criterion whose verdict would change if all of them had failed is reported INCONCLUSIVE.</div>",
                esc(&excluded.join("; "))
            );
        }
        let unobserved: Vec<String> = s
            .criteria
            .iter()
            .flat_map(|c| {
                c.speeds
                    .iter()
                    .filter(|x| x.not_observed > 0)
                    .map(move |x| {
                        format!(
                            "{} at {}: {} variant(s)",
                            c.criterion.name,
                            both_speeds(x.camshaft_rpm),
                            x.not_observed
                        )
                    })
            })
            .collect();
        if !unobserved.is_empty() {
            let _ = writeln!(
                b,
                "<div class=\"warn\" id=\"not-observed\"><b>Not observed.</b> {}. In these variants the judged \
                 metric's event did not happen (a valve that never returned to its seat has no seating velocity): \
                 they are judged as failing, never as passing. See <code>status_detail</code> in variants.csv.</div>",
                esc(&unobserved.join("; "))
            );
        }
        let _ = write!(
            self.html,
            "<section id=\"header\" data-charts=\"0\">\n{b}</section>\n"
        );
    }

    /// The run's particulars (folded): files, versions, times, the command and how to
    /// reproduce it.
    fn run_details(&mut self, rendered_utc: &str) {
        let s = self.s;
        let f = self.f;
        let mut b = String::new();
        let speeds: Vec<String> = s
            .speeds
            .iter()
            .map(|x| both_speeds(x.camshaft_rpm))
            .collect();
        let finished = s
            .finished_at_utc
            .clone()
            .or_else(|| {
                f.summary_mtime_utc
                    .clone()
                    .map(|m| format!("{m} (file time)"))
            })
            .unwrap_or_else(|| "unknown".into());
        let canonical = format!(
            "valvetol run {} --samples {} --seed {} --backend {} --out {}",
            shell_quote(&s.study_file),
            s.samples,
            s.seed,
            s.backend,
            shell_quote(&f.dir.display().to_string())
        );
        b.push_str("<dl class=\"meta\">\n");
        let mut row = |k: &str, v: String| {
            let _ = writeln!(b, "<dt>{}</dt><dd>{v}</dd>", esc(k));
        };
        row("Study file", format!("<code>{}</code>", esc(&s.study_file)));
        row(
            "Topology",
            format!(
                "<code>{}</code>, {} coordinates",
                esc(&s.model.topology),
                s.model.coordinates.len()
            ),
        );
        row(
            "valvetol",
            format!("{} (summary format {})", esc(&s.valvetol_version), s.format),
        );
        row("Run finished (UTC)", esc(&finished));
        row("Report rendered (UTC)", esc(rendered_utc));
        row(
            "Backend and device",
            format!(
                "<code>{}</code> — {} ({})",
                esc(&s.backend),
                esc(&s.device),
                esc(&s.integration.precision)
            ),
        );
        row(
            "Samples",
            format!(
                "<span data-v=\"{}\">{}</span> variants{}",
                s.samples,
                s.samples,
                s.sampling_note()
                    .map_or(String::new(), |n| format!(" — {}", esc(&n)))
            ),
        );
        row(
            "Seed",
            format!("<span data-v=\"{}\">{}</span>", s.seed, s.seed),
        );
        row("Speeds", esc(&speeds.join(", ")));
        row(
            "Revolutions",
            format!(
                "{} per variant and speed, the first {} discarded as settling",
                s.integration.revolutions, s.integration.settling_revolutions
            ),
        );
        row(
            "Run time",
            format!("{} s (integration wall time)", span(s.run_time_s)),
        );
        row(
            "Command as run",
            format!("<pre class=\"cmd\">{}</pre>", esc(&s.command)),
        );
        row(
            "To reproduce",
            format!(
                "<pre class=\"cmd\">{}</pre><span class=\"muted\">Variant draws depend only on the seed and the variant index; \
                 <code>valvetol report DIR</code> re-renders this page from the folder's files.</span>",
                esc(&canonical)
            ),
        );
        b.push_str("</dl>\n");
        self.section("run", "Run", 0, &b);
    }

    /// The decision: one card per criterion, in the study's order.
    fn decision(&mut self) -> anyhow::Result<()> {
        let s = self.s;
        let mut b = String::new();
        let mut n = 0;
        if s.criteria.is_empty() {
            b.push_str("<p>The study defines no criteria (<code>[[criteria]]</code>): nothing was judged, so the overall verdict is INCONCLUSIVE.</p>\n");
        }
        b.push_str("<div class=\"cards\">\n");
        for (i, c) in s.criteria.iter().enumerate() {
            let (card, charts) = self.card(i, c)?;
            b.push_str(&card);
            n += charts;
        }
        b.push_str("</div>\n");
        let _ = write!(
            self.html,
            "<section id=\"decision\" data-charts=\"{n}\">\n<h2>Decision</h2>\n{b}</section>\n"
        );
        self.toc.insert(0, ("decision".into(), "Decision".into()));
        Ok(())
    }

    /// One criterion's card: the judged distribution (or probability against speed) with
    /// the limit to scale, the numbers that decide, the drivers and what to change.
    fn card(&self, i: usize, c: &CriterionInfo) -> anyhow::Result<(String, usize)> {
        let mut b = String::new();
        self.card_heading(&mut b, i, c);
        b.push_str("<div class=\"card-body\">\n");
        let charts_n = self.card_chart(&mut b, i, c)?;
        self.card_facts(&mut b, i, c);
        self.card_drivers(&mut b, c);
        b.push_str("</div></div>\n");
        self.card_remedy(&mut b, i, c);
        b.push_str("</article>\n");
        Ok((b, charts_n))
    }

    /// Opens the card's `<article>` (verdict and metric as data attributes) and writes its
    /// heading: number, name, verdict badge and what is judged against which limit.
    fn card_heading(&self, b: &mut String, i: usize, c: &CriterionInfo) {
        let _ = writeln!(
            b,
            "<article class=\"card {}\" id=\"card-{}\" data-criterion=\"{}\" data-verdict=\"{}\" data-metric=\"{}\">\
             <h3><span>{}. {}</span>{}<span class=\"muted\"><code>{}</code> {} {} {} at {} % confidence</span></h3>",
            verdict_class(c.verdict),
            i + 1,
            esc(&c.criterion.name),
            verdict_word(c.verdict),
            esc(c.metric_name()),
            i + 1,
            esc(&c.criterion.name),
            badge(c.verdict),
            wbr(&judged_quantity(c)),
            if c.criterion.below { "below" } else { "above" },
            charts::tick(c.criterion.limit),
            esc(&unit_of(self.s, c)),
            charts::tick(c.criterion.confidence * 100.0)
        );
    }

    /// The card's chart with its caption (or a note that there is nothing to draw); the
    /// number of charts written, 0 or 1.
    fn card_chart(&self, b: &mut String, i: usize, c: &CriterionInfo) -> anyhow::Result<usize> {
        let unit = unit_of(self.s, c);
        let limit_mark = Mark {
            at: c.criterion.limit,
            label: format!("limit {} {}", charts::tick(c.criterion.limit), unit),
            colour: colour::LIMIT,
            dashed: false,
        };
        let chart = if c.is_probability() {
            self.card_probability_chart(c, limit_mark)?
        } else {
            self.card_distribution_chart(c, limit_mark)?
        };
        let Some(svg) = chart else {
            b.push_str("<p class=\"muted\">No ok variant has a value of the judged metric.</p>");
            return Ok(0);
        };
        let rpm = c.deciding().map_or(f64::NAN, |x| x.camshaft_rpm);
        b.push_str(&figure(
            &format!("card-chart-{}", i + 1),
            &svg,
            &format!("judged distribution of {}", c.criterion.name),
            &if c.is_probability() {
                "Event probability at each speed the criterion covers, with its two-sided 95 % interval; dashed: the limit.".to_string()
            } else {
                format!(
                    "Ok variants at the deciding speed; the limit (red) and the estimate and deciding bound are drawn to scale ({} values).",
                    self.f.variants.ok_values(c.metric_name(), rpm).len()
                )
            },
        ));
        Ok(1)
    }

    /// An event criterion's probability at each speed it covers, with its interval and the
    /// limit dashed (`None` when no speed has a probability).
    fn card_probability_chart(
        &self,
        c: &CriterionInfo,
        limit_mark: Mark,
    ) -> anyhow::Result<Option<String>> {
        let metric = c.metric_name();
        let points: Vec<ProbabilityPoint> = c
            .speeds
            .iter()
            .filter_map(|x| {
                let pr = self
                    .speed(x.camshaft_rpm)?
                    .metrics
                    .get(metric)?
                    .probability
                    .as_ref()?;
                Some(ProbabilityPoint::of(x.camshaft_rpm, pr))
            })
            .collect();
        (!points.is_empty())
            .then(|| {
                charts::probability_plot(
                    &format!("P({metric}) against speed"),
                    &points,
                    &[Mark {
                        dashed: true,
                        ..limit_mark
                    }],
                    "95 % Clopper–Pearson interval",
                    (520, 280),
                )
            })
            .transpose()
    }

    /// A quantile criterion's histogram of the ok variants at the deciding speed, with the
    /// limit, the estimate and the deciding bound to scale (`None` when no variant has a value).
    fn card_distribution_chart(
        &self,
        c: &CriterionInfo,
        limit_mark: Mark,
    ) -> anyhow::Result<Option<String>> {
        let d = c.deciding();
        let unit = unit_of(self.s, c);
        let metric = c.metric_name();
        let rpm = d.map_or(f64::NAN, |x| x.camshaft_rpm);
        let values = self.f.variants.ok_values(metric, rpm);
        let mut marks = vec![limit_mark];
        if let Some(e) = d.and_then(|x| x.estimate()) {
            marks.push(Mark {
                at: e,
                label: format!(
                    "{} {}",
                    plevel(c.quantile_level().unwrap_or(f64::NAN)),
                    num_sig(Some(e), 4)
                ),
                colour: colour::TAIL,
                dashed: true,
            });
        }
        if let Some(bd) = deciding_bound(c).0 {
            marks.push(Mark {
                at: bd,
                label: format!("bound {}", num_sig(Some(bd), 4)),
                colour: colour::MIN_MARGIN,
                dashed: true,
            });
        }
        (!values.is_empty())
            .then(|| {
                charts::histogram(&Histogram {
                    title: format!("{metric} at {}", both_speeds(rpm)),
                    x_desc: format!("{metric} ({})", if unit.is_empty() { "-" } else { &unit }),
                    values,
                    marks,
                    size: (520, 280),
                    to_scale: true,
                })
            })
            .transpose()
    }

    /// The card's table of the numbers that decide: deciding speed, estimate, deciding bound
    /// against the limit, out-of-spec fraction and Ppk, exclusions, samples needed.
    fn card_facts(&self, b: &mut String, i: usize, c: &CriterionInfo) {
        let d = c.deciding();
        let unit = unit_of(self.s, c);
        b.push_str("<div><table class=\"facts\">\n");
        let mut fact = |k: &str, v: String| {
            let _ = writeln!(b, "<tr><th>{}</th><td>{v}</td></tr>", esc(k));
        };
        fact("Deciding speed", esc(&both_speeds(c.worst_camshaft_rpm)));
        fact(
            "Estimate",
            format!("{} {}", span(d.and_then(|x| x.estimate())), esc(&unit)),
        );
        let (bound, side) = deciding_bound(c);
        fact(
            &format!("Deciding bound ({side}, one-sided)"),
            match bound {
                Some(v) => format!(
                    "<span class=\"n decides\" data-v=\"{v}\">{}</span> {} against the limit {} {}",
                    num(Some(v)),
                    esc(&unit),
                    if c.criterion.below { "&lt;" } else { "&gt;" },
                    charts::tick(c.criterion.limit)
                ),
                None => "does not exist: the sample is too small for this bound at this confidence"
                    .into(),
            },
        );
        if let Some(x) = d {
            if let Some(o) = &x.out_of_spec {
                fact(
                    "Out of spec",
                    format!(
                        "{} of {} = <span class=\"n\" data-v=\"{}\" id=\"oos-{}\">{}</span> [{}, {}] ({} % two-sided)",
                        o.events,
                        o.n,
                        o.estimate,
                        i + 1,
                        num(fin(o.estimate)),
                        num(fin(o.ci_low)),
                        num(fin(o.ci_high)),
                        charts::tick(o.confidence * 100.0)
                    ),
                );
                fact(
                    "Ppk",
                    format!(
                        "{} <span class=\"muted\">(performance index of the sample; normal assumption — the quantile bound above needs none)</span>",
                        span(x.ppk)
                    ),
                );
            }
            if x.excluded > 0 || x.not_observed > 0 {
                fact(
                    "Excluded / not observed",
                    format!("{} / {} (judged as failing)", x.excluded, x.not_observed),
                );
            }
        }
        fact("Samples needed", self.samples_needed(c));
        b.push_str("</table>\n");
    }

    /// The "Samples needed" cell: an estimate, or why sampling cannot decide, for an
    /// inconclusive criterion; the run's count for a decided one.
    fn samples_needed(&self, c: &CriterionInfo) -> String {
        match (c.verdict, c.samples_needed) {
            (Verdict::Inconclusive, Some(n)) => format!(
                "<span data-v=\"{n}\">≈ {n}</span> <span class=\"muted\">(the run has {})</span>",
                self.s.samples
            ),
            (Verdict::Inconclusive, None) => match &c.reason {
                Some(r) => format!("<span class=\"reason\">{}</span>", esc(r)),
                None => "cannot be decided by sampling alone".into(),
            },
            _ => format!("decided with {}", self.s.samples),
        }
    }

    /// A card's table of the criterion's top three contributors (none when it has none): SRC,
    /// Spearman and the share of variance, or the log-odds per sd for an event.
    fn card_drivers(&self, b: &mut String, c: &CriterionInfo) {
        if c.contributors.is_empty() {
            return;
        }
        let event = c.is_probability();
        let _ = write!(
            b,
            "<table class=\"dense drivers\"><thead><tr><th>Top contributors</th><th>SRC</th><th>Spearman</th><th>{}</th></tr></thead><tbody>",
            if event { "log-odds / sd" } else { "share %" }
        );
        for t in c.contributors.iter().take(3) {
            let _ = write!(
                b,
                "<tr><td><code>{}</code></td>{}{}{}</tr>",
                wbr(&t.parameter),
                td(t.src),
                td(t.spearman),
                if event {
                    td(t.log_odds_per_sd)
                } else {
                    td(fin(t.contribution_pct))
                }
            );
        }
        b.push_str("</tbody></table>\n");
    }

    /// The card's "What to change" box (when the criterion has a remedy): each change with
    /// the command that runs the study with it, then how to compare the two runs.
    fn card_remedy(&self, b: &mut String, i: usize, c: &CriterionInfo) {
        let Some(r) = &c.remedy else {
            return;
        };
        let _ = write!(
            b,
            "<div class=\"cause\" id=\"remedy-{}\"><h4>What to change</h4><ul>",
            i + 1
        );
        for l in remedy_lines(r) {
            let cmd = if l.set.is_empty() {
                String::new()
            } else {
                let args: Vec<String> = l
                    .set
                    .iter()
                    .map(|a| format!("--set {}", shell_quote(a)))
                    .collect();
                format!(
                    "<pre class=\"cmd\">valvetol run {} {} --out {}</pre>",
                    shell_quote(&self.s.study_file),
                    args.join(" "),
                    shell_quote(&format!("{}-changed", self.f.dir.display()))
                )
            };
            let _ = write!(
                b,
                "<li class=\"{}\">{}{cmd}</li>",
                if l.passes { "passes" } else { "nopass" },
                esc(&l.text)
            );
        }
        let then = if r.samples_only {
            String::new()
        } else {
            format!(
                " Then <code>valvetol compare {} DIR-changed</code> shows the difference.",
                esc(&shell_quote(&self.f.dir.display().to_string()))
            )
        };
        let _ = writeln!(
            b,
            "</ul><p class=\"muted\">{}.{then}</p></div>",
            esc(&r.note)
        );
    }

    fn verdicts(&mut self) {
        let s = self.s;
        let mut b = String::new();
        if s.criteria.is_empty() {
            b.push_str("<p>The study defines no criteria (<code>[[criteria]]</code>): nothing was judged, so the overall verdict is INCONCLUSIVE.</p>\n");
        } else {
            b.push_str(
                "<div class=\"scroll\"><table class=\"wide\" id=\"verdict-table\"><thead><tr><th>#</th><th class=\"crit\">Criterion</th><th>Judged</th>\
                 <th>Deciding speed</th><th>Estimate</th><th>Lower bound</th><th>Upper bound</th><th>Limit</th>\
                 <th>Verdict</th><th>Samples to decide</th></tr></thead><tbody>\n",
            );
            for (i, c) in s.criteria.iter().enumerate() {
                let d = c.deciding();
                let unit = unit_of(s, c);
                // The bound that decides: for "below", PASS needs the upper bound under the
                // limit, FAIL the lower bound over it (mirrored for "above").
                let upper_decides = match c.verdict {
                    Verdict::Pass => Some(c.criterion.below),
                    Verdict::Fail => Some(!c.criterion.below),
                    Verdict::Inconclusive => None,
                };
                let bound = |x: Option<f64>, decides: bool| {
                    let cell = td(x);
                    if decides {
                        cell.replacen("<td class=\"n\"", "<td class=\"n decides\"", 1)
                    } else {
                        cell
                    }
                };
                let needed = match (verdict_word(c.verdict), c.samples_needed) {
                    ("INCONCLUSIVE", Some(n)) => format!(
                        "<span data-v=\"{n}\">≈ {n}</span> <span class=\"muted\">(run has {})</span>",
                        s.samples
                    ),
                    ("INCONCLUSIVE", None) => match &c.reason {
                        Some(r) => format!("<span class=\"reason\">{}</span>", esc(r)),
                        None => "cannot be decided by sampling alone".into(),
                    },
                    _ => "—".into(),
                };
                let _ = writeln!(
                    b,
                    "<tr class=\"criterion\" data-verdict=\"{}\"><td>{}</td><td class=\"crit\">{}</td><td><code>{}</code><br>\
                     <span class=\"muted\">{} bounds, {} %</span></td><td class=\"n\">{}</td>{}{}{}\
                     <td class=\"n\">{} <span data-v=\"{}\">{}</span> {}</td><td>{}</td><td>{}</td></tr>",
                    verdict_word(c.verdict),
                    i + 1,
                    esc(&c.criterion.name),
                    wbr(&judged_quantity(c)),
                    if c.is_probability() {
                        "Clopper–Pearson"
                    } else {
                        "order-statistic"
                    },
                    charts::tick(c.criterion.confidence * 100.0),
                    esc(&both_speeds(c.worst_camshaft_rpm)),
                    td(d.and_then(|x| x.estimate())),
                    bound(d.and_then(|x| x.bound_low()), upper_decides == Some(false)),
                    bound(d.and_then(|x| x.bound_high()), upper_decides == Some(true)),
                    if c.criterion.below { "&lt;" } else { "&gt;" },
                    c.criterion.limit,
                    charts::tick(c.criterion.limit),
                    esc(&unit),
                    badge(c.verdict),
                    needed
                );
            }
            b.push_str("</tbody></table></div>\n<p class=\"muted\">Bounds are one-sided at the criterion's confidence; the one \
                        that decides a PASS or FAIL is in bold. “—”: the sample is too small for that bound to exist.</p>\n");
            // Per-speed detail where a criterion covers more than one speed.
            if s.criteria.iter().any(|c| c.speeds.len() > 1) {
                b.push_str("<h3>Per speed</h3><table class=\"dense\"><thead><tr><th>Criterion</th><th>Camshaft rpm</th><th>Engine rpm</th><th>Estimate</th><th>Lower bound</th><th>Upper bound</th><th>Excluded</th><th>Verdict</th></tr></thead><tbody>\n");
                for c in s.criteria.iter().filter(|c| c.speeds.len() > 1) {
                    for x in &c.speeds {
                        let _ = writeln!(
                            b,
                            "<tr><td>{}</td><td class=\"n\">{}</td><td class=\"n\">{}</td>{}{}{}<td class=\"n\">{}</td><td>{}</td></tr>",
                            esc(&c.criterion.name),
                            rpm_label(x.camshaft_rpm),
                            rpm_label(x.engine_rpm),
                            td(x.estimate()),
                            td(x.bound_low()),
                            td(x.bound_high()),
                            x.excluded,
                            badge(x.verdict())
                        );
                    }
                }
                b.push_str("</tbody></table>\n");
            }
            let n = s.samples.max(1) as f64;
            let _ = writeln!(
                b,
                "<p class=\"muted\">PASS: the one-sided confidence bound lies on the safe side of the limit; FAIL: it lies beyond \
                 the limit on the other side; INCONCLUSIVE: the bounds straddle the limit, or the deciding bound does not exist \
                 because the sample is too small for it at this confidence (“—”), and more samples would decide it \
                 (the column gives the total estimated to suffice if the observed rate or quantile held). \
                 With zero events in N samples the 95 % upper bound on a probability is about 3/N — here 3/{} ≈ {} — \
                 so a probability limit can only be shown with N well above 3/limit.</p>",
                s.samples,
                num_sig(Some(3.0 / n), 3)
            );
        }
        self.section("verdicts", "Verdict table", 0, &b);
    }

    fn tolerances(&mut self) {
        let s = self.s;
        let mut b = String::new();
        if s.tolerances.is_empty() {
            b.push_str("<p>No parameter is toleranced: every variant is the nominal train.</p>\n");
        } else {
            b.push_str(
                "<div class=\"scroll\"><table class=\"wide\" id=\"tolerance-table\"><thead><tr><th>Parameter</th><th>As written</th><th>Unit</th><th>Distribution</th>\
                 <th>Nominal</th><th>Spread</th><th>Truncated to</th><th>Sampled mean</th><th>Sampled sd</th></tr></thead><tbody>\n",
            );
            for t in &s.tolerances {
                let d = &t.distribution;
                let g = |k: &str| d.get(k).and_then(serde_json::Value::as_f64);
                let kind = d
                    .get("distribution")
                    .and_then(|x| x.as_str())
                    .unwrap_or("?");
                let spread = match kind {
                    // The drawing form (normal truncated at nominal ± tol) as drawn.
                    "normal" => match (g("mean"), g("sd"), g("lower"), g("upper")) {
                        (Some(m), Some(sd), Some(l), Some(h))
                            if h > l && ((m - l) - (h - m)).abs() <= 1e-9 * (h - l) =>
                        {
                            let tol = (h - l) / 2.0;
                            format!(
                                "± {} (Cp {})",
                                short_number(tol),
                                short_number(tol / (3.0 * sd))
                            )
                        }
                        _ => format!("sd {}", g("sd").map_or("—".into(), short_number)),
                    },
                    "uniform" => format!("{} … {}", num(g("min")), num(g("max"))),
                    "triangular" => format!(
                        "{} … {} … {} (min, mode, max)",
                        num(g("min")),
                        num(g("mode")),
                        num(g("max"))
                    ),
                    _ => "—".into(),
                };
                let trunc = match (g("lower"), g("upper")) {
                    (None, None) => "—".into(),
                    (l, u) => format!("[{}, {}]", num(l), num(u)),
                };
                let _ = writeln!(
                    b,
                    "<tr><td><code>{}</code></td><td class=\"as-written\">{}</td><td>{}</td><td title=\"{}\">{}</td>{}<td class=\"n\">{}</td><td class=\"n\">{}</td>{}{}</tr>",
                    esc(&t.parameter),
                    esc(&t.as_written),
                    esc(&t.unit),
                    esc(&t.description),
                    esc(kind),
                    td(t.nominal),
                    spread,
                    trunc,
                    td(t.sampled_mean),
                    td(t.sampled_sd)
                );
            }
            b.push_str("</tbody></table></div>\n<p class=\"muted\">Sampled mean and sd are over all drawn variants; compare them with the \
                        distribution to check that the sample represents the tolerance (a truncated normal has a slightly smaller sd than its parameter).</p>\n");
        }
        self.section("tolerances", "Tolerances as sampled", 0, &b);
    }

    fn trace_metric(&self, rpm: f64, metric: &str) -> Option<f64> {
        self.history(rpm)?
            .trains
            .iter()
            .find(|t| t.variant.is_none())
            .and_then(|t| t.metrics.get(metric).copied().flatten())
    }

    /// The histories recorded at `rpm`.
    fn history(&self, rpm: f64) -> Option<&super::data::SpeedHistories> {
        self.f
            .histories
            .as_ref()?
            .speeds
            .iter()
            .find(|s| same_rpm(s.camshaft_rpm, rpm))
    }

    fn distributions(&mut self) -> anyhow::Result<()> {
        let s = self.s;
        let mut b = String::new();
        let mut n = 0;
        let _ = write!(
            b,
            "<p>Histograms of the key metrics over the ok variants, one per speed. Marked: spec limits from the criteria \
             (<span style=\"color:#be0000\">red</span>), the median and P99.865 (<span style=\"color:#783caa\">purple</span>; \
             P1 as well where a low value is the bad tail), and the nominal train (<span style=\"color:#1f77b4\">blue</span>; no tolerances and no cam errors, at the speeds with time histories). \
             All metrics are tabulated under <a href=\"#quantiles\">Quantile tables</a>.</p>\n\
             <p class=\"muted\" id=\"key-metrics\" data-key-metrics=\"{}\">Key metrics: {}</p>\n",
            esc(&self.key.join(",")),
            self.key
                .iter()
                .map(|k| format!("<code>{}</code>", esc(k)))
                .collect::<Vec<_>>()
                .join(", ")
        );
        // One speed: every key metric in one two-column grid. Several speeds: one row of
        // small multiples per metric, speeds across, so the page stays scannable.
        let many = s.speeds.len() > 2;
        let size = if many { (420, 270) } else { (540, 300) };
        if !many {
            b.push_str("<div class=\"grid2\">\n");
        }
        for m in self.key.clone() {
            let Some(def) = s.metric(&m) else { continue };
            let unit = def.unit.clone();
            let doc = def.doc.clone();
            if many {
                let _ = writeln!(
                    b,
                    "<h3><code>{}</code> ({})</h3><p class=\"muted\">{}</p><div class=\"grid3\">",
                    esc(&m),
                    esc(&unit),
                    esc(&doc)
                );
            }
            for sp in &s.speeds {
                let Some(st) = sp.metrics.get(&m) else {
                    continue;
                };
                let values = self.f.variants.ok_values(&m, sp.camshaft_rpm);
                if values.iter().all(|v| !v.is_finite()) {
                    // No ok variant has a value here (n = 0): no empty chart.
                    continue;
                }
                let mut marks = Vec::new();
                if is_force_min(s, &m) {
                    // Below 0 N the contact has opened: the line the margin is read against.
                    marks.push(Mark {
                        at: 0.0,
                        label: "0 N".into(),
                        colour: colour::LIMIT,
                        dashed: true,
                    });
                }
                for c in s.criteria.iter().filter(|c| {
                    !c.is_probability()
                        && c.metric_name() == m
                        && (c.criterion.speeds_camshaft_rpm.is_empty()
                            || c.criterion
                                .speeds_camshaft_rpm
                                .iter()
                                .any(|r| same_rpm(*r, sp.camshaft_rpm)))
                }) {
                    marks.push(Mark {
                        at: c.criterion.limit,
                        label: format!(
                            "limit {} {}",
                            charts::tick(c.criterion.limit),
                            if unit == "-" { "" } else { &unit }
                        ),
                        colour: colour::LIMIT,
                        dashed: false,
                    });
                }
                let q = |p: f64| st.q(p);
                if let Some(v) = q(0.5) {
                    marks.push(Mark {
                        at: v,
                        label: "P50".into(),
                        colour: colour::MEDIAN,
                        dashed: true,
                    });
                }
                if let Some(v) = q(0.99865) {
                    marks.push(Mark {
                        at: v,
                        label: "P99.865".into(),
                        colour: colour::TAIL,
                        dashed: false,
                    });
                }
                if low_is_bad(s, &m) {
                    if let Some(v) = q(0.01) {
                        marks.push(Mark {
                            at: v,
                            label: "P1".into(),
                            colour: colour::TAIL,
                            dashed: false,
                        });
                    }
                }
                if let Some(v) = self.trace_metric(sp.camshaft_rpm, &m) {
                    marks.push(Mark {
                        at: v,
                        label: "nominal".into(),
                        colour: colour::NOMINAL,
                        dashed: true,
                    });
                }
                let unit_txt = if unit == "-" {
                    "-".to_string()
                } else {
                    unit.clone()
                };
                let svg = charts::histogram(&Histogram {
                    title: format!("{m} at {} rpm", rpm_label(sp.camshaft_rpm)),
                    x_desc: format!("{m} ({unit_txt})"),
                    values,
                    marks,
                    size,
                    to_scale: false,
                })?;
                let what = if many {
                    String::new()
                } else {
                    format!("<code>{}</code> — {}. ", wbr(&m), esc(&doc))
                };
                let cap = format!(
                    "{what}{} rpm camshaft: n = {}, mean {}, sd {}, P1 {}, P50 {}, P99.865 {} {}",
                    rpm_label(sp.camshaft_rpm),
                    st.n(),
                    span(st.mean()),
                    span(st.sd()),
                    span(q(0.01)),
                    span(q(0.5)),
                    span(q(0.99865)),
                    esc(&unit)
                );
                b.push_str(&figure(
                    &format!("hist-{}-{}", slug(&m), slug(&rpm_label(sp.camshaft_rpm))),
                    &svg,
                    &format!("histogram of {m} at {} rpm", rpm_label(sp.camshaft_rpm)),
                    &cap,
                ));
                n += 1;
            }
            if many {
                b.push_str("</div>\n");
            }
        }
        if !many {
            b.push_str("</div>\n");
        }
        self.section("distributions", "Distributions of the key metrics", n, &b);
        Ok(())
    }

    fn quantiles(&mut self) {
        let s = self.s;
        let mut b = String::new();
        b.push_str("<p class=\"muted\">Quantiles are sample quantiles; brackets give the distribution-free confidence interval \
                    (order statistics) where the sample size allows one. Ppk is the performance index of this sample against the criteria's \
                    limits on the metric (from the overall sd, assuming a normal distribution: read it as indicative, and only where a \
                    criterion gives a limit); the quantiles need no such assumption. Key metrics in bold.</p>\n");
        let levels = [0.01, 0.05, 0.5, 0.95, 0.99, 0.99865];
        for sp in &s.speeds {
            let _ = writeln!(
                b,
                "<h3 id=\"quantiles-{}\">Camshaft {} rpm (engine {} rpm) — {} ok, {} diverged, {} failed; step {} µs, {} steps per revolution</h3>",
                slug(&rpm_label(sp.camshaft_rpm)),
                rpm_label(sp.camshaft_rpm),
                rpm_label(sp.engine_rpm),
                sp.n_ok,
                sp.n_diverged,
                sp.n_failed,
                num(Some(sp.step_s * 1e6)),
                sp.steps_per_revolution
            );
            b.push_str("<div class=\"scroll\"><table class=\"dense wide\"><thead><tr><th>Metric</th><th>Unit</th><th>n</th><th>Mean</th><th>sd</th><th>Min</th>");
            for l in levels {
                let _ = write!(b, "<th>{}</th>", plevel(l));
            }
            b.push_str("<th>P99.865 CI</th><th>Max</th><th>Ppk</th></tr></thead><tbody>\n");
            for def in s.metrics.iter().filter(|d| d.kind != MetricKind::Event) {
                let Some(st) = sp.metrics.get(&def.name) else {
                    continue;
                };
                let _ = write!(
                    b,
                    "<tr class=\"{}\" data-metric=\"{}\"><td><code>{}</code></td><td>{}</td><td class=\"n\">{}</td>{}{}{}",
                    if self.key.contains(&def.name) { "key" } else { "" },
                    esc(&def.name),
                    esc(&def.name),
                    esc(&def.unit),
                    st.n(),
                    td(st.mean()),
                    td(st.sd()),
                    td(st.min())
                );
                for l in levels {
                    b.push_str(&td(st.q(l)));
                }
                let ci = st
                    .quantile(0.99865)
                    .map(|q| format!("[{}, {}]", num(q.ci_low), num(q.ci_high)))
                    .unwrap_or_else(|| "—".into());
                let _ = writeln!(
                    b,
                    "<td class=\"n\">{}</td>{}{}</tr>",
                    ci,
                    td(st.max()),
                    td(st.capability.as_ref().and_then(|c| fin(c.ppk)))
                );
            }
            b.push_str("</tbody></table></div>\n");
            if s.metrics.iter().any(|d| d.kind == MetricKind::Event) {
                b.push_str("<table class=\"dense\"><thead><tr><th>Event</th><th>Events / n</th><th>Probability</th><th>95 % interval (Clopper–Pearson, two-sided)</th></tr></thead><tbody>\n");
            }
            for def in s.metrics.iter().filter(|d| d.kind == MetricKind::Event) {
                let Some(pr) = sp
                    .metrics
                    .get(&def.name)
                    .and_then(|m| m.probability.as_ref())
                else {
                    continue;
                };
                let _ = writeln!(
                    b,
                    "<tr data-metric=\"{}\"><td><code>{}</code></td><td class=\"n\">{} / {}</td>{}<td class=\"n\">[{}, {}]</td></tr>",
                    esc(&def.name),
                    esc(&def.name),
                    pr.events,
                    pr.n,
                    td(fin(pr.estimate)),
                    span(fin(pr.ci_low)),
                    span(fin(pr.ci_high))
                );
            }
            if s.metrics.iter().any(|d| d.kind == MetricKind::Event) {
                b.push_str("</tbody></table>\n");
            }
        }
        self.section("quantiles", "Quantile tables (all metrics)", 0, &b);
    }

    /// Each key metric's median and tails against speed (only with several speeds).
    fn against_speed(&mut self) -> anyhow::Result<()> {
        let s = self.s;
        if s.speeds.len() < 2 {
            return Ok(());
        }
        let mut b = String::new();
        let mut n = 0;
        b.push_str("<p>Each key metric against camshaft speed: the median and the P1 and P99.865 sample quantiles over the \
                    ok variants at each speed, with the criteria's limits. A resonance shows as a peak between speeds only if \
                    the speeds are close enough to resolve it: sweep a range (<code>engine_rpm = { from, to, step }</code>).</p>\n\
                    <div class=\"grid2\">\n");
        for m in self.key.clone() {
            let Some(def) = s.metric(&m) else { continue };
            let series = |p: f64| -> Vec<(f64, f64)> {
                s.speeds
                    .iter()
                    .filter_map(|sp| {
                        let v = sp.metrics.get(&m)?.q(p)?;
                        Some((sp.camshaft_rpm, v))
                    })
                    .collect()
            };
            let lines: Vec<Line> = [
                (0.01, "P1", colour::TAIL, true),
                (0.50, "median", colour::MEDIAN, false),
                (0.99865, "P99.865", colour::TAIL, false),
            ]
            .into_iter()
            .map(|(p, label, c, dashed)| Line {
                label: label.into(),
                segments: vec![series(p)],
                colour: c,
                dashed,
            })
            .filter(|l| l.segments[0].len() >= 2)
            .collect();
            if lines.is_empty() {
                continue;
            }
            let mut hmarks = limit_marks(s, "quantile", &m);
            if is_force_min(s, &m) {
                hmarks.push(Mark {
                    at: 0.0,
                    label: "0 N: contact opens".into(),
                    colour: colour::LIMIT,
                    dashed: true,
                });
            }
            // A safety factor matters between 1 and 2; a tail of 50 at low speed would
            // flatten that range to a line: the axis is cut at 4.
            let top = lines
                .iter()
                .flat_map(|l| l.segments.iter().flatten().map(|q| q.1))
                .fold(f64::NEG_INFINITY, f64::max);
            let cut = m == metric::SPRING_SAFETY_FACTOR.named() && top > 4.0;
            let svg = charts::line_plot(&LinePlot {
                title: format!("{m} against speed"),
                x_desc: "camshaft speed (rpm); engine = 2 × camshaft".into(),
                y_desc: format!("{m} ({})", def.unit),
                lines,
                hmarks,
                y_range: cut.then_some((0.0, 4.0)),
                size: (540, 300),
                ..Default::default()
            })?;
            b.push_str(&figure(
                &format!("speed-{}", slug(&m)),
                &svg,
                &format!("{m} against speed"),
                &format!(
                    "{}{}",
                    esc(&def.doc),
                    if cut {
                        " The axis is cut at 4 (larger values are drawn at 4) so that the critical range 1–2 stays readable."
                    } else {
                        ""
                    }
                ),
            ));
            n += 1;
        }
        b.push_str("</div>\n");
        self.section("against-speed", "Key metrics against speed", n, &b);
        Ok(())
    }

    /// Each variant's jump speed (see `crate::jump`): its distribution function over the
    /// study's speeds and the probability at the overspeed.
    fn jump_speed(&mut self) -> anyhow::Result<()> {
        let s = self.s;
        // One speed brackets nothing: no section (no dead link either).
        let Some(j) = s
            .jump_speed
            .as_ref()
            .filter(|j| j.speeds_engine_rpm.len() > 1)
        else {
            return Ok(());
        };
        let mut b = String::new();
        let top = j.speeds_engine_rpm.last().copied().unwrap_or(f64::NAN);
        let bottom = j.speeds_engine_rpm.first().copied().unwrap_or(f64::NAN);
        let _ = write!(
            b,
            "<p>A variant's jump speed is the lowest study speed at which its <code>{}</code> is lost; it lies between \
             that speed and the one below (the resolution is the spacing of the speeds). Of {} variants with a usable \
             bracket, {} kept contact at every speed up to {}, {} lost it already at {}, and {} were \
             excluded (diverged or not set up before their first loss).",
            esc(&j.contact),
            j.n_usable,
            j.n_above_range,
            both_speeds(top / 2.0),
            j.n_below_range,
            both_speeds(bottom / 2.0),
            j.n_excluded,
        );
        if let Some(d) = &j.estimate {
            let at = |p: f64| {
                d.quantiles
                    .iter()
                    .find(|q| (q.p - p).abs() < 1e-9)
                    .and_then(|q| fin(q.value))
            };
            let _ = write!(
                b,
                " Estimated jump speed of the bracketed variants (quasi-static margin law inside the bracket): \
                 P1 {}, median {}, P99 {} rpm engine (camshaft: half).",
                span(at(0.01)),
                span(at(0.5)),
                span(at(0.99))
            );
        }
        b.push_str("</p>\n");
        let confidence = j
            .cdf
            .iter()
            .find_map(|c| c.probability.as_ref().map(|p| p.confidence))
            .unwrap_or(f64::NAN);
        if let Some(o) = &j.overspeed {
            let _ = writeln!(
                b,
                "<p id=\"jump-overspeed\"><b>P(jump speed ≤ overspeed {})</b> = {} ({} of {} variants; {} \
                 undetermined, counted as events for the upper bound): {} % interval [{}, {}].</p>",
                both_speeds(o.engine_rpm / 2.0),
                span(fin(o.estimate)),
                o.events,
                o.n,
                o.undetermined,
                charts::tick(100.0 * confidence),
                span(fin(o.ci_low)),
                span(fin(o.ci_high)),
            );
        }
        let points: Vec<ProbabilityPoint> = j
            .cdf
            .iter()
            .filter_map(|c| {
                let p = c.probability.as_ref()?;
                Some(ProbabilityPoint::of(c.engine_rpm / 2.0, p))
            })
            .collect();
        let mut n = 0;
        if !points.is_empty() {
            let svg = charts::probability_plot(
                "P(jump speed ≤ speed)",
                &points,
                &[],
                "two-sided Clopper–Pearson interval",
                (540, 300),
            )?;
            b.push_str("<div class=\"grid2\">");
            b.push_str(&figure(
                "jump-cdf",
                &svg,
                "jump speed distribution",
                "Share of variants whose cam contact is lost at or below each speed; the axis is camshaft rpm (engine rpm = 2 × camshaft, as in the text above).",
            ));
            b.push_str("</div>\n");
            n = 1;
        }
        self.section("jump-speed", "Jump speed", n, &b);
        Ok(())
    }

    fn probabilities(&mut self) -> anyhow::Result<()> {
        let s = self.s;
        let mut b = String::new();
        let mut n = 0;
        b.push_str("<p>Probability of each event against camshaft speed: point estimate with its two-sided 95 % Clopper–Pearson \
                    interval (exact for a binomial count). Criteria on the event are drawn as dashed limits; their verdicts use the \
                    one-sided bound at the criterion's confidence, shown in the verdict table.</p>\n");
        if event_metrics(s).is_empty() {
            // A positive (desmodromic) drive opens its contacts by design and has no seat or
            // spring: there is no event to estimate, and the report says so.
            b.push_str("<p>This train has no contact-loss or bounce events: its drive contacts open by design \
                        at every hand-over between the cams (see their <code>_separated</code> counts and gaps).</p>\n");
        }
        b.push_str("<div class=\"grid2\">\n");
        for e in event_metrics(s) {
            let points: Vec<ProbabilityPoint> = s
                .speeds
                .iter()
                .filter_map(|sp| {
                    let pr = sp.metrics.get(&e)?.probability.as_ref()?;
                    Some(ProbabilityPoint::of(sp.camshaft_rpm, pr))
                })
                .collect();
            if points.is_empty() {
                continue;
            }
            let limits = limit_marks(s, "probability", &e);
            let svg = charts::probability_plot(
                &format!("P({e}) against speed"),
                &points,
                &limits,
                "95 % Clopper–Pearson interval",
                (540, 300),
            )?;
            let cap: Vec<String> = s
                .speeds
                .iter()
                .filter_map(|sp| {
                    let pr = sp.metrics.get(&e)?.probability.as_ref()?;
                    Some(format!(
                        "{} rpm: {} of {} → {} [{}, {}]",
                        rpm_label(sp.camshaft_rpm),
                        pr.events,
                        pr.n,
                        span(fin(pr.estimate)),
                        span(fin(pr.ci_low)),
                        span(fin(pr.ci_high))
                    ))
                })
                .collect();
            b.push_str(&figure(
                &format!("prob-{}", slug(&e)),
                &svg,
                &format!("probability of {e} against speed"),
                &cap.join("; "),
            ));
            n += 1;
        }
        b.push_str("</div>\n");
        self.section(
            "probabilities",
            "Probability of contact loss and valve bounce",
            n,
            &b,
        );
        Ok(())
    }

    /// The speed a key metric's sensitivity is shown at: the deciding speed of a criterion
    /// on it, else the highest speed.
    fn sensitivity_speed(&self, metric: &str) -> Option<&SpeedStats> {
        let s = self.s;
        s.criteria
            .iter()
            .filter(|c| c.metric_name() == metric)
            .map(|c| c.worst_camshaft_rpm)
            .find_map(|r| self.speed(r))
            .or_else(|| {
                s.speeds
                    .iter()
                    .max_by(|a, b| a.camshaft_rpm.total_cmp(&b.camshaft_rpm))
            })
    }

    fn sensitivity(&mut self) -> anyhow::Result<()> {
        let s = self.s;
        let mut b = String::new();
        let mut n = 0;
        b.push_str("<p>Which tolerances drive each key metric. Bars: standardised regression coefficient (SRC: change of the metric, \
                    in its standard deviations, per standard deviation of the tolerance; red raises it, blue lowers it). Dots: \
                    Spearman rank correlation. Text: the tolerance's share of the variance the linear model explains. A low R² means \
                    the metric depends on the tolerances non-linearly or through interactions: trust the ranks more than the shares.</p>\n");
        let mut table_rows: Vec<(String, f64)> = Vec::new();
        b.push_str("<div class=\"grid2\">\n");
        for m in self.key.clone() {
            let Some(sp) = self.sensitivity_speed(&m) else {
                continue;
            };
            let Some(sens) = sp.sensitivity.get(&m) else {
                continue;
            };
            let mut bars: Vec<TornadoBar> = sens
                .inputs
                .iter()
                .filter_map(|i| {
                    Some(TornadoBar {
                        label: i.parameter.clone(),
                        src: i.src?,
                        spearman: i.spearman,
                        contribution_pct: fin(i.contribution_pct).unwrap_or(0.0),
                    })
                })
                .collect();
            if bars.is_empty() {
                let _ = writeln!(
                    b,
                    "<p><code>{}</code>: no sensitivity (the regression is undefined: too few ok variants or a constant metric).</p>",
                    esc(&m)
                );
                continue;
            }
            bars.sort_by(|a, c| c.src.abs().total_cmp(&a.src.abs()));
            bars.truncate(10);
            let svg = charts::tornado(
                &format!(
                    "{m} at {} rpm — R² = {}",
                    rpm_label(sp.camshaft_rpm),
                    num_sig(sens.r_squared, 3)
                ),
                &bars,
                540,
            )?;
            let top: Vec<String> = bars
                .iter()
                .take(3)
                .map(|x| {
                    format!(
                        "<code>{}</code> {} %",
                        esc(&x.label),
                        num_sig(Some(x.contribution_pct), 3)
                    )
                })
                .collect();
            b.push_str(&figure(
                &format!("tornado-{}", slug(&m)),
                &svg,
                &format!("sensitivity of {m}"),
                &format!(
                    "{} at {} rpm: R² = {}; largest shares {}",
                    esc(&m),
                    rpm_label(sp.camshaft_rpm),
                    span(sens.r_squared),
                    top.join(", ")
                ),
            ));
            table_rows.push((m.clone(), sp.camshaft_rpm));
            n += 1;
        }
        b.push_str("</div>\n");
        let sobol: Vec<(String, &SpeedStats)> = table_rows
            .iter()
            .filter_map(|(m, r)| self.speed(*r).map(|sp| (m.clone(), sp)))
            .filter(|(m, sp)| sp.sobol.contains_key(m))
            .collect();
        if !sobol.is_empty() {
            b.push_str("<h3>Sobol indices</h3><p>Variance-based, from a separate pick-freeze design \
                        (first order: Saltelli 2010; total: Jansen), bootstrap intervals. First order: the share of the \
                        metric's variance the tolerance causes alone; total: with all its interactions. Unlike the shares above \
                        they need no linear model.</p>\n");
            for (m, sp) in sobol {
                let x = &sp.sobol[&m];
                let _ = writeln!(
                    b,
                    "<div class=\"scroll\"><table class=\"dense sobol\" data-metric=\"{}\"><caption><code>{}</code> at {} rpm ({} design rows, {} % intervals)</caption>\
                     <thead><tr><th>Tolerance</th><th>First order</th><th>interval</th><th>Total</th><th>interval</th></tr></thead><tbody>",
                    esc(&m),
                    esc(&m),
                    rpm_label(sp.camshaft_rpm),
                    x.indices.rows,
                    num_sig(Some(100.0 * x.indices.confidence), 3)
                );
                for (p, i) in x.rows_by_total() {
                    let _ = writeln!(
                        b,
                        "<tr><td><code>{}</code></td>{}<td>[{}, {}]</td>{}<td>[{}, {}]</td></tr>",
                        esc(p),
                        td(fin(i.first_order)),
                        num_sig(fin(i.first_order_interval.0), 3),
                        num_sig(fin(i.first_order_interval.1), 3),
                        td(fin(i.total)),
                        num_sig(fin(i.total_interval.0), 3),
                        num_sig(fin(i.total_interval.1), 3)
                    );
                }
                b.push_str("</tbody></table></div>\n");
            }
        }
        if !table_rows.is_empty() {
            b.push_str("<h3>Contribution to explained variance (%)</h3><div class=\"scroll\"><table class=\"dense\"><thead><tr><th>Tolerance</th>");
            for (m, r) in &table_rows {
                let _ = write!(
                    b,
                    "<th><code>{}</code><br>{} rpm</th>",
                    wbr(m),
                    rpm_label(*r)
                );
            }
            b.push_str("</tr></thead><tbody>\n");
            for t in &s.tolerances {
                let _ = write!(b, "<tr><td><code>{}</code></td>", esc(&t.parameter));
                for (m, r) in &table_rows {
                    let v = self
                        .speed(*r)
                        .and_then(|sp| sp.sensitivity.get(m))
                        .and_then(|x| x.inputs.iter().find(|i| i.parameter == t.parameter))
                        .and_then(|i| fin(i.contribution_pct));
                    b.push_str(&td(v));
                }
                b.push_str("</tr>\n");
            }
            b.push_str("<tr><td><b>R²</b></td>");
            for (m, r) in &table_rows {
                let v = self
                    .speed(*r)
                    .and_then(|sp| sp.sensitivity.get(m))
                    .and_then(|x| x.r_squared);
                b.push_str(&td(v));
            }
            b.push_str("</tr></tbody></table></div>\n");
        }
        self.section(
            "sensitivity",
            "Sensitivity: which tolerances drive the key metrics",
            n,
            &b,
        );
        Ok(())
    }

    fn trace_speeds(&self) -> Vec<f64> {
        self.f
            .histories
            .iter()
            .flat_map(|h| h.speeds.iter().map(|s| s.camshaft_rpm))
            .collect()
    }

    fn histories(&mut self) -> anyhow::Result<()> {
        let f = self.f;
        let mut b = String::new();
        let mut n = 0;
        let Some(h) = f.histories.as_ref().filter(|h| !h.speeds.is_empty()) else {
            b.push_str("<p class=\"warn\">No time histories were recorded in this folder (<code>traces/index.json</code> is missing, or was written by an older valvetol). \
                        Re-run the study, or record one train with <code>valvetol trace STUDY --variant I --speed RPM --out DIR</code>.</p>\n");
            self.section("time-histories", "Time histories", 0, &b);
            return Ok(());
        };
        let cam = h.cam_contact.clone();
        let _ = writeln!(
            b,
            "<p>Histories over cam angle, recorded by the run: the nominal train, the variant that decides each criterion \
             (for a quantile, the variant at the judged quantile; for an event, the first variant that has it) and, shaded, the \
             P1–P99 band per sample over up to {} variants spread evenly over the sample. Dashed: the kinematic reference of \
             the rigid nominal train. Measured revolutions are folded onto 0–360°; each is drawn. <code>valvetol trace</code> \
             records any other variant, with a CSV of every coordinate and force.</p>",
            h.band_variants_asked
        );
        for sp in &h.speeds {
            let rpm = sp.camshaft_rpm;
            let _ = write!(
                b,
                "<h3 id=\"histories-{}\">Camshaft {} rpm (engine {} rpm)</h3>\n<table class=\"dense\"><thead><tr><th>Train</th><th>Why drawn</th><th>Status</th>\
                 <th>min {cam} force (N)</th><th>peak {cam} force (N)</th><th>peak Hertz stress (MPa)</th>\
                 <th>peak valve accel. (m/s²)</th><th>seating velocity (m/s)</th></tr></thead><tbody>\n",
                slug(&rpm_label(rpm)),
                rpm_label(rpm),
                rpm_label(2.0 * rpm),
                cam = esc(&cam)
            );
            let st = styles(sp);
            for (t, style) in sp.trains.iter().zip(&st) {
                let c = style.colour;
                let g = |k: &str| t.metrics.get(k).copied().flatten();
                let why: Vec<String> = t
                    .roles
                    .iter()
                    .map(|r| match &r.criterion {
                        Some(c) => format!("decides “{}”: {}", esc(c), esc(&r.why)),
                        None => esc(&r.why),
                    })
                    .collect();
                let name = match t.variant {
                    None => "nominal".to_string(),
                    Some(i) => format!("variant {i}"),
                };
                let _ = writeln!(
                    b,
                    "<tr><td style=\"white-space:nowrap\"><span class=\"swatch\" style=\"background:rgb({},{},{})\"></span>{}</td><td>{}</td><td>{}</td>{}{}{}{}{}</tr>",
                    c.0,
                    c.1,
                    c.2,
                    esc(&name),
                    if why.is_empty() { "reference".to_string() } else { why.join("; ") },
                    esc(&t.status),
                    td(g(&metric::CONTACT_FORCE_MIN.of(&cam))),
                    td(g(&metric::CONTACT_FORCE_MAX.of(&cam))),
                    td(g(metric::CAM_HERTZ_STRESS_MAX.named())),
                    td(g(metric::VALVE_ACCEL_PEAK.named())),
                    td(g(metric::SEATING_VELOCITY.named()))
                );
            }
            b.push_str("</tbody></table>\n");
            if sp.trains.is_empty() || sp.samples == 0 {
                b.push_str("<p class=\"warn\">No train could be recorded at this speed.</p>\n");
                continue;
            }
            let detail = if sp.trains.len() > 1 { 1 } else { 0 };
            let charts = history_charts(h, sp, &st, detail)?;
            b.push_str("<div class=\"grid1\">\n");
            for c in charts {
                b.push_str(&figure(
                    &format!("trace-{}-{}", c.id, slug(&rpm_label(rpm))),
                    &c.svg,
                    &c.label,
                    &esc(&c.caption),
                ));
                n += 1;
            }
            b.push_str("</div>\n");
        }
        self.section("time-histories", "Time histories over cam angle", n, &b);
        Ok(())
    }

    fn spectrum(&mut self) -> anyhow::Result<()> {
        let s = self.s;
        let mut b = String::new();
        let mut n = 0;
        let orders: Vec<usize> = (1..)
            .take_while(|k| s.metric(&metric::ORDER_ACCEL.order(*k)).is_some())
            .collect();
        let k_max = orders.len();
        let nat: Vec<f64> = s
            .model
            .natural_frequencies_hz
            .iter()
            .flatten()
            .copied()
            .collect();
        b.push_str("<p>Amplitude of each camshaft order of valve acceleration (a running Fourier transform over cam angle, \
                    accumulated during the integration). Bars: median over the ok variants, whisker to their P99.865; markers: \
                    the traced trains. Dashed lines: natural frequencies of the seated train as orders, f / (camshaft rpm / 60); a \
                    mode near an excited order resonates.</p>\n");
        let mut speeds = self.trace_speeds();
        if speeds.is_empty() {
            speeds = s.speeds.iter().map(|x| x.camshaft_rpm).collect();
        }
        if k_max == 0 {
            b.push_str("<p>The study records no order amplitudes (<code>orders = 0</code>).</p>\n");
        }
        for rpm in speeds.iter().copied().filter(|_| k_max > 0) {
            let Some(sp) = self.speed(rpm) else { continue };
            let q = |k: usize, p: f64| -> f64 {
                sp.metrics
                    .get(&metric::ORDER_ACCEL.order(k))
                    .and_then(|m: &MetricStats| m.q(p))
                    .unwrap_or(f64::NAN)
            };
            let median: Vec<f64> = orders.iter().map(|k| q(*k, 0.5)).collect();
            let tail: Vec<f64> = orders.iter().map(|k| q(*k, 0.99865)).collect();
            let trains: Vec<OrderSeries> = self
                .history(rpm)
                .map(|h| {
                    let st = styles(h);
                    h.trains
                        .iter()
                        .zip(st)
                        .map(|(t, style)| OrderSeries {
                            label: style.label,
                            amplitudes: orders
                                .iter()
                                .map(|k| {
                                    t.metrics
                                        .get(&metric::ORDER_ACCEL.order(*k))
                                        .copied()
                                        .flatten()
                                        .unwrap_or(f64::NAN)
                                })
                                .collect(),
                            colour: style.colour,
                        })
                        .collect()
                })
                .unwrap_or_default();
            let cam_hz = rpm / 60.0;
            let nat_orders: Vec<f64> = nat.iter().map(|f| f / cam_hz).collect();
            // Show the computed orders, stretched to the first natural frequency when it
            // lies within four times the highest computed order.
            let first = nat_orders.first().copied().unwrap_or(f64::INFINITY);
            let x_max = if first <= 4.0 * k_max as f64 {
                (first * 1.08).max(k_max as f64 + 0.7)
            } else {
                k_max as f64 + 0.7
            };
            let marks: Vec<Mark> = nat_orders
                .iter()
                .enumerate()
                .map(|(i, o)| Mark {
                    at: *o,
                    label: format!(
                        "f{} {} Hz = order {}",
                        i + 1,
                        num_sig(Some(nat[i]), 4),
                        num_sig(Some(*o), 3)
                    ),
                    colour: colour::LIMIT,
                    dashed: true,
                })
                .collect();
            let svg = charts::order_spectrum(
                &format!(
                    "Order spectrum of valve acceleration — {} rpm camshaft",
                    rpm_label(rpm)
                ),
                &median,
                &tail,
                &trains,
                &marks,
                x_max,
                (900, 340),
            )?;
            let beyond: Vec<String> = nat_orders
                .iter()
                .enumerate()
                .filter(|(_, o)| **o > x_max)
                .map(|(i, o)| format!("f{} = order {}", i + 1, num_sig(Some(*o), 3)))
                .collect();
            let cap = format!(
                "{} rpm camshaft = {} Hz per order; orders 1–{} computed{}",
                rpm_label(rpm),
                num(Some(cam_hz)),
                k_max,
                if beyond.is_empty() {
                    String::new()
                } else {
                    format!(
                        "; beyond the axis (no computed order reaches them): {}",
                        beyond.join(", ")
                    )
                }
            );
            b.push_str(&figure(
                &format!("spectrum-{}", slug(&rpm_label(rpm))),
                &svg,
                &format!("order spectrum at {} rpm", rpm_label(rpm)),
                &esc(&cap),
            ));
            n += 1;
        }
        // Natural frequencies as orders at every speed.
        b.push_str("<h3>Natural frequencies of the seated train</h3><table class=\"dense\"><thead><tr><th>Mode</th><th>f (Hz)</th>");
        for sp in &s.speeds {
            let _ = write!(b, "<th>order at {} rpm</th>", rpm_label(sp.camshaft_rpm));
        }
        b.push_str("</tr></thead><tbody>\n");
        for (i, fr) in nat.iter().enumerate() {
            let _ = write!(b, "<tr><td>{}</td>{}", i + 1, td(Some(*fr)));
            for sp in &s.speeds {
                let _ = write!(
                    b,
                    "<td class=\"n\">{}</td>",
                    num_sig(Some(fr / (sp.camshaft_rpm / 60.0)), 4)
                );
            }
            b.push_str("</tr>\n");
        }
        b.push_str("</tbody></table>\n");
        self.section("spectrum", "Order spectrum of valve acceleration", n, &b);
        Ok(())
    }

    fn method(&mut self) {
        let s = self.s;
        let i = &s.integration;
        let mut b = String::new();
        let _ = write!(
            b,
            "<ul>\n<li>Integration: {} in {}; {} revolutions per variant and speed, the first {} discarded so start-up transients \
             never count; highest natural frequency {} Hz. Every variant starts at its static equilibrium.</li>\n\
             <li>Contact loss counts only while the cam is on its event (lift above {} mm).</li>\n\
             <li>Only variants with status <code>ok</code> enter the statistics; diverged variants and variants without a static \
             equilibrium are counted and reported, never averaged in.</li>\n\
             <li>Quantile intervals are distribution-free (order statistics); event probabilities carry exact Clopper–Pearson \
             intervals; capability indices assume normality.</li>\n\
             <li>Criteria are judged with one-sided bounds at their stated confidence: PASS only when the bound is on the safe side of the limit.</li>\n\
             <li>Sensitivities: Spearman rank correlation and standardised regression coefficients on the standardised tolerances, \
             with R² of the linear model; contributions are shares of the explained variance.</li>\n\
             <li>This page is rendered from <code>summary.json</code>, <code>variants.csv</code> and <code>traces/</code> in the run \
             folder; it computes no statistic itself.</li>\n</ul>\n",
            esc(&i.method),
            esc(&i.precision),
            i.revolutions,
            i.settling_revolutions,
            num(i.highest_natural_frequency_hz),
            num(i.event_threshold_mm)
        );
        b.push_str("<h3>Static forces at the seated equilibrium</h3><table class=\"dense\"><thead><tr><th>Element</th><th>Force (N)</th></tr></thead><tbody>\n");
        for (k, v) in &s.model.equilibrium_forces_n {
            let _ = writeln!(b, "<tr><td><code>{}</code></td>{}</tr>", esc(k), td(*v));
        }
        b.push_str("</tbody></table>\n");
        self.defaults_in_force(&mut b);
        self.discretisation(&mut b);
        self.section("method", "Method and caveats", 0, &b);
    }

    /// Every default in force (`summary.json`'s `defaults_in_force`): key, value, effect.
    fn defaults_in_force(&self, b: &mut String) {
        let d = &self.s.defaults_in_force;
        b.push_str("<h3 id=\"defaults-in-force\">Defaults in force</h3>\n");
        if d.is_empty() {
            b.push_str("<p>The study gives every key: no default is in force (or this run folder predates the list).</p>\n");
            return;
        }
        let _ = writeln!(
            b,
            "<p>{} key(s) the study leaves out took these values. Some change the answer (the contact damping's fade-in \
             depth and the hold force: see <code>studies/README.md</code>, “Defaults in force”); give a key in the study to \
             override it.</p>\n<table class=\"dense\" id=\"defaults-table\"><thead><tr><th>Key</th><th>Value</th><th>Unit</th>\
             <th>What it does</th></tr></thead><tbody>",
            d.len()
        );
        for x in d {
            let v = x.value.as_str().map_or(x.value.to_string(), str::to_string);
            let _ = writeln!(
                b,
                "<tr><td><code>{}</code></td><td>{}</td><td>{}</td><td>{}</td></tr>",
                esc(&x.key),
                esc(&v),
                esc(&x.unit),
                esc(&x.effect)
            );
        }
        b.push_str("</tbody></table>\n");
    }

    /// The run's own discretisation error (`summary.json`'s `discretisation`): per speed,
    /// the criteria's metrics and the key metrics, with the trains checked.
    fn discretisation(&self, b: &mut String) {
        b.push_str("<h3 id=\"discretisation\">Discretisation error of this run</h3>\n");
        let Some(d) = &self.s.discretisation else {
            b.push_str("<p>Not measured (this run folder predates the check).</p>\n");
            return;
        };
        let _ = writeln!(b, "<p>{}.</p>", esc(&d.method));
        let mut names: Vec<String> = self
            .s
            .criteria
            .iter()
            .map(|c| c.metric_name().to_string())
            .collect();
        names.extend(self.key.iter().cloned());
        let mut seen = std::collections::BTreeSet::new();
        names.retain(|n| seen.insert(n.clone()));
        b.push_str("<table class=\"dense\" id=\"discretisation-table\"><thead><tr><th>Camshaft rpm</th><th>Metric</th>\
                    <th>Estimated error</th><th>Unit</th><th>Relative to nominal</th><th>Observed order</th><th>Trains checked</th></tr></thead><tbody>\n");
        for sp in &d.speeds {
            let rpm = sp.camshaft_rpm;
            let trains = sp.trains.len();
            for n in &names {
                let Some(m) = sp.metrics.get(n.as_str()) else {
                    continue;
                };
                let _ = writeln!(
                    b,
                    "<tr><td class=\"n\">{}</td><td><code>{}</code></td>{}<td>{}</td>{}{}<td class=\"n\">{trains}</td></tr>",
                    rpm_label(rpm),
                    esc(n),
                    td(fin(m.error)),
                    esc(&m.unit),
                    td(m.relative),
                    td(m.observed_order),
                );
            }
        }
        b.push_str("</tbody></table>\n");
        let reasons: Vec<String> = self
            .s
            .criteria
            .iter()
            .filter_map(|c| {
                c.reason
                    .as_ref()
                    .map(|r| format!("{}: {r}", c.criterion.name))
            })
            .collect();
        if !reasons.is_empty() {
            let _ = writeln!(
                b,
                "<div class=\"warn\"><b>INCONCLUSIVE by discretisation.</b> {}</div>",
                esc(&reasons.join("; "))
            );
        }
    }
}

/// Quotes a path for a POSIX shell when it needs it.
pub fn shell_quote(s: &str) -> String {
    if !s.is_empty()
        && s.chars()
            .all(|c| c.is_ascii_alphanumeric() || "/._-+:=,@".contains(c))
    {
        s.to_string()
    } else {
        format!("'{}'", s.replace('\'', "'\\''"))
    }
}
