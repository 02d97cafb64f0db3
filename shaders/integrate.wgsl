// valvetol — the GPU integrator: fixed-step RK4 of one variant at one speed per
// invocation, over the network element table, with the metrics accumulated on the fly.
// Stepping and measuring are apart, as on the CPU (cpu.rs `Stepper`, cpu/measure.rs
// `Measurer`): `rhs` only computes accelerations and leaves each element's force,
// deflection and friction power in per-invocation arrays; `measure_stage` reads them
// after the measured stage's `rhs` and does all the metric work.
//
// It is the WGSL twin of src/integrate/cpu.rs (the f64 reference): same deviation
// coordinates u = q − κ·h, same element laws, same metric definitions. It knows nothing
// of topologies: the element table (ElementShape, shared by every lane; ElementParams,
// one per element and lane) describes any network.
//
// Every struct below is mirrored by a #[repr(C)] struct in src/integrate/gpu/layout.rs
// (scalar members only, so the two layouts are the obvious ones); tests check sizes and
// offsets against naga's reflection of this file.
//
// Per-lane arrays are stored element-major / coordinate-major with the lane index
// innermost ([i * lanes + lane]) so neighbouring invocations read neighbouring words.
//
// One dispatch advances every lane by at most `chunk_steps` steps; the state lives in
// storage buffers between dispatches. Lavapipe silently ends any invocation's loops after
// 65 535 iterations in total (WGPU.md; measured here: the count is every execution of a
// loop header, i.e. trips + 1 per loop entered), so the host sizes `chunk_steps` from what
// one step costs (gpu::loop_iterations_per_step — keep it in step with the loops below)
// and checks the per-lane step counter afterwards.

const MAX_COORDINATES: u32 = 16u;
const MAX_CHAMBERS: u32 = 4u;
// Element forces kept for the friction laws' normal forces (gpu/layout.rs
// SHADER_MAX_ELEMENTS; a network with friction or drive metrics has at most this many).
const MAX_ELEMENTS: u32 = 64u;
const NONE: u32 = 0xffffffffu;

const LAW_SPRING: u32 = 0u;
const LAW_GAS: u32 = 2u;
const LAW_HYDRAULIC: u32 = 3u;
const LAW_FRICTION: u32 = 4u;

const POWER_ONE: u32 = 0u;
const POWER_THREE_HALVES: u32 = 1u;
const POWER_TWO: u32 = 2u;

const FLAG_HERTZ: u32 = 1u;
const FLAG_SEAT: u32 = 2u;
const FLAG_SPRING: u32 = 4u;
// Friction and camshaft drive (seed 001; gpu/layout.rs FLAG_*): a friction element the
// cam surface slides under; a contact whose force has a lever about the camshaft (its
// lift coefficient in k7), with its lift projected by cos α; the lobe contact whose
// [camshaft_drive] friction the torque counts.
const FLAG_CAM_FRICTION: u32 = 8u;
const FLAG_CAM_LEVER: u32 = 16u;
const FLAG_LIFT_COS: u32 = 32u;

// Same divergence bounds as the CPU reference (the deviation's bound is per coordinate,
// CoordParams::deviation_bound: a metre, or 1e5 rad for a rotation).
const DIVERGED_RATE: f32 = 1.0e4;
const DIVERGED_PRESSURE: f32 = 1.0e9;
// cpu::BOUNCE_LIFT, m.
const BOUNCE_LIFT: f32 = 10e-6;
// cpu::SEATING_WINDOW_DEG, deg.
const SEATING_WINDOW_DEG: f32 = 10.0;
// Substeps of a step in which a contact switches (plan.rs `SUBSTEPS`); the excitation
// table holds 2·SUBSTEPS points a step.
const SUBSTEPS: u32 = 4u;

struct Params {
    lanes: u32,
    coords: u32,
    elements: u32,
    contacts: u32,
    orders: u32,
    steps_per_rev: u32,
    settle_steps: u32,
    total_steps: u32,
    chunk_steps: u32,
    valve: u32,
    compensated: u32,
    chambers: u32,
    h: f32,
    omega: f32,
    profile_order: f32,
    step_angle_deg: f32,
}

struct ElementShape {
    coord0: u32,
    coord1: u32,
    coord2: u32,
    coord3: u32,
    proj0: u32,
    proj1: u32,
    proj2: u32,
    proj3: u32,
    law: u32,
    power: u32,
    exponent: f32,
    contact_slot: u32,
    flags: u32,
    chamber: u32,
    source: u32,
    axial: u32,
}

// Spring: k0 preload, k1 stiffness, k2 damping.
// Contact: k0 linear, k1 quadratic, k2 hertz, k3 penetration damping,
//          k4 separation damping, k5 1/damping depth.
// Gas: k0 area (the force is k0 × the table's gas_pressure, whatever the deflection).
// Hydraulic: k0 plunger spring preload, k1 plunger area, k2 chamber volume V0, k3 bulk
//          modulus, k4 supply pressure, k5 check-valve coefficient C_d·S·sqrt(2/ρ),
//          k6 laminar-transition pressure, k7 leakage conductance.
// Friction (seed 001): k0 normal force per newton of element `source`'s force, k1 μ_s,
//          k2 μ_d, k3 static transition slip v_s, k4 cam base radius (FLAG_CAM_FRICTION),
//          k5 b²/12 of the cam width, k6 normal force added whatever the source's (N).
//          Contact with FLAG_CAM_LEVER: k7 lift coefficient.
struct ElementParams {
    c0: f32,
    c1: f32,
    c2: f32,
    c3: f32,
    e_one: f32,
    e_cos: f32,
    e_sin: f32,
    gap: f32,
    k0: f32,
    k1: f32,
    k2: f32,
    k3: f32,
    k4: f32,
    k5: f32,
    k6: f32,
    k7: f32,
}

struct CoordParams {
    inv_mass: f32,
    kappa: f32,
    deviation_bound: f32,
}

struct LaneParams {
    ecc_sin: f32,
    ecc_cos: f32,
    prof_sin: f32,
    prof_cos: f32,
    valve_lash: f32,
    hertz_k: f32,
    inv_roller: f32,
    event_threshold: f32,
    kinematic_lift_max: f32,
    pad0: f32,
    pad1: f32,
    pad2: f32,
}

struct ExcitationPoint {
    lift: f32,
    lift_rate: f32,
    lift_accel: f32,
    cos_pressure: f32,
    sin_pressure: f32,
    inv_pitch_radius: f32,
    cam_radius: f32,
    sin_theta: f32,
    cos_theta: f32,
    sin_n_theta: f32,
    cos_n_theta: f32,
    after_peak: f32,
    gas_pressure: f32,
}

// One coordinate's state; a chamber's pressure uses u (Pa) and u_lo (its compensation),
// in the slots after the coordinates' ([(coords + chamber) * lanes + lane]).
struct CoordState {
    u: f32,
    v: f32,
    u_lo: f32,
    v_lo: f32,
}

struct LaneAcc {
    stress_max: f32,
    revs_seated: f32,
    seat_seated: f32,
    seat_closed_prev: f32,
    seating_velocity: f32,
    bounce_rev: f32,
    bounce_max: f32,
    bounce_height: f32,
    seat_f_max: f32,
    spring_f_max: f32,
    a_peak: f32,
    a_sq: f32,
    dev_max: f32,
    v_max: f32,
    diverged: f32,
    step: u32,
    seat_impact_max: f32,
    since_seated_deg: f32,
    seat_d_prev: f32,
    valve_v_prev: f32,
    valve_a_prev: f32,
    lift_max: f32,
    accel_prev: f32,
    accel_prev2: f32,
    seat_f_prev: f32,
    seat_f_prev2: f32,
    pad0: f32,
    pad1: f32,
}

struct ContactAcc {
    loss: f32,
    dur_rev: f32,
    dur_max: f32,
    cnt_rev: f32,
    cnt_max: f32,
    in_loss: f32,
    gap_max: f32,
    f_max: f32,
    f_min: f32,
    p_max: f32,
    p_min: f32,
    d_prev: f32,
    f_prev: f32,
    f_prev2: f32,
    pad0: f32,
    pad1: f32,
}

struct OrderAcc {
    c: f32,
    s: f32,
}

// One lane's rotation and camshaft-drive block (gpu/layout.rs RotationAcc): the host
// writes the first seven members, the shader the accumulators.
struct RotationAcc {
    enabled: u32,
    tappet: u32,
    valve: u32,
    cam_contact: u32,
    drive_friction: f32,
    base_radius: f32,
    roller_radius: f32,
    started: f32,
    tappet_start: f32,
    valve_start: f32,
    tappet_end: f32,
    valve_end: f32,
    torque_max: f32,
    torque_min: f32,
    torque_sum: f32,
    torque_lo: f32,
    cam_power_sum: f32,
    cam_power_lo: f32,
    power_sum: f32,
    power_lo: f32,
    closing_contact: u32,
    closing_centre: f32,
    closing_pad_radius: f32,
    closing_lift_ratio: f32,
}

@group(0) @binding(0) var<uniform> params: Params;
@group(0) @binding(1) var<storage, read> shapes: array<ElementShape>;
@group(0) @binding(2) var<storage, read> excitation: array<ExcitationPoint>;
@group(0) @binding(3) var<storage, read> lane_params: array<LaneParams>;
@group(0) @binding(4) var<storage, read> coord_params: array<CoordParams>;
@group(0) @binding(5) var<storage, read> element_params: array<ElementParams>;
@group(0) @binding(6) var<storage, read_write> coord_state: array<CoordState>;
@group(0) @binding(7) var<storage, read_write> lane_acc: array<LaneAcc>;
@group(0) @binding(8) var<storage, read_write> contact_acc: array<ContactAcc>;
@group(0) @binding(9) var<storage, read_write> order_acc: array<OrderAcc>;
@group(0) @binding(10) var<storage, read_write> rotation_acc: array<RotationAcc>;

// Per-invocation working state.
var<private> u: array<f32, MAX_COORDINATES>;   // deviation at the step start
var<private> v: array<f32, MAX_COORDINATES>;
var<private> u_lo: array<f32, MAX_COORDINATES>; // compensation (Kahan) of u, v
var<private> v_lo: array<f32, MAX_COORDINATES>;
var<private> ut: array<f32, MAX_COORDINATES>;  // stage input
var<private> vt: array<f32, MAX_COORDINATES>;
var<private> a: array<f32, MAX_COORDINATES>;   // stage output: deviation acceleration
var<private> su: array<f32, MAX_COORDINATES>;  // RK4 weighted sums
var<private> sv: array<f32, MAX_COORDINATES>;
var<private> inv_mass: array<f32, MAX_COORDINATES>;
var<private> kappa: array<f32, MAX_COORDINATES>;
var<private> deviation_bound: array<f32, MAX_COORDINATES>;
// Chamber pressures of the hydraulic elements (Pa, gauge), a first-order state each:
// at the step start, its compensation, stage input, stage rate, RK4 weighted sum.
var<private> pr: array<f32, MAX_CHAMBERS>;
var<private> pr_lo: array<f32, MAX_CHAMBERS>;
var<private> prt: array<f32, MAX_CHAMBERS>;
var<private> prate: array<f32, MAX_CHAMBERS>;
var<private> pr_sum: array<f32, MAX_CHAMBERS>;
var<private> acc: LaneAcc;
// The seat's force and deflection of the measured stage, kept by `element_metrics` for
// `seat_metrics`, which needs the valve's acceleration and so runs after `rhs`.
var<private> has_seat: bool;
// Peaks are interpolated between samples from the third measured sample on.
var<private> interpolate_peaks: bool;
var<private> seat_f: f32;
var<private> seat_d: f32;
var<private> lp: LaneParams;
var<private> lane_id: u32;
// Which contact elements carry force in the latest `rhs` (bit e mod 32 for element e;
// cpu.rs `contact_pattern`).
var<private> pattern: u32;
// The lane's own lift at the previous sample was above its event threshold, and where
// inside the step since then the lift crossed it (cpu.rs `accumulate`).
var<private> was_on_event: bool;
// A contact marked beyond the step's stability limit (k6) carried force in `rhs`.
var<private> unstable_contact: bool;
var<private> window_fraction: f32;
// Element forces, deflections and friction powers N·g·|S|² of the latest `rhs` (the
// friction normal forces, and what `measure_stage` reads; elements past MAX_ELEMENTS
// keep none, and the host refuses a network that would measure one), the latest
// `force_friction`'s power, and the lane's rotation block with the measured stage's
// torque and friction powers.
var<private> ef: array<f32, MAX_ELEMENTS>;
var<private> ed: array<f32, MAX_ELEMENTS>;
var<private> ep: array<f32, MAX_ELEMENTS>;
var<private> friction_power: f32;
var<private> rot: RotationAcc;
var<private> rot_torque: f32;
var<private> rot_power: f32;
var<private> rot_cam_power: f32;

struct Cam {
    lift: f32,
    rate: f32,
    accel: f32,
    cos_p: f32,
    sin_p: f32,
    radius: f32,
    gas: f32,
}

// LaneCam::at (plan.rs): nominal table point plus the lane's cam-error sinusoids.
fn lane_cam(p: ExcitationPoint) -> Cam {
    let n = params.profile_order;
    let w = params.omega;
    let ecc = lp.ecc_sin * p.sin_theta + lp.ecc_cos * p.cos_theta;
    let ecc_d = lp.ecc_sin * p.cos_theta - lp.ecc_cos * p.sin_theta;
    let prof = lp.prof_sin * p.sin_n_theta + lp.prof_cos * p.cos_n_theta;
    let prof_d = n * (lp.prof_sin * p.cos_n_theta - lp.prof_cos * p.sin_n_theta);
    let d_alpha = (prof_d - ecc_d) * p.inv_pitch_radius;
    var c: Cam;
    c.lift = p.lift + ecc + prof;
    c.rate = p.lift_rate + w * (ecc_d + prof_d);
    c.accel = p.lift_accel - w * w * (ecc + n * n * prof);
    c.cos_p = p.cos_pressure - p.sin_pressure * d_alpha;
    c.sin_p = p.sin_pressure + p.cos_pressure * d_alpha;
    c.radius = p.cam_radius + (1.0 - n * n) * prof;
    c.gas = p.gas_pressure;
    return c;
}

fn projection(which: u32, cam: Cam) -> f32 {
    if which == 1u {
        return cam.cos_p;
    }
    if which == 2u {
        return cam.sin_p;
    }
    return 1.0;
}

fn is_finite(x: f32) -> bool {
    return (bitcast<u32>(x) & 0x7f800000u) != 0x7f800000u;
}

// Per-contact metrics (cpu.rs `accumulate`, first loop).
fn contact_metrics(slot: u32, f: f32, d: f32, on_event: bool) {
    let i = slot * params.lanes + lane_id;
    var c = contact_acc[i];
    let f_before = c.f_prev2;
    let f0 = c.f_prev;
    c.f_max = max(c.f_max, f);
    if interpolate_peaks {
        c.f_max = max(c.f_max, peak_between(f_before, f0, f));
    }
    c.f_prev2 = f0;
    c.f_prev = f;
    if on_event {
        let open = f <= 0.0;
        let was_open = c.in_loss == 1.0;
        c.f_min = min(c.f_min, f);
        var share = 0.0;
        if was_on_event {
            share = open_share(was_open, open, c.d_prev, d, f_before, f0);
        } else if open {
            share = 1.0 - window_fraction;
        }
        c.dur_rev += share * params.step_angle_deg;
        if open {
            c.loss = 1.0;
            if !was_open {
                c.cnt_rev += 1.0;
            }
            c.gap_max = max(c.gap_max, -d);
        }
        c.in_loss = select(0.0, 1.0, open);
    } else {
        if c.in_loss == 1.0 {
            c.dur_rev += window_fraction * params.step_angle_deg;
        }
        c.in_loss = 0.0;
    }
    c.d_prev = d;
    contact_acc[i] = c;
}

// metrics.rs `crossing_fraction`: where a deflection going from d0 to d1 over a step
// crosses zero, as a fraction of the step; 0.5 when the samples do not straddle zero.
fn crossing_fraction(d0: f32, d1: f32) -> f32 {
    if (d0 > 0.0) != (d1 > 0.0) && d0 != d1 {
        return clamp(d0 / (d0 - d1), 0.0, 1.0);
    }
    return 0.5;
}

// metrics.rs `peak_between`: the largest |y| near y1 of the parabola through three
// equally spaced samples where y1 is a local extremum, else |y1|.
fn peak_between(y0: f32, y1: f32, y2: f32) -> f32 {
    let curvature = y0 - 2.0 * y1 + y2;
    let maximum = y1 >= y0 && y1 >= y2 && curvature < 0.0;
    let minimum = y1 <= y0 && y1 <= y2 && curvature > 0.0;
    if maximum || minimum {
        let d = y2 - y0;
        return abs(y1 - d * d / (8.0 * curvature));
    }
    return abs(y1);
}

// metrics.rs `release_fraction`: where a contact force released by its damping reaches
// zero after the sample of force f0, extrapolated from f_before and f0.
fn release_fraction(f_before: f32, f0: f32) -> f32 {
    if f_before > f0 && f0 > 0.0 {
        return min(f0 / (f_before - f0), 1.0);
    }
    return 0.5;
}

// metrics.rs `open_share`: the share of the step a contact spent open.
fn open_share(was_open: bool, open: bool, d0: f32, d1: f32, f_before: f32, f0: f32) -> f32 {
    if was_open && open {
        return 1.0;
    }
    if !was_open && !open {
        return 0.0;
    }
    if was_open {
        return crossing_fraction(d0, d1);
    }
    if d0 > 0.0 && d1 > 0.0 {
        return 1.0 - release_fraction(f_before, f0);
    }
    return 1.0 - crossing_fraction(d0, d1);
}

// Seat metrics (cpu.rs `accumulate`, seat block) of the measured stage, after `rhs`:
// the seating impact is the first seat contact after the lift peak, located inside the
// step where the seat deflection crosses zero, its speed extrapolated from the pre-impact
// sample. A bounce is a re-opening by more than BOUNCE_LIFT after the impact; the count
// re-arms once the valve is back on its seat.
fn seat_metrics(cam: Cam, after_peak: bool) {
    let valve = valve_coordinate();
    let vel = vt[valve] + kappa[valve] * cam.rate;
    let av = a[valve] + kappa[valve] * cam.accel;
    let f = seat_f;
    let d = seat_d;
    var f_peak = f;
    if interpolate_peaks {
        f_peak = max(f, peak_between(acc.seat_f_prev2, acc.seat_f_prev, f));
    }
    acc.seat_f_prev2 = acc.seat_f_prev;
    acc.seat_f_prev = f;
    acc.seat_f_max = max(acc.seat_f_max, f_peak);
    let closed = d > 0.0;
    let lift_above_seat = -d;
    if acc.seat_seated == 0.0 {
        if after_peak && closed && acc.seat_d_prev <= 0.0 {
            let s = crossing_fraction(acc.seat_d_prev, d);
            let vel_impact = acc.valve_v_prev + acc.valve_a_prev * (s * params.h);
            acc.seating_velocity = max(acc.seating_velocity, abs(vel_impact));
            acc.seat_seated = 1.0;
            acc.seat_closed_prev = 1.0;
            acc.since_seated_deg = (1.0 - s) * params.step_angle_deg;
        }
    } else {
        if lift_above_seat > BOUNCE_LIFT && acc.seat_closed_prev == 1.0 {
            acc.bounce_rev += 1.0;
            acc.seat_closed_prev = 0.0;
        }
        if closed {
            acc.seat_closed_prev = 1.0;
        }
        acc.bounce_height = max(acc.bounce_height, lift_above_seat);
    }
    if acc.seat_seated == 1.0 && acc.since_seated_deg <= SEATING_WINDOW_DEG {
        // The seating force: the seat force in the window after the impact.
        acc.seat_impact_max = max(acc.seat_impact_max, f_peak);
        acc.since_seated_deg += params.step_angle_deg;
    }
    acc.seat_d_prev = d;
    acc.valve_v_prev = vel;
    acc.valve_a_prev = av;
}

// ---- Element laws: one function each, called by the generic element loop below and by
// the element code the host generates for one network (gpu/specialize.rs). They are the
// f32 twins of the laws in src/model/law.rs (the f64 reference both CPU paths evaluate);
// integrate::gpu::law_probe runs these very functions over a grid of states that open
// and close contacts and check valves and compares them with that reference.

fn force_spring(p: ElementParams, d: f32, dd: f32) -> f32 {
    return p.k0 + p.k1 * d + p.k2 * dd;
}

fn force_gas(p: ElementParams, cam: Cam) -> f32 {
    return p.k0 * cam.gas;
}

// One-sided contact: elastic part plus damping faded in over the damping depth, never
// pulling.
fn force_contact(p: ElementParams, d: f32, dd: f32, power: u32, exponent: f32) -> f32 {
    let x = max(d, 0.0);
    var xp: f32;
    if power == POWER_ONE {
        xp = x;
    } else if power == POWER_THREE_HALVES {
        xp = x * sqrt(x);
    } else if power == POWER_TWO {
        xp = x * x;
    } else {
        xp = select(0.0, pow(x, exponent), x > 0.0);
    }
    let elastic = p.k0 * x + p.k1 * x * x + p.k2 * xp;
    let st = min(x * p.k5, 1.0);
    let fade = st * st * (3.0 - 2.0 * st);
    let c = select(p.k4, p.k3, dd > 0.0);
    return select(0.0, max(elastic + c * fade * dd, 0.0), d > 0.0);
}

// model/law.rs Hydraulic (seed 004, eqs 14–16): the plunger pushes with its spring
// and the chamber's gauge pressure; the pressure rate, written to prate[ch], is
// β/V · (A·dδ/dt + Q_cv + Q_leak), V = V0 − A·δ held above 1 % of V0.
fn force_hydraulic(p: ElementParams, d: f32, dd: f32, ch: u32) -> f32 {
    let pc = prt[ch];
    let dp = p.k4 - pc;
    var q_cv = 0.0;
    if dp >= p.k6 {
        q_cv = p.k5 * sqrt(dp);
    } else if dp > 0.0 {
        // C¹ cubic below the laminar transition, as on the CPU.
        let sl = dp / p.k6;
        q_cv = p.k5 * sqrt(p.k6) * sl * sl * (5.0 - 3.0 * sl) * 0.5;
    }
    let q = p.k1 * dd + q_cv + p.k7 * dp;
    let vol = max(p.k2 - p.k1 * d, 0.01 * p.k2);
    prate[ch] = p.k3 / vol * q;
    return p.k0 + p.k1 * max(pc, 0.0);
}

// ---- specialize-free section: friction and rotation (seed 001), the twin of
// src/integrate/rotation.rs. Kept apart from the metric code above so each can change
// alone.

// model/law.rs `Friction::coefficient_per_slip`: μ(x)/x of the regularised Coulomb law,
// finite at x = 0 (integrate::gpu::law_probe holds the two together).
fn friction_per_slip(x: f32, mu_s: f32, mu_d: f32, v_s: f32) -> f32 {
    let v_d = 2.0 * v_s;
    if x <= v_s {
        let y = x / v_s;
        return mu_s * (3.0 - y * y) / (2.0 * v_s);
    }
    if x < v_d {
        let t = (x - v_s) / (v_d - v_s);
        return (mu_s + (mu_d - mu_s) * t * t * (3.0 - 2.0 * t)) / x;
    }
    return mu_d / x;
}

// model/law.rs `Friction`, as rotation.rs `FrictionLanes::evaluate` runs it: the force
// along the slip `dd` (+ the cam surface's ω(r_b + h) under FLAG_CAM_FRICTION), pressed
// by element `source`'s force; the slip across it is the axial coordinate's absolute
// speed, or for the cam contact the spin's ρ·φ̇ whose moment −ρ·N·g·w goes to the spin
// coordinate here. The dissipated power N·g·|S|² is left in `friction_power` for the
// measuring code (`friction_metrics`).
fn force_friction(p: ElementParams, source: u32, axial: u32, flags: u32, dd: f32, spin: u32,
                  cam: Cam) -> f32 {
    let n = p.k0 * abs(ef[source]) + p.k6;
    var sl = dd;
    var w = 0.0;
    if axial != NONE {
        w = vt[axial] + kappa[axial] * cam.rate;
    }
    let on_cam = (flags & FLAG_CAM_FRICTION) != 0u;
    var rho = 0.0;
    if on_cam {
        sl += params.omega * (p.k4 + cam.lift);
        let xc = cam.rate / params.omega;
        rho = sqrt(xc * xc + p.k5);
        w = rho * vt[spin];
    }
    let x2 = sl * sl + w * w;
    let ng = n * friction_per_slip(sqrt(x2), p.k1, p.k2, p.k3);
    if on_cam {
        a[spin] -= rho * ng * w;
    }
    let f = ng * sl;
    friction_power = ng * x2;
    return f;
}

// A friction element's part of the drive (rotation.rs `FrictionLanes::power` and the cam
// friction's moment in `RotationAccumulators::sample`): its dissipated power, and under
// FLAG_CAM_FRICTION the cam power and the moment F·(r_b + h), r_b = k4.
fn friction_metrics(base_radius: f32, flags: u32, f: f32, power: f32, cam: Cam) {
    rot_power += power;
    if (flags & FLAG_CAM_FRICTION) != 0u {
        rot_cam_power += power;
        rot_torque += f * (base_radius + cam.lift);
    }
}

// A cam contact's part of the drive torque (rotation.rs `cam_torque`): F·s_h·P(α)·h'.
fn drive_lever_metrics(p: ElementParams, flags: u32, f: f32, cam: Cam) {
    var lever = p.k7 * cam.rate / params.omega;
    if (flags & FLAG_LIFT_COS) != 0u {
        lever = p.k7 * cam.cos_p * cam.rate / params.omega;
    }
    rot_torque += f * lever;
}

// model/law.rs `drive_friction_lever`: the [camshaft_drive] friction's lever about the
// camshaft, (r_b + r_r + h)·cos α − r_r.
fn drive_friction_lever(base_radius: f32, roller_radius: f32, lift: f32, cos_p: f32) -> f32 {
    return (base_radius + roller_radius + lift) * cos_p - roller_radius;
}

// model/law.rs `closing_friction_lever`: a desmodromic closing cam's friction lever,
// R·cos α_c − r_c with R = R_0 + r_c − s·h and tan α_c = s·|h'|/R.
fn closing_friction_lever(centre_closed: f32, pad_radius: f32, lift_ratio: f32, lift: f32,
                          lift_slope: f32) -> f32 {
    let r = centre_closed - lift_ratio * lift;
    let radial = lift_ratio * lift_slope;
    return r * r / sqrt(r * r + radial * radial) - pad_radius;
}

// Kahan sum into (sum, lo) of a [`RotationAcc`]: t = x + (dx − lo), lo = (t − x) − (dx − lo).
fn kahan(sum: ptr<function, f32>, lo: ptr<function, f32>, dx: f32) {
    let y = dx - *lo;
    let t = *sum + y;
    *lo = (t - *sum) - y;
    *sum = t;
}

// rotation.rs `RotationAccumulators::sample`, at the end of `measure_stage` (the
// step-start state): start angles at the first sample, torque extremes and sums.
fn rotation_sample(cam: Cam) {
    if rot.enabled == 0u {
        return;
    }
    if rot.started == 0.0 && rot.tappet != NONE {
        rot.tappet_start = u[rot.tappet] - u_lo[rot.tappet];
        rot.valve_start = u[rot.valve] - u_lo[rot.valve];
    }
    rot.started = 1.0;
    var t = rot_torque;
    var cam_power = rot_cam_power;
    if rot.tappet == NONE {
        // [camshaft_drive]: μ·|F_n| at the lever (r_b + r_r + h)·cos α − r_r, power T_f·ω.
        let lever = drive_friction_lever(rot.base_radius, rot.roller_radius, cam.lift,
                                         cam.cos_p);
        var tf = rot.drive_friction * abs(ef[rot.cam_contact]) * lever;
        if rot.closing_contact != NONE {
            let closing_lever = closing_friction_lever(rot.closing_centre,
                rot.closing_pad_radius, rot.closing_lift_ratio, cam.lift,
                cam.rate / params.omega);
            tf += rot.drive_friction * abs(ef[rot.closing_contact]) * closing_lever;
        }
        t += tf;
        cam_power = tf * params.omega;
    }
    rot.torque_max = max(rot.torque_max, t);
    rot.torque_min = min(rot.torque_min, t);
    var sum = rot.torque_sum;
    var lo = rot.torque_lo;
    kahan(&sum, &lo, t);
    rot.torque_sum = sum;
    rot.torque_lo = lo;
    sum = rot.cam_power_sum;
    lo = rot.cam_power_lo;
    kahan(&sum, &lo, cam_power);
    rot.cam_power_sum = sum;
    rot.cam_power_lo = lo;
    sum = rot.power_sum;
    lo = rot.power_lo;
    kahan(&sum, &lo, rot_power);
    rot.power_sum = sum;
    rot.power_lo = lo;
}

// The measured stage's torque and powers start from zero.
fn rotation_stage_start() {
    rot_torque = 0.0;
    rot_power = 0.0;
    rot_cam_power = 0.0;
}

// The angles reached at the end of a dispatch (compensated: u − u_lo).
fn rotation_chunk_end() {
    if rot.enabled != 0u && rot.tappet != NONE {
        rot.tappet_end = u[rot.tappet] - u_lo[rot.tappet];
        rot.valve_end = u[rot.valve] - u_lo[rot.valve];
    }
}

// ---- end of the friction and rotation section.

// Hydraulic chamber metrics: the force and the chamber pressure of the step-start state,
// in the ContactAcc slot after the monitored contacts' (cpu.rs `accumulate`).
fn chamber_metrics(ch: u32, f: f32) {
    let i = (params.contacts + ch) * params.lanes + lane_id;
    var c = contact_acc[i];
    c.f_max = max(c.f_max, f);
    c.f_min = min(c.f_min, f);
    c.p_max = max(c.p_max, prt[ch]);
    c.p_min = min(c.p_min, prt[ch]);
    contact_acc[i] = c;
}

// The metrics one element's force feeds (cpu/measure.rs `accumulate`; measured stage).
fn element_metrics(contact_slot: u32, flags: u32, f: f32, d: f32, on_event: bool, cam: Cam) {
    if contact_slot != NONE {
        contact_metrics(contact_slot, f, d, on_event);
    }
    if (flags & FLAG_HERTZ) != 0u {
        // seed 003 eq 16: σ = sqrt(E*·F / (π W R)), 1/R = 1/ρ_cam + 1/r_roller.
        let curvature = max(1.0 / cam.radius + lp.inv_roller, 0.0);
        let stress = sqrt(max(lp.hertz_k * f * curvature, 0.0));
        acc.stress_max = max(acc.stress_max, stress);
    }
    if (flags & FLAG_SEAT) != 0u {
        has_seat = true;
        seat_f = f;
        seat_d = d;
    }
    if (flags & FLAG_SPRING) != 0u {
        acc.spring_f_max = max(acc.spring_f_max, f);
    }
}

// ---- The network-dependent part. Each block between `specialize:begin NAME` and
// `specialize:end NAME` is the generic version, driven by the element table and loops
// over the coordinates; for one network the host replaces each block by straight-line
// code with the table's indices as constants (gpu/specialize.rs), which lets a compiler
// keep the per-invocation arrays in registers. Both versions compute the same numbers in
// the same order (tests/gpu_agreement.rs runs both).

// specialize:begin valve_coordinate
fn valve_coordinate() -> u32 {
    return params.valve;
}
// specialize:end valve_coordinate

// Deviation accelerations `a` for the stage input (ut, vt) and cam state `cam`
// (cpu.rs `rhs`), and each element's force, deflection and friction power in ef, ed, ep
// for `measure_stage`. Measures nothing.
// specialize:begin rhs
fn rhs(cam: Cam) {
    let nc = params.coords;
    for (var j = 0u; j < nc; j++) {
        a[j] = 0.0;
    }
    pattern = 0u;
    let ne = params.elements;
    for (var e = 0u; e < ne; e++) {
        let s = shapes[e];
        let p = element_params[e * params.lanes + lane_id];
        let ex = p.e_one + p.e_cos * cam.cos_p + p.e_sin * cam.sin_p;
        var d = ex * cam.lift - p.gap;
        var dd = ex * cam.rate;
        // Unused terms have a zero coefficient on coordinate 0.
        let pc0 = p.c0 * projection(s.proj0, cam);
        let pc1 = p.c1 * projection(s.proj1, cam);
        let pc2 = p.c2 * projection(s.proj2, cam);
        let pc3 = p.c3 * projection(s.proj3, cam);
        d += pc0 * ut[s.coord0];
        dd += pc0 * vt[s.coord0];
        d += pc1 * ut[s.coord1];
        dd += pc1 * vt[s.coord1];
        d += pc2 * ut[s.coord2];
        dd += pc2 * vt[s.coord2];
        d += pc3 * ut[s.coord3];
        dd += pc3 * vt[s.coord3];
        var f: f32;
        if s.law == LAW_SPRING {
            f = force_spring(p, d, dd);
        } else if s.law == LAW_GAS {
            f = force_gas(p, cam);
        } else if s.law == LAW_HYDRAULIC {
            f = force_hydraulic(p, d, dd, s.chamber);
        } else if s.law == LAW_FRICTION {
            f = force_friction(p, s.source, s.axial, s.flags, dd, s.coord0, cam);
            ep[min(e, MAX_ELEMENTS - 1u)] = friction_power;
        } else {
            f = force_contact(p, d, dd, s.power, s.exponent);
            pattern |= select(0u, 1u << (e % 32u), f > 0.0);
            unstable_contact = unstable_contact || (p.k6 > 0.5 && f > 0.0);
        }
        a[s.coord0] -= pc0 * f;
        a[s.coord1] -= pc1 * f;
        a[s.coord2] -= pc2 * f;
        a[s.coord3] -= pc3 * f;
        if e < MAX_ELEMENTS {
            ef[e] = f;
            ed[e] = d;
        }
    }
    for (var j = 0u; j < nc; j++) {
        a[j] = a[j] * inv_mass[j] - kappa[j] * cam.accel;
    }
}
// specialize:end rhs

// The metrics of the measured stage (cpu/measure.rs `Measurer::measure`: `accumulate`'s
// element part, then rotation.rs `RotationAccumulators::sample`), from what its `rhs`
// left in ef, ed, ep, element by element in element order: each element's friction
// power and torque, contact, Hertz, seat and spring metrics, chamber metrics and drive
// lever, as `rhs` once added them while it stepped.
// specialize:begin measure_stage
fn measure_stage(cam: Cam, on_event: bool) {
    rotation_stage_start();
    let ne = min(params.elements, MAX_ELEMENTS);
    for (var e = 0u; e < ne; e++) {
        let s = shapes[e];
        let f = ef[e];
        if s.law == LAW_FRICTION {
            friction_metrics(element_params[e * params.lanes + lane_id].k4, s.flags, f, ep[e],
                             cam);
        }
        element_metrics(s.contact_slot, s.flags, f, ed[e], on_event, cam);
        if s.law == LAW_HYDRAULIC {
            chamber_metrics(s.chamber, f);
        }
        if (s.flags & FLAG_CAM_LEVER) != 0u {
            drive_lever_metrics(element_params[e * params.lanes + lane_id], s.flags, f, cam);
        }
    }
    rotation_sample(cam);
}
// specialize:end measure_stage

// Closes a measured revolution (cpu.rs `Accumulators::end_revolution`).
// specialize:begin end_contact_revolutions
fn end_contact_revolutions() {
    for (var ci = 0u; ci < params.contacts; ci++) {
        end_contact_revolution(ci);
    }
}
// specialize:end end_contact_revolutions

fn end_contact_revolution(ci: u32) {
    let i = ci * params.lanes + lane_id;
    var c = contact_acc[i];
    c.dur_max = max(c.dur_max, c.dur_rev);
    c.cnt_max = max(c.cnt_max, c.cnt_rev);
    c.dur_rev = 0.0;
    c.cnt_rev = 0.0;
    contact_acc[i] = c;
}

fn end_revolution() {
    end_contact_revolutions();
    acc.bounce_max = max(acc.bounce_max, acc.bounce_rev);
    acc.revs_seated += acc.seat_seated;
    acc.bounce_rev = 0.0;
    acc.seat_seated = 0.0;
}

// Valve metrics of the step-start state (cpu.rs `accumulate`, valve block); returns the
// valve acceleration's square for the chunk's RMS partial sum.
fn valve_metrics(cam: Cam, p0: ExcitationPoint, step: u32) -> f32 {
    let valve = valve_coordinate();
    let kv = kappa[valve];
    let av = a[valve] + kv * cam.accel;
    acc.a_peak = max(acc.a_peak, abs(av));
    if step >= params.settle_steps + 2u {
        acc.a_peak = max(acc.a_peak, peak_between(acc.accel_prev2, acc.accel_prev, av));
    }
    acc.accel_prev2 = acc.accel_prev;
    acc.accel_prev = av;
    // |q − kinematic| = |u + κh − max(0, κh − lash)| = |u + min(κh, lash)|, written
    // without the cancellation of two 10 mm numbers in f32.
    let dev = ut[valve] + min(kv * cam.lift, lp.valve_lash);
    acc.dev_max = max(acc.dev_max, abs(dev));
    let vel = vt[valve] + kv * cam.rate;
    acc.v_max = max(acc.v_max, abs(vel));
    acc.lift_max = max(acc.lift_max, ut[valve] + kv * cam.lift);
    // Orders k = 1..K of the cam angle by recurrence from cos θ, sin θ.
    let c = p0.cos_theta;
    let s = p0.sin_theta;
    var ck = 1.0;
    var sk = 0.0;
    for (var k = 0u; k < params.orders; k++) {
        let nck = ck * c - sk * s;
        let nsk = sk * c + ck * s;
        ck = nck;
        sk = nsk;
        let i = k * params.lanes + lane_id;
        var o = order_acc[i];
        o.c += av * ck;
        o.s += av * sk;
        order_acc[i] = o;
    }
    return av * av;
}

// The lane's state and coordinate parameters from the buffers.
// specialize:begin load_state
fn load_state() {
    let nc = params.coords;
    let lanes = params.lanes;
    for (var j = 0u; j < nc; j++) {
        load_coordinate(j, j * lanes + lane_id);
    }
    for (var i = 0u; i < params.chambers; i++) {
        load_chamber(i, (nc + i) * lanes + lane_id);
    }
}
// specialize:end load_state

fn load_coordinate(j: u32, at: u32) {
    let st = coord_state[at];
    u[j] = st.u;
    v[j] = st.v;
    u_lo[j] = st.u_lo;
    v_lo[j] = st.v_lo;
    let cp = coord_params[at];
    inv_mass[j] = cp.inv_mass;
    kappa[j] = cp.kappa;
    deviation_bound[j] = cp.deviation_bound;
}

fn load_chamber(i: u32, at: u32) {
    let st = coord_state[at];
    pr[i] = st.u;
    pr_lo[i] = st.u_lo;
}

// The lane's state back to the buffers.
// specialize:begin store_state
fn store_state() {
    let nc = params.coords;
    let lanes = params.lanes;
    for (var j = 0u; j < nc; j++) {
        store_coordinate(j, j * lanes + lane_id);
    }
    for (var i = 0u; i < params.chambers; i++) {
        store_chamber(i, (nc + i) * lanes + lane_id);
    }
}
// specialize:end store_state

fn store_coordinate(j: u32, at: u32) {
    var st: CoordState;
    st.u = u[j];
    st.v = v[j];
    st.u_lo = u_lo[j];
    st.v_lo = v_lo[j];
    coord_state[at] = st;
}

fn store_chamber(i: u32, at: u32) {
    var st: CoordState;
    st.u = pr[i];
    st.u_lo = pr_lo[i];
    coord_state[at] = st;
}

// RK4 stage 1 input: the step-start state.
// specialize:begin stage_start
fn stage_start() {
    for (var j = 0u; j < params.coords; j++) {
        ut[j] = u[j];
        vt[j] = v[j];
    }
    for (var i = 0u; i < params.chambers; i++) {
        prt[i] = pr[i];
    }
}
// specialize:end stage_start

// RK4 weighted sums: `w` = 1 starts them (stage 1), `w` = 2 adds stages 2 and 3.
// specialize:begin stage_sum
fn stage_sum(w: f32) {
    for (var j = 0u; j < params.coords; j++) {
        sum_coordinate(j, w);
    }
    for (var i = 0u; i < params.chambers; i++) {
        sum_chamber(i, w);
    }
}
// specialize:end stage_sum

fn sum_coordinate(j: u32, w: f32) {
    if w == 1.0 {
        su[j] = vt[j];
        sv[j] = a[j];
    } else {
        su[j] += w * vt[j];
        sv[j] += w * a[j];
    }
}

fn sum_chamber(i: u32, w: f32) {
    if w == 1.0 {
        pr_sum[i] = prate[i];
    } else {
        pr_sum[i] += w * prate[i];
    }
}

// Stage input: ut = u + hf·(stage velocity), vt = v + hf·(stage acceleration).
// specialize:begin stage
fn stage(hf: f32) {
    let h = hf;
    for (var j = 0u; j < params.coords; j++) {
        stage_coordinate(j, h);
    }
    for (var i = 0u; i < params.chambers; i++) {
        prt[i] = pr[i] + h * prate[i];
    }
}
// specialize:end stage

fn stage_coordinate(j: u32, h: f32) {
    let vj = vt[j];
    ut[j] = u[j] + h * vj;
    vt[j] = v[j] + h * a[j];
}

// u += h/6 (v1 + 2 v2 + 2 v3 + v4), v likewise, with compensated sums: u is a deviation
// of micrometres changed by nanometres per step, a chamber pressure of some MPa changes
// by a few Pa. Returns false when the state diverged.
// specialize:begin step_end
fn step_end(h6: f32) -> bool {
    var ok = true;
    for (var j = 0u; j < params.coords; j++) {
        ok = update_coordinate(j, h6) && ok;
    }
    for (var i = 0u; i < params.chambers; i++) {
        ok = update_chamber(i, h6) && ok;
    }
    return ok;
}
// specialize:end step_end

// Kahan: t = x + (dx − lo), lo = (t − x) − (dx − lo).
fn update_coordinate(j: u32, h6: f32) -> bool {
    let du = h6 * (su[j] + vt[j]);
    let dv = h6 * (sv[j] + a[j]);
    if params.compensated != 0u {
        let yu = du - u_lo[j];
        let tu = u[j] + yu;
        u_lo[j] = (tu - u[j]) - yu;
        u[j] = tu;
        let yv = dv - v_lo[j];
        let tv = v[j] + yv;
        v_lo[j] = (tv - v[j]) - yv;
        v[j] = tv;
    } else {
        u[j] += du;
        v[j] += dv;
    }
    return is_finite(u[j]) && is_finite(v[j]) && abs(u[j]) < deviation_bound[j]
        && abs(v[j]) < DIVERGED_RATE;
}

fn update_chamber(i: u32, h6: f32) -> bool {
    let dpr = h6 * (pr_sum[i] + prate[i]);
    if params.compensated != 0u {
        let y = dpr - pr_lo[i];
        let t = pr[i] + y;
        pr_lo[i] = (t - pr[i]) - y;
        pr[i] = t;
    } else {
        pr[i] += dpr;
    }
    return is_finite(pr[i]) && abs(pr[i]) < DIVERGED_PRESSURE;
}

@compute @workgroup_size(64)
fn main(@builtin(global_invocation_id) gid: vec3<u32>) {
    let lane = gid.x;
    if lane >= params.lanes {
        return;
    }
    lane_id = lane;
    acc = lane_acc[lane];
    let total = params.total_steps;
    if acc.step >= total {
        return;
    }
    lp = lane_params[lane];
    rot = rotation_acc[lane];
    load_state();
    let spr = params.steps_per_rev;
    let settle = params.settle_steps;
    let h6 = params.h / 6.0;
    let end = min(acc.step + params.chunk_steps, total);
    var a_sq_chunk = 0.0;
    var step = acc.step;
    let per_step = 2u * SUBSTEPS;
    var c0 = lane_cam(excitation[per_step * (step % spr)]);
    var lift_prev = c0.lift;
    if step > 0u {
        lift_prev = lane_cam(excitation[per_step * ((step - 1u) % spr)]).lift;
    }
    let hs = params.h / f32(SUBSTEPS);
    for (; step < end; step++) {
        let k = per_step * (step % spr);
        let p0 = excitation[k];
        let c1 = lane_cam(excitation[k + SUBSTEPS]);
        let c2 = lane_cam(excitation[k + per_step]);
        let measure = step >= settle;
        // On the event where this lane's own lift is above its own clearance (and the
        // ramps): cpu.rs `accumulate`.
        let on_event = c0.lift > lp.event_threshold;
        was_on_event = lift_prev > lp.event_threshold;
        window_fraction = crossing_fraction(lift_prev - lp.event_threshold, c0.lift - lp.event_threshold);
        interpolate_peaks = step >= settle + 2u;
        if measure && step > settle && step % spr == 0u {
            end_revolution();
        }

        // Stage 1 at (u, v), measured.
        stage_start();
        unstable_contact = false;
        rhs(c0);
        if measure {
            measure_stage(c0, on_event);
        }
        let pattern0 = pattern;
        if unstable_contact {
            // A contact closed beyond the step's stability limit (cpu.rs `run_body`).
            acc.diverged = f32(step) + 1.0;
            step = total;
            break;
        }
        if measure {
            if has_seat {
                seat_metrics(c0, p0.after_peak > 0.5);
            }
            a_sq_chunk += valve_metrics(c0, p0, step);
        }
        stage_sum(1.0);
        stage(0.5 * params.h);
        rhs(c1);
        var switched = pattern != pattern0;
        stage_sum(2.0);
        stage(0.5 * params.h);
        rhs(c1);
        switched = switched || pattern != pattern0;
        stage_sum(2.0);
        stage(params.h);
        rhs(c2);
        switched = switched || pattern != pattern0;
        var ok = true;
        if switched {
            // A contact switched inside the step: integrate it again as SUBSTEPS
            // substeps from the same start (cpu.rs `run_body`, plan.rs `SUBSTEPS`).
            for (var i = 0u; i < SUBSTEPS; i++) {
                let q = k + 2u * i;
                let d0 = lane_cam(excitation[q]);
                let d1 = lane_cam(excitation[q + 1u]);
                let d2 = lane_cam(excitation[q + 2u]);
                stage_start();
                rhs(d0);
                stage_sum(1.0);
                stage(0.5 * hs);
                rhs(d1);
                stage_sum(2.0);
                stage(0.5 * hs);
                rhs(d1);
                stage_sum(2.0);
                stage(hs);
                rhs(d2);
                ok = step_end(hs / 6.0) && ok;
            }
        } else {
            ok = step_end(h6);
        }
        if !ok {
            // Diverged: the lane's metrics are discarded, so it stops here (the CPU parks
            // its lane at rest instead; the outcome is the same).
            // The step it diverged at, + 1 (0 means ok), for the row's status_detail.
            acc.diverged = f32(step) + 1.0;
            step = total;
            break;
        }
        lift_prev = c0.lift;
        c0 = c2;
    }
    acc.a_sq += a_sq_chunk;
    acc.step = step;
    lane_acc[lane] = acc;
    rotation_chunk_end();
    rotation_acc[lane] = rot;
    store_state();
}
