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
//! syntax errors). A lift table a study
//! names (`table_file = "NN_name.csv"`) lies beside it: table files are resolved relative
//! to the study file. Besides the expected texts, the test checks that the error starts
//! with the file's path, and — where the key it names is written in the file as
//! `key = …` inside its `[section]` — that it gives that key's line.

mod common;

use std::path::{Path, PathBuf};

use valvetol::model::Model;
use valvetol::runner;
use valvetol::study::Study;

const CORPUS: &str = "tests/bad_studies";

/// Parses, builds, plans and sizes the study at `path` (as `valvetol check` and `run` do
/// before any variant is integrated); the error, or `None` if the study was accepted.
fn error_of_file(path: &Path) -> Option<String> {
    let text = std::fs::read_to_string(path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    error_of_text(&text, path)
}

fn error_of_text(text: &str, path: &Path) -> Option<String> {
    let r = Study::parse(text, path)
        .map_err(runner::RunError::from)
        .and_then(|s| {
            let m = Model::new(&s)?;
            let p = runner::plans(&s, &m)?;
            runner::check_memory(&s, &m, &p)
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
        if let Some(line) = explicit_line {
            if !msg.starts_with(&format!("{name}:{line}: ")) {
                failures.push(format!("{name}: `{msg}` lacks the line {line}"));
            }
        }
        if let Some((section, key)) = named_key(&msg, &name) {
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
