//! The pipeline: everything that runs a study once it is parsed and its model built —
//! the checks before a run, the run itself (in one range, in rounds or in shards), its
//! checkpoint files, the memory estimate, the signals that stop it, the output folder,
//! and the summaries of a finished run the analysis draws on (jump speed, discretisation
//! error, defaults in force).
//!
//! Contract: the pipeline sits above the physics and the statistics and below the
//! reports and the command line: it imports `study`, `model`, `sampling`, `metrics`,
//! `integrate` and `stats`, never `report` or `cli` (the exceptions still open are
//! listed, with their reasons, in `tests/layers.rs`). Its public API is re-exported here:
//! `pipeline::run`, `pipeline::RunOutput`, `pipeline::Backend`, ….

pub mod defaults;
pub mod discretisation;
pub mod histories;
pub mod interrupt;
pub mod jump;
pub mod memory;
pub mod outdir;
pub mod output;
pub mod preflight;
pub mod range;
pub mod rounds;
pub mod run;
pub mod timing;

pub use memory::{available_memory, check_memory, memory_estimate, MemoryEstimate};
pub use output::{RunError, RunOutput, SobolDesign};
pub use range::{
    apply_options, cpu_device, default_chunk_variants, discard_checkpoint, plans, run_range,
    run_sobol_design, study_hash, Backend, Checkpoint, ResultsFileError, RunOptions,
};
pub(crate) use range::{decode_results, encode_results};
pub use run::{run, run_checkpointed, run_on};
