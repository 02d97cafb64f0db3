//! The layers of `src/` point one way. Each top-level module belongs to a layer, in this
//! order (`src/lib.rs` describes them):
//!
//! stats → study → model → sampling → metrics → integrate → pipeline → report → cli
//!
//! and a file may name (`crate::…`, outside comments) only modules of its own layer or of
//! the layers before it — so no two layers can import each other, and a cycle between
//! layer folders cannot form. The report must not integrate (it renders what the run
//! kept). The edges that still break a rule are listed in [`EXCEPTIONS`] with their
//! reasons; every listed edge must still exist (a fixed one is deleted from the list),
//! and any new one fails this test.
//!
//! `stats` is at the bottom: its functions take numbers and counts and name no other
//! layer, so every layer may use them (the study sets its default sample count from the
//! bounds the verdict uses). `metrics` sits before `integrate`: the integrators compute
//! the metrics the metric definitions describe. The top-level files `analysis.rs` and `merge.rs`, and the old
//! names of the pipeline's modules (`runner`, `rounds`, … re-exported by `lib.rs`),
//! belong to the pipeline.

use std::path::{Path, PathBuf};

/// The layers, lowest first.
const LAYERS: [&str; 9] = [
    "stats",
    "study",
    "model",
    "sampling",
    "metrics",
    "integrate",
    "pipeline",
    "report",
    "cli",
];

/// Top-level names that are not a layer folder, and their layer.
const MEMBERS: [(&str, &str); 11] = [
    ("analysis", "pipeline"),
    ("merge", "pipeline"),
    ("runner", "pipeline"),
    ("rounds", "pipeline"),
    ("jump", "pipeline"),
    ("interrupt", "pipeline"),
    ("outdir", "pipeline"),
    ("preflight", "pipeline"),
    ("discretisation", "pipeline"),
    ("defaults", "pipeline"),
    ("main", "cli"),
];

/// Edges that must not exist even though they point down: (from layer, path prefix).
const FORBIDDEN: [(&str, &str); 3] = [
    // The report renders; integrating belongs to the run.
    ("report", "crate::integrate::trace"),
    ("report", "crate::integrate::cpu"),
    ("report", "crate::integrate::gpu"),
];

/// Edges that still break a rule: (file under src/, path prefix it names, why). None is
/// left; a new one needs its reason here.
const EXCEPTIONS: &[(&str, &str, &str)] = &[];

fn layer_of(name: &str) -> Option<&'static str> {
    LAYERS
        .iter()
        .copied()
        .find(|l| *l == name)
        .or_else(|| MEMBERS.iter().find(|(m, _)| *m == name).map(|(_, l)| *l))
}

fn rank(layer: &str) -> usize {
    LAYERS.iter().position(|l| *l == layer).unwrap()
}

/// The layer of a file under `src/` (its first path component), `None` for `lib.rs`.
fn file_layer(rel: &str) -> Option<&'static str> {
    let first = rel.split('/').next().unwrap().trim_end_matches(".rs");
    if first == "lib" {
        return None;
    }
    Some(layer_of(first).unwrap_or_else(|| {
        panic!("src/{rel}: top-level module `{first}` belongs to no layer; add it to LAYERS or MEMBERS")
    }))
}

/// Every `crate::a::b…` path named in `text` outside `//` comments.
fn crate_paths(text: &str) -> Vec<String> {
    let mut out = Vec::new();
    for line in text.lines() {
        let code = line.split("//").next().unwrap();
        let mut rest = code;
        while let Some(i) = rest.find("crate::") {
            // `valvetol_crate::` or `mycrate::` are other names.
            let before = rest[..i].chars().next_back();
            let path: String = rest[i..]
                .chars()
                .take_while(|c| c.is_alphanumeric() || *c == '_' || *c == ':')
                .collect();
            if !before.is_some_and(|c| c.is_alphanumeric() || c == '_') {
                out.push(path.trim_end_matches(':').to_string());
            }
            rest = &rest[i + 7..];
        }
    }
    out
}

/// The rule an edge breaks, if any.
fn violation(from_layer: &str, path: &str) -> Option<String> {
    let target = path.split("::").nth(1)?;
    let to = layer_of(target)?;
    if rank(to) > rank(from_layer) {
        return Some(format!("{from_layer} → {to} points up"));
    }
    FORBIDDEN
        .iter()
        .find(|(l, p)| *l == from_layer && path.starts_with(p))
        .map(|(_, p)| format!("{from_layer} must not use {p}"))
}

fn rust_files(dir: &Path, out: &mut Vec<PathBuf>) {
    for e in std::fs::read_dir(dir).unwrap() {
        let p = e.unwrap().path();
        if p.is_dir() {
            rust_files(&p, out);
        } else if p.extension().is_some_and(|x| x == "rs") {
            out.push(p);
        }
    }
}

/// (file, path, rule broken) for every edge of `src/` that breaks a rule.
fn violations() -> Vec<(String, String, String)> {
    let src = Path::new(env!("CARGO_MANIFEST_DIR")).join("src");
    let mut files = Vec::new();
    rust_files(&src, &mut files);
    files.sort();
    let mut out = Vec::new();
    for f in files {
        let rel = f
            .strip_prefix(&src)
            .unwrap()
            .to_string_lossy()
            .replace('\\', "/");
        let Some(from) = file_layer(&rel) else {
            continue;
        };
        let text = std::fs::read_to_string(&f).unwrap();
        for path in crate_paths(&text) {
            if let Some(why) = violation(from, &path) {
                out.push((rel.clone(), path, why));
            }
        }
    }
    out
}

fn excepted(file: &str, path: &str) -> bool {
    EXCEPTIONS
        .iter()
        .any(|(f, p, _)| *f == file && path.starts_with(p))
}

#[test]
fn every_import_points_down_the_layers() {
    let bad: Vec<String> = violations()
        .into_iter()
        .filter(|(f, p, _)| !excepted(f, p))
        .map(|(f, p, why)| format!("src/{f}: {p} ({why})"))
        .collect();
    assert!(
        bad.is_empty(),
        "imports against the layers:\n{}",
        bad.join("\n")
    );
}

#[test]
fn every_listed_exception_is_still_needed() {
    let all = violations();
    let stale: Vec<String> = EXCEPTIONS
        .iter()
        .filter(|(f, p, _)| !all.iter().any(|(vf, vp, _)| vf == f && vp.starts_with(p)))
        .map(|(f, p, _)| format!("src/{f} → {p}"))
        .collect();
    assert!(
        stale.is_empty(),
        "exceptions no longer needed (delete them from EXCEPTIONS):\n{}",
        stale.join("\n")
    );
}

#[test]
fn the_reader_finds_upward_and_forbidden_imports() {
    let text = "use crate::pipeline::RunOutput; // crate::report is only a comment\n\
                let x = crate::model::plan::steps_for(1.0, 2.0); notcrate::x::y();";
    assert_eq!(
        crate_paths(text),
        [
            "crate::pipeline::RunOutput",
            "crate::model::plan::steps_for"
        ]
    );
    assert!(violation("model", "crate::pipeline::RunOutput").is_some());
    assert!(
        violation("model", "crate::runner::run").is_some(),
        "old names are the pipeline's"
    );
    assert!(violation("pipeline", "crate::model::plan").is_none());
    assert!(
        violation("stats", "crate::sampling::uniform").is_some(),
        "stats is the bottom layer"
    );
    assert!(violation("study", "crate::stats::plevel").is_none());
    assert!(violation("report", "crate::integrate::trace::record").is_some());
    assert!(violation("report", "crate::integrate::VariantResult").is_none());
}
