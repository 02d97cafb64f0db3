//! Memory per variant and speed: a real `valvetol run` (a cheap study written here, one
//! speed, a short coarse grid) at two sample counts, its peak resident memory measured
//! by the kernel (`getrusage(RUSAGE_CHILDREN)`: the high-water mark, VmHWM, of the
//! largest child waited for).
//!
//! The bound: 1 000 000 variants × 8 speeds must fit in 8 GB on one machine, i.e. at most
//! 8e9 / 8e6 = 1000 bytes per variant and speed; the test asserts ≤ 1024. What a run
//! holds per variant and speed is its result (status and 36 f64 metrics), the variant's
//! draws (shared by its speeds) and the reports' table of `variants.csv` (every number
//! of every row); networks are set up a chunk at a time and dropped, the CSV text and the
//! spreadsheet are streamed to their files. The fixed cost (the binary, the histories,
//! the step check, a chunk of prepared variants) is the same at both sample counts and
//! cancels in the difference of the two peaks; with 40 000 variants between them the
//! allocator's page granularity and arena slack (a few MB at most) move the slope by a
//! few percent. (With 20 000 between them, repeated runs of one binary on a 2-core AMD
//! EPYC gave 956–1033 bytes; with 40 000, 968–975.) The slope cannot be below the metric
//! vectors alone (36 × 8 = 288 bytes),
//! which a measurement that missed the run's data would show.
//!
//! One test in this file: `RUSAGE_CHILDREN` is per process, and another test's child
//! would be counted too.

#![cfg(target_os = "linux")]

use std::path::Path;
use std::process::Command;

/// The peak resident memory of the largest child waited for so far, bytes.
fn children_peak_rss() -> f64 {
    // SAFETY: `getrusage` fills the struct it is given and reads nothing else.
    let mut u: libc::rusage = unsafe { std::mem::zeroed() };
    let rc = unsafe { libc::getrusage(libc::RUSAGE_CHILDREN, &mut u) };
    assert_eq!(rc, 0, "getrusage failed");
    // Linux reports ru_maxrss in KiB.
    u.ru_maxrss as f64 * 1024.0
}

/// A direct-acting train with soft contacts on a coarse explicit step (600 steps a
/// revolution, one revolution, no settling), four toleranced parameters: cheap to
/// integrate, so that the per-variant memory, not the time, is what the run is about.
const STUDY: &str = r#"
[study]
name = "memory check"
topology = "direct_acting"
samples = 16
seed = 7
camshaft_rpm = 1000
revolutions = 1
settling_revolutions = 0
step_us = 100
backend = "cpu"

[cam]
law = "cycloidal"
base_radius_mm = 30
lift_mm = 8
open_deg = 110
rise_deg = 70
return_deg = 70
width_mm = 15

[tappet]
mass_g = { nominal = 40, tol = 2 }
hold_force_n = 2

[cam_contact]
stiffness_n_per_mm = 3e3
damping_n_s_per_m = 50

[stem_contact]
stiffness_n_per_mm = 3e3
damping_n_s_per_m = 50

[valve]
mass_g = { nominal = 60, tol = 2 }

[valve_spring]
rate_n_per_mm = { nominal = 30, tol = 3 }
preload_n = { nominal = 250, tol = 10 }
damping_n_s_per_m = 0

[seat]
stiffness_n_per_mm = 3e3
damping_n_s_per_m = 90

[[criteria]]
name = "cam contact held"
metric = "cam_contact_loss_count"
below = 0.5
"#;

/// Runs the study with `samples` variants into `dir/out<samples>`; returns the row count
/// of its `variants.csv`.
fn run(dir: &Path, samples: u64) -> usize {
    let out = dir.join(format!("out{samples}"));
    let o = Command::new(env!("CARGO_BIN_EXE_valvetol"))
        .arg("run")
        .arg(dir.join("study.toml"))
        .arg("--out")
        .arg(&out)
        .arg("--samples")
        .arg(samples.to_string())
        .arg("--quiet")
        .env("RAYON_NUM_THREADS", "2")
        .output()
        .expect("valvetol runs");
    assert!(
        o.status.success(),
        "valvetol run failed: {}",
        String::from_utf8_lossy(&o.stderr)
    );
    let csv = std::fs::read_to_string(out.join("variants.csv")).expect("variants.csv");
    csv.lines().count() - 1
}

#[test]
fn a_run_holds_at_most_a_kilobyte_per_variant_and_speed() {
    let dir = std::env::temp_dir().join(format!("valvetol-memory-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    std::fs::write(dir.join("study.toml"), STUDY).unwrap();
    let (small, large) = (2_000u64, 42_000u64);
    assert_eq!(run(&dir, small), small as usize);
    let peak_small = children_peak_rss();
    assert_eq!(run(&dir, large), large as usize);
    let peak_large = children_peak_rss();
    std::fs::remove_dir_all(&dir).ok();
    let per_variant_speed = (peak_large - peak_small) / (large - small) as f64;

    // The estimate the run refuses by (`check_memory`), for the same study.
    let study = valvetol::study::Study::parse(STUDY, Path::new("study.toml")).unwrap();
    let model = valvetol::model::Model::new(&study).unwrap();
    let plans = valvetol::runner::plans(&study, &model).unwrap();
    let estimate =
        valvetol::runner::memory_estimate(&study, &model, &plans).per_variant_speed(16, 1);
    eprintln!(
        "peak resident memory {:.1} MB at {small} variants, {:.1} MB at {large}: {per_variant_speed:.0} bytes per variant and speed (estimate {estimate:.0})",
        peak_small / 1e6,
        peak_large / 1e6
    );
    assert!(
        per_variant_speed <= 1024.0,
        "{per_variant_speed:.0} bytes per variant and speed: 1e6 variants × 8 speeds would not fit in 8 GB"
    );
    assert!(
        per_variant_speed >= 288.0,
        "{per_variant_speed:.0} bytes per variant and speed is less than its 36 metrics: the measurement missed the run"
    );
    assert!(
        estimate <= 1024.0 && estimate >= per_variant_speed * 0.8,
        "the estimate ({estimate:.0} bytes) should cover what was measured ({per_variant_speed:.0}) within the allocator's slack, and stay within the bound"
    );
}
