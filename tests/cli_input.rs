//! Hostile input on the command line: every case runs the `valvetol` binary and asserts
//! its exit code and message. None may panic (exit 101) or abort (134): a bad argument
//! is a usage error (exit 64), a bad study or table an error naming it (exit 1), a
//! doubtful but possible request a warning.

mod common;

use std::path::{Path, PathBuf};
use std::process::{Command, Output, Stdio};
use std::time::{Duration, Instant};

const EXE: &str = env!("CARGO_BIN_EXE_valvetol");

/// A fresh scratch folder for one test.
fn scratch(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("valvetol_cli_input_{}_{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).expect("scratch folder");
    d
}

/// Writes the stiff test train (16 samples, 1000 rpm) with `extra` appended as
/// `study.toml` in `dir`.
fn write_study(dir: &Path, text: &str) -> PathBuf {
    let p = dir.join("study.toml");
    std::fs::write(&p, text).expect("study");
    p
}

/// Runs valvetol with `args`, killed after `limit` (a hang fails the test instead of
/// blocking it).
fn valvetol(args: &[&str], limit: Duration) -> Output {
    let mut child = Command::new(EXE)
        .args(args)
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .expect("valvetol");
    let start = Instant::now();
    loop {
        if child.try_wait().expect("wait").is_some() {
            return child.wait_with_output().expect("output");
        }
        if start.elapsed() > limit {
            let _ = child.kill();
            let o = child.wait_with_output().expect("output");
            panic!(
                "valvetol {args:?} still running after {limit:?}; stderr: {}",
                String::from_utf8_lossy(&o.stderr)
            );
        }
        std::thread::sleep(Duration::from_millis(20));
    }
}

/// Exit code and stderr, asserting the process neither panicked nor aborted.
fn code_and_stderr(args: &[&str]) -> (i32, String) {
    let o = valvetol(args, Duration::from_secs(120));
    let stderr = String::from_utf8_lossy(&o.stderr).to_string();
    let code = o.status.code().unwrap_or(-1);
    assert!(
        ![101, 134, -1].contains(&code),
        "valvetol {args:?} crashed (exit {code}): {stderr}"
    );
    assert!(
        !stderr.contains("panicked"),
        "valvetol {args:?} panicked: {stderr}"
    );
    (code, stderr)
}

fn assert_error(args: &[&str], code: i32, needles: &[&str]) -> String {
    let (c, stderr) = code_and_stderr(args);
    assert_eq!(c, code, "valvetol {args:?}: exit {c}, stderr: {stderr}");
    for n in needles {
        assert!(
            stderr.contains(n),
            "valvetol {args:?}: `{stderr}` lacks `{n}`"
        );
    }
    stderr
}

#[test]
fn trace_refuses_a_speed_that_is_not_a_positive_finite_rpm() {
    let dir = scratch("trace_speed");
    let study = write_study(&dir, &common::stiff_direct_acting("1000", "200", ""));
    let study = study.to_str().unwrap();
    let out = dir.join("trace");
    let out = out.to_str().unwrap();
    // 0 panicked on a capacity overflow, nan/inf/-5/1e9 wrote NaN or diverged traces.
    for speed in ["0", "nan", "inf", "-inf", "-5", "1e9"] {
        let e = assert_error(
            &[
                "trace",
                study,
                "--variant",
                "0",
                "--speed",
                speed,
                "--out",
                out,
            ],
            1,
            &["--speed", "expected a camshaft speed in (0, 100000] rpm"],
        );
        assert!(!e.contains("wrote"), "--speed {speed}: {e}");
    }
    // 0.001 rpm aborted on a 12 TB allocation: the grid is bounded before it is built.
    assert_error(
        &[
            "trace",
            study,
            "--variant",
            "0",
            "--speed",
            "0.001",
            "--out",
            out,
        ],
        1,
        &[
            "--speed 0.001",
            "steps per revolution",
            "more than the limit",
        ],
    );
    assert!(
        !Path::new(out).join("trace.csv").exists(),
        "a trace was written"
    );
    // Not a number at all: a usage error.
    assert_error(
        &[
            "trace",
            study,
            "--variant",
            "0",
            "--speed",
            "fast",
            "--out",
            out,
        ],
        64,
        &["--speed"],
    );
}

#[test]
fn trace_refuses_a_variant_beyond_the_study_and_warns_of_a_speed_it_lacks() {
    let dir = scratch("trace_variant");
    let study = write_study(&dir, &common::stiff_direct_acting("1000", "200", ""));
    let study = study.to_str().unwrap();
    let out = dir.join("trace");
    let out = out.to_str().unwrap();
    for v in ["16", "99999999999"] {
        assert_error(
            &["trace", study, "--variant", v, "--out", out],
            1,
            &[&format!("--variant {v}"), "variants 0 to 15", "16 samples"],
        );
    }
    // With --samples the range follows the run's count.
    assert_error(
        &[
            "trace",
            study,
            "--variant",
            "20",
            "--samples",
            "20",
            "--out",
            out,
        ],
        1,
        &["variants 0 to 19", "from --samples"],
    );
    // A speed the study does not run: traced, with a warning that says so.
    let (code, stderr) = code_and_stderr(&[
        "trace",
        study,
        "--variant",
        "15",
        "--speed",
        "1500",
        "--out",
        out,
    ]);
    assert_eq!(code, 0, "{stderr}");
    assert!(
        stderr.contains(
            "warning: --speed 1500: 1500 rpm camshaft (3000 rpm engine) is not one of the study's speeds (camshaft 1000 rpm = engine 2000 rpm)"
        ),
        "{stderr}"
    );
    // The same speed in engine rpm: the same warning, naming the flag given.
    let (code, stderr) = code_and_stderr(&[
        "trace",
        study,
        "--variant",
        "15",
        "--engine-rpm",
        "3000",
        "--out",
        out,
    ]);
    assert_eq!(code, 0, "{stderr}");
    assert!(
        stderr.contains("warning: --engine-rpm 3000: 1500 rpm camshaft (3000 rpm engine)"),
        "{stderr}"
    );
    // A study speed given in engine rpm (2 × 1000): no warning, and traced at 1000
    // camshaft rpm.
    let (code, stderr) = code_and_stderr(&[
        "trace",
        study,
        "--variant",
        "3",
        "--engine-rpm",
        "2000",
        "--out",
        out,
    ]);
    assert_eq!(code, 0, "{stderr}");
    assert!(!stderr.contains("warning"), "{stderr}");
    assert!(
        stderr.contains("tracing at 1000 rpm camshaft (2000 rpm engine)"),
        "{stderr}"
    );
    assert!(Path::new(out).join("trace.csv").exists());
    // One of its speeds: no warning.
    let (code, stderr) = code_and_stderr(&[
        "trace",
        study,
        "--variant",
        "3",
        "--speed",
        "1000",
        "--out",
        out,
    ]);
    assert_eq!(code, 0, "{stderr}");
    assert!(!stderr.contains("warning"), "{stderr}");
}

#[test]
fn samples_and_seed_on_the_command_line_follow_the_study_file_rules() {
    let dir = scratch("samples_seed");
    let study = write_study(&dir, &common::stiff_direct_acting("1000", "200", ""));
    let study = study.to_str().unwrap();
    let out = dir.join("run");
    let out = out.to_str().unwrap();
    // --samples 0 finished a 0-variant run; the file refuses samples = 0.
    for args in [
        vec![
            "run",
            study,
            "--out",
            out,
            "--samples",
            "0",
            "--backend",
            "cpu",
        ],
        vec![
            "trace",
            study,
            "--variant",
            "0",
            "--samples",
            "0",
            "--out",
            out,
        ],
    ] {
        assert_error(
            &args,
            64,
            &["--samples", "expected an integer in [1, 1000000000], got 0"],
        );
    }
    assert!(!Path::new(out).join("summary.json").exists());
    // --seed u64::MAX was accepted while the file caps seeds at i64::MAX: one cap, one
    // sentence, on the command line and in the file.
    let cap = "expected an integer in [0, 9223372036854775807], got ";
    for seed in [
        "18446744073709551615",
        "9223372036854775808",
        "99999999999999999999999",
    ] {
        assert_error(
            &[
                "run",
                study,
                "--out",
                out,
                "--seed",
                seed,
                "--backend",
                "cpu",
            ],
            64,
            &["--seed", &format!("{cap}{seed}")],
        );
    }
    assert_error(
        &["run", study, "--out", out, "--seed", "-1"],
        64,
        &["--seed", cap],
    );
    let in_file = common::stiff_direct_acting("1000", "200", "").replace("seed = 7", "seed = -1");
    let bad = write_study(&dir, &in_file);
    assert_error(&["check", bad.to_str().unwrap()], 1, &["[study] seed", cap]);
    let in_file = common::stiff_direct_acting("1000", "200", "")
        .replace("seed = 7", "seed = 18446744073709551615");
    let bad = write_study(&dir, &in_file);
    assert_error(&["check", bad.to_str().unwrap()], 1, &["[study] seed", cap]);
    // The largest seed is accepted on both sides.
    let ok = write_study(&dir, &common::stiff_direct_acting("1000", "200", ""));
    let (code, stderr) = code_and_stderr(&[
        "trace",
        ok.to_str().unwrap(),
        "--variant",
        "0",
        "--seed",
        "9223372036854775807",
        "--every",
        "100",
        "--out",
        out,
    ]);
    assert_eq!(code, 0, "{stderr}");
}

#[test]
fn usage_errors_exit_64_not_the_strict_verdict_code() {
    // Exit 2 is `--strict`'s FAIL/INCONCLUSIVE: a typo in the command must not read so.
    assert_error(&["run", "--no-such-option"], 64, &["--no-such-option"]);
    assert_error(&["no-such-command"], 64, &["no-such-command"]);
    assert_error(&["check"], 64, &["STUDY"]);
    assert_error(&["trace", "x.toml", "--out", "o"], 64, &["--variant"]);
    // Help and version are not errors; help documents the codes.
    let o = valvetol(&["--help"], Duration::from_secs(30));
    assert_eq!(o.status.code(), Some(0));
    let help = String::from_utf8_lossy(&o.stdout);
    for n in [
        "Exit codes",
        "1 invalid study",
        "2 with --strict",
        "64 usage error",
    ] {
        assert!(help.contains(n), "--help lacks `{n}`: {help}");
    }
    let o = valvetol(&["--version"], Duration::from_secs(30));
    assert_eq!(o.status.code(), Some(0));
}

#[test]
fn check_states_the_work_and_the_estimated_run_time() {
    let dir = scratch("estimate");
    let study = write_study(
        &dir,
        &common::stiff_direct_acting("[1000, 2000]", "200", ""),
    );
    let o = valvetol(&["check", study.to_str().unwrap()], Duration::from_secs(60));
    assert_eq!(
        o.status.code(),
        Some(0),
        "{}",
        String::from_utf8_lossy(&o.stderr)
    );
    let stdout = String::from_utf8_lossy(&o.stdout);
    let line = stdout
        .lines()
        .find(|l| l.starts_with("work: "))
        .unwrap_or_else(|| panic!("no work line: {stdout}"));
    assert!(
        line.contains("16 variants × 2 speed(s) × 2 revolutions"),
        "{line}"
    );
    assert!(
        line.contains("estimated run time on the CPU backend"),
        "{line}"
    );
    // The total is the sum over the speeds of steps × revolutions × variants: the plans
    // give the steps per revolution of each speed, and the printed total must match
    // them exactly (it is a count, printed to 4 significant digits).
    let s = valvetol::study::Study::load(&study).expect("study");
    let m = valvetol::model::Model::new(&s).expect("model");
    let plans = valvetol::runner::plans(&s, &m).expect("plans");
    let total: f64 = plans
        .iter()
        .map(|p| (p.steps_per_revolution * 2 * 16) as f64)
        .sum();
    let printed = line
        .split(" = ")
        .nth(1)
        .and_then(|r| r.split(' ').next())
        .and_then(|n| n.parse::<f64>().ok())
        .unwrap_or_else(|| panic!("no total in {line}"));
    assert!(
        (printed - total).abs() <= 5e-4 * total,
        "printed {printed} variant-steps, the plans give {total}"
    );
}

#[test]
fn special_and_oversized_files_are_refused_by_type_and_size() {
    let dir = scratch("files");
    // /dev/zero as the study file was read until memory ran out.
    if Path::new("/dev/zero").exists() {
        assert_error(
            &["check", "/dev/zero"],
            1,
            &["/dev/zero", "not a regular file"],
        );
        let text = common::stiff_direct_acting("1000", "200", "").replace(
            "law = \"cycloidal\"",
            "law = \"table\"\ntable_file = \"/dev/zero\"",
        );
        let s = write_study(&dir, &text);
        assert_error(
            &["check", s.to_str().unwrap()],
            1,
            &["[cam] table_file", "/dev/zero", "not a regular file"],
        );
    }
    // A FIFO would block the reader forever: refused from its type, before opening.
    let fifo = dir.join("lift.fifo");
    let made = Command::new("mkfifo")
        .arg(&fifo)
        .status()
        .is_ok_and(|s| s.success());
    if made {
        let text = common::stiff_direct_acting("1000", "200", "").replace(
            "law = \"cycloidal\"",
            "law = \"table\"\ntable_file = \"lift.fifo\"",
        );
        let s = write_study(&dir, &text);
        let o = valvetol(&["check", s.to_str().unwrap()], Duration::from_secs(30));
        assert_eq!(o.status.code(), Some(1));
        let e = String::from_utf8_lossy(&o.stderr);
        assert!(
            e.contains("lift.fifo") && e.contains("not a regular file"),
            "{e}"
        );
        let o = valvetol(&["check", fifo.to_str().unwrap()], Duration::from_secs(30));
        assert_eq!(o.status.code(), Some(1));
    }
    // A table larger than the cap: refused by size, naming the limit.
    let big = dir.join("big.csv");
    let row = "10.0, 1.0\n";
    let rows = (valvetol::study::MAX_TABLE_FILE_BYTES as usize) / row.len() + 10;
    std::fs::write(&big, row.repeat(rows)).expect("big table");
    let text = common::stiff_direct_acting("1000", "200", "").replace(
        "law = \"cycloidal\"",
        "law = \"table\"\ntable_file = \"big.csv\"",
    );
    let s = write_study(&dir, &text);
    assert_error(
        &["check", s.to_str().unwrap()],
        1,
        &[
            "[cam] table_file",
            "big.csv",
            "larger than the limit of 16 MiB",
        ],
    );
    // A folder as the study.
    assert_error(&["check", dir.to_str().unwrap()], 1, &["a folder"]);
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn a_table_path_resolves_against_the_study_folder_and_never_echoes_an_unrelated_file() {
    let dir = scratch("resolve");
    let sub = dir.join("studies");
    std::fs::create_dir_all(&sub).expect("sub");
    // Resolved against the study's folder, not the working directory.
    std::fs::write(sub.join("lift.csv"), "angle_deg, lift_mm\n0, 0\n").expect("csv");
    let text = common::stiff_direct_acting("1000", "200", "").replace(
        "law = \"cycloidal\"",
        "law = \"table\"\ntable_file = \"lift.csv\"",
    );
    let s = sub.join("study.toml");
    std::fs::write(&s, &text).expect("study");
    let e = assert_error(&["check", s.to_str().unwrap()], 1, &["[cam] table_file"]);
    let expected_path = sub.join("lift.csv").display().to_string();
    assert!(
        e.contains(&expected_path),
        "{e} does not name {expected_path}"
    );
    // /etc/passwd named as a table: its second line was echoed. Now at most one value,
    // cut to 24 characters, is quoted.
    let passwd = Path::new("/etc/passwd");
    if let Ok(content) = std::fs::read_to_string(passwd) {
        let depth = sub.components().count();
        let rel = format!("{}etc/passwd", "../".repeat(depth));
        let text = common::stiff_direct_acting("1000", "200", "").replace(
            "law = \"cycloidal\"",
            &format!("law = \"table\"\ntable_file = \"{rel}\""),
        );
        std::fs::write(&s, &text).expect("study");
        let e = assert_error(&["check", s.to_str().unwrap()], 1, &["[cam] table_file"]);
        for line in content.lines().skip(1).filter(|l| l.len() > 24) {
            assert!(!e.contains(line), "the error echoes `{line}`: {e}");
        }
        assert!(e.lines().count() == 1, "one error line expected: {e}");
    }
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn a_study_with_several_errors_prints_each_on_its_own_line() {
    let dir = scratch("several");
    let text = common::stiff_direct_acting("[1000, 1000]", "-200", "")
        .replace("name = \"test train\"", "name = \"\"")
        .replace("[valve]\nmass_g = 60", "[valve]\nmass_gram = 60");
    let s = write_study(&dir, &text);
    let e = assert_error(
        &["check", s.to_str().unwrap()],
        1,
        &[
            "[study] name",
            "[study] camshaft_rpm",
            "[valve] mass_gram",
            "did you mean `mass_g`?",
            "missing required key `mass_g`",
            "[valve_spring] preload_n",
        ],
    );
    let lines: Vec<&str> = e.lines().collect();
    assert_eq!(lines.len(), 5, "five errors, one line each: {e}");
    assert!(lines.iter().all(|l| l.starts_with("error: ")), "{e}");
    // In file order: the line numbers never go back.
    let numbers: Vec<usize> = lines
        .iter()
        .filter_map(|l| l.split(':').nth(2).and_then(|n| n.parse().ok()))
        .collect();
    assert_eq!(numbers.len(), 5, "every error names its line: {e}");
    assert!(numbers.windows(2).all(|w| w[0] <= w[1]), "{numbers:?}");
}
