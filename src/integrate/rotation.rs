//! Friction forces on the CPU lanes, and the rotation and camshaft-drive metrics (seed 001).
//!
//! Contract: [`FrictionLanes`] is one friction element's parameters across a block's
//! lanes; [`FrictionLanes::evaluate`] evaluates the law of
//! [`crate::model::friction::FrictionLaw`] on all lanes at once through
//! [`crate::model::law::Friction`], the code the scalar law runs too.
//! The rotation metrics' columns are rows of the metric registry
//! ([`crate::metrics::registry`], scope `Rotation` for a `[rotation]` section, or scope
//! `CamshaftDrive` for the drive torque alone of a `[camshaft_drive]` section: the lever
//! of every topology's cam contacts and [`drive_friction_lever`]; a network with neither
//! keeps its columns), and what they read is [`RotationSlots`];
//! [`RotationAccumulators`] reduces the measured revolutions to the quantities they
//! finish:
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
//!   `r_b + h`, or with `[camshaft_drive]` its coefficient on the lobe's contact (and on a
//!   desmodromic closing cam's, [`closing_friction_lever`]); its peak, its minimum (the train driving the camshaft on the closing
//!   flank) and its mean;
//! - mean friction power of the cam contact and of all friction elements,
//!   `P = N·μ(|S|)·|S|` (W).

use crate::metrics::RotationRecord;
pub use crate::metrics::{CamLever, RotationSlots};
use crate::model::law::{self, Friction, Lanes};
use crate::model::network::{ElementLaw, Network};

use super::cpu::LANES;
type Lane<const N: usize> = [f64; N];

/// One friction element across the lanes of a block.
#[derive(Clone)]
pub struct FrictionLanes<const N: usize = LANES> {
    /// Element giving the normal force.
    pub normal: usize,
    /// Normal force per newton of that element's force.
    pub ratio: Lane<N>,
    /// Normal force added whatever that force, N.
    pub offset: Lane<N>,
    /// μ_s, μ_d, v_s.
    pub mu_s: Lane<N>,
    /// Dynamic coefficient.
    pub mu_d: Lane<N>,
    /// Static transition slip speed, m/s.
    pub v_s: Lane<N>,
    /// Cam base radius for the cam drive slip `ω(r_b + h)`.
    pub drive_radius: Option<Lane<N>>,
    /// Axial coordinate (cross slip).
    pub axial: Option<usize>,
    /// For the cam contact: `b²/12` of the cam width b (m²).
    pub width_moment: Option<Lane<N>>,
}

impl<const N: usize> FrictionLanes<N> {
    /// The element `ei`'s friction parameters from every lane's network.
    pub fn new(nets: &[&Network; N], ei: usize) -> FrictionLanes<N> {
        let law = |l: usize| match nets[l].elements[ei].law {
            ElementLaw::Friction(f) => f,
            _ => unreachable!("structure checked by signature"),
        };
        let f0 = law(0);
        FrictionLanes {
            normal: f0.normal_element,
            ratio: std::array::from_fn(|l| law(l).normal_ratio),
            offset: std::array::from_fn(|l| law(l).normal_offset),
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
        dd: &Lane<N>,
        v: &[Lane<N>],
        kappa: &[Lane<N>],
        omega: f64,
        lift: &Lane<N>,
        rate: &Lane<N>,
        spin: usize,
    ) -> (Lane<N>, Lane<N>, Option<Lane<N>>) {
        let s = self.slip(dd, omega, lift);
        let axial = Lanes(self.cross_slip(v, kappa, rate));
        let (w, rho) = self
            .law()
            .cross_slip(axial, Lanes(v[spin]), omega, Lanes(*rate));
        (s, w.0, rho.map(|r| r.0))
    }

    /// The element's force along its slip (N), from the forces of the elements before it;
    /// for the cam contact it also adds the cross slip's moment `−ρ·N·g·w` to the spin
    /// coordinate's generalised force in `acc` (before the division by the inertia).
    #[inline(always)]
    #[allow(clippy::too_many_arguments)]
    pub fn evaluate(
        &self,
        force: &[Lane<N>],
        dd: &Lane<N>,
        v: &[Lane<N>],
        kappa: &[Lane<N>],
        omega: f64,
        lift: &Lane<N>,
        rate: &Lane<N>,
        spin: usize,
        acc: &mut [Lane<N>],
    ) -> Lane<N> {
        let n = Lanes(self.normal_force(force));
        let (s, w, rho) = self.slips(dd, v, kappa, omega, lift, rate, spin);
        let (s, w) = (Lanes(s), Lanes(w));
        let ng = self.law().force_per_slip(n, s, w);
        if let Some(rho) = rho {
            acc[spin] = (Lanes(acc[spin]) - Lanes(rho) * ng * w).0;
        }
        (ng * s).0
    }

    /// The slip along the force's direction: the coordinates' part `dd` plus the cam
    /// surface's `ω(r_b + h)`.
    #[inline(always)]
    pub fn slip(&self, dd: &Lane<N>, omega: f64, lift: &Lane<N>) -> Lane<N> {
        self.law().slip(Lanes(*dd), omega, Lanes(*lift)).0
    }

    /// The cross slip: the axial coordinate's absolute speed `v + κ·ḣ` (0 without one).
    #[inline(always)]
    pub fn cross_slip(&self, v: &[Lane<N>], kappa: &[Lane<N>], rate: &Lane<N>) -> Lane<N> {
        let mut w = [0.0; N];
        if let Some(a) = self.axial {
            for l in 0..N {
                w[l] = v[a][l] + kappa[a][l] * rate[l];
            }
        }
        w
    }

    /// The law's coefficients as whole-lane values (the fields, read in place).
    #[inline(always)]
    fn law(&self) -> Friction<Lanes<N>> {
        Friction {
            normal_ratio: Lanes(self.ratio),
            normal_offset: Lanes(self.offset),
            static_coefficient: Lanes(self.mu_s),
            dynamic_coefficient: Lanes(self.mu_d),
            static_velocity: Lanes(self.v_s),
            drive_radius: self.drive_radius.map(Lanes),
            width_moment: self.width_moment.map(Lanes),
        }
    }

    /// Normal force per lane from the source element's force, `ratio·|F| + offset`.
    #[inline(always)]
    pub fn normal_force(&self, force: &[Lane<N>]) -> Lane<N> {
        self.law().normal_force(Lanes(force[self.normal])).0
    }

    /// Dissipated power `N·μ(|S|)·|S|`, W, per lane.
    #[inline(always)]
    pub fn power(&self, n: &Lane<N>, s: &Lane<N>, w: &Lane<N>) -> Lane<N> {
        self.law().power(Lanes(*n), Lanes(*s), Lanes(*w)).0
    }
}

/// Running rotation and drive-torque accumulators of one block.
pub struct RotationAccumulators<const N: usize = LANES> {
    start_tappet: Lane<N>,
    start_valve: Lane<N>,
    torque_max: Lane<N>,
    torque_min: Lane<N>,
    torque_sum: Lane<N>,
    cam_power_sum: Lane<N>,
    power_sum: Lane<N>,
    /// `[camshaft_drive]` friction coefficient and base radius per lane (0 without).
    drive_mu: Lane<N>,
    drive_base_radius: Lane<N>,
    /// A desmodromic closing cam's contact element, pad centre distance with the valve
    /// closed, pad radius and lift ratio per lane ([`crate::model::friction::ClosingCamDrive`]).
    closing: Option<usize>,
    closing_centre: Lane<N>,
    closing_pad: Lane<N>,
    closing_ratio: Lane<N>,
    samples: usize,
}

/// What one measured sample gives the rotation metrics.
pub struct RotationSample<'a, const N: usize = LANES> {
    /// Deviations (the rotations' angles themselves: κ = 0), rad.
    pub u: &'a [Lane<N>],
    /// Deviation velocities.
    pub v: &'a [Lane<N>],
    /// Kinematic ratios per coordinate.
    pub kappa: &'a [Lane<N>],
    /// Element forces, N.
    pub force: &'a [Lane<N>],
    /// Cam lift h per lane, m.
    pub lift: &'a Lane<N>,
    /// Cam lift rate ḣ per lane, m/s.
    pub rate: &'a Lane<N>,
    /// cos α of the pressure angle per lane.
    pub cos_pressure: &'a Lane<N>,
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
    law::drive_friction_lever(base_radius, roller_radius, lift, cos_p)
}

/// The friction lever of a desmodromic closing cam about the camshaft, m: its pad's
/// centre is `R = R_0 + r_c − s·h` from the axis (`centre_closed = R_0 + r_c`), the pressure
/// angle `tan α_c = s·|h'|/R` (the centre's radial speed per radian over its distance),
/// and the lever the contact point's distance along the normal, `R·cos α_c − r_c`, as
/// for the lobe ([`drive_friction_lever`]).
#[inline(always)]
pub fn closing_friction_lever(
    centre_closed: f64,
    pad_radius: f64,
    lift_ratio: f64,
    lift: f64,
    lift_slope: f64,
) -> f64 {
    law::closing_friction_lever(centre_closed, pad_radius, lift_ratio, lift, lift_slope)
}

impl<const N: usize> RotationAccumulators<N> {
    /// Empty accumulators.
    pub fn new() -> RotationAccumulators<N> {
        RotationAccumulators {
            start_tappet: [0.0; N],
            start_valve: [0.0; N],
            torque_max: [f64::NEG_INFINITY; N],
            torque_min: [f64::INFINITY; N],
            torque_sum: [0.0; N],
            cam_power_sum: [0.0; N],
            power_sum: [0.0; N],
            drive_mu: [0.0; N],
            drive_base_radius: [0.0; N],
            closing: None,
            closing_centre: [0.0; N],
            closing_pad: [0.0; N],
            closing_ratio: [0.0; N],
            samples: 0,
        }
    }

    /// Empty accumulators for the block of `nets` (their `[camshaft_drive]` friction).
    pub fn for_lanes(nets: &[&Network; N]) -> RotationAccumulators<N> {
        let drive = |l: usize| nets[l].cam_drive;
        let closing = |l: usize| drive(l).and_then(|d| d.closing);
        RotationAccumulators {
            drive_mu: std::array::from_fn(|l| drive(l).map_or(0.0, |d| d.friction_coefficient)),
            drive_base_radius: std::array::from_fn(|l| drive(l).map_or(0.0, |d| d.base_radius)),
            closing: closing(0).map(|c| c.element),
            closing_centre: std::array::from_fn(|l| closing(l).map_or(0.0, |c| c.centre_distance)),
            closing_pad: std::array::from_fn(|l| closing(l).map_or(0.0, |c| c.pad_radius)),
            closing_ratio: std::array::from_fn(|l| closing(l).map_or(0.0, |c| c.lift_ratio)),
            ..Self::new()
        }
    }

    /// Adds one measured sample; `friction[k]` are the block's friction lanes of
    /// `slots.friction[k]`, `slip[e]` each friction element's slip part from its
    /// coordinates (the deflection rate the integrator computed).
    pub fn sample(
        &mut self,
        slots: &RotationSlots,
        friction: &[&FrictionLanes<N>],
        slip: &[Lane<N>],
        s: &RotationSample<N>,
    ) {
        if self.samples == 0 {
            if let (Some(t), Some(v)) = (slots.tappet, slots.valve) {
                self.start_tappet = s.u[t];
                self.start_valve = s.u[v];
            }
        }
        let mut power = [0.0; N];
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
            for l in 0..N {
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
        let lever: Option<Lane<N>> = ki
            .and_then(|k| friction[k].law().drive_lever(Lanes(*s.lift)))
            .map(|r| r.0);
        for l in 0..N {
            let mut t = cam_torque(slots, s, l);
            if let Some(cf) = slots.cam_friction {
                let r = lever.map_or(0.0, |r| r[l]);
                t += s.force[cf][l] * r;
            } else {
                // [camshaft_drive]: μ·F_n at the friction lever, the power T_f·ω.
                let lever = drive_friction_lever(
                    self.drive_base_radius[l],
                    slots.roller_radius,
                    s.lift[l],
                    s.cos_pressure[l],
                );
                let mut tf = self.drive_mu[l] * s.force[slots.cam_contact][l].abs() * lever;
                if let Some(c) = self.closing {
                    let lever = closing_friction_lever(
                        self.closing_centre[l],
                        self.closing_pad[l],
                        self.closing_ratio[l],
                        s.lift[l],
                        s.rate[l] / s.omega,
                    );
                    tf += self.drive_mu[l] * s.force[c][l].abs() * lever;
                }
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

    /// Lane `lane`'s record for the rotation or drive metrics, from the final angles `u`
    /// after `revolutions` measured revolutions at `camshaft_rpm` (the registry finishes
    /// it: [`crate::metrics::MetricLayout::finish`]; no angles for the drive alone).
    pub fn finish(
        &self,
        slots: &RotationSlots,
        u: &[Lane<N>],
        lane: usize,
        revolutions: f64,
        camshaft_rpm: f64,
    ) -> RotationRecord {
        RotationRecord {
            tappet_angle: slots.tappet.map(|t| u[t][lane] - self.start_tappet[lane]),
            valve_angle: slots.valve.map(|v| u[v][lane] - self.start_valve[lane]),
            revolutions,
            camshaft_rpm,
            torque_max: self.torque_max[lane],
            torque_min: self.torque_min[lane],
            torque_sum: self.torque_sum[lane],
            cam_power_sum: self.cam_power_sum[lane],
            power_sum: self.power_sum[lane],
            samples: self.samples.max(1) as f64,
        }
    }
}

/// The cam contacts' part of the drive torque in lane `l`, N·m: `Σ F·s_h·P(α)·h'` with
/// `h' = ḣ/ω` (the power balance `T·ω = Σ F·ḋ_cam`: each contact's force times the rate
/// at which the cam alone closes it).
#[inline(always)]
fn cam_torque<const N: usize>(slots: &RotationSlots, s: &RotationSample<N>, l: usize) -> f64 {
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

impl<const N: usize> Default for RotationAccumulators<N> {
    fn default() -> Self {
        Self::new()
    }
}
