//! Interruption at any moment: a run stopped by SIGINT, SIGTERM or SIGKILL at points
//! spread over its phases — integration, the analysis and history recording, the writing
//! of the outputs —
//! resumes with `--resume` to the `variants.csv` of an uninterrupted run byte for byte,
//! with every report and `traces/index.json` written; SIGINT and SIGTERM stop it with
//! exit 130 / 143 and print the command that resumes it, also where the shell started it
//! with SIGINT ignored (a background job); and a second process on a live run's folder is
//! refused, naming the live one.

mod common;

use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant};

const EXE: &str = env!("CARGO_BIN_EXE_valvetol");

fn scratch(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("valvetol_interrupt_{name}_{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).expect("scratch folder");
    d
}

/// 48 variants at two speeds in chunks of 8: six chunks of a few tenths of a second each
/// on two cores, then the histories recorded at both speeds and the reports rendered.
const SAMPLES: usize = 48;
const CHUNK: usize = 8;

fn study(dir: &Path) -> PathBuf {
    let criterion =
        "\n[[criteria]]\nname = \"no contact loss\"\nevent = \"cam_contact_loss\"\nbelow = 0.2\n";
    let text =
        common::stiff_direct_acting("[1000, 2000]", "{ nominal = 200, tol = 10 }", criterion)
            .replacen("samples = 16", &format!("samples = {SAMPLES}"), 1);
    let p = dir.join("study.toml");
    std::fs::write(&p, text).expect("study file");
    p
}

fn run_args(study: &Path, out: &Path, extra: &[&str]) -> Vec<String> {
    common::cpu_run_args(study, out, CHUNK, extra)
}

fn spawn(args: &[String]) -> Child {
    Command::new(EXE)
        .args(args)
        .stdout(Stdio::null())
        .stderr(Stdio::piped())
        .spawn()
        .expect("valvetol")
}

fn signal(child: &Child, name: &str) {
    let ok = Command::new("kill")
        .args([format!("-{name}"), child.id().to_string()])
        .status()
        .expect("kill")
        .success();
    assert!(ok, "kill -{name}");
}

/// When, from its start, an uninterrupted run reached each phase: its first chunk, the
/// start of the writing (`variants.csv` written, after the analysis and the histories),
/// the start of the reports (`traces/index.json` written) and its end.
#[derive(Debug)]
struct Phases {
    first_chunk: f64,
    traces: f64,
    reports: f64,
    end: f64,
}

fn timed_run(args: &[String], out: &Path) -> Phases {
    let mut child = spawn(args);
    let t0 = Instant::now();
    let (mut first_chunk, mut traces, mut reports) = (None, None, None);
    let seen = |p: &Path, at: &mut Option<f64>| {
        if at.is_none() && p.exists() {
            *at = Some(t0.elapsed().as_secs_f64());
        }
    };
    loop {
        let chunk = std::fs::read_dir(out.join("partial")).is_ok_and(|d| {
            d.flatten()
                .any(|e| e.file_name().to_string_lossy().ends_with(".bin"))
        });
        if chunk && first_chunk.is_none() {
            first_chunk = Some(t0.elapsed().as_secs_f64());
        }
        seen(&out.join("variants.csv"), &mut traces);
        seen(&out.join("traces/index.json"), &mut reports);
        if child.try_wait().expect("wait").is_some() {
            break;
        }
        assert!(t0.elapsed() < Duration::from_secs(300), "the run hangs");
        std::thread::sleep(Duration::from_millis(2));
    }
    let end = t0.elapsed().as_secs_f64();
    let o = child.wait_with_output().expect("output");
    assert_eq!(
        o.status.code(),
        Some(0),
        "{}",
        String::from_utf8_lossy(&o.stderr)
    );
    Phases {
        first_chunk: first_chunk.expect("a chunk was written"),
        traces: traces.expect("variants.csv was written"),
        reports: reports.expect("traces/index.json was written"),
        end,
    }
}

fn finish(args: &[String]) -> String {
    let o = Command::new(EXE).args(args).output().expect("valvetol");
    let stderr = String::from_utf8_lossy(&o.stderr).to_string();
    assert_eq!(o.status.code(), Some(0), "{args:?}: {stderr}");
    stderr
}

/// The finished outputs a report needs, besides variants.csv.
const FINISHED: [&str; 5] = [
    "summary.json",
    "report.html",
    "summary.md",
    "criteria.xml",
    "traces/index.json",
];

#[test]
fn a_run_stopped_in_any_phase_resumes_to_the_uninterrupted_results() {
    let dir = scratch("phases");
    let study = study(&dir);
    let whole = dir.join("whole");
    let p = timed_run(&run_args(&study, &whole, &[]), &whole);
    eprintln!("phases of an uninterrupted run: {p:?}");
    let reference = std::fs::read(whole.join("variants.csv")).expect("variants.csv");
    for f in FINISHED {
        assert!(whole.join(f).exists(), "the uninterrupted run lacks {f}");
    }

    // Delays derived from the timed run so that each lands inside a phase: mid-way
    // through the integration, in the analysis and the recording of the histories (which
    // end where variants.csv appears), and spread over the writing of the outputs (from
    // variants.csv to the end: a short window, so four stops are placed in it). Each phase
    // is hit by a catchable and by an uncatchable signal.
    // The folder is written in its order: variants.csv, then traces/, then the rest.
    assert!(
        p.first_chunk <= p.traces && p.traces <= p.reports && p.reports <= p.end,
        "phases out of order: {p:?}"
    );
    let mid_integration = 0.5 * (p.first_chunk + p.traces);
    let in_histories = p.traces - 0.15 * (p.traces - p.first_chunk);
    // The writing stops are timed from the moment this run's variants.csv appears, not
    // from its start: the phases before it vary between runs by more than the whole
    // writing window on a loaded machine, and a stop timed from the start then missed it.
    let writing = |f: f64| -(f * (p.end - p.traces)) - 1e-9;
    let cases = [
        (mid_integration, "INT"),
        (mid_integration, "KILL"),
        (in_histories, "TERM"),
        (writing(0.0), "KILL"),
        (writing(0.2), "INT"),
        (writing(0.4), "TERM"),
        (writing(0.6), "KILL"),
    ];
    let mut stopped_in_writing = 0;
    for (k, (delay, sig)) in cases.iter().enumerate() {
        let out = dir.join(format!("cut{k}"));
        let args = run_args(&study, &out, &[]);
        let mut child = spawn(&args);
        let delay = if *delay >= 0.0 {
            std::thread::sleep(Duration::from_secs_f64(*delay));
            *delay
        } else {
            // Negative: that long after variants.csv appears (or the run ends first).
            let t0 = Instant::now();
            while !out.join("variants.csv").exists() && child.try_wait().expect("wait").is_none() {
                assert!(t0.elapsed() < Duration::from_secs(300), "the run hangs");
                std::thread::sleep(Duration::from_millis(1));
            }
            std::thread::sleep(Duration::from_secs_f64(-*delay));
            t0.elapsed().as_secs_f64()
        };
        let delay = &delay;
        signal(&child, sig);
        let t = Instant::now();
        let status = child.wait().expect("wait");
        let mut stderr = String::new();
        std::io::Read::read_to_string(child.stderr.as_mut().expect("stderr"), &mut stderr).ok();
        let ctx = format!("SIG{sig} after {delay:.2} s");
        if status.code() == Some(0) {
            // The run ended before the signal came: nothing to resume.
            eprintln!("{ctx}: the run had already finished");
            assert_eq!(std::fs::read(out.join("variants.csv")).unwrap(), reference);
            continue;
        }
        match *sig {
            // A catchable signal: the run stops at its next chunk or file, within the
            // time one chunk or one history takes (well under 10 s here), says how to
            // resume and exits 128 + the signal number.
            // A signal after the run has written its last output and cleared partial/
            // comes outside its graceful section, where the default action ends the
            // process (`valvetol::interrupt`'s contract): a finished folder, checked below.
            "INT" | "TERM"
                if status.code().is_none()
                    && out.join("summary.json").exists()
                    && !out.join("partial").exists() =>
            {
                eprintln!("{ctx}: came after the run had finished writing");
            }
            "INT" | "TERM" => {
                let code = if *sig == "INT" { 130 } else { 143 };
                assert_eq!(status.code(), Some(code), "{ctx}: {stderr}");
                assert!(t.elapsed() < Duration::from_secs(10), "{ctx}: slow to stop");
                let expected = format!("resume with: {EXE} {} --resume", args.join(" "));
                assert!(
                    stderr.contains(&expected),
                    "{ctx}: expected {expected:?} in {stderr}"
                );
            }
            // SIGKILL ends the process at once.
            _ => assert_eq!(status.code(), None, "{ctx}"),
        }
        // summary.json is the run's last output, renamed into place after every other
        // file: a stop after that rename (and before partial/ is cleared) leaves a
        // complete folder, which is a finished run, not a half-written one.
        if out.join("summary.json").exists() {
            for f in FINISHED {
                assert!(out.join(f).exists(), "{ctx}: summary.json but no {f}");
            }
            assert!(
                std::fs::read(out.join("variants.csv")).unwrap() == reference,
                "{ctx}: a folder with summary.json holds other results"
            );
            eprintln!("{ctx}: stopped after the last output was in place");
            continue;
        }
        // Stopped: never a folder that looks finished, and the chunks are kept.
        assert!(out.join("partial").is_dir(), "{ctx}: partial/ removed");
        if out.join("variants.csv").exists() {
            stopped_in_writing += 1;
        }
        let note = finish(&run_args(&study, &out, &["--resume"]));
        assert!(
            std::fs::read(out.join("variants.csv")).unwrap() == reference,
            "{ctx}: the resumed variants.csv differs from the uninterrupted run's ({note})"
        );
        for f in FINISHED {
            assert!(out.join(f).exists(), "{ctx}: the resumed run lacks {f}");
        }
        assert!(!out.join("partial").exists(), "{ctx}: partial/ left");
        // And the folder is a valid run for `valvetol report`.
        finish(&["report".to_string(), out.display().to_string()]);
    }
    // At least one stop landed while the outputs were written (the window): four
    // stops were placed there, timed from variants.csv's appearance in their own run, so
    // only a writing phase far shorter than the timed run's could let all four miss it.
    assert!(
        stopped_in_writing >= 1,
        "no stop landed in the writing phase; phases {p:?}"
    );
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn sigint_stops_a_background_run_that_inherited_sigint_ignored() {
    // A shell starts a background job with SIGINT ignored; `trap '' INT` does the same
    // here and `exec` keeps that disposition for valvetol, which must take SIGINT back.
    let dir = scratch("background");
    let study = study(&dir);
    let out = dir.join("out");
    let args = run_args(&study, &out, &[]);
    let quoted: Vec<String> = args.iter().map(|a| format!("'{a}'")).collect();
    let mut child = Command::new("sh")
        .arg("-c")
        .arg(format!("trap '' INT; exec '{EXE}' {}", quoted.join(" ")))
        .stdout(Stdio::null())
        .stderr(Stdio::piped())
        .spawn()
        .expect("sh");
    let t0 = Instant::now();
    while !out.join("partial").join("manifest.json").exists() {
        assert!(
            t0.elapsed() < Duration::from_secs(60),
            "the run did not start"
        );
        std::thread::sleep(Duration::from_millis(5));
    }
    signal(&child, "INT");
    let status = child.wait().expect("wait");
    let mut stderr = String::new();
    std::io::Read::read_to_string(child.stderr.as_mut().expect("stderr"), &mut stderr).ok();
    assert_eq!(status.code(), Some(130), "{stderr}");
    assert!(
        stderr.contains("SIGINT") && stderr.contains("--resume"),
        "{stderr}"
    );
    finish(&run_args(&study, &out, &["--resume"]));
    assert!(out.join("summary.json").exists());
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn a_live_run_holds_its_folder() {
    let dir = scratch("lock");
    let study = study(&dir);
    let out = dir.join("out");
    let args = run_args(&study, &out, &[]);
    let mut live = spawn(&args);
    let t0 = Instant::now();
    while !out.join("partial").join("manifest.json").exists() {
        assert!(
            t0.elapsed() < Duration::from_secs(60),
            "the run did not start"
        );
        std::thread::sleep(Duration::from_millis(5));
    }
    // A --resume and a plain run of the same folder while it is live: both refused with
    // exit 1, naming the live process, and neither calls the live run interrupted.
    for extra in [&["--resume"][..], &[][..], &["--force"][..]] {
        let o = Command::new(EXE)
            .args(run_args(&study, &out, extra))
            .output()
            .expect("valvetol");
        let stderr = String::from_utf8_lossy(&o.stderr);
        assert_eq!(o.status.code(), Some(1), "{extra:?}: {stderr}");
        assert!(
            stderr.contains("in use by another valvetol process")
                && stderr.contains(&format!("process {}", live.id())),
            "{extra:?}: {stderr}"
        );
        assert!(!stderr.contains("interrupted"), "{extra:?}: {stderr}");
    }
    let status = live.wait().expect("wait");
    assert_eq!(status.code(), Some(0), "the live run was disturbed");
    // Once it ended the folder is free again (a finished run: --force reruns it).
    finish(&run_args(&study, &out, &["--force", "--samples", "8"]));
    let _ = std::fs::remove_dir_all(&dir);
}
