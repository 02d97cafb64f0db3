//! A study with no scatter at all (every variant the nominal train) still runs to a
//! complete report: zero-width distributions must not break the charts (plotters' tick
//! search overflowed on a near-empty axis range in overflow-checked builds).

mod common;

#[test]
fn a_study_without_tolerances_renders_its_report() {
    let dir = std::env::temp_dir().join(format!("valvetol-noscatter-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).expect("temp dir");
    let study = dir.join("noscatter.toml");
    let text =
        common::stiff_direct_acting("1000", "200", "").replace("samples = 16", "samples = 4");
    std::fs::write(&study, text).expect("write study");
    let out = dir.join("out");
    let status = std::process::Command::new(env!("CARGO_BIN_EXE_valvetol"))
        .args([
            "run",
            study.to_str().unwrap(),
            "--out",
            out.to_str().unwrap(),
            "--quiet",
            "--backend",
            "cpu",
        ])
        .status()
        .expect("run valvetol");
    assert!(status.success(), "valvetol run failed: {status}");
    let html = std::fs::read_to_string(out.join("report.html")).expect("report.html");
    assert!(html.contains("<svg"), "the report has its charts");
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn the_report_names_a_sampling_plan_that_is_not_plain_random() {
    // A Latin-hypercube run must say so where the sample count is stated, in both the
    // page and the Markdown summary: the statistics' meaning depends on it.
    let dir = std::env::temp_dir().join(format!("valvetol-lhs-note-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).expect("temp dir");
    let study = dir.join("lhs.toml");
    let text = common::stiff_direct_acting("1000", "{ nominal = 200, tol = 10 }", "")
        .replace("samples = 16", "samples = 8\nsampling = \"lhs\"");
    std::fs::write(&study, text).expect("write study");
    let out = dir.join("out");
    let status = std::process::Command::new(env!("CARGO_BIN_EXE_valvetol"))
        .args([
            "run",
            study.to_str().unwrap(),
            "--out",
            out.to_str().unwrap(),
        ])
        .args(["--quiet", "--backend", "cpu"])
        .status()
        .expect("run valvetol");
    assert!(status.success(), "valvetol run failed: {status}");
    let html = std::fs::read_to_string(out.join("report.html")).expect("report.html");
    assert!(
        html.contains("Latin hypercube"),
        "report.html names the plan"
    );
    let md = std::fs::read_to_string(out.join("summary.md")).expect("summary.md");
    assert!(md.contains("Latin hypercube"), "summary.md names the plan");
    let _ = std::fs::remove_dir_all(&dir);
}
