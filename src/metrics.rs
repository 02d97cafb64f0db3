//! What a trajectory is reduced to (DESIGN §2), shared by every backend.
//!
//! Contract: the metrics themselves are defined once, in [`registry`]; [`MetricLayout::new`]
//! expands the registry for a network into its columns — name (the column in
//! `variants.csv`), unit, kind and meaning — and keeps, per column, the registry row and
//! the element (or order) it belongs to. Each integrator reduces a variant's measured
//! steps to a [`Reduced`] record (its accumulators, in SI units, named), and
//! [`MetricLayout::finish`] turns that record into the metric vector, in column order —
//! the same finishing for both backends. [`Status`] says whether the numbers mean
//! anything. Names carry their unit as engineers write it.

pub mod registry;

use serde::{Deserialize, Serialize};

use crate::model::network::{ElementLaw, FollowerGeometry, Network, Projection, Role};
use crate::model::Model;
use crate::study::{Study, StudyError};
use registry::{MetricSpec, Quantity, Scope, REGISTRY};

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

/// A monitored contact or a hydraulic lash adjuster: an element whose metrics the
/// integrators accumulate, in the order of [`Reduced::contacts`] / [`Reduced::hydraulics`].
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct ContactSlots {
    /// Element index in the network.
    pub element: usize,
    /// Which rows of the registry its columns are.
    pub scope: Scope,
}

/// One column: a registry row for one instance of its scope.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Column {
    /// The row.
    pub spec: MetricSpec,
    /// Which instance of the row's scope: the index into [`MetricLayout::contacts`] or
    /// [`MetricLayout::hydraulics`], the order minus one, or 0 for a scope of one.
    pub instance: usize,
}

/// An element whose deflection holds the cam lift (a cam contact, or a spring standing
/// for one): its force's lever about the camshaft is `∂d/∂θ = s_h·P(α)·h'(θ)`.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct CamLever {
    /// The element.
    pub element: usize,
    /// Its lift coefficient `s_h`.
    pub lift_coefficient: f64,
    /// Whether the lift is projected by `cos α` (else by 1).
    pub cos_projection: bool,
}

/// What the tappet and valve rotation and camshaft-drive metrics (seed 001) read from a
/// network with a `[rotation]` section, or the camshaft drive's alone from one with a
/// `[camshaft_drive]` section; their accumulators are
/// `crate::integrate::rotation::RotationAccumulators`.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct RotationSlots {
    /// Tappet rotation coordinate (`None`: the camshaft drive alone, scope
    /// [`Scope::CamshaftDrive`]).
    pub tappet: Option<usize>,
    /// Valve rotation coordinate.
    pub valve: Option<usize>,
    /// The lobe's contact: the one the lift table describes (its Hertz contact), whose
    /// friction the drive torque counts.
    pub cam_contact: usize,
    /// Every element with a lift coefficient (a desmodromic train has two cams).
    pub cams: Vec<CamLever>,
    /// Cam friction element (`[rotation]`).
    pub cam_friction: Option<usize>,
    /// Roller radius of the follower (0 flat), m: the friction lever
    /// `(r_b + r_r + h)·cos α − r_r` of the `[camshaft_drive]` friction.
    pub roller_radius: f64,
    /// Every friction element.
    pub friction: Vec<usize>,
    /// Each friction element's first coordinate (the cam friction's: the tappet spin).
    pub spin: Vec<usize>,
}

impl RotationSlots {
    /// What `net`'s rotation metrics read: those of a `[rotation]` section
    /// (`tappet_rotation` / `valve_rotation` coordinates and a cam friction), else the
    /// camshaft drive's alone of a `[camshaft_drive]` section, else `None` (a study with
    /// neither keeps its columns).
    pub fn of(net: &Network) -> Option<RotationSlots> {
        let coord = |name: &str| net.coordinates.iter().position(|c| c.name == name);
        let rotation = match (
            coord("tappet_rotation"),
            coord("valve_rotation"),
            net.find_element("cam_friction"),
        ) {
            (Some(t), Some(v), Some(f)) => match net.elements[f].law {
                ElementLaw::Friction(law) => Some((t, v, f, law.normal_element)),
                _ => None,
            },
            _ => None,
        };
        let cams: Vec<CamLever> = net
            .elements
            .iter()
            .enumerate()
            .filter(|(_, e)| {
                e.lift_coefficient != 0.0
                    && matches!(e.law, ElementLaw::Contact(_) | ElementLaw::Spring(_))
            })
            .map(|(element, e)| CamLever {
                element,
                lift_coefficient: e.lift_coefficient,
                cos_projection: e.lift_projection == Projection::CosPressureAngle,
            })
            .collect();
        let roller_radius = match net.follower {
            FollowerGeometry::Flat => 0.0,
            FollowerGeometry::Roller { radius } => radius,
        };
        let Some((tappet, valve, cam_friction, cam_contact)) = rotation else {
            // The camshaft drive alone: the lobe's contact is the one with the Hertz
            // geometry (the lift table's), else the first cam.
            net.cam_drive?;
            let cam_contact = net
                .elements
                .iter()
                .position(|e| e.hertz.is_some() && e.lift_coefficient != 0.0)
                .or_else(|| cams.first().map(|c| c.element))?;
            return Some(RotationSlots {
                tappet: None,
                valve: None,
                cam_contact,
                cams,
                cam_friction: None,
                roller_radius,
                friction: Vec::new(),
                spin: Vec::new(),
            });
        };
        let friction: Vec<usize> = (0..net.elements.len())
            .filter(|&e| matches!(net.elements[e].law, ElementLaw::Friction(_)))
            .collect();
        let spin = friction
            .iter()
            .map(|&e| net.elements[e].terms[0].coordinate)
            .collect();
        Some(RotationSlots {
            tappet: Some(tappet),
            valve: Some(valve),
            cam_contact,
            cams,
            cam_friction: Some(cam_friction),
            roller_radius,
            friction,
            spin,
        })
    }

    /// The registry scopes of these metrics, in column order: the rotation, the drive
    /// and the friction elements' with a `[rotation]` section, [`Scope::CamshaftDrive`]
    /// alone for the camshaft drive alone.
    pub fn scopes(&self) -> &'static [Scope] {
        if self.tappet.is_some() {
            &[Scope::Rotation, Scope::CamshaftDrive, Scope::Friction]
        } else {
            &[Scope::CamshaftDrive]
        }
    }
}

/// The columns of a network: the registry expanded for its elements, and what the
/// integrators read to fill them.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct MetricLayout {
    /// All metrics, in column order.
    pub metrics: Vec<MetricDef>,
    /// The registry row and instance of each column (same order).
    pub columns: Vec<Column>,
    /// Monitored contacts, coil-clash gaps and drive contacts, in element order (scopes
    /// [`Scope::Contact`], [`Scope::CoilGap`], [`Scope::DriveContact`]).
    pub contacts: Vec<ContactSlots>,
    /// Hydraulic lash adjusters, in element order (the chambers' order).
    pub hydraulics: Vec<ContactSlots>,
    /// The cam contact element whose Hertz stress is reported.
    pub hertz: Option<usize>,
    /// The seat element.
    pub seat: Option<usize>,
    /// The valve spring element.
    pub spring: Option<usize>,
    /// Number of camshaft orders of valve acceleration.
    pub orders: usize,
    /// Column of the spring safety factor (kinematic, filled by the pipeline).
    pub safety_factor: usize,
    /// The Wahl-corrected shear stress per newton of spring force, Pa/N, where the
    /// layout has the `valve_spring_shear_stress_max_mpa` column.
    pub shear_stress_per_newton: Option<f64>,
    /// Tappet and valve rotation and camshaft drive torque (seed 001), with a
    /// `[rotation]` section, or the camshaft drive alone with a `[camshaft_drive]` section.
    pub rotation: Option<RotationSlots>,
}

/// Cam angle after the first seating impact over which the seat force counts as the
/// seating force, `seating_force_peak_n` (deg): the closing impact and any bounces of a
/// few degrees, but none of the later static load (cylinder pressure rises tens of
/// degrees of cam after an intake valve closes, over a hundred after an exhaust valve).
pub const SEATING_WINDOW_DEG: f64 = 10.0;

/// A valve that lifts less than this share of its kinematic lift did not open: the train
/// does not follow its cam (a valve mass of 1e300 kg, say, or a spring that holds the valve
/// shut against the cam).
pub const OPENED_SHARE: f64 = 0.5;

impl MetricLayout {
    /// The columns of a study's train ([`MetricLayout::new`] on the model's nominal
    /// network, with the spring's shear-stress column where the study gives the spring's
    /// wire), and the check that every criterion's metric or event and the `[rare_event]`
    /// event is one of them. Called straight after [`Model::new`], so that a study's
    /// errors come out in the same order as when the model carried its layout.
    ///
    /// # Errors
    /// A [`StudyError`] naming the criterion (file line) or `[rare_event] event`, with the
    /// names that would do.
    pub fn for_study(study: &Study, model: &Model) -> Result<MetricLayout, StudyError> {
        let layout = MetricLayout::of_model(study, model);
        // The names an event (or a metric) target may take, for the error's list.
        let candidates = |events: bool| -> Vec<&str> {
            layout
                .metrics
                .iter()
                .filter(|m| (m.kind == MetricKind::Event) == events)
                .map(|m| m.name.as_str())
                .collect()
        };
        // A near miss among them (a misspelt name) first, then the whole list.
        let names = |name: &str, events: bool| -> String {
            let candidates = candidates(events);
            let list = candidates.join(", ");
            match crate::study::did_you_mean(name, &candidates) {
                Some(c) => format!("did you mean `{c}`? Expected one of: {list}"),
                None => format!("expected one of: {list}"),
            }
        };
        for c in &study.criteria {
            let (key, name, must_be_event) = match &c.target {
                crate::study::CriterionTarget::Probability { event } => ("event", event, true),
                crate::study::CriterionTarget::Quantile { metric, .. } => ("metric", metric, false),
            };
            let found = layout.metrics.iter().find(|m| &m.name == name);
            let ok = found.is_some_and(|m| (m.kind == MetricKind::Event) == must_be_event);
            if !ok {
                return Err(StudyError {
                    file: study.file.display().to_string(),
                    line: c.line,
                    key: format!("[[criteria]] \"{}\" {key}", c.name),
                    message: format!(
                        "`{name}` is not {} of the {} train; {}",
                        if must_be_event {
                            "an event"
                        } else {
                            "a metric"
                        },
                        study.topology,
                        names(name, must_be_event)
                    ),
                    also: Vec::new(),
                });
            }
        }
        if let Some(re) = &study.design.rare_event {
            if !layout
                .metrics
                .iter()
                .any(|m| m.kind == MetricKind::Event && m.name == re.event)
            {
                return Err(study.error(
                    "rare_event",
                    "event",
                    format!(
                        "`{}` is not an event of the {} train; {}",
                        re.event,
                        study.topology,
                        names(&re.event, true)
                    ),
                ));
            }
        }
        Ok(layout)
    }

    /// The columns of a study's train, unchecked: [`MetricLayout::new`] on the model's
    /// nominal network with the study's orders, and the spring's shear-stress column
    /// where the study gives the spring's wire. [`MetricLayout::for_study`] is this and
    /// the criteria's check; code handed a study and its model that needs only the
    /// columns (a trace, the histories) takes them from here.
    pub fn of_model(study: &Study, model: &Model) -> MetricLayout {
        let layout = MetricLayout::new(&model.nominal, study.orders);
        match crate::model::spring::shear_stress_per_newton(study) {
            Some(pa_per_n) => layout.with_spring_shear_stress(pa_per_n),
            None => layout,
        }
    }

    /// The columns for `network` with `orders` camshaft orders, from [`REGISTRY`].
    pub fn new(network: &Network, orders: usize) -> MetricLayout {
        MetricLayout::from_registry(network, orders, REGISTRY)
    }

    /// The columns for `network` with `orders` camshaft orders from the rows of
    /// `registry`, scope by scope in the order of `variants.csv`: contacts (in element
    /// order), lash adjusters, cam Hertz stress, seat, valve spring, valve, orders,
    /// kinematic figures, coil clash, rotation (or the camshaft drive); within a scope, in the rows' order.
    pub fn from_registry(
        network: &Network,
        orders: usize,
        registry: &[MetricSpec],
    ) -> MetricLayout {
        let mut layout = MetricLayout {
            metrics: Vec::new(),
            columns: Vec::new(),
            contacts: Vec::new(),
            hydraulics: Vec::new(),
            hertz: None,
            seat: None,
            spring: None,
            orders,
            safety_factor: usize::MAX,
            shear_stress_per_newton: None,
            rotation: None,
        };
        for (i, e) in network.elements.iter().enumerate() {
            let scope = match e.role {
                Role::Contact | Role::CamContact => Scope::Contact,
                Role::CoilClash => Scope::CoilGap,
                Role::DriveContact => Scope::DriveContact,
                _ => continue,
            };
            let instance = layout.contacts.len();
            layout.contacts.push(ContactSlots { element: i, scope });
            layout.push_scope(registry, scope, instance, &e.name);
        }
        // Every hydraulic lash adjuster: its force (always at least the plunger spring's,
        // so no loss to watch) and its chamber pressure, over the measured revolutions.
        for (i, e) in network.elements.iter().enumerate() {
            if matches!(e.law, ElementLaw::Hydraulic(_)) {
                let instance = layout.hydraulics.len();
                layout.hydraulics.push(ContactSlots {
                    element: i,
                    scope: Scope::Hydraulic,
                });
                layout.push_scope(registry, Scope::Hydraulic, instance, &e.name);
            }
        }
        layout.hertz = network.elements.iter().position(|e| {
            matches!(e.role, Role::CamContact | Role::DriveContact) && e.hertz.is_some()
        });
        if layout.hertz.is_some() {
            layout.push_scope(registry, Scope::CamHertz, 0, "");
        }
        layout.seat = network.find_role(Role::Seat);
        if layout.seat.is_some() {
            layout.push_scope(registry, Scope::Seat, 0, "");
        }
        layout.spring = network.find_role(Role::ValveSpring);
        if layout.spring.is_some() {
            layout.push_scope(registry, Scope::ValveSpring, 0, "");
        }
        layout.push_scope(registry, Scope::Valve, 0, "");
        for k in 0..orders {
            layout.push_scope(registry, Scope::Order, k, "");
        }
        layout.push_scope(registry, Scope::Kinematic, 0, "");
        layout.safety_factor = layout
            .single(Quantity::SpringSafetyFactor)
            .unwrap_or(usize::MAX);
        if network.elements.iter().any(|e| e.role == Role::CoilClash) {
            layout.push_scope(registry, Scope::CoilClash, 0, "");
        }
        layout.rotation = RotationSlots::of(network);
        for &scope in layout
            .rotation
            .as_ref()
            .map_or(&[][..], RotationSlots::scopes)
        {
            layout.push_scope(registry, scope, 0, "");
        }
        layout
    }

    /// Adds the `valve_spring_shear_stress_max_mpa` column: the peak spring force times
    /// `pa_per_newton`, the Wahl-corrected shear stress per newton (seed 003, eqs 11–12).
    /// No-op without a valve spring.
    pub fn with_spring_shear_stress(mut self, pa_per_newton: f64) -> MetricLayout {
        if self.spring.is_some() && self.shear_stress_per_newton.is_none() {
            self.shear_stress_per_newton = Some(pa_per_newton);
            self.push_scope(REGISTRY, Scope::SpringShear, 0, "");
        }
        self
    }

    /// Appends the columns of `registry`'s rows of `scope` for instance `instance`
    /// (element `element`, or order `instance + 1`).
    fn push_scope(
        &mut self,
        registry: &[MetricSpec],
        scope: Scope,
        instance: usize,
        element: &str,
    ) {
        let k = (instance + 1).to_string();
        let expand = |s: &str| s.replace("{c}", element).replace("{k}", &k);
        for spec in registry.iter().filter(|s| s.scope == scope) {
            self.metrics.push(MetricDef {
                name: expand(spec.name),
                unit: spec.unit.symbol,
                kind: spec.kind,
                doc: expand(spec.doc)
                    .replace("{seating_window_deg}", &SEATING_WINDOW_DEG.to_string())
                    .replace("{opened_percent}", &format!("{:.0}", OPENED_SHARE * 100.0))
                    .replace(
                        "{rotating_deg_per_rev}",
                        &crate::model::friction::ROTATING_DEG_PER_REV.to_string(),
                    ),
            });
            self.columns.push(Column {
                spec: *spec,
                instance,
            });
        }
    }

    /// The metric vector of an ok variant from its reduced record, in column order:
    /// each column's quantity, finished as its registry row says. The spring safety
    /// factor is left NaN (the pipeline computes it from the kinematics).
    pub fn finish(&self, r: &Reduced) -> Vec<f64> {
        let seated = r.seat.revolutions_seated > 0.0;
        self.columns
            .iter()
            .map(|c| {
                c.spec
                    .finish_value(self.quantity(c.spec.quantity, c.instance, r), seated)
            })
            .collect()
    }

    /// Quantity `q` of instance `i` of a variant, in the record's unit.
    fn quantity(&self, q: Quantity, i: usize, r: &Reduced) -> f64 {
        let v = &r.valve;
        let n = v.samples;
        let rotation = |f: fn(&RotationRecord) -> f64| r.rotation.as_ref().map_or(f64::NAN, f);
        match q {
            Quantity::ContactOpened => r.contacts[i].opened,
            Quantity::ContactOpenDuration => r.contacts[i].open_duration_deg,
            Quantity::ContactOpenings => r.contacts[i].openings,
            Quantity::ContactGapMax => r.contacts[i].gap_max,
            Quantity::ContactForceMax => r.contacts[i].force_max,
            Quantity::ContactForceMin => r.contacts[i].force_min,
            Quantity::HydraulicForceMax => r.hydraulics[i].force_max,
            Quantity::HydraulicForceMin => r.hydraulics[i].force_min,
            Quantity::ChamberPressureMax => r.hydraulics[i].pressure_max,
            Quantity::ChamberPressureMin => r.hydraulics[i].pressure_min,
            Quantity::HertzStressMax => r.hertz_stress_max,
            Quantity::SeatingVelocity => r.seat.seating_velocity,
            Quantity::Bounces => r.seat.bounces,
            Quantity::BounceHeight => r.seat.bounce_height,
            Quantity::SeatForceMax => r.seat.seat_force_max,
            Quantity::SeatingForcePeak => r.seat.seating_force_peak,
            Quantity::SpringForceMax => r.spring_force_max,
            Quantity::ValveAccelPeak => v.accel_peak,
            Quantity::ValveAccelRms => (v.accel_square_sum / n).sqrt(),
            Quantity::LiftDeviationMax => v.lift_deviation_max,
            Quantity::ValveVelocityMax => v.velocity_max,
            Quantity::ValveLiftMax => v.lift_max,
            Quantity::ValveNotFollowingCam => not_following_cam(
                v.lift_max,
                v.kinematic_lift_max,
                self.seat
                    .map(|_| (r.seat.revolutions_seated, v.measured_revolutions)),
            ),
            // One-sided amplitude of order k over whole revolutions: (2/N)·|Σ a e^{-ikθ}|.
            Quantity::OrderAmplitude => 2.0 / n * r.orders[i].cos_sum.hypot(r.orders[i].sin_sum),
            Quantity::SpringSafetyFactor => f64::NAN,
            Quantity::CoilClashForceMax => self
                .contacts
                .iter()
                .zip(&r.contacts)
                .filter(|(c, _)| c.scope == Scope::CoilGap)
                .map(|(_, c)| c.force_max)
                .fold(0.0f64, f64::max),
            Quantity::SpringShearStress => {
                r.spring_force_max * self.shear_stress_per_newton.unwrap_or(f64::NAN)
            }
            Quantity::TappetRotation => rotation(RotationRecord::tappet_deg_per_rev),
            Quantity::ValveRotation => rotation(RotationRecord::valve_deg_per_rev),
            Quantity::TappetSpeed => rotation(|x| x.tappet_deg_per_rev() / 360.0 * x.camshaft_rpm),
            Quantity::ValveSpeed => rotation(|x| x.valve_deg_per_rev() / 360.0 * x.camshaft_rpm),
            Quantity::TorqueMax => rotation(|x| x.torque_max),
            Quantity::TorqueMin => rotation(|x| x.torque_min),
            Quantity::TorqueMean => rotation(|x| x.torque_sum / x.samples),
            Quantity::CamFrictionPowerMean => rotation(|x| x.cam_power_sum / x.samples),
            Quantity::FrictionPowerMean => rotation(|x| x.power_sum / x.samples),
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

    /// The registry row that made column `name`, or `None` where the layout has no such
    /// column: read from the column itself, so a column maps to its own row even where
    /// rows of several scopes share its name template (`{c}_force_max_n` is a contact's,
    /// a coil gap's, a drive contact's and a lash adjuster's), which
    /// [`registry::spec_of`], from the name alone, cannot tell apart.
    pub fn spec_of(&self, name: &str) -> Option<&MetricSpec> {
        self.index(name).map(|i| &self.columns[i].spec)
    }

    /// The column of quantity `q` of instance `instance` of its scope (the first, where
    /// several rows read it): `column(Quantity::ContactForceMax, ci)` is the peak force
    /// of `contacts[ci]`.
    pub fn column(&self, q: Quantity, instance: usize) -> Option<usize> {
        self.columns
            .iter()
            .position(|c| c.spec.quantity == q && c.instance == instance)
    }

    /// The column of registry row `spec` for instance `instance` of its scope.
    pub fn column_of(&self, spec: &MetricSpec, instance: usize) -> Option<usize> {
        self.columns
            .iter()
            .position(|c| c.spec == *spec && c.instance == instance)
    }

    /// The column of quantity `q` of a scope of one (the seat, the valve, …).
    pub fn single(&self, q: Quantity) -> Option<usize> {
        self.column(q, 0)
    }
}

/// What a backend accumulated for one monitored contact (or coil gap, or drive contact).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct ContactRecord {
    /// 1 once it opened on the event.
    pub opened: f64,
    /// Worst revolution's cam angle open on the event, deg.
    pub open_duration_deg: f64,
    /// Worst revolution's openings on the event.
    pub openings: f64,
    /// Largest gap on the event, m.
    pub gap_max: f64,
    /// Peak force, N.
    pub force_max: f64,
    /// Smallest force on the event, N; infinite where the event was never seen.
    pub force_min: f64,
}

/// What a backend accumulated for one hydraulic lash adjuster.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct HydraulicRecord {
    /// Peak force, N.
    pub force_max: f64,
    /// Smallest force, N.
    pub force_min: f64,
    /// Peak chamber pressure, Pa gauge.
    pub pressure_max: f64,
    /// Lowest chamber pressure, Pa gauge.
    pub pressure_min: f64,
}

/// What a backend recorded at the seat of one variant, in SI units.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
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

/// What a backend accumulated at the valve, and what its finish needs.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct ValveRecord {
    /// Peak |valve acceleration|, m/s².
    pub accel_peak: f64,
    /// Σ a² over the measured steps, (m/s²)².
    pub accel_square_sum: f64,
    /// Measured steps (at least 1).
    pub samples: f64,
    /// Largest |dynamic − kinematic| lift, m.
    pub lift_deviation_max: f64,
    /// Peak |valve velocity|, m/s.
    pub velocity_max: f64,
    /// Largest valve lift, m.
    pub lift_max: f64,
    /// The variant's largest kinematic valve lift, m.
    pub kinematic_lift_max: f64,
    /// Measured revolutions.
    pub measured_revolutions: f64,
}

/// One camshaft order's running Fourier sums of valve acceleration.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct OrderRecord {
    /// Σ a cos kθ.
    pub cos_sum: f64,
    /// Σ a sin kθ.
    pub sin_sum: f64,
}

/// What the rotation accumulators (seed 001) reduced the measured revolutions to.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct RotationRecord {
    /// Tappet's rotation over the measured revolutions, rad (`None`: the camshaft drive
    /// alone).
    pub tappet_angle: Option<f64>,
    /// Valve's rotation over the measured revolutions, rad.
    pub valve_angle: Option<f64>,
    /// Measured revolutions.
    pub revolutions: f64,
    /// Camshaft speed, rev/min.
    pub camshaft_rpm: f64,
    /// Peak drive torque, N·m.
    pub torque_max: f64,
    /// Smallest drive torque, N·m.
    pub torque_min: f64,
    /// Σ torque over the measured steps, N·m.
    pub torque_sum: f64,
    /// Σ cam friction power, W.
    pub cam_power_sum: f64,
    /// Σ friction power of all friction elements, W.
    pub power_sum: f64,
    /// Measured steps (at least 1).
    pub samples: f64,
}

impl RotationRecord {
    /// Tappet rotation per camshaft revolution, deg.
    pub fn tappet_deg_per_rev(&self) -> f64 {
        self.tappet_angle
            .map_or(f64::NAN, |a| a.to_degrees() / self.revolutions)
    }

    /// Valve rotation per camshaft revolution, deg.
    pub fn valve_deg_per_rev(&self) -> f64 {
        self.valve_angle
            .map_or(f64::NAN, |a| a.to_degrees() / self.revolutions)
    }
}

/// A variant's measured steps reduced by a backend: everything [`MetricLayout::finish`]
/// needs, named, in the record's units.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct Reduced {
    /// Per [`MetricLayout::contacts`].
    pub contacts: Vec<ContactRecord>,
    /// Per [`MetricLayout::hydraulics`].
    pub hydraulics: Vec<HydraulicRecord>,
    /// Peak Hertz stress at the cam, Pa.
    pub hertz_stress_max: f64,
    /// The seat (zero without one).
    pub seat: SeatRecord,
    /// Peak valve-spring force, N.
    pub spring_force_max: f64,
    /// The valve.
    pub valve: ValveRecord,
    /// Per camshaft order.
    pub orders: Vec<OrderRecord>,
    /// Rotation and camshaft drive (or the drive alone), with [`MetricLayout::rotation`]
    /// only.
    pub rotation: Option<RotationRecord>,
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
    // Without branches (`&`, both candidates computed, then a select), so the measurer's
    // lane loops vectorise; the vertex of a flat or non-extremal triple is computed and
    // not chosen. The value is the branching form's in every case.
    let maximum = (y1 >= y0) & (y1 >= y2) & (curvature < 0.0);
    let minimum = (y1 <= y0) & (y1 <= y2) & (curvature > 0.0);
    let d = y2 - y0;
    let vertex = (y1 - d * d / (8.0 * curvature)).abs();
    if maximum | minimum {
        vertex
    } else {
        y1.abs()
    }
}

/// The `status_detail` of an ok variant whose valve did not follow its cam (from its
/// metrics), or `None`.
pub fn following_detail(layout: &MetricLayout, metrics: &[f64]) -> Option<String> {
    let at = |q: Quantity| layout.single(q).map(|i| metrics[i]);
    if at(Quantity::ValveNotFollowingCam) != Some(1.0) {
        return None;
    }
    let lift = at(Quantity::ValveLiftMax).unwrap_or(f64::NAN);
    let shortfall = at(Quantity::LiftDeviationMax).unwrap_or(f64::NAN);
    // A valve that lifted less than half its kinematic lift falls short of it by more
    // than it lifted: the largest lift deviation exceeds the largest lift.
    let opened = lift >= shortfall;
    let never_seated = at(Quantity::SeatingVelocity).is_some_and(f64::is_nan);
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
