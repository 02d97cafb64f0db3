//! The memory a run needs, estimated before any variant is prepared, against what the
//! machine has.
//!
//! Contract: [`check_memory`] refuses a run that would not fit, naming `[study] samples`,
//! so that a run too large fails at once rather than being killed hours in.

use super::output::RunError;
use crate::integrate::{PreparedVariant, VariantResult};
use crate::model::plan::SpeedPlan;
use crate::model::Model;
use crate::study::Study;

/// Bytes a run holds in memory at once, estimated: every variant's result at every speed
/// (status and metric vector), every prepared variant (draws, network, start state) and
/// the `variants.csv` text built before it is written.
pub fn memory_estimate(study: &Study, model: &Model, plans: &[SpeedPlan]) -> MemoryEstimate {
    let n = study.samples as f64;
    let speeds = plans.len() as f64;
    let metrics = model.layout.len() as f64;
    let tolerances = study.tolerances().len() as f64;
    let net = &model.nominal;
    let network = (std::mem::size_of::<crate::model::network::Network>()
        + net.coordinates.len()
            * (std::mem::size_of::<crate::model::network::Coordinate>() + 32 + 8)
        + net.elements.len() * (std::mem::size_of::<crate::model::network::Element>() + 32))
        as f64;
    let results = n * speeds * (metrics * 8.0 + std::mem::size_of::<VariantResult>() as f64);
    let variants = n * (std::mem::size_of::<PreparedVariant>() as f64 + network + tolerances * 8.0);
    // A row: index, speeds, draws, metrics and status; about 16 characters a field.
    let csv = n * speeds * (tolerances + metrics + 6.0) * 16.0;
    MemoryEstimate {
        results,
        variants,
        csv,
    }
}

/// What [`memory_estimate`] found, bytes.
#[derive(Debug, Clone, Copy)]
pub struct MemoryEstimate {
    /// Status and metric vectors of every variant and speed.
    pub results: f64,
    /// Prepared variants (draws, networks, start states).
    pub variants: f64,
    /// The text of `variants.csv`.
    pub csv: f64,
}

impl MemoryEstimate {
    /// All of it, bytes.
    pub fn total(&self) -> f64 {
        self.results + self.variants + self.csv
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
            "{} samples × {} speed(s) need about {:.1} GiB of memory ({:.1} GiB of results, {:.1} GiB of variants, {:.1} GiB of variants.csv), but this machine has {:.1} GiB available (MemAvailable in /proc/meminfo): use at most about {fits:.0} samples, or split the speeds into several studies",
            study.samples,
            plans.len(),
            gib(est.total()),
            gib(est.results),
            gib(est.variants),
            gib(est.csv),
            gib(available),
        ),
    )))
}
