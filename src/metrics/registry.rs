//! The metric registry: every metric a variant yields, defined once, as one row of a table.
//!
//! Contract: [`REGISTRY`] lists, in column order within each [`Scope`], every metric —
//! its column name (a template: `{c}` is the element's name, `{k}` the camshaft order),
//! unit, kind, the element role it belongs to ([`Scope`]), how the integrators reduce it
//! across the measured steps ([`Reduce`]), which reduced quantity of a variant it reads
//! ([`Quantity`]) and how that quantity is finished into the column's value
//! ([`Finish`], [`Observed`], the unit's scale). From this table alone
//! [`crate::metrics::MetricLayout`] derives the columns of a network (so the
//! `variants.csv` header and the `summary.json` metrics) and finishes a variant's
//! [`crate::metrics::Reduced`] record into its metric vector, for the CPU and the GPU
//! backend alike. The report names metrics through these constants
//! (`CONTACT_FORCE_MIN.of("cam_contact")`), so renaming or removing a row is a compile
//! error there, not a chart silently left out.
//!
//! The per-step accumulation (the integrators' hot loops, and the shader's accumulator
//! structs) is not generated from the table. Adding a metric therefore costs:
//!
//! - over a quantity the integrators already reduce (another unit, a flag, a per-element
//!   column): this file alone — the row's constant and its line in [`REGISTRY`];
//! - over a new quantity: its [`Quantity`] variant here; its field in the record
//!   (`src/metrics.rs`, [`crate::metrics::Reduced`]) and its arm in the finish's
//!   exhaustive match, which the compiler asks for; its accumulator in the CPU backend
//!   (`src/integrate/cpu.rs`) and in the shader (`shaders/integrate.wgsl` with its
//!   mirrored struct in `src/integrate/gpu/layout.rs`, checked by reflection); and the
//!   record's field filled in `src/integrate/gpu/mod.rs` — both backends' record
//!   literals fail to compile until it is.

use serde::{Deserialize, Serialize};

use super::MetricKind;

/// A column's unit and its scale from the unit the reduced record keeps the quantity in
/// (SI, angles in degrees, counts).
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Unit {
    /// As engineers write it (`variants.csv` documentation, `summary.json`).
    pub symbol: &'static str,
    /// Column value per unit of the record's quantity (µm per m: 1e6).
    pub per_base: f64,
}

impl Unit {
    /// Dimensionless: flags, counts, ratios.
    pub const NONE: Unit = Unit::base("-");
    /// Degrees of cam angle or of rotation.
    pub const DEG: Unit = Unit::base("deg");
    /// Micrometres, from metres.
    pub const UM: Unit = Unit {
        symbol: "µm",
        per_base: 1e6,
    };
    /// Millimetres, from metres.
    pub const MM: Unit = Unit {
        symbol: "mm",
        per_base: 1e3,
    };
    /// Newtons.
    pub const N: Unit = Unit::base("N");
    /// Newton metres.
    pub const NM: Unit = Unit::base("N·m");
    /// Bar, from pascals.
    pub const BAR: Unit = Unit {
        symbol: "bar",
        per_base: 1e-5,
    };
    /// Megapascals, from pascals.
    pub const MPA: Unit = Unit {
        symbol: "MPa",
        per_base: 1e-6,
    };
    /// Metres per second.
    pub const M_S: Unit = Unit::base("m/s");
    /// Metres per second squared.
    pub const M_S2: Unit = Unit::base("m/s²");
    /// Decibels (the level itself is [`Finish::Decibel`]).
    pub const DB: Unit = Unit::base("dB");
    /// Revolutions per minute.
    pub const RPM: Unit = Unit::base("rev/min");
    /// Watts.
    pub const W: Unit = Unit::base("W");

    /// A unit the record already keeps its quantity in.
    const fn base(symbol: &'static str) -> Unit {
        Unit {
            symbol,
            per_base: 1.0,
        }
    }
}

/// The element role or part of the train a row belongs to: which instances of the
/// network carry it, and in which pass of the layout its columns come.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Scope {
    /// Each contact that must stay closed on the event (roles `Contact`, `CamContact`).
    Contact,
    /// Each coil-clash gap of a spring chain (role `CoilClash`): open in normal running.
    CoilGap,
    /// Each contact of a positive drive (role `DriveContact`): opens by design.
    DriveContact,
    /// Each hydraulic lash adjuster.
    Hydraulic,
    /// The first cam (or drive) contact with a Hertz geometry.
    CamHertz,
    /// The valve seat.
    Seat,
    /// The valve spring.
    ValveSpring,
    /// The valve (always present).
    Valve,
    /// Each camshaft order `k = 1..=orders` of valve acceleration.
    Order,
    /// Kinematic figures of the variant at the speed, computed by the pipeline from the
    /// network and the excitation, not integrated.
    Kinematic,
    /// The coil clash as a whole, with coil-clash gaps only.
    CoilClash,
    /// Tappet and valve rotation (seed 001), with a `[rotation]` section only.
    Rotation,
    /// The camshaft drive torque and the cam friction's power (seed 001): with a
    /// `[rotation]` section, or a `[camshaft_drive]` section on any topology. One set of
    /// rows for both, so each column name is one row.
    CamshaftDrive,
    /// The power of every friction element, with a `[rotation]` section only (after the
    /// drive's columns).
    Friction,
    /// The spring wire's shear stress, where the spring's wire is given.
    SpringShear,
}

/// How a metric reduces the measured steps (what its accumulator does).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum Reduce {
    /// Largest sample (peaks between samples interpolated where the accumulator says so).
    Max,
    /// Smallest sample.
    Min,
    /// 1 once the condition was seen.
    Flag,
    /// Events counted per revolution; the worst revolution.
    Count,
    /// Cam angle spent in a state per revolution; the worst revolution.
    Duration,
    /// Root mean square over the measured steps.
    Rms,
    /// Mean over the measured steps.
    Mean,
    /// Amplitude of a camshaft order (running Fourier sums over whole revolutions).
    Amplitude,
    /// Net change over the measured revolutions, per revolution.
    PerRevolution,
    /// Not over steps: over the nominal cam table.
    Kinematic,
    /// From other reduced quantities of the variant.
    Derived,
}

/// A variant's reduced quantity that a column reads, in the record's unit: the
/// accumulators' outcome, from either backend ([`crate::metrics::Reduced`]).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum Quantity {
    /// 1 once the contact opened on the event.
    ContactOpened,
    /// Worst revolution's cam angle open on the event, deg.
    ContactOpenDuration,
    /// Worst revolution's openings on the event.
    ContactOpenings,
    /// Largest gap on the event, m.
    ContactGapMax,
    /// Peak force, N.
    ContactForceMax,
    /// Smallest force on the event, N (infinite when the event was never seen).
    ContactForceMin,
    /// Lash adjuster's peak force, N.
    HydraulicForceMax,
    /// Lash adjuster's smallest force, N.
    HydraulicForceMin,
    /// Peak chamber pressure, Pa gauge.
    ChamberPressureMax,
    /// Lowest chamber pressure, Pa gauge.
    ChamberPressureMin,
    /// Peak Hertz stress at the cam, Pa.
    HertzStressMax,
    /// Largest seating impact speed, m/s.
    SeatingVelocity,
    /// Worst revolution's bounces.
    Bounces,
    /// Largest lift after the seating impact, m.
    BounceHeight,
    /// Peak seat force, N.
    SeatForceMax,
    /// Peak seat force in the seating window, N.
    SeatingForcePeak,
    /// Peak valve-spring force, N.
    SpringForceMax,
    /// Peak |valve acceleration|, m/s².
    ValveAccelPeak,
    /// RMS valve acceleration, m/s².
    ValveAccelRms,
    /// Largest |dynamic − kinematic| valve lift, m.
    LiftDeviationMax,
    /// Peak |valve velocity|, m/s.
    ValveVelocityMax,
    /// Largest valve lift, m.
    ValveLiftMax,
    /// 1 when the valve did not follow its cam ([`crate::metrics::not_following_cam`]).
    ValveNotFollowingCam,
    /// Amplitude of camshaft order k of valve acceleration, m/s².
    OrderAmplitude,
    /// Kinematic spring safety factor: filled by the pipeline
    /// (`crate::integrate::spring_safety_factor`); NaN from the integrators.
    SpringSafetyFactor,
    /// Largest force across the coil-clash gaps, N (0: no clash).
    CoilClashForceMax,
    /// Wahl-corrected shear stress at the peak spring force, Pa.
    SpringShearStress,
    /// Tappet rotation per camshaft revolution, deg.
    TappetRotation,
    /// Valve rotation per camshaft revolution, deg.
    ValveRotation,
    /// Tappet's mean rotational speed, rev/min.
    TappetSpeed,
    /// Valve's mean rotational speed, rev/min.
    ValveSpeed,
    /// Peak camshaft drive torque, N·m.
    TorqueMax,
    /// Smallest camshaft drive torque, N·m.
    TorqueMin,
    /// Mean camshaft drive torque, N·m.
    TorqueMean,
    /// Mean friction power at the cam contact, W.
    CamFrictionPowerMean,
    /// Mean friction power of all friction elements, W.
    FrictionPowerMean,
}

/// How a quantity becomes the column's value (after [`Observed`]).
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum Finish {
    /// The quantity times the unit's scale ([`Unit::per_base`]).
    Value,
    /// 1 where the quantity is positive, else 0.
    Flag,
    /// `20·log10(x / reference)`, the ratio floored at 1e-30 (a level in dB).
    Decibel {
        /// Reference level, in the quantity's unit.
        reference: f64,
    },
    /// 1 where |quantity| is below the threshold, else 0.
    Below {
        /// Threshold, in the quantity's unit.
        threshold: f64,
    },
}

/// Where a column has no value (NaN: not observed, never 0).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum Observed {
    /// Always observed.
    Always,
    /// Only where the valve returned to its seat in some measured revolution.
    Seated,
    /// Only where the quantity is positive (a seat never touched has no seat force).
    Positive,
    /// Only where the quantity is finite (a contact's smallest force on an event it
    /// never saw).
    Finite,
}

/// One metric: one row of the registry.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct MetricSpec {
    /// Element role or part it belongs to.
    pub scope: Scope,
    /// Column name; `{c}` is the element's name, `{k}` the camshaft order.
    pub name: &'static str,
    /// Unit.
    pub unit: Unit,
    /// How it is summarised.
    pub kind: MetricKind,
    /// How the measured steps reduce to it.
    pub reduce: Reduce,
    /// The reduced quantity it reads.
    pub quantity: Quantity,
    /// How that quantity is finished.
    pub finish: Finish,
    /// Where it has no value.
    pub observed: Observed,
    /// Meaning, with the placeholders of [`MetricSpec::name`] and `{seating_window_deg}`,
    /// `{opened_percent}`, `{rotating_deg_per_rev}` for the constants they name.
    pub doc: &'static str,
}

impl MetricSpec {
    /// The column name of a row that belongs to no element or order.
    pub fn named(&self) -> &'static str {
        debug_assert!(!self.name.contains('{'), "{} is a template", self.name);
        self.name
    }

    /// The column name for element `c` (a `{c}` row).
    pub fn of(&self, c: &str) -> String {
        self.name.replace("{c}", c)
    }

    /// The column name for camshaft order `k` (a `{k}` row).
    pub fn order(&self, k: usize) -> String {
        self.name.replace("{k}", &k.to_string())
    }

    /// The element a column of this `{c}` row names (`cam_contact` for
    /// `cam_contact_force_min_n` and [`CONTACT_FORCE_MIN`]), or `None`.
    pub fn element_of<'a>(&self, column: &'a str) -> Option<&'a str> {
        let (before, after) = self.name.split_once("{c}")?;
        column.strip_prefix(before)?.strip_suffix(after)
    }

    /// True where `column` is a column of this row (for some element or order).
    pub fn names(&self, column: &str) -> bool {
        if self.name.contains("{c}") {
            self.element_of(column).is_some_and(|c| !c.is_empty())
        } else if let Some((before, after)) = self.name.split_once("{k}") {
            column
                .strip_prefix(before)
                .and_then(|r| r.strip_suffix(after))
                .is_some_and(|k| k.parse::<usize>().is_ok())
        } else {
            column == self.name
        }
    }

    /// The column's value from its quantity `x`; `seated` says whether the valve
    /// returned to its seat ([`Observed::Seated`]).
    #[inline]
    pub fn finish_value(&self, x: f64, seated: bool) -> f64 {
        let observed = match self.observed {
            Observed::Always => true,
            Observed::Seated => seated,
            Observed::Positive => x > 0.0,
            Observed::Finite => x.is_finite(),
        };
        if !observed {
            return f64::NAN;
        }
        match self.finish {
            Finish::Value => x * self.unit.per_base,
            Finish::Flag => {
                if x > 0.0 {
                    1.0
                } else {
                    0.0
                }
            }
            Finish::Decibel { reference } => 20.0 * (x / reference).max(1e-30).log10(),
            Finish::Below { threshold } => {
                if x.abs() < threshold {
                    1.0
                } else {
                    0.0
                }
            }
        }
    }
}

/// A row, with the fields most rows share.
const fn row(
    scope: Scope,
    name: &'static str,
    unit: Unit,
    kind: MetricKind,
    reduce: Reduce,
    quantity: Quantity,
    doc: &'static str,
) -> MetricSpec {
    MetricSpec {
        scope,
        name,
        unit,
        kind,
        reduce,
        quantity,
        finish: Finish::Value,
        observed: Observed::Always,
        doc,
    }
}

/// The same row, with another finish.
const fn finished(mut spec: MetricSpec, finish: Finish) -> MetricSpec {
    spec.finish = finish;
    spec
}

/// The same row, observed only where `observed` says.
const fn observed(mut spec: MetricSpec, observed: Observed) -> MetricSpec {
    spec.observed = observed;
    spec
}

use MetricKind::{Continuous, Count, Event};
use Quantity as Q;
use Reduce as R;

// --- Monitored contacts -------------------------------------------------------------

/// `{c}_loss`.
pub const CONTACT_LOSS: MetricSpec = row(Scope::Contact, "{c}_loss", Unit::NONE, Event, R::Flag, Q::ContactOpened,
    "1 if the {c} separated where the rigid train would hold it closed: this variant's own cam lift (eccentricity and profile error included) above its own clearance plus 10 µm and above the ramps");
/// `{c}_loss_duration_deg`.
pub const CONTACT_LOSS_DURATION: MetricSpec = row(
    Scope::Contact,
    "{c}_loss_duration_deg",
    Unit::DEG,
    Continuous,
    R::Duration,
    Q::ContactOpenDuration,
    "cam angle the {c} spent separated on the event (per revolution, worst)",
);
/// `{c}_loss_count`.
pub const CONTACT_LOSS_COUNT: MetricSpec = row(
    Scope::Contact,
    "{c}_loss_count",
    Unit::NONE,
    Count,
    R::Count,
    Q::ContactOpenings,
    "separations of the {c} on the event (per revolution, worst)",
);
/// `{c}_max_gap_um`.
pub const CONTACT_GAP_MAX: MetricSpec = row(
    Scope::Contact,
    "{c}_max_gap_um",
    Unit::UM,
    Continuous,
    R::Max,
    Q::ContactGapMax,
    "largest gap at the {c} on the event",
);
/// `{c}_force_max_n`.
pub const CONTACT_FORCE_MAX: MetricSpec = row(
    Scope::Contact,
    "{c}_force_max_n",
    Unit::N,
    Continuous,
    R::Max,
    Q::ContactForceMax,
    "peak {c} force",
);
/// `{c}_force_min_n`: the margin against loss.
pub const CONTACT_FORCE_MIN: MetricSpec = observed(
    row(
        Scope::Contact,
        "{c}_force_min_n",
        Unit::N,
        Continuous,
        R::Min,
        Q::ContactForceMin,
        "smallest {c} force on the event (the margin against loss)",
    ),
    Observed::Finite,
);

// --- Coil-clash gaps (open by design) ------------------------------------------------

/// `{c}_open_on_event`.
pub const COIL_GAP_OPEN: MetricSpec = row(
    Scope::CoilGap,
    "{c}_open_on_event",
    Unit::NONE,
    Count,
    R::Flag,
    Q::ContactOpened,
    "1 if the {c} was open at some time on the event (normal: the coils are clear of each other)",
);
/// `{c}_open_on_event_duration_deg`.
pub const COIL_GAP_OPEN_DURATION: MetricSpec = row(
    Scope::CoilGap,
    "{c}_open_on_event_duration_deg",
    Unit::DEG,
    Continuous,
    R::Duration,
    Q::ContactOpenDuration,
    "cam angle the {c} spent open on the event (per revolution, worst)",
);
/// `{c}_open_on_event_count`.
pub const COIL_GAP_OPEN_COUNT: MetricSpec = row(
    Scope::CoilGap,
    "{c}_open_on_event_count",
    Unit::NONE,
    Count,
    R::Count,
    Q::ContactOpenings,
    "openings of the {c} on the event (per revolution, worst)",
);
/// `{c}_max_gap_um` of a coil gap.
pub const COIL_GAP_MAX: MetricSpec = row(
    Scope::CoilGap,
    "{c}_max_gap_um",
    Unit::UM,
    Continuous,
    R::Max,
    Q::ContactGapMax,
    "largest gap at the {c} on the event",
);
/// `{c}_force_max_n` of a coil gap.
pub const COIL_GAP_FORCE_MAX: MetricSpec = row(
    Scope::CoilGap,
    "{c}_force_max_n",
    Unit::N,
    Continuous,
    R::Max,
    Q::ContactForceMax,
    "peak force across the {c} (> 0: the coils clashed)",
);
/// `{c}_force_min_n` of a coil gap.
pub const COIL_GAP_FORCE_MIN: MetricSpec = observed(
    row(
        Scope::CoilGap,
        "{c}_force_min_n",
        Unit::N,
        Continuous,
        R::Min,
        Q::ContactForceMin,
        "smallest {c} force on the event",
    ),
    Observed::Finite,
);

// --- Drive contacts (desmodromic, open by design) ------------------------------------

/// `{c}_separated`.
pub const DRIVE_SEPARATED: MetricSpec = row(Scope::DriveContact, "{c}_separated", Unit::NONE, Count, R::Flag, Q::ContactOpened,
    "1 if the {c} was open at some time on the event (expected: the drive hands over between the opening and the closing cam)");
/// `{c}_separated_duration_deg`.
pub const DRIVE_SEPARATED_DURATION: MetricSpec = row(
    Scope::DriveContact,
    "{c}_separated_duration_deg",
    Unit::DEG,
    Continuous,
    R::Duration,
    Q::ContactOpenDuration,
    "cam angle the {c} spent open on the event (per revolution, worst)",
);
/// `{c}_separated_count`.
pub const DRIVE_SEPARATED_COUNT: MetricSpec = row(
    Scope::DriveContact,
    "{c}_separated_count",
    Unit::NONE,
    Count,
    R::Count,
    Q::ContactOpenings,
    "openings of the {c} on the event (per revolution, worst)",
);
/// `{c}_max_gap_um` of a drive contact.
pub const DRIVE_GAP_MAX: MetricSpec = row(
    Scope::DriveContact,
    "{c}_max_gap_um",
    Unit::UM,
    Continuous,
    R::Max,
    Q::ContactGapMax,
    "largest gap at the {c} on the event",
);
/// `{c}_force_max_n` of a drive contact.
pub const DRIVE_FORCE_MAX: MetricSpec = row(
    Scope::DriveContact,
    "{c}_force_max_n",
    Unit::N,
    Continuous,
    R::Max,
    Q::ContactForceMax,
    "peak {c} force",
);
/// `{c}_force_min_n` of a drive contact.
pub const DRIVE_FORCE_MIN: MetricSpec = observed(
    row(
        Scope::DriveContact,
        "{c}_force_min_n",
        Unit::N,
        Continuous,
        R::Min,
        Q::ContactForceMin,
        "smallest {c} force on the event",
    ),
    Observed::Finite,
);

// --- Hydraulic lash adjusters --------------------------------------------------------

/// `{c}_force_max_n` of a lash adjuster.
pub const HYDRAULIC_FORCE_MAX: MetricSpec = row(
    Scope::Hydraulic,
    "{c}_force_max_n",
    Unit::N,
    Continuous,
    R::Max,
    Q::HydraulicForceMax,
    "peak {c} force (plunger spring plus chamber pressure)",
);
/// `{c}_force_min_n` of a lash adjuster.
pub const HYDRAULIC_FORCE_MIN: MetricSpec = row(
    Scope::Hydraulic,
    "{c}_force_min_n",
    Unit::N,
    Continuous,
    R::Min,
    Q::HydraulicForceMin,
    "smallest {c} force (never below the plunger spring preload)",
);
/// `{c}_pressure_max_bar`.
pub const CHAMBER_PRESSURE_MAX: MetricSpec = row(
    Scope::Hydraulic,
    "{c}_pressure_max_bar",
    Unit::BAR,
    Continuous,
    R::Max,
    Q::ChamberPressureMax,
    "peak chamber pressure of the {c}, gauge",
);
/// `{c}_pressure_min_bar`.
pub const CHAMBER_PRESSURE_MIN: MetricSpec = row(Scope::Hydraulic, "{c}_pressure_min_bar", Unit::BAR, Continuous, R::Min, Q::ChamberPressureMin,
    "lowest chamber pressure of the {c}, gauge (below the gallery pressure: the check valve refills it; the model does not cavitate)");

// --- Cam ----------------------------------------------------------------------------

/// `cam_hertz_stress_max_mpa`.
pub const CAM_HERTZ_STRESS_MAX: MetricSpec = row(
    Scope::CamHertz,
    "cam_hertz_stress_max_mpa",
    Unit::MPA,
    Continuous,
    R::Max,
    Q::HertzStressMax,
    "peak Hertz line-contact stress at the cam (seed 003, eq 16)",
);

// --- Seat ---------------------------------------------------------------------------

/// `seating_velocity_m_s`.
pub const SEATING_VELOCITY: MetricSpec = observed(row(Scope::Seat, "seating_velocity_m_s", Unit::M_S, Continuous, R::Max, Q::SeatingVelocity,
    "valve velocity at its first impact on the seat after the lift peak, located inside the step where the seat deflection crosses zero and taken from the pre-impact side (worst over the measured revolutions; empty when the valve never returned to its seat)"), Observed::Seated);
/// `bounce_count`.
pub const BOUNCE_COUNT: MetricSpec = observed(row(Scope::Seat, "bounce_count", Unit::NONE, Count, R::Count, Q::Bounces,
    "re-openings of the valve by more than 10 µm after its seating impact (per revolution, worst; empty when it never seated)"), Observed::Seated);
/// `bounce_height_um`.
pub const BOUNCE_HEIGHT: MetricSpec = observed(
    row(
        Scope::Seat,
        "bounce_height_um",
        Unit::UM,
        Continuous,
        R::Max,
        Q::BounceHeight,
        "largest valve lift after its seating impact (empty when it never seated)",
    ),
    Observed::Seated,
);
/// `valve_bounce`.
pub const VALVE_BOUNCE: MetricSpec = observed(
    finished(
        row(
            Scope::Seat,
            "valve_bounce",
            Unit::NONE,
            Event,
            R::Flag,
            Q::Bounces,
            "1 if the valve re-opened after seating (empty when it never seated)",
        ),
        Finish::Flag,
    ),
    Observed::Seated,
);
/// `seat_force_max_n`.
pub const SEAT_FORCE_MAX: MetricSpec = observed(row(Scope::Seat, "seat_force_max_n", Unit::N, Continuous, R::Max, Q::SeatForceMax,
    "peak seat force over the revolution (with gas force or a stiff spring: the static load, not the impact; empty when the valve never touched its seat)"), Observed::Positive);
/// `seating_force_peak_n`.
pub const SEATING_FORCE_PEAK: MetricSpec = observed(row(Scope::Seat, "seating_force_peak_n", Unit::N, Continuous, R::Max, Q::SeatingForcePeak,
    "peak seat force within {seating_window_deg}° of cam after the seating impact: the closing impact and its bounces (seed 004, fig. 22; empty when it never seated)"), Observed::Seated);

// --- Valve spring -------------------------------------------------------------------

/// `valve_spring_force_max_n`.
pub const VALVE_SPRING_FORCE_MAX: MetricSpec = row(
    Scope::ValveSpring,
    "valve_spring_force_max_n",
    Unit::N,
    Continuous,
    R::Max,
    Q::SpringForceMax,
    "peak valve-spring force",
);

// --- Valve --------------------------------------------------------------------------

/// `valve_accel_peak_m_s2`.
pub const VALVE_ACCEL_PEAK: MetricSpec = row(
    Scope::Valve,
    "valve_accel_peak_m_s2",
    Unit::M_S2,
    Continuous,
    R::Max,
    Q::ValveAccelPeak,
    "peak |valve acceleration|, between the samples where it peaks (parabola through three steps)",
);
/// `valve_accel_rms_m_s2`.
pub const VALVE_ACCEL_RMS: MetricSpec = row(
    Scope::Valve,
    "valve_accel_rms_m_s2",
    Unit::M_S2,
    Continuous,
    R::Rms,
    Q::ValveAccelRms,
    "RMS valve acceleration over the measured revolutions",
);
/// `valve_accel_rms_db`.
pub const VALVE_ACCEL_RMS_DB: MetricSpec = finished(
    row(
        Scope::Valve,
        "valve_accel_rms_db",
        Unit::DB,
        Continuous,
        R::Rms,
        Q::ValveAccelRms,
        "RMS valve acceleration in dB re 1 µm/s²",
    ),
    Finish::Decibel { reference: 1e-6 },
);
/// `lift_deviation_max_mm`.
pub const LIFT_DEVIATION_MAX: MetricSpec = row(
    Scope::Valve,
    "lift_deviation_max_mm",
    Unit::MM,
    Continuous,
    R::Max,
    Q::LiftDeviationMax,
    "largest |dynamic − kinematic| valve lift",
);
/// `valve_velocity_max_m_s`.
pub const VALVE_VELOCITY_MAX: MetricSpec = row(
    Scope::Valve,
    "valve_velocity_max_m_s",
    Unit::M_S,
    Continuous,
    R::Max,
    Q::ValveVelocityMax,
    "peak |valve velocity|",
);
/// `valve_lift_max_mm`.
pub const VALVE_LIFT_MAX: MetricSpec = row(
    Scope::Valve,
    "valve_lift_max_mm",
    Unit::MM,
    Continuous,
    R::Max,
    Q::ValveLiftMax,
    "largest valve lift",
);
/// `valve_not_following_cam`.
pub const VALVE_NOT_FOLLOWING_CAM: MetricSpec = row(Scope::Valve, "valve_not_following_cam", Unit::NONE, Event, R::Flag, Q::ValveNotFollowingCam,
    "1 if the valve did not follow its cam in some measured revolution: it lifted less than {opened_percent} % of its kinematic lift, or did not return to its seat after the lift peak");

// --- Camshaft orders ----------------------------------------------------------------

/// `order_{k}_accel_m_s2`.
pub const ORDER_ACCEL: MetricSpec = row(
    Scope::Order,
    "order_{k}_accel_m_s2",
    Unit::M_S2,
    Continuous,
    R::Amplitude,
    Q::OrderAmplitude,
    "amplitude of camshaft order {k} of valve acceleration",
);

// --- Kinematic ----------------------------------------------------------------------

/// `spring_safety_factor`.
pub const SPRING_SAFETY_FACTOR: MetricSpec = row(Scope::Kinematic, "spring_safety_factor", Unit::NONE, Continuous, R::Kinematic, Q::SpringSafetyFactor,
    "kinematic (spring force + gas force) / (inertia force) at the valve, smallest over the deceleration (seed 003, eq 10)");

// --- Coil clash ---------------------------------------------------------------------

/// `coil_clash`.
pub const COIL_CLASH: MetricSpec = finished(
    row(
        Scope::CoilClash,
        "coil_clash",
        Unit::NONE,
        Event,
        R::Derived,
        Q::CoilClashForceMax,
        "1 if any coil gap of the valve spring closed (coil clash)",
    ),
    Finish::Flag,
);
/// `coil_clash_force_max_n`.
pub const COIL_CLASH_FORCE_MAX: MetricSpec = row(
    Scope::CoilClash,
    "coil_clash_force_max_n",
    Unit::N,
    Continuous,
    R::Derived,
    Q::CoilClashForceMax,
    "largest force between clashing coils (0: no clash)",
);

// --- Rotation and camshaft drive (seed 001) -------------------------------------------

/// `tappet_rotation_deg_per_rev`.
pub const TAPPET_ROTATION: MetricSpec = row(Scope::Rotation, "tappet_rotation_deg_per_rev", Unit::DEG, Continuous, R::PerRevolution, Q::TappetRotation,
    "rotation of the tappet about its axis per camshaft revolution, mean over the measured revolutions (signed: + is the way the cam friction turns the tappet for a positive offset)");
/// `valve_rotation_deg_per_rev`.
pub const VALVE_ROTATION: MetricSpec = row(Scope::Rotation, "valve_rotation_deg_per_rev", Unit::DEG, Continuous, R::PerRevolution, Q::ValveRotation,
    "rotation of the valve about its axis per camshaft revolution, mean over the measured revolutions (signed: + is the way the cam friction turns the tappet for a positive offset)");
/// `tappet_rotation_speed_rpm`.
pub const TAPPET_ROTATION_SPEED: MetricSpec = row(
    Scope::Rotation,
    "tappet_rotation_speed_rpm",
    Unit::RPM,
    Continuous,
    R::PerRevolution,
    Q::TappetSpeed,
    "mean rotational speed of the tappet about its axis",
);
/// `valve_rotation_speed_rpm`.
pub const VALVE_ROTATION_SPEED: MetricSpec = row(
    Scope::Rotation,
    "valve_rotation_speed_rpm",
    Unit::RPM,
    Continuous,
    R::PerRevolution,
    Q::ValveSpeed,
    "mean rotational speed of the valve about its axis",
);
/// `valve_not_rotating`.
pub const VALVE_NOT_ROTATING: MetricSpec = finished(row(Scope::Rotation, "valve_not_rotating", Unit::NONE, Event, R::Flag, Q::ValveRotation,
    "1 if the valve turned less than {rotating_deg_per_rev}° per camshaft revolution (either way)"),
    Finish::Below { threshold: crate::model::friction::ROTATING_DEG_PER_REV });
// --- Camshaft drive ([rotation], or [camshaft_drive] on any topology) ----------------

/// `camshaft_torque_max_nm`.
pub const CAMSHAFT_TORQUE_MAX: MetricSpec = row(Scope::CamshaftDrive, "camshaft_torque_max_nm", Unit::NM, Continuous, R::Max, Q::TorqueMax,
    "peak camshaft drive torque of this lobe: each cam contact's force × its lever ∂d/∂θ (flat follower: h'; roller: (r_b + r_r + h)·sin α) plus the cam friction's moment, sampled");
/// `camshaft_torque_min_nm`.
pub const CAMSHAFT_TORQUE_MIN: MetricSpec = row(Scope::CamshaftDrive, "camshaft_torque_min_nm", Unit::NM, Continuous, R::Min, Q::TorqueMin,
    "smallest camshaft drive torque (negative: the spring drives the camshaft on the closing flank)");
/// `camshaft_torque_mean_nm`.
pub const CAMSHAFT_TORQUE_MEAN: MetricSpec = row(
    Scope::CamshaftDrive,
    "camshaft_torque_mean_nm",
    Unit::NM,
    Continuous,
    R::Mean,
    Q::TorqueMean,
    "mean camshaft drive torque over the measured revolutions (the losses: friction and damping)",
);
/// `cam_friction_power_mean_w`.
pub const CAM_FRICTION_POWER_MEAN: MetricSpec = row(
    Scope::CamshaftDrive,
    "cam_friction_power_mean_w",
    Unit::W,
    Continuous,
    R::Mean,
    Q::CamFrictionPowerMean,
    "mean power the cam friction draws from the camshaft (the `[rotation]` cam friction element, or `[camshaft_drive] cam_friction`)",
);

// --- Friction elements ([rotation]) ---------------------------------------------------

/// `friction_power_mean_w`.
pub const FRICTION_POWER_MEAN: MetricSpec = row(
    Scope::Friction,
    "friction_power_mean_w",
    Unit::W,
    Continuous,
    R::Mean,
    Q::FrictionPowerMean,
    "mean power dissipated by all friction elements (cam, bore, stem tip, guide)",
);

// --- Spring wire --------------------------------------------------------------------

/// `valve_spring_shear_stress_max_mpa`.
pub const SPRING_SHEAR_STRESS_MAX: MetricSpec = row(Scope::SpringShear, "valve_spring_shear_stress_max_mpa", Unit::MPA, Continuous, R::Derived, Q::SpringShearStress,
    "peak shear stress in the spring wire, Wahl-corrected, from the peak spring force (seed 003, eqs 11–12)");

/// Every metric. Within a scope, the rows' order is the columns' order; the scopes'
/// order in `variants.csv` is the layout's ([`crate::metrics::MetricLayout::new`]).
pub const REGISTRY: &[MetricSpec] = &[
    CONTACT_LOSS,
    CONTACT_LOSS_DURATION,
    CONTACT_LOSS_COUNT,
    CONTACT_GAP_MAX,
    CONTACT_FORCE_MAX,
    CONTACT_FORCE_MIN,
    COIL_GAP_OPEN,
    COIL_GAP_OPEN_DURATION,
    COIL_GAP_OPEN_COUNT,
    COIL_GAP_MAX,
    COIL_GAP_FORCE_MAX,
    COIL_GAP_FORCE_MIN,
    DRIVE_SEPARATED,
    DRIVE_SEPARATED_DURATION,
    DRIVE_SEPARATED_COUNT,
    DRIVE_GAP_MAX,
    DRIVE_FORCE_MAX,
    DRIVE_FORCE_MIN,
    HYDRAULIC_FORCE_MAX,
    HYDRAULIC_FORCE_MIN,
    CHAMBER_PRESSURE_MAX,
    CHAMBER_PRESSURE_MIN,
    CAM_HERTZ_STRESS_MAX,
    SEATING_VELOCITY,
    BOUNCE_COUNT,
    BOUNCE_HEIGHT,
    VALVE_BOUNCE,
    SEAT_FORCE_MAX,
    SEATING_FORCE_PEAK,
    VALVE_SPRING_FORCE_MAX,
    VALVE_ACCEL_PEAK,
    VALVE_ACCEL_RMS,
    VALVE_ACCEL_RMS_DB,
    LIFT_DEVIATION_MAX,
    VALVE_VELOCITY_MAX,
    VALVE_LIFT_MAX,
    VALVE_NOT_FOLLOWING_CAM,
    ORDER_ACCEL,
    SPRING_SAFETY_FACTOR,
    COIL_CLASH,
    COIL_CLASH_FORCE_MAX,
    TAPPET_ROTATION,
    VALVE_ROTATION,
    TAPPET_ROTATION_SPEED,
    VALVE_ROTATION_SPEED,
    VALVE_NOT_ROTATING,
    CAMSHAFT_TORQUE_MAX,
    CAMSHAFT_TORQUE_MIN,
    CAMSHAFT_TORQUE_MEAN,
    CAM_FRICTION_POWER_MEAN,
    FRICTION_POWER_MEAN,
    SPRING_SHEAR_STRESS_MAX,
];

/// The row a column named `column` is most likely of, or `None`: a row of its exact name
/// first (so `valve_spring_force_max_n` is the spring's, not a contact `{c}_force_max_n`
/// named `valve_spring`; no two rows share an exact name), else the first template that
/// names it.
///
/// Only for a name with no layout behind it (a name typed in a study or read from a
/// file): its limit is that the element scopes share templates (`{c}_force_max_n` and
/// `{c}_force_min_n` are rows of contacts, coil gaps, drive contacts and lash adjusters
/// alike, `{c}_max_gap_um` of the first three), and a name alone does not say which scope its element has, so
/// a lash adjuster's `{c}_force_max_n` comes back as the contact row. Where the run's
/// layout exists, [`crate::metrics::MetricLayout::spec_of`] reads the row from the column
/// itself and is always right.
pub fn spec_of(column: &str) -> Option<&'static MetricSpec> {
    REGISTRY
        .iter()
        .find(|s| s.name == column)
        .or_else(|| REGISTRY.iter().find(|s| s.names(column)))
}

/// The registry row of `scope` whose name template is `name` (`{c}_force_min_n` of
/// [`Scope::Hydraulic`] is [`HYDRAULIC_FORCE_MIN`]): a row is its scope and template, which
/// no two rows share (`tests/metric_registry.rs`). This is how a column written with its
/// row (`summary.json`'s metrics) is read back to the row without matching names.
pub fn row_of(scope: Scope, name: &str) -> Option<&'static MetricSpec> {
    REGISTRY.iter().find(|s| s.scope == scope && s.name == name)
}
