//! The valve train as a one-dimensional mechanical network (DESIGN §1): the cam, the
//! topology builders, the nominal network with its equilibrium and modes.
//!
//! Contract: [`Model::new`] turns a validated study into everything the integrators need
//! that does not depend on a variant: the cam profile, its geometry, the nominal network,
//! its static equilibrium and natural frequencies. Checks that need the assembled train
//! (clearance against lift, ramps against the event) are made here and reported as
//! [`StudyError`]s naming the key. The metric columns of the train are the metrics
//! layer's (`MetricLayout::for_study`, which also checks the criteria against them): the
//! model names no layer above it.

pub mod cam;
pub mod friction;
pub mod gas;
pub mod law;
pub mod network;
pub mod plan;
pub mod spring;
pub mod statics;
pub mod topology;
pub mod values;
pub mod work;

use std::f64::consts::PI;

use crate::study::{CamLawChoice, Study, StudyError};
use cam::{CamProfile, EventCam, LiftLaw, LiftTable, Ramp};
use network::Network;
use plan::CamGeometry;
use statics::{CamState, Mode, StaticState};
use topology::Topology;
use values::Values;

/// Everything variant-independent about a study's valve train.
#[derive(Debug, Clone)]
pub struct Model {
    /// Cam profile (nominal).
    pub cam: CamProfile,
    /// Cam geometry for the excitation table.
    pub geometry: CamGeometry,
    /// Nominal network.
    pub nominal: Network,
    /// Nominal static equilibrium on the base circle.
    pub equilibrium: StaticState,
    /// Nominal natural frequencies, lowest first.
    pub modes: Vec<Mode>,
    /// Cam angle where each integration starts: the middle of the base circle, rad.
    pub theta_start: f64,
    /// Highest natural frequency of the stiffest variant the tolerances allow, Hz (see
    /// [`stiffest_corner`]); the integration step is chosen from it.
    pub corner_frequency_hz: f64,
    /// Cylinder pressure placed on the cam (`[gas]`), if the study has one.
    pub gas: Option<gas::GasLoad>,
}

/// The nominal SI value of `[section] key`.
///
/// # Errors
/// A [`StudyError`] naming the key when the study holds none: a key the model reads that
/// the schema does not define, reported instead of propagating NaN.
fn si(study: &Study, section: &str, key: &str) -> Result<f64, StudyError> {
    study
        .entry(section, key)
        .map(|e| e.param.nominal() * e.spec.to_si)
        .ok_or_else(|| {
            study.error(
                section,
                key,
                "the model reads this key, but the study holds no value for it",
            )
        })
}

/// The parameter values that make the train stiffest: every stiffness at the top of its
/// tolerance and every mass and inertia at the bottom (a normal tail counted to 4 sd),
/// the rest nominal. Its highest natural frequency bounds every variant's.
pub fn stiffest_corner(study: &Study) -> Values {
    let mut v = nominal_values(study);
    for t in study.tolerances() {
        let (lo, hi) = t.param.support();
        let sd4 = 4.0 * t.param.spread_sd();
        let nominal = t.param.nominal();
        let unit = t.spec.unit;
        let stiffness = unit.starts_with("N/mm");
        let mass = unit == "g" || unit.starts_with("kg");
        let x = if stiffness {
            hi.min(nominal + sd4)
        } else if mass {
            lo.max(nominal - sd4)
        } else {
            continue;
        };
        v.map.insert(t.path.clone(), x * t.spec.to_si);
    }
    v
}

/// Nominal parameter values in SI.
pub fn nominal_values(study: &Study) -> Values {
    let mut v = Values {
        map: Default::default(),
        sections: study.components.keys().cloned().collect(),
    };
    v.sections.push("cam".into());
    for (k, e) in &study.cam {
        v.map
            .insert(format!("cam.{k}"), e.param.nominal() * e.spec.to_si);
    }
    for (s, sec) in &study.components {
        for (k, e) in sec {
            v.map
                .insert(format!("{s}.{k}"), e.param.nominal() * e.spec.to_si);
        }
    }
    v
}

/// Builds the cam profile a study describes.
///
/// # Errors
/// [`StudyError`] on the `[cam]` key the cam law rejects.
pub fn cam_profile(study: &Study) -> Result<CamProfile, StudyError> {
    let deg = |k: &str| si(study, "cam", k).map(f64::to_radians);
    let mm = |k: &str| si(study, "cam", k);
    match &study.cam_law {
        CamLawChoice::Table { angles_rad, lift_m } => {
            let t = LiftTable::new(angles_rad, lift_m).map_err(|e| {
                study.error("cam", "table_file", format!("lift table rejected: {e}"))
            })?;
            let threshold = mm("opening_ramp_mm")?;
            let t = if threshold > 0.0 {
                t.with_event_threshold(threshold)
                    .map_err(|e| study.error("cam", "opening_ramp_mm", e.to_string()))?
            } else {
                // Without a stated ramp, the event is where the lift exceeds 5 % of its maximum.
                let th = 0.05 * t.max_lift();
                t.with_event_threshold(th)
                    .map_err(|e| study.error("cam", "table_file", e.to_string()))?
            };
            Ok(CamProfile::Table(t))
        }
        law => {
            let law = if matches!(law, CamLawChoice::Cycloidal) {
                LiftLaw::Cycloidal
            } else {
                LiftLaw::Polynomial345
            };
            let total = deg("opening_ramp_deg")?
                + deg("rise_deg")?
                + deg("dwell_top_deg")?
                + deg("return_deg")?
                + deg("closing_ramp_deg")?;
            if total >= 2.0 * PI {
                return Err(study.error(
                    "cam",
                    "return_deg",
                    format!("ramps, rise, dwell and return add up to {:.1}°: the event must be shorter than 360°", total.to_degrees()),
                ));
            }
            for (h, d) in [
                ("opening_ramp_mm", "opening_ramp_deg"),
                ("closing_ramp_mm", "closing_ramp_deg"),
            ] {
                if (mm(h)? > 0.0) != (deg(d)? > 0.0) {
                    return Err(study.error(
                        "cam",
                        h,
                        format!("a ramp needs both {h} > 0 and {d} > 0"),
                    ));
                }
            }
            let ramp = |h: &str, d: &str| -> Result<Option<Ramp>, StudyError> {
                let (height_m, duration_rad) = (mm(h)?, deg(d)?);
                Ok((height_m > 0.0).then_some(Ramp {
                    height_m,
                    duration_rad,
                }))
            };
            let base = EventCam::new(
                law,
                deg("open_deg")?,
                deg("rise_deg")?,
                deg("dwell_top_deg")?,
                deg("return_deg")?,
                mm("lift_mm")?,
            )
            .map_err(|e| study.error("cam", "rise_deg", e.to_string()))?;
            let cam = base
                .with_ramps(
                    ramp("opening_ramp_mm", "opening_ramp_deg")?,
                    ramp("closing_ramp_mm", "closing_ramp_deg")?,
                )
                .map_err(|e| study.error("cam", "opening_ramp_mm", e.to_string()))?;
            Ok(CamProfile::Event(cam))
        }
    }
}

/// Checks that a finger follower's pivot has exactly one support (mechanical or HLA).
fn check_pivot_support(study: &Study) -> Result<(), StudyError> {
    // The finger's pivot is held either by a mechanical support or by an HLA (checked
    // before the network is built: it reads the one support given).
    if study.topology == Topology::FingerFollower {
        let pivot = study.components.contains_key("pivot");
        let hla = study.components.contains_key("lash_adjuster");
        if pivot == hla {
            return Err(study.error(
                if pivot { "lash_adjuster" } else { "pivot" },
                "",
                "the finger's pivot needs exactly one support: a [pivot] section (mechanical) or a [lash_adjuster] section (hydraulic)",
            ));
        }
    }
    Ok(())
}

/// Builds and checks the nominal network (after the valve spring's own checks).
fn nominal_network(study: &Study) -> Result<Network, StudyError> {
    let values = nominal_values(study);
    let topology_error = |e: values::MissingValue| study.error("study", "topology", e.to_string());
    spring::check(
        study,
        study
            .topology
            .coordinates_without_coils(&values)
            .map_err(topology_error)?,
    )?;
    let nominal = study.topology.build(&values).map_err(topology_error)?;
    nominal
        .check()
        .map_err(|e| study.error("study", "topology", e.to_string()))?;
    Ok(nominal)
}

/// Checks the lift against the base radius (and a closing cam against it); returns the
/// base radius, m.
fn check_lift(study: &Study, cam: &CamProfile, nominal: &Network) -> Result<f64, StudyError> {
    let base_radius = si(study, "cam", "base_radius_mm")?;
    let max_lift = cam.max_lift();
    if max_lift > 2.0 * base_radius {
        return Err(study.error(
            "cam",
            "lift_mm",
            format!(
                "a lift of {:.2} mm on a {:.2} mm base radius is not a valve cam (expected lift ≤ 2 × base radius)",
                max_lift * 1e3,
                base_radius * 1e3
            ),
        ));
    }
    if let Some(closing) = nominal.cam_drive.and_then(|d| d.closing) {
        friction::check_closing_cam(study, &closing, max_lift)?;
    }
    Ok(base_radius)
}

/// The largest clearance any variant can have at the cam, m, checked against the lift
/// and against a hydraulic lash adjuster.
fn max_clearance_at_cam(
    study: &Study,
    nominal: &Network,
    max_lift: f64,
) -> Result<f64, StudyError> {
    let kappa_valve = nominal.coordinates[nominal.valve].kinematic_ratio;
    // Largest clearance any variant can have, brought to the cam (lift scale): the
    // clearance is given where it is (at the valve side of the train).
    let lash_max_at_cam = study
        .entry("lash", "clearance_mm")
        .map_or(0.0, |e| e.param.support().1 * e.spec.to_si)
        / kappa_valve.max(1e-12);
    if lash_max_at_cam >= 0.5 * max_lift {
        return Err(study.error(
            "lash",
            "clearance_mm",
            format!(
                "a clearance of up to {:.3} mm takes {:.0} % of the {:.3} mm lift: expected well under half the lift",
                lash_max_at_cam * 1e3,
                100.0 * lash_max_at_cam / max_lift,
                max_lift * 1e3
            ),
        ));
    }
    // A hydraulic lash adjuster keeps the train free of clearance: both at once would
    // be a train that cannot exist.
    if study.components.contains_key("lash_adjuster") && lash_max_at_cam > 0.0 {
        return Err(study.error(
            "lash",
            "clearance_mm",
            "a hydraulic lash adjuster ([lash_adjuster]) takes up the valve clearance: expected no [lash] section (or clearance_mm = 0)",
        ));
    }
    Ok(lash_max_at_cam)
}

/// The cam geometry of the excitation table: base radius, follower, ramp height and the
/// lift above which the follower is on the event.
fn cam_geometry(
    cam: &CamProfile,
    nominal: &Network,
    base_radius: f64,
    lash_max_at_cam: f64,
) -> CamGeometry {
    let ramp_height = match cam {
        CamProfile::Event(c) => c
            .opening_ramp
            .map_or(0.0, |r| r.height_m)
            .max(c.closing_ramp.map_or(0.0, |r| r.height_m)),
        CamProfile::Table(_) => cam.event_threshold(),
    };
    // "On the event": above the ramps and above any clearance (plus 10 µm), so that
    // normal lash take-up is never counted as contact loss.
    let event_threshold = ramp_height.max(lash_max_at_cam + 10e-6);
    CamGeometry {
        base_radius,
        follower: nominal.follower,
        event_threshold,
        ramp_height,
    }
}

/// Checks that the cam is not undercut under the follower.
fn check_undercut(
    study: &Study,
    cam: &CamProfile,
    nominal: &Network,
    base_radius: f64,
) -> Result<(), StudyError> {
    // A cam whose surface curvature radius reaches zero under the follower is undercut:
    // no grinder can make it and the Hertz stress would be infinite.
    let min_radius = (0..3600)
        .map(|i| {
            let p = cam.evaluate(i as f64 * 2.0 * PI / 3600.0);
            match nominal.follower {
                network::FollowerGeometry::Flat => {
                    cam::flat_follower_curvature_radius(base_radius, &p)
                }
                network::FollowerGeometry::Roller { radius } => {
                    let r = cam::roller_curvature_radius(base_radius, radius, &p);
                    // A concave flank is fine while its hollow is wider than the roller.
                    if r < 0.0 && -r > radius {
                        f64::INFINITY
                    } else {
                        r
                    }
                }
            }
        })
        .fold(f64::INFINITY, f64::min);
    if min_radius <= 0.0 {
        return Err(study.error(
            "cam",
            "base_radius_mm",
            format!(
                "the cam is undercut: its radius of curvature under the follower falls to {:.2} mm; \
                 expected > 0 (increase base_radius_mm or the rise/return durations, or lower lift_mm)",
                min_radius * 1e3
            ),
        ));
    }
    Ok(())
}

/// The cam angle where each integration starts (the middle of the base circle), rad.
fn start_angle(study: &Study, cam: &CamProfile) -> Result<f64, StudyError> {
    let (open, close) = cam.event_window();
    let theta_start = (0.5 * (open + close) + PI).rem_euclid(2.0 * PI);
    let p0 = cam.evaluate(theta_start);
    if p0.lift.abs() > 1e-12 {
        return Err(study.error(
            "cam",
            "open_deg",
            "the cam has no base circle to start from (lift everywhere)",
        ));
    }
    Ok(theta_start)
}

/// The cylinder pressure placed on the cam, if the study has a `[gas]` section.
fn gas_load(study: &Study, cam: &CamProfile) -> Result<Option<gas::GasLoad>, StudyError> {
    Ok(match &study.gas_pressure {
        Some(p) => Some(gas::GasLoad::new(
            p.clone(),
            si(study, "gas", "port_pressure_bar")?,
            si(study, "gas", "peak_lift_crank_deg")?,
            cam,
        )),
        None => None,
    })
}

/// The nominal train's static equilibrium where the integration starts.
fn start_equilibrium(
    study: &Study,
    nominal: &Network,
    gas: Option<&gas::GasLoad>,
    theta_start: f64,
) -> Result<StaticState, StudyError> {
    // Equilibrium where the integration starts: the base circle, under the gas
    // pressure at the start angle.
    let start_state = CamState {
        gas_pressure: gas.map_or(0.0, |g| g.pressure_difference(theta_start)),
        ..CamState::BASE_CIRCLE
    };
    statics::equilibrium(nominal, &start_state)
        .map_err(|m| study.error("study", "topology", format!("nominal train: {m}")))
}

/// The highest frequency bounding the step from the stiffest corner and the friction
/// elements, Hz (see [`Model::corner_frequency_hz`]).
fn corner_frequency_hz(study: &Study, cam: &CamProfile) -> f64 {
    study
        .topology
        .build(&stiffest_corner(study))
        .ok()
        .and_then(|net| {
            let eq = statics::equilibrium(&net, &CamState::BASE_CIRCLE).ok()?;
            statics::modes(&net, &eq, &CamState::BASE_CIRCLE)
                .iter()
                .map(|m| m.frequency_hz)
                .reduce(f64::max)
        })
        .unwrap_or(0.0)
        // Seed 001's friction elements: their slip rate bounds the step like a mode.
        .max(friction::step_rate_hz(study, cam))
}

impl Model {
    /// Assembles the nominal model of a validated study.
    ///
    /// # Errors
    /// [`StudyError`] naming the key when the train cannot work as described (clearance
    /// larger than the lift, lift beyond the base radius, no static equilibrium).
    pub fn new(study: &Study) -> Result<Model, StudyError> {
        let cam = cam_profile(study)?;
        check_pivot_support(study)?;
        let nominal = nominal_network(study)?;
        let base_radius = check_lift(study, &cam, &nominal)?;
        let lash_max_at_cam = max_clearance_at_cam(study, &nominal, cam.max_lift())?;
        let geometry = cam_geometry(&cam, &nominal, base_radius, lash_max_at_cam);
        check_undercut(study, &cam, &nominal, base_radius)?;
        let theta_start = start_angle(study, &cam)?;
        let gas = gas_load(study, &cam)?;
        let equilibrium = start_equilibrium(study, &nominal, gas.as_ref(), theta_start)?;
        let modes = statics::modes(&nominal, &equilibrium, &CamState::BASE_CIRCLE);
        let corner_frequency_hz = corner_frequency_hz(study, &cam);
        Ok(Model {
            cam,
            geometry,
            nominal,
            equilibrium,
            modes,
            theta_start,
            corner_frequency_hz,
            gas,
        })
    }

    /// The excitation table of `plan`: the nominal cam and, with a `[gas]` section, the
    /// pressure difference across the valve head at every point.
    pub fn excitation(
        &self,
        plan: &crate::model::plan::SpeedPlan,
        profile_order: u32,
    ) -> crate::model::plan::Excitation {
        let e = crate::model::plan::Excitation::new(plan, &self.cam, &self.geometry, profile_order);
        match &self.gas {
            Some(g) => e.with_gas(g),
            None => e,
        }
    }

    /// Highest natural frequency any variant can have, Hz: the larger of the nominal
    /// network's and the stiffest corner's. The step is chosen from it, so a variant
    /// drawn at the stiff end of its tolerances is integrated as accurately as the
    /// nominal one (and the grid still depends on the study alone, not on the samples).
    ///
    /// A hydraulic lash adjuster's pressure equation adds a first-order mode `−λ`
    /// ([`network::HydraulicLaw::relaxation_rate`]): RK4's stability bound for it
    /// (`λ·Δt < 2.79`) is the oscillator's (`ω·Δt < 2.83`) to 1.5 %, so it enters as the
    /// frequency `λ/2π` (its stiffness `β·A²/V` is already in the modes).
    pub fn highest_frequency_hz(&self) -> f64 {
        let relaxation_hz = self.nominal.fastest_relaxation_rate() / (2.0 * std::f64::consts::PI);
        self.modes
            .iter()
            .map(|m| m.frequency_hz)
            .fold(self.corner_frequency_hz, f64::max)
            .max(relaxation_hz)
    }
}

/// The assembled network as text (`valvetol model`): coordinates, elements with their
/// static state, natural frequencies in the style of seed 000, table 3.
pub fn describe(study: &Study, model: &Model) -> String {
    use network::{CoordinateKind, ElementLaw};
    let net = &model.nominal;
    let mut s = format!(
        "{} — topology {}\n\nCoordinates (positive in the valve-opening direction)\n",
        study.name, net.topology
    );
    s += &format!(
        "  {:<3} {:<16} {:>14} {:>10} {:>16}\n",
        "#", "name", "mass/inertia", "unit", "kinematic ratio"
    );
    for (i, c) in net.coordinates.iter().enumerate() {
        let (m, unit) = match c.kind {
            CoordinateKind::Translation => (c.mass * 1e3, "g"),
            CoordinateKind::Rotation => (c.mass * 1e6, "kg·mm²"),
        };
        s += &format!(
            "  {:<3} {:<16} {:>14.4} {:>10} {:>16.4}\n",
            i, c.name, m, unit, c.kinematic_ratio
        );
    }
    s += "\nElements (δ > 0 is compression; force at static equilibrium on the base circle)\n";
    s += &format!(
        "  {:<20} {:<8} {:>14} {:>12} {:>12} {:>12}  terms\n",
        "name", "law", "k (N/mm)", "preload N", "δ (µm)", "force N"
    );
    for (i, e) in net.elements.iter().enumerate() {
        let (law, k, f0) = match e.law {
            ElementLaw::Spring(sp) => ("spring", sp.stiffness * 1e-3, sp.preload),
            ElementLaw::Gas(_) => ("gas", 0.0, 0.0),
            // Friction carries no stiffness and no static force (it acts on slip speeds).
            ElementLaw::Friction(_) => ("friction", 0.0, 0.0),
            // Its hydraulic stiffness β·A²/V0 and its force at the supply pressure.
            ElementLaw::Hydraulic(h) => ("hla", h.stiffness() * 1e-3, h.force(h.static_pressure())),
            // A contact shows its tangent stiffness at equilibrium (k1 when it is open).
            ElementLaw::Contact(c) => {
                let d = model.equilibrium.deflections[i];
                (
                    "contact",
                    if d > 0.0 {
                        c.tangent_stiffness(d)
                    } else {
                        c.linear
                    } * 1e-3,
                    0.0,
                )
            }
        };
        let terms: Vec<String> = e
            .terms
            .iter()
            .map(|t| {
                format!(
                    "{:+.4}·{}{}",
                    t.coefficient,
                    net.coordinates[t.coordinate].name,
                    match t.projection {
                        network::Projection::One => "",
                        network::Projection::CosPressureAngle => "·cosα",
                        network::Projection::SinPressureAngle => "·sinα",
                    }
                )
            })
            .collect();
        let gap = if e.gap != 0.0 {
            format!(" − gap {:.3} mm", e.gap * 1e3)
        } else {
            String::new()
        };
        let lift = if e.lift_coefficient != 0.0 {
            format!(" {:+}·h", e.lift_coefficient)
        } else {
            String::new()
        };
        s += &format!(
            "  {:<20} {:<8} {:>14.1} {:>12.1} {:>12.3} {:>12.2}  {}{}{}\n",
            e.name,
            law,
            k,
            f0,
            model.equilibrium.deflections[i] * 1e6,
            model.equilibrium.forces[i],
            terms.join(" "),
            lift,
            gap
        );
    }
    let table = |modes: &[Mode]| {
        let mut t = String::new();
        for (i, m) in modes.iter().enumerate() {
            let part: Vec<String> = m
                .participation
                .iter()
                .map(|(n, p)| format!("{n} {:.0}%", p * 100.0))
                .collect();
            t += &format!(
                "  f{:<2} = {:>10.1} Hz   {}\n",
                i + 1,
                m.frequency_hz,
                part.join(", ")
            );
        }
        t
    };
    s += "\nNatural frequencies (linearised on the base circle, all contacts closed)\n";
    s += &table(&model.modes);
    s += "\nNatural frequencies with the cam contact left out (the cam a separate body: how seed 000 table 3 reads)\n";
    s += &table(&modes_without_cam_contact(model));
    let lambda = model.nominal.fastest_relaxation_rate();
    if lambda > 0.0 {
        s += &format!(
            "\nHydraulic lash adjuster: fastest pressure relaxation λ = {:.4e} 1/s (check valve \
             open), taken as {:.1} Hz by the step rule\n",
            lambda,
            lambda / (2.0 * PI)
        );
    }
    s
}

/// Modes of the nominal network with its cam contact removed: the follower chain then
/// rests on the valve spring alone and the camshaft on its bearings. Seed 000 table 3
/// (39 Hz whole-train mode, a double 2701 Hz camshaft mode) is of this kind.
pub fn modes_without_cam_contact(model: &Model) -> Vec<Mode> {
    let mut net = model.nominal.clone();
    let mut state = model.equilibrium.clone();
    if let Some(i) = net.find_role(network::Role::CamContact) {
        net.elements.remove(i);
        state.deflections.remove(i);
        state.forces.remove(i);
    }
    statics::modes(&net, &state, &CamState::BASE_CIRCLE)
}
