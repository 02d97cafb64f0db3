//! Running a study end to end in memory: model, variants, every speed, on a backend.
//!
//! Contract: [`run`] returns a [`RunOutput`] holding every variant's draws and its result
//! at every speed, plus what is needed to describe the run (backend, device, time); it
//! writes nothing. Results are the same for any thread count and any order of work.

use std::time::Instant;

use crate::integrate::plan::{self, Excitation, SpeedPlan, StepRule};
use crate::integrate::{self, PreparedVariant, VariantResult};
use crate::metrics::Status;
use crate::model::Model;
use crate::study::{BackendChoice, Study, StudyError, Tolerance};

/// Overrides from the command line.
#[derive(Debug, Clone, Default)]
pub struct RunOptions {
    /// `--samples`.
    pub samples: Option<u64>,
    /// `--seed`.
    pub seed: Option<u64>,
    /// `--backend`.
    pub backend: Option<BackendChoice>,
}

/// Why a run could not be made.
#[derive(Debug, thiserror::Error)]
pub enum RunError {
    /// The study is invalid.
    #[error("{0}")]
    Study(#[from] StudyError),
    /// The backend asked for cannot run.
    #[error("{0}")]
    Backend(String),
}

/// Everything a run produced.
#[derive(Debug, Clone)]
pub struct RunOutput {
    /// The study as run (overrides applied).
    pub study: Study,
    /// Its nominal model.
    pub model: Model,
    /// Scattered parameters (columns of `variants.csv`).
    pub tolerances: Vec<Tolerance>,
    /// Time grid of each speed.
    pub plans: Vec<SpeedPlan>,
    /// Every variant (draws, network).
    pub variants: Vec<PreparedVariant>,
    /// `results[speed][variant]`.
    pub results: Vec<Vec<VariantResult>>,
    /// Backend used: `cpu` or `gpu`.
    pub backend: String,
    /// Device used, in words.
    pub device: String,
    /// Wall time of the integration, s.
    pub run_time_s: f64,
}

/// The grid of every speed of a study.
///
/// # Errors
/// A `step_us` that is unstable for the network (names the key).
pub fn plans(study: &Study, model: &Model) -> Result<Vec<SpeedPlan>, StudyError> {
    study
        .speeds_camshaft_rpm
        .iter()
        .map(|&rpm| {
            plan::plan_speed(
                rpm,
                model.highest_frequency_hz(),
                study.step,
                &StepRule::default(),
                study.profile_error_order,
                study.revolutions,
                study.settling_revolutions,
                model.theta_start,
            )
            .map_err(|m| study.error("study", "step_us", m))
        })
        .collect()
}

/// Applies command-line overrides to a study.
pub fn apply_options(mut study: Study, opts: &RunOptions) -> Study {
    if let Some(n) = opts.samples {
        study.samples = n;
    }
    if let Some(s) = opts.seed {
        study.seed = s;
    }
    if let Some(b) = opts.backend {
        study.backend = b;
    }
    study
}

/// Runs a validated study; `progress(done, total)` is called as variants finish.
///
/// # Errors
/// [`RunError`] for a study the model rejects or a backend that cannot run.
pub fn run(study: Study, progress: &(dyn Fn(u64, u64) + Sync)) -> Result<RunOutput, RunError> {
    let model = Model::new(&study)?;
    let plans = plans(&study, &model)?;
    let (backend, device) = match study.backend {
        BackendChoice::Cpu | BackendChoice::Auto => ("cpu".to_string(), cpu_device()),
        BackendChoice::Gpu => {
            return Err(RunError::Backend(
                "the GPU backend is not available in this build: use --backend cpu".into(),
            ))
        }
    };
    let tolerances = study.tolerances();
    let t0 = Instant::now();
    let variants = integrate::prepare(&study, &model, &tolerances, 0..study.samples);
    let total = study.samples * plans.len() as u64;
    let done = std::sync::atomic::AtomicU64::new(0);
    let mut results = Vec::with_capacity(plans.len());
    for p in &plans {
        let exc = Excitation::new(p, &model.cam, &model.geometry, study.profile_error_order);
        let tick = |n: u64| {
            let d = done.fetch_add(n, std::sync::atomic::Ordering::Relaxed) + n;
            progress(d, total);
        };
        let mut r = integrate::run_speed_cpu(&variants, &exc, &model.layout, &tick);
        for (v, res) in variants.iter().zip(r.iter_mut()) {
            if res.status == Status::Ok {
                res.metrics[model.layout.safety_factor] =
                    integrate::spring_safety_factor(&v.network, &exc);
            }
        }
        results.push(r);
    }
    let run_time_s = t0.elapsed().as_secs_f64();
    Ok(RunOutput {
        study,
        model,
        tolerances,
        plans,
        variants,
        results,
        backend,
        device,
        run_time_s,
    })
}

/// The CPU device in words.
pub fn cpu_device() -> String {
    let threads = rayon::current_num_threads();
    let simd = if cfg!(target_arch = "x86_64") {
        #[cfg(target_arch = "x86_64")]
        {
            if std::is_x86_feature_detected!("avx512f") {
                "AVX-512"
            } else if std::is_x86_feature_detected!("avx2") {
                "AVX2"
            } else {
                "SSE2"
            }
        }
        #[cfg(not(target_arch = "x86_64"))]
        {
            "baseline"
        }
    } else {
        "baseline"
    };
    format!(
        "CPU, {threads} threads, f64, {simd}, {} variants per block",
        integrate::cpu::LANES
    )
}
