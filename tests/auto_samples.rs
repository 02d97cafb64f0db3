//! `samples = "auto"`: rounds doubling from `initial_samples` (16 → 32 → 64 here, so K = 3
//! looks and a stopping confidence of 1 − 0.05/3) stop as soon as every criterion is
//! decided at the stopping confidence; a criterion whose limit is exactly the median runs
//! to `max_samples` and stays INCONCLUSIVE; and the result of a run in rounds equals a
//! fixed-size run of the final N (`variants.csv` byte for byte, `summary.json` except the
//! run-specific fields and `sampling_rounds`).

mod common;

use std::path::{Path, PathBuf};
use std::process::Command;

use valvetol::merge::RUN_SPECIFIC_FIELDS;

const EXE: &str = env!("CARGO_BIN_EXE_valvetol");

fn scratch(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("valvetol_auto_{name}_{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).expect("scratch folder");
    d
}

/// The stiff test train at 1000 rpm (no contact loss in any variant: the spring holds the
/// tappet with a wide margin) with a scattered preload, sampled automatically from 16 to
/// at most 64 variants, and `criteria` appended.
fn study(dir: &Path, name: &str, preload: &str, criteria: &str) -> PathBuf {
    let text = common::stiff_direct_acting("1000", preload, criteria).replacen(
        "samples = 16",
        "samples = \"auto\"\ninitial_samples = 16\nmax_samples = 64",
        1,
    );
    let p = dir.join(format!("{name}.toml"));
    std::fs::write(&p, text).expect("study file");
    p
}

fn run(study: &Path, out: &Path, extra: &[&str]) -> serde_json::Value {
    let mut args = vec![
        "run".to_string(),
        study.display().to_string(),
        "--out".into(),
        out.display().to_string(),
        "--quiet".into(),
        "--backend".into(),
        "cpu".into(),
    ];
    args.extend(extra.iter().map(|s| s.to_string()));
    let o = Command::new(EXE).args(&args).output().expect("valvetol");
    assert_eq!(
        o.status.code(),
        Some(0),
        "{args:?}: {}",
        String::from_utf8_lossy(&o.stderr)
    );
    let text = std::fs::read_to_string(out.join("summary.json")).expect("summary.json");
    serde_json::from_str(&text).expect("json")
}

const PRELOAD: &str = "{ nominal = 200, tol = 10 }";

/// (samples, verdict, stop_verdict) of the first criterion after each round.
fn rounds(s: &serde_json::Value) -> Vec<(u64, String, String)> {
    s["sampling_rounds"]["rounds"]
        .as_array()
        .expect("sampling_rounds.rounds")
        .iter()
        .map(|r| {
            let c = &r["criteria"][0];
            (
                r["samples"].as_u64().unwrap(),
                c["verdict"].as_str().unwrap().to_string(),
                c["stop_verdict"].as_str().unwrap().to_string(),
            )
        })
        .collect()
}

fn criterion(limit: &str) -> String {
    format!("\n[[criteria]]\nname = \"no contact loss\"\nevent = \"cam_contact_loss\"\nbelow = {limit}\n")
}

#[test]
fn a_clear_criterion_stops_at_the_first_round_and_the_error_budget_is_split() {
    let dir = scratch("early");
    // Limit 0.5: with 0 events in 16 the Clopper–Pearson upper bound at 1 − 0.05/3 is
    // 1 − (0.05/3)^(1/16) = 0.226 < 0.5, so round 1 decides.
    let s = run(
        &study(&dir, "clear", PRELOAD, &criterion("0.5")),
        &dir.join("clear"),
        &[],
    );
    assert_eq!(s["samples"], 16);
    assert_eq!(s["sampling_rounds"]["stopped"], "decided");
    assert_eq!(s["sampling_rounds"]["planned_rounds"], 3);
    assert_eq!(rounds(&s), vec![(16, "PASS".into(), "PASS".into())]);
    let stop = s["sampling_rounds"]["rounds"][0]["criteria"][0]["stop_confidence"]
        .as_f64()
        .unwrap();
    assert!((stop - (1.0 - 0.05 / 3.0)).abs() < 1e-12, "{stop}");
    assert_eq!(s["criteria"][0]["verdict"], "PASS");

    // Limit 0.2: at 16 the bound at 95 % (1 − 0.05^(1/16) = 0.171) decides, the bound at
    // the stopping confidence (0.226) does not: the split error budget makes the run take
    // round 2, where 1 − (0.05/3)^(1/32) = 0.120 < 0.2 decides.
    let s = run(
        &study(&dir, "split", PRELOAD, &criterion("0.2")),
        &dir.join("split"),
        &[],
    );
    assert_eq!(
        rounds(&s),
        vec![
            (16, "PASS".into(), "INCONCLUSIVE".into()),
            (32, "PASS".into(), "PASS".into())
        ]
    );
    assert_eq!(s["samples"], 32);
    assert_eq!(s["sampling_rounds"]["stopped"], "decided");
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn a_limit_at_the_median_runs_to_the_maximum_and_equals_a_fixed_run_of_that_size() {
    let dir = scratch("borderline");
    // valve_spring_force_max_n rises monotonically with the preload, whose distribution is
    // symmetric about 200 N: its exact median is the value of the train with preload 200 N.
    // A P50 limit at exactly that value cannot be decided at any N (the sample median's
    // bounds straddle the true median at each round with probability about 1 − 2·0.05/3).
    let nominal = dir.join("nominal");
    let n = run(
        &study(&dir, "nominal", "200", &criterion("0.5")),
        &nominal,
        &[],
    );
    let median = n["speeds"][0]["metrics"]["valve_spring_force_max_n"]["mean"]
        .as_f64()
        .expect("nominal spring force");
    assert!(
        (median - 440.0).abs() < 1.0,
        "preload + 30 N/mm × 8 mm: {median}"
    );
    let crit = format!(
        "\n[[criteria]]\nname = \"spring force median\"\nmetric = \"valve_spring_force_max_n\"\nquantile = 0.5\nbelow = {median:?}\n"
    );
    let file = study(&dir, "median", PRELOAD, &crit);
    let auto = dir.join("auto");
    let s = run(&file, &auto, &[]);
    assert_eq!(s["samples"], 64);
    assert_eq!(s["sampling_rounds"]["stopped"], "max_samples");
    let r = rounds(&s);
    assert_eq!(r.iter().map(|x| x.0).collect::<Vec<_>>(), vec![16, 32, 64]);
    assert!(r.iter().all(|x| x.2 == "INCONCLUSIVE"), "{r:?}");
    assert_eq!(s["criteria"][0]["verdict"], "INCONCLUSIVE");
    let md = std::fs::read_to_string(auto.join("summary.md")).expect("summary.md");
    assert!(
        md.contains("rounds 16 → 32 → 64") && md.contains("max_samples 64 reached"),
        "{md}"
    );

    // The same study file at a fixed 64 samples: the rounds extended one index sequence.
    let fixed = dir.join("fixed");
    let f = run(&file, &fixed, &["--samples", "64"]);
    assert!(f.get("sampling_rounds").is_none());
    assert!(
        std::fs::read(auto.join("variants.csv")).unwrap()
            == std::fs::read(fixed.join("variants.csv")).unwrap(),
        "variants.csv of the run in rounds differs from the fixed run's"
    );
    let strip = |mut v: serde_json::Value| {
        let o = v.as_object_mut().unwrap();
        for k in RUN_SPECIFIC_FIELDS.iter().chain(&["sampling_rounds"]) {
            o.remove(*k);
        }
        v
    };
    assert_eq!(strip(s), strip(f));
    let _ = std::fs::remove_dir_all(&dir);
}
