//! Variants ready to integrate: draws turned into networks, cam errors and the static
//! equilibrium each integration starts from.
//!
//! Contract: [`prepare`] turns a study and a range of variant indices into
//! [`PreparedVariant`]s, independent of the speed and the backend; a variant that cannot
//! be set up (its network fails its checks, differs in structure from the nominal, or has
//! no equilibrium) carries the reason and is never integrated. Each variant depends only
//! on the seed and its index, whatever the thread count.

use rayon::prelude::*;

use crate::model::network::Network;
use crate::model::plan::{CamErrors, ExcitationPoint, LaneCam, SpeedPlan};
use crate::model::statics::{self, CamState};
use crate::model::Model;
use crate::sampling::{self, VariantDraw};
use crate::study::{Study, Tolerance};

/// A variant ready to integrate at any speed.
#[derive(Debug, Clone)]
pub struct PreparedVariant {
    /// Draws (study units).
    pub draw: VariantDraw,
    /// Its network.
    pub network: Network,
    /// Its cam errors.
    pub errors: CamErrors,
    /// Static equilibrium deviations at the start angle.
    pub initial_u: Vec<f64>,
    /// Why the variant could not be set up, if it could not.
    pub setup_error: Option<String>,
}

/// What a run keeps of a variant once it is integrated: its draws and, for one that
/// could not be set up, why. The network, cam errors and start state are not kept (a few
/// kilobytes a variant): they follow from the draws alone, and [`PreparedVariant::from_record`]
/// — i.e. [`prepare_draws`] on the same draw — makes them again, bit for bit, for the
/// few variants whose histories are recorded or whose divergence is described.
#[derive(Debug, Clone, PartialEq)]
pub struct VariantRecord {
    /// Draws (study units).
    pub draw: VariantDraw,
    /// Why the variant could not be set up, if it could not.
    pub setup_error: Option<String>,
}

impl PreparedVariant {
    /// What a run keeps of it ([`VariantRecord`]).
    pub fn record(&self) -> VariantRecord {
        VariantRecord {
            draw: self.draw.clone(),
            setup_error: self.setup_error.clone(),
        }
    }

    /// The variant of `record` set up again, as [`prepare`] set it up.
    pub fn from_record(
        study: &Study,
        model: &Model,
        tolerances: &[Tolerance],
        record: &VariantRecord,
    ) -> PreparedVariant {
        // One draw in, one variant out.
        let mut v = prepare_draws(study, model, tolerances, vec![record.draw.clone()]);
        v.pop().unwrap_or_else(|| {
            let why = "the variant could not be set up again".to_string();
            failed(record.draw.clone(), model, CamErrors::default(), why)
        })
    }
}

/// The [`VariantRecord`]s of variants `indices`, each prepared and then dropped in
/// chunks of `chunk` variants, so that only a chunk's networks are held at once.
pub fn prepare_records(
    study: &Study,
    model: &Model,
    tolerances: &[Tolerance],
    indices: std::ops::Range<u64>,
    chunk: u64,
) -> Vec<VariantRecord> {
    let mut out = Vec::with_capacity((indices.end - indices.start) as usize);
    let mut start = indices.start;
    while start < indices.end {
        let end = (start + chunk.max(1)).min(indices.end);
        out.extend(
            prepare(study, model, tolerances, start..end)
                .iter()
                .map(PreparedVariant::record),
        );
        start = end;
    }
    out
}

/// Draws and sets up variants `indices`.
pub fn prepare(
    study: &Study,
    model: &Model,
    tolerances: &[Tolerance],
    indices: std::ops::Range<u64>,
) -> Vec<PreparedVariant> {
    let sampler = sampling::Sampler::new(study, tolerances);
    let draws = indices
        .collect::<Vec<u64>>()
        .par_iter()
        .map(|&index| sampler.draw(index))
        .collect();
    prepare_draws(study, model, tolerances, draws)
}

/// Sets up variants from draws made elsewhere (the pick-freeze design of
/// `sampling::sobol_design`).
pub fn prepare_draws(
    study: &Study,
    model: &Model,
    tolerances: &[Tolerance],
    draws: Vec<VariantDraw>,
) -> Vec<PreparedVariant> {
    let nominal_values = crate::model::nominal_values(study);
    let signature = model.nominal.structure_signature();
    let point = start_point_excitation(model, study.profile_error_order);
    draws
        .into_par_iter()
        .map(|draw| {
            let values = sampling::variant_values(&nominal_values, tolerances, &draw);
            let cam = values.section("cam");
            let (eccentricity_m, profile_tolerance_m) =
                match (cam.si("eccentricity_um"), cam.si("profile_tolerance_um")) {
                    (Ok(e), Ok(t)) => (e, t),
                    (Err(m), _) | (_, Err(m)) => {
                        let none = CamErrors::new(0.0, 0.0, 0.0, 0.0);
                        return failed(draw, model, none, m.to_string());
                    }
                };
            let errors = CamErrors::new(
                eccentricity_m,
                draw.eccentricity_phase,
                profile_tolerance_m,
                draw.profile_phase,
            );
            let network = match study.topology.build(&values) {
                Ok(n) => n,
                Err(m) => return failed(draw, model, errors, m.to_string()),
            };
            if let Err(e) = network.check() {
                return failed(draw, model, errors, e.to_string());
            }
            if network.structure_signature() != signature {
                return failed(
                    draw,
                    model,
                    errors,
                    "variant network differs in structure from the nominal".into(),
                );
            }
            // Equilibrium where the integration starts: on the base circle, with this
            // variant's cam errors at that angle.
            let c = LaneCam::at(&point, &errors, 0.0, study.profile_error_order as f64);
            let cam = CamState {
                lift: c.lift,
                cos_pressure: c.cos_pressure,
                sin_pressure: c.sin_pressure,
                gas_pressure: point.gas_pressure,
            };
            match statics::equilibrium(&network, &cam) {
                Ok(s) => PreparedVariant {
                    draw,
                    network,
                    errors,
                    initial_u: s.u,
                    setup_error: None,
                },
                Err(m) => PreparedVariant {
                    draw,
                    network,
                    errors,
                    initial_u: vec![0.0; model.nominal.coordinates.len()],
                    setup_error: Some(m.to_string()),
                },
            }
        })
        .collect()
}

fn start_point_excitation(model: &Model, profile_order: u32) -> ExcitationPoint {
    // A one-point table at the start angle, so that equilibrium and integration see the
    // same cam state.
    let p = SpeedPlan {
        camshaft_rpm: 1.0,
        omega: 1.0,
        steps_per_revolution: 16,
        step: 1.0,
        revolutions: 1,
        settling_revolutions: 0,
        theta_start: model.theta_start,
    };
    model.excitation(&p, profile_order).points[0]
}

fn failed(draw: VariantDraw, model: &Model, errors: CamErrors, m: String) -> PreparedVariant {
    PreparedVariant {
        draw,
        network: model.nominal.clone(),
        errors,
        initial_u: vec![0.0; model.nominal.coordinates.len()],
        setup_error: Some(m),
    }
}
