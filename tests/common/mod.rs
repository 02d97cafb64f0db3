//! Shared helpers for the integration tests: small study texts built in code.
#![allow(dead_code)]

use std::path::Path;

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
