//! The full time history of one variant (or the nominal train) at one speed.
//!
//! Contract: [`trace`] integrates exactly as a run does (same preparation, same CPU
//! integrator, same metrics) and records the measured revolutions; [`trace_csv`] writes it
//! as CSV (time, cam angle, every coordinate's position, velocity and acceleration, every
//! element force, and the valve's kinematic and dynamic lift).
#![allow(clippy::needless_range_loop)] // rows index several per-sample vectors together

use crate::integrate::cpu::{self, Recording};
use crate::integrate::plan::{self, CamErrors};
use crate::integrate::{self as integ};
use crate::metrics::Status;
use crate::model::network::{CoordinateKind, Network};
use crate::model::Model;
use crate::study::Study;

/// A recorded history.
#[derive(Debug, Clone)]
pub struct Trace {
    /// Variant index, or None for the nominal train.
    pub variant: Option<u64>,
    /// Camshaft speed, rpm.
    pub camshaft_rpm: f64,
    /// The network integrated.
    pub network: Network,
    /// Samples.
    pub recording: Recording,
    /// Status and metrics, as a run would report them.
    pub status: Status,
    /// Metrics in layout order.
    pub metrics: Vec<f64>,
}

impl Trace {
    /// Valve lift (absolute), m, per sample.
    pub fn valve_lift(&self) -> Vec<f64> {
        self.recording
            .position
            .iter()
            .map(|p| p[self.network.valve])
            .collect()
    }

    /// Kinematic valve lift of the rigid train, `max(0, κ_v·h − lash)`, m, per sample.
    pub fn kinematic_valve_lift(&self) -> Vec<f64> {
        let kv = self.network.coordinates[self.network.valve].kinematic_ratio;
        self.recording
            .cam_lift
            .iter()
            .map(|h| (kv * h - self.network.valve_lash).max(0.0))
            .collect()
    }

    /// Valve velocity, m/s, per sample.
    pub fn valve_velocity(&self) -> Vec<f64> {
        self.recording
            .velocity
            .iter()
            .map(|p| p[self.network.valve])
            .collect()
    }

    /// Valve acceleration, m/s², per sample.
    pub fn valve_acceleration(&self) -> Vec<f64> {
        self.recording
            .acceleration
            .iter()
            .map(|p| p[self.network.valve])
            .collect()
    }

    /// Force of element `name`, N, per sample.
    pub fn element_force(&self, name: &str) -> Option<Vec<f64>> {
        let i = self.network.find_element(name)?;
        Some(self.recording.force.iter().map(|f| f[i]).collect())
    }
}

/// Integrates variant `variant` (None: the nominal train, no cam errors) at
/// `camshaft_rpm`, recording every `every`-th step of the measured revolutions.
///
/// # Errors
/// A speed the step rule rejects, or a variant that cannot be set up.
pub fn trace(
    study: &Study,
    model: &Model,
    variant: Option<u64>,
    camshaft_rpm: f64,
    every: usize,
) -> Result<Trace, String> {
    let plan = plan::plan_for_study(study, model, camshaft_rpm).map_err(|e| e.to_string())?;
    let exc = model.excitation(&plan, study.profile_error_order);
    let layout = crate::metrics::MetricLayout::of_model(study, model);
    let (network, errors, initial_u) = match variant {
        None => (
            model.nominal.clone(),
            CamErrors::default(),
            model.equilibrium.u.clone(),
        ),
        Some(i) => {
            let tolerances = study.tolerances();
            let mut v = integ::prepare(study, model, &tolerances, i..i + 1);
            let v = v.remove(0);
            if let Some(e) = v.setup_error {
                return Err(format!("variant {i} cannot be set up: {e}"));
            }
            (v.network, v.errors, v.initial_u)
        }
    };
    let mut recording = Recording {
        every: every.max(1),
        ..Default::default()
    };
    let (status, mut metrics) =
        cpu::integrate_recorded(&network, &errors, &initial_u, &exc, &layout, &mut recording);
    if status == Status::Ok {
        metrics[layout.safety_factor] = integ::spring_safety_factor(&network, &exc);
    }
    Ok(Trace {
        variant,
        camshaft_rpm,
        network,
        recording,
        status,
        metrics,
    })
}

/// Checks that the nominal train follows its cam at every speed of the study: its valve
/// opens to at least [`crate::metrics::OPENED_SHARE`] of its kinematic lift and returns
/// to its seat after the lift peak in every measured revolution. A train that does not is
/// no valve train, whatever its metrics say, so `check` refuses it.
///
/// # Errors
/// The first speed at which it does not, with the reason (a sentence).
pub fn nominal_follows_cam(study: &Study, model: &Model) -> Result<(), String> {
    let layout = &crate::metrics::MetricLayout::of_model(study, model);
    let flag = layout
        .single(crate::metrics::registry::Quantity::ValveNotFollowingCam)
        .ok_or("the metric layout has no valve_not_following_cam")?;
    for &rpm in &study.speeds_camshaft_rpm {
        let t = trace(study, model, None, rpm, usize::MAX)?;
        if t.status != Status::Ok {
            return Err(format!(
                "the nominal train diverged at {rpm} rpm camshaft ({} rpm engine)",
                2.0 * rpm
            ));
        }
        if t.metrics[flag] == 1.0 {
            let why = crate::metrics::following_detail(layout, &t.metrics)
                .unwrap_or_else(|| "the valve did not follow its cam".into());
            return Err(format!(
                "the nominal train does not work at {rpm} rpm camshaft ({} rpm engine): {why}",
                2.0 * rpm
            ));
        }
    }
    Ok(())
}

/// The trace as CSV: `time_s, cam_angle_deg, cam_lift_mm, kinematic_valve_lift_mm`, then per
/// coordinate position (mm or mrad), velocity (m/s or rad/s), acceleration (m/s² or
/// rad/s²), then per element force (N).
pub fn trace_csv(t: &Trace) -> anyhow::Result<Vec<u8>> {
    let mut w = csv::Writer::from_writer(Vec::new());
    let mut head = vec![
        "time_s".to_string(),
        "cam_angle_deg".into(),
        "cam_lift_mm".into(),
        "kinematic_valve_lift_mm".into(),
    ];
    for c in &t.network.coordinates {
        let (p, v, a) = match c.kind {
            CoordinateKind::Translation => ("mm", "m_s", "m_s2"),
            CoordinateKind::Rotation => ("mrad", "rad_s", "rad_s2"),
        };
        head.push(format!("{}_position_{p}", c.name));
        head.push(format!("{}_velocity_{v}", c.name));
        head.push(format!("{}_acceleration_{a}", c.name));
    }
    for e in &t.network.elements {
        head.push(format!("{}_force_n", e.name));
    }
    // A hydraulic lash adjuster's chamber pressure, gauge (its own state).
    for e in &t.network.elements {
        if matches!(e.law, crate::model::network::ElementLaw::Hydraulic(_)) {
            head.push(format!("{}_pressure_bar", e.name));
        }
    }
    w.write_record(&head)?;
    let kin = t.kinematic_valve_lift();
    let r = &t.recording;
    for i in 0..r.time.len() {
        let mut row = vec![
            format!("{}", r.time[i]),
            format!("{}", r.cam_angle_deg[i]),
            format!("{}", r.cam_lift[i] * 1e3),
            format!("{}", kin[i] * 1e3),
        ];
        for j in 0..t.network.coordinates.len() {
            row.push(format!("{}", r.position[i][j] * 1e3));
            row.push(format!("{}", r.velocity[i][j]));
            row.push(format!("{}", r.acceleration[i][j]));
        }
        for f in &r.force[i] {
            row.push(format!("{f}"));
        }
        for p in r.pressure.get(i).into_iter().flatten() {
            row.push(format!("{}", p * 1e-5));
        }
        w.write_record(&row)?;
    }
    w.into_inner().map_err(|e| anyhow::anyhow!("csv: {e}"))
}
