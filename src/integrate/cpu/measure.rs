//! What a CPU block measures while it steps: the running metric accumulators of every
//! lane and their finish into metric vectors.
//!
//! Contract: [`Measurer::sample`] is called once per step, after the step start's
//! right-hand side and before the step is taken, with the stepper's state at the step
//! start; it reads that state and never changes it, so measuring cannot change a
//! trajectory. [`Measurer::finish`] turns the accumulators into each lane's record for
//! the metric registry ([`MetricLayout::finish`]). Every reduction is per lane, in the
//! order the steps come, so a lane's metrics depend on its own trajectory alone.

use super::{
    add_mul, CamLanes, Lane, Recording, Stepper, BOUNCE_LIFT, LANES, SEATING_WINDOW_DEG, ZERO,
};
use crate::integrate::plan::{Excitation, ExcitationPoint};
use crate::integrate::rotation::{FrictionLanes, RotationAccumulators, RotationSample};
use crate::metrics::{
    crossing_fraction, open_share, peak_between, ContactRecord, HydraulicRecord, MetricLayout,
    OrderRecord, Reduced, RotationRecord, SeatRecord, Status, ValveRecord,
};
use crate::model::network::Network;

/// Running accumulators of one monitored contact.
#[derive(Clone)]
struct ContactAccumulators {
    /// 1 once the contact has opened on the event.
    opened: Lane,
    /// Open duration in this revolution and the largest over revolutions, deg.
    duration_rev: Lane,
    duration_max: Lane,
    /// Openings in this revolution and the most in one revolution.
    openings_rev: Lane,
    openings_max: Lane,
    /// 1 while the contact is open on the event.
    in_loss: Lane,
    /// Deflection at the previous measured sample (locates an opening or closing).
    d_prev: Lane,
    gap_max: Lane,
    f_max: Lane,
    /// Force at the two previous measured samples (the peak between them).
    f_prev: Lane,
    f_prev2: Lane,
    f_min: Lane,
}

impl ContactAccumulators {
    fn new() -> Self {
        ContactAccumulators {
            opened: ZERO,
            duration_rev: ZERO,
            duration_max: ZERO,
            openings_rev: ZERO,
            openings_max: ZERO,
            in_loss: ZERO,
            d_prev: ZERO,
            gap_max: ZERO,
            f_max: ZERO,
            f_prev: ZERO,
            f_prev2: ZERO,
            f_min: [f64::INFINITY; LANES],
        }
    }
}

/// Force and chamber-pressure extremes of one hydraulic lash adjuster.
#[derive(Clone)]
struct HydraulicAccumulators {
    f_max: Lane,
    f_min: Lane,
    p_max: Lane,
    p_min: Lane,
}

/// Running metric accumulators of one block.
struct Accumulators {
    contacts: Vec<ContactAccumulators>,
    hydraulics: Vec<HydraulicAccumulators>,
    // cam
    stress_max: Lane,
    // seat
    /// Measured revolutions in which the valve returned to its seat after the lift peak.
    revs_seated: Lane,
    /// 1 once this revolution's first seating impact has been found.
    seat_seated: Lane,
    /// Seat deflection, valve velocity and acceleration at the previous measured sample:
    /// the pre-impact side of a seating impact.
    seat_d_prev: Lane,
    valve_v_prev: Lane,
    valve_a_prev: Lane,
    seat_closed_prev: Lane,
    seating_velocity: Lane,
    bounce_rev: Lane,
    bounce_max: Lane,
    bounce_height: Lane,
    seat_f_max: Lane,
    /// Seat force at the two previous measured samples.
    seat_f_prev: Lane,
    seat_f_prev2: Lane,
    seat_impact_max: Lane,
    since_seated_deg: Lane,
    // spring
    spring_f_max: Lane,
    // valve
    a_peak: Lane,
    /// Valve acceleration at the two previous measured samples (the peak between them).
    a_prev: Lane,
    a_prev2: Lane,
    a_sq: Lane,
    dev_max: Lane,
    v_max: Lane,
    lift_max: Lane,
    /// Running Fourier sums of the valve acceleration, one (cos, sin) pair per order.
    dft: Vec<(Lane, Lane)>,
    samples: usize,
}

impl Accumulators {
    fn new(contacts: usize, hydraulics: usize, orders: usize) -> Self {
        Accumulators {
            contacts: vec![ContactAccumulators::new(); contacts],
            hydraulics: vec![
                HydraulicAccumulators {
                    f_max: [f64::NEG_INFINITY; LANES],
                    f_min: [f64::INFINITY; LANES],
                    p_max: [f64::NEG_INFINITY; LANES],
                    p_min: [f64::INFINITY; LANES],
                };
                hydraulics
            ],
            stress_max: ZERO,
            revs_seated: ZERO,
            seat_seated: ZERO,
            // Closed: the measured part starts on the base circle, with the valve seated.
            seat_d_prev: [1.0; LANES],
            valve_v_prev: ZERO,
            valve_a_prev: ZERO,
            seat_closed_prev: [1.0; LANES],
            seating_velocity: ZERO,
            bounce_rev: ZERO,
            bounce_max: ZERO,
            bounce_height: ZERO,
            seat_f_max: ZERO,
            seat_f_prev: ZERO,
            seat_f_prev2: ZERO,
            seat_impact_max: ZERO,
            since_seated_deg: ZERO,
            spring_f_max: ZERO,
            a_peak: ZERO,
            a_prev: ZERO,
            a_prev2: ZERO,
            a_sq: ZERO,
            dev_max: ZERO,
            v_max: ZERO,
            lift_max: [f64::NEG_INFINITY; LANES],
            dft: vec![(ZERO, ZERO); orders],
            samples: 0,
        }
    }

    /// Closes a measured revolution: per-revolution counts become worst-case figures.
    fn end_revolution(&mut self) {
        for c in &mut self.contacts {
            for l in 0..LANES {
                c.duration_max[l] = c.duration_max[l].max(c.duration_rev[l]);
                c.openings_max[l] = c.openings_max[l].max(c.openings_rev[l]);
            }
            c.duration_rev = ZERO;
            c.openings_rev = ZERO;
        }
        for l in 0..LANES {
            self.bounce_max[l] = self.bounce_max[l].max(self.bounce_rev[l]);
            self.revs_seated[l] += self.seat_seated[l];
        }
        self.bounce_rev = ZERO;
        self.seat_seated = ZERO;
    }
}

/// What the metrics read from the network.
struct MetricPlan<'a> {
    layout: &'a MetricLayout,
    valve: usize,
    valve_lash: Lane,
    /// Cam lift above which the lane's follower is on the event: its own clearance
    /// referred to the cam plus the engagement margin, or the ramp height if higher.
    event_threshold: Lane,
    /// The lane's largest kinematic valve lift, m (half of it: the valve opened).
    kinematic_lift_max: Lane,
    /// Measured revolutions.
    measured_revolutions: f64,
    /// Step, s.
    step: f64,
    hertz: Option<(usize, Lane, Lane)>, // element, E*/(π W), 1/r_roller (0 for a flat follower)
}

/// The step start's state as the metrics read it.
struct Sample<'s> {
    point: &'s ExcitationPoint,
    cam: &'s CamLanes,
    kappa: &'s [Lane],
    u: &'s [Lane],
    v: &'s [Lane],
    a: &'s [Lane],
    force: &'s [Lane],
    defl: &'s [Lane],
    pres: &'s [Lane],
}

#[inline(always)]
fn accumulate(
    m: &MetricPlan,
    acc: &mut Accumulators,
    s: &Sample,
    step_angle_deg: f64,
    lift_prev: &Lane,
) {
    let (cam, force, defl) = (s.cam, s.force, s.defl);
    let after_peak = s.point.after_peak > 0.5;
    let mut on_event = [false; LANES];
    for l in 0..LANES {
        on_event[l] = cam.lift[l] > m.event_threshold[l];
    }
    for (slots, h) in m.layout.hydraulics.iter().zip(acc.hydraulics.iter_mut()) {
        let (f, p) = (&force[slots.element], &s.pres[slots.element]);
        for l in 0..LANES {
            h.f_max[l] = h.f_max[l].max(f[l]);
            h.f_min[l] = h.f_min[l].min(f[l]);
            h.p_max[l] = h.p_max[l].max(p[l]);
            h.p_min[l] = h.p_min[l].min(p[l]);
        }
    }
    // Where the lane's own lift crossed its event threshold inside the step since the
    // previous sample, as the fraction of the step: a loss in progress there starts or
    // ends at the crossing, not at a sample.
    let mut was_on_event = [false; LANES];
    let mut window = [0.0; LANES];
    for l in 0..LANES {
        was_on_event[l] = lift_prev[l] > m.event_threshold[l];
        window[l] = crossing_fraction(
            lift_prev[l] - m.event_threshold[l],
            cam.lift[l] - m.event_threshold[l],
        );
    }
    let interpolate = acc.samples >= 2;
    for (slots, c) in m.layout.contacts.iter().zip(acc.contacts.iter_mut()) {
        let (f, d) = (&force[slots.element], &defl[slots.element]);
        for l in 0..LANES {
            let (f_before, f0) = (c.f_prev2[l], c.f_prev[l]);
            c.f_max[l] = c.f_max[l].max(f[l]);
            if interpolate {
                c.f_max[l] = c.f_max[l].max(peak_between(f_before, f0, f[l]));
            }
            c.f_prev2[l] = f0;
            c.f_prev[l] = f[l];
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
        for l in 0..LANES {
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
        for l in 0..LANES {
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
        for l in 0..LANES {
            acc.spring_f_max[l] = acc.spring_f_max[l].max(force[e][l]);
        }
    }
    let mut accel = ZERO;
    for l in 0..LANES {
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
        *dc = add_mul(dc, &accel, &[ck; LANES]);
        *ds = add_mul(ds, &accel, &[sk; LANES]);
    }
    acc.samples += 1;
}

/// The measuring half of a block's integration.
pub(super) struct Measurer<'a> {
    plan: MetricPlan<'a>,
    acc: Accumulators,
    /// Every lane's own cam lift at the previous step start (event-window crossings).
    lift_prev: Lane,
    /// Seed 001: rotation and camshaft-drive metrics ([rotation] or [camshaft_drive]).
    rotation: RotationAccumulators,
    rotation_lanes: Vec<&'a FrictionLanes>,
    settle: usize,
    steps_per_revolution: usize,
    step_angle_deg: f64,
    omega: f64,
}

impl<'a> Measurer<'a> {
    /// Empty accumulators for the block of `nets` integrated over `exc` by `stepper`.
    pub(super) fn new(
        lane_nets: &[&Network; LANES],
        exc: &Excitation,
        layout: &'a MetricLayout,
        stepper: &Stepper<'a>,
    ) -> Measurer<'a> {
        let lanes = |f: &dyn Fn(usize) -> f64| -> Lane { std::array::from_fn(f) };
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
        let extremes = crate::integrate::lift_extremes(exc);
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
            lift_prev: ZERO,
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
    pub(super) fn sample(&mut self, step: usize, s: &Stepper, rec: &mut [Recording]) {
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
    fn measure(&mut self, step: usize, s: &Stepper, rec: &mut [Recording]) {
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
                let absolute = |dev: &[Lane], kin: &Lane| -> Vec<f64> {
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
    pub(super) fn finish(mut self, s: &Stepper) -> Vec<(Status, Vec<f64>)> {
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
