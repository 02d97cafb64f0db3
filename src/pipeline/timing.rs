//! Phase times of a command on stderr, for measuring where a run's fixed cost goes.
//!
//! Contract: with `VALVETOL_TIMING=1` in the environment, each [`Phase`] prints one line
//! `timing: NAME S s` to stderr when it ends (is dropped), S its wall time in seconds;
//! without it a phase costs one cached environment look-up and prints nothing. The
//! lines are for a person measuring (README, "Performance"); nothing reads them back.

use std::time::Instant;

/// Whether `VALVETOL_TIMING` asks for phase times (read once per process).
pub fn enabled() -> bool {
    static ON: std::sync::OnceLock<bool> = std::sync::OnceLock::new();
    *ON.get_or_init(|| std::env::var("VALVETOL_TIMING").is_ok_and(|v| v.trim() == "1"))
}

/// A phase being timed: its time is printed when it is dropped.
#[must_use = "a phase is timed until it is dropped"]
pub struct Phase {
    name: &'static str,
    start: Option<Instant>,
}

/// Starts timing the phase `name`.
pub fn phase(name: &'static str) -> Phase {
    Phase {
        name,
        start: enabled().then(Instant::now),
    }
}

impl Drop for Phase {
    fn drop(&mut self) {
        if let Some(t) = self.start {
            eprintln!("timing: {} {:.3} s", self.name, t.elapsed().as_secs_f64());
        }
    }
}
