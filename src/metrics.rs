//! What a trajectory is reduced to (DESIGN §2), shared by every backend.
//!
//! Contract: [`MetricLayout::new`] lists, for a network, every metric a variant yields at
//! one speed — its name (the column in `variants.csv`), unit, kind and meaning. The
//! integrators fill a `Vec<f64>` in exactly this order; [`Status`] says whether the
//! numbers mean anything. Names carry their unit as engineers write it.

use serde::Serialize;

use crate::model::network::{Network, Role};

/// How a metric is summarised.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum MetricKind {
    /// A measured quantity: distribution, quantiles, capability.
    Continuous,
    /// 0 or 1: an event whose probability is estimated (Clopper–Pearson).
    Event,
    /// A count (also summarised as a distribution).
    Count,
}

/// One metric column.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct MetricDef {
    /// Column name, e.g. `cam_contact_force_max_n`.
    pub name: String,
    /// Unit.
    pub unit: &'static str,
    /// Kind.
    pub kind: MetricKind,
    /// Meaning.
    pub doc: String,
}

/// A variant's outcome at one speed.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum Status {
    /// Integrated to the end with a finite, bounded state.
    Ok,
    /// The state became non-finite or unbounded: excluded from the statistics, counted.
    Diverged,
    /// The variant could not be set up (no static equilibrium): excluded, counted.
    Failed,
}

impl Status {
    /// Name in `variants.csv`.
    pub fn as_str(&self) -> &'static str {
        match self {
            Status::Ok => "ok",
            Status::Diverged => "diverged",
            Status::Failed => "failed",
        }
    }
}

/// Indices of the metrics of one monitored contact within a variant's metric vector.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct ContactSlots {
    /// Element index in the network.
    pub element: usize,
    /// First metric index: loss, loss duration, loss count, max gap, force max, force min.
    pub first: usize,
}

/// The metric columns of a network, and where each group sits.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct MetricLayout {
    /// All metrics, in column order.
    pub metrics: Vec<MetricDef>,
    /// Monitored contacts (roles `Contact` and `CamContact`).
    pub contacts: Vec<ContactSlots>,
    /// Cam contact element and the index of its Hertz stress metric.
    pub hertz: Option<(usize, usize)>,
    /// Seat element and the index of its first metric: seating velocity, bounce count,
    /// bounce height, valve bounce (event), seat force max.
    pub seat: Option<(usize, usize)>,
    /// Valve spring element and the index of its peak force metric.
    pub spring: Option<(usize, usize)>,
    /// First valve metric: accel peak, accel RMS, accel RMS dB, lift deviation max,
    /// velocity max; then the order amplitudes.
    pub valve_first: usize,
    /// Number of camshaft orders of valve acceleration.
    pub orders: usize,
    /// Index of the spring safety factor (kinematic, computed on the CPU).
    pub safety_factor: usize,
}

/// Metrics per monitored contact.
pub const CONTACT_METRICS: usize = 6;
/// Metrics of the seat.
pub const SEAT_METRICS: usize = 5;
/// Valve metrics before the orders.
pub const VALVE_METRICS: usize = 5;

impl MetricLayout {
    /// The columns for `network` with `orders` camshaft orders.
    pub fn new(network: &Network, orders: usize) -> MetricLayout {
        let mut m = Vec::new();
        let mut def = |name: String, unit: &'static str, kind: MetricKind, doc: String| {
            m.push(MetricDef {
                name,
                unit,
                kind,
                doc,
            });
        };
        let mut contacts = Vec::new();
        let mut hertz = None;
        let mut seat = None;
        let mut spring = None;
        let mut n = 0usize;
        for (i, e) in network.elements.iter().enumerate() {
            if matches!(e.role, Role::Contact | Role::CamContact) {
                let c = &e.name;
                contacts.push(ContactSlots {
                    element: i,
                    first: n,
                });
                def(
                    format!("{c}_loss"),
                    "-",
                    MetricKind::Event,
                    format!("1 if the {c} separated while the cam was on its event"),
                );
                def(
                    format!("{c}_loss_duration_deg"),
                    "deg",
                    MetricKind::Continuous,
                    format!(
                        "cam angle the {c} spent separated on the event (per revolution, worst)"
                    ),
                );
                def(
                    format!("{c}_loss_count"),
                    "-",
                    MetricKind::Count,
                    format!("separations of the {c} on the event (per revolution, worst)"),
                );
                def(
                    format!("{c}_max_gap_um"),
                    "µm",
                    MetricKind::Continuous,
                    format!("largest gap at the {c} on the event"),
                );
                def(
                    format!("{c}_force_max_n"),
                    "N",
                    MetricKind::Continuous,
                    format!("peak {c} force"),
                );
                def(
                    format!("{c}_force_min_n"),
                    "N",
                    MetricKind::Continuous,
                    format!("smallest {c} force on the event (the margin against loss)"),
                );
                n += CONTACT_METRICS;
            }
        }
        for (i, e) in network.elements.iter().enumerate() {
            if e.role == Role::CamContact && e.hertz.is_some() && hertz.is_none() {
                hertz = Some((i, n));
                def(
                    "cam_hertz_stress_max_mpa".into(),
                    "MPa",
                    MetricKind::Continuous,
                    "peak Hertz line-contact stress at the cam (seed 003, eq 16)".into(),
                );
                n += 1;
            }
        }
        if let Some(i) = network.find_role(Role::Seat) {
            seat = Some((i, n));
            def(
                "seating_velocity_m_s".into(),
                "m/s",
                MetricKind::Continuous,
                "valve velocity at its first impact on the seat after the event".into(),
            );
            def(
                "bounce_count".into(),
                "-",
                MetricKind::Count,
                "re-openings of the valve after first seating (per revolution, worst)".into(),
            );
            def(
                "bounce_height_um".into(),
                "µm",
                MetricKind::Continuous,
                "largest valve lift after first seating".into(),
            );
            def(
                "valve_bounce".into(),
                "-",
                MetricKind::Event,
                "1 if the valve re-opened after seating".into(),
            );
            def(
                "seat_force_max_n".into(),
                "N",
                MetricKind::Continuous,
                "peak seat force (seating impact)".into(),
            );
            n += SEAT_METRICS;
        }
        if let Some(i) = network.find_role(Role::ValveSpring) {
            spring = Some((i, n));
            def(
                "valve_spring_force_max_n".into(),
                "N",
                MetricKind::Continuous,
                "peak valve-spring force".into(),
            );
            n += 1;
        }
        let valve_first = n;
        def(
            "valve_accel_peak_m_s2".into(),
            "m/s²",
            MetricKind::Continuous,
            "peak |valve acceleration|".into(),
        );
        def(
            "valve_accel_rms_m_s2".into(),
            "m/s²",
            MetricKind::Continuous,
            "RMS valve acceleration over the measured revolutions".into(),
        );
        def(
            "valve_accel_rms_db".into(),
            "dB",
            MetricKind::Continuous,
            "RMS valve acceleration in dB re 1 µm/s²".into(),
        );
        def(
            "lift_deviation_max_mm".into(),
            "mm",
            MetricKind::Continuous,
            "largest |dynamic − kinematic| valve lift".into(),
        );
        def(
            "valve_velocity_max_m_s".into(),
            "m/s",
            MetricKind::Continuous,
            "peak |valve velocity|".into(),
        );
        n += VALVE_METRICS;
        for k in 1..=orders {
            def(
                format!("order_{k}_accel_m_s2"),
                "m/s²",
                MetricKind::Continuous,
                format!("amplitude of camshaft order {k} of valve acceleration"),
            );
            n += 1;
        }
        let safety_factor = n;
        def("spring_safety_factor".into(), "-", MetricKind::Continuous, "kinematic (spring force + gas force) / (inertia force) at the valve, smallest over the deceleration (seed 003, eq 10)".into());
        MetricLayout {
            metrics: m,
            contacts,
            hertz,
            seat,
            spring,
            valve_first,
            orders,
            safety_factor,
        }
    }

    /// Number of metrics.
    pub fn len(&self) -> usize {
        self.metrics.len()
    }

    /// True when there are none (never, for a real network).
    pub fn is_empty(&self) -> bool {
        self.metrics.is_empty()
    }

    /// Index of a metric by name.
    pub fn index(&self, name: &str) -> Option<usize> {
        self.metrics.iter().position(|m| m.name == name)
    }
}
