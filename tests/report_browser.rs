//! The sign-off report in a real browser: headless Chromium (Debian's `chromium`, which
//! `.ci/run` installs) loads `report.html` of every shipped study from disk, renders it to
//! a screenshot (and the longest to PDF), and the DOM it built holds the verdict table. The screenshots
//! and PDFs are kept under `target/test-artifacts/` for a person to look at.
//!
//! Without Chromium the test prints why it skipped; with `CI=true` a missing Chromium fails.

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

const CHROMIUM: &str = "/usr/bin/chromium";

fn artifacts() -> PathBuf {
    // CARGO_TARGET_TMPDIR is <target>/tmp.
    let d = Path::new(env!("CARGO_TARGET_TMPDIR"))
        .parent()
        .expect("target dir")
        .join("test-artifacts");
    std::fs::create_dir_all(&d).unwrap();
    d
}

/// True when the run's study has no criteria (no verdict table, no card).
fn criteria_none(dir: &Path) -> bool {
    std::fs::read_to_string(dir.join("summary.json")).is_ok_and(|t| t.contains("\"criteria\": []"))
}

fn chromium(profile: &Path, args: &[String]) -> Output {
    // Bounded: a hung browser must not hang the test run.
    let mut c = if Path::new("/usr/bin/timeout").exists() {
        let mut c = Command::new("/usr/bin/timeout");
        c.args(["120", CHROMIUM]);
        c
    } else {
        Command::new(CHROMIUM)
    };
    c.args([
        "--headless",
        "--no-sandbox",
        "--disable-gpu",
        "--disable-quic",
        "--no-first-run",
        "--disable-background-networking",
        "--disable-component-update",
        "--disable-sync",
        "--hide-scrollbars",
    ])
    .arg(format!("--user-data-dir={}", profile.display()))
    .args(args)
    .output()
    .expect("chromium starts")
}

#[test]
fn report_renders_in_headless_chromium() {
    if !Path::new(CHROMIUM).exists() {
        let ci = std::env::var("CI").is_ok_and(|v| v == "true");
        assert!(
            !ci,
            "CI=true but {CHROMIUM} is missing: install Debian's chromium"
        );
        eprintln!("skipped: {CHROMIUM} not found (apt-get install chromium); set CI=true to make this a failure");
        return;
    }
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    let mut studies: Vec<PathBuf> = std::fs::read_dir(root.join("studies"))
        .unwrap()
        .filter_map(|e| e.ok().map(|e| e.path()))
        .filter(|p| p.extension().is_some_and(|e| e == "toml"))
        .collect();
    studies.sort();
    let art = artifacts();
    // Printing is checked on the longest report (most speeds): the others print alike.
    let print_index = studies
        .iter()
        .enumerate()
        .max_by_key(|(_, p)| std::fs::metadata(p).map(|m| m.len()).unwrap_or(0))
        .map(|(i, _)| i);
    for (index, study) in studies.into_iter().enumerate() {
        let name = study.file_stem().unwrap().to_string_lossy().to_string();
        let dir = Path::new(env!("CARGO_TARGET_TMPDIR"))
            .join("report-browser")
            .join(&name);
        std::fs::remove_dir_all(&dir).ok();
        let o = Command::new(env!("CARGO_BIN_EXE_valvetol"))
            .arg("run")
            .arg(&study)
            .arg("--out")
            .arg(&dir)
            .args(["--samples", "24", "--quiet", "--force", "--backend", "cpu"])
            .output()
            .unwrap();
        assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
        let report = dir.join("report.html").canonicalize().unwrap();
        let url = format!("file://{}", report.display());
        let profile = dir.join("chromium-profile");

        let png = art.join(format!("report-{name}.png"));
        std::fs::remove_file(&png).ok();
        let o = chromium(
            &profile,
            &[
                format!("--screenshot={}", png.display()),
                "--window-size=1280,4000".into(),
                url.clone(),
            ],
        );
        let log = String::from_utf8_lossy(&o.stderr).to_string();
        assert!(
            o.status.success(),
            "{name}: chromium --screenshot failed: {log}"
        );
        let size = std::fs::metadata(&png).map(|m| m.len()).unwrap_or(0);
        // A blank 1280×4000 PNG compresses to a few kB; a rendered page with charts is
        // hundreds of kB.
        assert!(
            size > 50_000,
            "{name}: screenshot is {size} bytes: nothing rendered?"
        );
        for bad in ["Failed to load resource", "net::ERR_", "Uncaught"] {
            assert!(!log.contains(bad), "{name}: browser reported {bad}: {log}");
        }

        let o = chromium(&profile, &["--dump-dom".into(), url.clone()]);
        assert!(o.status.success(), "{name}: chromium --dump-dom failed");
        let dom = String::from_utf8_lossy(&o.stdout);
        assert!(
            dom.contains("id=\"verdict-table\"") || criteria_none(&dir),
            "{name}: verdict table not in the DOM"
        );
        assert!(
            dom.contains("Overall verdict"),
            "{name}: overall verdict not in the DOM"
        );
        // The decision as the browser built it: one card per criterion of summary.json,
        // each with its verdict, deciding speed (both conventions) and deciding bound,
        // before any folded part.
        let summary: serde_json::Value =
            serde_json::from_str(&std::fs::read_to_string(dir.join("summary.json")).unwrap())
                .unwrap();
        let criteria = summary["criteria"].as_array().unwrap();
        let decision = &dom[dom
            .find("<section id=\"decision\"")
            .expect("decision section")..];
        let decision = &decision[..decision.find("</section>").unwrap()];
        let cards: Vec<&str> = decision.split("<article class=\"card ").skip(1).collect();
        assert_eq!(
            cards.len(),
            criteria.len(),
            "{name}: one card per criterion"
        );
        for (card, c) in cards.iter().zip(criteria) {
            let v = c["verdict"].as_str().unwrap();
            assert!(
                card.contains(&format!("data-verdict=\"{v}\"")),
                "{name}: card verdict {v}"
            );
            for needle in ["Deciding speed", "Deciding bound", "rpm camshaft ("] {
                assert!(card.contains(needle), "{name}: card lacks {needle}");
            }
        }
        assert!(
            dom.find("<section id=\"decision\"") < dom.find("<details class=\"fold\""),
            "{name}: the decision comes before the folded parts"
        );
        assert!(
            dom.matches("<svg").count() >= 10,
            "{name}: charts not in the DOM"
        );

        if Some(index) != print_index {
            std::fs::remove_dir_all(&profile).ok();
            eprintln!("{name}: screenshot {} ({size} bytes)", png.display());
            continue;
        }
        let pdf = art.join(format!("report-{name}.pdf"));
        std::fs::remove_file(&pdf).ok();
        let o = chromium(
            &profile,
            &[
                format!("--print-to-pdf={}", pdf.display()),
                "--no-pdf-header-footer".into(),
                url,
            ],
        );
        assert!(o.status.success(), "{name}: chromium --print-to-pdf failed");
        let pdf_bytes = std::fs::read(&pdf).unwrap_or_default();
        assert!(
            pdf_bytes.starts_with(b"%PDF") && pdf_bytes.len() > 50_000,
            "{name}: PDF"
        );
        std::fs::remove_dir_all(&profile).ok();
        eprintln!(
            "{name}: screenshot {} ({size} bytes), PDF {}",
            png.display(),
            pdf.display()
        );
    }
}
