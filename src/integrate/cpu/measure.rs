//! What a CPU block measures while it steps: the running metric accumulators of every
//! lane and their finish into metric vectors.
//!
//! Contract: [`Measurer::sample`] is called once per step, after the step start's
//! right-hand side and before the step is taken, with the stepper's state at the step
//! start; it reads that state and never changes it, so measuring cannot change a
//! trajectory. [`Measurer::finish`] turns the accumulators into each lane's record for
//! the metric registry ([`MetricLayout::finish`]). Every reduction is per lane, in the
//! order the steps come, so a lane's metrics depend on its own trajectory alone.

use super::{add_mul, CamLanes, Lane, Recording, Stepper, BOUNCE_LIFT, SEATING_WINDOW_DEG};
use crate::integrate::plan::{Excitation, ExcitationPoint};
use crate::integrate::rotation::{FrictionLanes, RotationAccumulators, RotationSample};
use crate::metrics::{
    crossing_fraction, open_share, peak_between, ContactRecord, HydraulicRecord, MetricLayout,
    OrderRecord, Reduced, RotationRecord, SeatRecord, Status, ValveRecord,
};
use crate::model::network::Network;

/// Running accumulators of one monitored contact.
#[derive(Clone)]
struct ContactAccumulators<const N: usize> {
    /// 1 once the contact has opened on the event.
    opened: Lane<N>,
    /// Open duration in this revolution and the largest over revolutions, deg.
    duration_rev: Lane<N>,
    duration_max: Lane<N>,
    /// Openings in this revolution and the most in one revolution.
    openings_rev: Lane<N>,
    openings_max: Lane<N>,
    /// 1 while the contact is open on the event.
    in_loss: Lane<N>,
    /// Deflection at the previous measured sample (locates an opening or closing).
    d_prev: Lane<N>,
    gap_max: Lane<N>,
    f_max: Lane<N>,
    /// Force at the two previous measured samples (the peak between them).
    f_prev: Lane<N>,
    f_prev2: Lane<N>,
    f_min: Lane<N>,
}

impl<const N: usize> ContactAccumulators<N> {
    fn new() -> Self {
        ContactAccumulators {
            opened: [0.0; N],
            duration_rev: [0.0; N],
            duration_max: [0.0; N],
            openings_rev: [0.0; N],
            openings_max: [0.0; N],
            in_loss: [0.0; N],
            d_prev: [0.0; N],
            gap_max: [0.0; N],
            f_max: [0.0; N],
            f_prev: [0.0; N],
            f_prev2: [0.0; N],
            f_min: [f64::INFINITY; N],
        }
    }
}

/// Force and chamber-pressure extremes of one hydraulic lash adjuster.
#[derive(Clone)]
struct HydraulicAccumulators<const N: usize> {
    f_max: Lane<N>,
    f_min: Lane<N>,
    p_max: Lane<N>,
    p_min: Lane<N>,
}

/// Running metric accumulators of one block.
struct Accumulators<const N: usize> {
    contacts: Vec<ContactAccumulators<N>>,
    hydraulics: Vec<HydraulicAccumulators<N>>,
    // cam
    stress_max: Lane<N>,
    // seat
    /// Measured revolutions in which the valve returned to its seat after the lift peak.
    revs_seated: Lane<N>,
    /// 1 once this revolution's first seating impact has been found.
    seat_seated: Lane<N>,
    /// Seat deflection, valve velocity and acceleration at the previous measured sample:
    /// the pre-impact side of a seating impact.
    seat_d_prev: Lane<N>,
    valve_v_prev: Lane<N>,
    valve_a_prev: Lane<N>,
    seat_closed_prev: Lane<N>,
    seating_velocity: Lane<N>,
    bounce_rev: Lane<N>,
    bounce_max: Lane<N>,
    bounce_height: Lane<N>,
    seat_f_max: Lane<N>,
    /// Seat force at the two previous measured samples.
    seat_f_prev: Lane<N>,
    seat_f_prev2: Lane<N>,
    seat_impact_max: Lane<N>,
    since_seated_deg: Lane<N>,
    // spring
    spring_f_max: Lane<N>,
    // valve
    a_peak: Lane<N>,
    /// Valve acceleration at the two previous measured samples (the peak between them).
    a_prev: Lane<N>,
    a_prev2: Lane<N>,
    a_sq: Lane<N>,
    dev_max: Lane<N>,
    v_max: Lane<N>,
    lift_max: Lane<N>,
    /// Running Fourier sums of the valve acceleration, one (cos, sin) pair per order.
    dft: Vec<(Lane<N>, Lane<N>)>,
    samples: usize,
}

impl<const N: usize> Accumulators<N> {
    fn new(contacts: usize, hydraulics: usize, orders: usize) -> Self {
        Accumulators {
            contacts: vec![ContactAccumulators::new(); contacts],
            hydraulics: vec![
                HydraulicAccumulators {
                    f_max: [f64::NEG_INFINITY; N],
                    f_min: [f64::INFINITY; N],
                    p_max: [f64::NEG_INFINITY; N],
                    p_min: [f64::INFINITY; N],
                };
                hydraulics
            ],
            stress_max: [0.0; N],
            revs_seated: [0.0; N],
            seat_seated: [0.0; N],
            // Closed: the measured part starts on the base circle, with the valve seated.
            seat_d_prev: [1.0; N],
            valve_v_prev: [0.0; N],
            valve_a_prev: [0.0; N],
            seat_closed_prev: [1.0; N],
            seating_velocity: [0.0; N],
            bounce_rev: [0.0; N],
            bounce_max: [0.0; N],
            bounce_height: [0.0; N],
            seat_f_max: [0.0; N],
            seat_f_prev: [0.0; N],
            seat_f_prev2: [0.0; N],
            seat_impact_max: [0.0; N],
            since_seated_deg: [0.0; N],
            spring_f_max: [0.0; N],
            a_peak: [0.0; N],
            a_prev: [0.0; N],
            a_prev2: [0.0; N],
            a_sq: [0.0; N],
            dev_max: [0.0; N],
            v_max: [0.0; N],
            lift_max: [f64::NEG_INFINITY; N],
            dft: vec![([0.0; N], [0.0; N]); orders],
            samples: 0,
        }
    }

    /// Closes a measured revolution: per-revolution counts become worst-case figures.
    fn end_revolution(&mut self) {
        for c in &mut self.contacts {
            for l in 0..N {
                c.duration_max[l] = c.duration_max[l].max(c.duration_rev[l]);
                c.openings_max[l] = c.openings_max[l].max(c.openings_rev[l]);
            }
            c.duration_rev = [0.0; N];
            c.openings_rev = [0.0; N];
        }
        for l in 0..N {
            self.bounce_max[l] = self.bounce_max[l].max(self.bounce_rev[l]);
            self.revs_seated[l] += self.seat_seated[l];
        }
        self.bounce_rev = [0.0; N];
        self.seat_seated = [0.0; N];
    }
}

/// What the metrics read from the network.
struct MetricPlan<'a, const N: usize> {
    layout: &'a MetricLayout,
    valve: usize,
    valve_lash: Lane<N>,
    /// Cam lift above which the lane's follower is on the event: its own clearance
    /// referred to the cam plus the engagement margin, or the ramp height if higher.
    event_threshold: Lane<N>,
    /// The lane's largest kinematic valve lift, m (half of it: the valve opened).
    kinematic_lift_max: Lane<N>,
    /// Measured revolutions.
    measured_revolutions: f64,
    /// Step, s.
    step: f64,
    hertz: Option<(usize, Lane<N>, Lane<N>)>, // element, E*/(π W), 1/r_roller (0 for a flat follower)
}

/// The step start's state as the metrics read it.
struct Sample<'s, const N: usize> {
    point: &'s ExcitationPoint,
    cam: &'s CamLanes<N>,
    kappa: &'s [Lane<N>],
    u: &'s [Lane<N>],
    v: &'s [Lane<N>],
    a: &'s [Lane<N>],
    force: &'s [Lane<N>],
    defl: &'s [Lane<N>],
    pres: &'s [Lane<N>],
}

#[inline(always)]
fn accumulate<const N: usize>(
    m: &MetricPlan<N>,
    acc: &mut Accumulators<N>,
    s: &Sample<N>,
    step_angle_deg: f64,
    lift_prev: &Lane<N>,
) {
    let (cam, force, defl) = (s.cam, s.force, s.defl);
    let after_peak = s.point.after_peak > 0.5;
    let mut on_event = [false; N];
    for l in 0..N {
        on_event[l] = cam.lift[l] > m.event_threshold[l];
    }
    for (slots, h) in m.layout.hydraulics.iter().zip(acc.hydraulics.iter_mut()) {
        let (f, p) = (&force[slots.element], &s.pres[slots.element]);
        for l in 0..N {
            h.f_max[l] = h.f_max[l].max(f[l]);
            h.f_min[l] = h.f_min[l].min(f[l]);
            h.p_max[l] = h.p_max[l].max(p[l]);
            h.p_min[l] = h.p_min[l].min(p[l]);
        }
    }
    // Where the lane's own lift crossed its event threshold inside the step since the
    // previous sample, as the fraction of the step: a loss in progress there starts or
    // ends at the crossing, not at a sample.
    let mut was_on_event = [false; N];
    let mut window = [0.0; N];
    for l in 0..N {
        was_on_event[l] = lift_prev[l] > m.event_threshold[l];
        window[l] = crossing_fraction(
            lift_prev[l] - m.event_threshold[l],
            cam.lift[l] - m.event_threshold[l],
        );
    }
    let interpolate = acc.samples >= 2;
    for (slots, c) in m.layout.contacts.iter().zip(acc.contacts.iter_mut()) {
        let (f, d) = (&force[slots.element], &defl[slots.element]);
        // The peak in a loop of its own, without branches (it vectorises), and the loss
        // bookkeeping, which branches per lane, in a second one.
        let (f_before, f_last) = (c.f_prev2, c.f_prev);
        for l in 0..N {
            c.f_max[l] = c.f_max[l].max(f[l]);
            if interpolate {
                c.f_max[l] = c.f_max[l].max(peak_between(f_before[l], f_last[l], f[l]));
            }
            c.f_prev2[l] = f_last[l];
            c.f_prev[l] = f[l];
        }
        for l in 0..N {
            let (f_before, f0) = (f_before[l], f_last[l]);
            if on_event[l] {
                let open = f[l] <= 0.0;
                let was_open = c.in_loss[l] == 1.0;
                c.f_min[l] = c.f_min[l].min(f[l]);
                let share = if was_on_event[l] {
                    open_share(was_open, open, c.d_prev[l], d[l], f_before, f0)
                } else if open {
                    1.0 - window[l]
                } else {
                    0.0
                };
                c.duration_rev[l] += share * step_angle_deg;
                if open {
                    c.opened[l] = 1.0;
                    if !was_open {
                        c.openings_rev[l] += 1.0;
                    }
                    c.gap_max[l] = c.gap_max[l].max(-d[l]);
                }
                c.in_loss[l] = if open { 1.0 } else { 0.0 };
            } else {
                if c.in_loss[l] == 1.0 {
                    // Open when the lift left the event: open up to the crossing.
                    c.duration_rev[l] += window[l] * step_angle_deg;
                }
                c.in_loss[l] = 0.0;
            }
            c.d_prev[l] = d[l];
        }
    }
    if let Some((e, k, inv_roller)) = &m.hertz {
        let f = &force[*e];
        for l in 0..N {
            // seed 003 eq 16: σ = sqrt(E*·F / (π W R)), 1/R = 1/ρ_cam + 1/r_roller.
            let curvature = (1.0 / cam.radius[l] + inv_roller[l]).max(0.0);
            let s = (k[l] * f[l] * curvature).max(0.0).sqrt();
            acc.stress_max[l] = acc.stress_max[l].max(s);
        }
    }
    let valve = m.valve;
    let kappa_v = &s.kappa[valve];
    let (uv, vv, av_dev) = (&s.u[valve], &s.v[valve], &s.a[valve]);
    if let Some(e) = m.layout.seat {
        let (f, d) = (&force[e], &defl[e]);
        for l in 0..N {
            let vel = vv[l] + kappa_v[l] * cam.rate[l];
            let av = av_dev[l] + kappa_v[l] * cam.accel[l];
            // The seat force peaks between samples in the impact's ringing: interpolated.
            let f_peak = if interpolate {
                f[l].max(peak_between(acc.seat_f_prev2[l], acc.seat_f_prev[l], f[l]))
            } else {
                f[l]
            };
            acc.seat_f_prev2[l] = acc.seat_f_prev[l];
            acc.seat_f_prev[l] = f[l];
            acc.seat_f_max[l] = acc.seat_f_max[l].max(f_peak);
            let closed = d[l] > 0.0;
            let lift_above_seat = -d[l];
            if acc.seat_seated[l] == 0.0 {
                if after_peak && closed && acc.seat_d_prev[l] <= 0.0 {
                    // The first seat contact after the lift peak: the impact lies inside
                    // the step just ended, where the seat deflection crosses zero. The
                    // speed there is extrapolated from the pre-impact sample (no seat
                    // force acts before the crossing), not read inside the contact.
                    let s = crossing_fraction(acc.seat_d_prev[l], d[l]);
                    let vel_impact = acc.valve_v_prev[l] + acc.valve_a_prev[l] * (s * m.step);
                    acc.seating_velocity[l] = acc.seating_velocity[l].max(vel_impact.abs());
                    acc.seat_seated[l] = 1.0;
                    acc.seat_closed_prev[l] = 1.0;
                    acc.since_seated_deg[l] = (1.0 - s) * step_angle_deg;
                }
            } else {
                // A bounce is a re-opening by more than BOUNCE_LIFT after the impact; the
                // count re-arms once the valve is back on its seat.
                if lift_above_seat > BOUNCE_LIFT && acc.seat_closed_prev[l] == 1.0 {
                    acc.bounce_rev[l] += 1.0;
                    acc.seat_closed_prev[l] = 0.0;
                }
                if closed {
                    acc.seat_closed_prev[l] = 1.0;
                }
                acc.bounce_height[l] = acc.bounce_height[l].max(lift_above_seat);
            }
            if acc.seat_seated[l] == 1.0 && acc.since_seated_deg[l] <= SEATING_WINDOW_DEG {
                // The seating force: the seat force in the window after the impact.
                acc.seat_impact_max[l] = acc.seat_impact_max[l].max(f_peak);
                acc.since_seated_deg[l] += step_angle_deg;
            }
            acc.seat_d_prev[l] = d[l];
            acc.valve_v_prev[l] = vel;
            acc.valve_a_prev[l] = av;
        }
    }
    if let Some(e) = m.layout.spring {
        for l in 0..N {
            acc.spring_f_max[l] = acc.spring_f_max[l].max(force[e][l]);
        }
    }
    let mut accel = [0.0; N];
    for l in 0..N {
        let av = av_dev[l] + kappa_v[l] * cam.accel[l];
        accel[l] = av;
        acc.a_peak[l] = acc.a_peak[l].max(av.abs());
        if interpolate {
            acc.a_peak[l] = acc.a_peak[l].max(peak_between(acc.a_prev2[l], acc.a_prev[l], av));
        }
        acc.a_prev2[l] = acc.a_prev[l];
        acc.a_prev[l] = av;
        acc.a_sq[l] += av * av;
        let q = uv[l] + kappa_v[l] * cam.lift[l];
        let kin = (kappa_v[l] * cam.lift[l] - m.valve_lash[l]).max(0.0);
        acc.dev_max[l] = acc.dev_max[l].max((q - kin).abs());
        acc.lift_max[l] = acc.lift_max[l].max(q);
        let vel = vv[l] + kappa_v[l] * cam.rate[l];
        acc.v_max[l] = acc.v_max[l].max(vel.abs());
    }
    // Orders k = 1..K of the cam angle θ, cos kθ and sin kθ by recurrence from cos θ,
    // sin θ (shared by all lanes), in the loop that sums them: the recurrence keeps the
    // loop over orders serial, so each sum is one whole-lane operation (vectorised across
    // the orders instead, the AVX-512 copy gathered the lanes).
    let (c, sn) = (s.point.cos_theta, s.point.sin_theta);
    let (mut ck, mut sk) = (1.0f64, 0.0f64);
    for (dc, ds) in acc.dft.iter_mut() {
        let next_c = ck * c - sk * sn;
        let next_s = sk * c + ck * sn;
        ck = next_c;
        sk = next_s;
        *dc = add_mul(dc, &accel, &[ck; N]);
        *ds = add_mul(ds, &accel, &[sk; N]);
    }
    acc.samples += 1;
}

/// The measuring half of a block's integration.
pub(super) struct Measurer<'a, const N: usize> {
    plan: MetricPlan<'a, N>,
    acc: Accumulators<N>,
    /// Every lane's own cam lift at the previous step start (event-window crossings).
    lift_prev: Lane<N>,
    /// Seed 001: rotation and camshaft-drive metrics ([rotation] or [camshaft_drive]).
    rotation: RotationAccumulators<N>,
    rotation_lanes: Vec<&'a FrictionLanes<N>>,
    settle: usize,
    steps_per_revolution: usize,
    step_angle_deg: f64,
    omega: f64,
}

impl<'a, const N: usize> Measurer<'a, N> {
    /// Empty accumulators for the block of `nets` integrated over `exc` by `stepper`.
    pub(super) fn new(
        lane_nets: &[&Network; N],
        exc: &Excitation,
        layout: &'a MetricLayout,
        stepper: &Stepper<'a, N>,
    ) -> Measurer<'a, N> {
        let lanes = |f: &dyn Fn(usize) -> f64| -> Lane<N> { std::array::from_fn(f) };
        let hertz = layout.hertz.map(|e| {
            let g = |l: usize| {
                lane_nets[l].elements[e]
                    .hertz
                    .unwrap_or(crate::model::network::HertzGeometry {
                        width: 1.0,
                        contact_modulus: 0.0,
                        roller_radius: 0.0,
                    })
            };
            (
                e,
                lanes(&|l| g(l).contact_modulus / (std::f64::consts::PI * g(l).width)),
                lanes(&|l| {
                    if g(l).roller_radius > 0.0 {
                        1.0 / g(l).roller_radius
                    } else {
                        0.0
                    }
                }),
            )
        });
        let plan = &exc.plan;
        let extremes = exc.lift_range();
        let block = stepper.block;
        Measurer {
            plan: MetricPlan {
                layout,
                valve: lane_nets[0].valve,
                valve_lash: lanes(&|l| lane_nets[l].valve_lash),
                event_threshold: lanes(&|l| crate::integrate::event_threshold(lane_nets[l], exc)),
                kinematic_lift_max: lanes(&|l| {
                    crate::integrate::kinematic_lift_max_of(lane_nets[l], extremes)
                }),
                measured_revolutions: f64::from(plan.revolutions - plan.settling_revolutions),
                step: plan.step,
                hertz,
            },
            acc: Accumulators::new(
                layout.contacts.len(),
                layout.hydraulics.len(),
                layout.orders,
            ),
            lift_prev: [0.0; N],
            rotation: RotationAccumulators::for_lanes(lane_nets),
            rotation_lanes: layout
                .rotation
                .iter()
                .flat_map(|r| r.friction.iter())
                .filter_map(|&e| match &block.elements[e].law {
                    super::BlockLaw::Friction(fr) => Some(fr),
                    _ => None,
                })
                .collect(),
            settle: plan.settling_steps(),
            steps_per_revolution: plan.steps_per_revolution,
            step_angle_deg: plan.step_angle().to_degrees(),
            omega: plan.omega,
        }
    }

    /// Reads the step start of step `step` (measured once the settling revolutions are
    /// over) and records it into the recordings, `rec[l]` following lane `l`.
    #[inline(always)]
    pub(super) fn sample(&mut self, step: usize, s: &Stepper<N>, rec: &mut [Recording]) {
        let c0 = &s.cam[0];
        if step == 0 {
            self.lift_prev = c0.lift;
        }
        if step >= self.settle {
            self.measure(step, s, rec);
        }
        self.lift_prev = c0.lift;
    }

    #[inline(always)]
    fn measure(&mut self, step: usize, s: &Stepper<N>, rec: &mut [Recording]) {
        let block = s.block;
        let c0 = &s.cam[0];
        let p0 = s.exc.step_points(step)[0];
        if step > self.settle && step.is_multiple_of(self.steps_per_revolution) {
            self.acc.end_revolution();
        }
        let sample = Sample {
            point: p0,
            cam: c0,
            kappa: &block.kappa,
            u: &s.u,
            v: &s.v,
            a: &s.a1,
            force: &s.force,
            defl: &s.defl,
            pres: &s.pr,
        };
        accumulate(
            &self.plan,
            &mut self.acc,
            &sample,
            self.step_angle_deg,
            &self.lift_prev,
        );
        if let Some(slots) = &self.plan.layout.rotation {
            self.rotation.sample(
                slots,
                &self.rotation_lanes,
                &s.defl,
                &RotationSample {
                    u: &s.u,
                    v: &s.v,
                    kappa: &block.kappa,
                    force: &s.force,
                    lift: &c0.lift,
                    rate: &c0.rate,
                    cos_pressure: &c0.proj[1],
                    omega: self.omega,
                },
            );
        }
        let settle = self.settle;
        let h = self.plan.step;
        let nc = block.coordinates;
        for (l, r) in rec.iter_mut().enumerate().take(s.count) {
            let every = r.every.max(1);
            if (step - settle).is_multiple_of(every) {
                let m = (step - settle) as f64;
                r.time.push(m * h);
                r.cam_angle_deg.push(m * self.step_angle_deg);
                r.cam_lift.push(c0.lift[l]);
                let absolute = |dev: &[Lane<N>], kin: &Lane<N>| -> Vec<f64> {
                    (0..nc)
                        .map(|j| dev[j][l] + block.kappa[j][l] * kin[l])
                        .collect()
                };
                r.position.push(absolute(&s.u, &c0.lift));
                r.velocity.push(absolute(&s.v, &c0.rate));
                r.acceleration.push(absolute(&s.a1, &c0.accel));
                r.force.push(s.force.iter().map(|f| f[l]).collect());
                r.pressure
                    .push(s.hydraulic.iter().map(|&e| s.pr[e][l]).collect());
            }
        }
    }

    /// Each lane's status and metric vector once the steps are done.
    pub(super) fn finish(mut self, s: &Stepper<N>) -> Vec<(Status, Vec<f64>)> {
        self.acc.end_revolution();
        let plan = &s.exc.plan;
        (0..s.count)
            .map(|l| {
                if s.diverged[l] {
                    let (step, state) = s.divergence[l];
                    (
                        Status::Diverged,
                        crate::integrate::diverged_metrics(self.plan.layout.len(), step, state),
                    )
                } else {
                    let rotation = self.plan.layout.rotation.as_ref().map(|slots| {
                        self.rotation.finish(
                            slots,
                            &s.u,
                            l,
                            self.plan.measured_revolutions,
                            plan.camshaft_rpm,
                        )
                    });
                    (Status::Ok, self.record(l, rotation))
                }
            })
            .collect()
    }

    /// Lane `lane`'s metric vector: its accumulators as the record the registry finishes
    /// ([`MetricLayout::finish`]), with the rotation record where the layout has one.
    fn record(&self, lane: usize, rotation: Option<RotationRecord>) -> Vec<f64> {
        let (m, acc) = (&self.plan, &self.acc);
        let r = Reduced {
            contacts: acc
                .contacts
                .iter()
                .map(|c| ContactRecord {
                    opened: c.opened[lane],
                    open_duration_deg: c.duration_max[lane],
                    openings: c.openings_max[lane],
                    gap_max: c.gap_max[lane],
                    force_max: c.f_max[lane],
                    force_min: c.f_min[lane],
                })
                .collect(),
            hydraulics: acc
                .hydraulics
                .iter()
                .map(|h| HydraulicRecord {
                    force_max: h.f_max[lane],
                    force_min: h.f_min[lane],
                    pressure_max: h.p_max[lane],
                    pressure_min: h.p_min[lane],
                })
                .collect(),
            hertz_stress_max: acc.stress_max[lane],
            seat: SeatRecord {
                revolutions_seated: acc.revs_seated[lane],
                seating_velocity: acc.seating_velocity[lane],
                bounces: acc.bounce_max[lane],
                bounce_height: acc.bounce_height[lane],
                seat_force_max: acc.seat_f_max[lane],
                seating_force_peak: acc.seat_impact_max[lane],
            },
            spring_force_max: acc.spring_f_max[lane],
            valve: ValveRecord {
                accel_peak: acc.a_peak[lane],
                accel_square_sum: acc.a_sq[lane],
                samples: acc.samples.max(1) as f64,
                lift_deviation_max: acc.dev_max[lane],
                velocity_max: acc.v_max[lane],
                lift_max: acc.lift_max[lane],
                kinematic_lift_max: m.kinematic_lift_max[lane],
                measured_revolutions: m.measured_revolutions,
            },
            orders: acc
                .dft
                .iter()
                .map(|(c, s)| OrderRecord {
                    cos_sum: c[lane],
                    sin_sum: s[lane],
                })
                .collect(),
            rotation,
        };
        m.layout.finish(&r)
    }
}
