//! The sign-off report of every shipped study: `valvetol run` writes `report.html`,
//! `summary.md`, `criteria.xml` and `traces/`; the page is self-contained, its verdicts and
//! numbers are those of `summary.json`, and every promised figure is there.
//! `valvetol report DIR` re-renders the same page; `valvetol trace` writes a history.
//!
//! Runs use 24 samples: the report's content, not the statistics, is under test.

use std::collections::HashSet;
use std::path::{Path, PathBuf};
use std::process::Command;

use valvetol::report::data::{verdict_word, RunFolder};
use valvetol::report::html::{event_metrics, key_metrics};
use valvetol::stats::Verdict;

const SAMPLES: &str = "24";

fn exe() -> &'static str {
    env!("CARGO_BIN_EXE_valvetol")
}

fn studies() -> Vec<PathBuf> {
    let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("studies");
    let mut v: Vec<PathBuf> = std::fs::read_dir(&dir)
        .expect("studies/ exists")
        .filter_map(|e| e.ok().map(|e| e.path()))
        .filter(|p| p.extension().is_some_and(|e| e == "toml"))
        .collect();
    v.sort();
    assert!(!v.is_empty(), "no study in {}", dir.display());
    v
}

fn out_dir(name: &str) -> PathBuf {
    let d = Path::new(env!("CARGO_TARGET_TMPDIR"))
        .join("report")
        .join(name);
    std::fs::remove_dir_all(&d).ok();
    d
}

fn run(study: &Path, out: &Path) {
    let o = Command::new(exe())
        .args(["run"])
        .arg(study)
        .arg("--out")
        .arg(out)
        .args([
            "--samples",
            SAMPLES,
            "--quiet",
            "--force",
            "--backend",
            "cpu",
        ])
        .output()
        .expect("valvetol runs");
    assert!(
        o.status.success(),
        "valvetol run {} failed: {}",
        study.display(),
        String::from_utf8_lossy(&o.stderr)
    );
}

/// Every number in a JSON document.
fn json_numbers(v: &serde_json::Value, out: &mut Vec<f64>) {
    match v {
        serde_json::Value::Number(n) => out.extend(n.as_f64()),
        serde_json::Value::Array(a) => a.iter().for_each(|x| json_numbers(x, out)),
        serde_json::Value::Object(o) => o.values().for_each(|x| json_numbers(x, out)),
        _ => {}
    }
}

/// The text of `<section id="{id}" …>…</section>`.
fn section<'a>(html: &'a str, id: &str) -> &'a str {
    let start = html
        .find(&format!("<section id=\"{id}\""))
        .unwrap_or_else(|| panic!("section {id} missing"));
    let end = html[start..].find("</section>").expect("section closed") + start;
    &html[start..end]
}

fn attr(tag_text: &str, name: &str) -> Option<String> {
    let pat = format!("{name}=\"");
    let i = tag_text.find(&pat)? + pat.len();
    let j = tag_text[i..].find('"')?;
    Some(tag_text[i..i + j].to_string())
}

/// (exact value, displayed text) of every `data-v` in `html`.
fn data_values(html: &str) -> Vec<(f64, String)> {
    let mut v = Vec::new();
    let mut rest = html;
    while let Some(i) = rest.find("data-v=\"") {
        rest = &rest[i + 8..];
        let j = rest.find('"').expect("attribute closed");
        let exact: f64 = rest[..j].parse().expect("data-v is a number");
        let k = rest.find('>').expect("tag closed");
        let l = rest[k..].find('<').expect("text ends") + k;
        v.push((exact, rest[k + 1..l].to_string()));
        rest = &rest[l..];
    }
    v
}

/// The displayed text read back as a number ("1.489e6", "≈ 299", "−3").
fn shown(text: &str) -> Option<f64> {
    let t = text.replace('−', "-").replace('≈', "");
    t.trim().parse().ok()
}

fn esc(s: &str) -> String {
    valvetol::report::html::esc(s)
}

fn check_report(study: &Path, dir: &Path) {
    let f = RunFolder::load(dir).expect("run folder loads");
    let s = &f.summary;
    let json: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(dir.join("summary.json")).unwrap()).unwrap();
    let html = std::fs::read_to_string(dir.join("report.html")).expect("report.html written");
    let ctx = study.display().to_string();

    // Self-contained: no script, no URL, no external resource.
    for bad in [
        "<script", "http://", "https://", "<link", "<img", "@import", "url(", "<iframe",
    ] {
        assert!(!html.contains(bad), "{ctx}: report.html contains {bad:?}");
    }
    assert!(html.starts_with("<!DOCTYPE html>"), "{ctx}");
    // Printed, the page is the decision: folded parts stay folded.
    assert!(
        html.contains("@media print")
            && html.contains("details.fold:not([open]) { display:none; }"),
        "{ctx}: print CSS"
    );

    // Header and the run's particulars.
    let header = format!("{}{}", section(&html, "header"), section(&html, "run"));
    for needle in [
        esc(&s.study_name),
        esc(&s.study_file),
        esc(&s.valvetol_version),
        esc(&s.device),
        esc(&s.command),
        format!(
            "--samples {} --seed {} --backend {}",
            s.samples, s.seed, s.backend
        ),
    ] {
        assert!(header.contains(&needle), "{ctx}: header lacks {needle:?}");
    }
    assert!(
        s.finished_at_utc
            .as_deref()
            .is_some_and(|d| header.contains(d)),
        "{ctx}: run date"
    );

    // The decision first, then the folded parts; overall verdict as colour class and word.
    let pos = |id: &str| html.find(&format!("<section id=\"{id}\"")).unwrap();
    for later in ["run", "verdicts", "tolerances", "quantiles", "method"] {
        assert!(
            pos("decision") < pos(later),
            "{ctx}: the decision precedes {later}"
        );
        assert!(
            section(&html, later).contains("<details class=\"fold\">"),
            "{ctx}: {later} is folded"
        );
    }
    check_cards(&ctx, s, section(&html, "decision"));
    for later in [
        "tolerances",
        "distributions",
        "quantiles",
        "probabilities",
        "sensitivity",
        "time-histories",
        "spectrum",
        "method",
    ] {
        assert!(
            pos("verdicts") < pos(later),
            "{ctx}: verdicts must precede {later}"
        );
    }
    let overall_at = html.find("id=\"overall\"").expect("overall verdict");
    assert!(overall_at < pos("verdicts"));
    let overall_tag = &html[html[..overall_at].rfind('<').unwrap()..];
    assert_eq!(
        attr(overall_tag, "data-verdict").as_deref(),
        Some(verdict_word(s.overall_verdict)),
        "{ctx}"
    );
    assert!(
        overall_tag[..overall_tag.find("</div>").unwrap()].contains(&format!(
            "class=\"word\">{}</span>",
            verdict_word(s.overall_verdict)
        )),
        "{ctx}: overall word"
    );
    let verdicts = section(&html, "verdicts");
    let rows: Vec<&str> = verdicts.split("<tr class=\"criterion\"").skip(1).collect();
    assert_eq!(rows.len(), s.criteria.len(), "{ctx}: one row per criterion");
    for (row, c) in rows.iter().zip(&s.criteria) {
        assert_eq!(
            attr(row, "data-verdict").as_deref(),
            Some(verdict_word(c.verdict)),
            "{ctx}: {}",
            c.criterion.name
        );
        assert!(
            row.contains(&esc(&c.criterion.name)),
            "{ctx}: {}",
            c.criterion.name
        );
        assert!(
            row.contains(&format!(">{}</span>", verdict_word(c.verdict))),
            "{ctx}: verdict word of {}",
            c.criterion.name
        );
        let d = c.deciding().expect("judged at some speed");
        let vals = data_values(row);
        if let Some(e) = d.estimate() {
            assert!(
                vals.iter().any(|(v, _)| *v == e),
                "{ctx}: estimate {e} of {}",
                c.criterion.name
            );
        }
        for b in [d.bound_low(), d.bound_high()].into_iter().flatten() {
            assert!(
                vals.iter().any(|(v, _)| *v == b),
                "{ctx}: bound {b} of {}",
                c.criterion.name
            );
        }
        assert!(
            vals.iter().any(|(v, _)| *v == c.criterion.limit),
            "{ctx}: limit of {}",
            c.criterion.name
        );
        if c.verdict == Verdict::Inconclusive {
            if let Some(n) = c.samples_needed {
                assert!(
                    vals.iter().any(|(v, _)| *v == n as f64),
                    "{ctx}: samples needed of {}",
                    c.criterion.name
                );
            }
        }
    }

    // Every number restated from summary.json is one of its numbers, shown to 4 digits.
    let mut known = Vec::new();
    json_numbers(&json, &mut known);
    let known: HashSet<u64> = known.iter().map(|x| x.to_bits()).collect();
    for id in [
        "header",
        "decision",
        "run",
        "verdicts",
        "tolerances",
        "distributions",
        "quantiles",
        "probabilities",
        "sensitivity",
        "spectrum",
    ] {
        let vals = data_values(section(&html, id));
        for (exact, text) in vals {
            // The spectrum's natural-frequency table and the header repeat summary.json too.
            assert!(
                known.contains(&exact.to_bits()),
                "{ctx}: {id}: {exact} is not in summary.json"
            );
            let Some(v) = shown(&text) else { continue };
            // 4 significant digits: relative error ≤ 5e-4 (plus rounding of tiny values).
            assert!(
                (v - exact).abs() <= 5.1e-4 * exact.abs() + 1e-12,
                "{ctx}: {id}: {exact} shown as {text:?}"
            );
        }
    }
    // Tolerances: every parameter with its sampled mean and sd.
    let tol = section(&html, "tolerances");
    for t in &s.tolerances {
        assert!(
            tol.contains(&esc(&t.parameter)),
            "{ctx}: tolerance {}",
            t.parameter
        );
        let vals: Vec<f64> = data_values(tol).into_iter().map(|x| x.0).collect();
        for x in [t.nominal, t.sampled_mean, t.sampled_sd]
            .into_iter()
            .flatten()
        {
            assert!(vals.contains(&x), "{ctx}: {} value {x}", t.parameter);
        }
    }
    // Quantile tables: every metric at every speed.
    let q = section(&html, "quantiles");
    for m in &s.metrics {
        let n = q.matches(&format!("data-metric=\"{}\"", m.name)).count();
        assert_eq!(
            n,
            s.speeds.len(),
            "{ctx}: metric {} in the quantile tables",
            m.name
        );
    }

    // One chart per promised figure.
    let count = |id: &str| {
        let sec = section(&html, id);
        let n = sec.matches("<svg").count();
        let declared: usize = attr(sec, "data-charts").unwrap().parse().unwrap();
        assert_eq!(
            n, declared,
            "{ctx}: {id} declares {declared} charts, holds {n}"
        );
        (sec, n)
    };
    let key = key_metrics(s);
    for c in &s.criteria {
        if !c.is_probability() {
            assert!(
                key.iter().any(|k| k == c.metric_name()),
                "{ctx}: judged metric charted"
            );
        }
    }
    if s.speeds.len() >= 2 {
        let (_, n) = count("against-speed");
        assert_eq!(
            n,
            key.len(),
            "{ctx}: one against-speed chart per key metric"
        );
        let (jump, n) = count("jump-speed");
        assert_eq!(n, 1, "{ctx}: the jump speed distribution is drawn");
        let j = s.jump_speed.as_ref().expect("summary.json has jump_speed");
        assert!(
            jump.contains(&format!("Of {} variants", j.n_usable)),
            "{ctx}: the jump speed counts are those of summary.json"
        );
    }
    let (dist, n) = count("distributions");
    // A key metric no ok variant has a value of at a speed (n = 0) has no empty chart.
    let with_values = |k: &str, sp: &valvetol::report::data::SpeedStats| {
        sp.metrics.get(k).is_some_and(|m| m.n() > 0)
    };
    assert_eq!(
        n,
        key.iter()
            .map(|k| s.speeds.iter().filter(|sp| with_values(k, sp)).count())
            .sum::<usize>(),
        "{ctx}: one histogram per key metric and speed with values"
    );
    for k in &key {
        for sp in s.speeds.iter().filter(|sp| with_values(k, sp)) {
            let id = format!(
                "id=\"hist-{}-{}\"",
                k.replace(|c: char| !c.is_ascii_alphanumeric(), "-"),
                valvetol::report::traces::rpm_label(sp.camshaft_rpm).replace('.', "-")
            );
            assert!(dist.contains(&id), "{ctx}: {id}");
        }
    }
    let (prob, n) = count("probabilities");
    let events = event_metrics(s);
    // A train whose contacts must stay closed has their loss events; a desmodromic train
    // without a seat (its drive contacts open by design) may have none.
    let must_stay_closed = s.metrics.iter().any(|m| m.name.ends_with("_loss"));
    assert!(
        !events.is_empty() || !must_stay_closed,
        "{ctx}: a train with contacts that must stay closed has events"
    );
    assert_eq!(n, events.len(), "{ctx}: one probability chart per event");
    for e in &events {
        assert!(
            prob.contains(&format!("id=\"prob-{e}\"").replace('_', "-")),
            "{ctx}: chart of {e}"
        );
    }
    let (_, n) = count("sensitivity");
    if !s.tolerances.is_empty() {
        assert!(n >= 1 && n <= key.len(), "{ctx}: tornado charts {n}");
    }
    let h = f.histories.as_ref().expect("the run recorded histories");
    // The summary names the cam contact the histories recorded, and every column's
    // registry row, whose name template the column's name is an instance of.
    assert_eq!(
        s.model.cam_contact.as_deref(),
        Some(h.cam_contact.as_str()),
        "{ctx}"
    );
    assert_eq!(
        s.cam_contact().as_deref(),
        Some(h.cam_contact.as_str()),
        "{ctx}"
    );
    for m in &s.metrics {
        let row = m
            .spec()
            .unwrap_or_else(|| panic!("{ctx}: `{}` has no row", m.name));
        assert_eq!(m.row.as_deref(), Some(row.name), "{ctx}: `{}`", m.name);
        assert!(
            row.names(&m.name),
            "{ctx}: `{}` is not a name of {}",
            m.name,
            row.name
        );
    }
    let trace_speeds: HashSet<u64> = h.speeds.iter().map(|t| t.camshaft_rpm.to_bits()).collect();
    assert!(!trace_speeds.is_empty(), "{ctx}: histories recorded");
    for sp in &h.speeds {
        assert!(
            sp.trains.first().is_some_and(|t| t.variant.is_none()),
            "{ctx}: nominal first"
        );
        // Every criterion that applies at this speed and has a deciding variant names it.
        for t in sp.trains.iter().skip(1) {
            assert!(
                !t.roles.is_empty(),
                "{ctx}: variant {:?} drawn without a reason",
                t.variant
            );
        }
        assert!(sp.samples > 100, "{ctx}: samples {}", sp.samples);
    }
    let (hist, n) = count("time-histories");
    // A desmodromic train has no valve spring, so no spring margin.
    let has_spring = h.channels.iter().any(|c| c.id.contains("spring"));
    let per_speed = 5 + usize::from(!h.cam_contact.is_empty()) + usize::from(has_spring);
    assert_eq!(
        n,
        per_speed * trace_speeds.len(),
        "{ctx}: lift, deviation, velocity, acceleration, cam force, spring margin, contact forces"
    );
    for id in [
        "valve_lift",
        "lift_deviation",
        "valve_velocity",
        "valve_acceleration",
        "cam_contact_force",
        "spring_margin",
        "contact_forces",
    ] {
        if id == "spring_margin" && !has_spring {
            continue;
        }
        assert!(hist.contains(&format!("id=\"trace-{id}-")), "{ctx}: {id}");
    }
    let (spec, n) = count("spectrum");
    assert_eq!(
        n,
        trace_speeds.len(),
        "{ctx}: one spectrum per traced speed"
    );
    assert!(spec.contains("Natural frequencies"), "{ctx}");

    // A drawn variant carries the run's own metrics: its row of variants.csv, exactly.
    let cam = &h.cam_contact;
    let col = f.variants.column(&format!("{cam}_force_min_n")).unwrap();
    for sp in &h.speeds {
        for t in sp.trains.iter().filter(|t| t.variant.is_some()) {
            let row = f
                .variants
                .rows()
                .find(|r| Some(r.variant) == t.variant && r.camshaft_rpm == sp.camshaft_rpm)
                .unwrap();
            if row.status == "ok" {
                assert_eq!(
                    t.metrics[&format!("{cam}_force_min_n")],
                    Some(row.values[col]),
                    "{ctx}: variant {:?}",
                    t.variant
                );
            }
        }
    }

    // Every chart has an axis description with a unit in parentheses.
    for svg in html.split("<svg").skip(1) {
        let svg = &svg[..svg.find("</svg>").unwrap()];
        assert!(svg.contains("<text"), "{ctx}: chart without text");
        assert!(
            svg.split("<text")
                .skip(1)
                .any(|t| t.contains('(') && t.contains(')')),
            "{ctx}: chart without a unit on an axis"
        );
    }

    // summary.md and criteria.xml.
    let md = std::fs::read_to_string(dir.join("summary.md")).expect("summary.md");
    assert!(md.contains(verdict_word(s.overall_verdict)), "{ctx}");
    for c in &s.criteria {
        assert!(
            md.contains(&valvetol::report::markdown::text(&c.criterion.name)),
            "{ctx}: md {}",
            c.criterion.name
        );
    }
    let xml = std::fs::read_to_string(dir.join("criteria.xml")).expect("criteria.xml");
    assert!(xml.starts_with("<?xml"), "{ctx}");
    assert_eq!(xml.matches("<testcase ").count(), s.criteria.len(), "{ctx}");
    let not_pass = s
        .criteria
        .iter()
        .filter(|c| c.verdict != Verdict::Pass)
        .count();
    assert_eq!(xml.matches("<failure ").count(), not_pass, "{ctx}");
    assert_eq!(
        xml.matches("type=\"INCONCLUSIVE\"").count(),
        s.criteria
            .iter()
            .filter(|c| c.verdict == Verdict::Inconclusive)
            .count()
    );
    assert!(xml.contains(&format!("failures=\"{not_pass}\"")), "{ctx}");
}

/// The decision section: one card per criterion, in order, each with its verdict, its
/// judged chart with the limit to scale, its deciding bound (or why there is none), the
/// out-of-spec share of a quantile criterion, and a "What to change" for every criterion
/// the analysis gave a remedy.
fn check_cards(ctx: &str, s: &valvetol::report::data::SummaryFile, decision: &str) {
    let cards: Vec<&str> = decision.split("<article class=\"card ").skip(1).collect();
    assert_eq!(
        cards.len(),
        s.criteria.len(),
        "{ctx}: one card per criterion"
    );
    for (card, c) in cards.iter().zip(&s.criteria) {
        let name = &c.criterion.name;
        assert_eq!(
            attr(card, "data-verdict").as_deref(),
            Some(verdict_word(c.verdict)),
            "{ctx}: card of {name}"
        );
        assert_eq!(attr(card, "data-criterion"), Some(esc(name)), "{ctx}");
        assert!(card.contains("Deciding bound"), "{ctx}: {name}");
        assert!(card.contains("Deciding speed"), "{ctx}: {name}");
        assert!(
            card.contains("rpm camshaft ("),
            "{ctx}: {name}: speeds labelled"
        );
        if let Some(svg) = card.split("<svg").nth(1) {
            // The limit is drawn to scale on the card's chart, never "off scale".
            assert!(!svg.contains("off scale"), "{ctx}: {name}: limit off scale");
            assert!(
                svg.contains(&format!(
                    "limit {}",
                    valvetol::report::charts::tick(c.criterion.limit)
                )),
                "{ctx}: {name}: limit on the chart"
            );
        }
        let d = c.deciding().expect("judged");
        if !c.is_probability() {
            assert!(
                d.out_of_spec.is_some() && card.contains("Out of spec") && card.contains("Ppk"),
                "{ctx}: {name}: out-of-spec share and Ppk"
            );
        }
        assert_eq!(
            card.contains("What to change"),
            c.remedy.is_some(),
            "{ctx}: {name}: remedy shown where the analysis gave one"
        );
    }
}

#[test]
fn every_shipped_study_renders_a_complete_report() {
    for study in studies() {
        let name = study.file_stem().unwrap().to_string_lossy().to_string();
        let dir = out_dir(&name);
        run(&study, &dir);
        check_report(&study, &dir);

        // `valvetol report DIR` re-renders the same page (but for the render time).
        let first = std::fs::read_to_string(dir.join("report.html")).unwrap();
        let md_first = std::fs::read_to_string(dir.join("summary.md")).unwrap();
        std::fs::remove_file(dir.join("report.html")).unwrap();
        std::fs::remove_file(dir.join("criteria.xml")).unwrap();
        let o = Command::new(exe())
            .arg("report")
            .arg(&dir)
            .output()
            .unwrap();
        assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
        let again = std::fs::read_to_string(dir.join("report.html")).unwrap();
        let strip = |h: &str| {
            h.lines()
                .filter(|l| !l.contains("Report rendered"))
                .collect::<Vec<_>>()
                .join("\n")
        };
        assert_eq!(strip(&first), strip(&again), "{name}: re-render differs");
        assert_eq!(
            md_first,
            std::fs::read_to_string(dir.join("summary.md")).unwrap()
        );
        assert!(dir.join("criteria.xml").exists());
        check_report(&study, &dir);
    }
}

#[test]
fn report_of_a_folder_without_a_run_is_an_error_naming_the_file() {
    let dir = out_dir("empty");
    std::fs::create_dir_all(&dir).unwrap();
    let o = Command::new(exe())
        .arg("report")
        .arg(&dir)
        .output()
        .unwrap();
    assert_eq!(o.status.code(), Some(1));
    assert!(String::from_utf8_lossy(&o.stderr).contains("summary.json"));
}

#[test]
fn trace_writes_a_history_and_its_plots() {
    let study = &studies()[0];
    for (name, args) in [
        ("trace-variant", vec!["--variant", "3"]),
        ("trace-nominal", vec!["--nominal"]),
    ] {
        let dir = out_dir(name);
        let o = Command::new(exe())
            .arg("trace")
            .arg(study)
            .args(&args)
            .arg("--out")
            .arg(&dir)
            .output()
            .unwrap();
        assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
        let csv = std::fs::read_to_string(dir.join("trace.csv")).unwrap();
        let header = csv.lines().next().unwrap();
        for c in [
            "time_s",
            "cam_angle_deg",
            "cam_lift_mm",
            "kinematic_valve_lift_mm",
            "_position_",
            "_velocity_",
            "_acceleration_",
            "_force_n",
        ] {
            assert!(header.contains(c), "trace.csv header lacks {c}: {header}");
        }
        assert!(csv.lines().count() > 1000, "a revolution of samples");
        let meta: serde_json::Value =
            serde_json::from_str(&std::fs::read_to_string(dir.join("trace.json")).unwrap())
                .unwrap();
        assert_eq!(meta["status"], "ok");
        for svg in [
            "valve_lift",
            "lift_deviation",
            "valve_velocity",
            "valve_acceleration",
            "contact_forces",
        ] {
            let t = std::fs::read_to_string(dir.join(format!("{svg}.svg"))).unwrap();
            assert!(
                t.contains("<svg") && t.contains("cam angle (deg)"),
                "{svg}.svg"
            );
        }
    }
    // Neither --variant nor --nominal: a usage error.
    let o = Command::new(exe())
        .arg("trace")
        .arg(study)
        .args(["--out", "/tmp/x"])
        .output()
        .unwrap();
    assert!(!o.status.success());
}
