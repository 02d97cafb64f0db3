//! Running a study end to end in memory: model, variants, every speed, on a backend.
//!
//! Contract: [`run`] returns a [`RunOutput`] holding every variant's draws and its result
//! at every speed, plus what is needed to describe the run (backend, device, time); it
//! writes nothing — except, with a [`Checkpoint`], the finished chunks of variants in
//! `DIR/partial/` (see [`run_checkpointed`]), so that an interrupted run can resume.
//! Results are the same for any thread count, any order of work and any chunking. A
//! fixed sample count runs as one range ([`super::range`]), `samples = "auto"` in rounds
//! ([`super::rounds`]); the Sobol design, where the study asks for one, follows.

use super::output::{RunError, RunOutput};
use super::range::{run_range, run_sobol_design, Backend, Checkpoint};
use super::{interrupt, rounds};
use crate::study::Study;

/// Runs a validated study; `progress(done, total)` is called as variants finish.
///
/// # Errors
/// [`RunError`] for a study the model rejects or a backend that cannot run.
pub fn run(study: Study, progress: &(dyn Fn(u64, u64) + Sync)) -> Result<RunOutput, RunError> {
    let backend = Backend::select(crate::model::friction::backend_choice(&study))?;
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
    run_checkpointed(study, engine, progress, None)
}

/// Runs a validated study; with a checkpoint, the variant range is split into chunks of
/// `chunk_variants`, each integrated at every speed and written to
/// `partial/chunk_NNNNNNNNNN.bin` (named by its first variant; temporary name, then rename) as soon as it is finished:
/// per variant and speed its status and metric vector, bit for bit, under the hash of
/// what determines the results (study text, lift table, cylinder-pressure table, samples,
/// seed, backend). A run
/// stopped by Ctrl-C, SIGTERM or a crash keeps every chunk it finished; with
/// `resume` those are read back and only the missing chunks are integrated. Each
/// variant's result depends only on the seed and its index, so the assembled output is
/// identical to an uninterrupted run's.
///
/// # Errors
/// [`RunError`] for a study the model rejects, a run too large for memory, a backend
/// that fails, or a checkpoint written for a different study or backend.
pub fn run_checkpointed(
    study: Study,
    engine: &Backend,
    progress: &(dyn Fn(u64, u64) + Sync),
    checkpoint: Option<&Checkpoint>,
) -> Result<RunOutput, RunError> {
    let mut out = if study.auto_samples.is_some() {
        rounds::run_rounds(study, engine, progress, checkpoint)?
    } else {
        let n = study.samples;
        run_range(study, engine, progress, checkpoint, 0..n)?
    };
    if out.sobol.is_none() && out.study.sobol_base_samples.is_some() {
        interrupt::check().map_err(|signal| RunError::Interrupted {
            signal,
            finished: out.study.samples,
            total: out.study.samples,
        })?;
    }
    let (sobol, warnings) = run_sobol_design(&out, engine)?;
    out.sobol = sobol;
    out.warnings.extend(warnings);
    Ok(out)
}
