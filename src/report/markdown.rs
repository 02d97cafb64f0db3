//! `summary.md`: the verdicts and key figures in Markdown, for a pull-request comment or a
//! ticket — render, never compute.
//!
//! Contract: [`render`] reads only the loaded folder; verdicts are words (with a symbol,
//! never colour alone), numbers have four significant digits, every speed says whether it
//! is camshaft or engine rpm. Every text that comes from the study (its name, criterion
//! names, paths, the command) is escaped ([`text`], [`code`]): nothing in a study file can
//! inject Markdown or HTML into the rendered comment.

use std::fmt::Write as _;

use super::data::{fin, verdict_word, CriterionInfo, RunFolder};
use super::html::{
    deciding_bound, event_metrics, judged_quantity, key_metrics, num, num_sig, remedy_lines,
};
use super::traces::rpm_label;
use crate::stats::Verdict;

/// Escapes text for Markdown (and the HTML a Markdown renderer lets through): every
/// inline punctuation character Markdown gives a meaning is backslash-escaped, `<`, `>`
/// and `&` become entities, line breaks become spaces.
pub fn text(s: &str) -> String {
    let mut o = String::with_capacity(s.len());
    let chars: Vec<char> = s.chars().collect();
    for (i, &c) in chars.iter().enumerate() {
        // An underscore inside a word (`max_samples`) is never emphasis (CommonMark
        // §6.2): left as written, so identifiers stay readable and searchable.
        let inside_word = |j: Option<usize>| {
            j.and_then(|j| chars.get(j))
                .is_some_and(|x| x.is_alphanumeric())
        };
        if c == '_' && inside_word(i.checked_sub(1)) && inside_word(Some(i + 1)) {
            o.push(c);
            continue;
        }
        match c {
            '<' => o.push_str("&lt;"),
            '>' => o.push_str("&gt;"),
            '&' => o.push_str("&amp;"),
            '\n' | '\r' => o.push(' '),
            // Mid-line only (line breaks are gone), so the line-start markers (`#`, `-`,
            // `1.`) need no escape.
            '\\' | '`' | '*' | '_' | '[' | ']' | '|' | '~' => {
                o.push('\\');
                o.push(c);
            }
            _ => o.push(c),
        }
    }
    o
}

/// An inline code span holding `s` verbatim: fenced with one backtick more than the
/// longest run inside it (CommonMark §6.1), `|` escaped for tables.
pub fn code(s: &str) -> String {
    let mut longest = 0;
    let mut run = 0;
    for c in s.chars() {
        if c == '`' {
            run += 1;
            longest = longest.max(run);
        } else {
            run = 0;
        }
    }
    let fence = "`".repeat(longest + 1);
    let body = s.replace('\n', " ").replace('|', "\\|");
    let pad = if body.starts_with('`') || body.ends_with('`') {
        " "
    } else {
        ""
    };
    format!("{fence}{pad}{body}{pad}{fence}")
}

fn mark(v: Verdict) -> &'static str {
    match v {
        Verdict::Pass => "✅ PASS",
        Verdict::Fail => "❌ FAIL",
        Verdict::Inconclusive => "⚠️ INCONCLUSIVE",
    }
}

fn speed(cam: f64) -> String {
    if cam.is_finite() {
        format!("{} cam / {} engine", rpm_label(cam), rpm_label(2.0 * cam))
    } else {
        "—".into()
    }
}

fn criterion_block(m: &mut String, i: usize, c: &CriterionInfo, samples: u64) {
    let d = c.deciding();
    let _ = writeln!(
        m,
        "#### {}. {} — {}\n",
        i + 1,
        text(&c.criterion.name),
        mark(c.verdict)
    );
    let (bound, side) = deciding_bound(c);
    let _ = writeln!(
        m,
        "{} {} {} at {} % confidence · deciding speed {} rpm · estimate {} · deciding {} bound {}{}",
        text(&judged_quantity(c)),
        if c.criterion.below { "below" } else { "above" },
        super::charts::tick(c.criterion.limit),
        super::charts::tick(c.criterion.confidence * 100.0),
        speed(c.worst_camshaft_rpm),
        num(d.and_then(|x| x.estimate())),
        side,
        match bound {
            Some(b) => num(Some(b)),
            None => "— (the sample is too small for it to exist)".into(),
        },
        match (c.verdict, c.samples_needed) {
            (Verdict::Inconclusive, Some(n)) => format!(" · ≈ {n} samples would decide it (run has {samples})"),
            _ => String::new(),
        }
    );
    if let Some(x) = d {
        if let Some(o) = &x.out_of_spec {
            let _ = writeln!(
                m,
                "\nOut of spec: {} of {} variants = {} [{}, {}] ({} % two-sided); Ppk {} (normal assumption)",
                o.events,
                o.n,
                num(fin(o.estimate)),
                num(fin(o.ci_low)),
                num(fin(o.ci_high)),
                super::charts::tick(o.confidence * 100.0),
                num(x.ppk)
            );
        }
    }
    if !c.contributors.is_empty() {
        let list: Vec<String> = c
            .contributors
            .iter()
            .take(3)
            .map(|t| {
                format!(
                    "{} (SRC {}, Spearman {})",
                    code(&t.parameter),
                    num_sig(t.src, 2),
                    num_sig(t.spearman, 2)
                )
            })
            .collect();
        let _ = writeln!(m, "\nDriven by: {}", list.join(", "));
    }
    if let Some(r) = &c.remedy {
        m.push_str("\n**What to change**\n\n");
        for l in remedy_lines(r) {
            let _ = writeln!(m, "- {}", text(&l.text));
            if !l.set.is_empty() {
                let args: Vec<String> = l.set.iter().map(|a| format!("--set {a}")).collect();
                let _ = writeln!(m, "  {}", code(&args.join(" ")));
            }
        }
        let _ = writeln!(m, "\n_{}_", text(&r.note));
    }
    m.push('\n');
}

/// Renders `summary.md`.
pub fn render(f: &RunFolder) -> String {
    let s = &f.summary;
    let mut m = String::new();
    let _ = writeln!(
        m,
        "## valvetol sign-off: {} — {}\n",
        text(&s.study_name),
        mark(s.overall_verdict)
    );
    let _ = writeln!(
        m,
        "{} · valvetol {} · {} samples · seed {} · backend {} ({}) · run {}\n",
        code(&s.study_file),
        text(&s.valvetol_version),
        s.samples,
        s.seed,
        code(&s.backend),
        text(&s.device),
        text(
            &s.finished_at_utc
                .clone()
                .or_else(|| f.summary_mtime_utc.clone())
                .unwrap_or_else(|| "date unknown".into())
        )
    );
    for w in &s.warnings {
        let _ = writeln!(m, "> **Run warning:** {}\n", text(w));
    }
    if let Some(note) = s.sampling_note() {
        let _ = writeln!(m, "Samples: {}.\n", text(&note));
    }
    if s.criteria.is_empty() {
        m.push_str("The study defines no criteria: nothing was judged.\n\n");
    } else {
        let counts: Vec<String> = [Verdict::Pass, Verdict::Fail, Verdict::Inconclusive]
            .iter()
            .map(|v| {
                format!(
                    "{} {}",
                    s.criteria.iter().filter(|c| c.verdict == *v).count(),
                    verdict_word(*v)
                )
            })
            .collect();
        let _ = writeln!(m, "{} criteria: {}\n", s.criteria.len(), counts.join(", "));
        for (i, c) in s.criteria.iter().enumerate() {
            criterion_block(&mut m, i, c, s.samples);
        }
    }
    if let Some(o) = s.jump_speed.as_ref().and_then(|j| j.overspeed.as_ref()) {
        let _ = writeln!(
            m,
            "P(jump speed ≤ overspeed {} rpm engine / {} rpm cam) = {} [{}, {}] ({} of {} variants, {} undetermined)\n",
            rpm_label(o.engine_rpm),
            rpm_label(o.engine_rpm / 2.0),
            num(fin(o.estimate)),
            num(fin(o.ci_low)),
            num(fin(o.ci_high)),
            o.events,
            o.n,
            o.undetermined,
        );
    }
    m.push_str("<details><summary>Key figures</summary>\n\n| Metric | Unit | Camshaft rpm | Engine rpm | n | P1 | P50 | P99.865 | Max |\n|---|---|---:|---:|---:|---:|---:|---:|---:|\n");
    for k in key_metrics(s) {
        let unit = s.metric(&k).map(|d| d.unit.clone()).unwrap_or_default();
        for sp in &s.speeds {
            let Some(st) = sp.metrics.get(&k) else {
                continue;
            };
            let _ = writeln!(
                m,
                "| {} | {} | {} | {} | {} | {} | {} | {} | {} |",
                code(&k),
                text(&unit),
                rpm_label(sp.camshaft_rpm),
                rpm_label(sp.engine_rpm),
                st.n(),
                num(st.q(0.01)),
                num(st.q(0.5)),
                num(st.q(0.99865)),
                num(st.max())
            );
        }
    }
    let events = event_metrics(s);
    if !events.is_empty() {
        m.push_str("\n| Event | Camshaft rpm | Engine rpm | Events / n | Probability | 95 % interval |\n|---|---:|---:|---:|---:|---|\n");
    }
    for e in events {
        for sp in &s.speeds {
            let Some(p) = sp.metrics.get(&e).and_then(|x| x.probability.as_ref()) else {
                continue;
            };
            let _ = writeln!(
                m,
                "| {} | {} | {} | {} / {} | {} | [{}, {}] |",
                code(&e),
                rpm_label(sp.camshaft_rpm),
                rpm_label(sp.engine_rpm),
                p.events,
                p.n,
                num(fin(p.estimate)),
                num(fin(p.ci_low)),
                num(fin(p.ci_high))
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
                m.push_str("\n| Sobol indices of | Camshaft rpm | Tolerance | First order | Total |\n|---|---:|---|---:|---:|\n");
                sobol_header = true;
            }
            for (p, i) in x.rows_by_total() {
                let _ = writeln!(
                    m,
                    "| {} | {} | {} | {} [{}, {}] | {} [{}, {}] |",
                    code(&k),
                    rpm_label(sp.camshaft_rpm),
                    code(p),
                    num(fin(i.first_order)),
                    num(fin(i.first_order_interval.0)),
                    num(fin(i.first_order_interval.1)),
                    num(fin(i.total)),
                    num(fin(i.total_interval.0)),
                    num(fin(i.total_interval.1))
                );
            }
        }
    }
    m.push_str("\n</details>\n");
    let excluded: usize = s.speeds.iter().map(|x| x.n_diverged + x.n_failed).sum();
    if excluded > 0 {
        let _ = writeln!(m, "\n> ⚠️ {excluded} variant-speeds diverged or could not be set up; they are excluded from the statistics.");
    }
    let fence = "`".repeat(
        3.max(
            s.command
                .split(|c| c != '`')
                .map(str::len)
                .max()
                .unwrap_or(0)
                + 1,
        ),
    );
    let _ = writeln!(
        m,
        "\nWith zero events in N samples the 95 % upper bound on a probability is about 3/N (here ≈ {}). Full report: `report.html`.\n\nReproduce:\n\n{fence}\n{}\n{fence}",
        num_sig(Some(3.0 / s.samples.max(1) as f64), 3),
        s.command.replace('\n', " ")
    );
    m
}
