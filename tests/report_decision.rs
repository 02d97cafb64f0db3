//! The report decides: a FAIL names its cause and a change that would fix it, the change
//! can be run with `--set`, and `valvetol compare` shows the difference — on real runs
//! of the seed 003 bucket-tappet train with a valve clearance (0.30 ± 0.05 mm) larger
//! than its 0.25 mm cam ramps, so the valve is picked up and dropped on the flanks and
//! the cam contact is lost in some variants at 6000 rpm engine. Speeds are given in
//! engine rpm in the study and its criterion and read back in both conventions.

use std::path::{Path, PathBuf};
use std::process::Command;

use valvetol::stats::Verdict;

fn exe() -> &'static str {
    env!("CARGO_BIN_EXE_valvetol")
}

fn scratch(name: &str) -> PathBuf {
    let d = Path::new(env!("CARGO_TARGET_TMPDIR"))
        .join("report-decision")
        .join(name);
    std::fs::remove_dir_all(&d).ok();
    std::fs::create_dir_all(&d).unwrap();
    d
}

/// The seed 003 study with the large clearance, two speeds and one criterion on the cam
/// contact at 6000 rpm engine.
fn study(dir: &Path) -> PathBuf {
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    let text = std::fs::read_to_string(root.join("studies/seed003_direct_acting_na.toml")).unwrap();
    let head = &text[..text.find("[[criteria]]").unwrap()];
    let t = head
        .replace("samples = 3000", "samples = 400")
        .replace(
            "engine_rpm = [800, 2000, 3000, 4000, 5000, 6000, 6600]",
            "engine_rpm = [3000, 6000]",
        )
        .replace("overspeed_engine_rpm = 6600\n", "")
        .replace(
            "clearance_mm = { nominal = 0.20, tol = 0.05 }",
            "clearance_mm = { nominal = 0.30, tol = 0.05 }",
        );
    let t = format!(
        "{t}[[criteria]]\nname = \"no cam contact loss at 6000 rpm engine\"\nevent = \"cam_contact_loss\"\nbelow = 1e-3\nengine_rpm = [6000]\n"
    );
    let p = dir.join("lash.toml");
    std::fs::write(&p, t).unwrap();
    p
}

fn run(study: &Path, out: &Path, extra: &[&str]) -> serde_json::Value {
    let o = Command::new(exe())
        .arg("run")
        .arg(study)
        .arg("--out")
        .arg(out)
        .args(["--quiet", "--force", "--backend", "cpu"])
        .args(extra)
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    // The verdicts are the run's result: on stdout.
    let stdout = String::from_utf8_lossy(&o.stdout);
    assert!(stdout.contains("overall: "), "stdout: {stdout}");
    serde_json::from_str(&std::fs::read_to_string(out.join("summary.json")).unwrap()).unwrap()
}

#[test]
fn a_fail_names_its_cause_and_a_change_that_is_verified_by_a_run_and_compared() {
    let dir = scratch("lash");
    let study = study(&dir);
    let a = dir.join("a");
    let s = run(&study, &a, &[]);
    let c = &s["criteria"][0];
    // The criterion's engine 6000 rpm is camshaft 3000 rpm, and both are recorded.
    assert_eq!(c["speeds_camshaft_rpm"], serde_json::json!([3000.0]));
    assert_eq!(c["worst_camshaft_rpm"], 3000.0);
    assert_eq!(c["worst_engine_rpm"], 6000.0);
    assert_eq!(c["verdict"], "FAIL", "{c}");
    // The cause: the clearance leads the drivers and the remedy.
    assert_eq!(
        c["contributors"][0]["parameter"], "lash.clearance_mm",
        "{c}"
    );
    let actions = c["remedy"]["actions"].as_array().expect("a remedy");
    let first = &actions[0];
    assert_eq!(first["parameter"], "lash.clearance_mm");
    assert_eq!(first["passes"], true, "{first}");
    let set = first["set"][0].as_str().unwrap().to_string();
    assert!(set.starts_with("lash.clearance_mm."), "{set}");
    // Moving the nominal is offered too, towards a smaller clearance.
    let mv = actions
        .iter()
        .find(|x| x["parameter"] == "lash.clearance_mm" && x["kind"] == "move_nominal")
        .expect("a nominal move");
    assert!(mv["shift"].as_f64().unwrap() < 0.0, "{mv}");

    // The report shows it on the criterion's card, with the command.
    let html = std::fs::read_to_string(a.join("report.html")).unwrap();
    let card = &html[html
        .find("<article class=\"card fail\"")
        .expect("a FAIL card")..];
    let card = &card[..card.find("</article>").unwrap()];
    assert!(card.contains("What to change"), "card");
    assert!(card.contains("lash.clearance_mm"), "card");
    assert!(card.contains(&format!("--set {set}")), "card: {set}");
    assert!(
        card.contains("3000 rpm camshaft (6000 rpm engine)"),
        "card speeds"
    );
    let md = std::fs::read_to_string(a.join("summary.md")).unwrap();
    assert!(md.contains(&format!("--set {set}")), "summary.md: {set}");

    // The suggestion, run: the contact loss at 6000 rpm engine falls. The model predicted
    // an estimate at the limit (1e-3, 0.4 expected events in 400); a run of 400 sees a
    // count of that order: 4 events (1 %) is far above what the fit allows and far below
    // the run before.
    let b = dir.join("b");
    let s_b = run(&study, &b, &["--set", &set]);
    let before = c["speeds"][0]["estimate"].as_f64().unwrap();
    let after = s_b["criteria"][0]["speeds"][0]["estimate"]
        .as_f64()
        .unwrap();
    assert!(before > 0.01, "before {before}");
    assert!(after <= 0.01, "after {after} (before {before})");
    assert_ne!(s_b["criteria"][0]["verdict"], "FAIL");

    // compare A B: the verdicts and a difference whose interval excludes 0.
    let out = dir.join("cmp");
    let o = Command::new(exe())
        .arg("compare")
        .arg(&a)
        .arg(&b)
        .arg("--out")
        .arg(&out)
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let md = std::fs::read_to_string(out.join("compare.md")).unwrap();
    let row = md
        .lines()
        .find(|l| l.contains("no cam contact loss"))
        .expect("criterion row");
    assert!(row.contains("| FAIL |"), "{row}");
    let f = valvetol::report::data::RunFolder::load(&a).unwrap();
    let g = valvetol::report::data::RunFolder::load(&b).unwrap();
    let ch = &valvetol::report::compare::criterion_changes(&f.summary, &g.summary)[0];
    assert_eq!(ch.verdict_a, Some(Verdict::Fail));
    let (d, lo, hi) = ch.difference.expect("a difference");
    assert!((d - (after - before)).abs() < 1e-12);
    assert!(lo < d && d < hi && hi < 0.0, "[{lo}, {hi}]");
    let html = std::fs::read_to_string(out.join("compare.html")).unwrap();
    assert!(html.contains("data-verdict-a=\"FAIL\""));
    assert!(
        html.matches("<svg").count() >= 1,
        "the decisive chart overlaid"
    );
}

#[test]
fn set_refuses_a_key_the_study_does_not_have() {
    let dir = scratch("set");
    let study = study(&dir);
    for (arg, says) in [
        (
            "lash.clearnce_mm.nominal=0.2",
            "the study has no lash.clearnce_mm",
        ),
        ("lash.clearance_mm.nominal=fast", "is not a TOML value"),
        ("lash.clearance_mm", "expected KEY=VALUE"),
        ("criteria.2.below=0.1", "numbered 1 to 1"),
        ("cam.lift_mm.tol=1", "is a single value, not a table"),
    ] {
        let o = Command::new(exe())
            .arg("check")
            .arg(&study)
            .args(["--set", arg])
            .output()
            .unwrap();
        let e = String::from_utf8_lossy(&o.stderr);
        assert_eq!(o.status.code(), Some(1), "{arg}: {e}");
        assert!(e.contains("lash.toml") && e.contains(says), "{arg}: {e}");
    }
    // A valid one changes the study as parsed.
    let o = Command::new(exe())
        .arg("check")
        .arg(&study)
        .args(["--set", "criteria.1.below=0.002"])
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
}
