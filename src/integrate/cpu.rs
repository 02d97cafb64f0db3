//! The CPU reference backend: f64, fixed-step RK4, blocks of variants integrated together.
//!
//! Contract: [`integrate_block`] integrates up to [`LANES`] variants that share one network
//! structure over one speed's [`Excitation`], from their static equilibrium, and returns
//! each variant's [`Status`] and metric vector in [`MetricLayout`] order (the kinematic
//! spring safety factor is left NaN for the caller). Results depend only on the variants
//! and the table — not on which block or thread ran them — so runs are bit-identical.
//!
//! Why blocks: the state is kept as structure of arrays with the variant index innermost
//! (`[f64; LANES]` per coordinate), so every element law is evaluated for all lanes with
//! the same instructions and the compiler vectorises across variants (WGPU.md measured a
//! one-variant-at-a-time loop 10–15× slower). The hot loop is compiled for AVX-512 and
//! AVX2 as well as the baseline and the best one is chosen at run time; no fused
//! multiply-add is introduced, so every choice gives the same bits.

// Lane loops index several same-length arrays by the lane number on purpose: that is the
// form the vectoriser turns into one instruction per operation across the lanes.
#![allow(clippy::needless_range_loop)]

use crate::integrate::plan::{CamErrors, Excitation, ExcitationPoint, LaneCam, SUBSTEPS};
use crate::metrics::{
    crossing_fraction, open_share, peak_between, ContactRecord, HydraulicRecord, MetricLayout,
    OrderRecord, Reduced, RotationRecord, SeatRecord, Status, ValveRecord,
};
use crate::model::law::{self, Lanes};
use crate::model::network::{ElementLaw, Network, Projection, MAX_COORDINATES};

/// Variants integrated together.
pub const LANES: usize = 8;
type Lane = [f64; LANES];
const ZERO: Lane = [0.0; LANES];

/// A state this far from the kinematic motion (m, or m/s for velocity) is a diverged
/// integration, not a valve train: no valve deviates a metre from its cam.
const DIVERGED_DEVIATION: f64 = 1.0;
const DIVERGED_RATE: f64 = 1.0e4;
/// A rotation about a part's own axis beyond this (rad, ~16 000 turns) is a diverged
/// integration: valves turn a few degrees per revolution.
const DIVERGED_ROTATION: f64 = 1.0e5;
/// A chamber pressure beyond this (Pa, either sign) is a diverged integration: 10 kbar is
/// ten times what any lash adjuster's housing holds, and oil cannot sit below −1 bar.
const DIVERGED_PRESSURE: f64 = 1.0e9;

/// A valve re-opening after first seating counts as a bounce when it lifts more than this
/// off the seat (m): below it is seat-contact chatter of nanometres, not a bounce.
pub const BOUNCE_LIFT: f64 = 10e-6;

pub use crate::metrics::SEATING_WINDOW_DEG;

#[derive(Clone)]
struct BlockTerm {
    coordinate: usize,
    projection: usize,
    coefficient: Lane,
}

/// An element law's coefficients, one lane per variant: the laws of [`crate::model::law`]
/// evaluated on [`Lanes`].
#[derive(Clone)]
#[allow(clippy::large_enum_variant)] // a block holds a handful of these, by value on purpose
enum BlockLaw {
    Spring(law::Spring<Lanes<LANES>>),
    Contact(law::Contact<Lanes<LANES>>),
    /// External gas force `area·Δp(θ)`.
    Gas(law::Gas<Lanes<LANES>>),
    /// Hydraulic lash adjuster; its chamber pressure is a state of its own.
    Hydraulic(law::Hydraulic<Lanes<LANES>>),
    /// Regularised Coulomb friction pressed by another element's force (seed 001).
    Friction(crate::integrate::rotation::FrictionLanes),
}

#[derive(Clone)]
struct BlockElement {
    terms: Vec<BlockTerm>,
    excitation: [Lane; 3],
    /// Whether the excitation has a pressure-angle part in any lane (else `ex` is its
    /// first component, and the two products with the cam's projections are skipped).
    projected_excitation: bool,
    gap: Lane,
    law: BlockLaw,
}

/// One block's parameters in structure-of-arrays form.
struct Block {
    coordinates: usize,
    /// Largest |deviation| per coordinate before the lane counts as diverged: a metre
    /// for a translation; a rotation about its axis may turn freely.
    deviation_bound: Vec<f64>,
    inv_mass: Vec<Lane>,
    kappa: Vec<Lane>,
    elements: Vec<BlockElement>,
    errors: [CamErrors; LANES],
}

/// One row of lanes per coordinate, at the largest network's size: fixed-size, so that a
/// coordinate index masked to `MAX_COORDINATES − 1` needs no bounds check.
type Rows = [Lane; MAX_COORDINATES];
const _: () = assert!(MAX_COORDINATES.is_power_of_two());

/// `coordinate` as an index into [`Rows`]: the mask is an identity for every valid
/// coordinate (checked when the network is built) and lets the compiler drop the check.
#[inline(always)]
fn row(coordinate: usize) -> usize {
    coordinate & (MAX_COORDINATES - 1)
}

fn lanes<F: Fn(usize) -> f64>(f: F) -> Lane {
    std::array::from_fn(f)
}

// Lane arithmetic by value. Written as whole-lane values (not updates through references
// into the block's arrays), the compiler keeps each lane group in vector registers: it
// cannot prove that a `&mut` row and the block's coefficients never overlap once
// everything is inlined, and otherwise falls back to one lane at a time. Each is exactly
// the IEEE operation per lane, in the order written, so results do not change.
#[inline(always)]
fn mul(a: &Lane, b: &Lane) -> Lane {
    std::array::from_fn(|l| a[l] * b[l])
}
#[inline(always)]
fn add(a: &Lane, b: &Lane) -> Lane {
    std::array::from_fn(|l| a[l] + b[l])
}
#[inline(always)]
fn sub(a: &Lane, b: &Lane) -> Lane {
    std::array::from_fn(|l| a[l] - b[l])
}
/// `a + b·c`, rounded after the product (no fused multiply-add).
#[inline(always)]
fn add_mul(a: &Lane, b: &Lane, c: &Lane) -> Lane {
    std::array::from_fn(|l| a[l] + b[l] * c[l])
}

impl Block {
    fn new(nets: &[&Network; LANES], errors: [CamErrors; LANES]) -> Block {
        let n0 = nets[0];
        let nc = n0.coordinates.len();
        let elements = n0
            .elements
            .iter()
            .enumerate()
            .map(|(ei, e)| {
                let terms = e
                    .terms
                    .iter()
                    .enumerate()
                    .map(|(ti, t)| BlockTerm {
                        coordinate: t.coordinate,
                        projection: match t.projection {
                            Projection::One => 0,
                            Projection::CosPressureAngle => 1,
                            Projection::SinPressureAngle => 2,
                        },
                        coefficient: lanes(|l| nets[l].elements[ei].terms[ti].coefficient),
                    })
                    .collect();
                let exc: Vec<[f64; 3]> = (0..LANES)
                    .map(|l| nets[l].elements[ei].kinematic_excitation(&nets[l].coordinates))
                    .collect();
                let law = match e.law {
                    ElementLaw::Friction(_) => {
                        BlockLaw::Friction(crate::integrate::rotation::FrictionLanes::new(nets, ei))
                    }
                    ElementLaw::Hydraulic(_) => {
                        BlockLaw::Hydraulic(law::Hydraulic::lanes(&std::array::from_fn(|l| {
                            match &nets[l].elements[ei].law {
                                ElementLaw::Hydraulic(h) => law::Hydraulic::of(h),
                                _ => unreachable!("structure checked by signature"),
                            }
                        })))
                    }
                    ElementLaw::Gas(_) => {
                        BlockLaw::Gas(law::Gas::lanes(&std::array::from_fn(|l| {
                            match &nets[l].elements[ei].law {
                                ElementLaw::Gas(g) => law::Gas::of(g),
                                _ => unreachable!("structure checked by signature"),
                            }
                        })))
                    }
                    ElementLaw::Spring(_) => BlockLaw::Spring(law::Spring::lanes(
                        &std::array::from_fn(|l| match &nets[l].elements[ei].law {
                            ElementLaw::Spring(s) => law::Spring::of(s),
                            _ => unreachable!("structure checked by signature"),
                        }),
                    )),
                    ElementLaw::Contact(_) => BlockLaw::Contact(law::Contact::lanes(
                        &std::array::from_fn(|l| match &nets[l].elements[ei].law {
                            ElementLaw::Contact(c) => law::Contact::of(c),
                            _ => unreachable!("structure checked by signature"),
                        }),
                    )),
                };
                BlockElement {
                    terms,
                    excitation: [
                        lanes(|l| exc[l][0]),
                        lanes(|l| exc[l][1]),
                        lanes(|l| exc[l][2]),
                    ],
                    projected_excitation: exc.iter().any(|x| x[1] != 0.0 || x[2] != 0.0),
                    gap: lanes(|l| nets[l].elements[ei].gap),
                    law,
                }
            })
            .collect();
        Block {
            coordinates: nc,
            deviation_bound: n0
                .coordinates
                .iter()
                .map(|c| match c.kind {
                    crate::model::network::CoordinateKind::Translation => DIVERGED_DEVIATION,
                    crate::model::network::CoordinateKind::Rotation => DIVERGED_ROTATION,
                })
                .collect(),
            inv_mass: (0..nc)
                .map(|j| lanes(|l| 1.0 / nets[l].coordinates[j].mass))
                .collect(),
            kappa: (0..nc)
                .map(|j| lanes(|l| nets[l].coordinates[j].kinematic_ratio))
                .collect(),
            elements,
            errors,
        }
    }
}

/// Largest |deviation| of a coordinate before its lane counts as diverged: a metre for a
/// translation; a rotation about its axis may turn freely (the GPU uses the same bound).
pub fn deviation_bound(kind: crate::model::network::CoordinateKind) -> f64 {
    match kind {
        crate::model::network::CoordinateKind::Translation => DIVERGED_DEVIATION,
        crate::model::network::CoordinateKind::Rotation => DIVERGED_ROTATION,
    }
}

/// Cam state of every lane at one table point.
#[derive(Clone, Copy)]
struct CamLanes {
    lift: Lane,
    rate: Lane,
    accel: Lane,
    proj: [Lane; 3],
    radius: Lane,
    /// Pressure difference across the valve head, Pa (the same for every lane).
    gas: f64,
    /// Camshaft speed, rad/s (the cam surface's sliding speed under a friction element).
    omega: f64,
}

#[inline(always)]
fn cam_lanes(p: &ExcitationPoint, errors: &[CamErrors; LANES], omega: f64, n: f64) -> CamLanes {
    let mut c = CamLanes {
        lift: ZERO,
        rate: ZERO,
        accel: ZERO,
        proj: [[1.0; LANES], ZERO, ZERO],
        radius: ZERO,
        gas: p.gas_pressure,
        omega,
    };
    for l in 0..LANES {
        let s = LaneCam::at(p, &errors[l], omega, n);
        c.lift[l] = s.lift;
        c.rate[l] = s.lift_rate;
        c.accel[l] = s.lift_accel;
        c.proj[1][l] = s.cos_pressure;
        c.proj[2][l] = s.sin_pressure;
        c.radius[l] = s.cam_radius;
    }
    c
}

/// Accelerations of the deviations, element forces and deflections, for all lanes; for
/// a hydraulic element also the rate of its chamber pressure (`pres`, `pres_rate`: one
/// entry per element, read and written only at hydraulic elements).
#[inline(always)]
#[allow(clippy::too_many_arguments)]
fn rhs(
    b: &Block,
    cam: &CamLanes,
    u: &Rows,
    v: &Rows,
    pres: &[Lane],
    acc: &mut Rows,
    force: &mut [Lane],
    defl: &mut [Lane],
    pres_rate: &mut [Lane],
) {
    for a in acc.iter_mut().take(b.coordinates) {
        *a = ZERO;
    }
    for (ei, e) in b.elements.iter().enumerate() {
        let ex = if e.projected_excitation {
            add(
                &add(&e.excitation[0], &mul(&e.excitation[1], &cam.proj[1])),
                &mul(&e.excitation[2], &cam.proj[2]),
            )
        } else {
            e.excitation[0]
        };
        let mut d = sub(&mul(&ex, &cam.lift), &e.gap);
        let mut dd = mul(&ex, &cam.rate);
        for t in &e.terms {
            let (uj, vj) = (&u[row(t.coordinate)], &v[row(t.coordinate)]);
            // A projection of 1 is the coefficient itself.
            let c = if t.projection == 0 {
                t.coefficient
            } else {
                mul(&t.coefficient, &cam.proj[t.projection])
            };
            d = add_mul(&d, &c, uj);
            dd = add_mul(&dd, &c, vj);
        }
        let f: Lane;
        match &e.law {
            BlockLaw::Friction(fr) => {
                // Seed 001: the normal force is an earlier element's, already in `force`.
                let spin = e.terms[0].coordinate;
                f = fr.evaluate(
                    force, &dd, v, &b.kappa, cam.omega, &cam.lift, &cam.rate, spin, acc,
                );
                // A friction element's "deflection" is its slip from the coordinates.
                d = dd;
            }
            // The laws of `model::law`, all lanes at once: compare-and-select rather than
            // `f64::max`/`min` (which also order NaN, several instructions a lane), the
            // Hertz power chosen once per element outside the lane operations, and
            // whole-lane values, so each operation is one vector instruction.
            BlockLaw::Spring(s) => f = s.force(Lanes(d), Lanes(dd)).0,
            BlockLaw::Gas(g) => f = g.force(cam.gas).0,
            BlockLaw::Hydraulic(h) => {
                let p = Lanes(pres[ei]);
                f = h.force(p).0;
                pres_rate[ei] = h.pressure_rate(p, Lanes(d), Lanes(dd)).0;
            }
            BlockLaw::Contact(c) => f = c.force(Lanes(d), Lanes(dd)).0,
        }
        for t in &e.terms {
            let cf = if t.projection == 0 {
                mul(&t.coefficient, &f)
            } else {
                mul(&mul(&t.coefficient, &cam.proj[t.projection]), &f)
            };
            acc[row(t.coordinate)] = sub(&acc[row(t.coordinate)], &cf);
        }
        force[ei] = f;
        defl[ei] = d;
    }
    for j in 0..b.coordinates {
        acc[j] = sub(&mul(&acc[j], &b.inv_mass[j]), &mul(&b.kappa[j], &cam.accel));
    }
}

/// The right-hand side compiled once per instruction path and called, not inlined: the
/// step loop evaluates it at up to eight sites (four stages, and four more in a step that
/// takes substeps), and a copy at each made the loop larger than the instruction cache
/// (callgrind's cache model: a hundred times the instruction-cache misses, and the loop
/// about a third slower in CPU time for as many instructions).
trait Kernel {
    #[allow(clippy::too_many_arguments)]
    fn rhs(
        b: &Block,
        cam: &CamLanes,
        u: &Rows,
        v: &Rows,
        pres: &[Lane],
        acc: &mut Rows,
        force: &mut [Lane],
        defl: &mut [Lane],
        pres_rate: &mut [Lane],
    );
}

/// The target's baseline instructions.
struct BaselineKernel;

impl Kernel for BaselineKernel {
    #[inline(never)]
    fn rhs(
        b: &Block,
        cam: &CamLanes,
        u: &Rows,
        v: &Rows,
        pres: &[Lane],
        acc: &mut Rows,
        force: &mut [Lane],
        defl: &mut [Lane],
        pres_rate: &mut [Lane],
    ) {
        rhs(b, cam, u, v, pres, acc, force, defl, pres_rate)
    }
}

/// Defines a [`Kernel`] for an x86-64 target feature; used only by the run function
/// compiled for the same feature, which is called only where the CPU reports it.
macro_rules! x86_kernel {
    ($kernel:ident, $function:ident, $feature:literal) => {
        #[cfg(target_arch = "x86_64")]
        struct $kernel;

        #[cfg(target_arch = "x86_64")]
        impl Kernel for $kernel {
            #[inline(always)]
            fn rhs(
                b: &Block,
                cam: &CamLanes,
                u: &Rows,
                v: &Rows,
                pres: &[Lane],
                acc: &mut Rows,
                force: &mut [Lane],
                defl: &mut [Lane],
                pres_rate: &mut [Lane],
            ) {
                // SAFETY: this kernel is used only inside the run function compiled for
                // the same feature, which `run_dispatch` calls only where the CPU reports
                // it ([`SimdPath::available`]).
                unsafe { $function(b, cam, u, v, pres, acc, force, defl, pres_rate) }
            }
        }

        #[cfg(target_arch = "x86_64")]
        #[target_feature(enable = $feature)]
        #[inline(never)]
        #[allow(clippy::too_many_arguments)]
        unsafe fn $function(
            b: &Block,
            cam: &CamLanes,
            u: &Rows,
            v: &Rows,
            pres: &[Lane],
            acc: &mut Rows,
            force: &mut [Lane],
            defl: &mut [Lane],
            pres_rate: &mut [Lane],
        ) {
            rhs(b, cam, u, v, pres, acc, force, defl, pres_rate)
        }
    };
}

x86_kernel!(Avx512Kernel, rhs_avx512, "avx512f");
x86_kernel!(Avx2Kernel, rhs_avx2, "avx2");

/// Floating-point operations the kernel performs per variant for one plain step (four
/// right-hand sides, the stage states, the update and the cam at three table points; no
/// substeps and no metrics), counted from the network's element table as the code above
/// evaluates it: a multiply, add, subtract, divide or square root is one, a compare or
/// select none. The throughput bench divides the machine's FMA peak by this to say what
/// share of the peak the kernel reaches.
pub fn flops_per_step(net: &Network) -> u64 {
    let nc = net.coordinates.len() as u64;
    let mut rhs = 3 * nc; // acc·(1/m) − κ·ḧ per coordinate
    for e in &net.elements {
        let exc = e.kinematic_excitation(&net.coordinates);
        rhs += if exc[1] != 0.0 || exc[2] != 0.0 { 4 } else { 0 } + 3; // ex, d, ḋ
        for t in &e.terms {
            let projected = !matches!(t.projection, Projection::One) as u64;
            rhs += 4 + projected; // d += c·u, ḋ += c·v (and c·projection)
            rhs += 2 + projected; // acc −= c·f
        }
        rhs += match &e.law {
            ElementLaw::Spring(_) => 4,
            ElementLaw::Gas(_) => 1,
            ElementLaw::Contact(c) => {
                let shape = if c.quadratic == 0.0 && c.hertz == 0.0 {
                    1
                } else if c.hertz_exponent == 1.5 {
                    8
                } else {
                    7
                };
                shape + 1 + 4 + 3 // elastic, fade-in depth, smoothstep, damping
            }
            ElementLaw::Hydraulic(_) => 17,
            ElementLaw::Friction(_) => 20,
        };
    }
    let stage_states = 3 * 4 * nc; // u + ½h·v, v + ½h·a for stages 2–4
    let update = 14 * nc; // u += h/6·(…), v += h/6·(…)
    let cam = 3 * 24; // the lane's cam at three table points (`LaneCam::at`)
    4 * rhs + stage_states + update + cam
}

/// Running metric accumulators of one block.
struct Accumulators {
    // per monitored contact
    loss: Vec<Lane>,
    loss_dur_rev: Vec<Lane>,
    loss_dur_max: Vec<Lane>,
    loss_cnt_rev: Vec<Lane>,
    loss_cnt_max: Vec<Lane>,
    in_loss: Vec<Lane>,
    /// Deflection at the previous measured sample (locates an opening or closing).
    d_prev: Vec<Lane>,
    gap_max: Vec<Lane>,
    f_max: Vec<Lane>,
    /// Force at the two previous measured samples (the peak between them).
    f_prev: Vec<Lane>,
    f_prev2: Vec<Lane>,
    f_min: Vec<Lane>,
    // per hydraulic lash adjuster: force and chamber pressure extremes
    hyd_f_max: Vec<Lane>,
    hyd_f_min: Vec<Lane>,
    hyd_p_max: Vec<Lane>,
    hyd_p_min: Vec<Lane>,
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
    dft_cos: Vec<Lane>,
    dft_sin: Vec<Lane>,
    samples: usize,
}

impl Accumulators {
    fn new(contacts: usize, hydraulics: usize, orders: usize) -> Self {
        let v = |n: usize, x: f64| vec![[x; LANES]; n];
        Accumulators {
            hyd_f_max: v(hydraulics, f64::NEG_INFINITY),
            hyd_f_min: v(hydraulics, f64::INFINITY),
            hyd_p_max: v(hydraulics, f64::NEG_INFINITY),
            hyd_p_min: v(hydraulics, f64::INFINITY),
            loss: v(contacts, 0.0),
            loss_dur_rev: v(contacts, 0.0),
            loss_dur_max: v(contacts, 0.0),
            loss_cnt_rev: v(contacts, 0.0),
            loss_cnt_max: v(contacts, 0.0),
            in_loss: v(contacts, 0.0),
            d_prev: v(contacts, 0.0),
            gap_max: v(contacts, 0.0),
            f_max: v(contacts, 0.0),
            f_prev: v(contacts, 0.0),
            f_prev2: v(contacts, 0.0),
            f_min: v(contacts, f64::INFINITY),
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
            dft_cos: v(orders, 0.0),
            dft_sin: v(orders, 0.0),
            samples: 0,
        }
    }

    /// Closes a measured revolution: per-revolution counts become worst-case figures.
    fn end_revolution(&mut self) {
        for c in 0..self.loss.len() {
            for l in 0..LANES {
                self.loss_dur_max[c][l] = self.loss_dur_max[c][l].max(self.loss_dur_rev[c][l]);
                self.loss_cnt_max[c][l] = self.loss_cnt_max[c][l].max(self.loss_cnt_rev[c][l]);
            }
            self.loss_dur_rev[c] = ZERO;
            self.loss_cnt_rev[c] = ZERO;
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

#[inline(always)]
#[allow(clippy::too_many_arguments)]
fn accumulate(
    m: &MetricPlan,
    acc: &mut Accumulators,
    b: &Block,
    point: &ExcitationPoint,
    cam: &CamLanes,
    u: &[Lane],
    v: &[Lane],
    a: &[Lane],
    force: &[Lane],
    defl: &[Lane],
    pres: &[Lane],
    step_angle_deg: f64,
    orders_cs: &[(f64, f64)],
    lift_prev: &Lane,
) {
    let after_peak = point.after_peak > 0.5;
    let mut on_event = [false; LANES];
    for l in 0..LANES {
        on_event[l] = cam.lift[l] > m.event_threshold[l];
    }
    for (hi, slots) in m.layout.hydraulics.iter().enumerate() {
        let (f, p) = (&force[slots.element], &pres[slots.element]);
        for l in 0..LANES {
            acc.hyd_f_max[hi][l] = acc.hyd_f_max[hi][l].max(f[l]);
            acc.hyd_f_min[hi][l] = acc.hyd_f_min[hi][l].min(f[l]);
            acc.hyd_p_max[hi][l] = acc.hyd_p_max[hi][l].max(p[l]);
            acc.hyd_p_min[hi][l] = acc.hyd_p_min[hi][l].min(p[l]);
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
    for (ci, slots) in m.layout.contacts.iter().enumerate() {
        let (f, d) = (&force[slots.element], &defl[slots.element]);
        let interpolate = acc.samples >= 2;
        for l in 0..LANES {
            let (f_before, f0) = (acc.f_prev2[ci][l], acc.f_prev[ci][l]);
            acc.f_max[ci][l] = acc.f_max[ci][l].max(f[l]);
            if interpolate {
                acc.f_max[ci][l] = acc.f_max[ci][l].max(peak_between(f_before, f0, f[l]));
            }
            acc.f_prev2[ci][l] = f0;
            acc.f_prev[ci][l] = f[l];
            if on_event[l] {
                let open = f[l] <= 0.0;
                let was_open = acc.in_loss[ci][l] == 1.0;
                acc.f_min[ci][l] = acc.f_min[ci][l].min(f[l]);
                let share = if was_on_event[l] {
                    open_share(was_open, open, acc.d_prev[ci][l], d[l], f_before, f0)
                } else if open {
                    1.0 - window[l]
                } else {
                    0.0
                };
                acc.loss_dur_rev[ci][l] += share * step_angle_deg;
                if open {
                    acc.loss[ci][l] = 1.0;
                    if !was_open {
                        acc.loss_cnt_rev[ci][l] += 1.0;
                    }
                    acc.gap_max[ci][l] = acc.gap_max[ci][l].max(-d[l]);
                }
                acc.in_loss[ci][l] = if open { 1.0 } else { 0.0 };
            } else {
                if acc.in_loss[ci][l] == 1.0 {
                    // Open when the lift left the event: open up to the crossing.
                    acc.loss_dur_rev[ci][l] += window[l] * step_angle_deg;
                }
                acc.in_loss[ci][l] = 0.0;
            }
            acc.d_prev[ci][l] = d[l];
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
    let kappa_v = &b.kappa[valve];
    if let Some(e) = m.layout.seat {
        let (f, d) = (&force[e], &defl[e]);
        for l in 0..LANES {
            let vel = v[valve][l] + kappa_v[l] * cam.rate[l];
            let av = a[valve][l] + kappa_v[l] * cam.accel[l];
            // The seat force peaks between samples in the impact's ringing: interpolated.
            let f_peak = if acc.samples >= 2 {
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
        let av = a[valve][l] + kappa_v[l] * cam.accel[l];
        accel[l] = av;
        acc.a_peak[l] = acc.a_peak[l].max(av.abs());
        if acc.samples >= 2 {
            acc.a_peak[l] = acc.a_peak[l].max(peak_between(acc.a_prev2[l], acc.a_prev[l], av));
        }
        acc.a_prev2[l] = acc.a_prev[l];
        acc.a_prev[l] = av;
        acc.a_sq[l] += av * av;
        let q = u[valve][l] + kappa_v[l] * cam.lift[l];
        let kin = (kappa_v[l] * cam.lift[l] - m.valve_lash[l]).max(0.0);
        acc.dev_max[l] = acc.dev_max[l].max((q - kin).abs());
        acc.lift_max[l] = acc.lift_max[l].max(q);
        let vel = v[valve][l] + kappa_v[l] * cam.rate[l];
        acc.v_max[l] = acc.v_max[l].max(vel.abs());
    }
    for (k, (c, s)) in orders_cs.iter().enumerate() {
        for l in 0..LANES {
            acc.dft_cos[k][l] += accel[l] * c;
            acc.dft_sin[k][l] += accel[l] * s;
        }
    }
    acc.samples += 1;
}

/// Lane `lane`'s metric vector: its accumulators as the record the registry finishes
/// ([`MetricLayout::finish`]), with the rotation record where the layout has one.
fn finish(
    m: &MetricPlan,
    acc: &Accumulators,
    lane: usize,
    rotation: Option<RotationRecord>,
) -> Vec<f64> {
    let layout = m.layout;
    let r = Reduced {
        contacts: (0..layout.contacts.len())
            .map(|ci| ContactRecord {
                opened: acc.loss[ci][lane],
                open_duration_deg: acc.loss_dur_max[ci][lane],
                openings: acc.loss_cnt_max[ci][lane],
                gap_max: acc.gap_max[ci][lane],
                force_max: acc.f_max[ci][lane],
                force_min: acc.f_min[ci][lane],
            })
            .collect(),
        hydraulics: (0..layout.hydraulics.len())
            .map(|hi| HydraulicRecord {
                force_max: acc.hyd_f_max[hi][lane],
                force_min: acc.hyd_f_min[hi][lane],
                pressure_max: acc.hyd_p_max[hi][lane],
                pressure_min: acc.hyd_p_min[hi][lane],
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
        orders: (0..layout.orders)
            .map(|k| OrderRecord {
                cos_sum: acc.dft_cos[k][lane],
                sin_sum: acc.dft_sin[k][lane],
            })
            .collect(),
        rotation,
    };
    layout.finish(&r)
}

/// Integrates one block. `nets`, `errors` and `initial_u` hold one entry per variant (at
/// most [`LANES`]); all networks must share [`Network::structure_signature`].
pub fn integrate_block(
    nets: &[&Network],
    errors: &[CamErrors],
    initial_u: &[&[f64]],
    exc: &Excitation,
    layout: &MetricLayout,
) -> Vec<(Status, Vec<f64>)> {
    run_dispatch(nets, errors, initial_u, None, exc, layout, &mut [])
}

/// Integrates one block as [`integrate_block`] does and records the history of variant
/// `l` into `recordings[l]` (fewer recordings than variants: the rest are not recorded).
/// A variant's results do not depend on the block it shares, so each history is the one
/// [`integrate_recorded`] would give that variant alone, at one block's cost for all.
pub fn integrate_block_recorded(
    nets: &[&Network],
    errors: &[CamErrors],
    initial_u: &[&[f64]],
    exc: &Excitation,
    layout: &MetricLayout,
    recordings: &mut [Recording],
) -> Vec<(Status, Vec<f64>)> {
    run_dispatch(nets, errors, initial_u, None, exc, layout, recordings)
}

/// A recorded time history of one variant (lane 0 of a block), every `every` steps of the
/// measured revolutions: absolute positions `q = u + κh`, velocities, accelerations and
/// element forces.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Recording {
    /// Record every this many steps (≥ 1).
    pub every: usize,
    /// Time since the start of the measured revolutions, s.
    pub time: Vec<f64>,
    /// Cam angle, deg (continuing past 360).
    pub cam_angle_deg: Vec<f64>,
    /// Variant's cam lift h, m.
    pub cam_lift: Vec<f64>,
    /// Positions per sample, per coordinate (m or rad).
    pub position: Vec<Vec<f64>>,
    /// Velocities.
    pub velocity: Vec<Vec<f64>>,
    /// Accelerations.
    pub acceleration: Vec<Vec<f64>>,
    /// Element forces per sample, N.
    pub force: Vec<Vec<f64>>,
    /// Chamber pressure (gauge, Pa) per sample, one entry per hydraulic element in element
    /// order (empty rows for a network without one).
    pub pressure: Vec<Vec<f64>>,
}

/// Integrates one variant exactly as [`integrate_block`] does and records its history.
pub fn integrate_recorded(
    net: &Network,
    errors: &CamErrors,
    initial_u: &[f64],
    exc: &Excitation,
    layout: &MetricLayout,
    recording: &mut Recording,
) -> (Status, Vec<f64>) {
    let mut r = run_dispatch(
        &[net],
        &[*errors],
        &[initial_u],
        None,
        exc,
        layout,
        std::slice::from_mut(recording),
    );
    r.remove(0)
}

/// As [`integrate_recorded`], but each hydraulic element's chamber starts at the given
/// gauge pressure (Pa, one per hydraulic element in element order) instead of its static
/// value, the supply pressure: a chamber that has leaked down, say.
pub fn integrate_recorded_from_pressure(
    net: &Network,
    errors: &CamErrors,
    initial_u: &[f64],
    initial_pressure: &[f64],
    exc: &Excitation,
    layout: &MetricLayout,
    recording: &mut Recording,
) -> (Status, Vec<f64>) {
    let mut r = run_dispatch(
        &[net],
        &[*errors],
        &[initial_u],
        Some(&[initial_pressure]),
        exc,
        layout,
        std::slice::from_mut(recording),
    );
    r.remove(0)
}

#[allow(clippy::too_many_arguments)]
/// Scratch of the RK4 stages 2–4 of one step.
struct Stages {
    a2: [Lane; MAX_COORDINATES],
    a3: [Lane; MAX_COORDINATES],
    a4: [Lane; MAX_COORDINATES],
    ut: [Lane; MAX_COORDINATES],
    v2: [Lane; MAX_COORDINATES],
    v3: [Lane; MAX_COORDINATES],
    v4: [Lane; MAX_COORDINATES],
    pt: Vec<Lane>,
    r2: Vec<Lane>,
    r3: Vec<Lane>,
    r4: Vec<Lane>,
    force: Vec<Lane>,
    defl: Vec<Lane>,
}

impl Stages {
    fn new(elements: usize) -> Stages {
        Stages {
            a2: [ZERO; MAX_COORDINATES],
            a3: [ZERO; MAX_COORDINATES],
            a4: [ZERO; MAX_COORDINATES],
            ut: [ZERO; MAX_COORDINATES],
            v2: [ZERO; MAX_COORDINATES],
            v3: [ZERO; MAX_COORDINATES],
            v4: [ZERO; MAX_COORDINATES],
            pt: vec![ZERO; elements],
            r2: vec![ZERO; elements],
            r3: vec![ZERO; elements],
            r4: vec![ZERO; elements],
            force: vec![ZERO; elements],
            defl: vec![ZERO; elements],
        }
    }
}

/// Which contact elements carry force, one bit per element (element index mod 32, the
/// same bits as the shader's `contact_pattern`), per lane.
#[inline(always)]
fn contact_pattern(contacts: &[usize], force: &[Lane]) -> [u32; LANES] {
    let mut p = [0u32; LANES];
    for &e in contacts {
        let bit = 1u32 << (e % 32);
        for l in 0..LANES {
            p[l] |= if force[e][l] > 0.0 { bit } else { 0 };
        }
    }
    p
}

/// RK4 stages 2–4 of a step of length `h` from (u, v, pr), whose stage-1 rates `a1`, `r1`
/// are given, into `rk`. With `pattern0` (the step start's contact pattern), returns the
/// lanes where a stage's contact pattern differs from it: a contact switched in the step.
#[inline(always)]
#[allow(clippy::too_many_arguments)]
fn stages<K: Kernel>(
    b: &Block,
    cams: [&CamLanes; 3],
    h: f64,
    u: &Rows,
    v: &Rows,
    pr: &[Lane],
    a1: &Rows,
    r1: &[Lane],
    hydraulic: &[usize],
    contacts: &[usize],
    pattern0: Option<&[u32; LANES]>,
    rk: &mut Stages,
) -> [bool; LANES] {
    let nc = b.coordinates;
    let mut switched = [false; LANES];
    // A plain function, not a closure: a closure does not inherit the caller's target
    // features and would be called, not inlined, three times a step.
    #[inline(always)]
    fn compare(
        pattern0: Option<&[u32; LANES]>,
        contacts: &[usize],
        rk: &Stages,
        switched: &mut [bool; LANES],
    ) {
        if let Some(p0) = pattern0 {
            let p = contact_pattern(contacts, &rk.force);
            for l in 0..LANES {
                switched[l] |= p[l] != p0[l];
            }
        }
    }
    for j in 0..nc {
        let x: Lane = std::array::from_fn(|l| u[j][l] + 0.5 * h * v[j][l]);
        let y: Lane = std::array::from_fn(|l| v[j][l] + 0.5 * h * a1[j][l]);
        rk.ut[j] = x;
        rk.v2[j] = y;
    }
    for &e in hydraulic {
        for l in 0..LANES {
            rk.pt[e][l] = pr[e][l] + 0.5 * h * r1[e][l];
        }
    }
    K::rhs(
        b,
        cams[1],
        &rk.ut,
        &rk.v2,
        &rk.pt,
        &mut rk.a2,
        &mut rk.force,
        &mut rk.defl,
        &mut rk.r2,
    );
    compare(pattern0, contacts, rk, &mut switched);
    for j in 0..nc {
        let x: Lane = std::array::from_fn(|l| u[j][l] + 0.5 * h * rk.v2[j][l]);
        let y: Lane = std::array::from_fn(|l| v[j][l] + 0.5 * h * rk.a2[j][l]);
        rk.ut[j] = x;
        rk.v3[j] = y;
    }
    for &e in hydraulic {
        for l in 0..LANES {
            rk.pt[e][l] = pr[e][l] + 0.5 * h * rk.r2[e][l];
        }
    }
    K::rhs(
        b,
        cams[1],
        &rk.ut,
        &rk.v3,
        &rk.pt,
        &mut rk.a3,
        &mut rk.force,
        &mut rk.defl,
        &mut rk.r3,
    );
    compare(pattern0, contacts, rk, &mut switched);
    for j in 0..nc {
        let x: Lane = std::array::from_fn(|l| u[j][l] + h * rk.v3[j][l]);
        let y: Lane = std::array::from_fn(|l| v[j][l] + h * rk.a3[j][l]);
        rk.ut[j] = x;
        rk.v4[j] = y;
    }
    for &e in hydraulic {
        for l in 0..LANES {
            rk.pt[e][l] = pr[e][l] + h * rk.r3[e][l];
        }
    }
    K::rhs(
        b,
        cams[2],
        &rk.ut,
        &rk.v4,
        &rk.pt,
        &mut rk.a4,
        &mut rk.force,
        &mut rk.defl,
        &mut rk.r4,
    );
    compare(pattern0, contacts, rk, &mut switched);
    switched
}

/// The RK4 update of (u, v, pr) from the stages in `rk`; returns the lanes whose state
/// left its bounds.
#[inline(always)]
#[allow(clippy::too_many_arguments)]
fn update(
    u: &mut Rows,
    v: &mut Rows,
    pr: &mut [Lane],
    a1: &Rows,
    r1: &[Lane],
    hydraulic: &[usize],
    bound: &[f64],
    h: f64,
    rk: &Stages,
) -> [bool; LANES] {
    let sixth = h / 6.0;
    let mut bad = [false; LANES];
    for (j, &bound) in bound.iter().enumerate() {
        let (uj, vj) = (u[j], v[j]);
        let un: Lane = std::array::from_fn(|l| {
            uj[l] + sixth * (vj[l] + 2.0 * rk.v2[j][l] + 2.0 * rk.v3[j][l] + rk.v4[j][l])
        });
        let vn: Lane = std::array::from_fn(|l| {
            vj[l] + sixth * (a1[j][l] + 2.0 * rk.a2[j][l] + 2.0 * rk.a3[j][l] + rk.a4[j][l])
        });
        u[j] = un;
        v[j] = vn;
        for l in 0..LANES {
            // `&`, not `&&`: no branch, so the loop stays vectorised (NaN compares false).
            bad[l] |= !((un[l].abs() < bound) & (vn[l].abs() < DIVERGED_RATE));
        }
    }
    for &e in hydraulic {
        for l in 0..LANES {
            pr[e][l] += sixth * (r1[e][l] + 2.0 * rk.r2[e][l] + 2.0 * rk.r3[e][l] + rk.r4[e][l]);
            bad[l] |= pr[e][l].is_nan() | (pr[e][l].abs() >= DIVERGED_PRESSURE);
        }
    }
    bad
}

/// The compiled copy of the hot loop a run uses. Every copy performs the same IEEE
/// operations in the same order (no fused multiply-add), so they give the same bits; the
/// choice is speed only.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum SimdPath {
    /// AVX-512F (x86-64).
    Avx512,
    /// AVX2 (x86-64).
    Avx2,
    /// The target's baseline instructions (SSE2 on x86-64).
    Baseline,
}

impl SimdPath {
    /// Name as printed in the device line and accepted by `VALVETOL_CPU_PATH`.
    pub fn name(self) -> &'static str {
        match self {
            SimdPath::Avx512 => "AVX-512",
            SimdPath::Avx2 => "AVX2",
            SimdPath::Baseline => "baseline",
        }
    }

    /// Whether this machine can run the path.
    pub fn available(self) -> bool {
        match self {
            SimdPath::Baseline => true,
            #[cfg(target_arch = "x86_64")]
            SimdPath::Avx512 => std::is_x86_feature_detected!("avx512f"),
            #[cfg(target_arch = "x86_64")]
            SimdPath::Avx2 => std::is_x86_feature_detected!("avx2"),
            #[cfg(not(target_arch = "x86_64"))]
            _ => false,
        }
    }

    /// The path runs use: the best available one, or the one named by the environment
    /// variable `VALVETOL_CPU_PATH` (`avx512`, `avx2` or `baseline`; for measuring and for
    /// the test that the paths agree bit for bit). A named path this machine cannot run,
    /// or an unknown name, falls back to the best one.
    pub fn selected() -> SimdPath {
        static SELECTED: std::sync::OnceLock<SimdPath> = std::sync::OnceLock::new();
        *SELECTED.get_or_init(|| {
            let named = std::env::var("VALVETOL_CPU_PATH").ok().and_then(|v| {
                match v
                    .trim()
                    .to_ascii_lowercase()
                    .replace(['-', '_'], "")
                    .as_str()
                {
                    "avx512" => Some(SimdPath::Avx512),
                    "avx2" => Some(SimdPath::Avx2),
                    "baseline" | "scalar" | "sse2" => Some(SimdPath::Baseline),
                    _ => None,
                }
            });
            match named {
                Some(p) if p.available() => p,
                _ => [SimdPath::Avx512, SimdPath::Avx2, SimdPath::Baseline]
                    .into_iter()
                    .find(|p| p.available())
                    .unwrap_or(SimdPath::Baseline),
            }
        })
    }
}

fn run_dispatch(
    nets: &[&Network],
    errors: &[CamErrors],
    initial_u: &[&[f64]],
    initial_pressure: Option<&[&[f64]]>,
    exc: &Excitation,
    layout: &MetricLayout,
    rec: &mut [Recording],
) -> Vec<(Status, Vec<f64>)> {
    #[cfg(target_arch = "x86_64")]
    {
        match SimdPath::selected() {
            SimdPath::Avx512 => {
                // SAFETY: selected only where the CPU reports AVX-512F, the only feature
                // the function enables.
                return unsafe {
                    run_avx512(nets, errors, initial_u, initial_pressure, exc, layout, rec)
                };
            }
            SimdPath::Avx2 => {
                // SAFETY: selected only where the CPU reports AVX2, the only feature the
                // function enables.
                return unsafe {
                    run_avx2(nets, errors, initial_u, initial_pressure, exc, layout, rec)
                };
            }
            SimdPath::Baseline => {}
        }
    }
    run_body::<BaselineKernel>(nets, errors, initial_u, initial_pressure, exc, layout, rec)
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx512f")]
#[allow(clippy::too_many_arguments)]
unsafe fn run_avx512(
    nets: &[&Network],
    errors: &[CamErrors],
    initial_u: &[&[f64]],
    initial_pressure: Option<&[&[f64]]>,
    exc: &Excitation,
    layout: &MetricLayout,
    rec: &mut [Recording],
) -> Vec<(Status, Vec<f64>)> {
    run_body::<Avx512Kernel>(nets, errors, initial_u, initial_pressure, exc, layout, rec)
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
#[allow(clippy::too_many_arguments)]
unsafe fn run_avx2(
    nets: &[&Network],
    errors: &[CamErrors],
    initial_u: &[&[f64]],
    initial_pressure: Option<&[&[f64]]>,
    exc: &Excitation,
    layout: &MetricLayout,
    rec: &mut [Recording],
) -> Vec<(Status, Vec<f64>)> {
    run_body::<Avx2Kernel>(nets, errors, initial_u, initial_pressure, exc, layout, rec)
}

#[inline(always)]
#[allow(clippy::too_many_arguments)]
fn run_body<K: Kernel>(
    nets: &[&Network],
    errors: &[CamErrors],
    initial_u: &[&[f64]],
    initial_pressure: Option<&[&[f64]]>,
    exc: &Excitation,
    layout: &MetricLayout,
    rec: &mut [Recording],
) -> Vec<(Status, Vec<f64>)> {
    let count = nets.len().min(LANES);
    assert!(
        count > 0 && errors.len() >= count && initial_u.len() >= count,
        "integrate_block needs 1..=LANES variants"
    );
    // Pad a partial block with copies of its last variant; their results are dropped.
    let pick = |l: usize| l.min(count - 1);
    let lane_nets: [&Network; LANES] = std::array::from_fn(|l| nets[pick(l)]);
    let lane_errors: [CamErrors; LANES] = std::array::from_fn(|l| errors[pick(l)]);
    let block = Block::new(&lane_nets, lane_errors);
    let nc = block.coordinates;
    let ne = block.elements.len();
    let net = lane_nets[0];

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
            lanes(|l| g(l).contact_modulus / (std::f64::consts::PI * g(l).width)),
            lanes(|l| {
                if g(l).roller_radius > 0.0 {
                    1.0 / g(l).roller_radius
                } else {
                    0.0
                }
            }),
        )
    });
    let plan = &exc.plan;
    let mplan = MetricPlan {
        layout,
        valve: net.valve,
        valve_lash: lanes(|l| lane_nets[l].valve_lash),
        event_threshold: lanes(|l| crate::integrate::event_threshold(lane_nets[l], exc)),
        kinematic_lift_max: {
            let extremes = crate::integrate::lift_extremes(exc);
            lanes(|l| crate::integrate::kinematic_lift_max_of(lane_nets[l], extremes))
        },
        measured_revolutions: f64::from(plan.revolutions - plan.settling_revolutions),
        step: plan.step,
        hertz,
    };

    let (omega, n) = (plan.omega, exc.profile_order);
    let h = plan.step;
    let spr = plan.steps_per_revolution;
    let step_angle = plan.step_angle();
    let step_angle_deg = step_angle.to_degrees();

    let mut u = [ZERO; MAX_COORDINATES];
    let mut v = [ZERO; MAX_COORDINATES];
    // Every variant starts at rest in its static equilibrium: absolute velocities
    // q̇ = v + κ·ḣ are zero, so the deviation velocities are −κ·ḣ of the lane's own cam
    // (its eccentricity and profile error move the lift on the base circle too).
    let start = cam_lanes(&exc.points[0], &block.errors, omega, n);
    for l in 0..LANES {
        for j in 0..nc {
            u[j][l] = initial_u[pick(l)].get(j).copied().unwrap_or(0.0);
            v[j][l] = -block.kappa[j][l] * start.rate[l];
        }
    }
    let mut a1 = [ZERO; MAX_COORDINATES];
    let mut rk = Stages::new(ne);
    let mut us = [ZERO; MAX_COORDINATES];
    let mut vs = [ZERO; MAX_COORDINATES];
    let mut sa1 = [ZERO; MAX_COORDINATES];
    let mut force = vec![ZERO; ne];
    let mut defl = vec![ZERO; ne];
    let mut diverged = [false; LANES];
    let mut divergence: [(usize, Option<usize>); LANES] = [(0, None); LANES];
    // Hydraulic chamber pressures (Pa), one slot per element, used only at the hydraulic
    // elements; they start at their static value, the supply pressure, unless given.
    let hydraulic: Vec<usize> = (0..ne)
        .filter(|&e| matches!(block.elements[e].law, BlockLaw::Hydraulic { .. }))
        .collect();
    let mut pr = vec![ZERO; ne];
    for (k, &e) in hydraulic.iter().enumerate() {
        if let BlockLaw::Hydraulic(law::Hydraulic {
            supply_pressure: Lanes(supply),
            ..
        }) = &block.elements[e].law
        {
            for l in 0..LANES {
                pr[e][l] = match initial_pressure {
                    Some(p) => p[pick(l)].get(k).copied().unwrap_or(supply[l]),
                    None => supply[l],
                };
            }
        }
    }
    let mut r1 = vec![ZERO; ne];
    let mut ps = vec![ZERO; ne];
    let mut sr1 = vec![ZERO; ne];
    // Contacts that some lane cannot integrate stably at this step once closed
    // ([`crate::integrate::closed_contact_omega_step`]), with those lanes.
    let unstable: Vec<(usize, [bool; LANES])> = (0..ne)
        .filter_map(|e| {
            let mask = std::array::from_fn(|l| {
                crate::integrate::closed_contact_omega_step(lane_nets[l], e, h)
                    > crate::integrate::RK4_STABILITY_LIMIT
            });
            mask.iter().any(|m| *m).then_some((e, mask))
        })
        .collect();
    // The contact elements whose switching makes a step take substeps.
    let contacts: Vec<usize> = (0..ne)
        .filter(|&e| matches!(block.elements[e].law, BlockLaw::Contact { .. }))
        .collect();
    let mut acc = Accumulators::new(
        layout.contacts.len(),
        layout.hydraulics.len(),
        layout.orders,
    );
    let mut orders_cs = vec![(0.0, 0.0); layout.orders];
    // Every lane's own cam lift at the previous sample (event-window crossings).
    let mut lift_prev = ZERO;
    // Seed 001: rotation and camshaft-drive metrics ([rotation] or [camshaft_drive]).
    let mut rotation_acc = crate::integrate::rotation::RotationAccumulators::for_lanes(&lane_nets);
    let rotation_lanes: Vec<&crate::integrate::rotation::FrictionLanes> = layout
        .rotation
        .iter()
        .flat_map(|r| r.friction.iter())
        .filter_map(|&e| match &block.elements[e].law {
            BlockLaw::Friction(fr) => Some(fr),
            _ => None,
        })
        .collect();

    let total = plan.total_steps();
    let settle = plan.settling_steps();
    for step in 0..total {
        let [p0, p1, p2] = exc.step_points(step);
        let c0 = cam_lanes(p0, &block.errors, omega, n);
        let c1 = cam_lanes(p1, &block.errors, omega, n);
        let c2 = cam_lanes(p2, &block.errors, omega, n);
        if step == 0 {
            lift_prev = c0.lift;
        }

        K::rhs(
            &block, &c0, &u, &v, &pr, &mut a1, &mut force, &mut defl, &mut r1,
        );
        for (e, mask) in &unstable {
            for l in 0..LANES {
                if mask[l] && !diverged[l] && force[*e][l] > 0.0 {
                    diverged[l] = true;
                    divergence[l] = (step, Some(crate::integrate::UNSTABLE_CONTACT_STATE + e));
                }
            }
        }
        if step >= settle {
            if step > settle && step % spr == 0 {
                acc.end_revolution();
            }
            // Orders k = 1..K of the cam angle, by recurrence from cos θ, sin θ (shared by all lanes).
            let (c, s) = (p0.cos_theta, p0.sin_theta);
            let (mut ck, mut sk) = (1.0f64, 0.0f64);
            for o in orders_cs.iter_mut() {
                let next_c = ck * c - sk * s;
                let next_s = sk * c + ck * s;
                ck = next_c;
                sk = next_s;
                *o = (ck, sk);
            }
            accumulate(
                &mplan,
                &mut acc,
                &block,
                p0,
                &c0,
                &u,
                &v,
                &a1,
                &force,
                &defl,
                &pr,
                step_angle_deg,
                &orders_cs,
                &lift_prev,
            );
            if let Some(slots) = &layout.rotation {
                rotation_acc.sample(
                    slots,
                    &rotation_lanes,
                    &defl,
                    &crate::integrate::rotation::RotationSample {
                        u: &u,
                        v: &v,
                        kappa: &block.kappa,
                        force: &force,
                        lift: &c0.lift,
                        rate: &c0.rate,
                        cos_pressure: &c0.proj[1],
                        omega,
                    },
                );
            }
            // Recording `l` follows lane `l` (a lane recorded reads only its own state).
            for (l, r) in rec.iter_mut().enumerate().take(count) {
                let every = r.every.max(1);
                if (step - settle).is_multiple_of(every) {
                    let m = (step - settle) as f64;
                    r.time.push(m * h);
                    r.cam_angle_deg.push(m * step_angle_deg);
                    r.cam_lift.push(c0.lift[l]);
                    r.position.push(
                        (0..nc)
                            .map(|j| u[j][l] + block.kappa[j][l] * c0.lift[l])
                            .collect(),
                    );
                    r.velocity.push(
                        (0..nc)
                            .map(|j| v[j][l] + block.kappa[j][l] * c0.rate[l])
                            .collect(),
                    );
                    r.acceleration.push(
                        (0..nc)
                            .map(|j| a1[j][l] + block.kappa[j][l] * c0.accel[l])
                            .collect(),
                    );
                    r.force.push(force.iter().map(|f| f[l]).collect());
                    r.pressure
                        .push(hydraulic.iter().map(|&e| pr[e][l]).collect());
                }
            }
        }
        lift_prev = c0.lift;
        // RK4 over the step; where a contact switched inside it (the contact pattern of
        // the stages differs from the step start's), that lane's step is integrated again
        // as SUBSTEPS substeps from the same start ([`plan::SUBSTEPS`]). The choice is
        // per lane, from the lane's own state only, so results do not depend on the
        // block a variant shares.
        let pattern0 = contact_pattern(&contacts, &force);
        let switched = stages::<K>(
            &block,
            [&c0, &c1, &c2],
            h,
            &u,
            &v,
            &pr,
            &a1,
            &r1,
            &hydraulic,
            &contacts,
            Some(&pattern0),
            &mut rk,
        );
        let refine = switched.iter().any(|s| *s);
        if refine {
            us[..nc].copy_from_slice(&u[..nc]);
            vs[..nc].copy_from_slice(&v[..nc]);
            for &e in &hydraulic {
                ps[e] = pr[e];
            }
        }
        let mut bad = update(
            &mut u,
            &mut v,
            &mut pr,
            &a1,
            &r1,
            &hydraulic,
            &block.deviation_bound,
            h,
            &rk,
        );
        if refine {
            // A lane that takes the substeps is judged by their states, not the trial's.
            for l in 0..LANES {
                bad[l] &= !switched[l];
            }
            let hs = h / SUBSTEPS as f64;
            for i in 0..SUBSTEPS {
                let q = exc.substep_points(step, i);
                let d0 = if i == 0 {
                    c0
                } else {
                    cam_lanes(q[0], &block.errors, omega, n)
                };
                let d1 = cam_lanes(q[1], &block.errors, omega, n);
                let d2 = if i + 1 == SUBSTEPS {
                    c2
                } else {
                    cam_lanes(q[2], &block.errors, omega, n)
                };
                // The first substep starts at the step's start: its stage 1 is the step's.
                if i > 0 {
                    K::rhs(
                        &block,
                        &d0,
                        &us,
                        &vs,
                        &ps,
                        &mut sa1,
                        &mut rk.force,
                        &mut rk.defl,
                        &mut sr1,
                    );
                }
                let (sa, sr) = if i == 0 {
                    (&a1, &r1[..])
                } else {
                    (&sa1, &sr1[..])
                };
                stages::<K>(
                    &block,
                    [&d0, &d1, &d2],
                    hs,
                    &us,
                    &vs,
                    &ps,
                    sa,
                    sr,
                    &hydraulic,
                    &contacts,
                    None,
                    &mut rk,
                );
                let sub_bad = update(
                    &mut us,
                    &mut vs,
                    &mut ps,
                    sa,
                    sr,
                    &hydraulic,
                    &block.deviation_bound,
                    hs,
                    &rk,
                );
                for l in 0..LANES {
                    bad[l] |= switched[l] & sub_bad[l];
                }
            }
            for l in 0..LANES {
                if switched[l] {
                    for j in 0..nc {
                        u[j][l] = us[j][l];
                        v[j][l] = vs[j][l];
                    }
                    for &e in &hydraulic {
                        pr[e][l] = ps[e][l];
                    }
                }
            }
        }
        if bad.iter().any(|b| *b) {
            for l in 0..LANES {
                if bad[l] {
                    if !diverged[l] {
                        // Which state left its bounds first, for the row's status_detail.
                        let state = (0..nc)
                            .find(|&j| {
                                !((u[j][l].abs() < block.deviation_bound[j])
                                    & (v[j][l].abs() < DIVERGED_RATE))
                            })
                            .or_else(|| {
                                hydraulic
                                    .iter()
                                    .position(|&e| {
                                        pr[e][l].is_nan() | (pr[e][l].abs() >= DIVERGED_PRESSURE)
                                    })
                                    .map(|k| nc + k)
                            });
                        divergence[l] = (step, state);
                    }
                    diverged[l] = true;
                    // Park the lane at rest so it costs nothing and poisons nothing.
                    for j in 0..nc {
                        u[j][l] = 0.0;
                        v[j][l] = 0.0;
                    }
                    for &e in &hydraulic {
                        pr[e][l] = 0.0;
                    }
                }
            }
        }
    }
    acc.end_revolution();
    (0..count)
        .map(|l| {
            if diverged[l] {
                let (step, state) = divergence[l];
                (
                    Status::Diverged,
                    crate::integrate::diverged_metrics(layout.len(), step, state),
                )
            } else {
                let rotation = layout.rotation.as_ref().map(|slots| {
                    rotation_acc.finish(slots, &u, l, mplan.measured_revolutions, plan.camshaft_rpm)
                });
                (Status::Ok, finish(&mplan, &acc, l, rotation))
            }
        })
        .collect()
}
