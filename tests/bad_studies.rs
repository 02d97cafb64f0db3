//! Bad studies: a corpus of files under `tests/bad_studies/`, each rejected with an error
//! that names the file, the key (and the line where the key is written) and what was
//! expected; nothing panics.
//!
//! Each `NN_name.toml` starts with comment lines:
//!
//! ```toml
//! # what is wrong, in words
//! # expect: [valve] mass_g | mass > 0 | -60
//! ```
//!
//! `expect:` lists, separated by ` | `, texts the error must contain; an optional
//! `# line: N` says the error must give line N (for errors that name no key, such as TOML
//! syntax errors, or a key written twice: reported at its repeat). A lift table a study
//! names (`table_file = "NN_name.csv"`) lies beside it: table files are resolved relative
//! to the study file. Besides the expected texts, the test checks that the error starts
//! with the file's path, and — where the key it names is written in the file as
//! `key = …` inside its `[section]` — that it gives that key's line.

mod common;

use std::path::{Path, PathBuf};

use valvetol::model::work;
use valvetol::model::Model;
use valvetol::runner;
use valvetol::study::{Study, StudyError};

const CORPUS: &str = "tests/bad_studies";

/// Parses, builds, plans, sizes and bounds the work of the study at `path` (as
/// `valvetol check` and `run` do before any variant is integrated); the error, or `None`
/// if the study was accepted.
fn error_of_file(path: &Path) -> Option<String> {
    let text = std::fs::read_to_string(path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    error_of_text(&text, path)
}

fn error_of_text(text: &str, path: &Path) -> Option<String> {
    let r = Study::parse(text, path)
        .map_err(runner::RunError::from)
        .and_then(|s| {
            let m = Model::new(&s)?;
            valvetol::metrics::MetricLayout::for_study(&s, &m)?;
            let p = runner::plans(&s, &m)?;
            runner::check_memory(&s, &m, &p)?;
            work::check(&s, &p, m.nominal.coordinates.len())?;
            Ok(())
        });
    r.err().map(|e| e.to_string())
}

/// The corpus files, sorted.
fn corpus() -> Vec<PathBuf> {
    let mut files: Vec<PathBuf> = std::fs::read_dir(CORPUS)
        .expect("tests/bad_studies/")
        .map(|e| e.expect("entry").path())
        .filter(|p| p.extension().is_some_and(|e| e == "toml"))
        .collect();
    files.sort();
    files
}

/// The `# expect:` texts of a corpus file.
fn expectations(text: &str) -> Vec<String> {
    text.lines()
        .take_while(|l| l.starts_with('#'))
        .filter_map(|l| l.strip_prefix("# expect:"))
        .flat_map(|l| l.split(" | ").map(|s| s.trim().to_string()))
        .filter(|s| !s.is_empty())
        .collect()
}

/// Line (1-based) where `key = …` is written directly in `[section]` (a plain scan,
/// independent of the parser's own key finder).
fn written_line(text: &str, section: &str, key: &str) -> Option<usize> {
    let mut current = String::new();
    for (i, raw) in text.lines().enumerate() {
        let line = raw.trim();
        if line.starts_with('[') {
            current = line
                .trim_matches(|c| c == '[' || c == ']')
                .trim()
                .to_string();
        } else if current == section {
            if let Some((k, _)) = line.split_once('=') {
                if k.trim() == key {
                    return Some(i + 1);
                }
            }
        }
    }
    None
}

/// `[section] key` named by an error message after `file:line: `, if any.
fn named_key(msg: &str, file: &str) -> Option<(String, String)> {
    let rest = msg
        .strip_prefix(file)?
        .trim_start_matches(|c: char| c == ':' || c.is_ascii_digit());
    let rest = rest.trim_start();
    let sec_end = rest.strip_prefix('[')?.find(']')? + 1;
    let section = rest[1..sec_end].to_string();
    let key = rest[sec_end + 1..].split(':').next()?.trim().to_string();
    (!key.is_empty() && !section.starts_with('[')).then_some((section, key))
}

#[test]
fn every_bad_study_file_is_rejected_with_its_key_line_and_what_was_expected() {
    let files = corpus();
    assert!(
        files.len() >= 40,
        "the corpus keeps at least 40 files, has {}",
        files.len()
    );
    let mut failures = Vec::new();
    for path in &files {
        let name = path.display().to_string();
        let text = std::fs::read_to_string(path).expect("corpus file");
        let expect = expectations(&text);
        if expect.is_empty() {
            failures.push(format!("{name}: no `# expect:` line"));
            continue;
        }
        let msg = match std::panic::catch_unwind(|| error_of_file(path)) {
            Err(_) => {
                failures.push(format!("{name}: panicked"));
                continue;
            }
            Ok(None) => {
                failures.push(format!("{name}: accepted, but should have been rejected"));
                continue;
            }
            Ok(Some(m)) => m,
        };
        if !msg.starts_with(&format!("{name}:")) {
            failures.push(format!("{name}: `{msg}` does not start with the file"));
        }
        for e in &expect {
            if !msg.contains(e.as_str()) {
                failures.push(format!("{name}: `{msg}` lacks `{e}`"));
            }
        }
        let explicit_line = text
            .lines()
            .take_while(|l| l.starts_with('#'))
            .find_map(|l| l.strip_prefix("# line:"))
            .map(|l| l.trim().to_string());
        if let Some(line) = &explicit_line {
            if !msg.starts_with(&format!("{name}:{line}: ")) {
                failures.push(format!("{name}: `{msg}` lacks the line {line}"));
            }
        }
        // An explicit `# line:` wins over the line where the key is first written (a key
        // written twice is reported at its repeat).
        if let Some((section, key)) = named_key(&msg, &name).filter(|_| explicit_line.is_none()) {
            if let Some(line) = written_line(&text, &section, &key) {
                if !msg.starts_with(&format!("{name}:{line}: ")) {
                    failures.push(format!("{name}: `{msg}` lacks the line {line} of `{key}`"));
                }
            }
        }
    }
    assert!(
        failures.is_empty(),
        "{} of {} file(s) wrong:\n{}",
        failures.len(),
        files.len(),
        failures.join("\n")
    );
}

#[test]
fn every_lift_table_fixture_belongs_to_a_study() {
    // A CSV beside the corpus is read by a study of the same number: none is orphaned.
    for entry in std::fs::read_dir(CORPUS).expect("tests/bad_studies/") {
        let p = entry.expect("entry").path();
        if p.extension().is_some_and(|e| e == "csv") {
            let csv = p.file_name().unwrap().to_string_lossy().to_string();
            let named = corpus().iter().any(|s| {
                std::fs::read_to_string(s).is_ok_and(|t| t.contains(&format!("\"{csv}\"")))
            });
            assert!(named, "{csv} is named by no study in {CORPUS}");
        }
    }
}

#[test]
fn valvetol_check_and_run_exit_1_and_leave_no_finished_run() {
    // What the command line does with a bad study: exit 1, the error on stderr naming the
    // file, and no summary.json (nothing that looks like a finished run).
    let exe = env!("CARGO_BIN_EXE_valvetol");
    let tmp = std::env::temp_dir().join(format!("valvetol_bad_{}", std::process::id()));
    for path in corpus() {
        let name = path.display().to_string();
        let out = tmp.join(path.file_stem().unwrap());
        for args in [
            vec!["check".to_string(), name.clone()],
            vec![
                "run".into(),
                name.clone(),
                "--out".into(),
                out.display().to_string(),
                "--quiet".into(),
                "--backend".into(),
                "cpu".into(),
            ],
        ] {
            let o = std::process::Command::new(exe)
                .args(&args)
                .output()
                .expect("valvetol");
            let stderr = String::from_utf8_lossy(&o.stderr);
            assert_eq!(o.status.code(), Some(1), "{args:?}: {stderr}");
            assert!(
                stderr.contains(&name),
                "{args:?}: stderr does not name the file: {stderr}"
            );
        }
        assert!(
            !out.join("summary.json").exists(),
            "{name}: a summary.json was written"
        );
    }
    let _ = std::fs::remove_dir_all(&tmp);
}

#[test]
fn errors_give_the_line_of_the_key() {
    let text =
        common::stiff_direct_acting("1000", "200", "").replacen("mass_g = 60", "mass_g = -60", 1);
    let line = text
        .lines()
        .position(|l| l.trim() == "mass_g = -60")
        .unwrap()
        + 1;
    let msg = error_of_text(&text, Path::new("bad.toml")).expect("rejected");
    assert!(msg.starts_with(&format!("bad.toml:{line}: ")), "{msg}");
}

#[test]
fn a_sample_count_beyond_memory_states_the_estimate_and_what_is_available() {
    if !Path::new("/proc/meminfo").exists() {
        eprintln!("skipped: no /proc/meminfo (the memory check reads it on Linux)");
        return;
    }
    let text = common::stiff_direct_acting("[1000, 2000, 3000]", "200", "").replacen(
        "samples = 16",
        "samples = 1000000000",
        1,
    );
    let msg = error_of_text(&text, Path::new("big.toml")).expect("rejected");
    assert!(msg.starts_with("big.toml:"), "{msg}");
    for needle in ["[study] samples", "GiB", "available", "/proc/meminfo"] {
        assert!(msg.contains(needle), "`{msg}` lacks `{needle}`");
    }
    // The estimate scales with the work: a small study passes.
    let small = common::stiff_direct_acting("1000", "200", "");
    assert_eq!(error_of_text(&small, Path::new("small.toml")), None);
}

#[test]
fn studies_readme_holds_the_current_key_reference() {
    // The key reference in studies/README.md is the schema's own text: a key added to the
    // parser without documentation fails here.
    let readme = std::fs::read_to_string("studies/README.md").expect("studies/README.md");
    let begin =
        readme.find("<!-- keys:begin -->\n").expect("begin marker") + "<!-- keys:begin -->\n".len();
    let end = readme.find("<!-- keys:end -->").expect("end marker");
    assert_eq!(
        &readme[begin..end],
        valvetol::study::schema::key_reference(),
        "run `valvetol keys` and paste its output between the markers"
    );
}

#[test]
fn every_shipped_study_is_valid() {
    for entry in std::fs::read_dir("studies").expect("studies/") {
        let path = entry.expect("entry").path();
        if path.extension().is_some_and(|e| e == "toml") {
            let s = Study::load(&path).unwrap_or_else(|e| panic!("{e}"));
            let m = Model::new(&s).unwrap_or_else(|e| panic!("{e}"));
            runner::plans(&s, &m).unwrap_or_else(|e| panic!("{e}"));
        }
    }
}

#[test]
fn every_independent_error_of_a_study_is_reported_at_once() {
    // Five independent mistakes in four sections: all five come back, sorted by line, each
    // a complete error of its own (file, line, key, message).
    let text = common::stiff_direct_acting("[1000, 1000]", "-200", "")
        .replace("name = \"test train\"", "name = \"\"")
        .replace("[tappet]\nmass_g = 40", "[tappet]\nmass_g = 0")
        .replace("[valve]\nmass_g = 60", "[valve]\nmas_g = 60");
    let e = Study::parse(&text, Path::new("many.toml")).expect_err("rejected");
    let keys: Vec<&str> = e.all().map(|e| e.key.as_str()).collect();
    assert_eq!(
        keys,
        [
            "[study] name",
            "[study] camshaft_rpm",
            "[tappet] mass_g",
            "[valve]",
            "[valve] mas_g",
            "[valve_spring] preload_n",
        ],
        "{e}"
    );
    assert_eq!(e.count(), 6);
    let lines: Vec<usize> = e.all().map(|e| e.line.expect("a line")).collect();
    assert!(
        lines.windows(2).all(|w| w[0] <= w[1]),
        "sorted by line: {lines:?}"
    );
    // The display is one line per error.
    assert_eq!(e.to_string().lines().count(), 6, "{e}");
    // The first error alone still reads as before (file:line: key: message).
    assert!(
        e.to_string().starts_with("many.toml:3: [study] name: "),
        "{e}"
    );
}

#[test]
fn near_miss_names_get_a_suggestion_and_unrelated_ones_none() {
    use valvetol::study::did_you_mean;
    let keys = ["mass_g", "stiffness_n_per_mm", "damping_n_s_per_m", "law"];
    // Case, a missing unit suffix, one or two typing slips.
    assert_eq!(did_you_mean("Law", &keys), Some("law"));
    assert_eq!(did_you_mean("mass", &keys), Some("mass_g"));
    assert_eq!(did_you_mean("mass_kg", &keys), Some("mass_g"));
    assert_eq!(
        did_you_mean("stifness_n_per_mm", &keys),
        Some("stiffness_n_per_mm")
    );
    assert_eq!(
        did_you_mean("dampnig_n_s_per_m", &keys),
        Some("damping_n_s_per_m")
    );
    // Unrelated words are not "corrected".
    assert_eq!(did_you_mean("colour", &keys), None);
    assert_eq!(did_you_mean("x", &keys), None);
    assert_eq!(did_you_mean("", &keys), None);
}

/// `n` criteria on the stiff test train, each at its own line.
fn study_with_criteria(n: usize) -> String {
    let mut extra = String::with_capacity(n * 90);
    for i in 0..n {
        extra += &format!(
            "\n[[criteria]]\nname = \"criterion {i}\"\nevent = \"cam_contact_loss\"\nbelow = 0.01\ncamshaft_rpm = [1000]\n"
        );
    }
    common::stiff_direct_acting("[1000, 2000]", "200", &extra)
}

/// Best of three timings of validating `text` (parse, model, and the metric layout, which
/// checks each criterion's metric), s.
fn validation_seconds(text: &str) -> f64 {
    (0..3)
        .map(|_| {
            let t = std::time::Instant::now();
            let s = Study::parse(text, Path::new("many_criteria.toml")).expect("valid");
            let m = Model::new(&s).expect("model");
            valvetol::metrics::MetricLayout::for_study(&s, &m).expect("criteria");
            t.elapsed().as_secs_f64()
        })
        .fold(f64::INFINITY, f64::min)
}

#[test]
fn validation_time_grows_linearly_with_the_number_of_criteria() {
    // It was quadratic: each criterion searched the whole text for its header (1 k
    // criteria 0.3 s, 3 k 2.5 s, 10 k 16 s). Linear work makes 4× the criteria take
    // about 4× the time; quadratic would take 16×. The bound 8 sits between the two
    // with room for timer noise on a shared machine (the best of three runs is taken to
    // damp it); the absolute bound of 5 s for 20 000 criteria is generous (the quadratic
    // code needed over a minute) and catches a regression that scales well but slowly.
    let small = study_with_criteria(5_000);
    let large = study_with_criteria(20_000);
    let t_small = validation_seconds(&small);
    let t_large = validation_seconds(&large);
    assert!(
        t_large < 5.0,
        "20 000 criteria took {t_large:.2} s to validate"
    );
    assert!(
        t_large / t_small < 8.0,
        "5 000 criteria: {t_small:.3} s, 20 000: {t_large:.3} s — ratio {:.1}, linear is 4, quadratic 16",
        t_large / t_small
    );
    let s = Study::parse(&large, Path::new("many_criteria.toml")).expect("valid");
    assert_eq!(s.criteria.len(), 20_000);
    // Each criterion keeps the line of its own header.
    let first = large.lines().position(|l| l == "[[criteria]]").unwrap() + 1;
    assert_eq!(s.criteria[0].line, Some(first));
    assert_eq!(s.criteria[19_999].line, Some(first + 19_999 * 6));
}

#[test]
fn the_work_bound_names_its_key_and_a_study_within_it_passes() {
    // The test train at 1000 rpm with step_us = 0.5: 120 000 steps per revolution, well
    // inside the limit; at 10 rpm the same step needs 1.2e7 and is refused at step_us.
    let ok = common::stiff_direct_acting("1000", "200", "").replace(
        "settling_revolutions = 1",
        "settling_revolutions = 1\nstep_us = 0.5",
    );
    assert_eq!(error_of_text(&ok, Path::new("ok.toml")), None);
    let slow = ok.replace("camshaft_rpm = 1000", "camshaft_rpm = 10");
    let e = error_of_text(&slow, Path::new("slow.toml")).expect("refused");
    assert!(
        e.contains("[study] step_us") && e.contains("1.200e7 steps per revolution"),
        "{e}"
    );
    let s = Study::parse(&ok, Path::new("ok.toml")).expect("valid");
    let m = Model::new(&s).expect("model");
    let p = runner::plans(&s, &m).expect("plans");
    let w = work::check(&s, &p, m.nominal.coordinates.len()).expect("within the bound");
    // 16 variants × 2 revolutions × the plan's steps, exactly; the plan rounds the 0.06 s
    // revolution / 0.5 µs up to a whole number of steps (120 000 or one more).
    let steps = p[0].steps_per_revolution;
    assert!((120_000..=120_001).contains(&steps), "{steps}");
    assert_eq!(w.variant_steps, 16.0 * 2.0 * steps as f64);
    assert_eq!(w.max_steps_per_revolution, steps);
    // The estimate is the measured cost times the work and the network's size.
    let expect = w.variant_steps * work::cpu_seconds_per_variant_step(m.nominal.coordinates.len());
    // The fitted cost reproduces its two measured points within the rounding of its
    // constants (2 %): 8.8e-8 s for the 8-coordinate seed 000 train, 4.8e-8 s for the
    // 2-coordinate seed 003 train.
    for (n, measured) in [(8, 8.8e-8), (2, 4.8e-8)] {
        let fitted = work::cpu_seconds_per_variant_step(n);
        assert!(
            (fitted / measured - 1.0).abs() < 0.02,
            "{n} coordinates: {fitted:e}"
        );
    }
    assert!((w.cpu_seconds - expect).abs() <= 1e-12 * expect);
}

#[test]
fn a_study_error_combines_and_keeps_file_order() {
    let e = |line: Option<usize>, key: &str| StudyError::new("f.toml", line, key, "bad");
    let c =
        StudyError::combine(vec![e(Some(9), "b"), e(None, "z"), e(Some(2), "a")]).expect("three");
    let keys: Vec<&str> = c.all().map(|e| e.key.as_str()).collect();
    assert_eq!(keys, ["a", "b", "z"], "by line, errors without a line last");
    assert_eq!(StudyError::combine(Vec::new()), None);
}
