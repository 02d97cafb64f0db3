//! Friction forces on the CPU lanes, and the rotation and camshaft-drive metrics (seed 001).
//!
//! Contract: [`FrictionLanes`] is one friction element's parameters across a block's
//! lanes; [`FrictionLanes::evaluate`] evaluates the law of
//! [`crate::model::friction::FrictionLaw`] lane by lane with the same arithmetic.
//! [`RotationSlots::define`] lists the metric columns of a network that has a
//! `[rotation]` section, or only the drive torque's ([`DRIVE_METRICS`], the lever of every
//! topology's cam contacts and [`drive_friction_lever`]) for a `[camshaft_drive]` section
//! (none otherwise, so a study with neither keeps its columns);
//! [`RotationAccumulators`] reduces the measured revolutions to them:
//!
//! - rotation of the tappet and the valve per camshaft revolution (deg, signed: positive
//!   in the direction the cam friction turns the tappet for a positive offset), and their
//!   mean speeds (rev/min);
//! - `valve_not_rotating`: the valve turned less than
//!   [`crate::model::friction::ROTATING_DEG_PER_REV`] per revolution;
//! - camshaft drive torque `T = F_n·s_h·h'(θ) + F_f·(r_b + h)` (N·m, positive when the
//!   train loads the camshaft), where `F_n` is the cam contact force, `s_h` its lift
//!   coefficient, `h' = ḣ/ω` the contact's offset on a flat tappet (the normal force's
//!   lever about the camshaft) and `F_f` the cam friction force at the cam radius
//!   `r_b + h`; its peak, its minimum (the train driving the camshaft on the closing
//!   flank) and its mean;
//! - mean friction power of the cam contact and of all friction elements,
//!   `P = N·μ(|S|)·|S|` (W).

use crate::metrics::MetricKind;
use crate::model::friction::{coefficient_per_slip, ROTATING_DEG_PER_REV};
use crate::model::network::{ElementLaw, FollowerGeometry, Network, Projection};

use super::cpu::LANES;
type Lane = [f64; LANES];

/// One friction element across the lanes of a block.
#[derive(Clone)]
pub struct FrictionLanes {
    /// Element giving the normal force.
    pub normal: usize,
    /// Normal force per newton of that element's force.
    pub ratio: Lane,
    /// μ_s, μ_d, v_s.
    pub mu_s: Lane,
    /// Dynamic coefficient.
    pub mu_d: Lane,
    /// Static transition slip speed, m/s.
    pub v_s: Lane,
    /// Cam base radius for the cam drive slip `ω(r_b + h)`.
    pub drive_radius: Option<Lane>,
    /// Axial coordinate (cross slip).
    pub axial: Option<usize>,
    /// For the cam contact: `b²/12` of the cam width b (m²).
    pub width_moment: Option<Lane>,
}

impl FrictionLanes {
    /// The element `ei`'s friction parameters from every lane's network.
    pub fn new(nets: &[&Network; LANES], ei: usize) -> FrictionLanes {
        let law = |l: usize| match nets[l].elements[ei].law {
            ElementLaw::Friction(f) => f,
            _ => unreachable!("structure checked by signature"),
        };
        let f0 = law(0);
        FrictionLanes {
            normal: f0.normal_element,
            ratio: std::array::from_fn(|l| law(l).normal_ratio),
            mu_s: std::array::from_fn(|l| law(l).static_coefficient),
            mu_d: std::array::from_fn(|l| law(l).dynamic_coefficient),
            v_s: std::array::from_fn(|l| law(l).static_velocity),
            drive_radius: f0
                .cam_drive_radius
                .map(|_| std::array::from_fn(|l| law(l).cam_drive_radius.unwrap_or(0.0))),
            axial: f0.axial,
            width_moment: f0
                .cam_drive_radius
                .map(|_| std::array::from_fn(|l| law(l).cam_width * law(l).cam_width / 12.0)),
        }
    }

    /// Slip along the force (`s`), across it (`w`) and, for the cam contact, the cross
    /// lever `ρ = sqrt(h'² + b²/12)` with `h' = ḣ/ω` (`spin` is the coordinate of the
    /// element's first term, the tappet's rotation).
    #[inline(always)]
    #[allow(clippy::too_many_arguments)]
    pub fn slips(
        &self,
        dd: &Lane,
        v: &[Lane],
        kappa: &[Lane],
        omega: f64,
        lift: &Lane,
        rate: &Lane,
        spin: usize,
    ) -> (Lane, Lane, Option<Lane>) {
        let s = self.slip(dd, omega, lift);
        let mut w = self.cross_slip(v, kappa, rate);
        let rho = self.width_moment.map(|b2| {
            let rho: Lane = std::array::from_fn(|l| {
                let xc = rate[l] / omega;
                (xc * xc + b2[l]).sqrt()
            });
            for l in 0..LANES {
                w[l] = rho[l] * v[spin][l];
            }
            rho
        });
        (s, w, rho)
    }

    /// The element's force along its slip (N), from the forces of the elements before it;
    /// for the cam contact it also adds the cross slip's moment `−ρ·N·g·w` to the spin
    /// coordinate's generalised force in `acc` (before the division by the inertia).
    #[inline(always)]
    #[allow(clippy::too_many_arguments)]
    pub fn evaluate(
        &self,
        force: &[Lane],
        dd: &Lane,
        v: &[Lane],
        kappa: &[Lane],
        omega: f64,
        lift: &Lane,
        rate: &Lane,
        spin: usize,
        acc: &mut [Lane],
    ) -> Lane {
        let n = self.normal_force(force);
        let (s, w, rho) = self.slips(dd, v, kappa, omega, lift, rate, spin);
        let mut f = [0.0; LANES];
        for l in 0..LANES {
            let x = (s[l] * s[l] + w[l] * w[l]).sqrt();
            let ng = n[l] * coefficient_per_slip(x, self.mu_s[l], self.mu_d[l], self.v_s[l]);
            f[l] = ng * s[l];
            if let Some(rho) = &rho {
                acc[spin][l] -= rho[l] * ng * w[l];
            }
        }
        f
    }

    /// The slip along the force's direction: the coordinates' part `dd` plus the cam
    /// surface's `ω(r_b + h)`.
    #[inline(always)]
    pub fn slip(&self, dd: &Lane, omega: f64, lift: &Lane) -> Lane {
        let mut s = *dd;
        if let Some(r) = &self.drive_radius {
            for l in 0..LANES {
                s[l] += omega * (r[l] + lift[l]);
            }
        }
        s
    }

    /// The cross slip: the axial coordinate's absolute speed `v + κ·ḣ` (0 without one).
    #[inline(always)]
    pub fn cross_slip(&self, v: &[Lane], kappa: &[Lane], rate: &Lane) -> Lane {
        let mut w = [0.0; LANES];
        if let Some(a) = self.axial {
            for l in 0..LANES {
                w[l] = v[a][l] + kappa[a][l] * rate[l];
            }
        }
        w
    }

    /// Normal force per lane from the source element's force.
    #[inline(always)]
    pub fn normal_force(&self, force: &[Lane]) -> Lane {
        let src = &force[self.normal];
        std::array::from_fn(|l| self.ratio[l] * src[l].abs())
    }

    /// Dissipated power `N·μ(|S|)·|S|`, W, per lane.
    #[inline(always)]
    pub fn power(&self, n: &Lane, s: &Lane, w: &Lane) -> Lane {
        std::array::from_fn(|l| {
            let x2 = s[l] * s[l] + w[l] * w[l];
            let g = coefficient_per_slip(x2.sqrt(), self.mu_s[l], self.mu_d[l], self.v_s[l]);
            n[l] * g * x2
        })
    }
}

/// Metrics per rotation block (a `[rotation]` section).
pub const ROTATION_METRICS: usize = 10;
/// Metrics of the camshaft drive alone (a `[camshaft_drive]` section without
/// `[rotation]`): torque peak, minimum and mean, and the cam friction power.
pub const DRIVE_METRICS: usize = 4;

/// An element whose deflection holds the cam lift (a cam contact, or a spring standing
/// for one): its force's lever about the camshaft is `∂d/∂θ = s_h·P(α)·h'(θ)`.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize)]
pub struct CamLever {
    /// The element.
    pub element: usize,
    /// Its lift coefficient `s_h`.
    pub lift_coefficient: f64,
    /// Whether the lift is projected by `cos α` (else by 1).
    pub cos_projection: bool,
}

/// Where the rotation metrics sit and what they read.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct RotationSlots {
    /// First metric index (see [`RotationSlots::define`] for the order).
    pub first: usize,
    /// Tappet rotation coordinate (`None`: the camshaft drive alone, [`DRIVE_METRICS`]).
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
    /// The rotation metric columns of `net`, appended through `def` from index `n`: the
    /// [`ROTATION_METRICS`] of a `[rotation]` section (`tappet_rotation` /
    /// `valve_rotation` coordinates), else the [`DRIVE_METRICS`] of a `[camshaft_drive]`
    /// section, else `None` (a study with neither keeps its columns).
    pub fn define(
        net: &Network,
        n: usize,
        def: &mut dyn FnMut(String, &'static str, MetricKind, String),
    ) -> Option<RotationSlots> {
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
            define_drive(def);
            return Some(RotationSlots {
                first: n,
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
        for (part, who) in [("tappet", "tappet"), ("valve", "valve")] {
            def(
                format!("{part}_rotation_deg_per_rev"),
                "deg",
                MetricKind::Continuous,
                format!("rotation of the {who} about its axis per camshaft revolution, mean over the measured revolutions (signed: + is the way the cam friction turns the tappet for a positive offset)"),
            );
        }
        for part in ["tappet", "valve"] {
            def(
                format!("{part}_rotation_speed_rpm"),
                "rev/min",
                MetricKind::Continuous,
                format!("mean rotational speed of the {part} about its axis"),
            );
        }
        def(
            "valve_not_rotating".into(),
            "-",
            MetricKind::Event,
            format!("1 if the valve turned less than {ROTATING_DEG_PER_REV}° per camshaft revolution (either way)"),
        );
        def(
            "camshaft_torque_max_nm".into(),
            "N·m",
            MetricKind::Continuous,
            "peak camshaft drive torque of this lobe: cam contact force × its lever h'(θ) plus cam friction × (r_b + h), sampled".into(),
        );
        def(
            "camshaft_torque_min_nm".into(),
            "N·m",
            MetricKind::Continuous,
            "smallest camshaft drive torque (negative: the spring drives the camshaft on the closing flank)".into(),
        );
        def(
            "camshaft_torque_mean_nm".into(),
            "N·m",
            MetricKind::Continuous,
            "mean camshaft drive torque over the measured revolutions (the losses: friction and damping)".into(),
        );
        def(
            "cam_friction_power_mean_w".into(),
            "W",
            MetricKind::Continuous,
            "mean power dissipated by friction at the cam–tappet contact".into(),
        );
        def(
            "friction_power_mean_w".into(),
            "W",
            MetricKind::Continuous,
            "mean power dissipated by all friction elements (cam, bore, stem tip, guide)".into(),
        );
        Some(RotationSlots {
            first: n,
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
}

/// The [`DRIVE_METRICS`] columns of a `[camshaft_drive]` section.
fn define_drive(def: &mut dyn FnMut(String, &'static str, MetricKind, String)) {
    def(
        "camshaft_torque_max_nm".into(),
        "N·m",
        MetricKind::Continuous,
        "peak camshaft drive torque of this lobe: each cam contact's force × its lever ∂d/∂θ (flat follower: h'; roller: (r_b + r_r + h)·sin α) plus the cam friction's moment, sampled".into(),
    );
    def(
        "camshaft_torque_min_nm".into(),
        "N·m",
        MetricKind::Continuous,
        "smallest camshaft drive torque (negative: the spring drives the camshaft on the closing flank)".into(),
    );
    def(
        "camshaft_torque_mean_nm".into(),
        "N·m",
        MetricKind::Continuous,
        "mean camshaft drive torque over the measured revolutions (the losses: friction and damping)".into(),
    );
    def(
        "cam_friction_power_mean_w".into(),
        "W",
        MetricKind::Continuous,
        "mean power the cam friction ([camshaft_drive] cam_friction) draws from the camshaft"
            .into(),
    );
}

/// Running rotation and drive-torque accumulators of one block.
pub struct RotationAccumulators {
    start_tappet: Lane,
    start_valve: Lane,
    torque_max: Lane,
    torque_min: Lane,
    torque_sum: Lane,
    cam_power_sum: Lane,
    power_sum: Lane,
    /// `[camshaft_drive]` friction coefficient and base radius per lane (0 without).
    drive_mu: Lane,
    drive_base_radius: Lane,
    samples: usize,
}

/// What one measured sample gives the rotation metrics.
pub struct RotationSample<'a> {
    /// Deviations (the rotations' angles themselves: κ = 0), rad.
    pub u: &'a [Lane],
    /// Deviation velocities.
    pub v: &'a [Lane],
    /// Kinematic ratios per coordinate.
    pub kappa: &'a [Lane],
    /// Element forces, N.
    pub force: &'a [Lane],
    /// Cam lift h per lane, m.
    pub lift: &'a Lane,
    /// Cam lift rate ḣ per lane, m/s.
    pub rate: &'a Lane,
    /// cos α of the pressure angle per lane.
    pub cos_pressure: &'a Lane,
    /// Camshaft speed, rad/s.
    pub omega: f64,
}

/// The friction lever of the `[camshaft_drive]` friction about the camshaft, m: the
/// contact point's distance from the camshaft axis along the contact normal,
/// `(r_b + r_r + h)·cos α − r_r` (an in-line roller of radius `r_r`; `r_b + h` for a flat
/// follower, whose pressure angle is 0). The normal force's own lever is
/// `(r_b + r_r + h)·sin α = h'·cos α` (`tan α = h'/(r_b + r_r + h)`, cam.rs
/// `roller_pressure_angle`), the `∂d/∂θ` of [`CamLever`].
#[inline(always)]
pub fn drive_friction_lever(base_radius: f64, roller_radius: f64, lift: f64, cos_p: f64) -> f64 {
    (base_radius + roller_radius + lift) * cos_p - roller_radius
}

impl RotationAccumulators {
    /// Empty accumulators.
    pub fn new() -> RotationAccumulators {
        RotationAccumulators {
            start_tappet: [0.0; LANES],
            start_valve: [0.0; LANES],
            torque_max: [f64::NEG_INFINITY; LANES],
            torque_min: [f64::INFINITY; LANES],
            torque_sum: [0.0; LANES],
            cam_power_sum: [0.0; LANES],
            power_sum: [0.0; LANES],
            drive_mu: [0.0; LANES],
            drive_base_radius: [0.0; LANES],
            samples: 0,
        }
    }

    /// Empty accumulators for the block of `nets` (their `[camshaft_drive]` friction).
    pub fn for_lanes(nets: &[&Network; LANES]) -> RotationAccumulators {
        let drive = |l: usize| nets[l].cam_drive;
        RotationAccumulators {
            drive_mu: std::array::from_fn(|l| drive(l).map_or(0.0, |d| d.friction_coefficient)),
            drive_base_radius: std::array::from_fn(|l| drive(l).map_or(0.0, |d| d.base_radius)),
            ..Self::new()
        }
    }

    /// Adds one measured sample; `friction[k]` are the block's friction lanes of
    /// `slots.friction[k]`, `slip[e]` each friction element's slip part from its
    /// coordinates (the deflection rate the integrator computed).
    pub fn sample(
        &mut self,
        slots: &RotationSlots,
        friction: &[&FrictionLanes],
        slip: &[Lane],
        s: &RotationSample,
    ) {
        if self.samples == 0 {
            if let (Some(t), Some(v)) = (slots.tappet, slots.valve) {
                self.start_tappet = s.u[t];
                self.start_valve = s.u[v];
            }
        }
        let mut power = [0.0; LANES];
        for (k, &e) in slots.friction.iter().enumerate() {
            let fr = friction[k];
            let n = fr.normal_force(s.force);
            let (sl, w, _) = fr.slips(
                &slip[e],
                s.v,
                s.kappa,
                s.omega,
                s.lift,
                s.rate,
                slots.spin[k],
            );
            let p = fr.power(&n, &sl, &w);
            for l in 0..LANES {
                power[l] += p[l];
                if Some(e) == slots.cam_friction {
                    self.cam_power_sum[l] += p[l];
                }
            }
        }
        let ki = slots
            .friction
            .iter()
            .position(|&e| Some(e) == slots.cam_friction);
        let radius = ki.and_then(|k| friction[k].drive_radius);
        for l in 0..LANES {
            let mut t = cam_torque(slots, s, l);
            if let Some(cf) = slots.cam_friction {
                let r = radius.map_or(0.0, |r| r[l] + s.lift[l]);
                t += s.force[cf][l] * r;
            } else {
                // [camshaft_drive]: μ·F_n at the friction lever, the power T_f·ω.
                let lever = drive_friction_lever(
                    self.drive_base_radius[l],
                    slots.roller_radius,
                    s.lift[l],
                    s.cos_pressure[l],
                );
                let tf = self.drive_mu[l] * s.force[slots.cam_contact][l].abs() * lever;
                t += tf;
                self.cam_power_sum[l] += tf * s.omega;
            }
            self.torque_max[l] = self.torque_max[l].max(t);
            self.torque_min[l] = self.torque_min[l].min(t);
            self.torque_sum[l] += t;
            self.power_sum[l] += power[l];
        }
        self.samples += 1;
    }

    /// Writes lane `lane`'s metrics ([`ROTATION_METRICS`] or [`DRIVE_METRICS`]) into `out` (from
    /// `slots.first`), from the final angles `u` after `revolutions` measured revolutions
    /// at `camshaft_rpm`.
    pub fn finish(
        &self,
        slots: &RotationSlots,
        u: &[Lane],
        lane: usize,
        revolutions: f64,
        camshaft_rpm: f64,
        out: &mut [f64],
    ) {
        let i = slots.first;
        let n = self.samples.max(1) as f64;
        let (Some(tr), Some(vr)) = (slots.tappet, slots.valve) else {
            out[i] = self.torque_max[lane];
            out[i + 1] = self.torque_min[lane];
            out[i + 2] = self.torque_sum[lane] / n;
            out[i + 3] = self.cam_power_sum[lane] / n;
            return;
        };
        let tappet = (u[tr][lane] - self.start_tappet[lane]).to_degrees() / revolutions;
        let valve = (u[vr][lane] - self.start_valve[lane]).to_degrees() / revolutions;
        out[i] = tappet;
        out[i + 1] = valve;
        out[i + 2] = tappet / 360.0 * camshaft_rpm;
        out[i + 3] = valve / 360.0 * camshaft_rpm;
        out[i + 4] = if valve.abs() < ROTATING_DEG_PER_REV {
            1.0
        } else {
            0.0
        };
        out[i + 5] = self.torque_max[lane];
        out[i + 6] = self.torque_min[lane];
        out[i + 7] = self.torque_sum[lane] / n;
        out[i + 8] = self.cam_power_sum[lane] / n;
        out[i + 9] = self.power_sum[lane] / n;
    }
}

/// The cam contacts' part of the drive torque in lane `l`, N·m: `Σ F·s_h·P(α)·h'` with
/// `h' = ḣ/ω` (the power balance `T·ω = Σ F·ḋ_cam`: each contact's force times the rate
/// at which the cam alone closes it).
#[inline(always)]
fn cam_torque(slots: &RotationSlots, s: &RotationSample, l: usize) -> f64 {
    let mut t = 0.0;
    for (k, c) in slots.cams.iter().enumerate() {
        let lever = if c.cos_projection {
            c.lift_coefficient * s.cos_pressure[l] * s.rate[l] / s.omega
        } else {
            c.lift_coefficient * s.rate[l] / s.omega
        };
        let part = s.force[c.element][l] * lever;
        // The first term alone, not 0 + it: the same bits as a single-cam sum.
        t = if k == 0 { part } else { t + part };
    }
    t
}

impl Default for RotationAccumulators {
    fn default() -> Self {
        Self::new()
    }
}
