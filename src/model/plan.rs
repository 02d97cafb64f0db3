//! The time grid of one speed and the cam excitation tabulated on it.
//!
//! Contract: a [`SpeedPlan`] fixes an integer number of steps per camshaft revolution
//! (so every revolution sees the same cam angles and the table needs no interpolation);
//! the [`Excitation`] table holds the nominal cam state at every half step (the RK4 stage
//! times), shared by every variant at that speed. A variant's own cam errors
//! (eccentricity, profile error) are sinusoids in cam angle whose coefficients it
//! carries ([`CamErrors`]); [`LaneCam::at`] combines them with the table. Both backends
//! read this one table. A finer grid of the same speed (the discretisation check's h/2
//! and h/4) is a view on it ([`Excitation::refined`]) that the CPU integrator reads as it
//! reads a built table, with the same bits.

use std::f64::consts::PI;
use std::sync::Arc;

use rayon::prelude::*;

use crate::model::cam::{self, CamProfile};
use crate::model::network::FollowerGeometry;

/// Time grid of one camshaft speed.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct SpeedPlan {
    /// Camshaft speed, rpm.
    pub camshaft_rpm: f64,
    /// Camshaft angular velocity ω, rad/s.
    pub omega: f64,
    /// Integration steps per camshaft revolution.
    pub steps_per_revolution: usize,
    /// Step, s.
    pub step: f64,
    /// Revolutions simulated.
    pub revolutions: u32,
    /// Leading revolutions not measured.
    pub settling_revolutions: u32,
    /// Cam angle at the start (middle of the base circle), rad.
    pub theta_start: f64,
}

impl SpeedPlan {
    /// Total steps simulated.
    pub fn total_steps(&self) -> usize {
        self.steps_per_revolution * self.revolutions as usize
    }

    /// Steps before measuring starts.
    pub fn settling_steps(&self) -> usize {
        self.steps_per_revolution * self.settling_revolutions as usize
    }

    /// Cam angle advanced per step, rad.
    pub fn step_angle(&self) -> f64 {
        2.0 * PI / self.steps_per_revolution as f64
    }

    /// This plan with its step divided by `k`: the same grid subdivided exactly (k·N
    /// steps per revolution), so every cam angle of this grid is on the finer one.
    pub fn refined(&self, k: usize) -> SpeedPlan {
        let steps = self.steps_per_revolution * k;
        SpeedPlan {
            steps_per_revolution: steps,
            step: 2.0 * PI / self.omega / steps as f64,
            ..self.clone()
        }
    }
}

/// How the step is chosen (DESIGN: from the highest natural frequency and the cam
/// resolution).
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize)]
pub struct StepRule {
    /// Largest ω_max·Δt allowed (RK4 is stable to 2.83; accuracy wants far less).
    pub omega_step: f64,
    /// Fewest steps per camshaft revolution.
    pub min_steps_per_revolution: usize,
    /// Fewest steps per wave of the profile error.
    pub steps_per_profile_wave: usize,
}

impl Default for StepRule {
    fn default() -> Self {
        StepRule {
            omega_step: 0.25,
            min_steps_per_revolution: 3600,
            steps_per_profile_wave: 40,
        }
    }
}

/// RK4 on `ẍ = −ω²x` is stable while `ω·Δt < 2√2`.
pub const RK4_STABILITY_LIMIT: f64 = 2.0 * std::f64::consts::SQRT_2;

/// A requested step RK4 cannot integrate stably (the study's `step_us`).
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error(
    "step {:.3} µs is unstable for the network's highest natural frequency {:.0} Hz \
     (RK4 needs ω·Δt < {:.2}; use step_us ≤ {:.3})",
    step_s * 1e6,
    highest_frequency_hz,
    RK4_STABILITY_LIMIT,
    largest_step_s * 1e6
)]
pub struct UnstableStep {
    /// The step asked for, s.
    pub step_s: f64,
    /// The network's highest natural frequency, Hz.
    pub highest_frequency_hz: f64,
    /// The largest step accepted (90 % of the stability limit), s.
    pub largest_step_s: f64,
}

/// Chooses the grid for one speed.
///
/// # Errors
/// [`UnstableStep`]: a requested step that RK4 cannot integrate stably for the network's
/// highest natural frequency.
#[allow(clippy::too_many_arguments)]
pub fn plan_speed(
    camshaft_rpm: f64,
    highest_frequency_hz: f64,
    step_override: Option<f64>,
    rule: &StepRule,
    profile_order: u32,
    revolutions: u32,
    settling_revolutions: u32,
    theta_start: f64,
) -> Result<SpeedPlan, UnstableStep> {
    let omega = camshaft_rpm * 2.0 * PI / 60.0;
    let period = 2.0 * PI / omega;
    let omega_max = 2.0 * PI * highest_frequency_hz;
    let dt_target = match step_override {
        Some(dt) => {
            if omega_max * dt >= 0.9 * RK4_STABILITY_LIMIT {
                return Err(UnstableStep {
                    step_s: dt,
                    highest_frequency_hz,
                    largest_step_s: 0.9 * RK4_STABILITY_LIMIT / omega_max,
                });
            }
            dt
        }
        None => rule.omega_step / omega_max.max(1e-30),
    };
    let mut steps = steps_for(period, dt_target);
    if step_override.is_none() {
        steps = steps
            .max(rule.min_steps_per_revolution)
            .max(rule.steps_per_profile_wave * profile_order as usize);
    }
    let steps = steps.max(16);
    Ok(SpeedPlan {
        camshaft_rpm,
        omega,
        steps_per_revolution: steps,
        step: period / steps as f64,
        revolutions,
        settling_revolutions,
        theta_start,
    })
}

/// Relative tolerance on the quotient period / step before it is rounded up to whole
/// steps: a quotient within this of an integer is that integer. 1e-9 is ~10⁷ ulps of a
/// quotient of ~10⁴ (rounding of `60/rpm` and of `step_us · 1e-6` leave a few ulps), and
/// far below one step in any grid (at most ~10⁸ steps per revolution would be needed to
/// be moved by it).
pub const STEP_COUNT_TOLERANCE: f64 = 1e-9;

/// Whole steps per revolution for a step of at most `dt` s: `⌈period/dt⌉`, except that a
/// quotient within [`STEP_COUNT_TOLERANCE`] (relative) of an integer is that integer —
/// `step_us = 1` at 4000 rpm is 15000 steps, not the 15001 that `ceil(15000.000000000002)`
/// gives (the step is then `period/15000`, equal to 1 µs to 1e-9).
pub fn steps_for(period: f64, dt: f64) -> usize {
    let q = period / dt;
    let nearest = q.round();
    if (q - nearest).abs() <= STEP_COUNT_TOLERANCE * nearest.max(1.0) {
        nearest as usize
    } else {
        q.ceil() as usize
    }
}

/// The grid a study integrates `camshaft_rpm` on: the study's step override,
/// revolutions and profile order, the model's highest natural frequency and start angle.
///
/// # Errors
/// [`UnstableStep`]: a `step_us` that RK4 cannot integrate stably for the network.
pub fn plan_for_study(
    study: &crate::study::Study,
    model: &crate::model::Model,
    camshaft_rpm: f64,
) -> Result<SpeedPlan, UnstableStep> {
    plan_speed(
        camshaft_rpm,
        model.highest_frequency_hz(),
        study.step,
        &StepRule::default(),
        study.profile_error_order,
        study.revolutions,
        study.settling_revolutions,
        model.theta_start,
    )
}

/// Nominal cam state at one half step (time derivatives at the plan's speed).
#[repr(C)]
#[derive(Debug, Clone, Copy, PartialEq, Default, bytemuck::Pod, bytemuck::Zeroable)]
pub struct ExcitationPoint {
    /// Lift h, m.
    pub lift: f64,
    /// dh/dt, m/s.
    pub lift_rate: f64,
    /// d²h/dt², m/s².
    pub lift_accel: f64,
    /// cos of the nominal pressure angle.
    pub cos_pressure: f64,
    /// sin of the nominal pressure angle.
    pub sin_pressure: f64,
    /// 1 / pitch radius (roller) — how an axis offset turns the pressure angle; 0 for a
    /// flat follower, 1/m.
    pub inv_pitch_radius: f64,
    /// Radius of curvature of the cam surface at the contact, m (negative: concave).
    pub cam_radius: f64,
    /// sin θ, cos θ (eccentricity terms).
    pub sin_theta: f64,
    /// cos θ.
    pub cos_theta: f64,
    /// sin nθ, cos nθ (profile error terms).
    pub sin_n_theta: f64,
    /// cos nθ.
    pub cos_n_theta: f64,
    /// 1 from the nominal lift's peak to the end of the revolution (the closing half of
    /// the event and the base circle after it), else 0: where a seat contact is the
    /// valve's return, not its opening. Whether a contact should be closed is judged per
    /// variant from its own lift and clearance ([`Excitation::ramp_height`]), not here.
    pub after_peak: f64,
    /// Pressure difference across the valve head `p_cyl − p_port`, Pa (0 without a
    /// `[gas]` section): a function of crank angle alone, so shared by every variant.
    pub gas_pressure: f64,
}

/// The excitation table of one speed.
///
/// A table built for its plan ([`Excitation::new`]) holds every point. A view on a finer
/// grid ([`Excitation::refined`]) holds only the points that grid's steps start and
/// end at — they are the built table's, shared — and computes the points inside a step
/// from the cam law when a step is taken as substeps ([`Excitation::step_detail`]).
#[derive(Debug, Clone, PartialEq)]
pub struct Excitation {
    /// Grid.
    pub plan: SpeedPlan,
    /// The stored points, every `2^stride_shift`-th of the grid's. The grid has
    /// `2·SUBSTEPS·steps_per_revolution + 1` points, a half substep apart: step `n` spans
    /// indices `2·SUBSTEPS·(n mod N)` to `+2·SUBSTEPS` ([`Excitation::step_points`]), its
    /// substep `i` the three from `+2i` ([`Excitation::step_detail`]).
    pub points: Arc<Vec<ExcitationPoint>>,
    /// log₂ of the grid points per stored point: 0 for a built table, at most
    /// log₂ [`SUBSTEPS`] for a view, so that every step's start, middle and end are stored.
    stride_shift: u32,
    /// What each point is computed from (None: a table given point by point,
    /// [`Excitation::from_points`]).
    law: Option<Arc<PointLaw>>,
    /// Index (on the grid) of the first point of the largest nominal lift: where
    /// [`ExcitationPoint::after_peak`] becomes 1.
    peak: usize,
    /// Smallest and largest nominal lift over every point of the grid, m.
    lift_range: (f64, f64),
    /// Profile-error harmonic number n.
    pub profile_order: f64,
    /// Height of the taller constant-velocity ramp (lift table: its event threshold), m.
    /// A variant's follower is on the event where its own lift (eccentricity and profile
    /// error included) is above this and above its own clearance, referred to the cam,
    /// plus [`ENGAGEMENT_MARGIN`].
    pub ramp_height: f64,
}

/// The points of one step, start to end a half substep apart, for its substeps
/// ([`Excitation::step_detail`]); scratch a stepper owns, remembering the step it holds.
#[derive(Debug, Clone)]
pub struct StepDetail {
    /// Step (mod the revolution) whose points `points` holds, `usize::MAX` for none.
    step: usize,
    points: [ExcitationPoint; 2 * SUBSTEPS + 1],
}

impl Default for StepDetail {
    fn default() -> StepDetail {
        StepDetail {
            step: usize::MAX,
            points: [ExcitationPoint::default(); 2 * SUBSTEPS + 1],
        }
    }
}

/// What a table point is computed from: the cam law, the follower geometry and the gas
/// load. A point depends on its own angle alone ([`PointLaw::point`]), which is what
/// lets a view on a finer grid share a built table's points bit for bit.
#[derive(Debug, Clone, PartialEq)]
struct PointLaw {
    profile: CamProfile,
    geometry: CamGeometry,
    gas: Option<crate::model::gas::GasLoad>,
    /// Profile-error harmonic number n.
    order: f64,
}

impl PointLaw {
    /// The cam angle of point `k` of `plan`'s grid, rad.
    #[inline]
    fn theta(plan: &SpeedPlan, k: usize) -> f64 {
        plan.theta_start + k as f64 * (plan.step_angle() / (2 * SUBSTEPS) as f64)
    }

    /// Point `k` of `plan`'s grid, its peak marking left 0.
    fn point(&self, plan: &SpeedPlan, k: usize) -> ExcitationPoint {
        let theta = PointLaw::theta(plan, k);
        let p = self.profile.evaluate(theta);
        let w = plan.omega;
        let n = self.order;
        let g = &self.geometry;
        let (cos_p, sin_p, inv_pitch, radius) = match g.follower {
            FollowerGeometry::Flat => (
                1.0,
                0.0,
                0.0,
                cam::flat_follower_curvature_radius(g.base_radius, &p),
            ),
            FollowerGeometry::Roller { radius } => {
                let a = cam::roller_pressure_angle(g.base_radius, radius, &p);
                (
                    a.cos(),
                    a.sin(),
                    1.0 / (g.base_radius + radius + p.lift),
                    cam::roller_curvature_radius(g.base_radius, radius, &p),
                )
            }
        };
        ExcitationPoint {
            lift: p.lift,
            lift_rate: w * p.d1,
            lift_accel: w * w * p.d2,
            cos_pressure: cos_p,
            sin_pressure: sin_p,
            inv_pitch_radius: inv_pitch,
            cam_radius: radius,
            sin_theta: theta.sin(),
            cos_theta: theta.cos(),
            sin_n_theta: (n * theta).sin(),
            cos_n_theta: (n * theta).cos(),
            after_peak: 0.0,
            gas_pressure: self
                .gas
                .as_ref()
                .map_or(0.0, |gas| gas.pressure_difference(theta)),
        }
    }
}

/// Substeps of a step in which a contact closes or opens (its force switches on or off).
///
/// A contact force has a kink (linear law) or a jump (damping without a fade-in depth) where
/// it switches, and RK4 across such a point loses its order: the local error of that one
/// step is O(h³) (kink) or O(h²) (jump) instead of O(h⁵), and it dominated the error of
/// peak forces, accelerations and loss durations at the default step (issue 12, item 4).
/// Both integrators detect the switch from the contact pattern of the four RK4 stages and
/// integrate that step again as this many substeps, which cuts the switch's local error by
/// 4³ = 64 (kink) or 4² = 16 (jump); the table holds the cam at the substeps' stage times,
/// so the substeps use the exact cam, not an interpolation.
pub const SUBSTEPS: usize = 4;

/// Margin over a variant's own clearance (referred to the cam) above which the rigid
/// train would hold every contact between cam and valve closed, m: a separation there is a
/// contact loss. 10 µm covers the train's compression under the closing preload (a few
/// µm at the seeds' stiffnesses) so that normal lash take-up is never counted as loss.
pub const ENGAGEMENT_MARGIN: f64 = 10e-6;

/// Geometry the table needs besides the cam law.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CamGeometry {
    /// Base-circle radius, m.
    pub base_radius: f64,
    /// Follower at the cam.
    pub follower: FollowerGeometry,
    /// Lift above which the follower of the nominal train, with the largest clearance
    /// any variant can have, is on the event, m (reported; the integrators judge each
    /// variant by its own lift and clearance).
    pub event_threshold: f64,
    /// Height of the taller ramp, m ([`Excitation::ramp_height`]).
    pub ramp_height: f64,
}

impl Excitation {
    /// Tabulates the nominal cam for `plan`.
    pub fn new(
        plan: &SpeedPlan,
        profile: &CamProfile,
        geometry: &CamGeometry,
        profile_order: u32,
    ) -> Excitation {
        let law = PointLaw {
            profile: profile.clone(),
            geometry: *geometry,
            gas: None,
            order: profile_order as f64,
        };
        Excitation::tabulate(plan, law, geometry.ramp_height)
    }

    /// Every point of `plan`'s grid from `law`.
    fn tabulate(plan: &SpeedPlan, law: PointLaw, ramp_height: f64) -> Excitation {
        let n_half = 2 * SUBSTEPS * plan.steps_per_revolution;
        // The cam law is evaluated once per point (it is most of the table's cost), in
        // parallel: every point is computed from its own angle alone, so the table's
        // bits do not depend on the threads.
        let mut points: Vec<ExcitationPoint> = (0..=n_half)
            .into_par_iter()
            .map(|k| law.point(plan, k))
            .collect();
        let peak = first_peak(points.iter().map(|p| p.lift));
        for p in &mut points[peak..] {
            p.after_peak = 1.0;
        }
        let lift_range = lift_range_of(&points);
        Excitation {
            plan: plan.clone(),
            points: Arc::new(points),
            stride_shift: 0,
            profile_order: law.order,
            law: Some(Arc::new(law)),
            peak,
            lift_range,
            ramp_height,
        }
    }

    /// A table of `plan` given point by point (`2·SUBSTEPS·steps_per_revolution + 1` of
    /// them, [`Excitation::points`]), not from a cam law: a test's synthetic drive. Its
    /// peak marking is the points' own; it cannot be refined.
    ///
    /// # Panics
    /// If the number of points does not fit the grid (a caller's bug).
    pub fn from_points(
        plan: SpeedPlan,
        points: Vec<ExcitationPoint>,
        profile_order: f64,
        ramp_height: f64,
    ) -> Excitation {
        assert_eq!(
            points.len(),
            2 * SUBSTEPS * plan.steps_per_revolution + 1,
            "from_points: one point a half substep"
        );
        let lift_range = lift_range_of(&points);
        Excitation {
            peak: points
                .iter()
                .position(|p| p.after_peak > 0.5)
                .unwrap_or(points.len()),
            plan,
            points: Arc::new(points),
            stride_shift: 0,
            law: None,
            lift_range,
            profile_order,
            ramp_height,
        }
    }

    /// Views of this built table on its grid refined by each of `factors` (1, 2 or 4:
    /// [`SUBSTEPS`] must be a multiple), for the discretisation check's runs at h/2 and
    /// h/4. A view is, point for point, the table [`Excitation::new`] would build for
    /// [`SpeedPlan::refined`] (its peak marking and lift range included), without
    /// building it: the refined steps' starts, middles and ends are this table's own
    /// points, bit for bit, because each point is computed from its angle `θ₀ + k·Δθ`
    /// alone and with a power-of-two factor `f` the fine grid's `(f·k)·(Δθ/f)` is the same
    /// float as `k·Δθ` (scaling by a power of two is exact). The points inside a step are
    /// computed when a step is taken as substeps ([`Excitation::step_detail`]). What the
    /// views need of every point of their grid — the first peak and the lift range — is
    /// found in one pass over the finest grid's lifts alone.
    ///
    /// # Panics
    /// If this table is itself a view or was given point by point, or a factor is not 1,
    /// 2 or 4 (a caller's bug).
    pub fn refined(&self, factors: &[usize]) -> Vec<Excitation> {
        let law = self
            .law
            .as_ref()
            .expect("refined: a table given point by point has no cam law to refine");
        assert!(
            self.stride_shift == 0
                && factors
                    .iter()
                    .all(|f| SUBSTEPS.is_multiple_of(*f) && f.is_power_of_two()),
            "refined: a built table refines by 1, 2 or {SUBSTEPS}, not {factors:?}"
        );
        let finest = factors.iter().copied().max().unwrap_or(1);
        let plan = self.plan.refined(finest);
        // Per factor: (first peak's index on its grid and its lift, lowest, highest).
        type Extremes = Vec<((usize, f64), f64, f64)>;
        let none = || {
            vec![
                (
                    (0usize, f64::NEG_INFINITY),
                    f64::INFINITY,
                    f64::NEG_INFINITY
                );
                factors.len()
            ]
        };
        let merge = |mut a: Extremes, b: Extremes| {
            for (x, y) in a.iter_mut().zip(b) {
                // The earlier of equal peaks, as [`first_peak`] keeps.
                if y.0 .1 > x.0 .1 || (y.0 .1 == x.0 .1 && y.0 .0 < x.0 .0) {
                    x.0 = y.0;
                }
                x.1 = x.1.min(y.1);
                x.2 = x.2.max(y.2);
            }
            a
        };
        let n_half = 2 * SUBSTEPS * plan.steps_per_revolution;
        let extremes = (0..=n_half)
            .into_par_iter()
            .fold(none, |mut acc, k| {
                let lift = law.profile.evaluate(PointLaw::theta(&plan, k)).lift;
                for (x, f) in acc.iter_mut().zip(factors) {
                    let per = finest / f;
                    if k.is_multiple_of(per) {
                        let j = k / per;
                        if lift > x.0 .1 {
                            x.0 = (j, lift);
                        }
                        x.1 = x.1.min(lift);
                        x.2 = x.2.max(lift);
                    }
                }
                acc
            })
            .reduce(none, merge);
        factors
            .iter()
            .zip(extremes)
            .map(|(&f, ((peak, _), lo, hi))| {
                let shift = f.trailing_zeros();
                let mut points = Arc::clone(&self.points);
                // The stored points carry this table's peak marking; where the finer
                // grid's peak falls between two of them, those in between change.
                let marked = |j: usize| if (j << shift) >= peak { 1.0 } else { 0.0 };
                if points
                    .iter()
                    .enumerate()
                    .any(|(j, p)| p.after_peak != marked(j))
                {
                    for (j, p) in Arc::make_mut(&mut points).iter_mut().enumerate() {
                        p.after_peak = marked(j);
                    }
                }
                Excitation {
                    plan: self.plan.refined(f),
                    points,
                    stride_shift: shift,
                    law: Some(Arc::clone(law)),
                    peak,
                    lift_range: (lo, hi),
                    profile_order: self.profile_order,
                    ramp_height: self.ramp_height,
                }
            })
            .collect()
    }

    /// Whether this table stores every point of its grid ([`Excitation::new`]), not a
    /// view ([`Excitation::refined`]).
    pub fn is_built(&self) -> bool {
        self.stride_shift == 0
    }

    /// Smallest and largest nominal lift over every point of the grid, m.
    pub fn lift_range(&self) -> (f64, f64) {
        self.lift_range
    }

    /// The table points at the three RK4 stage times of step `step` (start, middle, end).
    #[inline(always)]
    pub fn step_points(&self, step: usize) -> [&ExcitationPoint; 3] {
        let k = 2 * SUBSTEPS * (step % self.plan.steps_per_revolution);
        let s = self.stride_shift;
        [
            &self.points[k >> s],
            &self.points[(k + SUBSTEPS) >> s],
            &self.points[(k + 2 * SUBSTEPS) >> s],
        ]
    }

    /// Point `k` of the grid: stored, or computed as the built table would hold it.
    pub fn point(&self, k: usize) -> ExcitationPoint {
        if k & ((1 << self.stride_shift) - 1) == 0 {
            self.points[k >> self.stride_shift]
        } else {
            let law = self.law.as_ref().expect("a view has its table's cam law");
            ExcitationPoint {
                after_peak: if k >= self.peak { 1.0 } else { 0.0 },
                ..law.point(&self.plan, k)
            }
        }
    }

    /// The `2·SUBSTEPS + 1` points of step `step`, start to end: its substep `i` is at
    /// the three from `2i`. A built table lends its own; a view fills `scratch` (once
    /// per step: a block's lanes taking the same step as substeps share it).
    #[inline]
    pub fn step_detail<'a>(
        &'a self,
        step: usize,
        scratch: &'a mut StepDetail,
    ) -> &'a [ExcitationPoint; 2 * SUBSTEPS + 1] {
        let n = step % self.plan.steps_per_revolution;
        let k = 2 * SUBSTEPS * n;
        if self.stride_shift == 0 {
            return self.points[k..=k + 2 * SUBSTEPS]
                .try_into()
                .expect("a step spans 2·SUBSTEPS + 1 points");
        }
        if scratch.step != n {
            for (j, p) in scratch.points.iter_mut().enumerate() {
                *p = self.point(k + j);
            }
            scratch.step = n;
        }
        &scratch.points
    }

    /// The table points at the steps' starts (one a step, `steps_per_revolution + 1`).
    pub fn step_starts(&self) -> impl Iterator<Item = &ExcitationPoint> {
        self.points
            .iter()
            .step_by((2 * SUBSTEPS) >> self.stride_shift)
    }

    /// Fills the gas-pressure column from `gas` (the cylinder pressure at each point's
    /// crank angle, less the port pressure).
    ///
    /// # Panics
    /// On a view ([`Excitation::refined`]): the gas goes into the built table.
    pub fn with_gas(mut self, gas: &crate::model::gas::GasLoad) -> Excitation {
        assert_eq!(self.stride_shift, 0, "with_gas: on a built table");
        let mut law = PointLaw::clone(self.law.as_ref().expect("with_gas: a table from a cam law"));
        law.gas = Some(gas.clone());
        for (k, p) in Arc::make_mut(&mut self.points).iter_mut().enumerate() {
            p.gas_pressure = gas.pressure_difference(PointLaw::theta(&self.plan, k));
        }
        self.law = Some(Arc::new(law));
        self
    }
}

/// The smallest and largest lift of `points`, m.
fn lift_range_of(points: &[ExcitationPoint]) -> (f64, f64) {
    points
        .iter()
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), p| {
            (lo.min(p.lift), hi.max(p.lift))
        })
}

/// The index of the first table point of the largest nominal lift: the event's peak
/// (where [`ExcitationPoint::after_peak`] starts).
fn first_peak(lifts: impl Iterator<Item = f64>) -> usize {
    lifts
        .enumerate()
        .fold((0usize, f64::NEG_INFINITY), |best, (k, h)| {
            if h > best.1 {
                (k, h)
            } else {
                best
            }
        })
        .0
}

/// One variant's cam errors as sinusoid coefficients (m):
/// eccentricity `e·sin(θ + φ_e) = ecc_sin·sin θ + ecc_cos·cos θ` (seed 000, eq 9,
/// linearised in e), profile error `(t_p/3)·sin(nθ + φ_p) = prof_sin·sin nθ + prof_cos·cos nθ`
/// (seed 000, eq 11).
#[repr(C)]
#[derive(
    Debug, Clone, Copy, PartialEq, Default, serde::Serialize, bytemuck::Pod, bytemuck::Zeroable,
)]
pub struct CamErrors {
    /// e·cos φ_e, m.
    pub ecc_sin: f64,
    /// e·sin φ_e, m.
    pub ecc_cos: f64,
    /// (t_p/3)·cos φ_p, m.
    pub prof_sin: f64,
    /// (t_p/3)·sin φ_p, m.
    pub prof_cos: f64,
}

impl CamErrors {
    /// From magnitudes and phases.
    pub fn new(
        eccentricity: f64,
        ecc_phase: f64,
        profile_tolerance: f64,
        prof_phase: f64,
    ) -> CamErrors {
        let a = profile_tolerance / 3.0;
        CamErrors {
            ecc_sin: eccentricity * ecc_phase.cos(),
            ecc_cos: eccentricity * ecc_phase.sin(),
            prof_sin: a * prof_phase.cos(),
            prof_cos: a * prof_phase.sin(),
        }
    }
}

/// A variant's cam state at one table point.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct LaneCam {
    /// Lift, m.
    pub lift: f64,
    /// dh/dt, m/s.
    pub lift_rate: f64,
    /// d²h/dt², m/s².
    pub lift_accel: f64,
    /// cos of the pressure angle.
    pub cos_pressure: f64,
    /// sin of the pressure angle.
    pub sin_pressure: f64,
    /// Cam surface radius of curvature, m.
    pub cam_radius: f64,
}

impl LaneCam {
    /// Nominal table point plus the variant's errors. The errors move the lift by the
    /// sinusoids, turn the pressure angle by `(Δh' − x_offset)/R` (seed 000, eq 10:
    /// the horizontal component of the eccentricity acts as a follower offset), and change
    /// the radius of curvature by `Δh + Δh''` — for the profile error `(1 − n²)·e_p`, far
    /// more than the lift (DESIGN §1).
    #[inline(always)]
    pub fn at(p: &ExcitationPoint, e: &CamErrors, omega: f64, n: f64) -> LaneCam {
        let ecc = e.ecc_sin * p.sin_theta + e.ecc_cos * p.cos_theta;
        let ecc_d = e.ecc_sin * p.cos_theta - e.ecc_cos * p.sin_theta; // d/dθ, also the horizontal offset
        let prof = e.prof_sin * p.sin_n_theta + e.prof_cos * p.cos_n_theta;
        let prof_d = n * (e.prof_sin * p.cos_n_theta - e.prof_cos * p.sin_n_theta);
        let d_alpha = (prof_d - ecc_d) * p.inv_pitch_radius;
        LaneCam {
            lift: p.lift + ecc + prof,
            lift_rate: p.lift_rate + omega * (ecc_d + prof_d),
            lift_accel: p.lift_accel - omega * omega * (ecc + n * n * prof),
            cos_pressure: p.cos_pressure - p.sin_pressure * d_alpha,
            sin_pressure: p.sin_pressure + p.cos_pressure * d_alpha,
            cam_radius: p.cam_radius + (1.0 - n * n) * prof,
        }
    }
}

#[cfg(test)]
pub(crate) mod tests {
    use super::*;
    use crate::model::cam::{EventCam, LiftLaw};

    /// Asserts that `view` is, point for point and bit for bit, the table `built`: every
    /// grid point, every step's start, middle and end and its substeps' points, the
    /// steps' starts, the lift range and the peak marking.
    pub(crate) fn assert_same_table(view: &Excitation, built: &Excitation, name: &str) {
        let bits = |p: &ExcitationPoint| bytemuck::bytes_of(p).to_vec();
        assert_eq!(view.plan, built.plan, "{name}: plan");
        for (j, p) in built.points.iter().enumerate() {
            assert!(bits(&view.point(j)) == bits(p), "{name}: point {j}");
        }
        let mut scratch = StepDetail::default();
        let mut own = StepDetail::default();
        for step in 0..=built.plan.steps_per_revolution {
            let (a, b) = (view.step_points(step), built.step_points(step));
            assert!(
                (0..3).all(|i| bits(a[i]) == bits(b[i])),
                "{name}: step {step}"
            );
            let (a, b) = (
                view.step_detail(step, &mut scratch),
                built.step_detail(step, &mut own),
            );
            assert!(
                a.iter().zip(b).all(|(x, y)| bits(x) == bits(y)),
                "{name}: substeps of step {step}"
            );
        }
        assert!(
            view.step_starts()
                .map(bits)
                .eq(built.step_starts().map(bits)),
            "{name}: step starts"
        );
        let ((lo, hi), (blo, bhi)) = (view.lift_range(), built.lift_range());
        assert_eq!(
            (lo.to_bits(), hi.to_bits()),
            (blo.to_bits(), bhi.to_bits()),
            "{name}: lift range"
        );
        assert_eq!(view.peak, built.peak, "{name}: peak");
        assert_eq!(
            view.ramp_height.to_bits(),
            built.ramp_height.to_bits(),
            "{name}: ramp"
        );
        assert_eq!(
            view.profile_order.to_bits(),
            built.profile_order.to_bits(),
            "{name}: order"
        );
    }

    /// A cam without a dwell at the top peaks at one angle, which a grid rarely holds: a
    /// finer grid then finds its first peak at another point than the coarse one, and a
    /// view re-marks the stored points in between. Over twenty grids the views are still
    /// the built tables, and the re-marking happens (so the test reaches that path).
    #[test]
    fn a_view_marks_the_peak_its_own_grid_finds() {
        let cam = CamProfile::Event(
            EventCam::new(LiftLaw::Cycloidal, 1.0, 1.1, 0.0, 1.3, 0.009).expect("cam"),
        );
        let geometry = CamGeometry {
            base_radius: 0.018,
            follower: FollowerGeometry::Roller { radius: 0.011 },
            event_threshold: 0.0,
            ramp_height: 0.0,
        };
        let mut remarked = 0;
        for n in 90..110 {
            let omega = 3000.0 * std::f64::consts::TAU / 60.0;
            let plan = SpeedPlan {
                camshaft_rpm: 3000.0,
                omega,
                steps_per_revolution: n,
                step: std::f64::consts::TAU / omega / n as f64,
                revolutions: 1,
                settling_revolutions: 0,
                theta_start: 0.3,
            };
            let table = Excitation::new(&plan, &cam, &geometry, 3);
            for (view, k) in table.refined(&[1, 2, 4]).iter().zip([1, 2, 4]) {
                let built = Excitation::new(&plan.refined(k), &cam, &geometry, 3);
                assert_same_table(view, &built, &format!("{n} steps, h/{k}"));
                remarked += usize::from(!Arc::ptr_eq(&view.points, &table.points));
            }
        }
        assert!(remarked > 0, "no view re-marked its peak");
    }
}
