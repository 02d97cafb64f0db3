//! The memory a run needs, estimated before any variant is prepared, against what the
//! machine has.
//!
//! Contract: [`check_memory`] refuses a run that would not fit, naming `[study] samples`,
//! so that a run too large fails at once rather than being killed hours in.

use super::output::RunError;
use crate::integrate::{VariantRecord, VariantResult};
use crate::model::plan::SpeedPlan;
use crate::model::Model;
use crate::study::Study;

/// Bytes of bookkeeping the allocator adds to each heap block (glibc: a 16-byte
/// header and rounding), counted once per vector the run keeps.
const HEAP_BLOCK: f64 = 16.0;

/// Bytes a run holds in memory at once, estimated: every variant's result at every speed
/// (status and metric vector), every variant's draws (its network, cam errors and start
/// state are set up a chunk at a time and dropped once integrated), and the table of
/// `variants.csv` the reports are rendered from (every number of every row: the file
/// itself is written and read a row at a time).
///
/// Measured against this (tests/memory_limit.rs): a run's peak resident memory grows by
/// at most 1 KB per variant and speed.
pub fn memory_estimate(study: &Study, model: &Model, plans: &[SpeedPlan]) -> MemoryEstimate {
    let n = study.samples as f64;
    let speeds = plans.len() as f64;
    let metrics = crate::metrics::MetricLayout::of_model(study, model).len() as f64;
    let tolerances = study.tolerances().len() as f64;
    let results =
        n * speeds * (metrics * 8.0 + std::mem::size_of::<VariantResult>() as f64 + HEAP_BLOCK);
    let variants =
        n * (std::mem::size_of::<VariantRecord>() as f64 + tolerances * 8.0 + HEAP_BLOCK);
    // A row: index, two speeds, draws, two phases, metrics, status, its detail and a
    // weight, each as an f64, and a status byte.
    let table = n * speeds * ((tolerances + metrics + 8.0) * 8.0 + 1.0);
    MemoryEstimate {
        results,
        variants,
        table,
    }
}

/// What [`memory_estimate`] found, bytes.
#[derive(Debug, Clone, Copy)]
pub struct MemoryEstimate {
    /// Status and metric vectors of every variant and speed.
    pub results: f64,
    /// Every variant's draws.
    pub variants: f64,
    /// The reports' table of `variants.csv`.
    pub table: f64,
}

impl MemoryEstimate {
    /// All of it, bytes.
    pub fn total(&self) -> f64 {
        self.results + self.variants + self.table
    }

    /// Bytes per variant and speed.
    pub fn per_variant_speed(&self, samples: u64, speeds: usize) -> f64 {
        self.total() / (samples.max(1) as f64 * speeds.max(1) as f64)
    }
}

/// Memory available to a new run, bytes (`MemAvailable` of `/proc/meminfo`; `None`
/// where that cannot be read, e.g. off Linux).
pub fn available_memory() -> Option<f64> {
    let text = std::fs::read_to_string("/proc/meminfo").ok()?;
    let line = text.lines().find(|l| l.starts_with("MemAvailable:"))?;
    let kib: f64 = line.split_whitespace().nth(1)?.parse().ok()?;
    Some(kib * 1024.0)
}

/// Refuses a run whose [`memory_estimate`] exceeds the memory available, before any
/// variant is prepared, with the estimate and what is available.
///
/// # Errors
/// [`RunError::Memory`] naming `[study] samples`.
pub fn check_memory(study: &Study, model: &Model, plans: &[SpeedPlan]) -> Result<(), RunError> {
    let Some(available) = available_memory() else {
        return Ok(());
    };
    let est = memory_estimate(study, model, plans);
    if est.total() <= available {
        return Ok(());
    }
    let gib = |b: f64| b / (1u64 << 30) as f64;
    let fits = (study.samples as f64 * available / est.total()).floor();
    Err(RunError::Memory(study.error(
        "study",
        "samples",
        format!(
            "{} samples × {} speed(s) need about {:.1} GiB of memory ({:.0} bytes a variant and speed: {:.1} GiB of results, {:.1} GiB of draws, {:.1} GiB for the reports' table of variants.csv), but this machine has {:.1} GiB available (MemAvailable in /proc/meminfo): use at most about {fits:.0} samples, or split the speeds into several studies",
            study.samples,
            plans.len(),
            gib(est.total()),
            est.per_variant_speed(study.samples, plans.len()),
            gib(est.results),
            gib(est.variants),
            gib(est.table),
            gib(available),
        ),
    )))
}
