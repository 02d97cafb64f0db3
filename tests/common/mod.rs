//! Shared helpers for the integration tests: small study texts built in code.
#![allow(dead_code)]

use std::path::Path;

use valvetol::integrate::gpu::GpuContext;
use valvetol::model::Model;
use valvetol::runner::{self, RunOutput};
use valvetol::study::Study;

/// A direct-acting train with stiff contacts, no clearance and no ramps: a cycloidal
/// 8 mm cam over 70° + 70°, spring 30 N/mm with `preload`, tappet 40 g, valve 60 g.
/// The contacts are stiff (1e9 N/m) and well damped (ζ ≈ 0.25): the cycloidal law's jerk
/// jumps (event ends, nose) excite the train's ~20 kHz mode, and with light damping that
/// ringing (±15 N at 3000 rpm with 400 N·s/m) would blur the quasi-static threshold these
/// tests compare against. The spring is undamped so that its force is the quasi-static
/// `F0 + k·lift` (2 N·s/m would take ~5 N off it while the valve closes at 2.4 m/s).
/// `extra` is appended (sections may be overridden by writing them there instead).
pub fn stiff_direct_acting(camshaft_rpm: &str, preload: &str, extra: &str) -> String {
    format!(
        r#"
[study]
name = "test train"
topology = "direct_acting"
samples = 16
seed = 7
camshaft_rpm = {camshaft_rpm}
revolutions = 2
settling_revolutions = 1

[cam]
law = "cycloidal"
base_radius_mm = 30
lift_mm = 8
open_deg = 110
rise_deg = 70
return_deg = 70
width_mm = 15

[tappet]
mass_g = 40
hold_force_n = 2

[cam_contact]
stiffness_n_per_mm = 1e6
damping_n_s_per_m = 3000

[stem_contact]
stiffness_n_per_mm = 1e6
damping_n_s_per_m = 3000

[valve]
mass_g = 60

[valve_spring]
rate_n_per_mm = 30
preload_n = {preload}
damping_n_s_per_m = 0

[seat]
stiffness_n_per_mm = 1e5
damping_n_s_per_m = 520
{extra}
"#
    )
}

/// Parses study text as if it were `name` in the current folder.
pub fn parse(text: &str) -> Study {
    Study::parse(text, Path::new("test.toml")).unwrap_or_else(|e| panic!("test study invalid: {e}"))
}

/// Runs study text on the CPU backend.
pub fn run(text: &str) -> RunOutput {
    let s = parse(text);
    let _ = Model::new(&s).unwrap_or_else(|e| panic!("model: {e}"));
    runner::run(s, &|_, _| {}).unwrap_or_else(|e| panic!("run: {e}"))
}

/// Quasi-static critical preload (N) of the `stiff_direct_acting` train at camshaft
/// `rpm`: the follower jumps iff the preload is below the largest, over the
/// deceleration, of `m_eff ω² (−h'') + H − k h` (cycloidal closed form; tests/probability.rs).
pub fn critical_preload(rpm: f64) -> f64 {
    use std::f64::consts::PI;
    let w = rpm * 2.0 * PI / 60.0;
    let (lift, beta, k, hold, m_eff) = (8e-3, 70f64.to_radians(), 30e3, 2.0, 0.100);
    let mut f_crit = f64::NEG_INFINITY;
    for i in 1..20000 {
        let u = i as f64 / 20000.0;
        let h = lift * (u - (2.0 * PI * u).sin() / (2.0 * PI));
        let h2 = 2.0 * PI * lift / (beta * beta) * (2.0 * PI * u).sin();
        if h2 < 0.0 {
            f_crit = f_crit.max(m_eff * w * w * -h2 + hold - k * h);
        }
    }
    f_crit
}

/// The camshaft speed (rpm, rounded) at which a 150 N preload is critical, by bisection,
/// and the critical preload at that rounded speed.
pub fn critical_speed() -> (f64, f64) {
    let (mut lo, mut hi) = (500.0, 20000.0);
    for _ in 0..60 {
        let mid = 0.5 * (lo + hi);
        if critical_preload(mid) < 150.0 {
            lo = mid;
        } else {
            hi = mid;
        }
    }
    let rpm = (0.5 * (lo + hi)).round();
    (rpm, critical_preload(rpm))
}

/// The arguments of `valvetol run STUDY --out OUT --quiet --backend cpu
/// --chunk-variants CHUNK`, then `extra`.
pub fn cpu_run_args(study: &Path, out: &Path, chunk: usize, extra: &[&str]) -> Vec<String> {
    let mut a = vec![
        "run".to_string(),
        study.display().to_string(),
        "--out".into(),
        out.display().to_string(),
        "--quiet".into(),
        "--backend".into(),
        "cpu".into(),
        "--chunk-variants".into(),
        chunk.to_string(),
    ];
    a.extend(extra.iter().map(|s| s.to_string()));
    a
}

/// The wgpu adapter the GPU tests run on. With `CI=true` a missing adapter fails the test
/// (CI installs lavapipe); otherwise it prints why the test skips and returns `None`.
pub fn gpu_context() -> Option<GpuContext> {
    match GpuContext::new() {
        Ok(c) => {
            eprintln!("GPU adapter: {}", c.describe());
            Some(c)
        }
        Err(e) => {
            assert!(
                std::env::var("CI").map_or(true, |v| v != "true"),
                "CI=true and no GPU adapter: {e}"
            );
            eprintln!("skipping: {e}");
            None
        }
    }
}

/// The times (s from the table's start) of the excitation-table points of `plan`:
/// `2·SUBSTEPS` a step, the layout `Excitation::step_points` and `step_detail` read.
/// For tests that tabulate a cam of their own.
pub fn table_times(plan: &valvetol::integrate::plan::SpeedPlan) -> impl Iterator<Item = f64> {
    let per_step = 2 * valvetol::integrate::plan::SUBSTEPS;
    let step = plan.step;
    (0..=per_step * plan.steps_per_revolution).map(move |k| k as f64 * step / per_step as f64)
}
