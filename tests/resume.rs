//! Interruption and resumption: a real run killed mid-way (SIGTERM, then SIGKILL) keeps
//! the chunks it finished in `DIR/partial/`, and `valvetol run … --resume` ends with the
//! same `variants.csv` (byte for byte), the same `summary.json` (except the run time, the
//! finish date and the command line) and the same traces as an uninterrupted run.

mod common;

use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

const EXE: &str = env!("CARGO_BIN_EXE_valvetol");

/// A scratch folder for one test.
fn scratch(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("valvetol_resume_{name}_{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).expect("scratch folder");
    d
}

/// Variants of the test study, per chunk, and so its chunks.
const SAMPLES: usize = 96;
const CHUNK: usize = 16;
const CHUNKS: usize = SAMPLES / CHUNK;

/// [`SAMPLES`] variants at two speeds with a scattered preload: chunks of [`CHUNK`]
/// take a few tenths of a second each on two cores.
fn study(dir: &Path) -> PathBuf {
    let text = common::stiff_direct_acting("[1000, 2000]", "{ nominal = 200, tol = 10 }", "")
        .replacen("samples = 16", &format!("samples = {SAMPLES}"), 1);
    let p = dir.join("study.toml");
    std::fs::write(&p, text).expect("study file");
    p
}

fn run_args(study: &Path, out: &Path, extra: &[&str]) -> Vec<String> {
    common::cpu_run_args(study, out, CHUNK, extra)
}

fn chunks(out: &Path) -> usize {
    std::fs::read_dir(out.join("partial")).map_or(0, |d| {
        d.filter_map(Result::ok)
            .filter(|e| {
                let n = e.file_name().to_string_lossy().to_string();
                n.starts_with("chunk_") && n.ends_with(".bin")
            })
            .count()
    })
}

/// Starts a run and stops it (`signal`: "TERM" or "KILL") as soon as `more_than` chunk
/// files exist; returns the chunk count left.
fn interrupt(args: &[String], out: &Path, more_than: usize, signal: &str) -> usize {
    let mut child = Command::new(EXE)
        .args(args)
        .stdout(Stdio::null())
        .stderr(Stdio::null())
        .spawn()
        .expect("valvetol");
    let t0 = Instant::now();
    while chunks(out) <= more_than {
        assert!(
            child.try_wait().expect("wait").is_none(),
            "the run ended before it could be interrupted"
        );
        assert!(t0.elapsed() < Duration::from_secs(120), "no chunk written");
        std::thread::sleep(Duration::from_millis(1));
    }
    let status = Command::new("kill")
        .args([format!("-{signal}"), child.id().to_string()])
        .status()
        .expect("kill");
    assert!(status.success());
    let exit = child.wait().expect("wait");
    assert!(!exit.success(), "the run was not stopped by SIG{signal}");
    assert!(
        !out.join("summary.json").exists(),
        "an interrupted run left a summary.json"
    );
    chunks(out)
}

fn finish(args: &[String]) -> String {
    let o = Command::new(EXE).args(args).output().expect("valvetol");
    let stderr = String::from_utf8_lossy(&o.stderr).to_string();
    assert_eq!(o.status.code(), Some(0), "{args:?}: {stderr}");
    stderr
}

/// summary.json without the fields that differ between any two runs.
fn summary_without_run_fields(dir: &Path) -> serde_json::Value {
    let text = std::fs::read_to_string(dir.join("summary.json")).expect("summary.json");
    let mut v: serde_json::Value = serde_json::from_str(&text).expect("json");
    let o = v.as_object_mut().expect("object");
    for k in ["run_time_s", "finished_at_utc", "command"] {
        assert!(o.remove(k).is_some(), "summary.json lacks {k}");
    }
    v
}

fn files_under(dir: &Path) -> Vec<(PathBuf, Vec<u8>)> {
    let mut out = Vec::new();
    let mut stack = vec![dir.to_path_buf()];
    while let Some(d) = stack.pop() {
        for e in std::fs::read_dir(&d).expect("folder") {
            let p = e.expect("entry").path();
            if p.is_dir() {
                stack.push(p);
            } else {
                let rel = p.strip_prefix(dir).expect("under").to_path_buf();
                out.push((rel, std::fs::read(&p).expect("file")));
            }
        }
    }
    out.sort();
    out
}

#[test]
fn a_killed_run_resumes_to_the_results_of_an_uninterrupted_run() {
    let dir = scratch("kill");
    let study = study(&dir);
    let (whole, cut) = (dir.join("whole"), dir.join("cut"));

    let t0 = Instant::now();
    finish(&run_args(&study, &whole, &[]));
    eprintln!("uninterrupted run: {:.1} s", t0.elapsed().as_secs_f64());
    assert!(
        !whole.join("partial").exists(),
        "partial/ left after a finished run"
    );

    // SIGTERM after the first chunk, SIGKILL after at least one more.
    let first = interrupt(&run_args(&study, &cut, &[]), &cut, 0, "TERM");
    assert!((1..CHUNKS).contains(&first), "{first} chunks after SIGTERM");
    // Without --resume the folder is not silently started over.
    let o = Command::new(EXE)
        .args(run_args(&study, &cut, &[]))
        .output()
        .expect("valvetol");
    let stderr = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(1), "{stderr}");
    assert!(stderr.contains("--resume"), "{stderr}");
    let second = interrupt(&run_args(&study, &cut, &["--resume"]), &cut, first, "KILL");
    assert!(
        second > first && second < CHUNKS,
        "{first} then {second} chunks"
    );

    let note = finish(&run_args(&study, &cut, &["--resume"]));
    assert!(
        note.contains(&format!(
            "resumed: {} of {SAMPLES} variants",
            CHUNK * second
        )),
        "{note}"
    );
    assert!(
        !cut.join("partial").exists(),
        "partial/ left after the resumed run"
    );

    assert!(
        std::fs::read(whole.join("variants.csv")).expect("csv")
            == std::fs::read(cut.join("variants.csv")).expect("csv"),
        "variants.csv differs between the uninterrupted and the resumed run"
    );
    assert_eq!(
        summary_without_run_fields(&whole),
        summary_without_run_fields(&cut),
        "summary.json differs"
    );
    let (a, b) = (
        files_under(&whole.join("traces")),
        files_under(&cut.join("traces")),
    );
    assert_eq!(a.len(), b.len(), "traces/ differ in their files");
    for ((pa, ba), (pb, bb)) in a.iter().zip(&b) {
        assert_eq!(pa, pb);
        assert!(ba == bb, "traces/{} differs", pa.display());
    }
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn a_resume_with_a_changed_study_is_refused() {
    let dir = scratch("changed");
    let study = study(&dir);
    let out = dir.join("out");
    interrupt(&run_args(&study, &out, &[]), &out, 0, "KILL");
    for extra in [
        &["--resume", "--seed", "8"][..],
        &["--resume", "--samples", "150"][..],
    ] {
        let o = Command::new(EXE)
            .args(run_args(&study, &out, extra))
            .output()
            .expect("valvetol");
        let stderr = String::from_utf8_lossy(&o.stderr);
        assert_eq!(o.status.code(), Some(1), "{extra:?}: {stderr}");
        assert!(
            stderr.contains("cannot resume") && stderr.contains("different run"),
            "{extra:?}: {stderr}"
        );
    }
    // The chunks are kept, and --force starts over.
    assert!(chunks(&out) >= 1);
    finish(&run_args(&study, &out, &["--force", "--samples", "16"]));
    assert!(out.join("summary.json").exists() && !out.join("partial").exists());
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn checkpointed_and_plain_runs_give_identical_results_in_memory() {
    // The library path: chunked with a checkpoint (including a resume from every chunk)
    // equals the unchunked run bit for bit.
    use valvetol::runner::{self, Backend, Checkpoint};
    let text = common::stiff_direct_acting("[1000, 2000]", "{ nominal = 200, tol = 10 }", "")
        .replacen("samples = 16", "samples = 40", 1);
    let s = common::parse(&text);
    let plain = runner::run_on(s.clone(), &Backend::Cpu, &|_, _| {}).expect("run");
    let dir = scratch("memory").join("partial");
    let mut ck = Checkpoint {
        dir: dir.clone(),
        resume: false,
        chunk_variants: Some(16),
    };
    let chunked = runner::run_checkpointed(s.clone(), &Backend::Cpu, &|_, _| {}, Some(&ck))
        .expect("chunked run");
    assert_eq!(
        chunks(dir.parent().unwrap()),
        3,
        "40 variants in chunks of 16"
    );
    ck.resume = true;
    let resumed =
        runner::run_checkpointed(s, &Backend::Cpu, &|_, _| {}, Some(&ck)).expect("resumed run");
    assert_eq!(resumed.resumed_variants, 40);
    for other in [&chunked, &resumed] {
        for (a, b) in plain.results.iter().zip(&other.results) {
            for (x, y) in a.iter().zip(b) {
                assert_eq!(x.status, y.status);
                let bits = |v: &[f64]| v.iter().map(|f| f.to_bits()).collect::<Vec<_>>();
                assert_eq!(bits(&x.metrics), bits(&y.metrics));
            }
        }
    }
    runner::discard_checkpoint(&dir).expect("discard");
    let _ = std::fs::remove_dir_all(dir.parent().unwrap());
}
