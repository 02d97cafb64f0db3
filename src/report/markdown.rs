//! `summary.md`: the verdicts and key figures in Markdown, for a pull-request comment or a
//! ticket — render, never compute.
//!
//! Contract: [`render`] reads only the loaded folder; verdicts are words (with a symbol,
//! never colour alone), numbers have four significant digits.

use std::fmt::Write as _;

use super::data::RunFolder;
use super::html::{event_metrics, key_metrics, num, num_sig};
use super::traces::rpm_label;

fn cell(s: &str) -> String {
    s.replace('|', "\\|").replace('\n', " ")
}

fn mark(v: &str) -> &'static str {
    match v {
        "PASS" => "✅ PASS",
        "FAIL" => "❌ FAIL",
        _ => "⚠️ INCONCLUSIVE",
    }
}

/// Renders `summary.md`.
pub fn render(f: &RunFolder) -> String {
    let s = &f.summary;
    let mut m = String::new();
    let _ = writeln!(
        m,
        "## valvetol sign-off: {} — {}\n",
        cell(&s.study_name),
        mark(&s.overall_verdict)
    );
    let _ = writeln!(
        m,
        "`{}` · valvetol {} · {} samples · seed {} · backend `{}` ({}) · run {}\n",
        s.study_file,
        s.valvetol_version,
        s.samples,
        s.seed,
        s.backend,
        cell(&s.device),
        s.finished_at_utc
            .clone()
            .or_else(|| f.summary_mtime_utc.clone())
            .unwrap_or_else(|| "date unknown".into())
    );
    if let Some(o) = s
        .jump_speed
        .as_ref()
        .and_then(|j| j.get("overspeed"))
        .filter(|o| !o.is_null())
    {
        let _ = writeln!(
            m,
            "P(jump speed ≤ overspeed {} rpm engine) = {} [{}, {}] ({} of {} variants, {} undetermined)\n",
            o["engine_rpm"],
            o["estimate"].as_f64().map_or("–".into(), |v| format!("{v:.4}")),
            o["ci_low"].as_f64().map_or("–".into(), |v| format!("{v:.4}")),
            o["ci_high"].as_f64().map_or("–".into(), |v| format!("{v:.4}")),
            o["events"],
            o["n"],
            o["undetermined"],
        );
    }
    for w in &s.warnings {
        let _ = writeln!(m, "> **Run warning:** {}\n", cell(w));
    }
    if let Some(note) = s.sampling_note() {
        let _ = writeln!(m, "Samples: {}.\n", cell(&note));
    }
    if s.criteria.is_empty() {
        m.push_str("The study defines no criteria: nothing was judged.\n\n");
    } else {
        m.push_str("| # | Criterion | Judged | Speed (rpm) | Estimate | Lower / upper bound | Limit | Verdict | Samples to decide |\n");
        m.push_str("|---|---|---|---:|---:|---:|---:|---|---:|\n");
        for (i, c) in s.criteria.iter().enumerate() {
            let d = c.deciding();
            let judged = if c.target.kind == "probability" {
                format!("P(`{}`)", c.target.metric_name())
            } else {
                format!(
                    "{} of `{}`",
                    super::html::plevel(c.target.quantile.unwrap_or(f64::NAN)),
                    c.target.metric_name()
                )
            };
            let needed = match (c.verdict.as_str(), c.samples_needed) {
                ("INCONCLUSIVE", Some(n)) => format!("≈ {n}"),
                ("INCONCLUSIVE", None) => "undecidable".into(),
                _ => "—".into(),
            };
            let _ = writeln!(
                m,
                "| {} | {} | {} | {} | {} | {} / {} ({} %, one-sided) | {} {} | {} | {} |",
                i + 1,
                cell(&c.name),
                judged,
                c.worst_camshaft_rpm
                    .filter(|x| x.is_finite())
                    .map_or("—".into(), rpm_label),
                num(d.and_then(|x| x.estimate)),
                num(d.and_then(|x| x.bound_low)),
                num(d.and_then(|x| x.bound_high)),
                super::charts::tick(c.confidence * 100.0),
                if c.below { "<" } else { ">" },
                super::charts::tick(c.limit),
                mark(&c.verdict),
                needed
            );
        }
        m.push('\n');
    }
    m.push_str("### Key figures\n\n| Metric | Unit | Speed (rpm) | n | P1 | P50 | P99.865 | Max |\n|---|---|---:|---:|---:|---:|---:|---:|\n");
    for k in key_metrics(s) {
        let unit = s.metric(&k).map(|d| d.unit.clone()).unwrap_or_default();
        for sp in &s.speeds {
            let Some(st) = sp.metrics.get(&k) else {
                continue;
            };
            let q = |p: f64| st.quantile(p).and_then(|q| q.value);
            let _ = writeln!(
                m,
                "| `{k}` | {} | {} | {} | {} | {} | {} | {} |",
                cell(&unit),
                rpm_label(sp.camshaft_rpm),
                st.n.unwrap_or(0),
                num(q(0.01)),
                num(q(0.5)),
                num(q(0.99865)),
                num(st.max)
            );
        }
    }
    m.push_str("\n| Event | Speed (rpm) | Events / n | Probability | 95 % interval |\n|---|---:|---:|---:|---|\n");
    for e in event_metrics(s) {
        for sp in &s.speeds {
            let Some(p) = sp.metrics.get(&e).and_then(|x| x.probability.as_ref()) else {
                continue;
            };
            let _ = writeln!(
                m,
                "| `{e}` | {} | {} / {} | {} | [{}, {}] |",
                rpm_label(sp.camshaft_rpm),
                p.events,
                p.n,
                num(p.estimate),
                num(p.ci_low),
                num(p.ci_high)
            );
        }
    }
    let mut sobol_header = false;
    for k in key_metrics(s) {
        for sp in &s.speeds {
            let Some(x) = sp.sobol.get(&k) else {
                continue;
            };
            if !sobol_header {
                m.push_str("\n| Sobol indices of | Speed (rpm) | Tolerance | First order | Total |\n|---|---:|---|---:|---:|\n");
                sobol_header = true;
            }
            for (p, i) in x.rows_by_total() {
                let _ = writeln!(
                    m,
                    "| `{k}` | {} | `{p}` | {} [{}, {}] | {} [{}, {}] |",
                    rpm_label(sp.camshaft_rpm),
                    num(i.first_order),
                    num(i.first_order_interval.0),
                    num(i.first_order_interval.1),
                    num(i.total),
                    num(i.total_interval.0),
                    num(i.total_interval.1)
                );
            }
        }
    }
    let excluded: usize = s.speeds.iter().map(|x| x.n_diverged + x.n_failed).sum();
    if excluded > 0 {
        let _ = writeln!(m, "\n> ⚠️ {excluded} variant-speeds diverged or could not be set up; they are excluded from the statistics.");
    }
    let _ = writeln!(
        m,
        "\nWith zero events in N samples the 95 % upper bound on a probability is about 3/N (here ≈ {}). Full report: `report.html`.\n\nReproduce:\n\n```\n{}\n```",
        num_sig(Some(3.0 / s.samples.max(1) as f64), 3),
        s.command
    );
    m
}
