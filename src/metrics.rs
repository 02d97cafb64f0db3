//! What a trajectory is reduced to (DESIGN §2), shared by every backend.
//!
//! Contract: [`MetricLayout::new`] lists, for a network, every metric a variant yields at
//! one speed — its name (the column in `variants.csv`), unit, kind and meaning. The
//! integrators fill a `Vec<f64>` in exactly this order; [`Status`] says whether the
//! numbers mean anything. Names carry their unit as engineers write it.

use serde::{Deserialize, Serialize};

use crate::model::network::{Network, Role};

/// How a metric is summarised.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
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
    /// Hydraulic lash adjusters, in element order (the chambers' order); `first`: force
    /// max, force min, chamber pressure max, chamber pressure min ([`HYDRAULIC_METRICS`]).
    pub hydraulics: Vec<ContactSlots>,
    /// Cam contact element and the index of its Hertz stress metric.
    pub hertz: Option<(usize, usize)>,
    /// Seat element and the index of its first metric: seating velocity, bounce count,
    /// bounce height, valve bounce (event), seat force max, seating force peak.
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
    /// Index of the `coil_clash` event, followed by `coil_clash_force_max_n`: derived on
    /// the host from the coil-clash contacts' peak forces ([`MetricLayout::finish_derived`]).
    pub coil_clash: Option<usize>,
    /// Index of `valve_spring_shear_stress_max_mpa` and the Wahl-corrected shear stress
    /// per newton of spring force, Pa/N: derived on the host from the peak spring force.
    pub spring_shear_stress: Option<(usize, f64)>,
    /// Tappet and valve rotation and camshaft drive torque (seed 001), with a `[rotation]`
    /// section only ([`crate::integrate::rotation::RotationSlots`]).
    pub rotation: Option<crate::integrate::rotation::RotationSlots>,
}

/// Cam angle after the first seating impact over which the seat force counts as the
/// seating force, `seating_force_peak_n` (deg): the closing impact and any bounces of a
/// few degrees, but none of the later static load (cylinder pressure rises tens of
/// degrees of cam after an intake valve closes, over a hundred after an exhaust valve).
pub const SEATING_WINDOW_DEG: f64 = 10.0;

/// Metrics per monitored contact.
pub const CONTACT_METRICS: usize = 6;
/// Metrics per hydraulic lash adjuster.
pub const HYDRAULIC_METRICS: usize = 4;
/// Metrics of the seat.
pub const SEAT_METRICS: usize = 6;
/// Valve metrics before the orders.
pub const VALVE_METRICS: usize = 7;

/// A valve that lifts less than this share of its kinematic lift did not open: the train
/// does not follow its cam (a valve mass of 1e300 kg, say, or a spring that holds the valve
/// shut against the cam).
pub const OPENED_SHARE: f64 = 0.5;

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
            if matches!(e.role, Role::CoilClash | Role::DriveContact) {
                // Same six accumulators as a monitored contact, named for what they mean
                // here: these contacts open in normal running, so their opening is no loss.
                contacts.push(ContactSlots {
                    element: i,
                    first: n,
                });
                for (name, unit, kind, doc) in open_by_design_metrics(&e.name, e.role) {
                    def(name, unit, kind, doc);
                }
                n += CONTACT_METRICS;
            } else if matches!(e.role, Role::Contact | Role::CamContact) {
                let c = &e.name;
                contacts.push(ContactSlots {
                    element: i,
                    first: n,
                });
                def(
                    format!("{c}_loss"),
                    "-",
                    MetricKind::Event,
                    format!("1 if the {c} separated where the rigid train would hold it closed: this variant's own cam lift (eccentricity and profile error included) above its own clearance plus 10 µm and above the ramps"),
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
        // Every hydraulic lash adjuster: its force (always at least the plunger spring's,
        // so no loss to watch) and its chamber pressure, over the measured revolutions.
        let mut hydraulics = Vec::new();
        for (i, e) in network.elements.iter().enumerate() {
            if !matches!(e.law, crate::model::network::ElementLaw::Hydraulic(_)) {
                continue;
            }
            let c = &e.name;
            hydraulics.push(ContactSlots {
                element: i,
                first: n,
            });
            def(
                format!("{c}_force_max_n"),
                "N",
                MetricKind::Continuous,
                format!("peak {c} force (plunger spring plus chamber pressure)"),
            );
            def(
                format!("{c}_force_min_n"),
                "N",
                MetricKind::Continuous,
                format!("smallest {c} force (never below the plunger spring preload)"),
            );
            def(
                format!("{c}_pressure_max_bar"),
                "bar",
                MetricKind::Continuous,
                format!("peak chamber pressure of the {c}, gauge"),
            );
            def(
                format!("{c}_pressure_min_bar"),
                "bar",
                MetricKind::Continuous,
                format!(
                    "lowest chamber pressure of the {c}, gauge (below the gallery pressure:                      the check valve refills it; the model does not cavitate)"
                ),
            );
            n += HYDRAULIC_METRICS;
        }
        for (i, e) in network.elements.iter().enumerate() {
            if matches!(e.role, Role::CamContact | Role::DriveContact)
                && e.hertz.is_some()
                && hertz.is_none()
            {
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
                "valve velocity at its first impact on the seat after the lift peak, located inside the step where the seat deflection crosses zero and taken from the pre-impact side (worst over the measured revolutions; empty when the valve never returned to its seat)".into(),
            );
            def(
                "bounce_count".into(),
                "-",
                MetricKind::Count,
                "re-openings of the valve by more than 10 µm after its seating impact (per revolution, worst; empty when it never seated)".into(),
            );
            def(
                "bounce_height_um".into(),
                "µm",
                MetricKind::Continuous,
                "largest valve lift after its seating impact (empty when it never seated)".into(),
            );
            def(
                "valve_bounce".into(),
                "-",
                MetricKind::Event,
                "1 if the valve re-opened after seating (empty when it never seated)".into(),
            );
            def(
                "seat_force_max_n".into(),
                "N",
                MetricKind::Continuous,
                "peak seat force over the revolution (with gas force or a stiff spring: the static load, not the impact; empty when the valve never touched its seat)".into(),
            );
            def(
                "seating_force_peak_n".into(),
                "N",
                MetricKind::Continuous,
                format!("peak seat force within {SEATING_WINDOW_DEG}° of cam after the seating impact: the closing impact and its bounces (seed 004, fig. 22; empty when it never seated)"),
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
            "peak |valve acceleration|, between the samples where it peaks (parabola through three steps)".into(),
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
        def(
            "valve_lift_max_mm".into(),
            "mm",
            MetricKind::Continuous,
            "largest valve lift".into(),
        );
        def(
            "valve_not_following_cam".into(),
            "-",
            MetricKind::Event,
            format!(
                "1 if the valve did not follow its cam in some measured revolution: it lifted less than {:.0} % of its kinematic lift, or did not return to its seat after the lift peak",
                OPENED_SHARE * 100.0
            ),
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
        n += 1;
        let coil_clash = network
            .elements
            .iter()
            .any(|e| e.role == Role::CoilClash)
            .then(|| {
                def(
                    "coil_clash".into(),
                    "-",
                    MetricKind::Event,
                    "1 if any coil gap of the valve spring closed (coil clash)".into(),
                );
                def(
                    "coil_clash_force_max_n".into(),
                    "N",
                    MetricKind::Continuous,
                    "largest force between clashing coils (0: no clash)".into(),
                );
                n
            });
        let rotation = crate::integrate::rotation::RotationSlots::define(network, n, &mut def);
        MetricLayout {
            metrics: m,
            contacts,
            hydraulics,
            hertz,
            seat,
            spring,
            valve_first,
            orders,
            safety_factor,
            coil_clash,
            spring_shear_stress: None,
            rotation,
        }
    }

    /// Adds the `valve_spring_shear_stress_max_mpa` column: the peak spring force times
    /// `pa_per_newton`, the Wahl-corrected shear stress per newton (seed 003, eqs 11–12).
    /// No-op without a valve spring.
    pub fn with_spring_shear_stress(mut self, pa_per_newton: f64) -> MetricLayout {
        if self.spring.is_some() && self.spring_shear_stress.is_none() {
            self.spring_shear_stress = Some((self.metrics.len(), pa_per_newton));
            self.metrics.push(MetricDef {
                name: "valve_spring_shear_stress_max_mpa".into(),
                unit: "MPa",
                kind: MetricKind::Continuous,
                doc: "peak shear stress in the spring wire, Wahl-corrected, from the peak spring force (seed 003, eqs 11–12)".into(),
            });
        }
        self
    }

    /// Fills the metrics derived on the host from the integrated ones (coil clash from the
    /// clash contacts' peak forces, spring shear stress from the peak spring force), so
    /// both backends serve them without a shader change. Call on an ok variant's metrics.
    pub fn finish_derived(&self, metrics: &mut [f64]) {
        if let Some(i) = self.coil_clash {
            let peak = self
                .contacts
                .iter()
                .filter(|c| self.metrics[c.first].name.ends_with("_open_on_event"))
                .map(|c| metrics[c.first + 4])
                .fold(0.0f64, f64::max);
            metrics[i] = if peak > 0.0 { 1.0 } else { 0.0 };
            metrics[i + 1] = peak;
        }
        if let (Some((i, pa_per_n)), Some((_, f))) = (self.spring_shear_stress, self.spring) {
            metrics[i] = metrics[f] * pa_per_n * 1e-6;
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

/// The six columns of a contact that opens by design (a coil-clash gap, a desmodromic
/// drive contact), in the integrator's slot order: opened, duration open, openings,
/// largest gap, peak force, smallest force.
fn open_by_design_metrics(c: &str, role: Role) -> Vec<(String, &'static str, MetricKind, String)> {
    let (open, why) = if role == Role::CoilClash {
        ("open_on_event", "normal: the coils are clear of each other")
    } else {
        (
            "separated",
            "expected: the drive hands over between the opening and the closing cam",
        )
    };
    vec![
        (
            format!("{c}_{open}"),
            "-",
            MetricKind::Count,
            format!("1 if the {c} was open at some time on the event ({why})"),
        ),
        (
            format!("{c}_{open}_duration_deg"),
            "deg",
            MetricKind::Continuous,
            format!("cam angle the {c} spent open on the event (per revolution, worst)"),
        ),
        (
            format!("{c}_{open}_count"),
            "-",
            MetricKind::Count,
            format!("openings of the {c} on the event (per revolution, worst)"),
        ),
        (
            format!("{c}_max_gap_um"),
            "µm",
            MetricKind::Continuous,
            format!("largest gap at the {c} on the event"),
        ),
        (
            format!("{c}_force_max_n"),
            "N",
            MetricKind::Continuous,
            if role == Role::CoilClash {
                format!("peak force across the {c} (> 0: the coils clashed)")
            } else {
                format!("peak {c} force")
            },
        ),
        (
            format!("{c}_force_min_n"),
            "N",
            MetricKind::Continuous,
            format!("smallest {c} force on the event"),
        ),
    ]
}

/// What a backend recorded at the seat of one variant, in SI units.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SeatRecord {
    /// Measured revolutions in which the seating impact was found.
    pub revolutions_seated: f64,
    /// Largest impact speed, m/s.
    pub seating_velocity: f64,
    /// Bounces (per revolution, worst).
    pub bounces: f64,
    /// Largest lift after the impact, m.
    pub bounce_height: f64,
    /// Peak seat force, N.
    pub seat_force_max: f64,
    /// Peak seat force in the seating window, N.
    pub seating_force_peak: f64,
}

/// The [`SEAT_METRICS`] columns from a seat record, for both backends. A valve that never
/// returned to its seat has no seating velocity, bounce or seating force: those are NaN
/// (not observed), never 0; a seat never touched has no seat force either.
pub fn seat_metrics(out: &mut [f64], r: &SeatRecord) {
    let seated = r.revolutions_seated > 0.0;
    let observed = |x: f64| if seated { x } else { f64::NAN };
    out[0] = observed(r.seating_velocity);
    out[1] = observed(r.bounces);
    out[2] = observed(r.bounce_height * 1e6);
    out[3] = observed(if r.bounces > 0.0 { 1.0 } else { 0.0 });
    out[4] = if r.seat_force_max > 0.0 {
        r.seat_force_max
    } else {
        f64::NAN
    };
    out[5] = observed(r.seating_force_peak);
}

/// `valve_not_following_cam`: 1 when the valve's largest lift `lift_max` (m) is below
/// [`OPENED_SHARE`] of its kinematic lift (or not a number), or when (with a seat) it returned to its seat
/// in fewer than all of the measured revolutions (`seated = (revolutions seated,
/// measured revolutions)`); else 0.
pub fn not_following_cam(
    lift_max: f64,
    kinematic_lift_max: f64,
    seated: Option<(f64, f64)>,
) -> f64 {
    let opened = lift_max >= OPENED_SHARE * kinematic_lift_max;
    let returned = seated.is_none_or(|(n, of)| n >= of);
    if opened && returned {
        0.0
    } else {
        1.0
    }
}

/// Where a deflection that goes from `d0` to `d1` over one step crosses zero, as the
/// fraction of the step from `d0` (linear between the samples); 0.5 when the samples do
/// not straddle zero (a contact opened by its damping alone).
#[inline(always)]
pub fn crossing_fraction(d0: f64, d1: f64) -> f64 {
    if (d0 > 0.0) != (d1 > 0.0) && d0 != d1 {
        (d0 / (d0 - d1)).clamp(0.0, 1.0)
    } else {
        0.5
    }
}

/// Where a contact force released by its damping reaches zero, as the fraction of the
/// step after the sample of force `f0`, extrapolated from that sample and the one before
/// (`f_before`); 0.5 when the force was not falling.
///
/// Without a damping fade-in (`damping_depth_um = 0`) a separating contact's damping
/// pulls its force to zero while the deflection is still positive (micrometres, at the
/// seeds' damping and separation speeds): the contact opens there, not where the
/// deflection crosses zero, and the deflection's samples do not tell where.
#[inline(always)]
pub fn release_fraction(f_before: f64, f0: f64) -> f64 {
    if f_before > f0 && f0 > 0.0 {
        (f0 / (f_before - f0)).min(1.0)
    } else {
        0.5
    }
}

/// The fraction of the step between two samples during which a contact was open, from
/// its state at both (`was_open`, `open`), its deflection `d0`, `d1` and its force at
/// the first sample and the one before it (`f0`, `f_before`): the contact is taken to
/// open where its force reaches zero ([`release_fraction`]) when the deflection is still
/// positive at both, else where the deflection crosses zero, so a loss duration is
/// interpolated rather than counted in whole steps.
#[inline(always)]
pub fn open_share(was_open: bool, open: bool, d0: f64, d1: f64, f_before: f64, f0: f64) -> f64 {
    match (was_open, open) {
        (true, true) => 1.0,
        (false, false) => 0.0,
        (true, false) => crossing_fraction(d0, d1),
        (false, true) => {
            if d0 > 0.0 && d1 > 0.0 {
                1.0 - release_fraction(f_before, f0)
            } else {
                1.0 - crossing_fraction(d0, d1)
            }
        }
    }
}

/// The largest |y| of a smooth signal sampled at `y0, y1, y2` (equal steps) near `y1`: where
/// `y1` is a local extremum, the vertex of the parabola through the three samples, else
/// `|y1|`. A peak read at the samples alone is low by up to `1 − cos(ω·Δt/2)` for a
/// vibration at ω (0.8 % at the default ω_max·Δt = 0.25); the parabola leaves
/// O((ω·Δt)³).
#[inline(always)]
pub fn peak_between(y0: f64, y1: f64, y2: f64) -> f64 {
    let curvature = y0 - 2.0 * y1 + y2;
    let maximum = y1 >= y0 && y1 >= y2 && curvature < 0.0;
    let minimum = y1 <= y0 && y1 <= y2 && curvature > 0.0;
    if maximum || minimum {
        let d = y2 - y0;
        (y1 - d * d / (8.0 * curvature)).abs()
    } else {
        y1.abs()
    }
}

/// The `status_detail` of an ok variant whose valve did not follow its cam (from its
/// metrics), or `None`.
pub fn following_detail(layout: &MetricLayout, metrics: &[f64]) -> Option<String> {
    let at = |name: &str| layout.index(name).map(|i| metrics[i]);
    if at("valve_not_following_cam") != Some(1.0) {
        return None;
    }
    let lift = at("valve_lift_max_mm").unwrap_or(f64::NAN);
    let shortfall = at("lift_deviation_max_mm").unwrap_or(f64::NAN);
    // A valve that lifted less than half its kinematic lift falls short of it by more
    // than it lifted: the largest lift deviation exceeds the largest lift.
    let opened = lift >= shortfall;
    let never_seated = layout.seat.is_some_and(|(_, s)| metrics[s].is_nan());
    Some(if !opened {
        format!(
            "the valve did not follow its cam: it did not open (largest lift {lift:.3} mm, {shortfall:.3} mm short of its kinematic lift)"
        )
    } else if never_seated {
        "the valve did not follow its cam: it never returned to its seat after the lift peak".into()
    } else {
        "the valve did not follow its cam: it did not return to its seat in every measured revolution"
            .into()
    })
}
