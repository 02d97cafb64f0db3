//! What a run produces, and why one could not be made.
//!
//! Contract: [`RunOutput`] holds every variant's draws ([`VariantRecord`]: not its
//! network, which [`RunOutput::prepared`] sets up again where one is needed) and its
//! result at every speed,
//! plus what is needed to describe the run (backend, device, time, rounds, the Sobol
//! design's results); the analysis, the reports and the shard merge read it and nothing
//! here depends on how it was run. [`RunError`] is every way a run can fail.

use serde::Serialize;

use crate::integrate::{PreparedVariant, VariantRecord, VariantResult};
use crate::metrics::MetricLayout;
use crate::model::plan::{Excitation, SpeedPlan};
use crate::model::Model;
use crate::stats::Verdict;
use crate::study::{Study, StudyError, Tolerance};

/// Why a run could not be made.
#[derive(Debug, thiserror::Error)]
pub enum RunError {
    /// The study is invalid.
    #[error("{0}")]
    Study(#[from] StudyError),
    /// The backend asked for cannot run.
    #[error("{0}")]
    Backend(String),
    /// The run would not fit in this machine's memory (names `[study] samples`).
    #[error("{0}")]
    Memory(StudyError),
    /// The finished chunks of an interrupted run cannot be used or written.
    #[error("{0}")]
    Checkpoint(String),
    /// A signal asked the run to stop (`crate::interrupt`); the chunks finished are kept.
    #[error("{signal}: {finished} of {total} variants finished")]
    Interrupted {
        /// The signal.
        signal: super::interrupt::Interrupted,
        /// Variants of this range finished (and kept in the checkpoint folder).
        finished: u64,
        /// Variants of this range.
        total: u64,
    },
}

/// Everything a run produced.
#[derive(Debug, Clone)]
pub struct RunOutput {
    /// The study as run (overrides applied).
    pub study: Study,
    /// Its nominal model.
    pub model: Model,
    /// The metric columns of its train ([`MetricLayout::for_study`]).
    pub layout: MetricLayout,
    /// Scattered parameters (columns of `variants.csv`).
    pub tolerances: Vec<Tolerance>,
    /// Time grid of each speed.
    pub plans: Vec<SpeedPlan>,
    /// Every variant's draws and set-up error, in index order.
    pub variants: Vec<VariantRecord>,
    /// `results[speed][variant]`.
    pub results: Vec<Vec<VariantResult>>,
    /// Backend used: `cpu` or `gpu`.
    pub backend: String,
    /// Device used, in words.
    pub device: String,
    /// Wall time of the integration, s.
    pub run_time_s: f64,
    /// Variants whose results were read back from an interrupted run's chunks (`--resume`).
    pub resumed_variants: u64,
    /// What went wrong on the way and was recovered from (GPU batches retried smaller, a
    /// fall-back to the CPU backend): summary.json's `warnings`, shown in every report.
    pub warnings: Vec<String>,
    /// With `samples = "auto"`: the rounds run and each criterion's verdict after each.
    pub rounds: Option<Rounds>,
    /// With `[sensitivity] method = "sobol"`: the pick-freeze design's results, apart
    /// from the Monte-Carlo variants (never in their statistics or `variants.csv`).
    pub sobol: Option<SobolDesign>,
    /// The excitation table of each speed the run integrated over, kept for the
    /// discretisation check and the histories ([`RunOutput::table`]); empty where the
    /// output was assembled from files (a merge).
    pub tables: Vec<Excitation>,
}

impl RunOutput {
    /// The excitation table of speed `si`: the run's own where it kept it, else built
    /// (the same bits: a table depends on the model, the plan and the profile order
    /// alone).
    pub fn table(&self, si: usize) -> std::borrow::Cow<'_, Excitation> {
        match self.tables.get(si).filter(|t| t.plan == self.plans[si]) {
            Some(t) => std::borrow::Cow::Borrowed(t),
            None => std::borrow::Cow::Owned(
                self.model
                    .excitation(&self.plans[si], self.study.profile_error_order),
            ),
        }
    }

    /// Variant `i` (a position in [`RunOutput::variants`]) set up again — network, cam
    /// errors, start state — exactly as the run set it up.
    pub fn prepared(&self, i: usize) -> PreparedVariant {
        PreparedVariant::from_record(
            &self.study,
            &self.model,
            &self.tolerances,
            &self.variants[i],
        )
    }
}

/// The results of a Sobol pick-freeze design (`sampling::sobol_design`).
#[derive(Debug, Clone)]
pub struct SobolDesign {
    /// Base rows N.
    pub base: u64,
    /// `results[speed][k]`, k over the rows of A, B, then each `A_B^(i)`.
    pub results: Vec<Vec<VariantResult>>,
}

/// The rounds of an auto-sampled run (summary.json's `sampling_rounds`).
#[derive(Debug, Clone, Serialize)]
pub struct Rounds {
    /// `initial_samples`.
    pub initial_samples: u64,
    /// `max_samples`.
    pub max_samples: u64,
    /// Rounds the plan can take (K of the Bonferroni split).
    pub planned_rounds: usize,
    /// `decided` (every criterion PASS or FAIL at the stopping confidence) or
    /// `max_samples` (the plan ran out).
    pub stopped: &'static str,
    /// Variants in the final sample.
    pub final_samples: u64,
    /// Each round run.
    pub rounds: Vec<Round>,
}

/// One round: the sample so far and each criterion's verdict on it.
#[derive(Debug, Clone, Serialize)]
pub struct Round {
    /// Variants so far (this round's last index + 1).
    pub samples: u64,
    /// Per criterion, in study order.
    pub criteria: Vec<RoundVerdict>,
}

/// A criterion after a round.
#[derive(Debug, Clone, Serialize)]
pub struct RoundVerdict {
    /// Criterion name.
    pub name: String,
    /// Verdict at the criterion's confidence (what a fixed-N run of this size reports).
    pub verdict: Verdict,
    /// Verdict at the stopping confidence `1 − (1 − c)/K`.
    pub stop_verdict: Verdict,
    /// The stopping confidence.
    pub stop_confidence: f64,
}
