//! Property test of the study parser and validator: random and mutated study texts never
//! panic `Study::parse` + `Model::new` + `runner::plans` (+ the memory and work checks),
//! and every error line names the file first. Bounded (256 cases per property, `VALVETOL_FUZZ_CASES`
//! for a longer search) so it runs in seconds in CI.

mod common;

use std::path::Path;

use proptest::prelude::*;
use valvetol::model::Model;
use valvetol::runner;
use valvetol::study::Study;

const FILE: &str = "fuzz.toml";

/// Validates `text` as `fuzz.toml` (parse, model, plans, memory and work bounds); fails
/// the property on a panic inside, or on an error line that does not start with the file
/// name.
fn check(text: &str) -> Result<(), TestCaseError> {
    let outcome = std::panic::catch_unwind(|| {
        Study::parse(text, Path::new(FILE))
            .map_err(runner::RunError::from)
            .and_then(|s| {
                let m = Model::new(&s)?;
                valvetol::metrics::MetricLayout::for_study(&s, &m)?;
                let p = runner::plans(&s, &m)?;
                runner::check_memory(&s, &m, &p)?;
                valvetol::model::work::check(&s, &p, m.nominal.coordinates.len())?;
                Ok(())
            })
            .err()
            .map(|e| e.to_string())
    });
    match outcome {
        Err(_) => Err(TestCaseError::fail(format!("panicked on:\n{text}"))),
        // A study with several errors prints one per line: each names the file.
        Ok(Some(msg)) if !msg.lines().all(|l| l.starts_with(&format!("{FILE}:"))) => {
            Err(TestCaseError::fail(format!(
                "error `{msg}` has a line that does not start with the file name; text:\n{text}"
            )))
        }
        Ok(_) => Ok(()),
    }
}

/// Valid study texts to mutate: the test train and every shipped study.
fn seeds() -> Vec<String> {
    let mut v = vec![
        common::stiff_direct_acting("1000", "200", ""),
        common::stiff_direct_acting("[500, 3000]", "{ nominal = 200, tol = 10 }", ""),
    ];
    let mut files: Vec<_> = std::fs::read_dir("studies")
        .expect("studies/")
        .map(|e| e.expect("entry").path())
        .filter(|p| p.extension().is_some_and(|e| e == "toml"))
        .collect();
    files.sort();
    v.extend(
        files
            .iter()
            .map(|p| std::fs::read_to_string(p).expect("study")),
    );
    v
}

/// Values that make validators work: zero, negative, huge, tiny, NaN, wrong types.
const ODD_VALUES: &[&str] = &[
    "0",
    "-1",
    "1e308",
    "-1e308",
    "1e-308",
    "nan",
    "inf",
    "-inf",
    "18446744073709551615",
    "9223372036854775807",
    "-9223372036854775808",
    "0.5",
    "3",
    "\"x\"",
    "[]",
    "[0, -1]",
    "{}",
    "{ mean = 1, sd = 1e308 }",
    "{ min = 1, max = 1 }",
    "{ nominal = 1, tol = 0 }",
    "{ min = 0, mode = 0, max = 0 }",
    "{ from = 1, to = 1e9, step = 1e-9 }",
    "true",
    "1979-05-27",
    "{ mean = nan, sd = 1 }",
    "{ nominal = 5, tol = 1, cp = 0 }",
];

/// Cases per property: 256, or `VALVETOL_FUZZ_CASES`.
fn cases() -> u32 {
    std::env::var("VALVETOL_FUZZ_CASES")
        .ok()
        .and_then(|v| v.parse().ok())
        .unwrap_or(256)
}

#[derive(Debug, Clone)]
enum Mutation {
    /// Replace the value of line `i` (mod the count of `key = value` lines).
    Value(usize, usize),
    /// Delete line `i`.
    Delete(usize),
    /// Duplicate line `i`.
    Duplicate(usize),
    /// Swap lines `i` and `j`.
    Swap(usize, usize),
    /// Insert text at byte fraction `f` (on a char boundary).
    Insert(f64, String),
    /// Cut the text at byte fraction `f`.
    Truncate(f64),
}

fn mutation() -> impl Strategy<Value = Mutation> {
    prop_oneof![
        4 => (any::<usize>(), 0..ODD_VALUES.len()).prop_map(|(i, v)| Mutation::Value(i, v)),
        2 => any::<usize>().prop_map(Mutation::Delete),
        1 => any::<usize>().prop_map(Mutation::Duplicate),
        1 => (any::<usize>(), any::<usize>()).prop_map(|(i, j)| Mutation::Swap(i, j)),
        2 => (0.0..1.0f64, "[\\[\\]{}=\",.#a-z0-9_ \n-]{1,12}")
            .prop_map(|(f, s)| Mutation::Insert(f, s)),
        1 => (0.0..1.0f64).prop_map(Mutation::Truncate),
    ]
}

fn boundary(text: &str, f: f64) -> usize {
    let mut at = ((text.len() as f64) * f) as usize;
    while at < text.len() && !text.is_char_boundary(at) {
        at += 1;
    }
    at.min(text.len())
}

fn apply(text: &str, m: &Mutation) -> String {
    let mut lines: Vec<String> = text.lines().map(str::to_string).collect();
    if lines.is_empty() {
        lines.push(String::new());
    }
    let n = lines.len();
    match m {
        Mutation::Value(i, v) => {
            let keyed: Vec<usize> = (0..n)
                .filter(|&k| lines[k].contains(" = ") && !lines[k].trim_start().starts_with('#'))
                .collect();
            if let Some(&k) = keyed.get(i % keyed.len().max(1)) {
                let key = lines[k].split(" = ").next().unwrap_or("").to_string();
                lines[k] = format!("{key} = {}", ODD_VALUES[*v]);
            }
        }
        Mutation::Delete(i) => {
            lines.remove(i % n);
        }
        Mutation::Duplicate(i) => {
            let l = lines[i % n].clone();
            lines.insert(i % n, l);
        }
        Mutation::Swap(i, j) => lines.swap(i % n, j % n),
        Mutation::Insert(f, s) => {
            let t = lines.join("\n");
            let at = boundary(&t, *f);
            return format!("{}{s}{}", &t[..at], &t[at..]);
        }
        Mutation::Truncate(f) => {
            let t = lines.join("\n");
            return t[..boundary(&t, *f)].to_string();
        }
    }
    lines.join("\n") + "\n"
}

proptest! {
    #![proptest_config(ProptestConfig {
        cases: cases(),
        failure_persistence: None,
        ..ProptestConfig::default()
    })]

    #[test]
    fn mutated_studies_never_panic_and_errors_name_the_file(
        seed in any::<usize>(),
        mutations in proptest::collection::vec(mutation(), 1..4),
    ) {
        let seeds = seeds();
        let mut text = seeds[seed % seeds.len()].clone();
        for m in &mutations {
            text = apply(&text, m);
        }
        check(&text)?;
    }

    #[test]
    fn random_texts_never_panic_and_errors_name_the_file(
        text in "(\\[[a-z_]{1,12}\\]\n|[a-z_]{1,16} = [-0-9.e\"a-z{}=, \\[\\]]{0,24}\n|#[^\n]{0,10}\n){0,20}",
    ) {
        check(&text)?;
    }
}
