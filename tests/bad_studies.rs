//! Bad studies: every error names the file, the key (and its line where it is written),
//! and what was expected; nothing panics.

mod common;

use std::path::Path;

use valvetol::model::Model;
use valvetol::runner;
use valvetol::study::Study;

/// Parses, builds and plans `text`; returns the error text (or panics if it was accepted).
fn error_of(text: &str) -> String {
    let r = Study::parse(text, Path::new("bad.toml"))
        .and_then(|s| Model::new(&s).and_then(|m| runner::plans(&s, &m).map(|_| ())));
    match r {
        Ok(()) => panic!("study accepted but should have been rejected:\n{text}"),
        Err(e) => e.to_string(),
    }
}

fn base() -> String {
    common::stiff_direct_acting("1000", "200", "")
}

/// (what is changed, replace this, with this, the error must contain all of these)
const CASES: &[(&str, &str, &str, &[&str])] = &[
    ("unknown key", "mass_g = 60", "mass_g = 60\ncolour = 3", &["[valve] colour", "unknown key", "mass_g"]),
    ("negative mass", "mass_g = 60", "mass_g = -60", &["[valve] mass_g", "mass > 0", "-60"]),
    ("zero mass", "mass_g = 40", "mass_g = 0", &["[tappet] mass_g", "mass > 0"]),
    ("negative sd", "mass_g = 60", "mass_g = { mean = 60, sd = -1 }", &["[valve] mass_g", "`sd` must be ≥ 0"]),
    ("uniform min > max", "mass_g = 60", "mass_g = { min = 61, max = 59 }", &["[valve] mass_g", "min"]),
    ("normal crossing zero", "rate_n_per_mm = 30", "rate_n_per_mm = { mean = 30, sd = 10 }", &["[valve_spring] rate_n_per_mm", "truncate"]),
    ("unknown tolerance key", "mass_g = 60", "mass_g = { mean = 60, sigma = 1 }", &["[valve] mass_g", "sigma"]),
    ("text for a number", "mass_g = 60", "mass_g = \"heavy\"", &["[valve] mass_g", "got a string"]),
    ("NaN", "mass_g = 60", "mass_g = nan", &["[valve] mass_g", "finite"]),
    ("infinite", "mass_g = 60", "mass_g = inf", &["[valve] mass_g", "finite"]),
    ("tolerance on a drawing dimension", "base_radius_mm = 30", "base_radius_mm = { mean = 30, sd = 0.1 }", &["[cam] base_radius_mm", "fixed by the drawing"]),
    ("no speeds", "camshaft_rpm = 1000\n", "", &["[study]", "missing speeds"]),
    ("zero speed", "camshaft_rpm = 1000", "camshaft_rpm = [1000, 0]", &["[study] camshaft_rpm", "(0, 100000]"]),
    ("both speed keys", "camshaft_rpm = 1000", "camshaft_rpm = 1000\nengine_rpm = 2000", &["engine_rpm", "either"]),
    ("bad speed range", "camshaft_rpm = 1000", "camshaft_rpm = { from = 3000, to = 1000, step = 100 }", &["[study] camshaft_rpm", "to ≥ from"]),
    ("unknown topology", "topology = \"direct_acting\"", "topology = \"overhead_magic\"", &["[study] topology", "direct_acting, rocker_roller"]),
    ("missing section", "[seat]\nstiffness_n_per_mm = 1e5\ndamping_n_s_per_m = 520\n", "", &["[seat]", "missing section"]),
    ("unknown section", "[valve]", "[valves]\nmass_g = 1\n\n[valve]", &["[valves]", "unknown section"]),
    ("missing required key", "mass_g = 40\n", "", &["[tappet]", "missing required key `mass_g`"]),
    ("settling not less than revolutions", "settling_revolutions = 1", "settling_revolutions = 2", &["settling_revolutions", "less than revolutions"]),
    ("zero samples", "samples = 16", "samples = 0", &["[study] samples", "integer in [1"]),
    ("clearance larger than half the lift", "[valve]", "[lash]\nclearance_mm = 5\n\n[valve]", &["[lash] clearance_mm", "half the lift"]),
    ("lift beyond the base circle", "lift_mm = 8", "lift_mm = 70", &["[cam]", "lift"]),
    ("event longer than a revolution", "return_deg = 70", "return_deg = 300", &["[cam]", "360"]),
    ("undercut cam", "base_radius_mm = 30", "base_radius_mm = 5", &["[cam] base_radius_mm", "undercut"]),
    ("unknown cam law", "law = \"cycloidal\"", "law = \"harmonic\"", &["[cam] law", "cycloidal"]),
    ("table law without a file", "law = \"cycloidal\"", "law = \"table\"", &["[cam] law", "table_file"]),
    ("missing table file", "law = \"cycloidal\"", "law = \"table\"\ntable_file = \"nowhere.csv\"", &["[cam] table_file", "cannot read"]),
    ("unstable step", "settling_revolutions = 1", "settling_revolutions = 1\nstep_us = 50", &["[study] step_us", "unstable"]),
    ("syntax error", "mass_g = 60", "mass_g = = 60", &["bad.toml:", "(syntax)", "not valid TOML"]),
    ("bad backend", "seed = 7", "seed = 7\nbackend = \"fpga\"", &["[study] backend", "\"cpu\""]),
    ("criterion on an unknown metric", "[valve]", "[[criteria]]\nname = \"x\"\nmetric = \"valve_colour\"\nbelow = 1\n\n[valve]", &["criteria", "valve_colour", "cam_contact_force_max_n"]),
    ("probability limit outside (0, 1)", "[valve]", "[[criteria]]\nname = \"x\"\nevent = \"cam_contact_loss\"\nbelow = 2\n\n[valve]", &["[[criteria]] #1", "(0, 1)"]),
    ("criterion without a limit", "[valve]", "[[criteria]]\nname = \"x\"\nevent = \"cam_contact_loss\"\n\n[valve]", &["[[criteria]] #1", "below"]),
    ("criterion speed not in the study", "[valve]", "[[criteria]]\nname = \"x\"\nevent = \"cam_contact_loss\"\nbelow = 0.01\ncamshaft_rpm = 1234\n\n[valve]", &["camshaft_rpm", "1234"]),
    ("triangular out of order", "mass_g = 60", "mass_g = { min = 58, mode = 63, max = 62 }", &["[valve] mass_g", "triangular"]),
    ("cp without tol", "mass_g = 60", "mass_g = { mean = 60, sd = 1, cp = 1.33 }", &["[valve] mass_g", "`cp`"]),
    ("ramp height without duration", "return_deg = 70", "return_deg = 70\nopening_ramp_mm = 0.2", &["[cam] opening_ramp_mm", "opening_ramp_deg"]),
    ("poisson ratio out of range", "width_mm = 15", "width_mm = 15\npoisson_ratio = 0.7", &["[cam] poisson_ratio", "[0, 0.5]"]),
    ("confidence out of range", "seed = 7", "seed = 7\nconfidence = 1.5", &["[study] confidence", "(0.5, 1)"]),
];

#[test]
fn every_bad_study_is_rejected_with_its_key_and_what_was_expected() {
    assert!(CASES.len() >= 40, "the corpus keeps at least 40 cases");
    let mut failures = Vec::new();
    for (what, from, to, needles) in CASES {
        let text = base();
        assert!(
            text.contains(from),
            "case `{what}`: base text lacks `{from}`"
        );
        let bad = text.replacen(from, to, 1);
        let err = std::panic::catch_unwind(|| error_of(&bad));
        let key_line = to
            .lines()
            .next()
            .and_then(|first| bad.lines().position(|l| l.trim() == first.trim()));
        match err {
            Err(_) => failures.push(format!("{what}: accepted or panicked")),
            Ok(msg) => {
                for n in *needles {
                    if !msg.contains(n) {
                        failures.push(format!("{what}: `{msg}` lacks `{n}`"));
                    }
                }
                if !msg.starts_with("bad.toml") {
                    failures.push(format!("{what}: `{msg}` does not name the file"));
                }
                // Where the changed line is a key of the study, the error gives its line.
                if let (Some(i), true) = (key_line, !to.is_empty() && to.contains(" = ")) {
                    let line = format!("bad.toml:{}:", i + 1);
                    let named_key = to
                        .lines()
                        .next()
                        .unwrap_or("")
                        .split('=')
                        .next()
                        .unwrap_or("")
                        .trim();
                    if msg.contains(&format!("] {named_key}")) && !msg.starts_with(&line) {
                        failures.push(format!("{what}: `{msg}` lacks the line `{line}`"));
                    }
                }
            }
        }
    }
    assert!(
        failures.is_empty(),
        "{} case(s) wrong:\n{}",
        failures.len(),
        failures.join("\n")
    );
}

#[test]
fn errors_give_the_line_of_the_key() {
    let text = base().replacen("mass_g = 60", "mass_g = -60", 1);
    let line = text
        .lines()
        .position(|l| l.trim() == "mass_g = -60")
        .unwrap()
        + 1;
    let msg = error_of(&text);
    assert!(msg.starts_with(&format!("bad.toml:{line}: ")), "{msg}");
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
