//! `criteria.xml`: the verdicts in JUnit XML, so a CI system shows them natively.
//!
//! Contract: one `<testsuite>` per run, one `<testcase>` per criterion. PASS is a passed
//! test case; FAIL is a `<failure type="FAIL">`; INCONCLUSIVE is also a `<failure>`, of
//! type `INCONCLUSIVE` — not `<skipped>`: a sign-off gate must not turn green while a
//! criterion is undecided, and CI systems treat skipped tests as harmless. The failure
//! message says how many samples would likely decide it.

use std::fmt::Write as _;

use super::data::{verdict_word, RunFolder};
use super::html::num;
use super::traces::rpm_label;
use crate::stats::Verdict;

/// Escapes text for XML content and attributes.
pub fn xml_esc(s: &str) -> String {
    let mut o = String::with_capacity(s.len());
    for c in s.chars() {
        match c {
            '&' => o.push_str("&amp;"),
            '<' => o.push_str("&lt;"),
            '>' => o.push_str("&gt;"),
            '"' => o.push_str("&quot;"),
            '\'' => o.push_str("&apos;"),
            c if (c as u32) < 0x20 && !matches!(c, '\n' | '\t' | '\r') => {}
            c => o.push(c),
        }
    }
    o
}

/// Renders `criteria.xml`.
pub fn render(f: &RunFolder) -> String {
    let s = &f.summary;
    let fails = s
        .criteria
        .iter()
        .filter(|c| c.verdict != Verdict::Pass)
        .count();
    let suite = xml_esc(&s.study_name);
    let class = format!(
        "valvetol.{}",
        s.study_name
            .chars()
            .map(|c| if c.is_ascii_alphanumeric() {
                c.to_ascii_lowercase()
            } else {
                '_'
            })
            .collect::<String>()
    );
    let time = s.run_time_s.unwrap_or(0.0);
    let mut x = String::new();
    x.push_str("<?xml version=\"1.0\" encoding=\"UTF-8\"?>\n");
    let _ = writeln!(
        x,
        "<testsuites name=\"valvetol\" tests=\"{}\" failures=\"{fails}\" errors=\"0\" time=\"{time:.3}\">",
        s.criteria.len()
    );
    let _ = writeln!(
        x,
        "  <testsuite name=\"{suite}\" tests=\"{}\" failures=\"{fails}\" errors=\"0\" skipped=\"0\" time=\"{time:.3}\" timestamp=\"{}\">",
        s.criteria.len(),
        xml_esc(s.finished_at_utc.as_deref().unwrap_or(""))
    );
    x.push_str("    <properties>\n");
    for (k, v) in [
        ("study_file", s.study_file.clone()),
        ("valvetol_version", s.valvetol_version.clone()),
        ("samples", s.samples.to_string()),
        ("seed", s.seed.to_string()),
        ("backend", s.backend.clone()),
        ("device", s.device.clone()),
        (
            "overall_verdict",
            verdict_word(s.overall_verdict).to_string(),
        ),
        ("command", s.command.clone()),
    ] {
        let _ = writeln!(
            x,
            "      <property name=\"{k}\" value=\"{}\"/>",
            xml_esc(&v)
        );
    }
    x.push_str("    </properties>\n");
    for c in &s.criteria {
        let per_speed: Vec<String> = c
            .speeds
            .iter()
            .map(|p| {
                format!(
                    "{} rpm: {} estimate {} bounds [{}, {}] limit {} {}",
                    rpm_label(p.camshaft_rpm),
                    verdict_word(p.verdict()),
                    num(p.estimate()),
                    num(p.bound_low()),
                    num(p.bound_high()),
                    if c.criterion.below { "<" } else { ">" },
                    super::charts::tick(c.criterion.limit)
                )
            })
            .collect();
        let d = c.deciding();
        let bound = if c.criterion.below {
            d.and_then(|p| p.bound_high())
        } else {
            d.and_then(|p| p.bound_low())
        };
        let summary = format!(
            "{}: estimate {}, {} % {} bound {}, limit {} {}{}",
            verdict_word(c.verdict),
            num(d.and_then(|p| p.estimate())),
            super::charts::tick(c.criterion.confidence * 100.0),
            if c.criterion.below { "upper" } else { "lower" },
            num(bound),
            if c.criterion.below { "<" } else { ">" },
            super::charts::tick(c.criterion.limit),
            match (verdict_word(c.verdict), c.samples_needed) {
                ("INCONCLUSIVE", Some(n)) => format!(
                    "; about {n} samples would decide it (run had {})",
                    s.samples
                ),
                ("INCONCLUSIVE", None) => "; more samples alone cannot decide it".into(),
                _ => String::new(),
            }
        );
        let _ = write!(
            x,
            "    <testcase classname=\"{}\" name=\"{}\" time=\"0\"",
            xml_esc(&class),
            xml_esc(&c.criterion.name)
        );
        if c.verdict == Verdict::Pass {
            let _ = writeln!(
                x,
                ">\n      <system-out>{}</system-out>\n    </testcase>",
                xml_esc(&format!("{summary}\n{}", per_speed.join("\n")))
            );
        } else {
            let _ = writeln!(
                x,
                ">\n      <failure type=\"{}\" message=\"{}\">{}</failure>\n    </testcase>",
                xml_esc(verdict_word(c.verdict)),
                xml_esc(&summary),
                xml_esc(&per_speed.join("\n"))
            );
        }
    }
    x.push_str("  </testsuite>\n</testsuites>\n");
    x
}
