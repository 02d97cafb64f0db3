//! valvetol — Monte-Carlo tolerance analysis of engine valve-train dynamics.
//!
//! Flow (one direction, one module per stage):
//! study file → [`study`] (parse, validate, units) → [`model`] (cam, topology → network)
//! → [`sampling`] (variants) → [`integrate`] (cpu | gpu backends, same metrics)
//! → [`stats`] (distributions, probabilities, sensitivities) → [`report`] (files).

pub mod analysis;
pub mod cli;
pub mod defaults;
pub mod discretisation;
pub mod integrate;
pub mod interrupt;
pub mod jump;
pub mod merge;
pub mod metrics;
pub mod model;
pub mod outdir;
pub mod preflight;
pub mod report;
pub mod rounds;
pub mod runner;
pub mod sampling;
pub mod stats;
pub mod study;
