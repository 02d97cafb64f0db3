//! Running a study end to end in memory: model, variants, every speed, on a backend.
//!
//! Contract: [`run`] returns a [`RunOutput`] holding every variant's draws and its result
//! at every speed, plus what is needed to describe the run (backend, device, time); it
//! writes nothing. Results are the same for any thread count and any order of work.

use std::time::Instant;

use crate::integrate::gpu::GpuContext;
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

/// The backend a run integrates on, chosen once per run.
#[derive(Debug)]
pub enum Backend {
    /// The f64 CPU reference (rayon, blocks of variants).
    Cpu,
    /// The WGSL integrator on a wgpu adapter.
    Gpu(Box<GpuContext>),
}

impl Backend {
    /// Resolves a study's backend choice: `cpu`; `gpu` — the best adapter wgpu can open
    /// (hardware first, then a software one such as lavapipe), or an error listing what
    /// was found; `auto` — a hardware GPU when there is one, otherwise the CPU backend
    /// (on the 2-core development machine lavapipe measured 10–30× slower than the CPU
    /// backend: see `integrate::gpu`).
    ///
    /// # Errors
    /// [`RunError::Backend`] when `gpu` is asked for and no adapter can be used.
    pub fn select(choice: BackendChoice) -> Result<Backend, RunError> {
        match choice {
            BackendChoice::Cpu => Ok(Backend::Cpu),
            BackendChoice::Gpu => GpuContext::new()
                .map(|c| Backend::Gpu(Box::new(c)))
                .map_err(|e| RunError::Backend(format!("--backend gpu: {e}"))),
            BackendChoice::Auto => Ok(match GpuContext::hardware() {
                Ok(Some(c)) => Backend::Gpu(Box::new(c)),
                // No hardware GPU, or one that cannot be opened: the CPU backend.
                Ok(None) | Err(_) => Backend::Cpu,
            }),
        }
    }

    /// `cpu` or `gpu` (summary.json's `backend`).
    pub fn name(&self) -> &'static str {
        match self {
            Backend::Cpu => "cpu",
            Backend::Gpu(_) => "gpu",
        }
    }

    /// The device in words (summary.json's `device`, the progress line).
    pub fn device(&self) -> String {
        match self {
            Backend::Cpu => cpu_device(),
            Backend::Gpu(c) => format!("GPU {}, f32", c.describe()),
        }
    }
}

/// Runs a validated study; `progress(done, total)` is called as variants finish.
///
/// # Errors
/// [`RunError`] for a study the model rejects or a backend that cannot run.
pub fn run(study: Study, progress: &(dyn Fn(u64, u64) + Sync)) -> Result<RunOutput, RunError> {
    let backend = Backend::select(study.backend)?;
    run_on(study, &backend, progress)
}

/// Runs a validated study on a backend already chosen ([`Backend::select`]).
///
/// # Errors
/// [`RunError`] for a study the model rejects or a backend that fails.
pub fn run_on(
    study: Study,
    engine: &Backend,
    progress: &(dyn Fn(u64, u64) + Sync),
) -> Result<RunOutput, RunError> {
    let model = Model::new(&study)?;
    let plans = plans(&study, &model)?;
    let (backend, device) = (engine.name().to_string(), engine.device());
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
        let mut r = match engine {
            Backend::Cpu => integrate::run_speed_cpu(&variants, &exc, &model.layout, &tick),
            Backend::Gpu(ctx) => {
                integrate::gpu::run_speed_gpu(ctx, &variants, &exc, &model.layout, &tick)
                    .map_err(|e| RunError::Backend(e.to_string()))?
            }
        };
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
