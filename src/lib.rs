//! valvetol — Monte-Carlo tolerance analysis of engine valve-train dynamics.
//!
//! Layers, each importing only those before it (checked by `tests/layers.rs`, which lists
//! the exceptions still open):
//! [`stats`] (distributions, probabilities, sensitivities, sample-size bounds, quantile
//! names: numbers in, numbers out, no other layer named) → [`study`] (the study file:
//! parse, validate, units, its tables) → [`model`] (cam, topologies → network, time grid
//! and excitation, the work bound) → [`sampling`] (variants) → [`metrics`] (what is
//! measured) → [`integrate`] (cpu | gpu backends, same metrics) → [`pipeline`] (run,
//! checkpoint, rounds, memory estimate, preflight; with [`analysis`] and [`merge`]) →
//! [`report`] (files) → [`cli`].

pub mod analysis;
pub mod cli;
pub mod integrate;
pub mod merge;
pub mod metrics;
pub mod model;
pub mod pipeline;
pub mod report;
pub mod sampling;
pub mod stats;
pub mod study;

// The pipeline's modules under the names they had as top-level files, so that code
// written against those paths (`valvetol::runner::run`, `crate::interrupt::check`) keeps
// working; new code names `pipeline::…`.
pub use pipeline as runner;
pub use pipeline::{defaults, discretisation, interrupt, jump, outdir, preflight, rounds};
